//! The memory-mapped octree store of przsweep.
//!
//! A volume comes in through [`input`] (headerless raw, NRRD, NIfTI, or a synthetic
//! generator from [`generate`]) as a stream of z-slices; [`store::write`] splits it into
//! leaf bricks laid out by [`layout::Layout`] and writes them, in octree order, to one file;
//! [`store::Store`] memory-maps that file and hands out leaves on demand. Renderers see
//! leaves through the [`bricks::BrickSource`] trait, which the store and the in-core
//! [`bricks::InCoreVolume`] both implement.

#![warn(missing_docs)]

mod axes;
pub mod bricks;
pub mod cleanup;
mod dtype;
mod error;
pub mod generate;
pub mod input;
pub mod layout;
pub mod memory;
pub mod progress;
pub mod store;

pub use axes::Axes;
pub use dtype::{DType, Endian};
pub use error::{Error, Result};
pub use layout::Layout;
