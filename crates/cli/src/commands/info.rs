//! `przsweep info`: describe a store (from its header), or any input volume (read once:
//! value range, histogram, percentiles).

use crate::args::InfoArgs;
use crate::volume::{is_store, open_input};
use przsweep_octree::input::stats::ValueStats;
use przsweep_octree::store::{OpenOptions, Store};
use przsweep_octree::{Error, Result};

/// Percentiles `info` reports for an input.
const PERCENTILES: [f64; 7] = [1.0, 5.0, 25.0, 50.0, 75.0, 95.0, 99.0];

/// Bins of the text histogram.
const HISTOGRAM_BINS: usize = 16;

/// Prints the summary of a store or an input as text or JSON.
pub fn info(a: &InfoArgs) -> Result<()> {
    if is_store(&a.store)? {
        return store_info(a);
    }
    input_info(a)
}

/// An input: its header, then one streaming pass for the value statistics.
fn input_info(a: &InfoArgs) -> Result<()> {
    let mut source = open_input(&a.store, &a.input_args)?;
    let info = source.info().clone();
    let stats = ValueStats::of_source(source.as_mut())?;
    let percentiles: Vec<(f64, f64)> = PERCENTILES
        .iter()
        .map(|&p| (p, stats.percentile(p / 100.0)))
        .collect();
    let bins = stats.coarse(HISTOGRAM_BINS);
    if a.json {
        let json = serde_json::json!({
            "path": info.path.display().to_string(),
            "dims": info.dims,
            "dtype": info.dtype.name(),
            "axes": info.axes.rows(),
            "spacing": info.axes.spacing(),
            "origin": info.axes.origin,
            "orientation": info.axes.orientation_code(),
            "value_range": [stats.min, stats.max],
            "samples": stats.count,
            "percentiles": percentiles
                .iter()
                .map(|(p, v)| (format!("p{p}"), serde_json::json!(v)))
                .collect::<serde_json::Map<_, _>>(),
            "percentile_resolution": stats.resolution(),
            "histogram": bins
                .iter()
                .map(|(lo, n)| serde_json::json!({"from": lo, "count": n}))
                .collect::<Vec<_>>(),
        });
        let text =
            serde_json::to_string_pretty(&json).map_err(|e| Error::new(&a.store, e.to_string()))?;
        println!("{text}");
        return Ok(());
    }
    // `+ 0.0` prints a negated zero (from LPS to RAS) as 0.
    let z0 = |v: f64| v + 0.0;
    let [x, y, z] = info.dims;
    println!("input        {}", info.path.display());
    println!("dims         {x} x {y} x {z}");
    println!("dtype        {}", info.dtype);
    println!("orientation  {}", info.axes.orientation_code());
    let o = info.axes.origin.map(z0);
    println!("origin       {} {} {}", o[0], o[1], o[2]);
    for (r, row) in info.axes.rows().iter().enumerate() {
        let label = if r == 0 { "axes (A)" } else { "" };
        println!("{label:<12} [{} {} {}]", z0(row[0]), z0(row[1]), z0(row[2]));
    }
    println!("value range  {} .. {}", stats.min, stats.max);
    let list: Vec<String> = percentiles
        .iter()
        .map(|(p, v)| format!("p{p} {v}"))
        .collect();
    println!(
        "percentiles  {} (to within {})",
        list.join(", "),
        stats.resolution()
    );
    println!("histogram");
    let most = bins.iter().map(|b| b.1).max().unwrap_or(0).max(1);
    for (lo, n) in &bins {
        let bar = "#".repeat(((*n as f64 / most as f64) * 50.0).round() as usize);
        println!("  {lo:>14.6} {n:>12} {bar}");
    }
    Ok(())
}

/// A store: its header's summary.
fn store_info(a: &InfoArgs) -> Result<()> {
    let store = Store::open(
        &a.store,
        &OpenOptions {
            verify_checksums: false,
        },
    )?;
    let s = store.summary();
    if a.json {
        let text =
            serde_json::to_string_pretty(&s).map_err(|e| Error::new(&a.store, e.to_string()))?;
        println!("{text}");
        return Ok(());
    }
    let [x, y, z] = s.dims;
    println!("store        {}", s.path);
    println!("dims         {x} x {y} x {z}");
    println!("dtype        {}", s.dtype);
    println!(
        "spacing      {} {} {}",
        s.spacing[0], s.spacing[1], s.spacing[2]
    );
    println!("orientation  {}", s.orientation);
    println!(
        "origin       {} {} {}",
        s.origin[0], s.origin[1], s.origin[2]
    );
    for (r, row) in s.axes.iter().enumerate() {
        let label = if r == 0 { "axes (A)" } else { "" };
        println!("{label:<12} [{} {} {}]", row[0], row[1], row[2]);
    }
    println!("value range  {} .. {}", s.value_range[0], s.value_range[1]);
    println!("leaf size    {}", s.leaf_size);
    println!("depth        {}", s.depth);
    println!("leaves       {} ({} constant)", s.leaves, s.constant_leaves);
    println!("nodes        {}", s.nodes);
    println!("file size    {} bytes", s.file_bytes);
    Ok(())
}
