//! The geometry of an NRRD header: `space`, `space dimension`, `space directions`,
//! `space origin` and `spacings` turned into the axis matrix `A` (and the origin) in the RAS
//! world frame.
//!
//! The rules, after the NRRD format spec (teem.sourceforge.net/nrrd/format.html) and teem's
//! parser (`parseNrrd.c`, `_nrrdFieldCheckSpaceInfo`):
//! - With `space directions`, column `a` of `A` is the direction vector of axis `a`, written
//!   `(x,y,z)` with or without spaces after the commas. A named anatomical space is converted
//!   to RAS by negating the world axes that point the other way: LAS negates x, LPS negates x
//!   and y (and the `-time` variants the same; their time component is ignored).
//!   `scanner-xyz`, `3D-right-handed` and a space given only by `space dimension: 3` are taken
//!   as world coordinates unchanged. `3D-left-handed` is mirrored into a right-handed world by
//!   negating x, the same conversion as LAS (any single negation keeps the object's shape;
//!   x makes a left-handed volume look like the same data written in LAS).
//! - teem wants `space` or `space dimension` before `space directions`; without either,
//!   przsweep takes 3-component vectors as world coordinates unchanged.
//! - A direction `none` (or all `nan`) marks a non-spatial axis: przsweep's three axes are all
//!   spatial, so it is refused.
//! - Without `space directions`, `A = diag(spacings)`, an unknown (`nan`) or absent spacing
//!   being 1. Spacings carry no orientation, so no space conversion applies to them (a
//!   negative spacing is a flip, as the spec allows any non-zero spacing).
//! - `space origin` (the world position of sample `(0, 0, 0)`) is converted like the
//!   directions; `none` or `nan` means unknown and is kept as zero.
//! - `A` must pass [`Axes::check`]: finite, invertible, every axis length within
//!   [`crate::axes::LENGTH_RANGE`] (so `spacings: 1e160 1 1` and a direction of length
//!   1e-300 are refused by the same rule).

use super::Line;
use crate::{Axes, Error, Result};

/// A world frame an NRRD header can name, and how its coordinates become RAS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NrrdSpace {
    /// teem's canonical name, or `""` for a space given only by `space dimension`.
    pub name: &'static str,
    /// Components of a vector in this space (`space dimension`; 4 for the `-time` spaces).
    pub dimension: usize,
    /// World axes that point the other way from RAS, negated on conversion.
    pub negate: [bool; 3],
}

/// Every named space of the NRRD spec with teem's accepted spellings (compared ignoring
/// case), its dimension and the axes negated to reach RAS.
const NAMED_SPACES: [(&str, &[&str], usize, [bool; 3]); 12] = {
    const NONE: [bool; 3] = [false, false, false];
    const X: [bool; 3] = [true, false, false];
    const XY: [bool; 3] = [true, true, false];
    [
        (
            "right-anterior-superior",
            &["right anterior superior", "rightanteriorsuperior", "ras"],
            3,
            NONE,
        ),
        (
            "left-anterior-superior",
            &["left anterior superior", "leftanteriorsuperior", "las"],
            3,
            X,
        ),
        (
            "left-posterior-superior",
            &["left posterior superior", "leftposteriorsuperior", "lps"],
            3,
            XY,
        ),
        (
            "right-anterior-superior-time",
            &[
                "right anterior superior time",
                "rightanteriorsuperiortime",
                "rast",
            ],
            4,
            NONE,
        ),
        (
            "left-anterior-superior-time",
            &[
                "left anterior superior time",
                "leftanteriorsuperiortime",
                "last",
            ],
            4,
            X,
        ),
        (
            "left-posterior-superior-time",
            &[
                "left posterior superior time",
                "leftposteriorsuperiortime",
                "lpst",
            ],
            4,
            XY,
        ),
        ("scanner-xyz", &[], 3, NONE),
        ("scanner-xyz-time", &["scanner-xyzt"], 4, NONE),
        (
            "3D-right-handed",
            &["3d right handed", "3drighthanded"],
            3,
            NONE,
        ),
        ("3D-left-handed", &["3d left handed", "3dlefthanded"], 3, X),
        (
            "3D-right-handed-time",
            &["3d right handed time", "3drighthandedtime"],
            4,
            NONE,
        ),
        (
            "3D-left-handed-time",
            &["3d left handed time", "3dlefthandedtime"],
            4,
            X,
        ),
    ]
};

/// The largest `space dimension` teem accepts (`NRRD_SPACE_DIM_MAX`).
const MAX_SPACE_DIMENSION: usize = 8;

/// The named space `value` spells (any of teem's spellings, ignoring case), if any.
pub fn parse_space(value: &str) -> Option<NrrdSpace> {
    let want = value.trim().to_ascii_lowercase();
    NAMED_SPACES
        .iter()
        .find(|(name, others, _, _)| {
            name.to_ascii_lowercase() == want || others.contains(&want.as_str())
        })
        .map(|&(name, _, dimension, negate)| NrrdSpace {
            name,
            dimension,
            negate,
        })
}

/// The geometry lines of a header (each absent when the header lacks the field).
pub struct GeometryLines<'a> {
    pub space: Option<&'a Line<'a>>,
    pub space_dimension: Option<&'a Line<'a>>,
    pub directions: Option<&'a Line<'a>>,
    pub origin: Option<&'a Line<'a>>,
    pub spacings: Option<&'a Line<'a>>,
}

/// One parsed vector: `None` for `none` (or all components `nan`).
type Vector = Option<Vec<f64>>;

/// Parses a sequence of vectors `(a,b,c)` and `none`, separated by optional whitespace (as
/// teem's `_nrrdSpaceVectorParse` reads them). None on a syntax error.
fn parse_vectors(value: &str) -> Option<Vec<Vector>> {
    let mut rest = value.trim_start();
    let mut out = Vec::new();
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix("none") {
            if !(after.is_empty() || after.starts_with(char::is_whitespace)) {
                return None;
            }
            out.push(None);
            rest = after.trim_start();
            continue;
        }
        let inner = rest.strip_prefix('(')?;
        let close = inner.find(')')?;
        let parts: Option<Vec<f64>> = inner[..close]
            .split(',')
            .map(|c| c.trim().parse::<f64>().ok())
            .collect();
        let parts = parts?;
        out.push(if parts.iter().all(|v| v.is_nan()) {
            None
        } else {
            Some(parts)
        });
        rest = inner[close + 1..].trim_start();
    }
    Some(out)
}

/// The frame named by `space` or `space dimension` (None when the header has neither).
fn frame(
    lines: &GeometryLines,
    err: &impl Fn(usize, String) -> Error,
) -> Result<Option<NrrdSpace>> {
    match (lines.space, lines.space_dimension) {
        (Some(_), Some(d)) => Err(err(
            d.number,
            "both \"space\" and \"space dimension\" given (a named space has its own dimension)"
                .into(),
        )),
        (Some(s), None) => parse_space(s.value).map(Some).ok_or_else(|| {
            let names: Vec<&str> = NAMED_SPACES.iter().map(|s| s.0).collect();
            err(
                s.number,
                format!(
                    "space {:?}: unknown space (known: {})",
                    s.value,
                    names.join(", ")
                ),
            )
        }),
        (None, Some(d)) => d
            .value
            .parse::<usize>()
            .ok()
            .filter(|n| (1..=MAX_SPACE_DIMENSION).contains(n))
            .map(|dimension| {
                Some(NrrdSpace {
                    name: "",
                    dimension,
                    negate: [false; 3],
                })
            })
            .ok_or_else(|| {
                err(
                    d.number,
                    format!(
                        "space dimension {:?}: expected an integer from 1 to {MAX_SPACE_DIMENSION}",
                        d.value
                    ),
                )
            }),
        (None, None) => Ok(None),
    }
}

/// The spatial part (x, y, z) of a vector of `frame`'s space, checking its component count.
/// Without a frame the vector must have 3 components (the header did not say its space).
fn spatial(
    v: &[f64],
    frame: Option<NrrdSpace>,
    what: &str,
    line: &Line,
    err: &impl Fn(usize, String) -> Error,
) -> Result<[f64; 3]> {
    let want = frame.map_or(3, |f| f.dimension);
    if v.len() != want {
        return Err(err(
            line.number,
            format!(
                "{what} {:?}: a vector has {} components, the space has {want}",
                line.value,
                v.len()
            ),
        ));
    }
    // A `-time` space has (x, y, z, t): the spatial part is the first three.
    let time_space = frame.is_some_and(|f| f.dimension == 4 && !f.name.is_empty());
    if want != 3 && !time_space {
        return Err(err(
            line.number,
            format!(
                "{what} {:?}: a {want}-D space cannot place a 3-D volume",
                line.value
            ),
        ));
    }
    Ok([v[0], v[1], v[2]])
}

/// Negates the entries of `v` where `negate` says (a vector of the header's space into RAS);
/// adding 0 turns a negated zero into +0, so that `info` prints `0`, not `-0`.
fn to_ras(v: [f64; 3], negate: [bool; 3]) -> [f64; 3] {
    std::array::from_fn(|r| if negate[r] { -v[r] + 0.0 } else { v[r] })
}

/// The axis matrix and origin (RAS) that the geometry lines say; errors name the line.
pub fn header_axes(lines: &GeometryLines, err: &impl Fn(usize, String) -> Error) -> Result<Axes> {
    let frame = frame(lines, err)?;
    let negate = frame.map_or([false; 3], |f| f.negate);
    let spacings = match lines.spacings {
        None => [f64::NAN; 3],
        Some(s) => parse_spacings(s.value).ok_or_else(|| {
            err(
                s.number,
                format!(
                    "spacings {:?}: expected 3 non-zero finite numbers (nan for unknown)",
                    s.value
                ),
            )
        })?,
    };
    let origin = match lines.origin {
        None => [0.0; 3],
        Some(o) => {
            let bad = || {
                err(
                    o.number,
                    format!(
                        "space origin {:?}: expected one vector like (0,0,0)",
                        o.value
                    ),
                )
            };
            match parse_vectors(o.value).ok_or_else(bad)?.as_slice() {
                [None] => [0.0; 3],
                [Some(v)] => {
                    let p = spatial(v, frame, "space origin", o, err)?;
                    if p.iter().any(|c| !c.is_finite()) {
                        return Err(err(
                            o.number,
                            format!("space origin {:?}: components must be finite", o.value),
                        ));
                    }
                    to_ras(p, negate)
                }
                _ => return Err(bad()),
            }
        }
    };
    let (axes, source) = match lines.directions {
        Some(d) => {
            let vectors = parse_vectors(d.value)
                .filter(|v| v.len() == 3)
                .ok_or_else(|| {
                    err(
                        d.number,
                        format!(
                            "space directions {:?}: expected 3 vectors like (1,0,0) or none",
                            d.value
                        ),
                    )
                })?;
            let mut cols = [[0.0; 3]; 3];
            for (axis, (col, v)) in cols.iter_mut().zip(&vectors).enumerate() {
                let Some(v) = v else {
                    return Err(err(
                        d.number,
                        format!(
                            "space directions {:?}: axis {axis} is \"none\" (not spatial), but all 3 axes of a volume need a direction",
                            d.value
                        ),
                    ));
                };
                if !spacings[axis].is_nan() {
                    return Err(err(
                        d.number,
                        format!(
                            "both \"spacings\" and \"space directions\" given for axis {axis} (an axis with a direction has no separate spacing)"
                        ),
                    ));
                }
                *col = to_ras(spatial(v, frame, "space directions", d, err)?, negate);
            }
            (Axes::from_cols(cols), Some(d))
        }
        None => (
            Axes::diagonal(spacings.map(|s| if s.is_nan() { 1.0 } else { s })),
            lines.spacings,
        ),
    };
    if let (Some(line), Err(e)) = (source, axes.check()) {
        let field = if lines.directions.is_some() {
            "space directions"
        } else {
            "spacings"
        };
        return Err(err(
            line.number,
            format!(
                "{field} {:?}: the axis matrix {:?} {e}",
                line.value,
                axes.rows()
            ),
        ));
    }
    Ok(axes.with_origin(origin))
}

/// Three spacings: non-zero finite numbers or `nan` (unknown), as teem accepts them.
fn parse_spacings(value: &str) -> Option<[f64; 3]> {
    let words: Vec<&str> = value.split_whitespace().collect();
    if words.len() != 3 {
        return None;
    }
    let mut out = [0.0; 3];
    for (slot, w) in out.iter_mut().zip(words) {
        let v = w.parse::<f64>().ok()?;
        if v == 0.0 || v.is_infinite() {
            return None;
        }
        *slot = v;
    }
    Some(out)
}
