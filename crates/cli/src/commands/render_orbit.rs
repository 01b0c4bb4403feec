//! `render --orbit N`: a turntable of N frames about the image's vertical axis, frame `f`
//! with the rotation `Ry(360 f / N) R`, written as IMAGE with the frame number before the
//! extension. The volume is opened, the transfer function chosen and --fit computed once
//! (`prepare`); each frame is one render job of the same source. Frames go to temp files that are
//! renamed into place together at the end, with --stats: a failure leaves none of them. The
//! MPI loop (`render_mpi.rs`) uses the same [`FrameFiles`] and [`orbit_stats`].

use super::render::job_error;
use super::render_prepare::{background, frame_tables, render_job, Prepared};
use super::render_report::{common_stats, counter_stats, insert_peak_rss, stats_output, with_bar};
use crate::args::RenderArgs;
use przsweep_cluster::peak_rss_bytes;
use przsweep_octree::store::{commit_all, remove_stale_temps, AtomicOutput};
use przsweep_octree::{Error, Result};
use przsweep_sweep::image_out::{encode_image, Image, PngOptions};
use przsweep_sweep::render::RenderOptions;
use serde_json::{Map, Value};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::Instant;

/// The largest --orbit: a frame every 0.0036 degrees, far past any turntable.
pub(super) const MAX_ORBIT_FRAMES: u64 = 100_000;

/// The checked --orbit frame count (`None` without the flag).
pub(super) fn orbit_frames(a: &RenderArgs) -> Result<Option<u32>> {
    match a.orbit {
        None => Ok(None),
        Some(0) => Err(Error::new(
            &a.output,
            "--orbit 0: at least 1 frame is needed",
        )),
        Some(n) if n > MAX_ORBIT_FRAMES => Err(Error::new(
            &a.output,
            format!("--orbit {n}: at most {MAX_ORBIT_FRAMES} frames"),
        )),
        Some(n) => Ok(Some(n as u32)),
    }
}

/// Digits of the frame numbers of a `frames`-frame orbit: 4, more when `frames > 10000`.
fn frame_digits(frames: u32) -> usize {
    frames.saturating_sub(1).to_string().len().max(4)
}

/// The file of frame `frame` of `frames`: `out.png` -> `out_0000.png`.
pub(super) fn frame_path(output: &Path, frame: u32, frames: u32) -> PathBuf {
    let mut name = OsString::from(output.file_stem().unwrap_or_default());
    name.push(format!("_{frame:0width$}", width = frame_digits(frames)));
    if let Some(ext) = output.extension() {
        name.push(".");
        name.push(ext);
    }
    output.with_file_name(name)
}

/// The image files a render writes: IMAGE, or every frame of an orbit.
pub(super) fn output_targets(a: &RenderArgs) -> Result<Vec<PathBuf>> {
    Ok(match orbit_frames(a)? {
        None => vec![a.output.clone()],
        Some(n) => (0..n).map(|f| frame_path(&a.output, f, n)).collect(),
    })
}

/// The frames written so far, each in its temp file until [`FrameFiles::commit`]; dropping
/// it removes them.
pub(super) struct FrameFiles {
    /// IMAGE as given.
    output: PathBuf,
    /// The number of frames.
    frames: u32,
    /// The frames' temp files, in frame order.
    outputs: Vec<AtomicOutput>,
}

impl FrameFiles {
    /// No frames yet of a `frames`-frame orbit of `a.output`.
    pub(super) fn new(a: &RenderArgs, frames: u32) -> FrameFiles {
        FrameFiles {
            output: a.output.clone(),
            frames,
            outputs: Vec::new(),
        }
    }

    /// Writes frame `frame` to its temp file.
    pub(super) fn write(
        &mut self,
        frame: u32,
        image: &Image,
        background: [f32; 3],
        png: PngOptions,
    ) -> Result<()> {
        let target = frame_path(&self.output, frame, self.frames);
        // Temp files a killed orbit (SIGKILL) left for this frame go first.
        remove_stale_temps(&target);
        let mut out = AtomicOutput::create(&target)?;
        encode_image(&out, image, background, png)?;
        // Synced and closed now: an orbit of many frames keeps no file open per frame.
        out.finish()?;
        self.outputs.push(out);
        Ok(())
    }

    /// Renames every frame and, when asked, the --stats JSON into place together.
    pub(super) fn commit(
        mut self,
        a: &RenderArgs,
        stats: Option<Map<String, Value>>,
    ) -> Result<()> {
        if let (Some(path), Some(json)) = (&a.stats, stats) {
            self.outputs.push(stats_output(path, json)?);
        }
        commit_all(self.outputs)
    }
}

/// The --stats keys of an orbit from its per-frame records: `orbit` (N), `frames` (the
/// records), every counter summed over the frames, `seconds` (from the volume opened to the
/// last frame ready, without writing frames) and `write_seconds`.
pub(super) fn orbit_stats(
    records: Vec<Map<String, Value>>,
    seconds: f64,
    write_seconds: f64,
) -> Map<String, Value> {
    let mut json = Map::new();
    for record in &records {
        for (key, value) in record {
            if matches!(key.as_str(), "frame" | "seconds" | "load_balance") {
                continue;
            }
            if let Some(n) = value.as_u64() {
                let sum = json.get(key).and_then(Value::as_u64).unwrap_or(0);
                json.insert(key.clone(), (sum + n).into());
            }
        }
    }
    json.insert("orbit".into(), records.len().into());
    json.insert("seconds".into(), seconds.into());
    json.insert("write_seconds".into(), write_seconds.into());
    let frames = records.into_iter().map(Value::Object).collect();
    json.insert("frames".into(), Value::Array(frames));
    json
}

/// Renders the `frames` frames of an orbit in this process, each one render job of one rank,
/// and commits them with --stats.
pub(super) fn render_orbit(
    a: &RenderArgs,
    p: &Prepared,
    opts: &RenderOptions,
    frames: u32,
) -> Result<()> {
    let counter = opts
        .progress
        .clone()
        .unwrap_or_else(|| Arc::new(AtomicU64::new(0)));
    // The leaves the settings leave out and the transfer function's tables are made once
    // for all frames; each frame only orders the leaves for its view.
    let (leaf_table, tf_tables) = frame_tables(p, opts);
    let opts = RenderOptions {
        progress: Some(counter.clone()),
        leaf_table: Some(leaf_table),
        tf_tables: Some(tf_tables),
        ..opts.clone()
    };
    // One bar over every frame's tiles (or leaves).
    let total: u64 = (0..frames)
        .map(|f| render_job(p, &p.frame_view(f), &opts).work_units())
        .sum();
    let mut files = FrameFiles::new(a, frames);
    let mut records = Vec::with_capacity(frames as usize);
    let mut write_seconds = 0.0;
    let mut longest_list = 0;
    let mut threads = 0;
    with_bar(total, "orbit", &counter, !a.quiet, || -> Result<()> {
        for f in 0..frames {
            let view = p.frame_view(f);
            let out = render_job(p, &view, &opts)
                .run_in_process(1)
                .map_err(|e| job_error(a, e))?;
            let report = &out.report;
            longest_list = longest_list.max(report.counters.longest_list);
            threads = report.threads;
            let mut record = Map::new();
            record.insert("frame".into(), f.into());
            record.insert("seconds".into(), report.seconds.into());
            record.extend(counter_stats(report));
            records.push(record);
            let writing = Instant::now();
            let (image, png) = super::render_look::finish_image(a, p, out.image);
            files.write(f, &image, background(&p.scene), png)?;
            write_seconds += writing.elapsed().as_secs_f64();
        }
        Ok(())
    })?;
    let seconds = p.opened.elapsed().as_secs_f64() - write_seconds;
    let peak_rss = peak_rss_bytes();
    let stats = a.stats.as_ref().map(|_| {
        let mut json = common_stats(a, p, 1, threads);
        json.extend(orbit_stats(records, seconds, write_seconds));
        json.insert("tile_size".into(), opts.tile_size.into());
        json.insert("longest_list".into(), longest_list.into());
        insert_peak_rss(&mut json, peak_rss);
        json
    });
    files.commit(a, stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_names_put_the_number_before_the_extension() {
        let p = Path::new("dir/out.png");
        assert_eq!(frame_path(p, 0, 36), Path::new("dir/out_0000.png"));
        assert_eq!(frame_path(p, 35, 36), Path::new("dir/out_0035.png"));
        assert_eq!(frame_path(p, 9999, 10000), Path::new("dir/out_9999.png"));
        assert_eq!(frame_path(p, 7, 10001), Path::new("dir/out_00007.png"));
        assert_eq!(frame_path(p, 10000, 10001), Path::new("dir/out_10000.png"));
        assert_eq!(
            frame_path(Path::new("a.b.exr"), 3, 4),
            Path::new("a.b_0003.exr")
        );
    }

    #[test]
    fn orbit_stats_sum_the_counters_and_keep_the_frames() {
        let frame = |f: u64, s: f64| {
            serde_json::json!({"frame": f, "seconds": s, "crossings": 10 * f + 1, "load_balance": 1.5})
                .as_object()
                .cloned()
                .unwrap()
        };
        let json = orbit_stats(vec![frame(0, 0.5), frame(1, 0.25)], 2.0, 0.1);
        assert_eq!(json["crossings"], 12);
        assert_eq!(json["orbit"], 2);
        assert_eq!(json["seconds"], 2.0);
        assert!(!json.contains_key("load_balance") && !json.contains_key("frame"));
        assert_eq!(json["frames"][1]["seconds"], 0.25);
    }
}
