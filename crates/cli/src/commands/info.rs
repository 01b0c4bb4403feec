//! `przsweep info`: describe a store.

use crate::args::InfoArgs;
use przsweep_octree::store::{OpenOptions, Store};
use przsweep_octree::{Error, Result};

/// Prints the store's summary as text or JSON.
pub fn info(a: &InfoArgs) -> Result<()> {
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
