//! What gradient shading costs (criterion): Marschner–Lobb 128^3 u8 in memory, 400x400, rotation
//! (30, 45, 0), the headline scene's transfer function (common/peers-tf.txt, the one the VTK
//! comparison uses), `exact`, tiles, all cores, rendered without and with the default `[shading]`
//! table. Prints both times, the ratio and the gradients evaluated (0 without shading).
//!
//! Run: `cargo bench --bench shading` (about a minute after the build; measured 0.72 s
//! without and 0.93 s with shading on 2 cores, ratio 1.29).

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
#[path = "common/peers.rs"]
mod peers;
use peers::peers_scene;
use przsweep_octree::bricks::InCoreVolume;
use przsweep_sweep::camera::View;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::{render, RenderOptions};
use przsweep_sweep::scene::Shading;
use przsweep_sweep::transfer::TransferFunction;
use std::time::{Duration, Instant};

/// The best of `runs` wall times of one render with `opts`, and its gradient count.
fn best_of(
    runs: usize,
    vol: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    opts: &RenderOptions,
) -> (f64, u64) {
    let mut best = f64::INFINITY;
    let mut gradients = 0;
    for _ in 0..runs {
        let t = Instant::now();
        let out = render(vol, view, tf, opts).expect("render");
        best = best.min(t.elapsed().as_secs_f64());
        gradients = out.stats.gradient_evaluations;
    }
    (best, gradients)
}

fn bench_shading(c: &mut Criterion) {
    let (vol, view, tf) = peers_scene(128, 400);
    let plain = RenderOptions {
        integrator: IntegratorKind::Exact,
        ..RenderOptions::default()
    };
    let shaded = RenderOptions {
        shading: Some(Shading::default()),
        ..plain.clone()
    };
    let (t_plain, g_plain) = best_of(5, &vol, &view, &tf, &plain);
    let (t_shaded, g_shaded) = best_of(5, &vol, &view, &tf, &shaded);
    println!(
        "ml128 400x400 exact, best of 5: no shading {t_plain:.3} s ({g_plain} gradients), \
         shading {t_shaded:.3} s ({g_shaded} gradients), ratio {:.2}",
        t_shaded / t_plain
    );
    let mut group = c.benchmark_group("shading_ml128_400px_exact");
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.measurement_time(Duration::from_secs(10));
    group.warm_up_time(Duration::from_secs(1));
    group.bench_function("no_shading", |b| {
        b.iter(|| render(&vol, &view, &tf, &plain).expect("render"))
    });
    group.bench_function("shading", |b| {
        b.iter(|| render(&vol, &view, &tf, &shaded).expect("render"))
    });
    group.finish();
}

criterion_group!(benches, bench_shading);
criterion_main!(benches);
