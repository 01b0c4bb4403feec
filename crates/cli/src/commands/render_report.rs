//! What `przsweep render` does after rendering, in one process and under MPI alike: the
//! --stats keys every render has, the keys of a render job's report, the progress bar, and
//! the image and stats committed together.

use crate::args::RenderArgs;
use przsweep_cluster::JobReport;
use przsweep_octree::store::{commit_all, remove_stale_temps, AtomicOutput};
use przsweep_octree::{Error, Result};
use przsweep_sweep::integrate::IntegratorKind;
use serde_json::{Map, Value};
use std::io::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use super::render_prepare::Prepared;

/// Writes the image and, when asked, the --stats JSON, each to a temp file, and renames them
/// into place together: a failure to write either leaves neither (and no temp file).
pub(super) fn commit_outputs(
    a: &RenderArgs,
    image: &przsweep_sweep::image_out::Image,
    background: [f32; 3],
    png: przsweep_sweep::image_out::PngOptions,
    stats: Option<serde_json::Map<String, serde_json::Value>>,
) -> Result<()> {
    // Temp files a killed render (SIGKILL) left for these targets go first.
    remove_stale_temps(&a.output);
    if let Some(path) = &a.stats {
        remove_stale_temps(path);
    }
    let image_out = AtomicOutput::create(&a.output)?;
    przsweep_sweep::image_out::encode_image(&image_out, image, background, png)?;
    let mut outputs = vec![image_out];
    if let (Some(path), Some(json)) = (&a.stats, stats) {
        outputs.push(stats_output(path, json)?);
    }
    commit_all(outputs)
}

/// The --stats JSON written to its temp file (stale temps of `path` removed first).
pub(super) fn stats_output(
    path: &Path,
    json: serde_json::Map<String, serde_json::Value>,
) -> Result<AtomicOutput> {
    remove_stale_temps(path);
    let text = format!("{:#}\n", serde_json::Value::Object(json));
    let stats_out = AtomicOutput::create(path)?;
    stats_out
        .file()
        .write_all(text.as_bytes())
        .map_err(|e| Error::io(path, "writing stats", e))?;
    Ok(stats_out)
}

/// Runs `run` while a thread draws a bar of `total` from `counter`; no bar and no thread when
/// `show` is false or stderr is not a terminal.
pub(super) fn with_bar<T>(
    total: u64,
    message: &str,
    counter: &AtomicU64,
    show: bool,
    run: impl FnOnce() -> T,
) -> T {
    let bar = przsweep_octree::progress::bar(total, message, show);
    if bar.is_hidden() {
        return run();
    }
    let done = AtomicBool::new(false);
    let out = std::thread::scope(|scope| {
        let drawer = scope.spawn(|| {
            while !done.load(Ordering::Acquire) {
                bar.set_position(counter.load(Ordering::Relaxed));
                std::thread::park_timeout(Duration::from_millis(100));
            }
        });
        let out = run();
        done.store(true, Ordering::Release);
        drawer.thread().unpark();
        out
    });
    bar.finish_and_clear();
    out
}

/// The --stats keys that do not depend on how the image was made.
pub(super) fn common_stats(
    a: &RenderArgs,
    p: &Prepared,
    ranks: usize,
    threads: usize,
) -> serde_json::Map<String, serde_json::Value> {
    let json = serde_json::json!({
        "leaves_total": p.source.layout().leaves().len(),
        "ranks": ranks,
        "threads": threads,
        "schedule": p.strategy.schedule.name(),
        "integrator": p.scene.integrator.name(),
        "engine": p.scene.engine.name(),
        "mode": p.scene.mode.name(),
        "subdivide": match p.scene.integrator { IntegratorKind::Trilinear { subdivide } => subdivide, _ => 0 },
        "slice_step": match p.scene.integrator { IntegratorKind::Slices { step } => step, _ => 0 },
        "size": p.scene.camera.size,
        "rotate": p.scene.camera.rotate,
        "view": p.scene.view.map(|v| v.name()),
        "zoom": p.camera.zoom,
        "focus": p.focus,
        "fit": p.scene.fit,
        "volume": a.volume.display().to_string(),
        "transfer_function": super::render_look::tf_stats(p),
    });
    json.as_object().cloned().unwrap_or_default()
}

/// Adds `peak_rss_bytes` (the library's reading) to the --stats JSON when it is known (the
/// key is left out elsewhere).
pub(super) fn insert_peak_rss(
    json: &mut serde_json::Map<String, serde_json::Value>,
    peak_rss: Option<u64>,
) {
    if let Some(bytes) = peak_rss {
        json.insert("peak_rss_bytes".into(), bytes.into());
    }
}

/// The number of threads rayon's global pool uses.
pub(super) fn rayon_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The --stats keys of a render job's counters, the same for a whole render and for one
/// frame of an orbit, in one process and under MPI.
pub(super) fn counter_stats(r: &JobReport) -> Map<String, Value> {
    let c = &r.counters;
    let json = serde_json::json!({
        "leaves_loaded": c.leaves_loaded,
        "bytes_read": c.bytes_read,
        "faces_projected": c.faces_projected,
        "crossings": c.crossings,
        "segments": c.segments,
        "gradient_evaluations": c.gradient_evaluations,
        "leaves_skipped_empty": r.leaves_skipped_empty,
        "leaves_skipped_opaque": c.leaves_skipped_opaque,
        "leaves_clipped": r.leaves_clipped,
    });
    json.as_object().cloned().unwrap_or_default()
}

/// The --stats keys of a render on one rank beyond [`counter_stats`]: what the render
/// driver's tiles and lists did.
pub(super) fn driver_stats(r: &JobReport) -> Map<String, Value> {
    let json = serde_json::json!({
        "longest_list": r.counters.longest_list,
        "leaves_skipped_mode": r.counters.leaves_skipped_mode,
        "tile_size": r.tile_size,
    });
    json.as_object().cloned().unwrap_or_default()
}
