//! Special functions for the linear closed form: the scaled complementary error function
//! `erfcx(x) = exp(x^2) erfc(x)` and Dawson's integral `F(x) = exp(-x^2) int_0^x exp(t^2) dt`,
//! both in f64 for `x >= 0`, accurate to a few ulps (about 1e-15 relative).

use std::f64::consts::PI;

/// 1 / sqrt(pi).
const FRAC_1_SQRT_PI: f64 = 0.564_189_583_547_756_3;

/// Cody's coefficients for erf on |x| <= 0.46875 (W. J. Cody, "Rational Chebyshev
/// approximations for the error function", Math. Comp. 23 (1969) 631-637; the SPECFUN
/// routine CALERF, near-minimax to about 1e-18). Written as published, hence the allow.
#[allow(clippy::excessive_precision)]
const ERF_A: [f64; 5] = [
    3.16112374387056560E00,
    1.13864154151050156E02,
    3.77485237685302021E02,
    3.20937758913846947E03,
    1.85777706184603153E-1,
];
#[allow(clippy::excessive_precision)]
const ERF_B: [f64; 4] = [
    2.36012909523441209E01,
    2.44024637934444173E02,
    1.28261652607737228E03,
    2.84423683343917062E03,
];
/// Cody's coefficients for erfcx on 0.46875 < x <= 4.
#[allow(clippy::excessive_precision)]
const ERFC_C: [f64; 9] = [
    5.64188496988670089E-1,
    8.88314979438837594E00,
    6.61191906371416295E01,
    2.98635138197400131E02,
    8.81952221241769090E02,
    1.71204761263407058E03,
    2.05107837782607147E03,
    1.23033935479799725E03,
    2.15311535474403846E-8,
];
#[allow(clippy::excessive_precision)]
const ERFC_D: [f64; 8] = [
    1.57449261107098347E01,
    1.17693950891312499E02,
    5.37181101862009858E02,
    1.62138957456669019E03,
    3.29079923573345963E03,
    4.36261909014324716E03,
    3.43936767414372164E03,
    1.23033935480374942E03,
];
/// Cody's coefficients for erfcx on x > 4 (in 1/x^2).
#[allow(clippy::excessive_precision)]
const ERFC_P: [f64; 6] = [
    3.05326634961232344E-1,
    3.60344899949804439E-1,
    1.25781726111229246E-1,
    1.60837851487422766E-2,
    6.58749161529837803E-4,
    1.63153871373020978E-2,
];
#[allow(clippy::excessive_precision)]
const ERFC_Q: [f64; 5] = [
    2.56852019228982242E00,
    1.87295284992346047E00,
    5.27905102951428412E-1,
    6.05183413124413191E-2,
    2.33520497626869185E-3,
];

/// `exp(x^2) erfc(x)` for `x >= 0` (negative `x` is treated as 0 would not be: callers pass
/// `x >= 0` only; NaN gives NaN). Cody's three-interval rational approximation (CALERF with
/// `jint = 2`), relative error below 1e-15.
pub fn erfcx(x: f64) -> f64 {
    let y = x.abs();
    if y <= 0.468_75 {
        // erf(y) = y P(y^2) / Q(y^2); erfcx = exp(y^2) (1 - erf(y)).
        let z = y * y;
        let mut num = ERF_A[4] * z;
        let mut den = z;
        for i in 0..3 {
            num = (num + ERF_A[i]) * z;
            den = (den + ERF_B[i]) * z;
        }
        let erf = y * (num + ERF_A[3]) / (den + ERF_B[3]);
        z.exp() * (1.0 - erf)
    } else if y <= 4.0 {
        // erfcx(y) = P(y) / Q(y).
        let mut num = ERFC_C[8] * y;
        let mut den = y;
        for i in 0..7 {
            num = (num + ERFC_C[i]) * y;
            den = (den + ERFC_D[i]) * y;
        }
        (num + ERFC_C[7]) / (den + ERFC_D[7])
    } else if y < 6.71e7 {
        // erfcx(y) = (1/sqrt(pi) - z R(z)) / y with z = 1/y^2.
        let z = 1.0 / (y * y);
        let mut num = ERFC_P[5] * z;
        let mut den = z;
        for i in 0..4 {
            num = (num + ERFC_P[i]) * z;
            den = (den + ERFC_Q[i]) * z;
        }
        let r = z * (num + ERFC_P[4]) / (den + ERFC_Q[4]);
        (FRAC_1_SQRT_PI - r) / y
    } else {
        // Beyond 6.71e7 the correction is below one ulp: erfcx(y) = 1 / (sqrt(pi) y).
        FRAC_1_SQRT_PI / y
    }
}

/// Rybicki's step `h`: the discretisation error is about `exp(-(pi / (2 h))^2)` = 1e-27.
const RYBICKI_H: f64 = 0.2;
/// Odd offsets used on each side: `(31 h)^2 = 38`, so dropped terms are below 1e-16.
const RYBICKI_TERMS: usize = 16;

/// Dawson's integral `F(x) = exp(-x^2) int_0^x exp(t^2) dt` for `x >= 0` (odd in `x`).
///
/// Three ranges: the Maclaurin series `F(x) = sum_n (-2)^n x^(2n+1) / (2n+1)!!` for
/// `x < 0.2`; Rybicki's sampling-theorem sum (G. B. Rybicki, "Dawson's integral and the
/// sampling theorem", Computers in Physics 3 (1989) 85-87; Numerical Recipes section 6.10)
/// `F(x) ~ (1/sqrt(pi)) sum_{n odd} exp(-(x - n h)^2) / n` with `h = 0.2` up to 50; and the
/// asymptotic series `F(x) ~ (1 / 2x) sum_n (2n-1)!! / (2 x^2)^n` beyond 50.
pub fn dawson(x: f64) -> f64 {
    if x < 0.0 {
        return -dawson(-x);
    }
    if x < 0.2 {
        let x2 = x * x;
        let (mut term, mut sum) = (x, x);
        for n in 1..20 {
            term *= -2.0 * x2 / (2 * n + 1) as f64;
            sum += term;
            if term.abs() < 1e-18 * sum {
                break;
            }
        }
        sum
    } else if x < 50.0 {
        // Shift to the nearest even multiple of h: x = n0 h + xp, |xp| <= h; then
        // F(x) ~ (1/sqrt(pi)) sum_{n odd} exp(-(xp - n h)^2) / (n0 + n), with the
        // exponentials built from exp(-xp^2) exp(-(n h)^2) exp(2 xp n h).
        let n0 = 2.0 * (0.5 * x / RYBICKI_H).round();
        let xp = x - n0 * RYBICKI_H;
        let e_xp = (-xp * xp).exp();
        let step = (2.0 * xp * RYBICKI_H).exp();
        let step2 = step * step;
        let (mut up, mut down) = (step, 1.0 / step);
        let mut sum = 0.0;
        for i in 0..RYBICKI_TERMS {
            let n = (2 * i + 1) as f64;
            let c = (-(n * RYBICKI_H) * (n * RYBICKI_H)).exp();
            sum += c * (up / (n0 + n) + down / (n0 - n));
            up *= step2;
            down /= step2;
        }
        e_xp * sum / PI.sqrt()
    } else {
        let z = 0.5 / (x * x);
        let (mut term, mut sum) = (1.0, 1.0);
        for n in 1..12 {
            term *= (2 * n - 1) as f64 * z;
            sum += term;
        }
        0.5 * sum / x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Simpson's rule on [a, b] with `n` (even) intervals.
    fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for i in 1..n {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            s += w * f(a + i as f64 * h);
        }
        s * h / 3.0
    }

    #[test]
    fn erfcx_matches_published_erfc_values() {
        // erfc values from Abramowitz & Stegun table 7.1 / standard tables.
        let table = [
            (0.0f64, 1.0),
            (0.25, 0.723_673_609_831_763_3),
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_1),
            (2.0, 4.677_734_981_047_266e-3),
            (3.0, 2.209_049_699_858_544e-5),
        ];
        for (x, erfc) in table {
            let want = (x * x).exp() * erfc;
            let got = erfcx(x);
            assert!(
                (got - want).abs() <= 1e-14 * want,
                "erfcx({x}) = {got}, want {want}"
            );
        }
    }

    #[test]
    fn erfcx_matches_quadrature_and_asymptotics() {
        // erfcx(x) = (2/sqrt(pi)) int_0^inf exp(-u^2 - 2 x u) du (substitute t = x + u).
        for &x in &[0.1, 0.46875, 0.47, 1.3, 3.9, 4.1, 7.0, 20.0] {
            let f = |u: f64| (-u * u - 2.0 * x * u).exp();
            let want = 2.0 / PI.sqrt() * simpson(f, 0.0, 12.0, 200_000);
            let got = erfcx(x);
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "erfcx({x}) = {got}, want {want}"
            );
        }
        // erfcx(x) ~ (1 / (sqrt(pi) x)) (1 - 1/(2x^2) + 3/(4x^4)).
        for &x in &[1e3, 1e6, 1e8, 1e150] {
            let z = 1.0 / (x * x);
            let want = FRAC_1_SQRT_PI / x * (1.0 - 0.5 * z + 0.75 * z * z);
            assert!((erfcx(x) - want).abs() <= 1e-15 * want);
        }
    }

    #[test]
    fn dawson_matches_published_values() {
        // Abramowitz & Stegun table 7.5 and the maximum F(0.9241388730) = 0.5410442246.
        let table = [
            (0.5, 0.424_436_383_502_022_3),
            (1.0, 0.538_079_506_912_768_4),
            (2.0, 0.301_340_388_923_792),
            (0.924_138_873_0, 0.541_044_224_6),
        ];
        for (x, want) in table {
            let tol = if x == 0.924_138_873_0 { 1e-10 } else { 1e-14 };
            assert!((dawson(x) - want).abs() <= tol, "F({x}) = {}", dawson(x));
        }
    }

    #[test]
    fn dawson_matches_quadrature_across_all_ranges() {
        // F(x) = int_0^x exp(t^2 - x^2) dt, integrand in (0, 1].
        for &x in &[
            1e-3, 0.05, 0.199, 0.2, 0.21, 0.7, 1.5, 3.0, 6.0, 11.0, 25.0, 49.9,
        ] {
            let f = |t: f64| (t * t - x * x).exp();
            // The integrand is concentrated within a few 1/x of the top end.
            let a = (x - 40.0 / x.max(1.0)).max(0.0);
            let want = simpson(f, a, x, 400_000);
            let got = dawson(x);
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "F({x}) = {got}, want {want}"
            );
        }
        // Beyond 50: F(x) = 1/(2x) (1 + z + 3 z^2 + 15 z^3 + 105 z^4 + ...), z = 1/(2x^2).
        for &x in &[50.0, 1e3, 1e10, 1e200] {
            let z = 0.5 / (x * x);
            let want = 0.5 / x * (1.0 + z * (1.0 + z * (3.0 + z * (15.0 + 105.0 * z))));
            assert!((dawson(x) - want).abs() <= 1e-12 * want);
        }
        assert_eq!(dawson(-1.0), -dawson(1.0));
        assert_eq!(dawson(0.0), 0.0);
    }
}
