//! The in-place leaves schedule against the tiles schedule: the same image (up to the lanes'
//! grouping), the same crossings and segments, every leaf read once, opaque leaves skipped.

use super::*;
use crate::integrate::IntegratorKind;
use crate::render::{plan_leaves, render, RenderOptions, Schedule};
use crate::test_fields::{max_diff, ramp_tf, smooth_field, tf, view};
use crate::transfer::TransferFunction;
use przsweep_octree::bricks::{FailingLeaf, InCoreVolume};

/// The schedule's options on `threads` threads (tiles of 16 pixels).
fn opts(integrator: IntegratorKind, schedule: Schedule, threads: usize) -> RenderOptions {
    RenderOptions {
        integrator,
        schedule,
        threads,
        tile_size: 16,
        ..RenderOptions::default()
    }
}

/// Renders `vol` with both schedules and checks the images and counters agree, and that the
/// leaves schedule read each leaf in view once. Returns the leaves schedule's stats.
fn agree(
    vol: &InCoreVolume,
    rotate: [f64; 3],
    tf: &TransferFunction,
    integrator: IntegratorKind,
    threads: usize,
) -> RenderStats {
    let v = view([61, 47], rotate, vol);
    let tiles = render(vol, &v, tf, &opts(integrator, Schedule::Tiles, threads)).unwrap();
    let before = vol.leaves_loaded();
    let leaves = render(vol, &v, tf, &opts(integrator, Schedule::Leaves, threads)).unwrap();
    let what = format!("{integrator:?} at {rotate:?} on {threads} threads");
    let e = max_diff(&tiles.image.pixels, &leaves.image.pixels);
    assert!(e < 1e-6, "{what}: schedules differ by {e}");
    let (plans, _) = plan_leaves(vol, &v, tf);
    assert_eq!(
        vol.leaves_loaded() - before,
        plans.len() as u64,
        "{what}: each leaf read once"
    );
    let (t, l) = (&tiles.stats, &leaves.stats);
    if t.leaves_skipped_opaque == 0 {
        assert_eq!(t.crossings, l.crossings, "{what}: crossings");
        assert_eq!(t.segments, l.segments, "{what}: segments");
    }
    leaves.stats
}

#[test]
fn in_place_leaves_match_tiles_for_every_lane_integrator_and_view() {
    let vol = smooth_field([23, 19, 17], 4);
    let tf = ramp_tf();
    let integrators = [
        IntegratorKind::Average,
        IntegratorKind::Linear,
        IntegratorKind::Exact,
        IntegratorKind::Slices { step: 2 },
    ];
    // Oblique views, an axis-aligned one (rays in the leaves' boundary planes) and one with
    // a single zero direction component.
    let views = [
        [30.0, 45.0, 0.0],
        [-20.0, 135.0, 70.0],
        [0.0, 0.0, 0.0],
        [0.0, 90.0, 0.0],
    ];
    for integrator in integrators {
        for rotate in views {
            for threads in [1, 3] {
                let st = agree(&vol, rotate, &tf, integrator, threads);
                assert!(st.crossings > 0 && st.leaves_rendered > 0);
            }
        }
    }
}

#[test]
fn opaque_leaves_behind_are_skipped_and_the_image_is_unchanged() {
    // So dense that the first leaves make every pixel opaque.
    let vol = smooth_field([33, 33, 33], 4);
    let tf = tf(&[
        (0.0, [1.0, 0.6, 0.2], 500.0),
        (100.0, [0.2, 0.6, 1.0], 500.0),
    ]);
    let st = agree(&vol, [30.0, 45.0, 0.0], &tf, IntegratorKind::Exact, 2);
    assert!(
        st.leaves_skipped_opaque > 0,
        "no leaf skipped: {:?}",
        st.leaves_skipped_opaque
    );
}

#[test]
fn only_what_the_lanes_do_is_rendered_in_place() {
    let vol = smooth_field([9, 9, 9], 4);
    let v = view([8, 8], [30.0, 45.0, 0.0], &vol);
    let tf = ramp_tf();
    let base = RenderOptions::default();
    let kind = |o: &RenderOptions| lanes_kind(&RenderContext::new(&vol, &v, &tf, o));
    assert_eq!(kind(&base), Some(EndValueKind::Exact));
    let sweep = RenderOptions {
        engine: Engine::Sweep,
        ..RenderOptions::default()
    };
    let mip = RenderOptions {
        mode: RenderMode::Mip,
        ..RenderOptions::default()
    };
    let trilinear = RenderOptions {
        integrator: IntegratorKind::Trilinear { subdivide: 4 },
        ..RenderOptions::default()
    };
    for o in [sweep, mip, trilinear] {
        assert_eq!(kind(&o), None, "{o:?}");
    }
}

#[test]
fn a_rectangle_of_the_image_in_place_equals_its_tile_on_one_thread_or_many() {
    use crate::render::{render_tile, RenderScratch, TfTables};
    let vol = smooth_field([23, 19, 17], 4);
    let tf = ramp_tf();
    let v = view([61, 47], [-20.0, 135.0, 70.0], &vol);
    let o = RenderOptions::default();
    let cx = RenderContext::new(&vol, &v, &tf, &o);
    let (plans, _) = plan_leaves(&vol, &v, &tf);
    let tables = TfTables::new(&tf);
    // A rectangle that cuts through leaves on every side.
    let target = Rect {
        x0: 13,
        y0: 7,
        x1: 29,
        y1: 20,
    };
    let mut st = RenderStats::default();
    let tile = render_tile(&cx, &plans, target, &mut RenderScratch::new(), &mut st).unwrap();
    let n = (target.width() * target.height()) as usize;
    for parallel in [false, true] {
        let mut px = vec![[0.0; 4]; n];
        let mut slots = LeafSlots::default();
        let s = render_in_place_if_lanes(
            &cx,
            &plans,
            &tables,
            target,
            &mut px,
            parallel,
            &|| {},
            &mut slots,
        )
        .unwrap()
        .expect("the lanes render this scene in place");
        let e = px
            .iter()
            .zip(&tile)
            .flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs()))
            .fold(0.0, f64::max);
        assert!(e < 1e-6, "parallel {parallel}: {e}");
        assert_eq!((s.crossings, s.segments), (st.crossings, st.segments));
        assert!(
            s.leaves_rendered < plans.len() as u64,
            "only the leaves meeting the rectangle"
        );
    }
}

#[test]
fn a_failed_read_ends_the_render_with_its_error_on_any_number_of_threads() {
    let tf = ramp_tf();
    for (pos, threads) in [(0, 3), (1, 2), (5, 3), (7, 1), (12, 4)] {
        let inner = smooth_field([23, 19, 17], 4);
        let v = view([61, 47], [30.0, 45.0, 0.0], &inner);
        let (plans, _) = plan_leaves(&inner, &v, &tf);
        let bad_leaf = plans[pos.min(plans.len() - 1)].id;
        let source = FailingLeaf {
            inner,
            bad_leaf,
            path: "store.przs".into(),
        };
        let o = opts(IntegratorKind::Exact, Schedule::Leaves, threads);
        let e = render(&source, &v, &tf, &o).unwrap_err();
        assert!(
            e.to_string()
                .contains(&format!("leaf {bad_leaf}: checksum mismatch")),
            "{e}"
        );
    }
}
