//! The slow reference for the render modes ([`crate::modes`]): a fine fixed-step march of
//! the true trilinear field along each ray, independent of the engines' crossings.
//!
//! The ray's part inside the grid, `[t_in, t_out]`, comes from the slab method of
//! [`clip_to_box`] and is cut into `m = ceil(chord / step)` equal steps of `h`. The field
//! is sampled at the `m + 1` step ends ([`trilinear_at`]):
//!
//! - `mip` / `minip`: the largest / smallest sample, within `h |f'|` of the true extreme
//!   (first order: an extreme of the trilinear field often sits on a cell face, where the
//!   field has a kink);
//! - `mean`: the trapezoid rule `h (s_0 / 2 + s_1 + ... + s_(m-1) + s_m / 2)` over the chord,
//!   `O(h^2)` for a smooth field and exact for a field linear along the ray.
//!
//! The pixel is `(c(m), 1)` from [`RenderMode::finish`]'s definition, written out again
//! here: the transfer function's colour at `m`, or `(0, 0, 0, 0)` where the chord is empty.

use crate::camera::View;
use crate::integrate::Rgba;
use crate::modes::RenderMode;
use crate::reference::{clip_to_box, trilinear_at};
use crate::transfer::TransferFunction;
use glam::DVec3;
use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use rayon::prelude::*;

/// The statistic `m` of `mode` on the ray of pixel `(px, py)`, with steps of at most `step`
/// world units; `None` where the ray's chord in the grid is empty (or `mode` composites).
pub fn reference_statistic(
    volume: &InCoreVolume,
    view: &View,
    mode: RenderMode,
    px: u32,
    py: u32,
    step: f64,
) -> Option<f64> {
    let info = volume.info();
    let extent = DVec3::from_array(info.dims.map(|n| (n - 1) as f64));
    let (origin, dir) = view.grid_ray(px, py);
    let (t_in, t_out) = clip_to_box(origin, dir, extent)?;
    let chord = t_out - t_in;
    if chord.is_nan() || chord <= 0.0 || mode.is_composite() {
        return None;
    }
    let steps = if step > 0.0 && step.is_finite() {
        (chord / step).ceil().max(1.0) as u64
    } else {
        1
    };
    let h = chord / steps as f64;
    let at = |n: u64| trilinear_at(volume, origin + (t_in + n as f64 * h) * dir);
    let samples = (0..=steps).map(at);
    Some(match mode {
        RenderMode::Mip => samples.fold(f64::NEG_INFINITY, f64::max),
        RenderMode::Minip => samples.fold(f64::INFINITY, f64::min),
        _ => {
            let (mut sum, last) = (0.0, steps);
            for (n, s) in samples.enumerate() {
                let w = if n == 0 || n as u64 == last { 0.5 } else { 1.0 };
                sum += w * s;
            }
            sum * h / chord
        }
    })
}

/// The pixel of [`reference_statistic`]: `(c(m), 1)`, or transparent where the ray misses.
pub fn reference_ray_mode(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    mode: RenderMode,
    px: u32,
    py: u32,
    step: f64,
) -> Rgba {
    match reference_statistic(volume, view, mode, px, py, step) {
        Some(m) => {
            let c = tf.eval(m).0;
            [c[0], c[1], c[2], 1.0]
        }
        None => [0.0; 4],
    }
}

/// The whole image by [`reference_ray_mode`], rows top to bottom.
pub fn render_reference_mode(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    mode: RenderMode,
    step: f64,
) -> Vec<[f32; 4]> {
    let (w, h) = (view.width as usize, view.height as usize);
    let mut image = vec![[0.0f32; 4]; w * h];
    if w == 0 {
        return image;
    }
    image.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
        for (px, pixel) in row.iter_mut().enumerate() {
            let v = reference_ray_mode(volume, view, tf, mode, px as u32, py as u32, step);
            *pixel = v.map(|x| x as f32);
        }
    });
    image
}
