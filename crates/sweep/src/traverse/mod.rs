//! The second render engine, the per-leaf exact traversal (`--engine traverse`, the
//! default): inside one leaf, the faces the vertex sweep would rasterize at a pixel are
//! exactly the points where that pixel's ray crosses the grid planes `i = c`, `j = c`,
//! `k = c` inside the leaf, and per family those crossings are evenly spaced in depth, so a
//! 3-axis DDA (Amanatides & Woo 1987) yields them already sorted, with no lists.
//!
//! The crossings kept are decided exactly as the sweep decides them ([`rays`]: the boundary
//! rule of [`crate::lattice`] in f64 with the rasterizer's formula), the face value is the
//! same clamped bilinear value, and each segment between consecutive crossings of a leaf is
//! integrated by the same segment functions ([`scalar`], every integrator and shading).
//! The unshaded, unclipped composite `exact`, `linear` and `average` renders run sixteen
//! pixels at a time in f32 lanes ([`simd`], AVX-512 or AVX2+FMA where the CPU has them; its
//! module doc says what stays f64).

mod lane_integral;
mod lane_tf;
pub(crate) mod lanes;
mod outline;
pub(crate) mod rays;
pub mod scalar;
pub mod simd;
#[cfg(test)]
mod slices_tests;
#[cfg(test)]
mod tests;

pub use scalar::TraverseCounts;
pub use simd::LaneTf;

use crate::camera::View;
use crate::integrate::IntegratorKind;
use przsweep_octree::layout::Leaf;
use std::fmt;
use std::str::FromStr;

/// Which render engine draws a leaf (`--engine`, `[render] engine`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Engine {
    /// The per-leaf exact traversal (this module).
    #[default]
    Traverse,
    /// The RZSweep vertex sweep with per-pixel lists ([`crate::sweep`]).
    Sweep,
}

impl Engine {
    /// The command-line name: `traverse` or `sweep`.
    pub fn name(&self) -> &'static str {
        match self {
            Engine::Traverse => "traverse",
            Engine::Sweep => "sweep",
        }
    }

    /// All names, for messages.
    pub const NAMES: [&'static str; 2] = ["traverse", "sweep"];
}

impl fmt::Display for Engine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Engine {
    type Err = String;

    /// Parses `traverse` or `sweep`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "traverse" => Ok(Engine::Traverse),
            "sweep" => Ok(Engine::Sweep),
            _ => Err(format!(
                "unknown engine {s:?} (expected one of: {})",
                Engine::NAMES.join(", ")
            )),
        }
    }
}

/// Which of a leaf's plane crossings a ray keeps: all of them, or the `slices` integrator's
/// subset. Both engines apply it (the traversal to its plane runs, the sweep to its faces), so
/// they keep the same crossings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Crossings {
    /// Every grid plane the ray crosses (`average`, `linear`, `exact`, `trilinear`).
    #[default]
    All,
    /// `slices`: every plane normal to `dominant`, the axis whose planes the rays cross most
    /// often (the largest `|d_f|` of the grid-space direction, ties to the lower axis), and
    /// of the two other axes only the leaf's own boundary planes, so that a ray's entry into
    /// and exit from every leaf stay crossings and the leaves still partition the ray.
    Slices {
        /// The axis whose planes are kept.
        dominant: usize,
        /// Of the dominant axis, keep every `step`-th plane counted from the leaf's lower
        /// boundary (1: every plane; see [`Crossings::stride`]).
        step: u32,
    },
}

impl Crossings {
    /// The crossings `kind` integrates between under `view`.
    pub(crate) fn of(kind: IntegratorKind, view: &View) -> Crossings {
        match kind {
            IntegratorKind::Slices { step } => {
                let d = view.ray_dir_grid.abs();
                let dominant = if d.x >= d.y && d.x >= d.z {
                    0
                } else if d.y >= d.z {
                    1
                } else {
                    2
                };
                Crossings::Slices {
                    dominant,
                    step: step.max(1),
                }
            }
            _ => Crossings::All,
        }
    }

    /// The step between kept planes of family `f` in a leaf whose vertex planes along `f` run
    /// from `lo` to `hi` (`hi > lo`): 1 for every plane, `hi - lo` for the boundary planes
    /// alone (the non-dominant axes of `slices`), and for the dominant axis the largest
    /// divisor of `hi - lo` that is at most `step`, so that the progression from `lo` ends on
    /// `hi` (a leaf whose width has no such divisor but 1, such as a grid's last leaf of 31
    /// cells, keeps every plane: finer, never coarser, than asked).
    #[inline]
    pub(crate) fn stride(self, f: usize, lo: i64, hi: i64) -> i64 {
        let width = (hi - lo).max(1);
        match self {
            Crossings::Slices { dominant, .. } if dominant != f => width,
            Crossings::Slices { step, .. } if step > 1 => (1..=i64::from(step).min(width))
                .rev()
                .find(|s| width % s == 0)
                .unwrap_or(1),
            _ => 1,
        }
    }

    /// [`Crossings::stride`] of each axis in `leaf`, worked out once per leaf.
    pub(crate) fn strides(self, leaf: &Leaf) -> [i64; 3] {
        std::array::from_fn(|f| {
            self.stride(f, i64::from(leaf.cell_lo[f]), i64::from(leaf.cell_hi[f]))
        })
    }
}

/// Whether plane `c` is kept by a family whose kept planes run every `stride` from `lo`.
#[inline]
pub(crate) fn keeps_plane(c: i64, lo: i64, stride: i64) -> bool {
    (c - lo).rem_euclid(stride) == 0
}

/// How one leaf is drawn: the engine, and the crossings it keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct LeafPass {
    /// The per-leaf engine.
    pub engine: Engine,
    /// The crossings kept.
    pub crossings: Crossings,
}

impl LeafPass {
    /// The pass of `engine` for `kind` under `view`.
    pub(crate) fn new(engine: Engine, kind: IntegratorKind, view: &View) -> LeafPass {
        LeafPass {
            engine,
            crossings: Crossings::of(kind, view),
        }
    }
}
