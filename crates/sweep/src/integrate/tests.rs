//! Tests of the segment integrators against an independent fine-step quadrature of the
//! emission-absorption integral, closed forms for constant media, and invariants.

use super::linear::{linear_segment, linear_weights};
use super::*;
use crate::transfer::{ControlPoint, TransferFunction};
use proptest::prelude::*;

fn cp(v: f64, rgb: [f64; 3], tau: f64) -> ControlPoint {
    ControlPoint { v, rgb, tau }
}

/// Classic RK4 on `dT/dt = -tau T`, `dL/dt = c tau T` over `[0, l]` with `n` steps, for
/// colour and extinction given as functions of `t`. Returns `(L_r, L_g, L_b, 1 - T(l))`.
fn rk4(col_tau: &dyn Fn(f64) -> ([f64; 3], f64), t0: f64, t1: f64, n: usize, state: &mut [f64; 4]) {
    let h = (t1 - t0) / n as f64;
    // state = (T, L_r, L_g, L_b)
    let f = |t: f64, y: &[f64; 4]| -> [f64; 4] {
        let (c, tau) = col_tau(t);
        [
            -tau * y[0],
            c[0] * tau * y[0],
            c[1] * tau * y[0],
            c[2] * tau * y[0],
        ]
    };
    for i in 0..n {
        let t = t0 + i as f64 * h;
        let add = |y: &[f64; 4], k: &[f64; 4], w: f64| -> [f64; 4] {
            std::array::from_fn(|m| y[m] + w * k[m])
        };
        let k1 = f(t, state);
        let k2 = f(t + 0.5 * h, &add(state, &k1, 0.5 * h));
        let k3 = f(t + 0.5 * h, &add(state, &k2, 0.5 * h));
        let k4 = f(t + h, &add(state, &k3, h));
        for m in 0..4 {
            state[m] += h / 6.0 * (k1[m] + 2.0 * k2[m] + 2.0 * k3[m] + k4[m]);
        }
    }
}

/// The pieces of `[0, l]` between the break points inside it, in order.
fn pieces(l: f64, breaks: &[f64]) -> Vec<(f64, f64)> {
    let mut cuts: Vec<f64> = breaks
        .iter()
        .copied()
        .filter(|&t| t > 0.0 && t < l)
        .collect();
    cuts.push(l);
    cuts.sort_by(f64::total_cmp);
    let starts = std::iter::once(0.0).chain(cuts.clone());
    starts.zip(cuts).collect()
}

/// `(L_r, L_g, L_b, alpha)` of the RK4 state `(T, L_r, L_g, L_b)`.
fn emitted(state: [f64; 4]) -> Rgba {
    [state[1], state[2], state[3], 1.0 - state[0]]
}

/// Quadrature over `[0, l]` split at the given break points `t` (where the integrand has
/// kinks or jumps), `n` RK4 steps per piece.
fn quadrature(col_tau: &dyn Fn(f64) -> ([f64; 3], f64), l: f64, breaks: &[f64], n: usize) -> Rgba {
    let mut state = [1.0, 0.0, 0.0, 0.0];
    for (a, b) in pieces(l, breaks) {
        // Sample strictly inside each piece (RK4 evaluates the ends too, so nudge them in
        // for jumps: evaluate at the piece's own one-sided limits).
        let inner = |t: f64| col_tau(t.clamp(a + (b - a) * 1e-13, b - (b - a) * 1e-13));
        rk4(&inner, a, b, n, &mut state);
    }
    emitted(state)
}

/// Quadrature of a linear segment (colour and extinction linear in t between end values).
fn quad_linear(l: f64, c_f: [f64; 3], tau_f: f64, c_b: [f64; 3], tau_b: f64) -> Rgba {
    let ct = |t: f64| {
        let w = t / l;
        (
            std::array::from_fn(|i| c_f[i] + (c_b[i] - c_f[i]) * w),
            tau_f + (tau_b - tau_f) * w,
        )
    };
    quadrature(&ct, l, &[], 100_000)
}

/// Quadrature of the transfer function along a linear scalar from `s_f` to `s_b`.
///
/// The segment is cut where the scalar passes a control point, and on each piece the
/// colour and extinction are the linear function of the one transfer-function interval the
/// piece lies in (zero outside the points), taken from the piece's midpoint. So a jump at
/// a piece's end is its one-sided limit, however the scalar rounds there: evaluating the
/// transfer function itself at a nudged end point can land on the far side of a control
/// point (a scalar ulp is wider than the nudge) and gave a first-order error of ~1e-8.
fn quad_tf(tf: &TransferFunction, l: f64, s_f: f64, s_b: f64) -> Rgba {
    let scalar = |t: f64| s_f + (s_b - s_f) * t / l;
    let breaks: Vec<f64> = if s_f == s_b {
        vec![]
    } else {
        tf.points()
            .iter()
            .map(|p| l * (p.v - s_f) / (s_b - s_f))
            .collect()
    };
    let pts = tf.points();
    let mut state = [1.0, 0.0, 0.0, 0.0];
    for (t0, t1) in pieces(l, &breaks) {
        let mid = scalar(0.5 * (t0 + t1));
        let hi = pts.partition_point(|p| p.v <= mid);
        let piece: Box<dyn Fn(f64) -> ([f64; 3], f64)> = if hi == 0 || mid > pts[pts.len() - 1].v {
            Box::new(|_| ([0.0; 3], 0.0))
        } else if hi == pts.len() {
            // Exactly at the last point (a zero-length scalar range): its value.
            let last = pts[pts.len() - 1];
            Box::new(move |_| (last.rgb, last.tau))
        } else {
            let (a, b) = (pts[hi - 1], pts[hi]);
            Box::new(move |t: f64| {
                let w = (scalar(t) - a.v) / (b.v - a.v);
                let lerp = |x: f64, y: f64| x + (y - x) * w;
                (
                    std::array::from_fn(|i| lerp(a.rgb[i], b.rgb[i])),
                    lerp(a.tau, b.tau),
                )
            })
        };
        rk4(&*piece, t0, t1, 20_000, &mut state);
    }
    emitted(state)
}

fn assert_close(got: Rgba, want: Rgba, tol: f64, what: &str) {
    for m in 0..4 {
        assert!(
            (got[m] - want[m]).abs() <= tol,
            "{what}: channel {m}: got {got:?}, want {want:?} (diff {:e})",
            (got[m] - want[m]).abs()
        );
    }
}

fn assert_valid(x: Rgba, what: &str) {
    assert!(x.iter().all(|v| v.is_finite()), "{what}: not finite {x:?}");
    assert!((0.0..=1.0).contains(&x[3]), "{what}: alpha {x:?}");
    for v in &x[..3] {
        assert!(*v >= 0.0 && *v <= x[3], "{what}: L exceeds alpha {x:?}");
    }
}

const C_F: [f64; 3] = [1.0, 0.2, 0.0];
const C_B: [f64; 3] = [0.1, 0.9, 0.5];

#[test]
fn linear_matches_quadrature_in_every_branch() {
    // (l, tau_f, tau_b) covering: series (small), nearly constant, erfcx (growing),
    // Dawson (falling), zero at one end, steep and thick.
    let cases = [
        (0.3, 0.1, 0.4),
        (1.0, 0.2, 0.2000001),
        (2.0, 1.0, 1.0000000001),
        (1.0, 0.5, 3.0),
        (1.0, 0.0, 5.0),
        (1.0, 3.0, 0.5),
        (1.0, 5.0, 0.0),
        (2.5, 2.0, 1.9),
        (0.7, 8.0, 12.0),
        (1.0, 0.4, 0.45),
        (1.5, 20.0, 0.1),
        (1.5, 0.1, 20.0),
    ];
    for (l, tf_, tb) in cases {
        let got = linear_segment(l, C_F, tf_, C_B, tb);
        let want = quad_linear(l, C_F, tf_, C_B, tb);
        assert_close(got, want, 1e-9, &format!("l={l} tau {tf_}->{tb}"));
        assert_valid(got, "linear");
    }
}

#[test]
fn constant_medium_matches_closed_form() {
    // Constant tau and colour: alpha = 1 - exp(-tau l), L = c alpha (all branches of A).
    for &tau_l in &[1e-12, 1e-6, 0.01, 0.3, 0.5, 0.50001, 1.0, 7.0, 40.0, 700.0] {
        let c = [0.3, 0.6, 1.0];
        let got = linear_segment(2.0, c, tau_l / 2.0, c, tau_l / 2.0);
        let alpha = -(-tau_l).exp_m1();
        let want = [c[0] * alpha, c[1] * alpha, c[2] * alpha, alpha];
        for m in 0..4 {
            assert!(
                (got[m] - want[m]).abs() <= 1e-14 * want[3].max(1e-300) + 1e-300,
                "tau l = {tau_l}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn average_follows_its_formula() {
    let tf = TransferFunction::new(vec![
        cp(0.0, [0.0, 0.0, 1.0], 0.0),
        cp(1.0, [1.0, 0.0, 0.0], 2.0),
    ])
    .unwrap();
    let got = Average.segment(&tf, 0.8, 0.25, 0.75);
    // c(0.25) = (0.25, 0, 0.75), tau 0.5; c(0.75) = (0.75, 0, 0.25), tau 1.5.
    let alpha = 1.0 - (-0.8f64 * (0.5 + 1.5) / 2.0).exp();
    let want = [0.5 * alpha, 0.0, 0.5 * alpha, alpha];
    assert_close(got, want, 1e-15, "average");
}

fn ramp_tf() -> TransferFunction {
    TransferFunction::new(vec![
        cp(10.0, [1.0, 0.0, 0.0], 0.5),
        cp(20.0, [0.0, 1.0, 0.0], 2.0),
        cp(25.0, [0.2, 0.2, 1.0], 0.0),
        cp(40.0, [1.0, 1.0, 1.0], 4.0),
    ])
    .unwrap()
}

#[test]
fn exact_matches_quadrature_across_control_points_and_range_ends() {
    let tf = ramp_tf();
    let cases = [
        (1.0, 12.0, 18.0),
        (1.0, 12.0, 30.0),
        (2.0, 35.0, 11.0),
        (1.5, 5.0, 45.0),
        (1.5, 45.0, 5.0),
        (0.5, 0.0, 9.0),
        (1.0, 38.0, 50.0),
        (0.9, 20.0, 25.0),
    ];
    for (l, sf, sb) in cases {
        let got = Exact.segment(&tf, l, sf, sb);
        let want = quad_tf(&tf, l, sf, sb);
        assert_close(got, want, 1e-9, &format!("exact l={l} {sf}->{sb}"));
        assert_valid(got, "exact");
    }
}

#[test]
fn exact_equals_linear_without_inner_control_points() {
    let tf = ramp_tf();
    for (l, sf, sb) in [
        (1.0, 11.0, 19.0),
        (2.0, 24.0, 21.0),
        (0.3, 26.0, 39.5),
        (1.0, 20.0, 25.0),
    ] {
        assert_eq!(
            Exact.segment(&tf, l, sf, sb),
            Linear.segment(&tf, l, sf, sb),
            "{sf}->{sb}"
        );
    }
    // ... and differs from it when one is crossed.
    assert_ne!(
        Exact.segment(&tf, 1.0, 15.0, 30.0),
        Linear.segment(&tf, 1.0, 15.0, 30.0)
    );
}

#[test]
fn trap1_nearly_equal_extinction_is_continuous() {
    // tau_b = tau_f (1 + eps): across the nearly-constant branch boundary (|B| = 1e-6 A)
    // and down to eps = 0 the result must move smoothly and match quadrature.
    let (l, tau) = (1.0, 1.3);
    let base = linear_segment(l, C_F, tau, C_B, tau);
    let mut last = base;
    for &eps in &[0.0, 1e-15, 1e-12, 1.9e-6, 2.0e-6, 2.1e-6, 1e-5, 1e-3] {
        let got = linear_segment(l, C_F, tau, C_B, tau * (1.0 + eps));
        let want = quad_linear(l, C_F, tau, C_B, tau * (1.0 + eps));
        assert_close(got, want, 1e-10, &format!("eps {eps}"));
        assert!(got[3] >= last[3], "alpha not monotone at eps {eps}");
        last = got;
    }
    for &eps in &[-1e-15, -1e-9, -1.9e-6, -2.1e-6, -1e-4] {
        let got = linear_segment(l, C_F, tau, C_B, tau * (1.0 + eps));
        let want = quad_linear(l, C_F, tau, C_B, tau * (1.0 + eps));
        assert_close(got, want, 1e-10, &format!("eps {eps}"));
    }
}

#[test]
fn trap1b_series_boundary_is_continuous() {
    // A + |B| = 0.5 separates the power series from the erfcx / Dawson forms.
    for (tf_, tb) in [
        (0.4f64, 0.6f64),
        (0.6, 0.4),
        (0.0, 1.0),
        (1.0 / 3.0, 1.0 / 3.0 + 1e-3),
    ] {
        // A + |B| = l (tau_f + |tau_b - tau_f| / 2).
        let l0 = 0.5 / (tf_ + 0.5 * (tb - tf_).abs());
        let below = linear_segment(l0 * (1.0 - 1e-14), C_F, tf_, C_B, tb);
        let above = linear_segment(l0 * (1.0 + 1e-14), C_F, tf_, C_B, tb);
        assert_close(below, above, 1e-12, &format!("{tf_}->{tb} at l {l0}"));
    }
}

#[test]
fn trap2_zero_and_tiny_length() {
    assert_eq!(linear_segment(0.0, C_F, 3.0, C_B, 1.0), [0.0; 4]);
    assert_eq!(Exact.segment(&ramp_tf(), 0.0, 12.0, 30.0), [0.0; 4]);
    assert_eq!(Average.segment(&ramp_tf(), 0.0, 12.0, 30.0), [0.0; 4]);
    assert_eq!(linear_segment(-1.0, C_F, 3.0, C_B, 1.0), [0.0; 4]);
    for &l in &[1e-300, 1e-100, 1e-12] {
        let (tf_, tb) = (3.0, 1.0);
        let got = linear_segment(l, C_F, tf_, C_B, tb);
        // First order: alpha = l (tau_f + tau_b) / 2 and L = int_0^l c tau dt (c tau is
        // quadratic in t: l (c_f tau_f / 3 + (c_f tau_b + c_b tau_f) / 6 + c_b tau_b / 3)).
        let alpha = l * (tf_ + tb) / 2.0;
        assert!((got[3] - alpha).abs() <= 1e-11 * alpha, "{got:?}");
        for i in 0..3 {
            let want =
                l * (C_F[i] * tf_ / 3.0 + (C_F[i] * tb + C_B[i] * tf_) / 6.0 + C_B[i] * tb / 3.0);
            assert!((got[i] - want).abs() <= 1e-11 * alpha, "{got:?}");
        }
        assert_valid(got, "tiny");
        assert_valid(Exact.segment(&ramp_tf(), l, 12.0, 30.0), "tiny exact");
    }
}

#[test]
fn trap3_underflowing_transparency() {
    for (l, tf_, tb) in [
        (1.0, 800.0, 900.0),
        (10.0, 1e5, 1e4),
        (1.0, 1e300, 1e300),
        (1e10, 1e300, 0.0),
    ] {
        let got = linear_segment(l, C_F, tf_, C_B, tb);
        assert_eq!(got[3], 1.0, "alpha for tau {tf_}");
        assert_valid(got, "underflow");
        // Almost all light comes from the front: L = c_f (1 - J) + c_b J with J <~ 2/(tau_f l).
        let j = 2.0 / (tf_ * l);
        for i in 0..3 {
            assert!((got[i] - C_F[i]).abs() <= j + 1e-15, "{got:?}");
        }
    }
}

#[test]
fn trap4_zero_extinction_emits_nothing() {
    assert_eq!(linear_segment(3.0, [1.0; 3], 0.0, [1.0; 3], 0.0), [0.0; 4]);
    let tf = TransferFunction::new(vec![cp(0.0, [1.0; 3], 0.0), cp(1.0, [1.0; 3], 0.0)]).unwrap();
    for integ in [&Average as &dyn EndValueIntegrator, &Linear, &Exact] {
        assert_eq!(integ.segment(&tf, 2.0, 0.2, 0.9), [0.0; 4]);
    }
}

#[test]
fn trap5_equal_end_values_give_constant_medium() {
    let tf = ramp_tf();
    let (c, tau) = tf.eval(22.0);
    let got = Exact.segment(&tf, 1.7, 22.0, 22.0);
    let alpha = 1.0 - (-tau * 1.7).exp();
    assert_close(
        got,
        [c[0] * alpha, c[1] * alpha, c[2] * alpha, alpha],
        1e-14,
        "s_f == s_b",
    );
    // Exactly on a control point, and outside the range.
    let (c, tau) = tf.eval(20.0);
    let alpha = 1.0 - (-tau).exp();
    assert_close(
        Exact.segment(&tf, 1.0, 20.0, 20.0),
        [c[0] * alpha, c[1] * alpha, c[2] * alpha, alpha],
        1e-14,
        "on point",
    );
    assert_eq!(Exact.segment(&tf, 1.0, 50.0, 50.0), [0.0; 4]);
}

#[test]
fn trap6_huge_extinction_is_opaque_with_front_colour() {
    let tf = TransferFunction::new(vec![
        cp(0.0, [0.9, 0.5, 0.1], 1e6),
        cp(1.0, [0.1, 0.5, 0.9], 1e6),
    ])
    .unwrap();
    for integ in [&Linear as &dyn EndValueIntegrator, &Exact] {
        let got = integ.segment(&tf, 1.0, 0.2, 0.8);
        assert_eq!(got[3], 1.0);
        let (c, _) = tf.eval(0.2);
        for i in 0..3 {
            assert!((got[i] - c[i]).abs() <= 1e-5, "{got:?}");
        }
    }
}

#[test]
fn trap7_control_points_a_micro_unit_apart() {
    let tf = TransferFunction::new(vec![
        cp(0.0, [0.2, 0.2, 0.2], 0.3),
        cp(0.5, [1.0, 0.0, 0.0], 0.3),
        cp(0.500001, [0.0, 0.0, 1.0], 50.0),
        cp(1.0, [0.0, 1.0, 0.0], 1.0),
    ])
    .unwrap();
    for (sf, sb) in [(0.1, 0.9), (0.9, 0.1), (0.4999999, 0.5000011)] {
        let got = Exact.segment(&tf, 1.2, sf, sb);
        let want = quad_tf(&tf, 1.2, sf, sb);
        assert_close(got, want, 1e-9, &format!("{sf}->{sb}"));
        assert_valid(got, "close points");
    }
}

#[test]
fn over_of_two_halves_equals_the_whole() {
    // Physics, not the formula: two constant slabs of length 0.4 and 0.6 behind each other
    // equal one of length 1.
    let c = [0.2, 0.4, 0.8];
    let mut acc = [0.0; 4];
    over(&mut acc, linear_segment(0.4, c, 1.5, c, 1.5));
    over(&mut acc, linear_segment(0.6, c, 1.5, c, 1.5));
    assert_close(acc, linear_segment(1.0, c, 1.5, c, 1.5), 1e-15, "halves");
}

#[test]
fn pieces_of_a_linear_field_equal_one_exact_segment() {
    let tf = ramp_tf();
    let whole = Exact.segment(&tf, 2.0, 8.0, 42.0);
    let values: Vec<f64> = (0..=5).map(|i| 8.0 + 34.0 * i as f64 / 5.0).collect();
    assert_close(
        integrate_pieces(&tf, 2.0, &values),
        whole,
        1e-13,
        "5 pieces",
    );
    assert_eq!(integrate_pieces(&tf, 2.0, &[8.0, 42.0]), whole);
    assert_eq!(integrate_pieces(&tf, 2.0, &[8.0]), [0.0; 4]);
}

#[test]
fn pieces_of_a_curved_field_converge_to_quadrature() {
    // s(t) = 10 + 30 (t/l)^2: not linear, so the pieces approximate it; error falls with N.
    let tf = ramp_tf();
    let l = 1.5;
    let s = |t: f64| 10.0 + 30.0 * (t / l) * (t / l);
    let want = quadrature(
        &|t| tf.eval(s(t)),
        l,
        &[l * (1.0f64 / 3.0).sqrt(), l * 0.5, l],
        50_000,
    );
    let err = |n: usize| {
        let values: Vec<f64> = (0..=n).map(|i| s(l * i as f64 / n as f64)).collect();
        let got = integrate_pieces(&tf, l, &values);
        (0..4).map(|m| (got[m] - want[m]).abs()).fold(0.0, f64::max)
    };
    let (e4, e16, e64) = (err(4), err(16), err(64));
    assert!(e16 < e4 / 4.0 && e64 < e16 / 4.0, "{e4} {e16} {e64}");
    assert!(e64 < 1e-3);
}

#[test]
fn integrator_names_round_trip() {
    for name in IntegratorKind::NAMES {
        let kind: IntegratorKind = name.parse().unwrap();
        assert_eq!(kind.name(), name);
    }
    assert_eq!(
        "trilinear".parse::<IntegratorKind>(),
        Ok(IntegratorKind::Trilinear { subdivide: 4 })
    );
    let err = "cubic".parse::<IntegratorKind>().unwrap_err();
    assert!(err.contains("cubic") && err.contains("exact"), "{err}");
}

#[test]
fn weights_sum_to_alpha() {
    for (l, a, b) in [
        (1.0, 0.1, 0.2),
        (1.0, 2.0, 0.3),
        (1.0, 0.3, 2.0),
        (3.0, 1.0, 1.0),
    ] {
        let (wf, wb, alpha) = linear_weights(l, a, b);
        assert!((wf + wb - alpha).abs() <= 1e-15);
        assert!(wf >= 0.0 && wb >= 0.0);
    }
}

/// `exact` written the slow way: split at `points_between`, `eval` at each piece end.
fn exact_by_points_between(tf: &TransferFunction, length: f64, s_f: f64, s_b: f64) -> Rgba {
    let piece = |l: f64, s0: f64, s1: f64| -> Rgba {
        let pts = tf.points();
        let mid = 0.5 * (s0 + s1);
        let outside = mid < pts[0].v || mid > pts[pts.len() - 1].v;
        if l.is_nan() || l <= 0.0 || (outside && s0 != s1) {
            return [0.0; 4];
        }
        let (c0, t0) = tf.eval(s0);
        let (c1, t1) = tf.eval(s1);
        linear_segment(l, c0, t0, c1, t1)
    };
    let mut acc = [0.0; 4];
    let ds = s_b - s_f;
    let (mut t0, mut v0) = (0.0, s_f);
    for v in tf.points_between(s_f, s_b) {
        let t = (length * ((v - s_f) / ds)).clamp(t0, length);
        over(&mut acc, piece(t - t0, v0, v));
        (t0, v0) = (t, v);
    }
    over(&mut acc, piece(length - t0, v0, s_b));
    acc
}

#[test]
fn exact_locates_ends_like_points_between() {
    // Ends on, between, and outside the control points, in both directions: bit-identical.
    let tf = ramp_tf();
    let mut vals: Vec<f64> = tf.points().iter().map(|p| p.v).collect();
    let (lo, hi) = (vals[0], vals[vals.len() - 1]);
    for i in 0..=24 {
        vals.push(lo - 1.0 + (hi - lo + 2.0) * i as f64 / 24.0);
    }
    for &a in &vals {
        for &b in &vals {
            for l in [0.3, 2.0] {
                let got = Exact.segment(&tf, l, a, b);
                let want = exact_by_points_between(&tf, l, a, b);
                assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{a} -> {b}");
            }
        }
    }
}

/// The binomial form of branch 1 (the series before it was summed by recurrence):
/// `w_f = sum_k (-1)^(k+1)/k! S_k`, `S_k = sum_j C(k,j) A^j B^(k-j) / (2k-j+1)`, 40 terms.
fn binomial_series_w_f(a: f64, b: f64) -> f64 {
    let mut w_f = 0.0;
    let mut sign_over_fact = 1.0;
    for k in 1..=40usize {
        sign_over_fact /= k as f64;
        let mut s_k = 0.0;
        let mut binom = 1.0;
        for j in 0..=k {
            s_k += binom * a.powi(j as i32) * b.powi((k - j) as i32) / (2 * k - j + 1) as f64;
            binom = binom * (k - j) as f64 / (j + 1) as f64;
        }
        w_f += sign_over_fact * s_k;
        sign_over_fact = -sign_over_fact;
    }
    w_f
}

#[test]
fn series_recurrence_matches_the_binomial_sum() {
    // Branch 1 (A + |B| <= 0.5) against the O(k^2) binomial sum, over the whole branch,
    // from tiny optical depths to the boundary, growing and falling extinction.
    // The lengths 0.16, 0.8 (and 0.0533, 0.2667) put A + |B| on the tiers 0.02 and 0.1.
    for &l in &[
        1e-9f64, 1e-4, 0.01, 0.3, 1.0, 1.7, 0.16, 0.1601, 0.8, 0.8001, 0.0533, 0.0534, 0.2666,
        0.2667,
    ] {
        for &(tf_, tb) in &[
            (0.0f64, 0.25f64),
            (0.25, 0.0),
            (0.004, 0.01),
            (0.01, 0.004),
            (0.06, 0.03),
            (0.2, 0.2001),
            (0.1, 0.29),
            (0.29, 0.1),
        ] {
            let (a, b) = (tf_ * l, 0.5 * (tb - tf_) * l);
            if a + b.abs() > 0.5 {
                continue;
            }
            let (w_f, w_b, alpha) = linear_weights(l, tf_, tb);
            let want = binomial_series_w_f(a, b);
            let rel = (w_f - want).abs() / want;
            assert!(rel <= 1e-14, "l {l} tau {tf_}->{tb}: w_f {w_f} want {want}");
            assert!((w_f + w_b - alpha).abs() <= 1e-16 && w_b >= 0.0);
            let d = a + b;
            let want_alpha = -(-d).exp_m1();
            assert!(
                (alpha - want_alpha).abs() <= 1e-15 * want_alpha,
                "l {l} tau {tf_}->{tb}: alpha {alpha} want {want_alpha}"
            );
        }
    }
}

/// A random transfer function: 1 to 6 points, sorted, some with zero extinction.
fn arb_tf() -> impl Strategy<Value = TransferFunction> {
    prop::collection::vec(
        (
            0.01f64..3.0,
            prop::array::uniform3(0.0f64..=1.0),
            prop_oneof![Just(0.0), 0.0f64..20.0],
        ),
        1..7,
    )
    .prop_map(|pts| {
        let mut v = -1.0;
        let points = pts
            .into_iter()
            .map(|(dv, rgb, tau)| {
                v += dv;
                cp(v, rgb, tau)
            })
            .collect();
        TransferFunction::new(points).unwrap()
    })
}

fn scaled(tf: &TransferFunction, k: f64) -> TransferFunction {
    TransferFunction::new(
        tf.points()
            .iter()
            .map(|p| cp(p.v, p.rgb, p.tau * k))
            .collect(),
    )
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn invariants_hold_for_random_segments(
        tf in arb_tf(),
        l in prop_oneof![Just(0.0), 1e-9f64..1e-3, 0.0f64..5.0],
        sf in -2.0f64..12.0,
        sb in -2.0f64..12.0,
        k in 1.0f64..10.0,
    ) {
        for kind in [IntegratorKind::Average, IntegratorKind::Linear, IntegratorKind::Exact] {
            let integ = kind.segment_integrator();
            let x = integ.segment(&tf, l, sf, sb);
            assert_valid(x, kind.name());
            // More extinction never lets more light through.
            let y = integ.segment(&scaled(&tf, k), l, sf, sb);
            prop_assert!(y[3] >= x[3], "{}: alpha {} -> {} when scaling tau by {k}", kind.name(), x[3], y[3]);
        }
        let values = [sf, 0.5 * (sf + sb) + 0.3, sb];
        assert_valid(integrate_pieces(&tf, l, &values), "pieces");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn exact_matches_quadrature_for_random_segments(
        tf in arb_tf(),
        l in 0.01f64..3.0,
        sf in -2.0f64..12.0,
        sb in -2.0f64..12.0,
    ) {
        let got = Exact.segment(&tf, l, sf, sb);
        let want = quad_tf(&tf, l, sf, sb);
        for m in 0..4 {
            prop_assert!((got[m] - want[m]).abs() <= 1e-8, "{got:?} vs {want:?}");
        }
    }
}
