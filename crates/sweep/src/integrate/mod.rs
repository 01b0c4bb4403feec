//! Segment integrators, the accuracy ladder of docs/model.md ("Integrators"), behind one
//! interface.
//!
//! A ray segment of length `l` runs from scalar `s_f` (front) to `s_b` (back); each integrator
//! returns that segment's premultiplied colour and opacity alone ([`Rgba`]), which the renderer
//! composites front to back with [`over`]. [`Average`] is Shirley–Tuchman, [`Linear`] the
//! closed form for extinction and colour linear along the segment (module [`linear`]),
//! [`Exact`] the same after splitting at transfer-function control points (exact for a scalar
//! linear along the segment), and `trilinear` is [`integrate_pieces`] over samples of the true
//! field. (Pattern: VTK's homogeneous / linear / partial pre-integration ray integrators.)

// (Defined before the integrators' modules, which use it.)
/// Implements [`EndValueIntegrator`] for an integrator that needs only the colour and
/// extinction at a segment's two ends: `$closed(length, c_f, tau_f, c_b, tau_b)` (its closed
/// form, in its own file) on the transfer function's values, on classified ends as they are,
/// and on the shaded end colours; `$lanes` is its lane kernel.
macro_rules! end_colour_integrator {
    ($ty:ty, $closed:path, $lanes:expr) => {
        impl $crate::integrate::EndValueIntegrator for $ty {
            fn segment(
                &self,
                tf: &$crate::transfer::TransferFunction,
                length: f64,
                s_front: f64,
                s_back: f64,
            ) -> $crate::integrate::Rgba {
                let (c_f, tau_f) = tf.eval(s_front);
                let (c_b, tau_b) = tf.eval(s_back);
                $closed(length, c_f, tau_f, c_b, tau_b)
            }

            #[inline]
            fn classified(
                &self,
                _tf: &$crate::transfer::TransferFunction,
                length: f64,
                f: &$crate::classified::TfEntry,
                b: &$crate::classified::TfEntry,
            ) -> $crate::integrate::Rgba {
                $closed(length, f.rgb, f.tau, b.rgb, b.tau)
            }

            fn shaded(
                &self,
                tf: &$crate::transfer::TransferFunction,
                length: f64,
                (s_f, sh_f): (f64, $crate::shading::Shade),
                (s_b, sh_b): (f64, $crate::shading::Shade),
            ) -> $crate::integrate::Rgba {
                let (c_f, tau_f) = sh_f.eval(tf, s_f);
                let (c_b, tau_b) = sh_b.eval(tf, s_b);
                $closed(length, c_f, tau_f, c_b, tau_b)
            }

            fn lanes(&self) -> $crate::traverse::simd::LaneIntegrator {
                $lanes
            }
        }
    };
}

mod average;
mod exact;
pub mod linear;
pub mod special;
pub mod thin;

pub use average::{average_segment, Average};
pub use exact::{exact_tinted, Exact};
pub use linear::Linear;

pub(crate) use crate::classified::TfEntry;
pub(crate) use crate::shading::Shade;
use crate::transfer::TransferFunction;
pub(crate) use crate::traverse::simd::LaneIntegrator;
use std::fmt;
use std::str::FromStr;

/// Premultiplied colour and opacity of one segment alone: `(L_r, L_g, L_b, alpha)`.
pub type Rgba = [f64; 4];

/// Which integrator of the ladder (docs/model.md; default `exact`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IntegratorKind {
    /// `average`: Shirley–Tuchman mean colour and mean extinction.
    Average,
    /// `linear`: extinction and colour linear between the segment's end values.
    Linear,
    /// `exact`: `linear` after splitting at every control point crossed.
    #[default]
    Exact,
    /// `trilinear`: `exact` on `subdivide` pieces with the true field at the cuts.
    Trilinear {
        /// Number of equal pieces per segment (at least 1).
        subdivide: u32,
    },
    /// `slices`, an approximation: `exact` between fewer crossings, those with the planes of
    /// the axis the view looks most along and with the leaves' boundary planes
    /// ([`crate::traverse`]'s `Crossings::Slices`); the scalar is taken linear across the
    /// planes of the other two axes that it skips.
    Slices {
        /// Keep every `step`-th plane of the dominant axis (1: all of them).
        step: u32,
    },
}

/// The default number of pieces for `trilinear` (`--subdivide`).
pub const DEFAULT_SUBDIVIDE: u32 = 4;

impl IntegratorKind {
    /// The command-line name: `average`, `linear`, `exact`, `trilinear` or `slices`.
    pub fn name(&self) -> &'static str {
        match self {
            IntegratorKind::Average => "average",
            IntegratorKind::Linear => "linear",
            IntegratorKind::Exact => "exact",
            IntegratorKind::Trilinear { .. } => "trilinear",
            IntegratorKind::Slices { .. } => "slices",
        }
    }

    /// All names, for messages.
    pub const NAMES: [&'static str; 5] = ["average", "linear", "exact", "trilinear", "slices"];

    /// This kind with the `trilinear` piece count replaced (other kinds are unchanged).
    pub fn with_subdivide(self, subdivide: u32) -> IntegratorKind {
        match self {
            IntegratorKind::Trilinear { .. } => IntegratorKind::Trilinear { subdivide },
            other => other,
        }
    }

    /// This kind with the `slices` step replaced (other kinds are unchanged).
    pub fn with_slice_step(self, step: u32) -> IntegratorKind {
        match self {
            IntegratorKind::Slices { .. } => IntegratorKind::Slices { step },
            other => other,
        }
    }

    /// The per-segment integrator for the kinds that work on end values alone (`trilinear`
    /// integrates each of its pieces with [`Exact`], see [`integrate_pieces`]; `slices` is
    /// `exact` between fewer crossings).
    pub fn segment_integrator(&self) -> &'static dyn EndValueIntegrator {
        match self {
            IntegratorKind::Average => &Average,
            IntegratorKind::Linear => &Linear,
            IntegratorKind::Exact
            | IntegratorKind::Trilinear { .. }
            | IntegratorKind::Slices { .. } => &Exact,
        }
    }
}

impl fmt::Display for IntegratorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for IntegratorKind {
    type Err = String;

    /// Parses a command-line name; `trilinear` gets [`DEFAULT_SUBDIVIDE`] pieces.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "average" => Ok(IntegratorKind::Average),
            "linear" => Ok(IntegratorKind::Linear),
            "exact" => Ok(IntegratorKind::Exact),
            "trilinear" => Ok(IntegratorKind::Trilinear {
                subdivide: DEFAULT_SUBDIVIDE,
            }),
            "slices" => Ok(IntegratorKind::Slices { step: 1 }),
            _ => Err(format!(
                "unknown integrator {s:?} (expected one of: {})",
                IntegratorKind::NAMES.join(", ")
            )),
        }
    }
}

/// One end-value integrator of the ladder (`average`, `linear`, `exact`; `slices` and
/// `trilinear` integrate with [`Exact`]): everything about it lives in its own file. In VTK's
/// terms (vtkUnstructuredGridVolumeRayIntegrator's Initialize / Integrate split) the renderer
/// prepares each crossing once, as a plain scalar, a classified entry (the transfer function
/// evaluated: [`TfEntry`]) or a shaded one, and the integrator integrates the segment between
/// two prepared ends in that form; the batch form, sixteen segments at a time in f32 lanes,
/// is the kernel [`Self::lanes`] names. Every form integrates the same model (the emission-absorption
/// integral of docs/model.md) and is tested against the plain one.
pub trait EndValueIntegrator: Sync {
    /// Premultiplied colour and opacity of a segment of `length` world units whose scalar
    /// goes from `s_front` to `s_back`.
    fn segment(&self, tf: &TransferFunction, length: f64, s_front: f64, s_back: f64) -> Rgba;

    /// [`Self::segment`] between classified ends (`length > 0`).
    fn classified(&self, tf: &TransferFunction, length: f64, f: &TfEntry, b: &TfEntry) -> Rgba;

    /// [`Self::segment`] with the shading of [`crate::shading`]: the shaded colour at the ends
    /// of every piece it integrates, the shading linear between the segment's ends.
    fn shaded(
        &self,
        tf: &TransferFunction,
        length: f64,
        front: (f64, Shade),
        back: (f64, Shade),
    ) -> Rgba;

    /// The batch form: which kernel of the f32 lanes ([`crate::traverse::simd`]) integrates
    /// sixteen segments at a time as this integrator does.
    fn lanes(&self) -> LaneIntegrator;
}

/// `x > 0`, false for NaN: the guard for lengths and extinctions that carry no light.
#[inline]
pub(crate) fn positive(x: f64) -> bool {
    x > 0.0
}

/// How the colours at a piece's ends are formed from the transfer function's colour there:
/// the one hook by which shading (shading.rs) reuses [`exact_tinted`] and [`integrate_pieces`].
pub trait Tint: Copy {
    /// The tint a fraction `w` of the way from `front` to `back` (linear along the segment).
    fn lerp(front: Self, back: Self, w: f64) -> Self;
    /// The colour to integrate where the transfer function's colour is `c`.
    fn apply(&self, c: [f64; 3]) -> [f64; 3];
}

/// No tint: the transfer function's colour as it is (the unshaded integrators).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Untinted;

impl Tint for Untinted {
    #[inline(always)]
    fn lerp(_: Self, _: Self, _: f64) -> Self {
        Untinted
    }

    #[inline(always)]
    fn apply(&self, c: [f64; 3]) -> [f64; 3] {
        c
    }
}

/// A sample at a cut of [`integrate_pieces`]: a plain scalar, or a `(scalar, tint)` pair.
pub trait TintedValue: Copy {
    /// The tint that goes with the scalar.
    type Tint: Tint;
    /// The scalar and its tint.
    fn value_and_tint(self) -> (f64, Self::Tint);
}

impl TintedValue for f64 {
    type Tint = Untinted;

    #[inline(always)]
    fn value_and_tint(self) -> (f64, Untinted) {
        (self, Untinted)
    }
}

impl<T: Tint> TintedValue for (f64, T) {
    type Tint = T;

    #[inline(always)]
    fn value_and_tint(self) -> (f64, T) {
        self
    }
}

/// A reference integrates as what it points to (so `&dyn EndValueIntegrator` is one).
impl<I: EndValueIntegrator + ?Sized> EndValueIntegrator for &I {
    #[inline]
    fn segment(&self, tf: &TransferFunction, length: f64, s_front: f64, s_back: f64) -> Rgba {
        (**self).segment(tf, length, s_front, s_back)
    }

    #[inline]
    fn classified(&self, tf: &TransferFunction, length: f64, f: &TfEntry, b: &TfEntry) -> Rgba {
        (**self).classified(tf, length, f, b)
    }

    #[inline]
    fn shaded(
        &self,
        tf: &TransferFunction,
        length: f64,
        front: (f64, Shade),
        back: (f64, Shade),
    ) -> Rgba {
        (**self).shaded(tf, length, front, back)
    }

    fn lanes(&self) -> LaneIntegrator {
        (**self).lanes()
    }
}

/// `x.clamp(lo, hi)` for `lo <= hi` (NaN `x` stays NaN, as with `f64::clamp`) without its
/// `lo <= hi` assertion, which costs a branch in the per-segment hot path.
#[inline]
pub(crate) fn clamp_between(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// Front-to-back "over" (Porter–Duff, premultiplied): `acc = acc + (1 - acc.alpha) * seg`,
/// in f64 (the integrators) or f32 (partial images and cluster messages).
#[inline]
pub fn over<T>(acc: &mut [T; 4], seg: [T; 4])
where
    T: Copy
        + From<f32>
        + std::ops::Sub<Output = T>
        + std::ops::Mul<Output = T>
        + std::ops::AddAssign,
{
    let t = T::from(1.0) - acc[3];
    for (a, s) in acc.iter_mut().zip(seg) {
        *a += t * s;
    }
}

/// Integrates a segment of `length` from `N + 1` equally spaced samples `values` of the true
/// field (first = front, last = back; plain scalars, or `(scalar, tint)` pairs): each of the
/// `N` pieces with [`Exact`] ([`exact_tinted`]), composited front to back. With fewer than 2
/// values the segment is empty.
pub fn integrate_pieces<V: TintedValue>(tf: &TransferFunction, length: f64, values: &[V]) -> Rgba {
    let mut acc = [0.0; 4];
    if values.len() < 2 {
        return acc;
    }
    let piece = length / (values.len() - 1) as f64;
    for w in values.windows(2) {
        let seg = exact_tinted(tf, piece, w[0].value_and_tint(), w[1].value_and_tint());
        over(&mut acc, seg);
        if acc[3] >= 1.0 {
            break;
        }
    }
    acc
}

#[cfg(test)]
mod tests;
