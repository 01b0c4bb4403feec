//! The per-leaf exact traversal in f64, for every integrator and shading: each pixel's
//! crossings merged in depth order from the three plane families (a 3-axis DDA), each
//! consecutive pair integrated by the same segment function ([`SegmentFn`]) and entry maker
//! ([`MakeEntry`]) the sweep uses, so that both engines see the same crossings, values and
//! integrands.

use super::rays::{thin_run, LeafPlanes, Run};
use super::Crossings;
use crate::camera::View;
use crate::integrate::Rgba;
use crate::lattice::plane_crossing;
use crate::lists::{ListEntry, MakeEntry, SegmentFn};
use crate::raster::Rect;
use crate::segments::LeafSamples;

/// What one leaf traversal did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TraverseCounts {
    /// Ray-plane crossings kept.
    pub crossings: u64,
    /// Segments integrated and composited.
    pub segments: u64,
}

impl std::ops::AddAssign for TraverseCounts {
    fn add_assign(&mut self, o: TraverseCounts) {
        self.crossings += o.crossings;
        self.segments += o.segments;
    }
}

/// Traverses one leaf for every pixel of `clip` (inside `rect`, the rectangle of `accum`,
/// rows top to bottom), compositing its segments between the crossings `crossings` keeps
/// behind what `accum` holds.
#[allow(clippy::too_many_arguments)]
pub(crate) fn traverse_leaf<E: ListEntry, S: SegmentFn<E>, M: MakeEntry<E>>(
    view: &View,
    crossings: Crossings,
    samples: &LeafSamples,
    clip: Rect,
    rect: Rect,
    accum: &mut [Rgba],
    seg: &mut S,
    make: &mut M,
) -> TraverseCounts {
    let planes = LeafPlanes::new(view, samples.leaf(), crossings);
    let mut counts = TraverseCounts::default();
    let w = rect.width() as usize;
    for py in clip.y0..clip.y1 {
        for px in clip.x0..clip.x1 {
            let (o, d) = view.grid_ray(px, py);
            if !planes.in_edge_on_slabs(o) || planes.misses(o) {
                continue;
            }
            let p = (py - rect.y0) as usize * w + (px - rect.x0) as usize;
            counts += traverse_ray(&planes, samples, (px, py), o, d, &mut accum[p], seg, make);
        }
    }
    counts
}

/// One family's crossings in increasing depth: the next plane and how many are left.
#[derive(Debug, Clone, Copy)]
struct Cursor {
    c: i64,
    step: i64,
    left: i64,
    t: f64,
}

/// One pixel's ray through the leaf.
#[allow(clippy::too_many_arguments)]
#[inline]
fn traverse_ray<E: ListEntry, S: SegmentFn<E>, M: MakeEntry<E>>(
    planes: &LeafPlanes,
    samples: &LeafSamples,
    (px, py): (u32, u32),
    o: glam::DVec3,
    d: glam::DVec3,
    acc: &mut Rgba,
    seg: &mut S,
    make: &mut M,
) -> TraverseCounts {
    let mut cur = [Cursor {
        c: 0,
        step: 0,
        left: 0,
        t: f64::INFINITY,
    }; 3];
    let nf = planes.families.len();
    for (k, fam) in planes.families.iter().enumerate() {
        let Run { first, end } = planes.run(fam, o, d);
        // Depth grows with c when d_f > 0 (inv > 0); every `stride`-th plane is kept.
        let increasing = fam.inv > 0.0;
        let (c, left) = thin_run(
            first as f64,
            end as f64,
            planes.lo[fam.f],
            fam.stride as f64,
            increasing,
        );
        if left <= 0.0 {
            continue;
        }
        let c = c as i64;
        let step = if increasing { fam.stride } else { -fam.stride };
        let t = plane_crossing(o, d, fam.inv, fam.f, c as f64).0;
        cur[k] = Cursor {
            c,
            step,
            left: left as i64,
            t,
        };
    }
    let mut counts = TraverseCounts::default();
    let mut prev: Option<E> = None;
    loop {
        // The nearest pending crossing (ties: the lower family first).
        let mut k = usize::MAX;
        let mut t = f64::INFINITY;
        for (i, cu) in cur.iter().enumerate().take(nf) {
            if cu.left > 0 && (k == usize::MAX || cu.t < t) {
                (k, t) = (i, cu.t);
            }
        }
        if k == usize::MAX {
            break;
        }
        let fam = planes.families[k];
        let c = cur[k].c;
        let (t, ga, gb) = plane_crossing(o, d, fam.inv, fam.f, c as f64);
        let cu = &mut cur[k];
        cu.left -= 1;
        cu.c += cu.step;
        if cu.left > 0 {
            cu.t = plane_crossing(o, d, fam.inv, fam.f, cu.c as f64).0;
        }
        counts.crossings += 1;
        // The face owning the crossing (run() kept only crossings inside the leaf; one on
        // the leaf's upper side face, kept by the closed rule of lattice.rs, belongs to the
        // leaf's last face there, at u or v = 1).
        let cell = |g: f64, x: usize| g.floor().min(planes.hi[x] - 1.0).max(planes.lo[x]);
        let (oa, ob) = (cell(ga, fam.a), cell(gb, fam.b));
        let mut origin = [0u32; 3];
        origin[fam.f] = c as u32;
        origin[fam.a] = oa as u32;
        origin[fam.b] = ob as u32;
        let face = crate::sweep::Face {
            origin,
            normal: fam.f,
        };
        let s = samples.face(origin, fam.a, fam.b);
        let (u, v) = (ga - oa, gb - ob);
        // As raster_face_uv: bilinear, clamped to the corners' range.
        let (s_lo, s_hi) = (
            s[0].min(s[1]).min(s[2].min(s[3])),
            s[0].max(s[1]).max(s[2].max(s[3])),
        );
        let value = ((1.0 - v) * (s[0] + u * (s[1] - s[0])) + v * (s[2] + u * (s[3] - s[2])))
            .clamp(s_lo, s_hi);
        make.face(&face.corners());
        let entry = make.entry(t, value, u, v);
        if let Some(front) = prev {
            if seg.accumulate(px, py, front, entry, acc) {
                counts.segments += 1;
            }
        }
        prev = Some(entry);
    }
    counts
}
