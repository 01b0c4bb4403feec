//! The accuracy ladder: what each integrator of the ladder (docs/model.md) costs in time and how far its
//! image is from the reference model of section 3.
//!
//! For each volume (Marschner–Lobb, the fuel injection simulation, the CT head) and three
//! rotations, every integrator (`average`, `linear`, `exact`, `trilinear` with 2..32 pieces) is
//! timed (median of a few renders) and its premultiplied RGBA image compared with a reference,
//! `trilinear` with [`REFERENCE_SUBDIVIDE`] pieces. The reference itself is cross-checked against
//! the independent fine-step ray marcher `reference::render_reference` at two step lengths.
//! Output: a markdown table on stdout and in `accuracy.md`, `accuracy.json`, and a log-log plot of
//! error against time (`accuracy.svg`, `accuracy.png`) in `target/accuracy/` (or
//! `$PRZSWEEP_ACCURACY_OUT`). Environment: `PRZSWEEP_ACCURACY_SIZE` (image side, default 128),
//! `PRZSWEEP_ACCURACY_QUICK=1` (small images, one run, a seconds-long smoke run).
//!
//! Run: `cargo bench --bench accuracy`.

#[path = "accuracy/ladder.rs"]
mod ladder;
#[path = "accuracy/plot.rs"]
mod plot;
#[path = "accuracy/report.rs"]
mod report;

use ladder::{Config, Measurement, VolumeCase};
use std::path::PathBuf;
use std::time::Instant;

/// Pieces per segment of the `trilinear` reference image.
pub const REFERENCE_SUBDIVIDE: u32 = 64;

/// The rotations (degrees about x, y, z) every volume is rendered at.
pub const ROTATIONS: [[f64; 3]; 3] = [[0.0, 0.0, 0.0], [30.0, 45.0, 0.0], [60.0, 20.0, 75.0]];

fn env_flag(name: &str) -> bool {
    std::env::var(name).is_ok_and(|v| !v.is_empty() && v != "0")
}

fn config() -> Config {
    let quick = env_flag("PRZSWEEP_ACCURACY_QUICK");
    let size = match std::env::var("PRZSWEEP_ACCURACY_SIZE") {
        Ok(s) => s
            .trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| (8..=4096).contains(&n))
            .unwrap_or_else(|| {
                panic!("PRZSWEEP_ACCURACY_SIZE={s:?}: expected an image side in 8..=4096")
            }),
        Err(_) => {
            if quick {
                48
            } else {
                128
            }
        }
    };
    let out_dir = std::env::var_os("PRZSWEEP_ACCURACY_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/accuracy"));
    Config {
        size,
        quick,
        runs: if quick { 1 } else { 5 },
        out_dir,
    }
}

fn main() {
    // `cargo bench` passes `--bench`; a filter or `--list` from a harness-wide run is ignored.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let started = Instant::now();
    let cfg = config();
    eprintln!(
        "accuracy ladder: {}x{} images, {} run(s) per timing, output in {}",
        cfg.size,
        cfg.size,
        cfg.runs,
        cfg.out_dir.display()
    );
    let cases: Vec<VolumeCase> = ladder::volume_cases(&cfg).unwrap_or_else(|e| panic!("{e}"));
    let mut rows: Vec<Measurement> = Vec::new();
    let mut cross = Vec::new();
    for case in &cases {
        for (n, rotate) in ROTATIONS.iter().enumerate() {
            let (mut r, check) = ladder::measure(&cfg, case, *rotate, n == 1)
                .unwrap_or_else(|e| panic!("{}: {e}", case.name));
            rows.append(&mut r);
            cross.extend(check);
        }
    }
    let mut table = report::markdown(&cfg, &cases, &rows, &cross);
    table.push_str(&format!(
        "\nMeasured in {:.0} s of wall time (all renders and ray marches).\n",
        started.elapsed().as_secs_f64()
    ));
    println!("{table}");
    std::fs::create_dir_all(&cfg.out_dir)
        .unwrap_or_else(|e| panic!("{}: cannot create: {e}", cfg.out_dir.display()));
    let write = |name: &str, text: &str| {
        let path = cfg.out_dir.join(name);
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    };
    write("accuracy.md", &table);
    write(
        "accuracy.json",
        &report::json(&cfg, &cases, &rows, &cross, started.elapsed().as_secs_f64()),
    );
    let labels = plot::plot(
        &rows,
        &cfg.out_dir.join("accuracy.svg"),
        &cfg.out_dir.join("accuracy.png"),
    )
    .unwrap_or_else(|e| panic!("plot: {e}"));
    eprintln!(
        "wrote {}/accuracy.{{md,json,svg,png}} ({}) in {:.1} s",
        cfg.out_dir.display(),
        labels,
        started.elapsed().as_secs_f64()
    );
    let violations = report::ladder_violations(&rows, &cross);
    if !violations.is_empty() {
        panic!(
            "the accuracy ladder is violated:\n  {}",
            violations.join("\n  ")
        );
    }
}
