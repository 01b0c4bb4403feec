//! `--fit`: the zoom and focus that make the visible part of a volume fill the image.
//!
//! The visible part is the union of the leaves whose value range (the store's per-leaf min
//! and max, no sample read) the transfer function has non-zero extinction on: every cell of
//! any other leaf interpolates values on which the extinction is zero, so it neither emits
//! nor absorbs. The fit is therefore exact to leaf granularity and never cuts off anything
//! visible. The visible leaves' corners are projected with the camera's rotation; the zoom
//! makes their extent [`FIT_FILL`] of the image (a margin of `(1 - FIT_FILL) / 2` on each side
//! of the limiting direction), the focus centres it.

use crate::camera::{Camera, View};
use crate::transfer::TransferFunction;
use glam::{DMat3, DVec3};
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::Axes;

/// The fraction of the image width or height (whichever limits) the visible part fills.
pub const FIT_FILL: f64 = 0.9;

/// A leaf's cell box in grid coordinates: its lowest and highest vertex.
pub type GridBox = ([u32; 3], [u32; 3]);

/// The zoom and focus a fit chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// The zoom (as `[camera] zoom`).
    pub zoom: f64,
    /// The world point at the image centre (as `[camera] focus`).
    pub focus: [f64; 3],
}

/// The cell boxes of the leaves on whose value range `tf` is not zero (from the leaf table).
pub fn visible_boxes(source: &dyn BrickSource, tf: &TransferFunction) -> Vec<GridBox> {
    let layout = source.layout();
    (0..layout.leaves().len())
        .filter(|&id| {
            let (lo, hi) = source.leaf_range(id);
            !tf.is_zero_on(lo as f64, hi as f64)
        })
        .map(|id| {
            let leaf = layout.leaf(id);
            (leaf.cell_lo, leaf.cell_hi)
        })
        .collect()
}

/// The world positions of the 8 corners of every box.
fn world_corners(axes: Axes, boxes: &[GridBox]) -> impl Iterator<Item = DVec3> + '_ {
    let a = DMat3::from_cols_array_2d(&axes.cols);
    boxes.iter().flat_map(move |(lo, hi)| {
        (0..8).map(move |c| {
            let g = DVec3::from_array(std::array::from_fn(|k| {
                f64::from(if (c >> k) & 1 == 1 { hi[k] } else { lo[k] })
            }));
            a * g
        })
    })
}

/// The pixels per world unit that fit half-extents `(hx, hy)` (view units, about the image
/// centre) into [`FIT_FILL`] of a `w x h` image; `None` when both are zero or not finite.
fn scale_for(hx: f64, hy: f64, w: u32, h: u32) -> Option<f64> {
    let limit =
        |half: f64, side: u32| (half > 0.0).then(|| FIT_FILL * f64::from(side) / (2.0 * half));
    let s = match (limit(hx, w), limit(hy, h)) {
        (Some(a), Some(b)) => a.min(b),
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => return None,
    };
    (s.is_finite() && s > 0.0).then_some(s)
}

/// The view of `camera` at zoom 1 (its other settings kept): the scale a fit's zoom is
/// relative to, and the grid centre it measures from.
fn unzoomed_view(camera: &Camera, dims: [usize; 3], axes: Axes, rotation: DMat3) -> View {
    View::with_rotation(
        &Camera {
            zoom: 1.0,
            ..*camera
        },
        dims,
        axes,
        rotation,
    )
}

/// The fit of `boxes` seen with `rotation`: the focus at the centre of their projected
/// bounding rectangle, the zoom that makes that rectangle [`FIT_FILL`] of the image. `None`
/// when there is nothing visible (or it projects to a point).
pub fn fit_frame(
    camera: &Camera,
    dims: [usize; 3],
    axes: Axes,
    rotation: DMat3,
    boxes: &[GridBox],
) -> Option<Fit> {
    let plain = unzoomed_view(camera, dims, axes, rotation);
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in world_corners(axes, boxes) {
        // View space q = R (p - c) (docs/model.md, "The camera").
        let q = rotation * (p - plain.center);
        (lo, hi) = (lo.min(q), hi.max(q));
    }
    if boxes.is_empty() {
        return None;
    }
    let mid = (lo + hi) * 0.5;
    let s = scale_for(hi.x - mid.x, hi.y - mid.y, camera.size[0], camera.size[1])?;
    // The focus: the world point whose view-space (x, y) is the rectangle's centre (at the
    // depth of the grid centre; depth does not move the image).
    let focus = plain.center + rotation.transpose() * DVec3::new(mid.x, mid.y, 0.0);
    Some(Fit {
        zoom: s / plain.scale,
        focus: focus.to_array(),
    })
}

/// The one fit of `boxes` for a whole turn about the screen's vertical axis after `rotation`
/// (`--orbit`): the focus at the centre of their world bounding box, the zoom at which they
/// stay inside [`FIT_FILL`] of the image at every angle of the turn. With `u = R (p - focus)`
/// a corner in view space, the turn `Ry(t)` keeps `u.y` and moves `u.x` within
/// `+-sqrt(u.x^2 + u.z^2)`, so those bound the half-extents of every frame.
pub fn fit_turntable(
    camera: &Camera,
    dims: [usize; 3],
    axes: Axes,
    rotation: DMat3,
    boxes: &[GridBox],
) -> Option<Fit> {
    let plain = unzoomed_view(camera, dims, axes, rotation);
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in world_corners(axes, boxes) {
        (lo, hi) = (lo.min(p), hi.max(p));
    }
    if boxes.is_empty() {
        return None;
    }
    let focus = (lo + hi) * 0.5;
    let (mut hx, mut hy) = (0.0f64, 0.0f64);
    for p in world_corners(axes, boxes) {
        let u = rotation * (p - focus);
        hx = hx.max(u.x.hypot(u.z));
        hy = hy.max(u.y.abs());
    }
    let s = scale_for(hx, hy, camera.size[0], camera.size[1])?;
    Some(Fit {
        zoom: s / plain.scale,
        focus: focus.to_array(),
    })
}

#[cfg(test)]
#[path = "fit_tests.rs"]
mod tests;
