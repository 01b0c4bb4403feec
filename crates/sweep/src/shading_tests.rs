//! Tests of gradient shading: the shaded integrators against the plain ones, vertex gradients
//! against closed forms, whole shaded renders against a closed form (linear field) and the
//! shaded reference, the no-cost rule, and unshaded images unchanged since before shading.

use super::*;
use crate::camera::Camera;
use crate::image_out::Image;
use crate::integrate::{Average, EndValueIntegrator, Exact, IntegratorKind, Linear};
use crate::reference::render_reference_shaded;
use crate::render::{plan_leaves, render, work_units, Engine, RenderOptions, Schedule};
use crate::test_fields::{ramp_tf, smooth_field, tf, vertex_volume as volume_at_vertices, view};
use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// A volume sampled from `f(x, y, z)` at the vertices' world positions.
fn volume(
    dims: [usize; 3],
    spacing: [f64; 3],
    leaf: usize,
    f: impl Fn(f64, f64, f64) -> f64,
) -> InCoreVolume {
    volume_at_vertices(dims, spacing, leaf, |i, j, k| {
        f(
            i as f64 * spacing[0],
            j as f64 * spacing[1],
            k as f64 * spacing[2],
        ) as f32
    })
}

fn opts(integrator: IntegratorKind, schedule: Schedule, shading: Option<Shading>) -> RenderOptions {
    RenderOptions {
        integrator,
        schedule,
        tile_size: 13,
        threads: 2,
        shading,
        ..RenderOptions::default()
    }
}

const KINDS: [IntegratorKind; 4] = [
    IntegratorKind::Average,
    IntegratorKind::Linear,
    IntegratorKind::Exact,
    IntegratorKind::Trilinear { subdivide: 4 },
];

#[test]
fn no_shade_gives_the_plain_integrators_bit_for_bit() {
    let t = tf(&[
        (30.0, [0.0, 0.0, 0.0], 0.0),
        (45.0, [1.0, 0.5, 0.2], 0.15),
        (60.0, [0.3, 0.9, 0.4], 0.05),
        (75.0, [1.0, 1.0, 1.0], 0.4),
    ]);
    let n = Shade::NONE;
    for &(l, a, b) in &[
        (1.0, 20.0, 80.0),
        (0.3, 70.0, 33.0),
        (2.5, 45.0, 45.0),
        (1e-9, 50.0, 51.0),
        (4.0, 75.0, 90.0),
        (0.7, 10.0, 29.0),
    ] {
        assert_eq!(
            Exact.shaded(&t, l, (a, n), (b, n)),
            Exact.segment(&t, l, a, b)
        );
        assert_eq!(
            Linear.shaded(&t, l, (a, n), (b, n)),
            Linear.segment(&t, l, a, b)
        );
        assert_eq!(
            Average.shaded(&t, l, (a, n), (b, n)),
            Average.segment(&t, l, a, b)
        );
    }
    // And a real shade changes the colour but not the opacity.
    let s = Shade {
        factor: 0.5,
        specular: 0.1,
    };
    let (plain, shaded) = (
        Exact.segment(&t, 1.0, 40.0, 70.0),
        Exact.shaded(&t, 1.0, (40.0, s), (70.0, s)),
    );
    assert_eq!(plain[3], shaded[3]);
    assert!((shaded[0] - (0.5 * plain[0] + 0.1 * plain[3])).abs() < 1e-12);
}

#[test]
fn vertex_gradients_are_central_inside_and_one_sided_on_the_border() {
    // f = x^2 + 2 y^2 - z: central differences are exact for quadratics (2x, 4y, -1);
    // one-sided ones at x = 0 give (h^2 - 0) / h = h, at x = x_(n-1) give x_(n-1) + x_(n-2).
    let (dims, h) = ([7, 6, 5], [0.5, 1.5, 1.0]);
    let vol = volume(dims, h, 3, |x, y, z| x * x + 2.0 * y * y - z);
    let want = |i: usize, n: usize, h: f64, d: &dyn Fn(f64) -> f64, f: &dyn Fn(f64) -> f64| {
        let x = i as f64 * h;
        if i == 0 {
            (f(h) - f(0.0)) / h
        } else if i == n - 1 {
            (f(x) - f(x - h)) / h
        } else {
            d(x)
        }
    };
    let mut seen = 0;
    let mut buf = Vec::new();
    let mut grads = LeafGradients::default();
    for id in 0..vol.layout().leaves().len() {
        vol.read_leaf(id, &mut buf).unwrap();
        let leaf = *vol.layout().leaf(id);
        let s = LeafSamples::new(&buf, &leaf).unwrap();
        let n = grads.compute(&s, dims, DMat3::from_diagonal(DVec3::from_array(h).recip()));
        assert_eq!(
            n as usize,
            leaf.cells().iter().map(|c| c + 1).product::<usize>()
        );
        for k in leaf.cell_lo[2]..=leaf.cell_hi[2] {
            for j in leaf.cell_lo[1]..=leaf.cell_hi[1] {
                for i in leaf.cell_lo[0]..=leaf.cell_hi[0] {
                    let g = grads.at([i, j, k]);
                    let w = [
                        want(i as usize, dims[0], h[0], &|x| 2.0 * x, &|x| x * x),
                        want(j as usize, dims[1], h[1], &|y| 4.0 * y, &|y| 2.0 * y * y),
                        want(k as usize, dims[2], h[2], &|_| -1.0, &|z| -z),
                    ];
                    for a in 0..3 {
                        assert!((g[a] - w[a]).abs() < 1e-4, "{:?} axis {a}", [i, j, k]);
                    }
                    let r = crate::reference::vertex_gradient(&vol, [i, j, k].map(|c| c as usize));
                    assert!((r - DVec3::from_array(g)).length() < 1e-4);
                    seen += 1;
                }
            }
        }
    }
    assert!(seen >= 7 * 6 * 5, "{seen}");
}

/// The shading of a constant world gradient `g` under `view`, from the definition.
fn closed_form_shade(s: &Shading, view: &View, g: DVec3) -> (f64, f64) {
    let rt = view.rotation.transpose();
    let n = g.normalize();
    let l = rt * DVec3::from_array(s.light).normalize();
    let v = rt * DVec3::Z;
    let h = (l + v).normalize();
    (
        s.ambient + s.diffuse * n.dot(l).abs(),
        s.specular * n.dot(h).abs().powf(s.shininess),
    )
}

#[test]
fn linear_field_is_shaded_by_a_constant_known_factor() {
    // f = 10 + 2x + 3y - z in world units: every vertex gradient (central or one-sided) is
    // (2, 3, -1), so c_shaded = factor c + specular everywhere and, colours staying below 1,
    // L_shaded = factor L + specular alpha with alpha unchanged (weights sum to alpha).
    let vol = volume([9, 8, 7], [1.0, 0.9, 1.1], 4, |x, y, z| {
        10.0 + 2.0 * x + 3.0 * y - z
    });
    let t = tf(&[
        (8.0, [0.1, 0.6, 0.3], 0.05),
        (20.0, [0.5, 0.2, 0.6], 0.3),
        (40.0, [0.3, 0.3, 0.0], 0.1),
    ]);
    let sh = Shading {
        ambient: 0.2,
        diffuse: 0.6,
        specular: 0.3,
        shininess: 7.5,
        light: [0.3, 0.5, -1.0],
    };
    for rotate in [[30.0, 60.0, 10.0], [-20.0, 135.0, 70.0]] {
        let v = view([36, 36], rotate, &vol);
        let (factor, specular) = closed_form_shade(&sh, &v, DVec3::new(2.0, 3.0, -1.0));
        assert!(
            factor > 0.25 && factor < 0.79 && specular > 1e-6,
            "{factor} {specular}"
        );
        let check = |plain: &[[f32; 4]], shaded: &[[f32; 4]], what: &str| {
            assert!(plain.iter().any(|p| p[3] > 0.2), "{what}: empty image");
            for (p, s) in plain.iter().zip(shaded) {
                // The plain `exact` and `linear` run in the traversal's f32 lanes, the shaded
                // ones in f64 (measured 3.0e-6 apart here; bit-identical under the sweep).
                assert!((p[3] - s[3]).abs() <= 5e-6, "{what}: alpha {p:?} {s:?}");
                for ch in 0..3 {
                    let want = factor * p[ch] as f64 + specular * p[3] as f64;
                    assert!(
                        (s[ch] as f64 - want).abs() <= 1e-5,
                        "{what} {rotate:?}: {} vs {want}",
                        s[ch]
                    );
                }
            }
        };
        for kind in KINDS {
            for schedule in [Schedule::Tiles, Schedule::Leaves] {
                let plain = render(&vol, &v, &t, &opts(kind, schedule, None)).unwrap();
                let shaded = render(&vol, &v, &t, &opts(kind, schedule, Some(sh))).unwrap();
                check(&plain.image.pixels, &shaded.image.pixels, kind.name());
            }
        }
        let plain = render_reference_shaded(&vol, &v, &t, None, 0.05);
        let shaded = render_reference_shaded(&vol, &v, &t, Some(&sh), 0.05);
        check(&plain, &shaded, "reference");
    }
}

#[test]
fn shaded_render_is_close_to_the_shaded_reference() {
    // Measured (max abs over channels, 32x32, reference step 0.01, which changes nothing at
    // 3 digits against 0.005): `exact` 4.2e-2 and 3.3e-2 (scalar, shading factor and
    // highlight all linear between face crossings); `trilinear` with 4 / 8 / 16 / 32 / 64
    // pieces 2.7e-3 / 8.7e-4 / 2.4e-4 / 7.9e-5 / 2.1e-5 and 2.0e-3 / 5.5e-4 / 2.4e-4 /
    // 3.0e-5 / 8.3e-6: second order in the piece length.
    const STEP: f64 = 0.01;
    let vol = smooth_field([9, 8, 7], 4);
    let t = ramp_tf();
    let sh = Shading {
        light: [0.4, 0.3, -1.0],
        ..Shading::default()
    };
    for rotate in [[30.0, 60.0, 10.0], [10.0, -35.0, 80.0]] {
        let v = view([32, 32], rotate, &vol);
        let reference = Image {
            width: 32,
            height: 32,
            pixels: render_reference_shaded(&vol, &v, &t, Some(&sh), STEP),
        };
        let unshaded = Image {
            width: 32,
            height: 32,
            pixels: render_reference_shaded(&vol, &v, &t, None, 0.01),
        };
        let run = |kind| {
            render(&vol, &v, &t, &opts(kind, Schedule::Tiles, Some(sh)))
                .unwrap()
                .image
        };
        let exact = run(IntegratorKind::Exact);
        let tri = run(IntegratorKind::Trilinear { subdivide: 16 });
        let tri32 = run(IntegratorKind::Trilinear { subdivide: 32 });
        let (e_exact, e_tri) = (exact.max_abs_diff(&reference), tri.max_abs_diff(&reference));
        let e_tri32 = tri32.max_abs_diff(&reference);
        let shading_effect = unshaded.max_abs_diff(&reference);
        eprintln!(
            "rot {rotate:?}: shaded exact {e_exact:.2e}, trilinear/16 {e_tri:.2e}, \
             shading changes the reference by {shading_effect:.2e}"
        );
        assert!(
            shading_effect > 0.1,
            "shading barely matters: {shading_effect}"
        );
        assert!(e_exact < 6e-2, "exact {e_exact}");
        assert!(e_tri < 5e-4, "trilinear {e_tri}");
        assert!(
            e_tri32 < e_tri / 2.5,
            "no convergence: {e_tri} then {e_tri32}"
        );
        assert!(
            e_tri < 0.1 * e_exact,
            "trilinear {e_tri} vs exact {e_exact}"
        );
    }
}

#[test]
fn gradients_are_evaluated_only_when_shading_is_asked_for() {
    let vol = smooth_field([13, 11, 9], 5);
    let t = ramp_tf();
    let v = view([40, 40], [30.0, 60.0, 10.0], &vol);
    for kind in KINDS {
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            let plain = render(&vol, &v, &t, &opts(kind, schedule, None)).unwrap();
            assert_eq!(plain.stats.gradient_evaluations, 0, "{kind} {schedule:?}");
            let sh = Some(Shading::default());
            let shaded = render(&vol, &v, &t, &opts(kind, schedule, sh)).unwrap();
            assert!(shaded.stats.gradient_evaluations > 0);
            if schedule == Schedule::Leaves {
                // Once per leaf swept: its owned vertices.
                let (plans, _) = plan_leaves(&vol, &v, &t);
                let want: usize = plans
                    .iter()
                    .map(|p| {
                        let c = vol.layout().leaf(p.id).cells();
                        (c[0] + 1) * (c[1] + 1) * (c[2] + 1)
                    })
                    .sum();
                assert_eq!(shaded.stats.gradient_evaluations, want as u64);
            }
        }
    }
}

#[test]
fn neutral_shading_gives_the_unshaded_image_exactly() {
    // ka = 1, kd = ks = 0: factor 1 and no highlight everywhere, so the shaded path must
    // reproduce the plain one bit for bit (same pieces, same numbers).
    let vol = smooth_field([13, 11, 9], 5);
    let t = ramp_tf();
    let neutral = Shading {
        ambient: 1.0,
        diffuse: 0.0,
        specular: 0.0,
        ..Shading::default()
    };
    let v = view([40, 40], [-20.0, 135.0, 70.0], &vol);
    for engine in [Engine::Sweep, Engine::Traverse] {
        for kind in KINDS {
            for schedule in [Schedule::Tiles, Schedule::Leaves] {
                let o = |shading| RenderOptions {
                    engine,
                    ..opts(kind, schedule, shading)
                };
                let plain = render(&vol, &v, &t, &o(None)).unwrap();
                let shaded = render(&vol, &v, &t, &o(Some(neutral))).unwrap();
                let lanes = engine == Engine::Traverse
                    && matches!(
                        kind,
                        IntegratorKind::Exact | IntegratorKind::Linear | IntegratorKind::Average
                    );
                if lanes {
                    // The traversal's unshaded end-value integrators run in f32 lanes, its shaded
                    // ones in f64: equal to rounding only.
                    let d = plain
                        .image
                        .pixels
                        .iter()
                        .zip(&shaded.image.pixels)
                        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs()))
                        .fold(0.0f32, f32::max);
                    assert!(d < 1e-5, "{engine:?} {kind} {schedule:?}: {d}");
                } else {
                    assert_eq!(
                        plain.image.pixels, shaded.image.pixels,
                        "{engine:?} {kind} {schedule:?}"
                    );
                }
            }
        }
    }
}

/// FNV-1a over the f32 bits of an image.
fn image_hash(img: &Image) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in &img.pixels {
        for c in p {
            for b in c.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

#[test]
fn unshaded_images_are_bit_identical_to_before_shading() {
    // Hashes of the same renders made before the shading code paths were touched last (the
    // right-handed camera and the lattice boundary rule, release and debug builds alike): a
    // scene without [shading] renders exactly as it did.
    let want: [u64; 16] = [
        0x36ec7f671e279c3d,
        0x79c9c460cfb5af37,
        0x3c6f27acb38d12a8,
        0xff3802b1079be316,
        0xb984ad11e2fa437d,
        0x12c07a5b17e0798c,
        0x65aaf26d39a87169,
        0x790e6fd1065a3822,
        0x989256a0dff5b01f,
        0x306d30a68e759fd1,
        0x54e95427a1fc4e41,
        0xc9cccb26ba0f6d9c,
        0x599d1665f56b175c,
        0xc935cba02326abfc,
        0xb22177be51948b6f,
        0x93d66cd4a711ddee,
    ];
    let vol = smooth_field([13, 11, 9], 5);
    let t = ramp_tf();
    let mut got = Vec::new();
    for rotate in [[30.0, 60.0, 10.0], [-20.0, 135.0, 70.0]] {
        let cam = Camera {
            size: [48, 40],
            rotate,
            zoom: 1.1,
        };
        let v = View::new(&cam, vol.info().dims, vol.info().axes);
        for kind in [
            IntegratorKind::Average,
            IntegratorKind::Linear,
            IntegratorKind::Exact,
            IntegratorKind::Trilinear { subdivide: 3 },
        ] {
            for schedule in [Schedule::Tiles, Schedule::Leaves] {
                // The hashes are the vertex sweep's images.
                let o = RenderOptions {
                    engine: Engine::Sweep,
                    ..opts(kind, schedule, None)
                };
                let img = render(&vol, &v, &t, &o).unwrap().image;
                got.push(image_hash(&img));
            }
        }
    }
    assert_eq!(got, want);
}

#[test]
fn progress_counts_every_tile_and_leaf() {
    let vol = smooth_field([13, 11, 9], 5);
    let t = ramp_tf();
    let v = view([40, 40], [30.0, 60.0, 10.0], &vol);
    for schedule in [Schedule::Tiles, Schedule::Leaves] {
        let counter = Arc::new(AtomicU64::new(0));
        let o = RenderOptions {
            progress: Some(counter.clone()),
            ..opts(IntegratorKind::Exact, schedule, None)
        };
        let total = work_units(&vol, &v, &t, &o);
        render(&vol, &v, &t, &o).unwrap();
        assert!(total > 1);
        assert_eq!(counter.load(Ordering::Relaxed), total, "{schedule:?}");
    }
    // 40 pixels in tiles of 13: 4 x 4 tiles.
    assert_eq!(
        work_units(
            &vol,
            &v,
            &t,
            &opts(IntegratorKind::Exact, Schedule::Tiles, None)
        ),
        16
    );
}
