//! The traversal of [`super::scalar`] for the unshaded `exact`, `linear` and `average` integrators,
//! sixteen pixels at a time (a block of 8 x 2) in f32 lanes ([`Lanes`]: AVX-512 or
//! AVX2+FMA when the CPU has them, plain arrays otherwise, the same bits on every one).
//!
//! # What is f64 and why
//!
//! Decided per ray in f64, exactly as the sweep's rasterizer decides them
//! ([`super::rays`]): which planes of each family the ray crosses inside the leaf (the
//! half-open boundary rule, whose outcome must not depend on the engine, or a crossing could
//! be counted in two leaves or none), the first crossing's depth per family, and the ray's
//! position at a reference depth. An f32 grid coordinate of a 1024^3 volume carries only
//! 2^-14 of a cell, so none of this can be f32.
//!
//! In f32, relative to the leaf (coordinates minus `cell_lo`, depths minus the depth
//! `t_ref` of the leaf's centre, so every magnitude is at most a leaf's diagonal): the
//! stepping `t_k = t_0 + k / |d_f|`, the crossing's position, its face and bilinear value,
//! the transfer function and the integral. An error of `e` in a depth changes a segment's
//! optical depth by `tau e`; with leaf-relative depths `e` is about 1e-6 of a cell, and the
//! image agrees with the f64 sweep to about 1e-6 (measured in the tests: 4e-7 on smooth
//! fields, 1.1e-6 across integrators and views, 3e-6 on a linear field, 1.8e-5 with an
//! extinction of 25 per world unit next to a jump in the transfer function).
//!
//! The transfer function's lanes are in [`super::lane_tf`], the integral in
//! [`super::lane_integral`].

use super::lane_integral::{segment, zero_v, Acc, LANE_OPAQUE};
pub use super::lane_tf::LaneTf;
use super::lane_tf::{Ends, TfLanes};
use super::lanes::{LaneArray, Lanes, Portable, WIDTH};
use super::outline::Outline;
use super::rays::{thin_runs_lanes, LeafPlanes, Origins};
use super::scalar::TraverseCounts;
use super::Crossings;
use crate::camera::View;
use crate::integrate::Rgba;
use crate::raster::Rect;
use crate::segments::LeafSamples;
use glam::DVec3;
use przsweep_octree::layout::GHOST;

/// The end-value integrators the lanes run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaneIntegrator {
    /// `linear`: the closed form between the end values.
    Linear,
    /// `exact`: split at the control points crossed.
    Exact,
    /// `average` (Shirley–Tuchman): the mean colour and mean extinction over the segment,
    /// which is the linear closed form with both ends at the means (constant colour and
    /// extinction: `alpha = 1 - exp(-l tau)`, colour `c alpha`).
    Average,
}

/// Everything a leaf's lanes need.
pub(crate) struct LaneLeaf<'a> {
    /// The view.
    pub view: &'a View,
    /// The leaf's samples.
    pub samples: &'a LeafSamples<'a>,
    /// The transfer function's tables.
    pub tf: &'a LaneTf,
    /// The integrator.
    pub kind: LaneIntegrator,
    /// The crossings kept.
    pub crossings: Crossings,
    /// The pixels to traverse (inside `rect`).
    pub clip: Rect,
    /// The rectangle of `accum`.
    pub rect: Rect,
}

/// Which instruction set runs the lanes. Every one gives the same bits (module doc of
/// [`super::lanes`]): they differ only in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LaneIsa {
    /// Plain arrays, any machine.
    Portable,
    /// AVX2 + FMA: the sixteen lanes in two registers.
    Avx2,
    /// AVX-512 F and DQ: the sixteen lanes in one register.
    Avx512,
}

impl LaneIsa {
    /// Every instruction set this CPU runs, slowest first.
    pub(crate) fn available() -> Vec<LaneIsa> {
        let mut v = vec![LaneIsa::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                v.push(LaneIsa::Avx2);
                if std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512dq")
                    && std::is_x86_feature_detected!("avx512bw")
                {
                    v.push(LaneIsa::Avx512);
                }
            }
        }
        v
    }

    /// The fastest available one, unless `PRZSWEEP_LANES` (`portable`, `avx2`, `avx512`)
    /// asks for a slower one (a diagnostic switch for measurements; an unavailable or unknown
    /// name is ignored).
    pub(crate) fn best() -> LaneIsa {
        static BEST: std::sync::OnceLock<LaneIsa> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| {
            let avail = LaneIsa::available();
            let wanted = std::env::var("PRZSWEEP_LANES").ok().and_then(|n| {
                let isa = match n.as_str() {
                    "portable" => LaneIsa::Portable,
                    "avx2" => LaneIsa::Avx2,
                    "avx512" => LaneIsa::Avx512,
                    _ => return None,
                };
                avail.contains(&isa).then_some(isa)
            });
            wanted.unwrap_or(avail[avail.len() - 1])
        })
    }
}

/// The traversal of one leaf in lanes, compositing behind `accum`, on `isa` (which must be
/// one of [`LaneIsa::available`]).
pub(crate) fn traverse_leaf_lanes(
    leaf: &LaneLeaf,
    accum: &mut [Rgba],
    isa: LaneIsa,
) -> TraverseCounts {
    match isa {
        // SAFETY: `isa` is available, so the CPU has the features each function enables.
        #[cfg(target_arch = "x86_64")]
        LaneIsa::Avx2 => unsafe { leaf_avx(leaf, accum) },
        #[cfg(target_arch = "x86_64")]
        LaneIsa::Avx512 => unsafe { leaf_avx512(leaf, accum) },
        _ => leaf_kernel::<Portable>(leaf, accum),
    }
}

/// [`leaf_kernel`] compiled for AVX2+FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn leaf_avx(leaf: &LaneLeaf, accum: &mut [Rgba]) -> TraverseCounts {
    leaf_kernel::<super::lanes::Avx>(leaf, accum)
}

/// [`leaf_kernel`] compiled for AVX-512 ([`LaneIsa::Avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512dq,avx512bw")]
unsafe fn leaf_avx512(leaf: &LaneLeaf, accum: &mut [Rgba]) -> TraverseCounts {
    leaf_kernel::<super::lanes::Avx512>(leaf, accum)
}

/// Per-lane f64 set-up of a block's rays (module doc: what must be exact).
struct RaySetup {
    /// Ray position at `t_ref` minus `cell_lo`, per axis.
    q: [LaneArray; 3],
    /// Per axis family: depth of the first crossing minus `t_ref`.
    t0: [LaneArray; 3],
    /// Per axis family: the first crossing's plane minus `cell_lo`.
    c0: [LaneArray; 3],
    /// Per axis family: number of crossings.
    n: [LaneArray; 3],
    /// Alpha already in front (from `accum`).
    front_alpha: LaneArray,
}

#[inline(always)]
fn leaf_kernel<V: Lanes>(leaf: &LaneLeaf, accum: &mut [Rgba]) -> TraverseCounts {
    let LaneLeaf {
        view,
        samples,
        tf,
        kind,
        crossings,
        clip,
        rect,
    } = *leaf;
    let l = samples.leaf();
    let planes = LeafPlanes::new(view, l, crossings);
    let lo = DVec3::from_array(planes.lo);
    let centre = (lo + DVec3::from_array(planes.hi)) * 0.5;
    let t_ref = view.to_screen(centre).z;
    let d = view.ray_dir_grid;
    let pd = samples.padded_dims();
    let data = samples.data();
    let mut ncell = [0.0f32; 3];
    let mut dv = [zero_v::<V>(); 3];
    let mut hi_cell = [zero_v::<V>(); 3];
    for a in 0..3 {
        ncell[a] = (l.cell_hi[a] - l.cell_lo[a]) as f32;
        dv[a] = V::splat(d[a] as f32);
        hi_cell[a] = V::splat((ncell[a] - 1.0).max(0.0));
    }
    let tfl = TfLanes::<V>::new(tf);
    let zero = V::splat(0.0);
    let inf = V::splat(f32::INFINITY);
    let g = V::splat(GHOST as f32);
    let (sx, sy) = (V::splat(pd[0] as f32), V::splat((pd[0] * pd[1]) as f32));
    let py_dim = V::splat(pd[1] as f32);
    // Per axis family: depth step and plane step between kept planes (0 for edge-on axes).
    let mut step = [zero; 3];
    let mut sgn = [zero; 3];
    for fam in &planes.families {
        let stride = fam.stride as f64;
        step[fam.f] = V::splat((fam.inv.abs() * stride) as f32);
        sgn[fam.f] = V::splat(if fam.inv > 0.0 { stride } else { -stride } as f32);
    }
    let mut counts = TraverseCounts::default();
    let w = rect.width() as usize;
    let outline = Outline::new(view, l);
    for y0 in (clip.y0..clip.y1).step_by(BLOCK_H) {
        // Blocks wholly outside the leaf's outline on these rows set up no rays.
        let rows = Rect {
            y0,
            y1: (y0 + BLOCK_H as u32).min(clip.y1),
            ..clip
        };
        let (xa, xb) = outline.columns(rows);
        for x0 in (clip.x0..clip.x1).step_by(BLOCK_W) {
            if x0 + BLOCK_W as u32 <= xa || xb <= x0 {
                continue;
            }
            let block = Block::new(clip, rect, w, x0, y0);
            let front_alpha =
                std::array::from_fn(|j| block.index[j].map_or(1.0, |i| accum[i][3] as f32));
            // Opaque lanes take nothing more (Acc::alive): a block of them needs no rays.
            if front_alpha.iter().all(|&a| a >= LANE_OPAQUE) {
                continue;
            }
            let (setup, any) = set_up_rays(&planes, view, lo, t_ref, &block, front_alpha);
            if any {
                counts += chunk::<V>(
                    &setup,
                    &tfl,
                    kind,
                    data,
                    ChunkConsts {
                        step,
                        sgn,
                        dv,
                        hi_cell,
                        g,
                        sx,
                        sy,
                        py_dim,
                        inf,
                    },
                    &block,
                    accum,
                );
            }
        }
    }
    counts
}

/// Columns of a block of pixels traversed together: lane `j` is pixel
/// `(x0 + j % BLOCK_W, y0 + j / BLOCK_W)`. Two rows of eight rather than one of sixteen,
/// so that the lanes' rays stay close and need similar numbers of steps.
const BLOCK_W: usize = 8;

/// Rows of a block.
const BLOCK_H: usize = WIDTH / BLOCK_W;

/// The pixels of one block's lanes.
struct Block {
    /// Per lane: the pixel (a lane past the clip rectangle repeats its nearest pixel).
    pixel: [(u32, u32); WIDTH],
    /// Per lane: the pixel's index in `accum`, None past the clip rectangle.
    index: [Option<usize>; WIDTH],
}

impl Block {
    /// The block at `(x0, y0)` inside `clip`, indexed in `rect` (width `w`).
    #[inline(always)]
    fn new(clip: Rect, rect: Rect, w: usize, x0: u32, y0: u32) -> Block {
        let mut pixel = [(0, 0); WIDTH];
        let mut index = [None; WIDTH];
        for j in 0..WIDTH {
            let (x, y) = (x0 + (j % BLOCK_W) as u32, y0 + (j / BLOCK_W) as u32);
            pixel[j] = (x.min(clip.x1 - 1), y.min(clip.y1 - 1));
            if x < clip.x1 && y < clip.y1 {
                index[j] = Some((y - rect.y0) as usize * w + (x - rect.x0) as usize);
            }
        }
        Block { pixel, index }
    }
}

/// The f64 set-up of the rays of a block's lanes (module doc: what must be exact), and
/// whether any of them crosses a plane of the leaf. Lanes past the clip rectangle and rays
/// that miss the leaf get no crossings. All lanes at once in f64 lanes
/// ([`LeafPlanes::runs_lanes`]); the numbers are those of the scalar formulas, ray by ray.
#[inline(always)]
fn set_up_rays(
    planes: &LeafPlanes,
    view: &View,
    lo: DVec3,
    t_ref: f64,
    block: &Block,
    front_alpha: LaneArray,
) -> (RaySetup, bool) {
    let mut setup = RaySetup {
        q: [[0.0; WIDTH]; 3],
        t0: [[0.0; WIDTH]; 3],
        c0: [[0.0; WIDTH]; 3],
        n: [[0.0; WIDTH]; 3],
        front_alpha,
    };
    let dir = view.ray_dir_grid;
    let mut o: Origins = [[0.0; WIDTH]; 3];
    let mut hit = [false; WIDTH];
    for j in 0..WIDTH {
        let (oj, _) = view.grid_ray(block.pixel[j].0, block.pixel[j].1);
        for a in 0..3 {
            o[a][j] = oj[a];
        }
        hit[j] = block.index[j].is_some() && planes.in_edge_on_slabs(oj);
    }
    let miss = planes.misses_lanes(&o);
    for j in 0..WIDTH {
        hit[j] &= !miss[j];
    }
    if !hit.contains(&true) {
        return (setup, false);
    }
    for a in 0..3 {
        for j in 0..WIDTH {
            // (o - lo) + dir t_ref, as the scalar DVec3 expression.
            setup.q[a][j] = if hit[j] {
                ((o[a][j] - lo[a]) + dir[a] * t_ref) as f32
            } else {
                0.0
            };
        }
    }
    let mut any = false;
    for fam in &planes.families {
        let (first, end) = planes.runs_lanes(fam, &o, dir);
        let cell_lo = planes.lo[fam.f];
        let stride = fam.stride as f64;
        // The first kept crossing in depth order (the lowest plane when d_f > 0).
        let (c_first, run_len) = thin_runs_lanes(&first, &end, cell_lo, stride, fam.inv > 0.0);
        for j in 0..WIDTH {
            let (c, len) = (c_first[j], run_len[j]);
            let len = if hit[j] { len } else { 0.0 };
            // plane_crossing's t = (c - o_f) / d_f.
            let t = (c - o[fam.f][j]) * fam.inv;
            let keep = len > 0.0;
            setup.t0[fam.f][j] = if keep { (t - t_ref) as f32 } else { 0.0 };
            setup.c0[fam.f][j] = if keep { (c - cell_lo) as f32 } else { 0.0 };
            setup.n[fam.f][j] = len as f32;
            any |= keep;
        }
    }
    (setup, any)
}

/// Crossings the walk of [`chunk`] runs ahead of the compositing.
const STEPS: usize = 4;

/// Per-leaf constants of [`chunk`].
#[derive(Clone, Copy)]
struct ChunkConsts<V> {
    step: [V; 3],
    sgn: [V; 3],
    dv: [V; 3],
    hi_cell: [V; 3],
    g: V,
    sx: V,
    sy: V,
    py_dim: V,
    inf: V,
}

/// A block's rays through the leaf: the merged crossings (DDA over the three families), each
/// face value, and the segments between consecutive crossings.
#[inline(always)]
fn chunk<V: Lanes>(
    setup: &RaySetup,
    tfl: &TfLanes<V>,
    kind: LaneIntegrator,
    data: &[f32],
    k: ChunkConsts<V>,
    block: &Block,
    accum: &mut [Rgba],
) -> TraverseCounts {
    let zero = V::splat(0.0);
    let one = V::splat(1.0);
    let (mut q, mut t0, mut c0, mut n) = ([zero; 3], [zero; 3], [zero; 3], [zero; 3]);
    for a in 0..3 {
        q[a] = V::from_array(setup.q[a]);
        t0[a] = V::from_array(setup.t0[a]);
        c0[a] = V::from_array(setup.c0[a]);
        n[a] = V::from_array(setup.n[a]);
    }
    let mut kk = [zero; 3];
    let mut acc = Acc {
        c: [zero; 4],
        front_alpha: V::from_array(setup.front_alpha),
    };
    let no_ends = Ends {
        t: zero,
        s: zero,
        rgb: [zero; 3],
        tau: zero,
        hi: zero,
    };
    let mut prev = no_ends;
    // A lane that is not live at a step (done or opaque) never is again, so every live lane
    // after the first step has a previous crossing.
    let mut first_step = true;
    let mut counts = TraverseCounts::default();
    // The walk runs ahead of the compositing by up to STEPS crossings: the walk (which plane,
    // cell and samples each lane takes next, its gathers and face value) depends only on
    // whether the lane's ray still crosses the leaf (`walking`), never on the pixel's opacity,
    // so a batch of crossings is walked first, then classified, then integrated in order.
    // Each of the three loops holds only its own state, and the integral's branches (control
    // points, thick pieces) wait on no gathers. `live` = walking and not yet opaque masks every
    // contribution and the counts exactly as a step-by-step loop would; an opaque lane walks
    // on without contributing.
    let mut batch_t = [zero; STEPS];
    let mut batch_value = [zero; STEPS];
    let mut batch_walking = [zero; STEPS];
    'walk: loop {
        let mut walked = 0;
        while walked < STEPS {
            let mut tn = [zero; 3];
            for f in 0..3 {
                tn[f] = kk[f].lt(n[f]).select(kk[f].fma(k.step[f], t0[f]), k.inf);
            }
            let t = tn[0].min(tn[1].min(tn[2]));
            let walking = t.lt(k.inf);
            if walking.bits() == 0 {
                break;
            }
            let m0 = walking.and(tn[0].eq(t));
            let m1 = walking.and(tn[1].eq(t)).and(m0.andnot(V::all_set()));
            let m2 = walking.and(m0.or(m1).andnot(V::all_set()));
            let m = [m0, m1, m2];
            // The crossing's plane (leaf-relative, exact) and position.
            // The face's corner: the plane along the normal, the cell (clamped into the leaf)
            // along the spanning axes; the crossing's offsets in that cell.
            let (mut cell, mut frac) = ([zero; 3], [zero; 3]);
            for a in 0..3 {
                let c_rel = kk[a].fma(k.sgn[a], c0[a]);
                kk[a] = m[a].select(kk[a].add(one), kk[a]);
                let pos = t.fma(k.dv[a], q[a]);
                cell[a] = m[a].select(c_rel, pos.floor().clamp(zero, k.hi_cell[a]));
                frac[a] = pos.sub(cell[a]);
            }
            let u = m0.select(frac[1], frac[0]);
            let v = m2.select(frac[1], frac[2]);
            let base = cell[2]
                .add(k.g)
                .fma(k.py_dim, cell[1].add(k.g))
                .fma(k.sx, cell[0].add(k.g));
            let base = walking.select(base, zero);
            let sa = m0.select(k.sx, one);
            let sb = m2.select(k.sx, k.sy);
            // SAFETY: walking lanes address owned vertices of the leaf (the corner in
            // 0..=n - 1 along the spanning axes, the plane in 0..=n along the normal, plus the
            // ghost layer), the others the first samples; all inside the padded block.
            let (s00, s10, s01, s11) = unsafe {
                (
                    V::gather(data, base),
                    V::gather(data, base.add(sa)),
                    V::gather(data, base.add(sb)),
                    V::gather(data, base.add(sa).add(sb)),
                )
            };
            let lo_s = s00.min(s10).min(s01.min(s11));
            let hi_s = s00.max(s10).max(s01.max(s11));
            let a_edge = s10.sub(s00).fma(u, s00);
            let b_edge = s11.sub(s01).fma(u, s01);
            batch_value[walked] = b_edge.sub(a_edge).fma(v, a_edge).clamp(lo_s, hi_s);
            batch_t[walked] = t;
            batch_walking[walked] = walking;
            walked += 1;
        }
        let mut ends = [no_ends; STEPS];
        for i in 0..walked {
            ends[i] = tfl.classify(batch_t[i], batch_value[i]);
        }
        for i in 0..walked {
            let live = batch_walking[i].and(acc.alive());
            let bits = live.bits();
            if bits == 0 {
                break 'walk;
            }
            let cur = ends[i];
            counts.crossings += u64::from(bits.count_ones());
            if !first_step {
                counts.segments += u64::from(bits.count_ones());
                segment(tfl, kind, live, &prev, &cur, &mut acc);
            }
            prev = cur;
            first_step = false;
        }
        if walked < STEPS {
            break;
        }
    }
    let mut c = [[0.0f32; WIDTH]; 4];
    for (dst, lanes) in c.iter_mut().zip(&acc.c) {
        *dst = lanes.to_array();
    }
    for (j, index) in block.index.iter().enumerate() {
        let Some(i) = *index else { continue };
        let px = &mut accum[i];
        let t = 1.0 - px[3];
        for ch in 0..4 {
            px[ch] += t * f64::from(c[ch][j]);
        }
    }
    counts
}
