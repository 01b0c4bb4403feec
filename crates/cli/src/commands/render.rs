//! `przsweep render`: a store (out of core) or an input volume (read into memory) to an image.

use crate::args::RenderArgs;
use przsweep_octree::Result;
use przsweep_sweep::render::{render as render_volume, work_units, RenderOptions, RenderOutput};

use super::render_prepare::{background, prepare, render_options, Prepared};
use super::render_report::{
    commit_outputs, common_stats, insert_peak_rss, peak_rss_bytes, rayon_threads, with_bar,
};

/// Renders `a.volume` as the scene and flags say, and writes the image (and stats).
pub fn render(a: &RenderArgs) -> Result<()> {
    #[cfg(feature = "mpi")]
    if super::render_mpi::under_mpi_launcher() {
        return super::render_mpi::render(a);
    }
    let p = prepare(a)?;
    super::render_look::warn_if_empty(a, &p);
    let opts = render_options(a, &p);
    if let Some(frames) = p.orbit {
        return super::render_orbit::render_orbit(a, &p, &opts, frames);
    }
    let out = render_with_bar(&p, &opts, !a.quiet)?;
    let seconds = p.opened.elapsed().as_secs_f64();
    // Read at the end of the render, before the image writer's buffers (docs/out-of-core.md).
    let peak_rss = peak_rss_bytes();
    let mut stats = None;
    if a.stats.is_some() {
        let threads = if opts.threads == 0 {
            rayon_threads()
        } else {
            opts.threads
        };
        let mut json = common_stats(a, &p, 1, threads);
        json.extend(
            serde_json::json!({
                "seconds": seconds,
                "leaves_loaded": p.source.leaves_loaded(),
                "bytes_read": p.source.bytes_read(),
                "faces_projected": out.stats.faces_projected,
                "crossings": out.stats.crossings,
                "segments": out.stats.segments,
                "longest_list": out.stats.longest_list,
                "leaves_skipped_empty": out.stats.leaves_skipped_empty,
                "leaves_skipped_opaque": out.stats.leaves_skipped_opaque,
                "leaves_skipped_mode": out.stats.leaves_skipped_mode,
                "leaves_clipped": out.stats.leaves_clipped,
                "gradient_evaluations": out.stats.gradient_evaluations,
                "tile_size": opts.tile_size,
            })
            .as_object()
            .cloned()
            .unwrap_or_default(),
        );
        insert_peak_rss(&mut json, peak_rss);
        stats = Some(json);
    }
    let (image, png) = super::render_look::finish_image(a, &p, out.image);
    commit_outputs(a, &image, background(&p.scene), png, stats)
}

/// Renders while a thread draws a bar from `opts.progress` (tiles or leaves done); no bar
/// and no thread when `show` is false or stderr is not a terminal.
fn render_with_bar(p: &Prepared, opts: &RenderOptions, show: bool) -> Result<RenderOutput> {
    let run = || render_volume(p.source.as_ref(), &p.view, &p.tf, opts);
    let Some(counter) = opts.progress.as_deref() else {
        return run();
    };
    let total = work_units(p.source.as_ref(), &p.view, &p.tf, opts);
    with_bar(total, "render", counter, show, run)
}
