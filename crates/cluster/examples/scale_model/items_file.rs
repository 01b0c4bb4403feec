//! The per-item timing file that `mpi_bench --items-json` writes and `scale_model` reads, as
//! serde types (JSON through serde_json).

use serde::{Deserialize, Serialize};

/// The whole file: the volume measured and one set per schedule and item size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemsFile {
    /// The volume, said for people (dims and leaf size).
    pub volume: String,
    /// The measured sets.
    pub sets: Vec<ItemSet>,
}

/// One measured set of items: one schedule at one item granularity, on one rank.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemSet {
    /// A name for the set, such as `tiles 128 px`.
    pub label: String,
    /// `tiles` or `leaves`.
    pub schedule: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Measured seconds per pixel of one `over` while compositing the results.
    pub composite_seconds_per_pixel: f64,
    /// Framed bytes of an empty result piece (the per-message overhead).
    pub message_overhead_bytes: u64,
    /// The items in plan order.
    pub items: Vec<ItemTiming>,
}

/// One work item rendered alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemTiming {
    /// The item's id in its plan.
    pub id: u32,
    /// Wall-clock render seconds.
    pub seconds: f64,
    /// Left column of the result rectangle.
    pub x0: u32,
    /// Top row of the result rectangle.
    pub y0: u32,
    /// Width of the result rectangle.
    pub width: u32,
    /// Height of the result rectangle.
    pub height: u32,
    /// Framed bytes of the result message.
    pub result_bytes: u64,
    /// Leaves the item loaded.
    pub leaves_loaded: u64,
}
