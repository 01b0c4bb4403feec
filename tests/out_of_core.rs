//! Out-of-core rendering: a store renders the same image as the same volume held in memory,
//! and empty-space skipping never touches a leaf whose value range the transfer function is
//! zero on (checked through a recording wrapper and through the store's bytes-read counter).

mod support;

use przsweep_octree::bricks::BrickSource;
use przsweep_octree::generate::Synthetic;
use przsweep_octree::input::VolumeInfo;
use przsweep_octree::layout::Layout;
use przsweep_octree::store::Store;
use przsweep_octree::{DType, Result};
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::{render, RenderOptions, Schedule};
use przsweep_sweep::scene::transfer_from_rows;
use std::collections::BTreeSet;
use std::sync::Mutex;
use support::{synthetic, synthetic_store, view};

/// A source that records which leaves the renderer reads.
struct Recording<'a> {
    inner: &'a dyn BrickSource,
    read: Mutex<BTreeSet<usize>>,
}

impl BrickSource for Recording<'_> {
    fn info(&self) -> &VolumeInfo {
        self.inner.info()
    }
    fn layout(&self) -> &Layout {
        self.inner.layout()
    }
    fn leaf_range(&self, leaf: usize) -> (f32, f32) {
        self.inner.leaf_range(leaf)
    }
    fn node_range(&self, node: usize) -> (f32, f32) {
        self.inner.node_range(node)
    }
    fn read_leaf(&self, leaf: usize, out: &mut Vec<f32>) -> Result<()> {
        self.read.lock().unwrap().insert(leaf);
        self.inner.read_leaf(leaf, out)
    }
}

/// The generated u8 volume `kind` as a store in `dir`, opened.
fn make_store(dir: &std::path::Path, kind: Synthetic, dims: [usize; 3], leaf: usize) -> Store {
    let path = dir.join(format!("{}.przs", kind.name()));
    synthetic_store(&path, kind, dims, DType::U8, leaf)
}

#[test]
fn store_and_in_core_render_the_same_image() {
    let tmp = tempfile::tempdir().unwrap();
    let dims = [40, 33, 27];
    let store = make_store(tmp.path(), Synthetic::MarschnerLobb, dims, 8);
    let in_core = synthetic(Synthetic::MarschnerLobb, dims, DType::U8, None, 8);
    let tf = transfer_from_rows(&[
        vec![40.0, 0.1, 0.3, 1.0, 0.0],
        vec![128.0, 1.0, 1.0, 1.0, 0.05],
        vec![255.0, 1.0, 0.2, 0.0, 0.1],
    ])
    .unwrap();
    for rotate in [[0.0, 0.0, 0.0], [30.0, 45.0, 0.0], [75.0, -20.0, 140.0]] {
        let view = view([48, 40], rotate, 1.0, dims);
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            let opts = RenderOptions {
                integrator: IntegratorKind::Exact,
                schedule,
                tile_size: 16,
                ..RenderOptions::default()
            };
            let a = render(&store, &view, &tf, &opts).unwrap().image;
            let b = render(&in_core, &view, &tf, &opts).unwrap().image;
            let d = a.max_abs_diff(&b);
            assert!(
                d <= 1e-6,
                "{rotate:?} {schedule:?}: store and in-core differ by {d:e}"
            );
            assert!(
                a.pixels.iter().any(|p| p[3] > 0.01),
                "{rotate:?}: empty image"
            );
        }
    }
}

#[test]
fn empty_leaves_are_never_read() {
    let tmp = tempfile::tempdir().unwrap();
    let dims = [65, 65, 65];
    let store = make_store(tmp.path(), Synthetic::Shell, dims, 8);
    // Zero below 100: the empty box (value 0) and the shell's faint falloff are transparent.
    let tf = transfer_from_rows(&[
        vec![100.0, 1.0, 0.5, 0.2, 0.0],
        vec![255.0, 1.0, 0.9, 0.6, 0.2],
    ])
    .unwrap();
    let non_empty: BTreeSet<usize> = (0..store.leaf_count())
        .filter(|&id| store.leaf_range(id).1 > 100.0)
        .collect();
    let empty = store.leaf_count() - non_empty.len();
    assert!(
        empty > store.leaf_count() / 2,
        "the shell should leave most leaves empty"
    );
    let view = view([64, 64], [20.0, 30.0, 0.0], 1.0, dims);
    let opts = RenderOptions {
        schedule: Schedule::Leaves,
        ..RenderOptions::default()
    };
    let rec = Recording {
        inner: &store,
        read: Mutex::new(BTreeSet::new()),
    };
    let out = render(&rec, &view, &tf, &opts).unwrap();
    let read = rec.read.into_inner().unwrap();
    assert!(
        read.is_subset(&non_empty),
        "read empty leaves: {:?}",
        read.difference(&non_empty)
    );
    assert!(!read.is_empty());
    assert_eq!(out.stats.leaves_skipped_empty as usize, empty);
    // The leaves schedule reads each leaf once: the bytes-read counter is exactly their bytes.
    let bytes: u64 = read
        .iter()
        .map(|&id| store.layout().leaf(id).padded_len() as u64)
        .sum(); // u8: one byte a sample
    assert_eq!(store.bytes_touched(), bytes);
    assert_eq!(store.leaves_loaded(), read.len() as u64);
}
