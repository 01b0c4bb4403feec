//! `render`'s transfer-function choice (--tf, --tf-preset with --tf-shift, --colormap, --tf-file, the scene,
//! or a default from the volume), the empty-image warning, and the image output options
//! (--transparent, --png16, --legend).

use super::render_prepare::{parse_tf_rows, value_range, Prepared};
use crate::args::{RenderArgs, TfAlpha};
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::{Error, Result};
use przsweep_sweep::auto_transfer::default_transfer_for_leaves;
use przsweep_sweep::colormaps::colormap_transfer;
use przsweep_sweep::image_out::{Image, PngOptions};
use przsweep_sweep::legend::draw_legend;
use przsweep_sweep::opacity::check_unit_distance;
use przsweep_sweep::presets::{preset, shifted};
use przsweep_sweep::scene::{transfer_from_rows, Scene};
use przsweep_sweep::tf_import::load_transfer_file;
use przsweep_sweep::transfer::TransferFunction;
use przsweep_sweep::transfer_spec::transfer_from_opacity_rows;

/// The transfer function and where it came from: a flag (at most one of --tf, --tf-preset,
/// --colormap, --tf-file), else the scene's, else a default from the volume's leaf ranges.
pub(super) fn choose_transfer(
    a: &RenderArgs,
    scene: &Scene,
    source: &dyn BrickSource,
) -> Result<(TransferFunction, &'static str)> {
    let look = &a.look;
    let bad = |m: String| Error::new(&a.volume, m);
    let flags = [
        a.tf.is_some(),
        look.tf_preset.is_some(),
        look.colormap.is_some(),
        look.tf_file.is_some(),
    ];
    if flags.iter().filter(|&&f| f).count() > 1 {
        return Err(bad(
            "--tf, --tf-preset, --colormap and --tf-file exclude one another".into(),
        ));
    }
    let u = look.unit_distance.unwrap_or(1.0);
    check_unit_distance(u).map_err(|m| bad(format!("--unit-distance: {m}")))?;
    let opacity = look.tf_alpha == Some(TfAlpha::Opacity);
    if look.tf_alpha.is_some() && a.tf.is_none() {
        return Err(bad("--tf-alpha goes with --tf".into()));
    }
    let (lo, hi) = value_range(source);
    let range = (lo as f64, hi as f64);
    if let Some(text) = &a.tf {
        let tf = parse_tf_rows(text).and_then(|rows| {
            if opacity {
                transfer_from_opacity_rows(&rows, u)
            } else {
                transfer_from_rows(&rows)
            }
            .map_err(|e| e.to_string())
        });
        return Ok((tf.map_err(|m| bad(format!("--tf: {m}")))?, "command line"));
    }
    if look.tf_shift.is_some() && look.tf_preset.is_none() {
        return Err(bad("--tf-shift goes with --tf-preset".into()));
    }
    if let Some(name) = &look.tf_preset {
        let mut tf = preset(name, u, range).map_err(|m| bad(format!("--tf-preset: {m}")))?;
        if let Some(shift) = look.tf_shift {
            tf = shifted(&tf, shift).map_err(|m| bad(format!("--tf-shift: {m}")))?;
        }
        return Ok((tf, "preset"));
    }
    if let Some(name) = &look.colormap {
        let tf =
            colormap_transfer(name, None, range, u).map_err(|m| bad(format!("--colormap: {m}")))?;
        return Ok((tf, "command line"));
    }
    if let Some(path) = &look.tf_file {
        return Ok((load_transfer_file(path, u)?, "file"));
    }
    if let Some(spec) = &scene.transfer_spec {
        let tf = spec
            .resolve(range)
            .map_err(|m| bad(format!("[transfer]: {m}")))?;
        return Ok((tf, scene.transfer_source));
    }
    if let Some(tf) = &scene.transfer {
        return Ok((tf.clone(), "scene"));
    }
    let leaves: Vec<(f32, f32)> = (0..source.layout().leaves().len())
        .map(|l| source.leaf_range(l))
        .collect();
    let info = source.info();
    let diagonal: f64 = (0..3)
        .map(|row| {
            (0..3)
                .map(|c| info.axes.cols[c][row] * info.dims[c].saturating_sub(1) as f64)
                .sum::<f64>()
                .powi(2)
        })
        .sum::<f64>()
        .sqrt();
    Ok((
        default_transfer_for_leaves(&leaves, range, diagonal),
        "default",
    ))
}

/// Prints one `warning:` line when the transfer function has zero extinction over the whole
/// value range of the volume (the image will be empty); the render goes on. Called by one
/// process only (rank 0 under MPI).
pub(super) fn warn_if_empty(a: &RenderArgs, p: &Prepared) {
    let (lo, hi) = value_range(p.source.as_ref());
    let range = (lo as f64, hi as f64);
    if p.scene.mode.is_composite() {
        if p.tf.is_zero_on(range.0, range.1) {
            eprintln!(
                "warning: {}: the transfer function is zero over the volume's whole value range [{}, {}]; the image will be empty",
                a.volume.display(),
                range.0,
                range.1
            );
        }
    } else if p.tf.is_black_on(range.0, range.1) {
        // A per-ray statistic shows the colour at the value found; extinction is unused.
        eprintln!(
            "warning: {}: the transfer function's colour is black over the volume's whole value range [{}, {}]; the {} image will be black",
            a.volume.display(),
            range.0,
            range.1,
            p.scene.mode.name()
        );
    }
}

/// The `transfer_function` object of --stats: its source and its control points
/// `[v, r, g, b, tau]`.
pub(super) fn tf_stats(p: &Prepared) -> serde_json::Value {
    let points: Vec<[f64; 5]> =
        p.tf.points()
            .iter()
            .map(|q| [q.v, q.rgb[0], q.rgb[1], q.rgb[2], q.tau])
            .collect();
    serde_json::json!({ "source": p.tf_source, "points": points })
}

/// The image as the look flags want it written: the legend drawn in (`--legend`), and the PNG
/// options (`--transparent`, `--png16`).
pub(super) fn finish_image(a: &RenderArgs, p: &Prepared, mut image: Image) -> (Image, PngOptions) {
    if a.look.legend {
        let (lo, hi) = value_range(p.source.as_ref());
        draw_legend(&mut image, &p.tf, (lo as f64, hi as f64));
    }
    let png = PngOptions {
        transparent: a.look.transparent,
        sixteen_bit: a.look.png16,
    };
    (image, png)
}
