//! The transfer function: piecewise-linear colour and extinction over the scalar (docs/model.md).

use crate::Error;

/// One control point: scalar value, colour in [0, 1], extinction per world unit (>= 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlPoint {
    /// Scalar value.
    pub v: f64,
    /// Colour (r, g, b) in [0, 1].
    pub rgb: [f64; 3],
    /// Extinction coefficient per world unit.
    pub tau: f64,
}

/// Control points sorted by strictly increasing value; linear between them, zero outside.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    points: Vec<ControlPoint>,
}

impl TransferFunction {
    /// Checks and wraps control points: at least one, finite, values strictly increasing,
    /// colours in [0, 1], extinction >= 0. Errors say which point (numbered from 1) is wrong.
    pub fn new(points: Vec<ControlPoint>) -> Result<TransferFunction, Error> {
        if points.is_empty() {
            return Err(Error::NoControlPoints);
        }
        for (n, p) in points.iter().enumerate() {
            let point = n + 1;
            if !p.v.is_finite() || !p.tau.is_finite() || p.rgb.iter().any(|c| !c.is_finite()) {
                return Err(Error::NonFinitePoint { point });
            }
            if let Some(&value) = p.rgb.iter().find(|c| !(0.0..=1.0).contains(*c)) {
                return Err(Error::ColourOutOfRange { point, value });
            }
            if p.tau < 0.0 {
                return Err(Error::NegativeExtinction {
                    point,
                    value: p.tau,
                });
            }
            if n > 0 && p.v <= points[n - 1].v {
                return Err(Error::NotIncreasing {
                    point,
                    value: p.v,
                    previous: points[n - 1].v,
                });
            }
        }
        Ok(TransferFunction { points })
    }

    /// The control points, sorted by increasing value.
    pub fn points(&self) -> &[ControlPoint] {
        &self.points
    }

    /// Colour and extinction at scalar `v`: linear between control points, zero outside
    /// `[first.v, last.v]` (docs/model.md).
    pub fn eval(&self, v: f64) -> ([f64; 3], f64) {
        self.eval_located(v, self.upper_index(v))
    }

    /// The number of control points with value `<= v` (the index of the first point above
    /// `v`; 0 for NaN): a linear scan for short functions, a binary search for long ones.
    #[inline]
    pub fn upper_index(&self, v: f64) -> usize {
        let pts = &self.points;
        if pts.len() <= 8 {
            // Values increase strictly, so the points <= v are a prefix: count them all
            // without an early exit (no unpredictable branch).
            pts.iter().map(|p| usize::from(p.v <= v)).sum()
        } else {
            pts.partition_point(|p| p.v <= v)
        }
    }

    /// [`TransferFunction::eval`] at `v` given `hi = self.upper_index(v)` (so callers that
    /// need the index too locate `v` once).
    #[inline]
    pub fn eval_located(&self, v: f64, hi: usize) -> ([f64; 3], f64) {
        let pts = &self.points;
        let (first, last) = (pts[0], pts[pts.len() - 1]);
        // `!(a <= b)` also sends NaN to the zero branch.
        if !(v >= first.v && v <= last.v) {
            return ([0.0; 3], 0.0);
        }
        // hi is the index of the first point with value > v (at least 1 since v >= first.v).
        if hi >= pts.len() {
            return (last.rgb, last.tau);
        }
        let (a, b) = (pts[hi - 1], pts[hi]);
        let w = (v - a.v) / (b.v - a.v);
        let lerp = |x: f64, y: f64| x + (y - x) * w;
        (
            [
                lerp(a.rgb[0], b.rgb[0]),
                lerp(a.rgb[1], b.rgb[1]),
                lerp(a.rgb[2], b.rgb[2]),
            ],
            lerp(a.tau, b.tau),
        )
    }

    /// True when the extinction is zero everywhere on `[lo, hi]` (either order), so that
    /// nothing is emitted or absorbed for scalars in that range and it can be skipped.
    pub fn is_zero_on(&self, lo: f64, hi: f64) -> bool {
        self.vanishes_on(lo, hi, |_, tau| tau == 0.0)
    }

    /// True when the colour is black everywhere on `[lo, hi]` (either order): a `mip`,
    /// `minip` or `mean` image, which shows the colour and not the extinction, is black there.
    pub fn is_black_on(&self, lo: f64, hi: f64) -> bool {
        self.vanishes_on(lo, hi, |rgb, _| rgb.iter().all(|&c| c == 0.0))
    }

    /// Whether `zero(rgb, tau)` holds everywhere on `[lo, hi]`: colour and extinction are
    /// piecewise linear in v, so a property that holds on a segment where it holds at both
    /// ends (as "this component is zero" does) holds on `[lo, hi]` iff it holds at both ends
    /// and at every control point strictly between them.
    fn vanishes_on(&self, lo: f64, hi: f64, zero: impl Fn([f64; 3], f64) -> bool) -> bool {
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        let at = |v: f64| {
            let (rgb, tau) = self.eval(v);
            zero(rgb, tau)
        };
        at(lo)
            && at(hi)
            && self
                .points
                .iter()
                .filter(|p| p.v > lo && p.v < hi)
                .all(|p| zero(p.rgb, p.tau))
    }

    /// The largest extinction of any control point (the largest anywhere).
    pub fn max_tau(&self) -> f64 {
        self.points.iter().fold(0.0, |m, p| m.max(p.tau))
    }

    /// Values of the control points lying strictly between `a` and `b` (either order),
    /// in the order met going from `a` to `b`.
    pub fn points_between(&self, a: f64, b: f64) -> impl Iterator<Item = f64> + '_ {
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        let start = self.points.partition_point(|p| p.v <= lo);
        let end = self.points.partition_point(|p| p.v < hi);
        let range = &self.points[start..end.max(start)];
        let forward = a <= b;
        let n = range.len();
        (0..n).map(move |i| {
            if forward {
                range[i].v
            } else {
                range[n - 1 - i].v
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cp(v: f64, rgb: [f64; 3], tau: f64) -> ControlPoint {
        ControlPoint { v, rgb, tau }
    }

    fn three() -> TransferFunction {
        TransferFunction::new(vec![
            cp(40.0, [0.0; 3], 0.0),
            cp(60.0, [1.0, 0.6, 0.2], 0.08),
            cp(80.0, [1.0; 3], 0.0),
        ])
        .unwrap()
    }

    #[test]
    fn eval_is_linear_between_points_and_zero_outside() {
        let tf = three();
        let (c, tau) = tf.eval(50.0);
        assert_eq!(c, [0.5, 0.3, 0.1]);
        assert!((tau - 0.04).abs() < 1e-15);
        assert_eq!(tf.eval(60.0), ([1.0, 0.6, 0.2], 0.08));
        assert_eq!(tf.eval(80.0), ([1.0; 3], 0.0));
        assert_eq!(tf.eval(39.999), ([0.0; 3], 0.0));
        assert_eq!(tf.eval(80.001), ([0.0; 3], 0.0));
        assert_eq!(tf.eval(f64::NAN), ([0.0; 3], 0.0));
        let one = TransferFunction::new(vec![cp(5.0, [1.0; 3], 2.0)]).unwrap();
        assert_eq!(one.eval(5.0), ([1.0; 3], 2.0));
        assert_eq!(one.eval(5.1).1, 0.0);
    }

    #[test]
    fn new_rejects_bad_points_naming_them() {
        let err = |pts: Vec<ControlPoint>| TransferFunction::new(pts).unwrap_err().to_string();
        assert!(err(vec![]).contains("at least one"));
        let typed = TransferFunction::new(vec![cp(1.0, [0.0, 1.5, 0.0], 0.0)]).unwrap_err();
        assert_eq!(
            typed,
            Error::ColourOutOfRange {
                point: 1,
                value: 1.5
            }
        );
        let e = err(vec![
            cp(1.0, [0.0; 3], 0.0),
            cp(7.0, [0.0; 3], 0.0),
            cp(5.0, [0.0; 3], 0.0),
        ]);
        assert_eq!(
            e,
            "control point 3: values not strictly increasing (5 after 7)"
        );
        assert!(err(vec![cp(1.0, [0.0; 3], 0.0), cp(1.0, [0.0; 3], 0.0)]).contains("point 2"));
        assert!(err(vec![cp(1.0, [0.0, 1.5, 0.0], 0.0)]).contains("outside [0, 1]"));
        assert!(err(vec![cp(1.0, [0.0; 3], -0.1)]).contains("negative"));
        assert!(err(vec![cp(f64::NAN, [0.0; 3], 0.0)]).contains("finite"));
        assert!(err(vec![cp(1.0, [0.0; 3], f64::INFINITY)]).contains("finite"));
    }

    #[test]
    fn is_black_on_looks_at_the_colour_not_the_extinction() {
        // Black with extinction up to 40, white from 60: the colour ramps between.
        let tf = TransferFunction::new(vec![
            cp(0.0, [0.0; 3], 1.0),
            cp(40.0, [0.0; 3], 1.0),
            cp(60.0, [1.0; 3], 0.0),
        ])
        .unwrap();
        assert!(tf.is_black_on(0.0, 40.0));
        assert!(tf.is_black_on(40.0, 0.0));
        assert!(!tf.is_black_on(0.0, 40.5));
        assert!(!tf.is_zero_on(0.0, 40.0));
        // Outside the points the colour is black, inside a white point is not.
        assert!(tf.is_black_on(70.0, 90.0));
        assert!(!tf.is_black_on(30.0, 90.0));
    }

    #[test]
    fn is_zero_on_finds_every_emitting_stretch() {
        let tf = three();
        assert!(tf.is_zero_on(0.0, 40.0));
        assert!(tf.is_zero_on(80.0, 100.0));
        assert!(tf.is_zero_on(100.0, 80.0));
        assert!(!tf.is_zero_on(0.0, 100.0));
        assert!(!tf.is_zero_on(40.0, 40.5));
        assert!(!tf.is_zero_on(79.0, 90.0));
        assert!(!tf.is_zero_on(59.0, 61.0));
        // A zero stretch in the middle, between two zero-extinction points.
        let gap = TransferFunction::new(vec![
            cp(0.0, [1.0; 3], 1.0),
            cp(1.0, [1.0; 3], 0.0),
            cp(2.0, [1.0; 3], 0.0),
            cp(3.0, [1.0; 3], 1.0),
        ])
        .unwrap();
        assert!(gap.is_zero_on(1.0, 2.0));
        assert!(!gap.is_zero_on(0.9, 2.0));
        assert!(!gap.is_zero_on(1.0, 2.1));
        // A positive point at the very end of the range makes the range end count.
        let edge =
            TransferFunction::new(vec![cp(0.0, [1.0; 3], 0.0), cp(1.0, [1.0; 3], 3.0)]).unwrap();
        assert!(!edge.is_zero_on(1.0, 5.0));
        assert!(edge.is_zero_on(1.0 + 1e-9, 5.0));
    }

    #[test]
    fn upper_index_agrees_with_a_binary_search_for_short_and_long_functions() {
        let long = TransferFunction::new(
            (0..20)
                .map(|i| cp(i as f64 * 3.0, [0.5; 3], (i % 3) as f64))
                .collect(),
        )
        .unwrap();
        for tf in [three(), long] {
            for i in -10..200 {
                let v = i as f64 * 0.5 - 2.0;
                let want = tf.points().partition_point(|p| p.v <= v);
                assert_eq!(tf.upper_index(v), want, "v {v}");
                assert_eq!(tf.eval_located(v, want), tf.eval(v));
            }
            assert_eq!(tf.upper_index(f64::NAN), 0);
        }
    }

    #[test]
    fn max_tau_and_points_between() {
        let tf = three();
        assert_eq!(tf.max_tau(), 0.08);
        assert_eq!(
            tf.points_between(30.0, 90.0).collect::<Vec<_>>(),
            vec![40.0, 60.0, 80.0]
        );
        assert_eq!(
            tf.points_between(90.0, 30.0).collect::<Vec<_>>(),
            vec![80.0, 60.0, 40.0]
        );
        assert_eq!(
            tf.points_between(40.0, 80.0).collect::<Vec<_>>(),
            vec![60.0]
        );
        assert_eq!(tf.points_between(60.0, 60.0).count(), 0);
        assert_eq!(tf.points_between(41.0, 59.0).count(), 0);
    }
}
