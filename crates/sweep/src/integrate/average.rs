//! The `average` integrator (Shirley & Tuchman 1990): mean colour and mean extinction.

use super::{LaneIntegrator, Rgba};

/// Shirley–Tuchman: colour = mean of `c(s_f)`, `c(s_b)`, alpha = `1 - exp(-l (tau_f + tau_b) / 2)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Average;

// Shirley–Tuchman on the end colours (shaded or not).
end_colour_integrator!(Average, average_segment, LaneIntegrator::Average);

/// Premultiplied colour and opacity of a segment of `length` with end colours `c_f`, `c_b` and
/// extinctions `tau_f`, `tau_b`, by the `average` rule:
/// alpha = 1 - exp(-l (tau_f + tau_b) / 2) (written with expm1 so that thin segments keep their
/// relative precision), colour = alpha times the mean of the two end colours.
#[inline]
pub fn average_segment(length: f64, cf: [f64; 3], tau_f: f64, cb: [f64; 3], tau_b: f64) -> Rgba {
    let depth = length * 0.5 * (tau_f + tau_b);
    if !super::positive(depth) {
        return [0.0; 4];
    }
    let alpha = (-(-depth).exp_m1()).clamp(0.0, 1.0);
    let c = |i: usize| (0.5 * (cf[i] + cb[i]) * alpha).min(alpha);
    [c(0), c(1), c(2), alpha]
}
