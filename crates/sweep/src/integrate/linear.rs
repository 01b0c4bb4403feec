//! The `linear` integrator: the closed-form emission-absorption integral over a segment on
//! which extinction and colour are linear in the ray parameter.
//!
//! # Derivation
//!
//! A segment of length `l` has `tau(t) = tau_f + (tau_b - tau_f) t / l` and
//! `c(t) = c_f + (c_b - c_f) t / l` for `t` in `[0, l]`. With the transparency
//! `T(t) = exp(-int_0^t tau) = exp(-tau_f t - (tau_b - tau_f) t^2 / (2 l))` we have
//! `tau T = -T'`, so integrating `L = int_0^l c tau T dt` by parts (Williams & Max 1992,
//! "A volume density optical model"; Williams, Max & Stein 1998; Moreland & Angel 2004,
//! partial pre-integration) gives
//!
//! ```text
//! L = c_f - c_b T(l) + ((c_b - c_f) / l) int_0^l T(t) dt .
//! ```
//!
//! Substituting `u = t / l` and writing `A = tau_f l`, `B = (tau_b - tau_f) l / 2`,
//! `D = A + B = l (tau_f + tau_b) / 2` (the optical depth) and
//! `J = int_0^1 exp(-A u - B u^2) du`:
//!
//! ```text
//! alpha = 1 - exp(-D),   L = w_f c_f + w_b c_b,   w_f = 1 - J,   w_b = J - exp(-D).
//! ```
//!
//! `A >= 0` and `A + 2B = tau_b l >= 0`, so the integrand of `J` decreases from 1 to
//! `exp(-D)`: both weights lie in `[0, alpha]` and sum to `alpha`, hence `L <= alpha` for
//! colours in `[0, 1]`. `J` itself, completing the square:
//!
//! - `B > 0` (extinction grows): with `x0 = A / (2 sqrt B)`, `x1 = x0 + sqrt B`,
//!   `J = (sqrt(pi) / (2 sqrt B)) (erfcx(x0) - exp(-D) erfcx(x1))`, since
//!   `x0^2 - x1^2 = -D`. Both arguments are >= 0, where `erfcx` neither overflows nor
//!   cancels.
//! - `B < 0` (extinction falls; `B >= -A/2`): with `b = -B`, `y0 = A / (2 sqrt b)`,
//!   `y1 = y0 - sqrt b >= 0`, `J = (F(y0) - exp(-D) F(y1)) / sqrt b` with Dawson's `F`,
//!   since `y1^2 - y0^2 = -D`.
//!
//! # Numerical branches (tested by name in `integrate::tests`: `trap2_*` and
//! `trap1b_*` for 1, `trap1_*` for 2, `linear_matches_quadrature_in_every_branch` for 3,
//! `trap3_*` / `trap6_*` for 4, `trap4_*` for 5)
//!
//! 0. Thin segments, `D <= 1/16` (most of them on a fine grid): one fixed polynomial in
//!    `(tau_f l, tau_b l)`, no loop (module [`super::thin`], which derives it and bounds its
//!    error below 2e-17 relative; tested there against quadrature).
//! 1. Small optical size `A + |B| <= 0.5` (thin or nearly transparent segments, including
//!    tiny `l`): `w_f` from its power series (expand `exp(-p(u))`, `p = A u + B u^2`),
//!    `w_f = sum_{k>=1} (-1)^(k+1) / k! int_0^1 p(u)^k du`, and `w_b = alpha - w_f` (the
//!    same series with `int_0^1 p^k du` replaced by `(A+B)^k` sums to `alpha`; `w_b >=
//!    alpha / 6` there, so the subtraction loses at most a few bits); `alpha` from the same
//!    series (see `series_weights`, which sums it in O(n) by a recurrence). No 0/0 as `l -> 0`,
//!    and none of the cancellation the closed forms suffer here (`1 - J` is small).
//! 2. Nearly constant extinction `|B| <= 1e-6 A` (the quadratic coefficient vanishes; the
//!    `erfcx` / Dawson arguments run off to infinity): `J = M0 - B M2 + B^2 M4 / 2` with
//!    `M_n = int_0^1 u^n exp(-A u) du`, error `O(B^3)` below 1e-18 relative.
//! 3. Otherwise the `erfcx` / Dawson forms; there `D > 1/6`, which bounds the cancellation
//!    in their brackets to a factor of a few.
//! 4. `exp(-D)` underflow (huge `tau l`): `alpha = 1` exactly, the weights stay finite.
//! 5. Zero extinction at both ends (or `l <= 0`): nothing is emitted (emission is `c tau`),
//!    so `(0, 0, 0, 0)` whatever the colour.

use super::special::{dawson, erfcx};
use super::thin::{thin_weights, THIN_MAX_DEPTH};
use super::{clamp_between, LaneIntegrator, Rgba};

/// Extinction and colour linear between the segment's end values (control points in between
/// are ignored), integrated in closed form.
#[derive(Debug, Clone, Copy, Default)]
pub struct Linear;

// The linear closed form on the end colours (shaded or not).
end_colour_integrator!(Linear, linear_segment, LaneIntegrator::Linear);

/// Premultiplied colour and opacity of a segment of `length` whose colour and extinction go
/// linearly from `(c_f, tau_f)` at the front to `(c_b, tau_b)` at the back.
#[inline]
pub fn linear_segment(length: f64, c_f: [f64; 3], tau_f: f64, c_b: [f64; 3], tau_b: f64) -> Rgba {
    let (w_f, w_b, alpha) = linear_weights(length, tau_f, tau_b);
    let channel = |i: usize| clamp_between(w_f * c_f[i] + w_b * c_b[i], 0.0, alpha);
    [channel(0), channel(1), channel(2), alpha]
}

/// Power series branch bound on `A + |B|` (branch 1 of the module doc).
const SERIES_MAX: f64 = 0.5;
/// Nearly-constant-extinction branch bound on `|B| / A` (branch 2).
const CONSTANT_REL: f64 = 1e-6;

/// The weights `(w_f, w_b, alpha)` of the module doc: `L = w_f c_f + w_b c_b`,
/// `w_f + w_b = alpha`, all in `[0, 1]`.
pub fn linear_weights(length: f64, tau_f: f64, tau_b: f64) -> (f64, f64, f64) {
    if !super::positive(length) || !(super::positive(tau_f) || super::positive(tau_b)) {
        return (0.0, 0.0, 0.0);
    }
    let a = tau_f * length;
    let b = 0.5 * (tau_b - tau_f) * length;
    let d = 0.5 * (tau_f + tau_b) * length;
    if !(a.is_finite() && b.is_finite() && d.is_finite()) {
        // Overflowing optical depth: opaque within an infinitesimal distance of the front.
        return (1.0, 0.0, 1.0);
    }
    if d <= THIN_MAX_DEPTH {
        return thin_weights(a, tau_b * length);
    }
    let size = a + b.abs();
    if size <= SERIES_MAX {
        return series_weights(a, b);
    }
    let alpha = -(-d).exp_m1();
    let t_l = (-d).exp();
    let j = if b.abs() <= CONSTANT_REL * a {
        nearly_constant_j(a, b)
    } else if b > 0.0 {
        let sb = b.sqrt();
        let x0 = a / (2.0 * sb);
        let x1 = x0 + sb;
        0.5 * std::f64::consts::PI.sqrt() / sb * (erfcx(x0) - t_l * erfcx(x1))
    } else {
        let sb = (-b).sqrt();
        let y0 = a / (2.0 * sb);
        let y1 = (y0 - sb).max(0.0);
        (dawson(y0) - t_l * dawson(y1)) / sb
    };
    let w_f = clamp_between(1.0 - j, 0.0, alpha);
    let w_b = clamp_between(j - t_l, 0.0, alpha - w_f);
    (w_f, w_b, alpha)
}

/// Branch 1: `w_f = 1 - J` from the Maclaurin series of the integrand of `J`:
/// `exp(-A u - B u^2) = sum_n c_n u^n`. Since `f' = -(A + 2 B u) f`, the coefficients obey
/// `c_0 = 1`, `c_1 = -A`, `(n + 1) c_(n+1) = -A c_n - 2 B c_(n-1)`, and integrating term by
/// term `w_f = -sum_(n>=1) c_n / (n + 1)`: the same power series as expanding `exp(-p)` with
/// `p = A u + B u^2` (module doc), summed in O(n) instead of O(n^2). By the recurrence each
/// coefficient is at most `(A + 2|B|) / (n + 1) <= 1 / (n + 1)` times the larger of the two
/// before it (`A + |B| <= 0.5`), so once two consecutive coefficients are below 1e-18 of the
/// size the whole tail is too, and `w_f >= size / 5` (`A >= 0`, `B >= -A/2`) keeps that far
/// below an ulp of the result. (The decay is slower than the `(A+|B|)^k / k!` of the
/// expansion in powers of `p` when `B` dominates: `c_2m = (-B)^m / m!` for `A = 0`.)
/// The same coefficients give `alpha = 1 - exp(-D) = -sum_(n>=1) c_n` (the integrand at
/// `u = 1`), with `D >= size / 3`, so `alpha` is as accurate as `expm1` here, for free.
fn series_weights(a: f64, b: f64) -> (f64, f64, f64) {
    let size = a + b.abs();
    const MAX_N: usize = 60;
    let tiny = 1e-18 * size;
    let (mut c_prev, mut c) = (1.0f64, -a); // c_(n-1), c_n for n = 1
    let mut w_f = -0.5 * c;
    let mut alpha = -c;
    let (neg_a, neg_2b) = (-a, -2.0 * b);
    let mut n = 1;
    while n + 2 < MAX_N {
        // Two steps at once: with c_(n+1) = f_n c_n + g_n c_(n-1) (f_n = -A/(n+1),
        // g_n = -2B/(n+1)), c_(n+2) = (f_(n+1) f_n + g_(n+1)) c_n + f_(n+1) g_n c_(n-1).
        // The factors do not depend on the coefficients, so the dependency chain carries one
        // multiply-add per two terms.
        let (f0, g0) = (neg_a * RECIP[n + 1], neg_2b * RECIP[n + 1]);
        let (f1, g1) = (neg_a * RECIP[n + 2], neg_2b * RECIP[n + 2]);
        let c1 = f0 * c + g0 * c_prev;
        let c2 = (f1 * f0 + g1) * c + (f1 * g0) * c_prev;
        w_f -= c1 * RECIP[n + 2] + c2 * RECIP[n + 3];
        alpha -= c1 + c2;
        (c_prev, c) = (c1, c2);
        n += 2;
        if c.abs() + c_prev.abs() <= tiny {
            break;
        }
    }
    let alpha = alpha.clamp(0.0, 1.0);
    let w_f = clamp_between(w_f, 0.0, alpha);
    (w_f, alpha - w_f, alpha)
}

/// `RECIP[k] = 1 / k` (`RECIP[0]` unused), so the series divides by nothing.
const RECIP: [f64; 64] = {
    let mut r = [0.0; 64];
    let mut k = 1;
    while k < 64 {
        r[k] = 1.0 / k as f64;
        k += 1;
    }
    r
};

/// Branch 2: `J = M0 - B M2 + B^2 M4 / 2` with `M_n = int_0^1 u^n exp(-A u) du` from the
/// recurrence `M_n = (n M_(n-1) - exp(-A)) / A`, `M_0 = (1 - exp(-A)) / A` (stable here,
/// where `A > 0.49`).
fn nearly_constant_j(a: f64, b: f64) -> f64 {
    let e = (-a).exp();
    let m0 = -(-a).exp_m1() / a;
    let m1 = (m0 - e) / a;
    let m2 = (2.0 * m1 - e) / a;
    let m3 = (3.0 * m2 - e) / a;
    let m4 = (4.0 * m3 - e) / a;
    m0 - b * m2 + 0.5 * b * b * m4
}
