//! The store: one file of leaf bricks in octree order, written by [`write`] and read by [`Store`].
//!
//! A store file (byte layout in [`format`]) starts with a header (magic `PRZSWEEP`, version 1,
//! dims, dtype, axis matrix, leaf size, depth, value range), the node table and the leaf table
//! (offset, length, xxh3_64 checksum, min/max and a constant flag per leaf), closed by a
//! checksum of all those bytes; then each leaf's padded samples (ghost layer included,
//! native dtype, little-endian), leaves contiguous in leaf-id (octree) order, each at a
//! 4096-byte aligned offset, so a leaf is one offset plus one length and can be viewed as a
//! typed slice straight out of the mapping. The reader recomputes the octree from (dims,
//! leaf size) and refuses a file whose tables disagree. [`write`] streams its input: its
//! peak memory is `(L + 3) * nx * ny * bytes + padded leaf` (a rolling slab of z-slices plus
//! one leaf buffer); it writes to a temp file, writes the header last, fsyncs and renames,
//! so an interrupted run leaves no output.

mod atomic;
pub mod format;
mod read;
mod verify;
mod write;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_bad;

pub use atomic::{
    check_target, commit_all, remove_stale_temps, temp_path, AtomicOutput, TEMP_MARK,
};
pub use read::{OpenOptions, Store, RELEASE_BATCH_BYTES};
pub use verify::{verify, VerifyReport};
pub use write::{estimated_store_bytes, write, WriteOptions, DEFAULT_LEAF_SIZE};

/// What `przsweep info` reports about a store (also returned by [`write`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StoreSummary {
    /// The store file.
    pub path: String,
    /// Vertices per axis.
    pub dims: [usize; 3],
    /// Sample type name (`u8`, `u16`, `i16`, `f32`).
    pub dtype: String,
    /// World distance between neighbouring vertices per axis (the column lengths of `A`).
    pub spacing: [f64; 3],
    /// The axis matrix `A` by rows (vertex `(i, j, k)` sits at `A (i, j, k)`, RAS).
    pub axes: [[f64; 3]; 3],
    /// Its orientation code (`RAS`, `LPS`, ..., or `oblique`).
    pub orientation: String,
    /// World position (RAS) of vertex (0, 0, 0), from the input's header.
    pub origin: [f64; 3],
    /// Min and max over the volume.
    pub value_range: [f32; 2],
    /// Cells per leaf per axis.
    pub leaf_size: usize,
    /// Octree depth (levels below the root).
    pub depth: u32,
    /// Number of leaves.
    pub leaves: usize,
    /// Number of leaves whose owned vertices all have one value.
    pub constant_leaves: usize,
    /// Number of octree nodes.
    pub nodes: usize,
    /// Size of the store file in bytes.
    pub file_bytes: u64,
}
