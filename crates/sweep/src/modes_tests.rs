//! The render modes through the whole renderer: closed forms on a field linear along every
//! ray, the reference ray marcher on a smooth field, both engines and schedules, and the
//! `mip` / `minip` leaf skipping.

use crate::integrate::IntegratorKind;
use crate::modes::RenderMode;
use crate::reference::clip_to_box;
use crate::reference_modes::render_reference_mode;
use crate::render::{render, Engine, Schedule};
use crate::test_fields::{
    linear_x_statistic, max_diff, on_both_engines, opts, ramp_colour, ramp_tf, ramp_value,
    smooth_field, vertex_volume as volume, view,
};
use glam::DVec3;
use przsweep_octree::bricks::BrickSource;

const MODES: [RenderMode; 3] = [RenderMode::Mip, RenderMode::Minip, RenderMode::Mean];
const INTEGRATORS: [IntegratorKind; 4] = [
    IntegratorKind::Average,
    IntegratorKind::Linear,
    IntegratorKind::Exact,
    IntegratorKind::Trilinear { subdivide: 3 },
];

/// The field `g_x` (the grid x coordinate) is linear along every ray, so on the chord
/// `[t_in, t_out]` its largest and smallest values are at the ends and its mean is its value
/// at the chord's midpoint. Every integrator's field model is exact for it.
#[test]
fn a_field_linear_along_the_ray_gives_the_closed_forms() {
    let dims = [17, 13, 11];
    let vol = volume(dims, [1.0, 0.8, 1.3], 4, |i, _, _| i as f32);
    let hi = 16.0;
    let tf = ramp_colour(hi);
    let extent = DVec3::from_array(dims.map(|n| (n - 1) as f64));
    let mut checked = 0;
    for rotate in [
        [0.0, 0.0, 0.0],
        [0.0, 90.0, 0.0],
        [30.0, 45.0, 0.0],
        [-20.0, 130.0, 65.0],
    ] {
        let v = view([40, 40], rotate, &vol);
        for mode in MODES {
            for integrator in INTEGRATORS {
                for engine in [Engine::Traverse, Engine::Sweep] {
                    for schedule in [Schedule::Tiles, Schedule::Leaves] {
                        let o = opts(integrator, engine, schedule, mode);
                        let img = render(&vol, &v, &tf, &o).unwrap().image;
                        for py in 0..40 {
                            for px in 0..40 {
                                let p = img.get(px, py);
                                let (origin, dir) = v.grid_ray(px, py);
                                let Some((t0, t1)) = clip_to_box(origin, dir, extent) else {
                                    assert_eq!(p, [0.0; 4], "({px},{py}) misses the grid");
                                    continue;
                                };
                                // The silhouette (a tiny chord) may fall either way.
                                if t1 - t0 < 0.5 {
                                    continue;
                                }
                                let want = linear_x_statistic(mode, (origin, dir), (t0, t1));
                                let got = ramp_value(p, hi);
                                let what = format!(
                                    "{mode} {integrator} {engine} {} {rotate:?} ({px},{py})",
                                    schedule.name()
                                );
                                assert_eq!(p[3], 1.0, "{what}");
                                assert!((got - want).abs() < 1e-4, "{what}: {got} vs {want}");
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
}

/// On a smooth field the engines sample the true field at face crossings and at the cuts of
/// `trilinear`; the reference marches it in steps of 0.001 (a maximum often sits on a cell
/// face, where the field has a kink, so the reference's error there is first order in its
/// step). `trilinear N` converges to it as N grows (measured per channel: N = 8: mip 7.0e-4,
/// minip 9.8e-4, mean 4.7e-4; N = 32: 1.3e-4, 7.5e-5, 2.9e-5), while the face-value model of
/// `exact` misses the extremes inside cells (measured up to 4.6e-2).
#[test]
fn modes_agree_with_the_reference_marcher_on_a_smooth_field() {
    let vol = smooth_field([20, 18, 16], 8);
    let tf = ramp_tf();
    let v = view([48, 48], [25.0, 40.0, 10.0], &vol);
    for mode in MODES {
        let want = render_reference_mode(&vol, &v, &tf, mode, 0.001);
        for (integrator, tol) in [
            (IntegratorKind::Trilinear { subdivide: 32 }, 4e-4),
            (IntegratorKind::Trilinear { subdivide: 8 }, 2.5e-3),
            (IntegratorKind::Exact, 8e-2),
        ] {
            let o = |engine| opts(integrator, engine, Schedule::Tiles, mode);
            let what = format!("{mode} {integrator}");
            on_both_engines(&vol, &v, &tf, o, &what, |engine, img| {
                // Silhouette pixels may fall either way: compare where both saw the grid.
                let (a, b): (Vec<_>, Vec<_>) = img
                    .iter()
                    .zip(&want)
                    .filter(|(p, q)| p[3] == 1.0 && q[3] == 1.0)
                    .map(|(p, q)| (*p, *q))
                    .unzip();
                assert!(a.len() > 1000);
                let d = max_diff(&a, &b);
                assert!(d < tol, "{mode} {integrator} {engine}: {d}");
            });
        }
    }
}

/// `mip` along z on the field `k` (largest at one end of every ray): once the leaves at that
/// end are drawn, every leaf behind them is skipped unread, and the image is still the
/// closed form (`leaves`, which skips nothing, gives the same). `minip` symmetrically.
#[test]
fn mip_and_minip_skip_the_leaves_that_cannot_change_a_pixel() {
    let dims = [9, 9, 41];
    let vol = volume(dims, [1.0; 3], 8, |_, _, k| k as f32);
    let tf = ramp_colour(40.0);
    for mode in [RenderMode::Mip, RenderMode::Minip] {
        let mut skipped = 0;
        for rotate in [[0.0, 0.0, 0.0], [0.0, 180.0, 0.0]] {
            let v = view([24, 24], rotate, &vol);
            let draw = |schedule| {
                let o = opts(IntegratorKind::Exact, Engine::Traverse, schedule, mode);
                render(&vol, &v, &tf, &o).unwrap()
            };
            let (tiles, leaves) = (draw(Schedule::Tiles), draw(Schedule::Leaves));
            assert_eq!(tiles.image.pixels, leaves.image.pixels, "{mode} {rotate:?}");
            assert_eq!(leaves.stats.leaves_skipped_mode, 0);
            let s = tiles.stats.leaves_skipped_mode;
            assert_eq!(
                tiles.stats.leaves_rendered + s,
                leaves.stats.leaves_rendered,
                "every leaf visit is drawn or skipped"
            );
            skipped += s;
            let c = tiles.image.get(12, 12);
            let want = if mode == RenderMode::Mip { 40.0 } else { 0.0 };
            assert!(
                (c[0] as f64 * 41.0 - 1.0 - want).abs() < 1e-4,
                "{mode}: {c:?}"
            );
        }
        // Five leaves along z: with the extreme end in front, the four behind are skipped.
        assert!(skipped >= 4, "{mode}: {skipped} skipped");
        assert_eq!(vol.layout().leaves().len(), 5);
    }
}

/// A mode ignores the transfer function's extinction, so leaves where it is zero are still
/// read (a composite render skips them).
#[test]
fn modes_read_leaves_whose_extinction_is_zero() {
    let vol = volume([9, 9, 9], [1.0; 3], 4, |i, _, _| i as f32);
    let tf = ramp_colour(8.0);
    let v = view([16, 16], [0.0, 0.0, 0.0], &vol);
    let o = |mode| {
        opts(
            IntegratorKind::Exact,
            Engine::Traverse,
            Schedule::Tiles,
            mode,
        )
    };
    let composite = render(&vol, &v, &tf, &o(RenderMode::Composite)).unwrap();
    assert_eq!(composite.stats.leaves_skipped_empty, 8);
    assert!(composite.image.pixels.iter().all(|p| p[3] == 0.0));
    let mean = render(&vol, &v, &tf, &o(RenderMode::Mean)).unwrap();
    assert_eq!(mean.stats.leaves_skipped_empty, 0);
    assert!(mean.image.pixels.iter().any(|p| p[3] == 1.0));
}
