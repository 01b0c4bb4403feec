//! What the sweep crate's tests share: test volumes and transfer functions, views and
//! render options, the image difference, both engines on one scene, and a small
//! deterministic random number generator.

use crate::camera::{Camera, View};
use crate::integrate::IntegratorKind;
use crate::modes::RenderMode;
use crate::render::{render, Engine, RenderOptions, Schedule};
use crate::transfer::{ControlPoint, TransferFunction};
use glam::DVec3;
use przsweep_octree::bricks::{BrickSource, InCoreVolume};

/// A volume sampled from `f(i, j, k)` at the vertex indices.
pub(crate) fn vertex_volume(
    dims: [usize; 3],
    spacing: [f64; 3],
    leaf: usize,
    f: impl Fn(usize, usize, usize) -> f32,
) -> InCoreVolume {
    InCoreVolume::from_fn("test.raw", dims, spacing, leaf, f).unwrap()
}

/// A transfer function from `(v, rgb, tau)` rows.
pub(crate) fn tf(points: &[(f64, [f64; 3], f64)]) -> TransferFunction {
    TransferFunction::new(
        points
            .iter()
            .map(|&(v, rgb, tau)| ControlPoint { v, rgb, tau })
            .collect(),
    )
    .unwrap()
}

/// A smooth, non-trivial test field (anisotropic spacing).
pub(crate) fn smooth_field(dims: [usize; 3], leaf: usize) -> InCoreVolume {
    vertex_volume(dims, [1.0, 0.9, 1.1], leaf, |i, j, k| {
        let (x, y, z) = (i as f32, j as f32, k as f32);
        50.0 + 20.0 * (0.7 * x).sin() * (0.5 * y + 0.3).cos() + 15.0 * (0.4 * z - 0.2 * x).sin()
    })
}

/// A transfer function with several control points over [`smooth_field`]'s range.
pub(crate) fn ramp_tf() -> TransferFunction {
    tf(&[
        (30.0, [0.0, 0.0, 0.0], 0.0),
        (45.0, [1.0, 0.5, 0.2], 0.15),
        (60.0, [0.3, 0.9, 0.4], 0.05),
        (75.0, [1.0, 1.0, 1.0], 0.4),
        (85.0, [0.0, 0.0, 1.0], 0.0),
    ])
}

/// Red linear in the value over `[-1, hi]` (so a value `m` reads back as
/// `r (hi + 1) - 1`, [`ramp_value`]), no extinction anywhere: only a mode can show it.
pub(crate) fn ramp_colour(hi: f64) -> TransferFunction {
    tf(&[(-1.0, [0.0, 0.0, 0.0], 0.0), (hi, [1.0, 0.5, 0.25], 0.0)])
}

/// The value a pixel of a mode render under [`ramp_colour`]`(hi)` shows: `r (hi + 1) - 1`.
pub(crate) fn ramp_value(pixel: [f32; 4], hi: f64) -> f64 {
    pixel[0] as f64 * (hi + 1.0) - 1.0
}

/// The closed form of `mode`'s statistic for the field `g_x` (the grid x coordinate) on the
/// chord `[t0, t1]` of the ray `origin + t dir`: the field is linear along the ray, so its
/// largest and smallest values are at the ends and its mean is its value at the midpoint.
pub(crate) fn linear_x_statistic(
    mode: RenderMode,
    (origin, dir): (DVec3, DVec3),
    (t0, t1): (f64, f64),
) -> f64 {
    let x = |t: f64| (origin + t * dir).x;
    match mode {
        RenderMode::Mip => x(t0).max(x(t1)),
        RenderMode::Minip => x(t0).min(x(t1)),
        _ => x(0.5 * (t0 + t1)),
    }
}

/// The view of `vol` (with its own axes) from a camera of `size` pixels at `rotate`, zoom 1.
pub(crate) fn view(size: [u32; 2], rotate: [f64; 3], vol: &InCoreVolume) -> View {
    zoomed_view(size, rotate, 1.0, vol)
}

/// [`view`] at `zoom`.
pub(crate) fn zoomed_view(size: [u32; 2], rotate: [f64; 3], zoom: f64, vol: &InCoreVolume) -> View {
    let cam = Camera { size, rotate, zoom };
    View::new(&cam, vol.info().dims, vol.info().axes)
}

/// The options of the clip and mode tests: 16-pixel tiles on 2 threads.
pub(crate) fn opts(
    integrator: IntegratorKind,
    engine: Engine,
    schedule: Schedule,
    mode: RenderMode,
) -> RenderOptions {
    RenderOptions {
        integrator,
        engine,
        schedule,
        mode,
        tile_size: 16,
        threads: 2,
        ..RenderOptions::default()
    }
}

/// The largest absolute difference of any channel between two pixel lists (they are
/// compared pixel by pixel as far as the shorter goes; callers compare equal sizes).
pub(crate) fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] as f64 - q[c] as f64).abs()))
        .fold(0.0, f64::max)
}

/// Renders `vol` with each engine (traverse, then sweep) under `opts(engine)`, hands each
/// image to `check`, and asserts that the two images agree within 1e-5 (`what` names the
/// case in the message).
pub(crate) fn on_both_engines(
    vol: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    opts: impl Fn(Engine) -> RenderOptions,
    what: &str,
    mut check: impl FnMut(Engine, &[[f32; 4]]),
) {
    let images: Vec<Vec<[f32; 4]>> = [Engine::Traverse, Engine::Sweep]
        .into_iter()
        .map(|engine| {
            let img = render(vol, view, tf, &opts(engine)).unwrap().image.pixels;
            check(engine, &img);
            img
        })
        .collect();
    let e = max_diff(&images[0], &images[1]);
    assert!(e < 1e-5, "{what}: engines differ by {e}");
}

/// A small deterministic random number generator: Knuth's MMIX linear congruential step
/// (`x <- 6364136223846793005 x + 1442695040888963407` mod 2^64).
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    /// A number in [0, 1) from the top 53 bits of the next state.
    pub(crate) fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}
