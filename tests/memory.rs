//! Out-of-core rendering in bounded memory: the peak resident set of `przsweep render` on a
//! store (the --stats `peak_rss_bytes`) stays under the bound of docs/out-of-core.md, and far
//! below the store's size, so the renderer never holds the volume in memory.

mod support;

use std::path::Path;
use support::{read_json, run_ok};

/// Cells per leaf (the store default, given explicitly so the bound does not drift with it).
const LEAF_SIZE: u64 = 32;
/// Render threads.
const THREADS: u64 = 2;
/// Tile edge in pixels.
const TILE_SIZE: u64 = 64;
/// Image edge in pixels.
const IMAGE: u64 = 256;
/// Bytes per f32 sample.
const F32_BYTES: u64 = 4;
/// The kernel's page.
const PAGE: u64 = 4096;
/// Mapped pages a fault may bring in around the faulting one (Linux `fault_around_bytes`).
const FAULT_AROUND: u64 = 64 << 10;
/// Released leaves' pages the store may keep mapped before it drops them all at once.
const RELEASE_BATCH: u64 = przsweep_octree::store::RELEASE_BATCH_BYTES as u64;
/// Sweep scratch per vertex of the swept box: a u64 depth key, a (u64, u32) sorted entry
/// padded to 16 bytes and a u32 bucket count (crates/sweep/src/sweep.rs, `SweepScratch`).
const SWEEP_BYTES_PER_VERTEX: u64 = 8 + 16 + 4;
/// One pixel-list entry of the default `exact` render: depth, value, colour and extinction
/// as f64 and a u32 interval index (crates/sweep/src/classified.rs, `TfEntry`).
const ENTRY_BYTES: u64 = 56;
/// Pixel lists start this long (crates/sweep/src/lists.rs, `INITIAL_CAP`).
const INITIAL_LIST_CAP: u64 = 4;
/// Per-leaf metadata, bytes: the decoded table entry (40), span (16), value range (8), `Leaf`
/// (36), grid index (4), visibility order (8), plan (24), and the file plan decoded at open
/// (16), which the allocator may keep after freeing it. (The mapped header's pages are dropped
/// once decoded, crates/octree/src/store/read.rs.)
const BYTES_PER_LEAF: u64 = 40 + 16 + 8 + 36 + 4 + 8 + 24 + 16;
/// Per-node metadata, bytes: `Node` (44), range (8), and the node table decoded at open (52,
/// freed after it is checked).
const BYTES_PER_NODE: u64 = 44 + 8 + 52;

/// The figures of one render that the bound depends on.
struct Case {
    leaves: u64,
    nodes: u64,
    longest_list: u64,
}

/// The bound of docs/out-of-core.md above a baseline measured with the same image size,
/// tile size and threads (which holds the binary, the image buffers and the thread stacks):
/// per thread, one leaf's f32 copy, its mapped pages, the sweep scratch and one tile's lists
/// and colours; plus the released leaves' pages not yet dropped and the per-leaf and per-node
/// tables.
fn bound_above_baseline(c: &Case, sample_bytes: u64) -> u64 {
    // A leaf stores (L + 1) owned vertices plus one ghost vertex each side per axis.
    let padded = (LEAF_SIZE + 3).pow(3);
    let leaf_f32 = padded * F32_BYTES;
    let mapped = (padded * sample_bytes).div_ceil(PAGE) * PAGE + FAULT_AROUND;
    // Vec growth may leave a buffer at twice the largest box swept so far.
    let sweep = 2 * SWEEP_BYTES_PER_VERTEX * (LEAF_SIZE + 1).pow(3);
    // A list grows by doubling when full, so its capacity is the next power of two of the
    // longest list; while it grows, the old and the new entries coexist (1.5x).
    let cap = INITIAL_LIST_CAP.max(c.longest_list.next_power_of_two());
    let pixel = 4 + ENTRY_BYTES * cap * 3 / 2 + 32;
    let tile = TILE_SIZE * TILE_SIZE * (pixel + 32);
    let per_thread = leaf_f32 + mapped + sweep + tile;
    THREADS * per_thread + RELEASE_BATCH + c.leaves * BYTES_PER_LEAF + c.nodes * BYTES_PER_NODE
}

/// Generates a Marschner–Lobb f32 store of `n^3` vertices at `path`; returns its size.
fn generate(dir: &Path, path: &str, n: u64) -> u64 {
    let dims = format!("{n},{n},{n}");
    let leaf = LEAF_SIZE.to_string();
    run_ok(
        dir,
        &[
            "generate",
            "ml",
            "--dims",
            &dims,
            "--dtype",
            "f32",
            "--leaf-size",
            &leaf,
            "--quiet",
            "--output",
            path,
        ],
    );
    std::fs::metadata(dir.join(path)).expect("store").len()
}

/// Renders `volume` at `edge x edge` under `schedule` on the test's threads, with `extra`
/// flags (among them `--output`); returns the --stats JSON.
fn render_with(
    dir: &Path,
    volume: &str,
    edge: u64,
    schedule: &str,
    extra: &[&str],
) -> serde_json::Value {
    let (size, threads) = (format!("{edge}x{edge}"), THREADS.to_string());
    let stats = format!("{volume}-{edge}-{schedule}.json");
    let mut args = vec![
        "render",
        volume,
        "--size",
        &size,
        "--threads",
        &threads,
        "--schedule",
        schedule,
        "--stats",
        &stats,
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run_ok(dir, &args);
    read_json(&dir.join(&stats))
}

/// Renders `volume` with the test's image, tile and thread settings; returns the --stats JSON.
fn render(dir: &Path, volume: &str) -> serde_json::Value {
    let tile = TILE_SIZE.to_string();
    let flags = [
        "--output",
        "out.exr",
        "--rotate",
        "30,45,0",
        "--tile-size",
        &tile,
    ];
    render_with(dir, volume, IMAGE, "tiles", &flags)
}

fn field(json: &serde_json::Value, key: &str) -> u64 {
    json[key]
        .as_u64()
        .unwrap_or_else(|| panic!("stats key {key} missing in {json}"))
}

#[test]
#[cfg(target_os = "linux")]
fn peak_rss_of_an_out_of_core_render_stays_under_the_bound() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    generate(dir, "tiny.przs", 8);
    let store_bytes = generate(dir, "ml256.przs", 256);
    let baseline = field(&render(dir, "tiny.przs"), "peak_rss_bytes");
    let stats = render(dir, "ml256.przs");
    let peak = field(&stats, "peak_rss_bytes");
    let info: serde_json::Value =
        serde_json::from_str(&run_ok(dir, &["info", "ml256.przs", "--json"]).stdout).unwrap();
    let case = Case {
        leaves: field(&info, "leaves"),
        nodes: field(&info, "nodes"),
        longest_list: field(&stats, "longest_list"),
    };
    // The render must have read most of the volume for the figure to mean anything.
    assert!(field(&stats, "leaves_loaded") >= case.leaves / 2, "{stats}");
    let bound = baseline + bound_above_baseline(&case, F32_BYTES);
    eprintln!(
        "peak {peak} B, baseline {baseline} B, bound {bound} B, store {store_bytes} B ({} leaves)",
        case.leaves
    );
    assert!(
        peak <= bound,
        "peak RSS {peak} B over the bound {bound} B (baseline {baseline} B)"
    );
    assert!(
        peak < store_bytes / 3,
        "peak RSS {peak} B is not well under the store's {store_bytes} B"
    );
}

/// The peak resident set of a render of `volume` at `edge x edge` under `schedule`.
fn peak_at(dir: &Path, volume: &str, edge: u64, schedule: &str) -> u64 {
    let stats = render_with(dir, volume, edge, schedule, &["--output", "out.png"]);
    field(&stats, "peak_rss_bytes")
}

/// The image term `I` of docs/out-of-core.md's bound, per pixel: the f64 accumulator (32 B)
/// and the f32 image (16 B) under `leaves`, and under `tiles` also the finished tiles' f64
/// colours (32 B) until they are copied in, while the f32 image is made after they are gone.
/// Measured as the growth of the peak between two image sizes of a one-leaf store, so that
/// nothing but the image grows.
#[test]
#[cfg(target_os = "linux")]
fn the_image_costs_the_bytes_per_pixel_the_bound_says() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    generate(dir, "tiny.przs", 8);
    let (small, big) = (256u64, 1024u64);
    let pixels = (big * big - small * small) as f64;
    for (schedule, bound) in [("leaves", 48.0), ("tiles", 64.0)] {
        let grown = peak_at(dir, "tiny.przs", big, schedule) as f64
            - peak_at(dir, "tiny.przs", small, schedule) as f64;
        let per_pixel = grown / pixels;
        eprintln!("{schedule}: {per_pixel:.1} B per pixel (bound {bound})");
        // A little over for the allocator's rounding and the PNG encoder's buffers.
        assert!(
            per_pixel <= bound * 1.05,
            "{schedule}: the image costs {per_pixel:.1} B per pixel, over the bound's {bound}"
        );
        // And the measure measures: the accumulator alone is 32 B per pixel.
        assert!(
            per_pixel >= 32.0,
            "{schedule}: {per_pixel:.1} B per pixel is less than the accumulator"
        );
    }
}
