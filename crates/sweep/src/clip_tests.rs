//! Clipping through the whole renderer: the analytic chord of a constant field cut by a box
//! and an oblique plane, the reference ray marcher with the same clip (composite and modes),
//! both engines and schedules, the leaves never read, and a clip that keeps everything.

use crate::clip::{ClipRegion, ClipSpec};
use crate::integrate::IntegratorKind;
use crate::modes::RenderMode;
use crate::reference::clip_to_box;
use crate::reference_modes::{render_reference_clipped, world_clip_window};
use crate::render::{render, Engine, RenderOptions, Schedule};
use crate::scene::Shading;
use crate::test_fields::{
    linear_x_statistic, max_diff, on_both_engines, opts, ramp_colour, ramp_tf, ramp_value,
    smooth_field, tf, vertex_volume as volume, view,
};
use glam::DVec3;
use przsweep_octree::bricks::BrickSource;

const INTEGRATORS: [IntegratorKind; 4] = [
    IntegratorKind::Average,
    IntegratorKind::Linear,
    IntegratorKind::Exact,
    IntegratorKind::Trilinear { subdivide: 3 },
];

/// A box inside the grid's world box (x 0..16, y 0..9.6, z 0..13) and an oblique plane
/// through it.
fn box_and_plane() -> ClipSpec {
    ClipSpec {
        boxed: Some([[3.0, 2.0, 1.5], [12.5, 8.0, 11.0]]),
        planes: vec![[1.0, 0.5, -0.3, 8.0]],
    }
}

/// A constant field with extinction `tau` gives `1 - exp(-tau l)` with `l` the length of the
/// ray's part inside both the grid and the clip region (world-space intervals, computed
/// without the renderer's grid half-spaces), on every integrator, engine and schedule, with
/// and without shading and for a plane alone.
#[test]
fn a_constant_field_gives_the_clipped_chord() {
    let dims = [17, 13, 11];
    let vol = volume(dims, [1.0, 0.8, 1.3], 4, |_, _, _| 5.0);
    let (c, tau) = ([0.8, 0.5, 0.2], 0.3);
    let t = tf(&[(4.0, c, tau), (6.0, c, tau)]);
    let extent = DVec3::from_array(dims.map(|n| (n - 1) as f64));
    let plane_only = ClipSpec {
        boxed: None,
        planes: vec![[-0.4, 1.0, 0.7, 3.0]],
    };
    let mut checked = 0;
    for (rotate, spec) in [
        ([30.0, 45.0, 0.0], box_and_plane()),
        ([-20.0, 130.0, 65.0], box_and_plane()),
        ([10.0, -35.0, 80.0], plane_only),
    ] {
        let v = view([40, 40], rotate, &vol);
        let region = ClipRegion::new(&spec, v.axes);
        let mut cut = 0;
        for integrator in INTEGRATORS {
            for engine in [Engine::Traverse, Engine::Sweep] {
                for schedule in [Schedule::Tiles, Schedule::Leaves] {
                    for shading in [None, Some(Shading::default())] {
                        if shading.is_some() && integrator != IntegratorKind::Exact {
                            continue;
                        }
                        let o = RenderOptions {
                            clip: Some(region.clone()),
                            shading,
                            ..opts(integrator, engine, schedule, RenderMode::Composite)
                        };
                        let img = render(&vol, &v, &t, &o).unwrap().image;
                        for py in 0..40 {
                            for px in 0..40 {
                                let (origin, dir) = v.grid_ray(px, py);
                                let (w0, w1) = world_clip_window(&v, &spec, px, py);
                                let l = clip_to_box(origin, dir, extent)
                                    .map_or(0.0, |(a, b)| (b.min(w1) - a.max(w0)).max(0.0));
                                let want = 1.0 - (-tau * l).exp();
                                let got = img.get(px, py)[3] as f64;
                                let what = format!(
                                    "{integrator} {engine} {} {rotate:?} shaded {} ({px},{py})",
                                    schedule.name(),
                                    shading.is_some()
                                );
                                assert!((got - want).abs() < 1e-5, "{what}: {got} vs {want}");
                                let full =
                                    clip_to_box(origin, dir, extent).map_or(0.0, |(a, b)| b - a);
                                if l > 0.1 && l < full - 0.1 {
                                    cut += 1;
                                }
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(cut > 1000, "{rotate:?}: only {cut} pixels cut by the clip");
    }
    assert!(checked > 50_000);
}

/// On a smooth field, clipped renders against the reference marcher clipped in world space,
/// with `trilinear 16` (measured per channel: composite 3.7e-5, as unclipped; mip 1.7e-4, the
/// field's variation between cuts; mean 5.4e-5); both engines agree.
#[test]
fn clipped_renders_agree_with_the_clipped_reference() {
    let vol = smooth_field([12, 11, 10], 4);
    let t = ramp_tf();
    let spec = ClipSpec {
        boxed: Some([[2.0, 1.5, 1.0], [9.0, 8.5, 9.5]]),
        planes: vec![[0.6, -0.5, 0.4, 4.0]],
    };
    let integrator = IntegratorKind::Trilinear { subdivide: 16 };
    for rotate in [[30.0, 60.0, 10.0], [10.0, -35.0, 80.0]] {
        let v = view([40, 40], rotate, &vol);
        for (mode, step, tol) in [
            (RenderMode::Composite, 0.005, 1e-4),
            (RenderMode::Mip, 0.001, 4e-4),
            (RenderMode::Mean, 0.005, 1.5e-4),
        ] {
            let want = render_reference_clipped(&vol, &v, &t, (mode, None), Some(&spec), step);
            let o = |engine| RenderOptions {
                clip: Some(ClipRegion::new(&spec, v.axes)),
                ..opts(integrator, engine, Schedule::Tiles, mode)
            };
            let what = format!("{mode} {rotate:?}");
            on_both_engines(&vol, &v, &t, o, &what, |engine, img| {
                let d = max_diff(img, &want);
                assert!(d < tol, "{mode} {engine} {rotate:?}: {d}");
            });
        }
    }
}

/// Leaves entirely outside the region are never read (`leaves_clipped`), and a region that
/// holds the whole grid changes nothing (the clipped scalar path against the unclipped
/// lanes).
#[test]
fn leaves_outside_the_region_are_never_read() {
    let dims = [33, 33, 33];
    let vol = smooth_field(dims, 8);
    let t = ramp_tf();
    let v = view([48, 48], [30.0, 45.0, 0.0], &vol);
    // World x = grid x (spacing 1): keep x <= 10, so the leaves starting at x >= 16 go.
    let spec = ClipSpec {
        boxed: None,
        planes: vec![[1.0, 0.0, 0.0, 10.0]],
    };
    for engine in [Engine::Traverse, Engine::Sweep] {
        let o = RenderOptions {
            clip: Some(ClipRegion::new(&spec, v.axes)),
            ..opts(
                IntegratorKind::Exact,
                engine,
                Schedule::Tiles,
                RenderMode::Composite,
            )
        };
        let out = render(&vol, &v, &t, &o).unwrap();
        let outside = vol
            .layout()
            .leaves()
            .iter()
            .filter(|l| l.cell_lo[0] >= 16)
            .count() as u64;
        assert_eq!(outside, 32);
        assert_eq!(out.stats.leaves_clipped, outside, "{engine}");
        let plain = render(
            &vol,
            &v,
            &t,
            &opts(
                IntegratorKind::Exact,
                engine,
                Schedule::Tiles,
                RenderMode::Composite,
            ),
        )
        .unwrap();
        assert_eq!(plain.stats.leaves_clipped, 0);
        assert!(out.stats.leaves_rendered < plain.stats.leaves_rendered);
        // Everything kept: the same image as no clip at all.
        let all = ClipSpec {
            boxed: Some([[-1.0; 3], [40.0; 3]]),
            planes: vec![],
        };
        let o = RenderOptions {
            clip: Some(ClipRegion::new(&all, v.axes)),
            ..opts(
                IntegratorKind::Exact,
                engine,
                Schedule::Tiles,
                RenderMode::Composite,
            )
        };
        let kept = render(&vol, &v, &t, &o).unwrap();
        assert_eq!(kept.stats.leaves_clipped, 0);
        let d = kept.image.max_abs_diff(&plain.image);
        assert!(d < 1e-5, "{engine}: {d}");
    }
}

/// The field `g_x` is linear along every ray and the cut values are interpolated on the
/// segment's line, so a clipped `mip`, `minip` or `mean` is the value at the clipped chord's
/// ends or midpoint, for every integrator.
#[test]
fn modes_on_a_linear_field_see_the_clipped_chord_only() {
    let dims = [17, 13, 11];
    let vol = volume(dims, [1.0, 0.8, 1.3], 4, |i, _, _| i as f32);
    let hi = 16.0;
    let t = ramp_colour(hi);
    let extent = DVec3::from_array(dims.map(|n| (n - 1) as f64));
    let spec = box_and_plane();
    let v = view([40, 40], [-20.0, 130.0, 65.0], &vol);
    let mut checked = 0;
    for mode in [RenderMode::Mip, RenderMode::Minip, RenderMode::Mean] {
        for integrator in INTEGRATORS {
            for engine in [Engine::Traverse, Engine::Sweep] {
                let o = RenderOptions {
                    clip: Some(ClipRegion::new(&spec, v.axes)),
                    ..opts(integrator, engine, Schedule::Tiles, mode)
                };
                let img = render(&vol, &v, &t, &o).unwrap().image;
                for py in 0..40 {
                    for px in 0..40 {
                        let (origin, dir) = v.grid_ray(px, py);
                        let (w0, w1) = world_clip_window(&v, &spec, px, py);
                        let Some((a, b)) = clip_to_box(origin, dir, extent) else {
                            continue;
                        };
                        let (t0, t1) = (a.max(w0), b.min(w1));
                        // Silhouettes of the clipped chord may fall either way.
                        if t1 - t0 < 0.2 {
                            continue;
                        }
                        let want = linear_x_statistic(mode, (origin, dir), (t0, t1));
                        let p = img.get(px, py);
                        let got = ramp_value(p, hi);
                        let what = format!("{mode} {integrator} {engine} ({px},{py})");
                        assert_eq!(p[3], 1.0, "{what}");
                        assert!((got - want).abs() < 1e-4, "{what}: {got} vs {want}");
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 2000, "{checked}");
}

/// A leaf table made once gives every view the planning that view makes alone: the same
/// leaves in the same order, and the same counts of empty and clipped leaves.
#[test]
fn a_leaf_table_made_once_plans_every_view_as_the_view_alone() {
    use crate::render::{plan_leaves_in, plan_leaves_with, LeafTable, RenderContext};
    // f = x with zero extinction below 10: the leaves with x <= 8 are empty.
    let vol = volume([33, 29, 25], [1.0, 0.9, 1.1], 8, |i, _, _| i as f32);
    let t = tf(&[(10.0, [0.0, 0.0, 0.0], 0.0), (32.0, [1.0, 1.0, 1.0], 2.0)]);
    let v0 = view([40, 40], [0.0, 0.0, 0.0], &vol);
    let clip = ClipRegion::new(&box_and_plane(), v0.axes);
    for region in [None, Some(&clip)] {
        let o = RenderOptions {
            clip: region.cloned(),
            ..opts(
                IntegratorKind::Exact,
                Engine::Traverse,
                Schedule::Tiles,
                RenderMode::Composite,
            )
        };
        let table = LeafTable::new(&RenderContext::new(&vol, &v0, &t, &o));
        for rotate in [[0.0, 0.0, 0.0], [30.0, 45.0, 0.0], [-70.0, 200.0, 15.0]] {
            let v = view([40, 40], rotate, &vol);
            let alone = plan_leaves_in(&RenderContext::new(&vol, &v, &t, &o));
            assert_eq!(plan_leaves_with(&vol, &v, &table), alone, "{rotate:?}");
            assert!(
                alone.skipped_empty > 0 && !alone.plans.is_empty(),
                "{rotate:?}: {} empty, {} planned, {} clipped",
                alone.skipped_empty,
                alone.plans.len(),
                alone.clipped
            );
            assert_eq!(alone.clipped > 0, region.is_some());
        }
    }
}
