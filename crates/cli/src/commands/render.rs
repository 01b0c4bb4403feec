//! `przsweep render`: a store (out of core) or an input volume (read into memory) to an image.

use crate::args::RenderArgs;
use crate::volume::{is_store, open_input};
use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::store::{OpenOptions, Store, DEFAULT_LEAF_SIZE};
use przsweep_octree::{Error, Result};
use przsweep_sweep::camera::View;
use przsweep_sweep::image_out::write_image;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::{render as render_volume, RenderOptions, Schedule};
use przsweep_sweep::scene::{
    check_image_size, default_transfer_for_range, transfer_from_rows, Scene,
};
use przsweep_sweep::transfer::TransferFunction;
use std::path::Path;
use std::time::Instant;

/// Renders `a.volume` as the scene and flags say, and writes the image (and stats).
pub fn render(a: &RenderArgs) -> Result<()> {
    let scene = resolve_scene(a)?;
    let opened = Instant::now();
    let source = open_volume(a)?;
    let (lo, hi) = value_range(source.as_ref());
    let tf = match (&a.tf, &scene.transfer) {
        (Some(text), _) => {
            parse_tf(text).map_err(|m| Error::new(&a.volume, format!("--tf: {m}")))?
        }
        (None, Some(tf)) => tf.clone(),
        (None, None) => default_transfer_for_range(lo as f64, hi as f64),
    };
    let info = source.info().clone();
    let view = View::new(&scene.camera, info.dims, info.spacing);
    let schedule = match a.schedule.as_deref() {
        None | Some("tiles") => Schedule::Tiles,
        Some("leaves") => Schedule::Leaves,
        Some(s) => {
            return Err(Error::new(
                &a.volume,
                format!("unknown --schedule {s:?} (tiles, leaves)"),
            ))
        }
    };
    let opts = RenderOptions {
        integrator: scene.integrator,
        threads: a.threads.unwrap_or(0),
        schedule,
        ..RenderOptions::default()
    };
    let out = render_volume(source.as_ref(), &view, &tf, &opts)?;
    let seconds = opened.elapsed().as_secs_f64();
    write_image(&a.output, &out.image, scene.background.map(|c| c as f32))?;
    if let Some(stats_path) = &a.stats {
        let threads = if opts.threads == 0 {
            rayon_threads()
        } else {
            opts.threads
        };
        let json = serde_json::json!({
            "seconds": seconds,
            "leaves_total": source.layout().leaves().len(),
            "leaves_loaded": source.leaves_loaded(),
            "bytes_read": source.bytes_read(),
            "faces_projected": out.stats.faces_projected,
            "segments": out.stats.segments,
            "longest_list": out.stats.longest_list,
            "leaves_skipped_empty": out.stats.leaves_skipped_empty,
            "leaves_skipped_opaque": out.stats.leaves_skipped_opaque,
            "gradient_evaluations": out.stats.gradient_evaluations,
            "ranks": 1,
            "threads": threads,
            "schedule": a.schedule.as_deref().unwrap_or("tiles"),
            "integrator": scene.integrator.name(),
            "subdivide": match scene.integrator { IntegratorKind::Trilinear { subdivide } => subdivide, _ => 0 },
            "size": scene.camera.size,
            "rotate": scene.camera.rotate,
            "volume": a.volume.display().to_string(),
        });
        write_text_atomic(stats_path, &format!("{json:#}\n"))?;
    }
    Ok(())
}

/// The scene file (if any) with the command-line flags applied over it.
fn resolve_scene(a: &RenderArgs) -> Result<Scene> {
    let mut scene = match &a.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::default(),
    };
    if let Some(size) = a.size {
        scene.camera.size = size;
    }
    check_image_size(scene.camera.size).map_err(|m| Error::new(&a.volume, m))?;
    if let Some(r) = a.rotate {
        scene.camera.rotate = r;
    }
    if let Some(z) = a.zoom {
        if !(z.is_finite() && z > 0.0) {
            return Err(Error::new(
                &a.volume,
                format!("--zoom {z}: must be a positive number"),
            ));
        }
        scene.camera.zoom = z;
    }
    if let Some(name) = &a.integrator {
        let kind: IntegratorKind = name.parse().map_err(|m: String| Error::new(&a.volume, m))?;
        scene.integrator = match (kind, scene.subdivide) {
            (IntegratorKind::Trilinear { .. }, Some(n)) => kind.with_subdivide(n),
            _ => kind,
        };
    }
    if let Some(n) = a.subdivide {
        if n == 0 {
            return Err(Error::new(&a.volume, "--subdivide must be at least 1"));
        }
        scene.integrator = scene.integrator.with_subdivide(n);
    }
    Ok(scene)
}

/// Opens a store by its magic, or reads an input volume into memory (in core, as asked).
fn open_volume(a: &RenderArgs) -> Result<Box<dyn BrickSource>> {
    if is_store(&a.volume)? {
        let store = Store::open(
            &a.volume,
            &OpenOptions {
                verify_checksums: !a.no_verify,
            },
        )?;
        return Ok(Box::new(store));
    }
    let mut src = open_input(&a.volume, &a.input_args)?;
    let vol = InCoreVolume::from_source(src.as_mut(), a.leaf_size.unwrap_or(DEFAULT_LEAF_SIZE))?;
    Ok(Box::new(vol))
}

/// The value range over all leaves (from the octree root, no sample read).
fn value_range(source: &dyn BrickSource) -> (f32, f32) {
    source.node_range(0)
}

/// Parses `V:R,G,B,TAU;V:R,G,B,TAU;...` (the peers' --tf syntax).
fn parse_tf(text: &str) -> std::result::Result<TransferFunction, String> {
    let mut rows = Vec::new();
    for (n, part) in text.split(';').filter(|p| !p.trim().is_empty()).enumerate() {
        let (v, rest) = part
            .split_once(':')
            .ok_or_else(|| format!("point {}: expected V:R,G,B,TAU, got {part:?}", n + 1))?;
        let mut row = vec![v
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("point {}: bad value {v:?}", n + 1))?];
        for c in rest.split(',') {
            row.push(
                c.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("point {}: bad number {c:?}", n + 1))?,
            );
        }
        rows.push(row);
    }
    transfer_from_rows(&rows)
}

/// The number of threads rayon's global pool uses.
fn rayon_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Writes `text` to `path` through a temporary file renamed into place.
fn write_text_atomic(path: &Path, text: &str) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(|e| Error::io(path, "writing stats", e))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, "writing stats", e)
    })
}
