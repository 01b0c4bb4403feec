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

pub(crate) mod lanes;
pub(crate) mod rays;
pub mod scalar;
pub mod simd;
#[cfg(test)]
mod tests;

pub use scalar::TraverseCounts;
pub use simd::LaneTf;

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
