//! The errors of the renderer's settings: a transfer function's control points and curves, an
//! image size, a clip region, a preset or colour map name, an imported transfer function's
//! text, and the other values a scene or a flag gives. They name no file (the caller knows which
//! file or flag the value came from and says so in front of the message).

/// What is wrong with a setting of a render.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A transfer function without control points.
    #[error("a transfer function needs at least one control point")]
    NoControlPoints,
    /// A control point (numbered from 1) with a NaN or infinite number.
    #[error("control point {point}: every number must be finite")]
    NonFinitePoint {
        /// The control point, numbered from 1.
        point: usize,
    },
    /// A control point whose colour leaves [0, 1].
    #[error("control point {point}: colour {value} is outside [0, 1]")]
    ColourOutOfRange {
        /// The control point, numbered from 1.
        point: usize,
        /// The colour component at fault.
        value: f64,
    },
    /// A control point with a negative extinction.
    #[error("control point {point}: extinction {value} is negative")]
    NegativeExtinction {
        /// The control point, numbered from 1.
        point: usize,
        /// The extinction given.
        value: f64,
    },
    /// A control point whose value is not above the one before it.
    #[error("control point {point}: values not strictly increasing ({value} after {previous})")]
    NotIncreasing {
        /// The control point, numbered from 1.
        point: usize,
        /// Its value.
        value: f64,
        /// The value of the point before it.
        previous: f64,
    },
    /// An image size outside the limits (each side 1 to [`crate::scene::MAX_IMAGE_SIDE`],
    /// at most 2^28 pixels).
    #[error(
        "impossible image size {width}x{height} (each side 1..={}, at most 2^28 pixels)",
        crate::scene::MAX_IMAGE_SIDE
    )]
    ImageSize {
        /// The width asked for.
        width: u32,
        /// The height asked for.
        height: u32,
    },
    /// A scalar opacity unit distance that is not finite and positive.
    #[error("unit distance {value} must be finite and positive")]
    UnitDistance {
        /// The unit distance given.
        value: f64,
    },
    /// A preset name that is not one of [`crate::presets::PRESET_NAMES`].
    #[error(
        "unknown preset {name:?} (known: {})",
        crate::presets::PRESET_NAMES.join(", ")
    )]
    UnknownPreset {
        /// The name asked for.
        name: String,
    },
    /// A colour map name that is not one of [`crate::colormaps::COLORMAP_NAMES`].
    #[error(
        "unknown colour map {name:?} (known: {})",
        crate::colormaps::COLORMAP_NAMES.join(", ")
    )]
    UnknownColormap {
        /// The name asked for.
        name: String,
    },
    /// A preset shift that is not a finite number.
    #[error("shift {value} must be a finite number")]
    Shift {
        /// The shift given.
        value: f64,
    },
    /// A control-point row (numbered from 1) with the wrong count of numbers.
    #[error("control point {point}: expected 5 numbers {layout}, found {found}")]
    PointLength {
        /// The control point, numbered from 1.
        point: usize,
        /// What the five numbers are, such as `[v, r, g, b, tau]`.
        layout: &'static str,
        /// How many numbers the row has.
        found: usize,
    },
    /// A control point (numbered from 1) whose opacity leaves [0, 1].
    #[error("control point {point}: opacity {value} is outside [0, 1]")]
    PointOpacity {
        /// The control point, numbered from 1.
        point: usize,
        /// The opacity given.
        value: f64,
    },
    /// A colour or opacity curve (of a preset, a colour map or an imported file) without points.
    #[error("the {curve} curve has no points")]
    EmptyCurve {
        /// Which curve: `colour` or `opacity`.
        curve: &'static str,
    },
    /// A curve point (numbered from 1) with a NaN or infinite number.
    #[error("{curve} point {point}: every number must be finite")]
    NonFiniteCurvePoint {
        /// Which curve: `colour` or `opacity`.
        curve: &'static str,
        /// The point, numbered from 1.
        point: usize,
    },
    /// A curve point (numbered from 1) whose value is below the one before it.
    #[error("{curve} point {point}: values decrease ({value} after {previous})")]
    CurveDecreasing {
        /// Which curve: `colour` or `opacity`.
        curve: &'static str,
        /// The point, numbered from 1.
        point: usize,
        /// Its value.
        value: f64,
        /// The value of the point before it.
        previous: f64,
    },
    /// An opacity curve point (numbered from 1) whose opacity leaves [0, 1].
    #[error("opacity point {point}: opacity {value} is outside [0, 1]")]
    CurveOpacity {
        /// The point, numbered from 1.
        point: usize,
        /// The opacity given.
        value: f64,
    },
    /// A `[clip]` `box` or `planes` setting that is not a valid region; `row` is the plane's
    /// row (numbered from 0) when the problem is in one.
    #[error("[clip] {key}: {}{problem}", row.map(|r| format!("row {r} ")).unwrap_or_default())]
    Clip {
        /// `box` or `planes`.
        key: &'static str,
        /// The row of `planes` at fault.
        row: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// A VTK function string (`N x0 y0 ...`, as in a Slicer `.vp` file) that does not parse.
    #[error("{message}")]
    VtkFunction {
        /// What is wrong.
        message: String,
    },
    /// A line of a Slicer `.vp` file whose function does not parse.
    #[error("line {line} ({part}): {source}")]
    VpLine {
        /// The line, numbered from 1 (blank lines not counted).
        line: usize,
        /// The function the line holds, such as `scalar opacity`.
        part: &'static str,
        /// What is wrong with it.
        source: Box<Error>,
    },
    /// A Slicer `.vp` file with fewer than its 9 lines.
    #[error(
        "a Slicer volume property file has 9 lines (6 numbers, then the scalar opacity, \
         gradient opacity and colour functions), found {found}"
    )]
    VpTooShort {
        /// The non-blank lines found.
        found: usize,
    },
    /// ParaView colour-map JSON that does not parse or lacks what a colour map needs.
    #[error("{message}")]
    ParaviewJson {
        /// The member at fault (`RGBPoints`, `Points`), when the problem is in one.
        key: Option<&'static str>,
        /// What is wrong.
        message: String,
    },
}

/// The result type of the renderer's settings.
pub type Result<T> = std::result::Result<T, Error>;
