//! The errors of the renderer's settings: a transfer function's control points, an image size,
//! and the other values a scene or a flag gives. They name no file (the caller knows which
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
    /// Any other invalid setting, said in one line.
    #[error("{0}")]
    Invalid(String),
}

/// The functions that still report a setting's problem as text take these errors by `?`.
impl From<Error> for String {
    fn from(e: Error) -> String {
        e.to_string()
    }
}

/// The result type of the renderer's settings.
pub type Result<T> = std::result::Result<T, Error>;
