//! Tests of the sweep: every face once in depth order, heap and sorted orders agree, clipping.
use super::*;
use crate::camera::{Camera, View};
use std::collections::HashSet;

fn view(rotate: [f64; 3], dims: [usize; 3]) -> View {
    let cam = Camera {
        size: [64, 64],
        rotate,
        zoom: 1.0,
    };
    View::new(&cam, dims, [1.0, 1.3, 0.8])
}

#[test]
fn every_face_exactly_once_and_depth_never_decreases() {
    let boxes = [
        ([0u32, 0, 0], [4u32, 4, 4]),
        ([3, 1, 2], [8, 3, 9]),
        ([0, 0, 0], [1, 1, 1]),
        ([2, 5, 0], [9, 6, 3]),
    ];
    for rotate in [
        [0.0, 0.0, 0.0],
        [90.0, 0.0, 0.0],
        [45.0, 45.0, 0.0],
        [30.0, 60.0, 10.0],
        [-170.0, 20.0, 95.0],
    ] {
        let v = view(rotate, [12, 12, 12]);
        for order in [SweepOrder::Sorted, SweepOrder::Heap] {
            let mut scratch = SweepScratch {
                order,
                ..SweepScratch::default()
            };
            for (lo, hi) in boxes {
                let mut seen = HashSet::new();
                let mut faces = 0usize;
                let mut last = f64::NEG_INFINITY;
                let mut vertices = 0usize;
                let mut monotone = true;
                let mut face_depth_ok = true;
                scratch.sweep(
                    &v.grid_to_screen,
                    v.screen_offset,
                    lo,
                    hi,
                    |_, d| {
                        monotone &= d >= last;
                        last = d;
                        vertices += 1;
                    },
                    |f, d| {
                        faces += 1;
                        assert!(seen.insert(f), "face {f:?} twice");
                        // The face's corners are all at least as deep as the vertex that projects it.
                        for c in f.corners() {
                            face_depth_ok &=
                                vertex_screen(&v.grid_to_screen, v.screen_offset, c).z >= d;
                            assert!((0..3).all(|a| c[a] >= lo[a] && c[a] <= hi[a]));
                        }
                    },
                );
                let cells: [usize; 3] = std::array::from_fn(|a| (hi[a] - lo[a]) as usize);
                let verts: usize = cells.iter().map(|c| c + 1).product();
                assert!(monotone, "pop depth decreased at {rotate:?}");
                assert!(
                    face_depth_ok,
                    "a face was projected before its nearest vertex"
                );
                assert_eq!(vertices, verts);
                assert_eq!(faces, face_count(cells), "box {lo:?}..{hi:?} at {rotate:?}");
            }
        }
    }
}

/// The (vertex, depth) and (face, depth) events of one sweep, in order.
fn events(order: SweepOrder, v: &View, lo: [u32; 3], hi: [u32; 3]) -> Vec<([u32; 3], usize, f64)> {
    let mut scratch = SweepScratch {
        order,
        ..SweepScratch::default()
    };
    let out = std::cell::RefCell::new(Vec::new());
    scratch.sweep(
        &v.grid_to_screen,
        v.screen_offset,
        lo,
        hi,
        |g, d| out.borrow_mut().push((g, 3, d)),
        |f, d| out.borrow_mut().push((f.origin, f.normal, d)),
    );
    out.into_inner()
}

#[test]
fn sorted_and_heap_orders_report_the_same_events() {
    // Always: the same vertex depths in the same order and the same faces at the same
    // depths. Where no two vertices of the box tie in depth: the very same event sequence.
    let mut tie_free = 0;
    for rotate in [
        [30.0, 45.0, 0.0],
        [30.0, 60.0, 10.0],
        [-170.0, 20.0, 95.0],
        [12.0, -33.0, 71.0],
        [0.0, 0.0, 0.0],
    ] {
        let v = view(rotate, [20, 20, 20]);
        for (lo, hi) in [([0u32, 0, 0], [9u32, 9, 9]), ([3, 1, 2], [17, 6, 19])] {
            let sorted = events(SweepOrder::Sorted, &v, lo, hi);
            let heap = events(SweepOrder::Heap, &v, lo, hi);
            assert_eq!(sorted.len(), heap.len());
            let vertex_depths = |ev: &[([u32; 3], usize, f64)]| -> Vec<u64> {
                ev.iter()
                    .filter(|e| e.1 == 3)
                    .map(|e| e.2.to_bits())
                    .collect()
            };
            let face_set = |ev: &[([u32; 3], usize, f64)]| -> HashSet<([u32; 3], usize, u64)> {
                ev.iter()
                    .filter(|e| e.1 < 3)
                    .map(|e| (e.0, e.1, e.2.to_bits()))
                    .collect()
            };
            let depths = vertex_depths(&sorted);
            assert_eq!(depths, vertex_depths(&heap), "at {rotate:?}");
            assert_eq!(face_set(&sorted), face_set(&heap), "at {rotate:?}");
            let mut distinct = depths.clone();
            distinct.sort_unstable();
            distinct.dedup();
            if distinct.len() == depths.len() {
                tie_free += 1;
                for (a, b) in sorted.iter().zip(&heap) {
                    assert_eq!(
                        (a.0, a.1, a.2.to_bits()),
                        (b.0, b.1, b.2.to_bits()),
                        "at {rotate:?}"
                    );
                }
            }
        }
    }
    assert!(
        tie_free >= 2,
        "no tie-free view was compared event by event"
    );
}

#[test]
fn vertex_depth_is_bit_identical_to_vertex_screen() {
    for rotate in [[30.0, 45.0, 0.0], [0.0, 0.0, 0.0], [-170.0, 20.0, 95.0]] {
        let v = view(rotate, [300, 300, 300]);
        for g in [
            [0u32, 0, 0],
            [1, 2, 3],
            [299, 17, 123],
            [255, 255, 255],
            [7, 299, 0],
        ] {
            let (m, o) = (&v.grid_to_screen, v.screen_offset);
            assert_eq!(
                vertex_depth(m, o, g).to_bits(),
                vertex_screen(m, o, g).z.to_bits()
            );
            let d = vertex_depth(m, o, g);
            assert_eq!(key_depth(depth_key(d)).to_bits(), d.to_bits());
        }
    }
}

#[test]
fn sorted_order_handles_depth_ties_of_axis_aligned_views() {
    // Axis-aligned views make whole slices of vertices tie in depth: each face is still
    // reported once, and never before a vertex deeper than its nearest corner.
    for rotate in [
        [0.0, 0.0, 0.0],
        [90.0, 0.0, 0.0],
        [0.0, 180.0, 0.0],
        [0.0, 0.0, 90.0],
    ] {
        let v = view(rotate, [8, 8, 8]);
        let ev = events(SweepOrder::Sorted, &v, [0, 0, 0], [5, 4, 6]);
        let faces: HashSet<([u32; 3], usize)> =
            ev.iter().filter(|e| e.1 < 3).map(|e| (e.0, e.1)).collect();
        assert_eq!(faces.len(), ev.iter().filter(|e| e.1 < 3).count());
        assert_eq!(faces.len(), face_count([5, 4, 6]));
        assert!(ev.windows(2).all(|w| w[1].2 >= w[0].2));
    }
}

#[test]
fn cube_face_count_closed_form() {
    for l in 1..6 {
        assert_eq!(face_count([l, l, l]), 3 * l * l * (l + 1));
    }
}

#[test]
fn depth_key_orders_like_depth() {
    let ds = [-1e300, -3.5, -1e-300, -0.0, 0.0, 1e-300, 2.0, 7.5e10];
    for w in ds.windows(2) {
        assert!(depth_key(w[0]) <= depth_key(w[1]), "{} {}", w[0], w[1]);
    }
    assert!(depth_key(-3.5) < depth_key(2.0));
}

#[test]
fn clip_box_keeps_every_vertex_projecting_into_the_rectangle() {
    for rotate in [
        [0.0, 0.0, 0.0],
        [30.0, 60.0, 10.0],
        [90.0, 0.0, 0.0],
        [45.0, 45.0, 0.0],
    ] {
        let v = view(rotate, [20, 20, 20]);
        let (lo, hi) = ([2u32, 3, 1], [15u32, 12, 18]);
        for (xr, yr) in [
            ([10.0, 20.0], [30.0, 34.0]),
            ([0.0, 64.0], [0.0, 64.0]),
            ([31.0, 31.5], [5.0, 60.0]),
        ] {
            let clipped = clip_box(&v.grid_to_screen, v.screen_offset, lo, hi, xr, yr);
            let mut any = false;
            for k in lo[2]..=hi[2] {
                for j in lo[1]..=hi[1] {
                    for i in lo[0]..=hi[0] {
                        let s = vertex_screen(&v.grid_to_screen, v.screen_offset, [i, j, k]);
                        if s.x >= xr[0] && s.x <= xr[1] && s.y >= yr[0] && s.y <= yr[1] {
                            any = true;
                            let (clo, chi) =
                                clipped.expect("a vertex projects inside but the clip is empty");
                            for (a, c) in [i, j, k].into_iter().enumerate() {
                                assert!(
                                    c >= clo[a] && c <= chi[a],
                                    "vertex {:?} outside clip at {rotate:?}",
                                    [i, j, k]
                                );
                            }
                        }
                    }
                }
            }
            if let (true, Some((clo, chi))) = (any, clipped) {
                // A small rectangle clips the box to a small part of it.
                let vol = |l: [u32; 3], h: [u32; 3]| {
                    (0..3).map(|a| (h[a] - l[a] + 1) as f64).product::<f64>()
                };
                if xr[1] - xr[0] <= 10.0 && yr[1] - yr[0] <= 10.0 {
                    assert!(
                        vol(clo, chi) < 0.5 * vol(lo, hi),
                        "loose clip at {rotate:?}"
                    );
                }
            }
        }
    }
    let v = view([0.0; 3], [20, 20, 20]);
    assert!(clip_box(
        &v.grid_to_screen,
        v.screen_offset,
        [0; 3],
        [4; 3],
        [-50.0, -40.0],
        [0.0, 64.0]
    )
    .is_none());
}
