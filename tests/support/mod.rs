//! What the cross-crate tests share, one home each: running the `przsweep` binary with a
//! deadline and checking its one-error-line contract ([`cli`]), writing small input files
//! ([`files`]), reading and comparing images ([`images`]), and the in-process volumes,
//! cameras, transfer functions and random numbers of the renderer tests ([`scenes`]).
//! Each test file includes it with `mod support;` and uses the part it needs.
#![allow(dead_code, unused_imports)]

pub mod cli;
pub mod files;
pub mod images;
pub mod scenes;

pub use cli::*;
pub use files::*;
pub use images::*;
pub use scenes::*;
