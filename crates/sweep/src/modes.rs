//! Render modes (`[render] mode`, `--mode`): emission-absorption compositing, or one statistic
//! `m` of the field along each ray (its largest value, smallest value or mean) shown as the
//! transfer function's colour `c(m)` at full opacity.
//!
//! A non-composite pixel accumulates a partial state in its [`Rgba`] slot, built from the
//! segments between consecutive face crossings under the integrator's own field model
//! ([`SegmentField`]): linear between the two face values for `average`, `linear` and
//! `exact`, piecewise linear through the cuts of `trilinear N`. States combine in any order
//! (max, min, or sums), so tiles, leaves and ranks may deliver them as they come, and
//! [`RenderMode::finish`] turns a state into a colour once, at the end:
//!
//! - `mip` / `minip`: `[m, 0, 0, seen]`, `m` the largest / smallest value so far and `seen`
//!   1 once a segment of positive length was met (0: the ray missed, so far);
//! - `mean`: `[integral, length, 0, 0]`, the integral of the field over the segments met and
//!   their total length, so that `m = integral / length` is the length-weighted mean.

use crate::integrate::{over, Rgba};
use crate::lists::{Entry, SegmentFn};
use crate::segments::FieldCuts;
use crate::transfer::TransferFunction;
use std::fmt;
use std::str::FromStr;

/// What a pixel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RenderMode {
    /// Emission-absorption compositing (the default).
    #[default]
    Composite,
    /// Maximum intensity projection: the colour of the largest value on the ray.
    Mip,
    /// Minimum intensity projection: the colour of the smallest value on the ray.
    Minip,
    /// The colour of the ray's length-weighted mean value.
    Mean,
}

impl RenderMode {
    /// All names, for messages.
    pub const NAMES: [&'static str; 4] = ["composite", "mip", "minip", "mean"];

    /// The scene / command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            RenderMode::Composite => "composite",
            RenderMode::Mip => "mip",
            RenderMode::Minip => "minip",
            RenderMode::Mean => "mean",
        }
    }

    /// True for emission-absorption compositing.
    #[inline]
    pub fn is_composite(self) -> bool {
        self == RenderMode::Composite
    }

    /// The state of one segment alone whose field is `field`.
    #[inline]
    pub fn segment_state(self, field: SegmentField) -> Rgba {
        // `length > 0` is false for NaN too: nothing was met.
        if field.length.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return [0.0; 4];
        }
        match self {
            RenderMode::Mip => [field.max, 0.0, 0.0, 1.0],
            RenderMode::Minip => [field.min, 0.0, 0.0, 1.0],
            RenderMode::Mean => [field.integral, field.length, 0.0, 0.0],
            // Not used for compositing (segments integrate colour there).
            RenderMode::Composite => [0.0; 4],
        }
    }

    /// Combines the state (or, compositing, the colour) `part` into `acc`: `over` with
    /// `part` behind for [`RenderMode::Composite`], otherwise order-independent.
    #[inline]
    pub fn combine(self, acc: &mut Rgba, part: Rgba) {
        match self {
            RenderMode::Composite => over(acc, part),
            RenderMode::Mip => {
                if part[3] > 0.0 && (acc[3] == 0.0 || part[0] > acc[0]) {
                    *acc = [part[0], 0.0, 0.0, 1.0];
                }
            }
            RenderMode::Minip => {
                if part[3] > 0.0 && (acc[3] == 0.0 || part[0] < acc[0]) {
                    *acc = [part[0], 0.0, 0.0, 1.0];
                }
            }
            RenderMode::Mean => {
                acc[0] += part[0];
                acc[1] += part[1];
            }
        }
    }

    /// [`RenderMode::combine`] on f32 pixels (partial images, cluster messages).
    pub fn combine_f32(self, acc: &mut [f32; 4], part: &[f32; 4]) {
        let mut a = acc.map(f64::from);
        self.combine(&mut a, part.map(f64::from));
        *acc = a.map(|v| v as f32);
    }

    /// The pixel of a finished state: `(c(m), 1)`, or `(0, 0, 0, 0)` where the ray met
    /// nothing; a composited colour is returned as it is.
    pub fn finish(self, tf: &TransferFunction, state: Rgba) -> Rgba {
        let m = match self {
            RenderMode::Composite => return state,
            RenderMode::Mip | RenderMode::Minip if state[3] > 0.0 => state[0],
            RenderMode::Mean if state[1] > 0.0 => state[0] / state[1],
            _ => return [0.0; 4],
        };
        let c = tf.eval(m).0;
        [c[0], c[1], c[2], 1.0]
    }

    /// Whether a pixel holding `state` is unchanged by any field value in `[lo, hi]`: a
    /// `mip` pixel whose maximum is at least `hi`, a `minip` pixel whose minimum is at most
    /// `lo` (never for the other modes).
    #[inline]
    pub fn settled(self, state: &Rgba, lo: f64, hi: f64) -> bool {
        match self {
            RenderMode::Mip => state[3] > 0.0 && state[0] >= hi,
            RenderMode::Minip => state[3] > 0.0 && state[0] <= lo,
            _ => false,
        }
    }
}

impl fmt::Display for RenderMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for RenderMode {
    type Err = String;

    /// Parses `composite`, `mip`, `minip` or `mean`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "composite" => Ok(RenderMode::Composite),
            "mip" => Ok(RenderMode::Mip),
            "minip" => Ok(RenderMode::Minip),
            "mean" => Ok(RenderMode::Mean),
            _ => Err(format!(
                "unknown mode {s:?} (expected one of: {})",
                RenderMode::NAMES.join(", ")
            )),
        }
    }
}

/// The field along one segment under an integrator's field model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentField {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Integral of the field over the segment (value times world length).
    pub integral: f64,
    /// Length in world units.
    pub length: f64,
}

impl SegmentField {
    /// A field linear from `front` to `back` over `length`: the extremes are the end values
    /// and the integral is the trapezoid `length (front + back) / 2` (exact for a line).
    #[inline]
    pub fn linear(length: f64, front: f64, back: f64) -> SegmentField {
        SegmentField {
            min: front.min(back),
            max: front.max(back),
            integral: 0.5 * length * (front + back),
            length,
        }
    }

    /// A field piecewise linear through `values` equally spaced over `length` (first =
    /// front, last = back; at least 2): extremes over the values, integral the sum of the
    /// pieces' trapezoids.
    pub fn pieces(length: f64, values: &[f64]) -> SegmentField {
        let piece = length / (values.len().max(2) - 1) as f64;
        let (mut min, mut max, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for w in values.windows(2) {
            sum += 0.5 * (w[0] + w[1]);
        }
        for &v in values {
            (min, max) = (min.min(v), max.max(v));
        }
        SegmentField {
            min,
            max,
            integral: sum * piece,
            length,
        }
    }
}

/// A mode's segments for `average`, `linear` and `exact`: the field linear between the two
/// face values.
#[derive(Debug, Clone, Copy)]
pub struct ModeLinear {
    /// The mode (not [`RenderMode::Composite`]).
    pub mode: RenderMode,
}

impl SegmentFn for ModeLinear {
    #[inline]
    fn segment(&mut self, _px: u32, _py: u32, front: Entry, back: Entry) -> Rgba {
        let length = back.depth - front.depth;
        self.mode
            .segment_state(SegmentField::linear(length, front.value, back.value))
    }

    #[inline]
    fn accumulate(&mut self, px: u32, py: u32, front: Entry, back: Entry, acc: &mut Rgba) -> bool {
        let s = self.segment(px, py, front, back);
        self.mode.combine(acc, s);
        true
    }
}

/// A mode's segments for `trilinear`: the field piecewise linear through the true trilinear
/// field at the segment's `pieces - 1` interior cuts (the cuts `trilinear` composites with).
pub struct ModeTrilinear<'a> {
    /// The mode (not [`RenderMode::Composite`]).
    pub mode: RenderMode,
    /// The segment's cuts.
    pub cuts: FieldCuts<'a>,
}

impl SegmentFn for ModeTrilinear<'_> {
    fn segment(&mut self, px: u32, py: u32, front: Entry, back: Entry) -> Rgba {
        match self.cuts.fill(px, py, front, back) {
            Some(length) => self
                .mode
                .segment_state(SegmentField::pieces(length, &self.cuts.values)),
            None => [0.0; 4],
        }
    }

    #[inline]
    fn accumulate(&mut self, px: u32, py: u32, front: Entry, back: Entry, acc: &mut Rgba) -> bool {
        let s = self.segment(px, py, front, back);
        self.mode.combine(acc, s);
        true
    }
}

#[cfg(test)]
#[path = "modes_tests.rs"]
mod render_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::ControlPoint;

    fn grey() -> TransferFunction {
        TransferFunction::new(vec![
            ControlPoint {
                v: 0.0,
                rgb: [0.0; 3],
                tau: 0.0,
            },
            ControlPoint {
                v: 10.0,
                rgb: [1.0, 0.5, 0.25],
                tau: 1.0,
            },
        ])
        .unwrap()
    }

    #[test]
    fn names_round_trip_and_unknown_names_are_refused() {
        for n in RenderMode::NAMES {
            assert_eq!(n.parse::<RenderMode>().unwrap().name(), n);
        }
        let e = "maximum".parse::<RenderMode>().unwrap_err();
        assert!(e.contains("unknown mode") && e.contains("mip"), "{e}");
    }

    #[test]
    fn states_combine_in_any_order_to_the_same_result() {
        let fields = [
            SegmentField::linear(1.0, 2.0, 4.0),
            SegmentField::linear(0.5, 7.0, 1.0),
            SegmentField::linear(2.0, 3.0, 3.0),
            SegmentField::linear(0.0, 9.0, 9.0), // zero length: ignored
        ];
        for mode in [RenderMode::Mip, RenderMode::Minip, RenderMode::Mean] {
            let states: Vec<Rgba> = fields.iter().map(|f| mode.segment_state(*f)).collect();
            let mut fwd = [0.0; 4];
            states.iter().for_each(|s| mode.combine(&mut fwd, *s));
            let mut back = [0.0; 4];
            states
                .iter()
                .rev()
                .for_each(|s| mode.combine(&mut back, *s));
            assert_eq!(fwd, back, "{mode}");
            let tf = grey();
            let m = match mode {
                RenderMode::Mip => 7.0,
                RenderMode::Minip => 1.0,
                // (1 * 3 + 0.5 * 4 + 2 * 3) / 3.5
                _ => 11.0 / 3.5,
            };
            let px = mode.finish(&tf, fwd);
            let c = tf.eval(m).0;
            for ch in 0..3 {
                assert!((px[ch] - c[ch]).abs() < 1e-12, "{mode}: {px:?} vs {m}");
            }
            assert_eq!(px[3], 1.0);
            // Nothing met: transparent.
            assert_eq!(mode.finish(&tf, [0.0; 4]), [0.0; 4]);
        }
    }

    #[test]
    fn pieces_integrate_a_piecewise_linear_field() {
        // 0 -> 2 -> 1 over length 4 (two pieces of 2): integral 2 * 1 + 2 * 1.5 = 5.
        let f = SegmentField::pieces(4.0, &[0.0, 2.0, 1.0]);
        assert_eq!((f.min, f.max, f.integral, f.length), (0.0, 2.0, 5.0, 4.0));
        let l = SegmentField::linear(3.0, 1.0, 5.0);
        assert_eq!((l.min, l.max, l.integral), (1.0, 5.0, 9.0));
    }

    #[test]
    fn settled_pixels_ignore_leaves_that_cannot_change_them() {
        let s = RenderMode::Mip.segment_state(SegmentField::linear(1.0, 3.0, 5.0));
        assert!(RenderMode::Mip.settled(&s, 0.0, 5.0));
        assert!(!RenderMode::Mip.settled(&s, 0.0, 5.5));
        assert!(
            !RenderMode::Mip.settled(&[0.0; 4], -1.0, -0.5),
            "unseen pixel"
        );
        let s = RenderMode::Minip.segment_state(SegmentField::linear(1.0, 3.0, 5.0));
        assert!(RenderMode::Minip.settled(&s, 3.0, 9.0));
        assert!(!RenderMode::Minip.settled(&s, 2.0, 9.0));
        assert!(!RenderMode::Mean.settled(&s, 0.0, 0.0));
    }

    use crate::scene::test_scenes::{scene, scene_err};

    #[test]
    fn mode_key_parses_and_rejects_unknown_names() {
        assert_eq!(scene("").mode, RenderMode::Composite);
        for (name, mode) in [
            ("mip", RenderMode::Mip),
            ("minip", RenderMode::Minip),
            ("mean", RenderMode::Mean),
        ] {
            let s = scene(&format!("[render]\nmode = \"{name}\"\n"));
            assert_eq!(s.mode, mode);
        }
        let e = scene_err("[render]\nmode = \"max\"\n");
        assert!(
            e.contains("[render] mode") && e.contains("unknown mode"),
            "{e}"
        );
    }
}
