//! Branch 0 of the `linear` closed form (module [`super::linear`]): the weights of a thin
//! segment, optical depth `D <= THIN_MAX_DEPTH`, as one fixed polynomial, with no loop and
//! no special function. Most segments of a fine grid are this thin (a cell is crossed in
//! about one world unit; `tau` of a few hundredths is already a dense medium).
//!
//! # Derivation
//!
//! With `a = tau_f l` and `c = tau_b l` (both `>= 0`), the exponent of [`super::linear`]'s
//! integrand is `p(u) = A u + B u^2 = a alpha(u) + c gamma(u)` with
//! `alpha(u) = u - u^2 / 2` and `gamma(u) = u^2 / 2`, both in `[0, 1/2]` on `[0, 1]`.
//! Expanding `1 - exp(-p)` and integrating term by term (the binomial theorem on `p^k`,
//! `binom(k, i) / k! = 1 / (i! j!)`):
//!
//! ```text
//! w_f = int_0^1 (1 - exp(-p(u))) du = sum_{i+j>=1} (-1)^(i+j+1) I_ij / (i! j!) a^i c^j,
//! I_ij = int_0^1 alpha^i gamma^j du = 2^-j sum_{m=0..i} binom(i, m) (-1/2)^m / (i + m + 2j + 1).
//! ```
//!
//! `D = (a + c) / 2`, and since `0 <= alpha, gamma <= 1/2` the terms of total degree `k` sum
//! to at most `D^k / k!` in size, while `w_f >= D / 3` (`w_f >= e^(-2D) (a/3 + c/6)`). So
//! truncating after degree `THIN_DEGREE = 9` leaves a relative error below
//! `3 D^9 / 10! < 2e-17` for `D <= 1/16`, and after degree 7 below `3 D^7 / 8! < 2e-17` for
//! `D <= 1/64`: the polynomial is exact to the last bit or two.
//! `alpha = 1 - exp(-D)` is its Taylor polynomial of degree 11 (error `D^11 / 12!` relative),
//! and `w_b = alpha - w_f` (`w_b >= alpha / 6`, so no cancellation).

/// The largest optical depth `D = l (tau_f + tau_b) / 2` the polynomial serves.
pub const THIN_MAX_DEPTH: f64 = 1.0 / 16.0;

/// Total degree of the polynomial in `(a, c)`.
pub(crate) const THIN_DEGREE: usize = 9;

/// Below this optical depth [`THINNER_DEGREE`] suffices.
const THINNER_MAX_DEPTH: f64 = 1.0 / 64.0;

/// Total degree for `D <= THINNER_MAX_DEPTH`.
const THINNER_DEGREE: usize = 7;

/// Degree of the Taylor polynomial of `1 - exp(-D)`.
const ALPHA_DEGREE: usize = 11;

/// `COEF[j][i]` is the coefficient of `a^i c^j` in `w_f` (zero for `i + j = 0` and for
/// `i + j > THIN_DEGREE`), from the module doc's sum, evaluated at compile time.
pub(crate) const COEF: [[f64; THIN_DEGREE + 1]; THIN_DEGREE + 1] = coefficients();

const fn factorial(n: usize) -> f64 {
    let mut f = 1.0;
    let mut k = 2;
    while k <= n {
        f *= k as f64;
        k += 1;
    }
    f
}

const fn binomial(n: usize, k: usize) -> f64 {
    factorial(n) / (factorial(k) * factorial(n - k))
}

const fn coefficients() -> [[f64; THIN_DEGREE + 1]; THIN_DEGREE + 1] {
    let mut out = [[0.0; THIN_DEGREE + 1]; THIN_DEGREE + 1];
    let mut j = 0;
    while j <= THIN_DEGREE {
        let mut i = 0;
        while i + j <= THIN_DEGREE {
            if i + j >= 1 {
                // I_ij = 2^-j sum_m binom(i, m) (-1/2)^m / (i + m + 2j + 1).
                let mut sum = 0.0;
                let mut m = 0;
                let mut half_pow = 1.0;
                while m <= i {
                    sum += binomial(i, m) * half_pow / (i + m + 2 * j + 1) as f64;
                    half_pow *= -0.5;
                    m += 1;
                }
                let mut two_j = 1.0;
                let mut k = 0;
                while k < j {
                    two_j *= 2.0;
                    k += 1;
                }
                let sign = if (i + j) % 2 == 1 { 1.0 } else { -1.0 };
                out[j][i] = sign * sum / two_j / (factorial(i) * factorial(j));
            }
            i += 1;
        }
        j += 1;
    }
    out
}

/// `(w_f, w_b, alpha)` of [`super::linear::linear_weights`] for `a = tau_f l >= 0`,
/// `c = tau_b l >= 0` with `(a + c) / 2 <= THIN_MAX_DEPTH` (the caller checks).
#[inline]
pub fn thin_weights(a: f64, c: f64) -> (f64, f64, f64) {
    // The thinner half of the range needs two degrees fewer (the bound of the module doc with
    // D <= 1/64: 3 D^7 / 8! < 2e-17): 36 terms instead of 55.
    let w_f = if a + c <= 2.0 * THINNER_MAX_DEPTH {
        w_f_poly::<{ THINNER_DEGREE }>(a, c)
    } else {
        w_f_poly::<{ THIN_DEGREE }>(a, c)
    };
    // alpha = 1 - exp(-D) = sum_{k>=1} (-1)^(k+1) D^k / k!, Horner.
    let d = 0.5 * (a + c);
    let mut alpha = 0.0;
    let mut k = ALPHA_DEGREE;
    while k >= 1 {
        let sign = if k % 2 == 1 { 1.0 } else { -1.0 };
        alpha = alpha * d + sign * RECIP_FACTORIAL[k];
        k -= 1;
    }
    alpha *= d;
    let w_f = w_f.clamp(0.0, alpha);
    (w_f, alpha - w_f, alpha)
}

/// `w_f` truncated after total degree `DEG` (at most [`THIN_DEGREE`]):
/// `sum_j c^j P_j(a)`, `P_j(a) = sum_i COEF[j][i] a^i`, Horner in `a` for every `j` (the chains
/// are independent), then Horner in `c`.
#[inline(always)]
fn w_f_poly<const DEG: usize>(a: f64, c: f64) -> f64 {
    let mut w_f = 0.0;
    let mut j = DEG + 1;
    while j > 0 {
        j -= 1;
        let row = &COEF[j];
        let mut p = 0.0;
        let mut i = DEG - j + 1;
        while i > 0 {
            i -= 1;
            p = p * a + row[i];
        }
        w_f = w_f * c + p;
    }
    w_f
}

/// `1 / k!` for `k <= ALPHA_DEGREE`.
const RECIP_FACTORIAL: [f64; ALPHA_DEGREE + 1] = {
    let mut r = [0.0; ALPHA_DEGREE + 1];
    let mut k = 0;
    while k <= ALPHA_DEGREE {
        r[k] = 1.0 / factorial(k);
        k += 1;
    }
    r
};

#[cfg(test)]
mod tests {
    use super::*;

    /// `w_f` by composite Gauss–Legendre quadrature of `1 - exp(-p(u))` (with `expm1`, so
    /// thin segments keep full relative precision): independent of every series.
    fn quad_w_f(a: f64, c: f64) -> f64 {
        let (b, n) = (0.5 * (c - a), 64);
        let nodes = [
            (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
            (-0.538_469_310_105_683, 0.478_628_670_499_366_5),
            (0.0, 0.568_888_888_888_888_9),
            (0.538_469_310_105_683, 0.478_628_670_499_366_5),
            (0.906_179_845_938_664, 0.236_926_885_056_189_1),
        ];
        let mut sum = 0.0;
        for s in 0..n {
            let (lo, h) = (s as f64 / n as f64, 1.0 / n as f64);
            for (x, w) in nodes {
                let u = lo + 0.5 * h * (x + 1.0);
                sum += 0.5 * h * w * -(-(a * u + b * u * u)).exp_m1();
            }
        }
        sum
    }

    #[test]
    fn first_coefficients_are_the_known_ones() {
        // w_f = a/3 + c/6 - (a^2/8 + 5 a c/60 ... ): check degree 1 and the pure powers
        // against int_0^1 (1 - exp(-a alpha)) and the c-only series by hand:
        // degree 1: int alpha = 1/3, int gamma = 1/6;
        // a^2: -int alpha^2 / 2 = -(1/3 - 1/4 + 1/20) / 2 = -2/30;
        // c^2: -int gamma^2 / 2 = -(1/20) / 2 = -1/40.
        assert!((COEF[0][1] - 1.0 / 3.0).abs() < 1e-16);
        assert!((COEF[1][0] - 1.0 / 6.0).abs() < 1e-16);
        assert!((COEF[0][2] + 2.0 / 30.0).abs() < 1e-16);
        assert!((COEF[2][0] + 1.0 / 40.0).abs() < 1e-16);
        assert_eq!(COEF[0][0], 0.0);
    }

    #[test]
    fn thin_weights_match_quadrature_to_full_precision() {
        let mut rng = crate::test_fields::Lcg(99);
        let mut rnd = || rng.unit();
        let mut cases = vec![(1e-300, 0.0), (0.0, 1e-12), (0.125, 0.0), (0.0, 0.125)];
        cases.push((0.0625, 0.0625));
        for _ in 0..3000 {
            // Log-uniform depths up to the branch bound, any split between the ends.
            let d = THIN_MAX_DEPTH * 10f64.powf(-8.0 * rnd());
            let t = rnd();
            cases.push((2.0 * d * t, 2.0 * d * (1.0 - t)));
        }
        for (a, c) in cases {
            let (w_f, w_b, alpha) = thin_weights(a, c);
            let d = 0.5 * (a + c);
            let want_alpha = -(-d).exp_m1();
            let want_f = quad_w_f(a, c);
            assert!(
                (alpha - want_alpha).abs() <= 4e-16 * want_alpha,
                "alpha {a} {c}"
            );
            assert!(
                (w_f - want_f).abs() <= 2e-15 * want_f,
                "w_f {a} {c}: {w_f} {want_f}"
            );
            let want_b = want_alpha - want_f;
            assert!((w_b - want_b).abs() <= 2e-15 * want_alpha, "w_b {a} {c}");
            assert!(w_f >= 0.0 && w_b >= 0.0);
        }
    }
}
