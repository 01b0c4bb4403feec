//! Opacity given ParaView's way, and transfer functions built from separate colour and
//! opacity curves.
//!
//! ParaView and 3D Slicer state a transfer function's opacity as `a` in [0, 1], the opacity of
//! a slab one *scalar opacity unit distance* `u` thick (world units; VTK's default is 1). Our
//! transfer function (docs/model.md) wants extinction `tau` per world unit instead. A slab of
//! thickness `u` at constant `tau` lets through `exp(-tau u)`, so `1 - a = exp(-tau u)`, i.e.
//!
//! ```text
//! tau = -ln(1 - a) / u        a = 1 - exp(-tau u)
//! ```
//!
//! `a = 0` gives `tau = 0`. `a = 1` (a fully opaque slab) would be infinite; it is clamped to
//! [`MAX_OPACITY`] `= 1 - 1e-6`, so `tau = ln(1e6) / u ~= 13.8 / u`: one unit distance lets
//! through a millionth.
//!
//! [`from_colour_and_opacity`] merges a colour curve and an opacity curve (as VTK keeps them,
//! each with its own control points) into one [`TransferFunction`]: its points are the union of
//! both curves' values, the colour and opacity there are each curve's linear interpolation
//! (clamped to the end values outside a curve, as VTK does), and the opacity is converted with
//! the formula above. Between points our extinction is linear where VTK's opacity is; the two
//! agree at every control point and differ slightly in between where the opacity is large.

use crate::transfer::{ControlPoint, TransferFunction};

/// The largest opacity used in the conversion: `a = 1` is taken as `1 - 1e-6`.
pub const MAX_OPACITY: f64 = 1.0 - 1e-6;

/// Extinction per world unit of opacity `a` per unit distance `u`: `-ln(1 - a) / u`, with `a`
/// clamped to `[0, MAX_OPACITY]`.
pub fn opacity_to_extinction(a: f64, unit_distance: f64) -> f64 {
    let a = a.clamp(0.0, MAX_OPACITY);
    // ln_1p keeps small opacities exact: -ln(1 - a) = -ln_1p(-a).
    -(-a).ln_1p() / unit_distance
}

/// Opacity per unit distance `u` of extinction `tau`: `1 - exp(-tau u)`.
pub fn extinction_to_opacity(tau: f64, unit_distance: f64) -> f64 {
    -(-tau * unit_distance).exp_m1()
}

/// Checks a scalar opacity unit distance: finite and positive.
pub fn check_unit_distance(u: f64) -> Result<(), crate::Error> {
    if u.is_finite() && u > 0.0 {
        Ok(())
    } else {
        Err(crate::Error::UnitDistance { value: u })
    }
}

/// Linear interpolation in a sorted curve of `(x, y)`, clamped to the end values outside.
fn interpolate<const N: usize>(curve: &[(f64, [f64; N])], x: f64) -> [f64; N] {
    let hi = curve.partition_point(|p| p.0 <= x);
    if hi == 0 {
        return curve[0].1;
    }
    if hi == curve.len() {
        return curve[hi - 1].1;
    }
    let (a, b) = (curve[hi - 1], curve[hi]);
    let w = (x - a.0) / (b.0 - a.0);
    std::array::from_fn(|i| a.1[i] + (b.1[i] - a.1[i]) * w)
}

/// Checks a curve: not empty, finite, values non-decreasing; repeated values keep the last
/// point (so a step is a single point). `what` names the curve in errors.
fn clean_curve<const N: usize>(
    curve: &[(f64, [f64; N])],
    what: &'static str,
) -> Result<Vec<(f64, [f64; N])>, crate::Error> {
    if curve.is_empty() {
        return Err(crate::Error::EmptyCurve { curve: what });
    }
    let mut out: Vec<(f64, [f64; N])> = Vec::with_capacity(curve.len());
    for (n, &(x, y)) in curve.iter().enumerate() {
        if !x.is_finite() || y.iter().any(|c| !c.is_finite()) {
            return Err(crate::Error::NonFiniteCurvePoint {
                curve: what,
                point: n + 1,
            });
        }
        match out.last_mut() {
            Some(last) if x < last.0 => {
                return Err(crate::Error::CurveDecreasing {
                    curve: what,
                    point: n + 1,
                    value: x,
                    previous: last.0,
                })
            }
            Some(last) if x == last.0 => *last = (x, y),
            _ => out.push((x, y)),
        }
    }
    Ok(out)
}

/// Merges a colour curve `(v, [r, g, b])` and an opacity curve `(v, a)` (opacity per
/// `unit_distance` world units, in [0, 1]) into one transfer function over the union of their
/// values (see the module doc).
pub fn from_colour_and_opacity(
    colours: &[(f64, [f64; 3])],
    opacities: &[(f64, f64)],
    unit_distance: f64,
) -> Result<TransferFunction, crate::Error> {
    check_unit_distance(unit_distance)?;
    let colours = clean_curve(colours, "colour")?;
    let opac: Vec<(f64, [f64; 1])> = opacities.iter().map(|&(x, a)| (x, [a])).collect();
    let opac = clean_curve(&opac, "opacity")?;
    if let Some((n, (_, [a]))) = opac
        .iter()
        .enumerate()
        .find(|(_, (_, [a]))| !(0.0..=1.0).contains(a))
    {
        return Err(crate::Error::CurveOpacity {
            point: n + 1,
            value: *a,
        });
    }
    let mut xs: Vec<f64> = colours
        .iter()
        .map(|p| p.0)
        .chain(opac.iter().map(|p| p.0))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let points = xs
        .into_iter()
        .map(|v| ControlPoint {
            v,
            rgb: interpolate(&colours, v).map(|c| c.clamp(0.0, 1.0)),
            tau: opacity_to_extinction(interpolate(&opac, v)[0], unit_distance),
        })
        .collect();
    TransferFunction::new(points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;

    #[test]
    fn opacity_and_extinction_round_trip() {
        for u in [0.25, 1.0, 3.0] {
            for a in [1e-9, 0.01, 0.3, 0.5, 0.9, 0.999] {
                let tau = opacity_to_extinction(a, u);
                let back = extinction_to_opacity(tau, u);
                assert!(
                    (back - a).abs() < 1e-12 * a.max(1e-3),
                    "a {a} u {u}: {back}"
                );
            }
        }
        // Closed forms: a = 1 - 1/e at u = 1 is tau = 1; a = 0.5 at u = 2 is ln 2 / 2.
        assert!((opacity_to_extinction(1.0 - (-1.0f64).exp(), 1.0) - 1.0).abs() < 1e-14);
        assert!((opacity_to_extinction(0.5, 2.0) - std::f64::consts::LN_2 / 2.0).abs() < 1e-15);
    }

    #[test]
    fn zero_and_full_opacity() {
        assert_eq!(opacity_to_extinction(0.0, 1.0), 0.0);
        assert_eq!(extinction_to_opacity(0.0, 1.0), 0.0);
        let full = opacity_to_extinction(1.0, 1.0);
        assert!(full.is_finite());
        assert!((full - 1e6f64.ln()).abs() < 1e-6, "{full}");
        assert!((opacity_to_extinction(1.0, 2.0) - full / 2.0).abs() < 1e-12);
        // Above 1 clamps like 1.
        assert_eq!(opacity_to_extinction(1.5, 1.0), full);
    }

    #[test]
    fn merging_takes_the_union_of_both_curves() {
        let tf = from_colour_and_opacity(
            &[(0.0, [0.0, 0.0, 0.0]), (10.0, [1.0, 0.5, 0.0])],
            &[(5.0, 0.0), (20.0, 0.5)],
            2.0,
        )
        .unwrap();
        let v: Vec<f64> = tf.points().iter().map(|p| p.v).collect();
        assert_eq!(v, vec![0.0, 5.0, 10.0, 20.0]);
        let p = tf.points();
        // Opacity clamps to its first value (0) below 5; colour to its last above 10.
        assert_eq!(p[0].tau, 0.0);
        assert_eq!(p[1].rgb, [0.5, 0.25, 0.0]);
        assert!((p[2].tau - opacity_to_extinction(1.0 / 6.0, 2.0)).abs() < 1e-15);
        assert_eq!(p[3].rgb, [1.0, 0.5, 0.0]);
        assert!((p[3].tau - std::f64::consts::LN_2 / 2.0).abs() < 1e-15);
    }

    #[test]
    fn merging_rejects_bad_curves() {
        let c = [(0.0, [0.0; 3])];
        let err = |c: &[(f64, [f64; 3])], o: &[(f64, f64)], u| {
            from_colour_and_opacity(c, o, u).unwrap_err()
        };
        let e = err(&c, &[], 1.0);
        assert_eq!(e, Error::EmptyCurve { curve: "opacity" });
        assert_eq!(e.to_string(), "the opacity curve has no points");
        let e = err(&c, &[(0.0, 1.2)], 1.0);
        assert_eq!(
            e,
            Error::CurveOpacity {
                point: 1,
                value: 1.2
            }
        );
        assert_eq!(
            e.to_string(),
            "opacity point 1: opacity 1.2 is outside [0, 1]"
        );
        let e = err(&c, &[(1.0, 0.2), (0.0, 0.1)], 1.0);
        assert!(matches!(
            e,
            Error::CurveDecreasing {
                curve: "opacity",
                point: 2,
                ..
            }
        ));
        assert_eq!(
            e.to_string(),
            "opacity point 2: values decrease (0 after 1)"
        );
        let e = err(&c, &[(0.0, 0.1)], 0.0);
        assert_eq!(e, Error::UnitDistance { value: 0.0 });
        assert_eq!(e.to_string(), "unit distance 0 must be finite and positive");
        let e = err(&[(f64::NAN, [0.0; 3])], &[(0.0, 0.1)], 1.0);
        assert_eq!(
            e,
            Error::NonFiniteCurvePoint {
                curve: "colour",
                point: 1
            }
        );
        assert_eq!(e.to_string(), "colour point 1: every number must be finite");
        // A repeated value keeps the last point.
        let tf = from_colour_and_opacity(&c, &[(0.0, 0.1), (0.0, 0.3)], 1.0).unwrap();
        assert_eq!(tf.points().len(), 1);
        assert!((tf.points()[0].tau - opacity_to_extinction(0.3, 1.0)).abs() < 1e-15);
    }
}
