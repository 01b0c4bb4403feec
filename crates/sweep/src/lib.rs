//! The RZSweep renderer of przsweep: a sweep-plane cell-projection renderer for regular grids.
//!
//! A plane parallel to the image sweeps each leaf in increasing depth (`sweep`); at every
//! vertex event the faces first reached are projected (`raster`) into per-pixel intersection
//! lists (`lists`; for `average`, `linear` and `exact` with the transfer function evaluated
//! once per crossing, `classified`), and segments between consecutive crossings are integrated
//! by one of the [`integrate`] methods and composited front to back. [`render`] walks the leaves of a
//! [`przsweep_octree::bricks::BrickSource`] in visibility order over tiles in parallel.
//! [`camera`], [`transfer`] and [`scene`] fix what an image means (docs/model.md);
//! [`reference`](mod@reference) is the slow, independent ray marcher the renderer is measured against.
//! `shading` is the optional gradient shading of a scene's `[shading]` table, swept by
//! `leaf_sweep` only when asked for. [`traverse`] is the second engine (the default): the
//! same crossings found per pixel by a 3-axis DDA inside each leaf, in SIMD lanes. [`presets`], [`colormaps`], [`opacity`] and
//! [`tf_import`] build transfer functions the way ParaView and 3D Slicer users give them.

#![warn(missing_docs)]

pub mod auto_transfer;
pub mod camera;
mod classified;
pub mod clip;
mod clip_cuts;
mod colormap_data;
pub mod colormaps;
mod error;
pub mod fit;
pub mod image_out;
pub mod in_order;
pub mod integrate;
mod lattice;
mod leaf_major;
mod leaf_sweep;
pub mod legend;
mod lists;
pub mod modes;
pub mod opacity;
mod plan;
pub mod prefault;
pub mod presets;
mod raster;
pub mod reference;
pub mod reference_modes;
pub mod render;
mod render_loops;
pub mod scene;
mod segments;
mod shading;
mod stats;
mod sweep;
#[cfg(test)]
mod test_fields;
pub mod tf_import;
pub mod transfer;
pub mod transfer_spec;
pub mod traverse;

pub use error::{Error, Result};
pub use raster::Rect;
pub use stats::RenderStats;
