//! One leaf swept into per-pixel lists (RZSweep) or traversed per
//! pixel ([`crate::traverse`]), plain or shaded: the segment function and the list entry type
//! are chosen here by type, once per leaf, so the inner loops carry no per-sample branch and
//! an unshaded render no shading payload. A render mode ([`crate::modes`]) brings its own
//! segment functions, and a clip region wraps whichever is chosen in
//! [`crate::clip::Clipped`] (an unclipped render runs them unwrapped).

use crate::camera::View;
use crate::classified::{ClassifiedSegments, TfEntry, TfTable};
use crate::clip::{ClipRegion, Clipped, CutSegment};
use crate::integrate::{Average, EndValueIntegrator, Exact, IntegratorKind, Linear};
use crate::lists::{Entry, ListEntry, MakeEntry, PixelLists, PlainEntries, SegmentFn};
use crate::modes::{ModeLinear, ModeTrilinear, RenderMode};
use crate::raster::{raster_face_uv, Rect};
use crate::segments::{FieldCuts, LeafSamples, Support, TrilinearCuts};
use crate::shading::{
    LeafGradients, Shade, ShadedEndValuesOf, ShadedEntries, ShadedEntry, ShadedTrilinearCuts,
    ShadingModel,
};
use crate::stats::RenderStats;
use crate::sweep::{clip_box, vertex_screen, SweepScratch};
use crate::transfer::TransferFunction;
use crate::traverse::scalar::traverse_leaf;
use crate::traverse::simd::{traverse_leaf_lanes, LaneIntegrator, LaneIsa, LaneLeaf};
use crate::traverse::{keeps_plane, Crossings, Engine, LaneTf, LeafPass};

/// What one leaf took: faces projected (sweep) and crossings found (traverse).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct LeafWork {
    /// Faces handed to the rasterizer.
    pub(crate) faces: u64,
    /// Ray-plane crossings kept.
    pub(crate) crossings: u64,
}

/// One leaf to render, whatever its integrand: the engine's pass, the clip region (`None`
/// keeps everything), the view, the leaf's samples and the pixels it may touch (`clip`,
/// inside the lists' rectangle).
#[derive(Clone, Copy)]
pub(crate) struct LeafJob<'a> {
    /// The engine and the crossings it keeps.
    pub(crate) pass: LeafPass,
    /// The clip region, if any.
    pub(crate) region: Option<&'a ClipRegion>,
    /// The camera.
    pub(crate) view: &'a View,
    /// The leaf's samples.
    pub(crate) samples: &'a LeafSamples<'a>,
    /// The pixels the leaf may touch.
    pub(crate) clip: Rect,
}

impl<'a> LeafJob<'a> {
    /// The leaf's [`FieldCuts`] of `pieces` pieces, holding the reusable buffer `values`
    /// (taken; the caller puts it back).
    fn field_cuts(&self, pieces: u32, values: &mut Vec<f64>) -> FieldCuts<'a> {
        FieldCuts {
            view: self.view,
            samples: *self.samples,
            pieces,
            values: std::mem::take(values),
        }
    }

    /// The leaf by its engine with segment function `seg` and entries made by `make`, its
    /// segments cut to the clip region if there is one ([`Clipped`]), else as they are
    /// ([`LeafJob::run_with`]).
    fn run<E: ListEntry, S: CutSegment<E>, M: MakeEntry<E>>(
        &self,
        sweep: &mut SweepScratch,
        lists: &mut PixelLists<E>,
        seg: &mut S,
        make: &mut M,
    ) -> LeafWork {
        match self.region {
            None => self.run_with(sweep, lists, seg, make),
            Some(r) => {
                let mut clipped = Clipped::new(seg, r, self.view);
                self.run_with(sweep, lists, &mut clipped, make)
            }
        }
    }

    /// The leaf by its engine, its segments as `seg` makes them: [`sweep_leaf`], or
    /// [`traverse_leaf`] compositing into the lists' colours (the lists themselves stay
    /// empty).
    fn run_with<E: ListEntry, S: SegmentFn<E>, M: MakeEntry<E>>(
        &self,
        sweep: &mut SweepScratch,
        lists: &mut PixelLists<E>,
        seg: &mut S,
        make: &mut M,
    ) -> LeafWork {
        let LeafJob {
            pass,
            view,
            samples,
            clip,
            ..
        } = *self;
        match pass.engine {
            Engine::Sweep => LeafWork {
                faces: sweep_leaf(view, pass.crossings, samples, clip, sweep, lists, seg, make),
                crossings: 0,
            },
            Engine::Traverse => {
                let rect = lists.rect();
                let accum = lists.colors_mut();
                let c = traverse_leaf(view, pass.crossings, samples, clip, rect, accum, seg, make);
                lists.segments += c.segments;
                LeafWork {
                    faces: 0,
                    crossings: c.crossings,
                }
            }
        }
    }
}

/// Sweeps one leaf (RZSweep) restricted to the pixels of `clip`
/// (inside `lists.rect()`), compositing its segments into `lists`, the entries made by
/// `make`, from the faces whose crossings `crossings` keeps. Returns faces projected.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep_leaf<E: ListEntry, S: SegmentFn<E>, M: MakeEntry<E>>(
    view: &View,
    crossings: Crossings,
    samples: &LeafSamples,
    clip: Rect,
    sweep: &mut SweepScratch,
    lists: &mut PixelLists<E>,
    seg: &mut S,
    make: &mut M,
) -> u64 {
    let m = view.grid_to_screen;
    let o = view.screen_offset;
    let visible: [bool; 3] = std::array::from_fn(|f| !view.edge_on(f));
    let inv: [f64; 3] = std::array::from_fn(|f| 1.0 / view.ray_dir_grid[f]);
    let leaf = *samples.leaf();
    // Only the part of the leaf whose faces can reach the clip's pixel centres: widen the
    // centres' box by the largest screen extent of a face (sum over axes of |M_a|) plus 1.
    let ext = |r: usize| (0..3).map(|a| m.col(a)[r].abs()).sum::<f64>() + 1.0;
    let xr = [clip.x0 as f64 + 0.5 - ext(0), clip.x1 as f64 - 0.5 + ext(0)];
    let yr = [clip.y0 as f64 + 0.5 - ext(1), clip.y1 as f64 - 0.5 + ext(1)];
    let Some((lo, hi)) = clip_box(&m, o, leaf.cell_lo, leaf.cell_hi, xr, yr) else {
        return 0;
    };
    // The planes `crossings` keeps, per axis (every plane unless `slices`).
    let thinned = crossings != Crossings::All;
    let strides = crossings.strides(&leaf);
    let mut faces = 0u64;
    sweep.sweep(
        &m,
        o,
        lo,
        hi,
        |_, _| {},
        |face, z| {
            if !visible[face.normal] {
                return;
            }
            let f = face.normal;
            if thinned
                && !keeps_plane(
                    i64::from(face.origin[f]),
                    i64::from(leaf.cell_lo[f]),
                    strides[f],
                )
            {
                return;
            }
            // The face lies within (largest face extent) of its first corner, so a first
            // corner outside the widened box means no clip pixel centre is covered: skip it
            // before projecting the rest (under tiles, most faces of a leaf that straddles
            // tiles are outside any one of them). Never true under leaves (clip = leaf rect).
            let cs = face.corners();
            let p0 = vertex_screen(&m, o, cs[0]);
            if p0.x < xr[0] || p0.x > xr[1] || p0.y < yr[0] || p0.y > yr[1] {
                return;
            }
            faces += 1;
            let p = [
                p0,
                vertex_screen(&m, o, cs[1]),
                vertex_screen(&m, o, cs[2]),
                vertex_screen(&m, o, cs[3]),
            ];
            let (a, b) = face.axes();
            let s = samples.face(face.origin, a, b);
            make.face(&cs);
            raster_face_uv(
                view,
                &face,
                &p,
                &s,
                inv[face.normal],
                &clip,
                |px, py, depth, value, u, v| {
                    lists.insert(px, py, make.entry(depth, value, u, v), z, seg)
                },
            );
        },
    );
    lists.flush_all(seg);
    faces
}

/// What an unshaded leaf sweep integrates, which fixes its list entries: `trilinear` keeps
/// plain crossings (it evaluates the transfer function at its cuts), the end-value
/// integrators classified ones ([`crate::classified`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PlainIntegrand {
    /// `average`, `linear` or `exact` over [`TfEntry`] lists.
    EndValues(EndValueKind),
    /// `trilinear` with this many pieces, over [`Entry`] lists.
    Trilinear(u32),
}

/// The integrators that work on a segment's end values alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum EndValueKind {
    /// `average`.
    Average,
    /// `linear`.
    Linear,
    /// `exact`.
    Exact,
}

/// Evaluates `$body` with `$i` bound to the end-value integrator of `$kind`
/// ([`EndValueKind`]), its type known at compile time: the one place that lists them, so an
/// integrator's file ([`crate::integrate`]) and one line here add it to every path.
macro_rules! with_end_value_integrator {
    ($kind:expr, $i:ident => $body:expr) => {
        match $kind {
            EndValueKind::Average => {
                let $i = Average;
                $body
            }
            EndValueKind::Linear => {
                let $i = Linear;
                $body
            }
            EndValueKind::Exact => {
                let $i = Exact;
                $body
            }
        }
    };
}

impl EndValueKind {
    /// The kernel of the f32 lanes that integrates as this integrator does.
    pub(crate) fn lanes(self) -> LaneIntegrator {
        with_end_value_integrator!(self, integrator => integrator.lanes())
    }
}

impl PlainIntegrand {
    /// The integrand of `kind`.
    pub(crate) fn of(kind: IntegratorKind) -> PlainIntegrand {
        match kind {
            IntegratorKind::Average => PlainIntegrand::EndValues(EndValueKind::Average),
            IntegratorKind::Linear => PlainIntegrand::EndValues(EndValueKind::Linear),
            IntegratorKind::Exact | IntegratorKind::Slices { .. } => {
                PlainIntegrand::EndValues(EndValueKind::Exact)
            }
            IntegratorKind::Trilinear { subdivide } => PlainIntegrand::Trilinear(subdivide),
        }
    }
}

/// [`sweep_leaf`] (or the traversal) for `trilinear` with `pieces` pieces per segment;
/// `values` is the cuts' reusable buffer.
pub(crate) fn sweep_leaf_trilinear(
    job: LeafJob,
    tf: &TransferFunction,
    pieces: u32,
    sweep: &mut SweepScratch,
    lists: &mut PixelLists<Entry>,
    values: &mut Vec<f64>,
) -> LeafWork {
    let mut seg = TrilinearCuts {
        tf,
        cuts: job.field_cuts(pieces, values),
    };
    let work = job.run(sweep, lists, &mut seg, &mut PlainEntries);
    *values = seg.cuts.values;
    work
}

/// [`sweep_leaf`] for an end-value integrator over classified crossings: the transfer
/// function (prepared once per render thread as `table`) is evaluated once per crossing, when
/// it enters a list. Under [`Engine::Traverse`], `linear` and `exact` run in f32 lanes with
/// the transfer function's tables `lane_tf` ([`crate::traverse::simd`]).
pub(crate) fn sweep_leaf_classified(
    job: LeafJob,
    table: &TfTable,
    lane_tf: &LaneTf,
    kind: EndValueKind,
    sweep: &mut SweepScratch,
    lists: &mut PixelLists<TfEntry>,
) -> LeafWork {
    with_end_value_integrator!(kind, integrator => {
        classified_leaf(job, table, lane_tf, integrator, sweep, lists)
    })
}

/// [`sweep_leaf_classified`] with the integrator's type known.
#[inline]
fn classified_leaf<I: EndValueIntegrator>(
    job: LeafJob,
    table: &TfTable,
    lane_tf: &LaneTf,
    integrator: I,
    sweep: &mut SweepScratch,
    lists: &mut PixelLists<TfEntry>,
) -> LeafWork {
    // A clipped render takes the scalar traversal (the lanes do not cut segments).
    if let (Engine::Traverse, None) = (job.pass.engine, job.region) {
        let leaf = LaneLeaf {
            view: job.view,
            samples: job.samples,
            tf: lane_tf,
            kind: integrator.lanes(),
            crossings: job.pass.crossings,
            clip: job.clip,
            rect: lists.rect(),
        };
        let c = traverse_leaf_lanes(&leaf, lists.colors_mut(), LaneIsa::best());
        lists.segments += c.segments;
        return LeafWork {
            faces: 0,
            crossings: c.crossings,
        };
    }
    let tf = table.tf();
    let mut seg = ClassifiedSegments {
        tf,
        integrator,
        support: Support::of(tf),
    };
    let mut table = table;
    job.run(sweep, lists, &mut seg, &mut table)
}

/// [`sweep_leaf`] (or the traversal) for a non-composite render `mode`
/// ([`crate::modes`]): plain crossings, the field linear between them for the end-value
/// integrators and through the cuts of `trilinear`. Shading does not apply.
pub(crate) fn sweep_leaf_mode(
    job: LeafJob,
    mode: RenderMode,
    integrator: IntegratorKind,
    sweep: &mut SweepScratch,
    lists: &mut PixelLists<Entry>,
    values: &mut Vec<f64>,
) -> LeafWork {
    match integrator {
        IntegratorKind::Trilinear { subdivide } => {
            let mut seg = ModeTrilinear {
                mode,
                cuts: job.field_cuts(subdivide, values),
            };
            let work = job.run(sweep, lists, &mut seg, &mut PlainEntries);
            *values = seg.cuts.values;
            work
        }
        _ => job.run(sweep, lists, &mut ModeLinear { mode }, &mut PlainEntries),
    }
}

/// [`sweep_leaf_classified`] / [`sweep_leaf_trilinear`] shaded by `model`: the leaf's vertex gradients first (counted in
/// `stats.gradient_evaluations`), then shaded entries and segment functions.
pub(crate) fn sweep_leaf_shaded(
    job: LeafJob,
    tf: &TransferFunction,
    integrator: IntegratorKind,
    model: &ShadingModel,
    dims: [usize; 3],
    scratch: ShadedScratch,
    stats: &mut RenderStats,
) -> LeafWork {
    let (view, samples) = (job.view, job.samples);
    let ShadedScratch {
        sweep,
        lists,
        gradients,
        cuts,
    } = scratch;
    stats.gradient_evaluations += gradients.compute(samples, dims, view.world_to_grid.transpose());
    let gradients: &LeafGradients = gradients;
    let mut make = ShadedEntries::new(gradients, model);
    let support = Support::of(tf);
    match integrator {
        IntegratorKind::Trilinear { subdivide } => {
            let mut seg = ShadedTrilinearCuts {
                tf,
                view,
                samples: *samples,
                gradients,
                model,
                pieces: subdivide,
                cuts: std::mem::take(cuts),
            };
            let work = job.run(sweep, lists, &mut seg, &mut make);
            *cuts = seg.cuts;
            work
        }
        _ => {
            let PlainIntegrand::EndValues(kind) = PlainIntegrand::of(integrator) else {
                unreachable!("trilinear is the arm above")
            };
            with_end_value_integrator!(kind, integrator => {
                let mut seg = ShadedEndValuesOf {
                    tf,
                    integrator,
                    support,
                };
                job.run(sweep, lists, &mut seg, &mut make)
            })
        }
    }
}

/// The buffers of a shaded leaf sweep.
pub(crate) struct ShadedScratch<'s> {
    pub(crate) sweep: &'s mut SweepScratch,
    pub(crate) lists: &'s mut PixelLists<ShadedEntry>,
    pub(crate) gradients: &'s mut LeafGradients,
    pub(crate) cuts: &'s mut Vec<(f64, Shade)>,
}
