//! One function per subcommand; each returns the one error its caller prints.

mod generate;
mod info;
mod preprocess;
mod render;
mod render_look;
#[cfg(feature = "mpi")]
mod render_mpi;
mod render_orbit;
mod verify;

pub use generate::generate;
pub use info::info;
pub use preprocess::preprocess;
pub use render::render;
pub use verify::verify;
