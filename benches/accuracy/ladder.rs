//! The measurements of the accuracy bench: the volumes and their transfer functions, timed
//! renders with every integrator, and the errors against the reference image.

use przsweep_octree::bricks::InCoreVolume;
use przsweep_octree::generate::{Generator, Synthetic};
use przsweep_octree::input::{self, InputOptions};
use przsweep_octree::DType;
use przsweep_sweep::camera::{Camera, View};
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::reference::render_reference;
use przsweep_sweep::render::{render, Engine, RenderOptions, Schedule};
use przsweep_sweep::scene::transfer_from_rows;
use przsweep_sweep::transfer::TransferFunction;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Leaf edge (cells) of the in-core volumes.
const LEAF_SIZE: usize = 16;

/// The median optical depth the transfer functions are scaled to (see [`scale_extinction`]).
pub const TARGET_OPTICAL_DEPTH: f64 = 2.0;

/// Ray-marcher steps per smallest grid spacing for the cross-check (and twice as many).
const MARCH_STEPS_PER_CELL: f64 = 16.0;

/// How the bench runs.
pub struct Config {
    /// Image side in pixels (square images).
    pub size: u32,
    /// The seconds-long smoke version.
    pub quick: bool,
    /// Renders per timing (the median is reported).
    pub runs: usize,
    /// Where the table, JSON and plots go.
    pub out_dir: PathBuf,
}

/// One volume with the transfer function it is rendered with.
pub struct VolumeCase {
    /// Short name for tables and the plot legend.
    pub name: String,
    /// Where it comes from, for the table's header.
    pub source: String,
    /// The samples.
    pub volume: InCoreVolume,
    /// The transfer function after [`scale_extinction`].
    pub tf: TransferFunction,
    /// The factor the extinction of the base rows was multiplied by.
    pub tau_scale: f64,
}

/// One integrator at one rotation of one volume.
#[derive(Debug, Clone)]
pub struct Measurement {
    /// [`VolumeCase::name`].
    pub volume: String,
    /// Degrees about x, y, z.
    pub rotate: [f64; 3],
    /// Display name: `slices-N`, `average`, `linear`, `exact`, `trilinear-N`, `exact (sweep)`.
    pub integrator: String,
    /// Median wall time of a render in milliseconds.
    pub time_ms: f64,
    /// Fastest of those renders in milliseconds.
    pub time_min_ms: f64,
    /// Root mean square difference from the reference over all pixels and 4 channels.
    pub rmse: f64,
    /// Largest absolute difference from the reference over all pixels and channels.
    pub max_error: f64,
    /// Median optical depth `-ln(1 - alpha)` of the reference over pixels it covers.
    pub median_depth: f64,
}

/// The reference image against the independent ray marcher at one step length.
#[derive(Debug, Clone)]
pub struct CrossCheck {
    /// [`VolumeCase::name`].
    pub volume: String,
    /// Degrees about x, y, z.
    pub rotate: [f64; 3],
    /// Ray-marcher step in world units.
    pub step: f64,
    /// RMSE of the reference against the marcher.
    pub rmse: f64,
    /// Max abs difference of the reference against the marcher.
    pub max_error: f64,
    /// Wall time of the marcher in milliseconds.
    pub time_ms: f64,
}

/// One rung of the ladder: an integrator on an engine.
#[derive(Debug, Clone, Copy)]
pub struct Setting {
    /// The integrator.
    pub kind: IntegratorKind,
    /// The per-leaf engine.
    pub engine: Engine,
}

/// The settings of the ladder, roughly cheapest first: the approximate `slices` at steps 4, 2
/// and 1, the end-value integrators, `trilinear` with more and more pieces (all on the
/// default engine, the traversal), and `exact` on the vertex sweep (the same image as the
/// traversal's to about 1e-6, at its own cost).
pub fn ladder(quick: bool) -> Vec<Setting> {
    let pieces: &[u32] = if quick { &[2, 16] } else { &[2, 4, 8, 16, 32] };
    let mut kinds: Vec<IntegratorKind> = [4, 2, 1]
        .map(|step| IntegratorKind::Slices { step })
        .to_vec();
    kinds.extend([
        IntegratorKind::Average,
        IntegratorKind::Linear,
        IntegratorKind::Exact,
    ]);
    kinds.extend(
        pieces
            .iter()
            .map(|&subdivide| IntegratorKind::Trilinear { subdivide }),
    );
    let mut settings: Vec<Setting> = kinds
        .into_iter()
        .map(|kind| Setting {
            kind,
            engine: Engine::Traverse,
        })
        .collect();
    settings.push(Setting {
        kind: IntegratorKind::Exact,
        engine: Engine::Sweep,
    });
    settings
}

/// The table name of an integrator: its command-line name, with `-N` for `trilinear`'s pieces and
/// `slices`' step.
pub fn display_name(kind: IntegratorKind) -> String {
    match kind {
        IntegratorKind::Trilinear { subdivide } => format!("trilinear-{subdivide}"),
        IntegratorKind::Slices { step } => format!("slices-{step}"),
        other => other.name().to_string(),
    }
}

/// The table name of a setting: [`display_name`], with ` (sweep)` on the vertex sweep.
pub fn setting_name(s: Setting) -> String {
    match s.engine {
        Engine::Traverse => display_name(s.kind),
        Engine::Sweep => format!("{} (sweep)", display_name(s.kind)),
    }
}

fn testdata(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/octree/testdata")
        .join(rel)
}

/// Reads a volume file into memory.
fn load(path: &Path) -> Result<InCoreVolume, String> {
    let mut src = input::open(path, &InputOptions::default()).map_err(|e| e.to_string())?;
    InCoreVolume::from_source(src.as_mut(), LEAF_SIZE).map_err(|e| e.to_string())
}

/// Multiplies the extinction of `rows` ([v, r, g, b, tau]) so that the median optical depth of
/// the axis-aligned view (rays along grid z) over the columns that absorb at all is
/// [`TARGET_OPTICAL_DEPTH`]: depth = sum_k tau(v(i, j, k)) * sz, the rectangle rule for the
/// emission-absorption integral. Without this the errors are either trivially small (nearly
/// transparent) or hidden by saturation (opaque after the first cell).
fn scale_extinction(
    volume: &InCoreVolume,
    rows: &[Vec<f64>],
) -> Result<(TransferFunction, f64), String> {
    let base = transfer_from_rows(rows).map_err(|e| e.to_string())?;
    let info = przsweep_octree::bricks::BrickSource::info(volume);
    let [nx, ny, nz] = info.dims;
    let sz = info.axes.spacing()[2];
    let samples = volume.samples();
    let mut depths: Vec<f64> = (0..nx * ny)
        .map(|col| {
            (0..nz)
                .map(|k| base.eval(samples[col + nx * ny * k] as f64).1 * sz)
                .sum::<f64>()
        })
        .filter(|&d| d > 0.0)
        .collect();
    if depths.is_empty() {
        return Err(format!(
            "{}: the transfer function absorbs nowhere",
            info.path.display()
        ));
    }
    depths.sort_by(f64::total_cmp);
    let scale = TARGET_OPTICAL_DEPTH / depths[depths.len() / 2];
    let scaled: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| vec![r[0], r[1], r[2], r[3], r[4] * scale])
        .collect();
    Ok((
        transfer_from_rows(&scaled).map_err(|e| e.to_string())?,
        scale,
    ))
}

fn case(
    name: &str,
    source: String,
    volume: InCoreVolume,
    rows: &[[f64; 5]],
) -> Result<VolumeCase, String> {
    let rows: Vec<Vec<f64>> = rows.iter().map(|r| r.to_vec()).collect();
    let (tf, tau_scale) = scale_extinction(&volume, &rows)?;
    Ok(VolumeCase {
        name: name.to_string(),
        source,
        volume,
        tf,
        tau_scale,
    })
}

/// The volumes of the bench with their transfer functions (before extinction scaling).
pub fn volume_cases(cfg: &Config) -> Result<Vec<VolumeCase>, String> {
    let n = if cfg.quick { 17 } else { 41 };
    let mut generator =
        Generator::new(Synthetic::MarschnerLobb, [n; 3], DType::F32).map_err(|e| e.to_string())?;
    let ml = InCoreVolume::from_source(&mut generator, LEAF_SIZE).map_err(|e| e.to_string())?;
    // Marschner–Lobb values lie in [0, 1]; a thin shell around the classic 0.5 isovalue and a
    // fainter one below it make sharp transfer-function features for `average`/`linear`.
    let ml_rows = [
        [0.20, 0.0, 0.0, 0.0, 0.0],
        [0.30, 0.1, 0.3, 0.9, 0.2],
        [0.40, 0.1, 0.3, 0.9, 0.0],
        [0.45, 0.0, 0.0, 0.0, 0.0],
        [0.50, 1.0, 0.7, 0.2, 1.0],
        [0.55, 0.0, 0.0, 0.0, 0.0],
    ];
    let mut cases = vec![case(
        "marschner-lobb",
        format!("Marschner–Lobb {n}^3 f32 (generated)"),
        ml,
        &ml_rows,
    )?];
    // Fuel injection: 0 is empty, the spray spans 20-255 and the jet core 180-255.
    let fuel_path = testdata("fuel.nii.gz");
    let fuel_rows = [
        [20.0, 0.0, 0.0, 0.0, 0.0],
        [60.0, 0.1, 0.2, 0.8, 0.05],
        [120.0, 0.2, 0.8, 0.3, 0.1],
        [180.0, 1.0, 0.5, 0.1, 0.2],
        [255.0, 1.0, 1.0, 0.9, 1.0],
    ];
    cases.push(case(
        "fuel",
        "fuel.nii.gz 64x33x32 u8".into(),
        load(&fuel_path)?,
        &fuel_rows,
    )?);
    if !cfg.quick {
        // CT head: skin near 500, soft tissue 900-1150, bone 1150 up to 3926.
        let head_rows = [
            [400.0, 0.0, 0.0, 0.0, 0.0],
            [500.0, 0.9, 0.6, 0.5, 0.02],
            [600.0, 0.0, 0.0, 0.0, 0.0],
            [900.0, 0.8, 0.2, 0.2, 0.0],
            [1100.0, 0.8, 0.3, 0.2, 0.02],
            [1150.0, 1.0, 1.0, 0.9, 0.1],
            [3926.0, 1.0, 1.0, 1.0, 0.2],
        ];
        cases.push(case(
            "ct-head",
            "headsq/quarter.nhdr 64x64x93 i16, spacing 3.2,3.2,1.5".into(),
            load(&testdata("headsq/quarter.nhdr"))?,
            &head_rows,
        )?);
    }
    Ok(cases)
}

/// Root mean square and max abs difference over all pixels and the 4 premultiplied channels.
pub fn errors(a: &[[f32; 4]], b: &[[f32; 4]]) -> (f64, f64) {
    assert_eq!(a.len(), b.len(), "images of different sizes");
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(b) {
        for c in 0..4 {
            let d = (p[c] as f64 - q[c] as f64).abs();
            sum += d * d;
            max = max.max(d);
        }
    }
    ((sum / (4 * a.len().max(1)) as f64).sqrt(), max)
}

/// Median of `-ln(1 - alpha)` over the pixels with alpha > 0 (0 if there are none).
fn median_depth(image: &[[f32; 4]]) -> f64 {
    let mut d: Vec<f64> = image
        .iter()
        .filter(|p| p[3] > 0.0)
        .map(|p| -(1.0 - (p[3] as f64).min(1.0 - 1e-7)).ln())
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Renders `runs` times; returns the last image and the median and minimum time in
/// milliseconds.
fn timed_render(
    case: &VolumeCase,
    view: &View,
    setting: Setting,
    runs: usize,
) -> Result<(Vec<[f32; 4]>, f64, f64), String> {
    let opts = RenderOptions {
        integrator: setting.kind,
        engine: setting.engine,
        schedule: Schedule::Tiles,
        ..RenderOptions::default()
    };
    let mut times = Vec::with_capacity(runs);
    let mut image = Vec::new();
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let out = render(&case.volume, view, &case.tf, &opts).map_err(|e| e.to_string())?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        image = out.image.pixels;
    }
    times.sort_by(f64::total_cmp);
    Ok((image, times[times.len() / 2], times[0]))
}

/// Every integrator of the ladder at one rotation, against the `trilinear` reference; with
/// `cross_check`, also the reference against the ray marcher at two step lengths.
pub fn measure(
    cfg: &Config,
    case: &VolumeCase,
    rotate: [f64; 3],
    cross_check: bool,
) -> Result<(Vec<Measurement>, Vec<CrossCheck>), String> {
    let info = przsweep_octree::bricks::BrickSource::info(&case.volume);
    let camera = Camera {
        size: [cfg.size, cfg.size],
        rotate,
        zoom: 1.0,
    };
    let view = View::new(&camera, info.dims, info.axes);
    let reference_kind = IntegratorKind::Trilinear {
        subdivide: super::REFERENCE_SUBDIVIDE,
    };
    let reference_setting = Setting {
        kind: reference_kind,
        engine: Engine::Traverse,
    };
    let (reference, ref_ms, _) = timed_render(case, &view, reference_setting, 1)?;
    let depth = median_depth(&reference);
    let mut rows = Vec::new();
    for setting in ladder(cfg.quick) {
        let (image, time_ms, time_min_ms) = timed_render(case, &view, setting, cfg.runs)?;
        let (rmse, max_error) = errors(&image, &reference);
        rows.push(Measurement {
            volume: case.name.clone(),
            rotate,
            integrator: setting_name(setting),
            time_ms,
            time_min_ms,
            rmse,
            max_error,
            median_depth: depth,
        });
    }
    rows.push(Measurement {
        volume: case.name.clone(),
        rotate,
        integrator: format!("{} (reference)", display_name(reference_kind)),
        time_ms: ref_ms,
        time_min_ms: ref_ms,
        rmse: 0.0,
        max_error: 0.0,
        median_depth: depth,
    });
    let mut checks = Vec::new();
    if cross_check {
        let cell = info
            .axes
            .spacing()
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        let steps: &[f64] = if cfg.quick {
            &[MARCH_STEPS_PER_CELL]
        } else {
            &[MARCH_STEPS_PER_CELL, 2.0 * MARCH_STEPS_PER_CELL]
        };
        for &per_cell in steps {
            let step = cell / per_cell;
            let t = Instant::now();
            let marched = render_reference(&case.volume, &view, &case.tf, step);
            let time_ms = t.elapsed().as_secs_f64() * 1e3;
            let (rmse, max_error) = errors(&reference, &marched);
            checks.push(CrossCheck {
                volume: case.name.clone(),
                rotate,
                step,
                rmse,
                max_error,
                time_ms,
            });
        }
    }
    eprintln!(
        "  {} at {:?}: {} integrators, reference {:.0} ms",
        case.name,
        rotate,
        rows.len() - 1,
        ref_ms
    );
    Ok((rows, checks))
}
