//! Speed of both render engines on the headline scene, the one the VTK comparison renders
//! (criterion): Marschner–Lobb 256^3 u8 in memory, 800x800, rotation (30, 45, 0), its transfer
//! function (common/peers-tf.txt), all cores: engine x schedule x integrator. One group per engine
//! (`sweep_*`: the vertex sweep, throughput in faces projected per second; `traverse_*`: the
//! per-leaf traversal, the default, throughput in crossings per second), one benchmark per schedule
//! and integrator (`tiles/exact`, ...); segments per second are printed once per case from
//! `RenderStats`.
//!
//! `PRZSWEEP_BENCH_SIZE=128` switches to 128^3 at 400x400 for quick iteration;
//! `PRZSWEEP_BENCH_INTEGRATORS=exact,linear` picks integrators (default: all four, with
//! `trilinear` at its default 4 pieces).
//! Run: `cargo bench --bench sweep` (about ten minutes at 256, most of it the vertex sweep).

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
#[path = "common/peers.rs"]
mod peers;
use peers::peers_scene;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::render::{render, Engine, RenderOptions, Schedule};
use std::time::Duration;

/// The integrators to measure: `PRZSWEEP_BENCH_INTEGRATORS` (comma-separated names) or all.
fn integrators() -> Vec<IntegratorKind> {
    let names = std::env::var("PRZSWEEP_BENCH_INTEGRATORS")
        .unwrap_or_else(|_| IntegratorKind::NAMES.join(","));
    names
        .split(',')
        .map(|n| n.trim().parse().expect("an integrator name"))
        .collect()
}

/// Volume edge and image edge: 256 and 800, or 128 and 400 with `PRZSWEEP_BENCH_SIZE=128`.
fn sizes() -> (usize, u32) {
    match std::env::var("PRZSWEEP_BENCH_SIZE").ok().as_deref() {
        Some("128") => (128, 400),
        _ => (256, 800),
    }
}

fn bench_sweep(c: &mut Criterion) {
    let (n, side) = sizes();
    let (vol, view, tf) = peers_scene(n, side);
    for engine in [Engine::Sweep, Engine::Traverse] {
        let mut group = c.benchmark_group(format!("{}_ml{n}_{side}px", engine.name()));
        group.sample_size(10);
        group.sampling_mode(SamplingMode::Flat);
        group.measurement_time(Duration::from_secs(if n >= 256 { 20 } else { 5 }));
        group.warm_up_time(Duration::from_secs(1));
        for schedule in [Schedule::Tiles, Schedule::Leaves] {
            for integrator in integrators() {
                let opts = RenderOptions {
                    integrator,
                    engine,
                    schedule,
                    threads: 0,
                    ..RenderOptions::default()
                };
                // One render outside the timing for the counts (they do not depend on the run).
                let probe = render(&vol, &view, &tf, &opts).expect("render");
                let st = &probe.stats;
                let work = match engine {
                    Engine::Sweep => st.faces_projected,
                    Engine::Traverse => st.crossings,
                };
                println!(
                    "{} {} {}: {:.3} s, {} {} ({:.1} M/s), {} segments ({:.1} M/s), tile {}",
                    engine.name(),
                    schedule.name(),
                    integrator.name(),
                    st.seconds,
                    work,
                    if engine == Engine::Sweep {
                        "faces"
                    } else {
                        "crossings"
                    },
                    work as f64 / st.seconds / 1e6,
                    st.segments,
                    st.segments as f64 / st.seconds / 1e6,
                    opts.tile_size
                );
                group.throughput(Throughput::Elements(work));
                let id = format!("{}/{}", schedule.name(), integrator.name());
                group.bench_function(id, |b| {
                    b.iter(|| render(&vol, &view, &tf, &opts).expect("render"))
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, bench_sweep);
criterion_main!(benches);
