//! The slow reference for the render modes ([`crate::modes`]) and for clipping
//! ([`crate::clip`]): a fine fixed-step march of the true trilinear field along each ray,
//! independent of the engines' crossings.
//!
//! Clipping: the depths where a ray is inside the clip region are found in world
//! coordinates ([`world_clip_window`]: the ray `p(t) = A (o + t dir)`, the box by the slab
//! method, each plane `n . p(t) <= d` solved for `t`), not through the engines' grid-space
//! half-spaces, and the chord in the grid is cut to that window before marching.
//!
//! The ray's part inside the grid, `[t_in, t_out]`, comes from the slab method of
//! [`crate::reference::clip_to_box`] and is cut into `m = ceil(chord / step)` equal steps of
//! `h` (`march` in `crate::reference`, the composite reference's own setup). The field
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
use crate::clip::ClipSpec;
use crate::integrate::Rgba;
use crate::modes::RenderMode;
use crate::reference::{march, reference_ray_window, render_pixels, trilinear_at, March};
use crate::scene::Shading;
use crate::transfer::TransferFunction;
use glam::DVec3;
use przsweep_octree::bricks::InCoreVolume;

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
    let all = (f64::NEG_INFINITY, f64::INFINITY);
    reference_statistic_in(volume, view, mode, (px, py), step, all)
}

/// [`reference_statistic`] on the part of the ray with depth in `window` only.
pub fn reference_statistic_in(
    volume: &InCoreVolume,
    view: &View,
    mode: RenderMode,
    (px, py): (u32, u32),
    step: f64,
    window: (f64, f64),
) -> Option<f64> {
    if mode.is_composite() {
        return None;
    }
    let March {
        origin,
        dir,
        t_in,
        chord,
        h,
        steps,
    } = march(volume, view, (px, py), step, window)?;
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
    mode_pixel(tf, reference_statistic(volume, view, mode, px, py, step))
}

/// The pixel of a statistic: `(c(m), 1)`, or transparent where there is none.
fn mode_pixel(tf: &TransferFunction, m: Option<f64>) -> Rgba {
    match m {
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
    render_pixels(view, |px, py| {
        reference_ray_mode(volume, view, tf, mode, px, py, step)
    })
}

/// The depths `(t_in, t_out)` where pixel `(px, py)`'s ray is inside the world clip region
/// `spec` (see the module doc); `t_in >= t_out` when it never is.
pub fn world_clip_window(view: &View, spec: &ClipSpec, px: u32, py: u32) -> (f64, f64) {
    let (o, d) = view.grid_ray(px, py);
    let (p0, w) = (view.axes * o, view.axes * d);
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    if let Some([lo, hi]) = spec.boxed {
        for a in 0..3 {
            if w[a] == 0.0 {
                if p0[a] < lo[a] || p0[a] > hi[a] {
                    return (f64::INFINITY, f64::NEG_INFINITY);
                }
            } else {
                let (u, v) = ((lo[a] - p0[a]) / w[a], (hi[a] - p0[a]) / w[a]);
                t0 = t0.max(u.min(v));
                t1 = t1.min(u.max(v));
            }
        }
    }
    for p in &spec.planes {
        let n = DVec3::new(p[0], p[1], p[2]);
        let (k, c) = (n.dot(w), p[3] - n.dot(p0));
        if k > 0.0 {
            t1 = t1.min(c / k);
        } else if k < 0.0 {
            t0 = t0.max(c / k);
        } else if c < 0.0 {
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
    }
    (t0, t1)
}

/// The reference image of any mode, optionally shaded (compositing) and clipped to `clip`:
/// [`reference_ray_window`] or [`reference_statistic_in`] per pixel, rows top to bottom.
pub fn render_reference_clipped(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    (mode, shading): (RenderMode, Option<&Shading>),
    clip: Option<&ClipSpec>,
    step: f64,
) -> Vec<[f32; 4]> {
    render_pixels(view, |px, py| {
        let window = match clip {
            Some(c) => world_clip_window(view, c, px, py),
            None => (f64::NEG_INFINITY, f64::INFINITY),
        };
        if mode.is_composite() {
            reference_ray_window(volume, view, tf, shading, (px, py), step, window)
        } else {
            let m = reference_statistic_in(volume, view, mode, (px, py), step, window);
            mode_pixel(tf, m)
        }
    })
}
