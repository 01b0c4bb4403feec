//! What `przsweep render` does before rendering, in one process and under MPI alike: checks
//! the flags and output paths, resolves the scene and the work split, opens the volume and
//! sets up the camera and transfer function ([`prepare`] gives a [`Prepared`]).

use super::render_report::rayon_threads;
use crate::args::RenderArgs;
use crate::outputs::check_outputs;
use crate::volume::{is_store, open_input};
use przsweep_cluster::{Assignment, Compositing, RenderJob, Strategy};
use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::input::check_regular_file;
use przsweep_octree::memory::check_fits;
use przsweep_octree::store::{OpenOptions, Store, DEFAULT_LEAF_SIZE};
use przsweep_octree::{Error, Result};
use przsweep_sweep::camera::{orbit_rotation, view_rotation, Camera, View};
use przsweep_sweep::clip::ClipRegion;
use przsweep_sweep::fit::{fit_frame, fit_turntable, visible_boxes};
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::{
    renders_in_place, LeafTable, RenderContext, RenderOptions, Schedule, TfTables,
};
use przsweep_sweep::scene::{check_image_size, Scene, MAX_SLICE_STEP, MAX_SUBDIVIDE};
use przsweep_sweep::transfer::TransferFunction;
use std::path::Path;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;
use std::time::Instant;

/// Everything a render needs once the flags are checked and the volume is open.
pub(super) struct Prepared {
    /// The scene with the flags applied.
    pub scene: Scene,
    /// The volume.
    pub source: Box<dyn BrickSource>,
    /// The transfer function.
    pub tf: TransferFunction,
    /// The camera for this volume (the first frame of an orbit).
    pub view: View,
    /// The camera with the zoom of --fit applied.
    pub camera: Camera,
    /// The rotation `R` (named view and --rotate) before any orbit turn.
    pub rotation: glam::DMat3,
    /// The world point at the image centre (`[camera] focus` or --fit's), if any.
    pub focus: Option<[f64; 3]>,
    /// --orbit: the number of frames of the turntable.
    pub orbit: Option<u32>,
    /// How the work is split.
    pub strategy: Strategy,
    /// When the volume was opened (the start of the `seconds` in --stats).
    pub opened: Instant,
    /// Where `tf` came from: default, preset, file, scene or command line.
    pub tf_source: &'static str,
}

impl Prepared {
    /// The scene's `[clip]` region in the volume's grid coordinates.
    pub fn clip_region(&self) -> Option<ClipRegion> {
        self.scene
            .clip
            .as_ref()
            .map(|c| ClipRegion::new(c, self.view.axes))
    }
}

/// What every frame of an orbit shares, made once: the leaves the render's settings leave
/// out (the same for every view) and the transfer function's tables.
pub(super) fn frame_tables(p: &Prepared, opts: &RenderOptions) -> (Arc<LeafTable>, Arc<TfTables>) {
    let cx = RenderContext::new(p.source.as_ref(), &p.view, &p.tf, opts);
    (
        Arc::new(LeafTable::new(&cx)),
        Arc::new(TfTables::new(&p.tf)),
    )
}

/// The render job of `view` (the view of `p`, or a frame of its orbit) with the settings,
/// threads, progress counter and shared tables of `opts` and the work split of the flags.
pub(super) fn render_job<'a>(
    p: &'a Prepared,
    view: &'a View,
    opts: &'a RenderOptions,
) -> RenderJob<'a> {
    let cx = RenderContext::new(p.source.as_ref(), view, &p.tf, opts);
    RenderJob::new(cx, p.strategy)
        .with_threads(opts.threads)
        .with_progress(opts.progress.clone())
        .with_tables(opts.leaf_table.clone(), opts.tf_tables.clone())
}

/// The engine options of the flags and scene, with a progress counter.
pub(super) fn render_options(a: &RenderArgs, p: &Prepared) -> RenderOptions {
    RenderOptions {
        integrator: p.scene.integrator,
        engine: p.scene.engine,
        threads: a.threads.unwrap_or(0),
        schedule: p.strategy.schedule,
        tile_size: p.strategy.tile_edge(1),
        shading: p.scene.shading,
        mode: p.scene.mode,
        clip: p.clip_region(),
        progress: Some(Arc::new(AtomicU64::new(0))),
        leaf_table: None,
        tf_tables: None,
    }
}

/// Largest `--threads` accepted: far more threads than cores only costs start-up time
/// (10000 threads took 81 s to start and stop) and memory for their stacks.
const MAX_THREADS: usize = 256;

/// Refuses a `--threads` of 0 or above [`MAX_THREADS`].
fn check_threads(a: &RenderArgs) -> Result<()> {
    match a.threads {
        Some(0) => Err(Error::new(&a.volume, "--threads must be at least 1")),
        Some(n) if n > MAX_THREADS => Err(Error::new(
            &a.volume,
            format!(
                "--threads {n}: at most {MAX_THREADS} (this machine has {} cores)",
                rayon_threads()
            ),
        )),
        _ => Ok(()),
    }
}

/// Bytes per image pixel a render holds at its peak: the f64 RGBA accumulation image (32),
/// the finished tiles or partial images waiting to be composited (32) and the f32 output
/// image (16).
const RENDER_BYTES_PER_PIXEL: u64 = 80;

/// Refuses an image size whose render needs more memory than is available.
fn check_image_memory(a: &RenderArgs, size: [u32; 2]) -> Result<()> {
    let pixels = size[0] as u64 * size[1] as u64;
    check_fits(
        &a.output,
        &format!("rendering a {}x{} image", size[0], size[1]),
        pixels.saturating_mul(RENDER_BYTES_PER_PIXEL),
    )
}

/// Checks the output paths before any work: a known image type, existing directories, no
/// device or FIFO, and neither the volume, the scene nor each other.
fn check_render_outputs(a: &RenderArgs) -> Result<()> {
    let ext = a
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("png" | "exr")) {
        return Err(Error::new(
            &a.output,
            "unknown image type (the output name must end in .exr or .png)",
        ));
    }
    let mut inputs = vec![a.volume.clone()];
    inputs.extend(a.scene.clone());
    check_all_outputs(a, &inputs)
}

/// [`check_outputs`] over the image (or each orbit frame) with --stats against `inputs`.
/// Frames are not compared with one another: their names differ, and each is renamed onto
/// its own path (a link there is replaced, not followed), so the check stays linear in N.
fn check_all_outputs(a: &RenderArgs, inputs: &[std::path::PathBuf]) -> Result<()> {
    for frame in super::render_orbit::output_targets(a)? {
        let mut outputs: Vec<(&str, &Path)> = vec![("--output", &frame)];
        if let Some(s) = &a.stats {
            outputs.push(("--stats", s));
        }
        check_outputs(&outputs, inputs)?;
    }
    Ok(())
}

/// Checks the flags, opens the volume and sets up the view and transfer function.
pub(super) fn prepare(a: &RenderArgs) -> Result<Prepared> {
    check_render_outputs(a)?;
    check_threads(a)?;
    let orbit = super::render_orbit::orbit_frames(a)?;
    let scene = resolve_scene(a)?;
    check_image_memory(a, scene.camera.size)?;
    let strategy = resolve_strategy(a, &scene)?;
    let opened = Instant::now();
    let source = open_volume(a)?;
    let (tf, tf_source) = super::render_look::choose_transfer(a, &scene, source.as_ref())?;
    let info = source.info().clone();
    let rotation = view_rotation(scene.camera.rotate, scene.view);
    let mut camera = scene.camera;
    let mut focus = scene.focus;
    if scene.fit {
        // From the leaf table only; nothing visible keeps the plain camera (and the warning
        // of an empty image).
        let boxes = visible_boxes(source.as_ref(), &tf);
        let fit = match orbit {
            Some(_) => fit_turntable(&camera, info.dims, info.axes, rotation, &boxes),
            None => fit_frame(&camera, info.dims, info.axes, rotation, &boxes),
        };
        if let Some(fit) = fit {
            camera.zoom = fit.zoom;
            focus = Some(fit.focus);
        }
    }
    let mut p = Prepared {
        scene,
        source,
        tf,
        view: View::with_rotation(&camera, info.dims, info.axes, rotation),
        camera,
        rotation,
        focus,
        orbit,
        strategy,
        opened,
        tf_source,
    };
    p.view = p.frame_view(0);
    Ok(p)
}

impl Prepared {
    /// The camera of frame `frame` (of an orbit; the only frame otherwise): the rotation
    /// `Ry(360 frame / N) R`, then the focus.
    pub(super) fn frame_view(&self, frame: u32) -> View {
        let rotation = match self.orbit {
            Some(n) => orbit_rotation(self.rotation, frame, n),
            None => self.rotation,
        };
        let info = self.source.info();
        let view = View::with_rotation(&self.camera, info.dims, info.axes, rotation);
        match self.focus {
            Some(f) => view.with_focus(f),
            None => view,
        }
    }
}

/// Parses the work-split flags (the same in one process and under MPI, so that `mpirun -n 1`
/// renders as one process does). Without `--schedule`: leaves where the traversal's lanes
/// render them in place (each leaf read once; faster than tiles on the headline scene in every
/// `scripts/bench-vs-vtk` run, by 3-12%), tiles for everything else (shading, clipping, the modes, `trilinear`,
/// the vertex sweep), whose leaves would take partial images.
fn resolve_strategy(a: &RenderArgs, scene: &Scene) -> Result<Strategy> {
    let in_place = renders_in_place(
        scene.engine,
        scene.integrator,
        scene.shading.is_some(),
        scene.clip.is_some(),
        scene.mode,
    );
    let schedule = a.schedule.unwrap_or(if in_place {
        Schedule::Leaves
    } else {
        Schedule::Tiles
    });
    let assignment = a.assignment.unwrap_or(Assignment::Dynamic);
    let compositing = a.compositing.unwrap_or(Compositing::Gather);
    if a.tile_size == Some(0) {
        return Err(Error::new(&a.volume, "--tile-size must be at least 1"));
    }
    if a.group_size == Some(0) {
        return Err(Error::new(&a.volume, "--group-size must be at least 1"));
    }
    Ok(Strategy {
        schedule,
        assignment,
        compositing,
        tile_size: a.tile_size,
        group_size: a.group_size,
    })
}

/// The scene's background colour for the image writer.
pub(super) fn background(scene: &Scene) -> [f32; 3] {
    scene.background.map(|c| c as f32)
}

/// The scene file (if any) with the command-line flags applied over it.
fn resolve_scene(a: &RenderArgs) -> Result<Scene> {
    let mut scene = match &a.scene {
        Some(p) => {
            check_regular_file(p, "scene")?;
            Scene::load(p)?
        }
        None => Scene::default(),
    };
    if let Some(size) = a.size {
        scene.camera.size = size;
    }
    check_image_size(scene.camera.size).map_err(|m| Error::new(&a.volume, m.to_string()))?;
    if let Some(r) = a.rotate {
        scene.camera.rotate = r;
    }
    if let Some(v) = a.view {
        scene.view = Some(v);
    }
    if a.fit {
        if a.zoom.is_some() {
            return Err(Error::new(
                &a.volume,
                "--fit chooses the zoom: give --fit or --zoom, not both",
            ));
        }
        // The flag overrides the scene's zoom and focus.
        scene.fit = true;
    }
    if let Some(z) = a.zoom {
        if !(z.is_finite() && z > 0.0) {
            return Err(Error::new(
                &a.volume,
                format!("--zoom {z}: must be a positive number"),
            ));
        }
        scene.camera.zoom = z;
        // A zoom on the command line overrides the scene's fit.
        scene.fit = false;
    }
    if let Some(kind) = a.integrator {
        scene.integrator = match (kind, scene.subdivide, scene.slice_step) {
            (IntegratorKind::Trilinear { .. }, Some(n), _) => kind.with_subdivide(n),
            (IntegratorKind::Slices { .. }, _, Some(n)) => kind.with_slice_step(n),
            _ => kind,
        };
    }
    if let Some(engine) = a.engine {
        scene.engine = engine;
    }
    if let Some(mode) = a.mode {
        scene.mode = mode;
    }
    if let Some(n) = a.subdivide {
        if !(1..=MAX_SUBDIVIDE).contains(&n) {
            return Err(Error::new(
                &a.volume,
                format!("--subdivide {n} is not in 1..={MAX_SUBDIVIDE}"),
            ));
        }
        scene.integrator = scene.integrator.with_subdivide(n);
    }
    if let Some(n) = a.slice_step {
        if !(1..=MAX_SLICE_STEP).contains(&n) {
            return Err(Error::new(
                &a.volume,
                format!("--slice-step {n} is not in 1..={MAX_SLICE_STEP}"),
            ));
        }
        scene.integrator = scene.integrator.with_slice_step(n);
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
    check_all_outputs(a, &src.files())?;
    // In core: every sample as f32, plus one slice of the input's bytes.
    let info = src.info();
    let samples = info
        .dims
        .iter()
        .fold(1u64, |n, &d| n.saturating_mul(d as u64));
    check_fits(
        &a.volume,
        "reading the volume into memory (in core; preprocess it for out-of-core rendering)",
        samples
            .saturating_mul(4)
            .saturating_add(info.slice_bytes() as u64),
    )?;
    let vol = InCoreVolume::from_source(src.as_mut(), a.leaf_size.unwrap_or(DEFAULT_LEAF_SIZE))?;
    Ok(Box::new(vol))
}

/// The value range over all leaves (from the octree root, no sample read).
pub(super) fn value_range(source: &dyn BrickSource) -> (f32, f32) {
    source.node_range(0)
}

/// The rows `[v, r, g, b, last]` of a --tf text `V:R,G,B,TAU;V:R,G,B,TAU;...` (the peers'
/// --tf syntax), unchecked beyond being numbers.
pub(super) fn parse_tf_rows(text: &str) -> std::result::Result<Vec<Vec<f64>>, String> {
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
    Ok(rows)
}
