//! The transfer function for a volume that has none: a ramp over the values above the
//! background, found from the per-leaf value ranges without reading a sample.
//!
//! A coarse histogram of the *flat* leaves (those whose own range is under 5% of the volume's)
//! finds the background: air around a CT or MR scan, the empty space around a simulation, is
//! many flat leaves at the bottom of the range. The background level `b` is the highest value
//! of a flat leaf in the lowest 30% of the range (the volume's minimum if there is none). The
//! ramp starts at `b + 5%` of the range (never below `min + 5%`, never above the middle), its
//! extinction rises linearly from 0 there to `32 / D` per world unit at the maximum (`D` the
//! world length of the grid's diagonal, so that the densest material is opaque over an eighth
//! of the volume, whatever its units), and its colour goes from dark orange through light
//! orange to white.

use crate::presets::widen;
use crate::transfer::{ControlPoint, TransferFunction};

/// Fraction of the range under which a leaf counts as flat.
const FLAT: f64 = 0.05;
/// The background is looked for in this lowest fraction of the range.
const BACKGROUND_ZONE: f64 = 0.3;

/// The default transfer function from the leaves' `(min, max)` ranges, the volume's range
/// `(lo, hi)` and the world length `diagonal` of the grid's diagonal.
pub fn default_transfer_for_leaves(
    leaf_ranges: &[(f32, f32)],
    range: (f64, f64),
    diagonal: f64,
) -> TransferFunction {
    let (lo, hi) = widen(range);
    let span = hi - lo;
    let background = leaf_ranges
        .iter()
        .map(|&(a, b)| (a as f64, b as f64))
        .filter(|&(a, b)| a.is_finite() && b.is_finite())
        .filter(|&(a, b)| b - a < FLAT * span && b <= lo + BACKGROUND_ZONE * span)
        .map(|(_, b)| b)
        .fold(lo, f64::max);
    let start = (background + FLAT * span).clamp(lo + FLAT * span, lo + 0.5 * span);
    let tau_max = if diagonal.is_finite() && diagonal > 0.0 {
        32.0 / diagonal
    } else {
        0.2
    };
    let points = vec![
        ControlPoint {
            v: start,
            rgb: [0.6, 0.25, 0.1],
            tau: 0.0,
        },
        ControlPoint {
            v: start + 0.5 * (hi - start),
            rgb: [1.0, 0.75, 0.5],
            tau: 0.5 * tau_max,
        },
        ControlPoint {
            v: hi,
            rgb: [1.0, 1.0, 1.0],
            tau: tau_max,
        },
    ];
    TransferFunction::new(points).unwrap_or_else(|_| {
        TransferFunction::new(vec![ControlPoint {
            v: hi,
            rgb: [1.0; 3],
            tau: tau_max,
        }])
        .expect("one finite point")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ct_like_air_is_skipped() {
        // Air leaves flat at -1024..-1000, tissue leaves spanning -1024..1500.
        let mut leaves = vec![(-1024.0f32, -1000.0f32); 40];
        leaves.extend(vec![(-1024.0, 1500.0); 20]);
        let tf = default_transfer_for_leaves(&leaves, (-1024.0, 1500.0), 256.0);
        let start = tf.points()[0].v;
        // b = -1000, start = -1000 + 0.05 * 2524 = -873.8.
        assert!((start - (-1000.0 + 0.05 * 2524.0)).abs() < 1e-9, "{start}");
        assert!(tf.is_zero_on(-1024.0, start));
        assert!(!tf.is_zero_on(start, 1500.0));
        assert!((tf.eval(1500.0).1 - 32.0 / 256.0).abs() < 1e-15);
    }

    #[test]
    fn without_flat_leaves_the_ramp_starts_near_the_minimum() {
        let leaves = vec![(0.0f32, 255.0f32); 8];
        let tf = default_transfer_for_leaves(&leaves, (0.0, 255.0), 100.0);
        assert!((tf.points()[0].v - 0.05 * 255.0).abs() < 1e-9);
        // A flat leaf high up (a bright plateau) is not background.
        let mut leaves = leaves;
        leaves.push((200.0, 201.0));
        let tf2 = default_transfer_for_leaves(&leaves, (0.0, 255.0), 100.0);
        assert_eq!(tf2.points()[0].v, tf.points()[0].v);
        // A wide background zone is capped at the middle of the range.
        let tf3 = default_transfer_for_leaves(&[(0.0, 10.0)], (0.0, 20.0), 100.0);
        assert!(tf3.points()[0].v <= 10.0);
    }

    #[test]
    fn degenerate_inputs_still_give_a_function() {
        let tf = default_transfer_for_leaves(&[], (5.0, 5.0), 0.0);
        assert!(!tf.points().is_empty());
        let tf = default_transfer_for_leaves(&[(f32::NAN, 1.0)], (f64::NAN, 1.0), f64::NAN);
        assert!(tf.max_tau() > 0.0);
    }
}
