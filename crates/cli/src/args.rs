//! The command line of SPEC.md section 7, as clap types.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// przsweep: a sweep-plane (RZSweep) volume renderer for regular grids too large for memory.
#[derive(Debug, Parser)]
#[command(name = "przsweep", version, about, long_about = None)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Split a volume (raw, NRRD, NIfTI) into an octree store of leaf bricks.
    Preprocess(PreprocessArgs),
    /// Describe a store or an input: dims, dtype, axes, value range (and an input's histogram).
    Info(InfoArgs),
    /// Make a synthetic volume (Marschner-Lobb, a spherical shell, smooth noise) as raw or store.
    Generate(GenerateArgs),
    /// Render a store or an input volume to an image (.png or .exr).
    Render(Box<RenderArgs>),
    /// Check every leaf of a store against its checksum and the tables (exit 0 only if all hold).
    Verify(VerifyArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) to stdout.
    Completions(CompletionsArgs),
    /// Print the manual page (roff, for `man -l -`) to stdout.
    Man,
}

/// `przsweep completions`.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    pub shell: clap_complete::Shell,
}

/// `przsweep verify`.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// The store.
    pub store: PathBuf,
    /// No progress bar even on a terminal.
    #[arg(long)]
    pub quiet: bool,
}

/// How to read an input volume whose file does not say everything.
#[derive(Debug, Args, Clone, Default)]
pub struct InputArgs {
    /// Dims X,Y,Z (required for a raw file).
    #[arg(long, value_parser = parse_dims)]
    pub dims: Option<[usize; 3]>,
    /// Sample type of a raw file: u8, i8, u16, i16, u32, i32, f32, f64.
    #[arg(long)]
    pub dtype: Option<String>,
    /// Byte order of a raw file: little or big.
    #[arg(long, default_value = "little")]
    pub endian: String,
    /// Spacing SX,SY,SZ (overrides a header's).
    #[arg(long, value_parser = parse_f64x3)]
    pub spacing: Option<[f64; 3]>,
    /// The point-data array of a .vti file that has several.
    #[arg(long)]
    pub array: Option<String>,
    /// The DICOM series (SeriesInstanceUID) of a directory that holds several.
    #[arg(long)]
    pub series: Option<String>,
    /// Keep the stored values: do not apply a header's value scaling (NIfTI scl_slope and
    /// scl_inter, DICOM RescaleSlope and RescaleIntercept).
    #[arg(long)]
    pub stored_values: bool,
}

/// `przsweep preprocess`.
#[derive(Debug, Args)]
pub struct PreprocessArgs {
    /// The input volume: .raw (with --dims and --dtype), .nrrd/.nhdr, .nii/.nii.gz.
    pub input: PathBuf,
    /// The store to write.
    #[arg(long, short)]
    pub output: PathBuf,
    /// How to read the input.
    #[command(flatten)]
    pub input_args: InputArgs,
    /// Cells per leaf along each axis.
    #[arg(long)]
    pub leaf_size: Option<usize>,
    /// No progress bar even on a terminal.
    #[arg(long)]
    pub quiet: bool,
}

/// `przsweep info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// A store, or any input volume (then read once for its value range and histogram).
    pub store: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// How to read an input volume.
    #[command(flatten)]
    pub input_args: InputArgs,
}

/// The synthetic volumes `generate` can make.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SyntheticKind {
    /// Marschner-Lobb (f_M = 6, alpha = 0.25).
    Ml,
    /// A thin spherical shell in empty space.
    Shell,
    /// Smooth value noise.
    Noise,
}

/// `przsweep generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Which volume.
    #[arg(value_enum)]
    pub kind: SyntheticKind,
    /// Dims X,Y,Z.
    #[arg(long, value_parser = parse_dims, default_value = "64,64,64")]
    pub dims: [usize; 3],
    /// Sample type: u8, i8, u16, i16, u32, i32, f32, f64.
    #[arg(long, default_value = "u8")]
    pub dtype: String,
    /// Output: a `.raw` file, or else a store.
    #[arg(long, short)]
    pub output: PathBuf,
    /// Cells per leaf when writing a store.
    #[arg(long)]
    pub leaf_size: Option<usize>,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No progress bar even on a terminal.
    #[arg(long)]
    pub quiet: bool,
}

/// `przsweep render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// A store made by `preprocess`, or any input volume.
    pub volume: PathBuf,
    /// The image to write: .png or .exr.
    #[arg(long, short)]
    pub output: PathBuf,
    /// A scene file (TOML, SPEC.md section 6).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Image size WxH.
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Rotation AX,AY,AZ in degrees.
    #[arg(long, value_parser = parse_f64x3, allow_hyphen_values = true)]
    pub rotate: Option<[f64; 3]>,
    /// Zoom factor.
    #[arg(long)]
    pub zoom: Option<f64>,
    /// A named view of RAS data: anterior, posterior, left, right, superior, inferior (3D
    /// Slicer's); --rotate then turns it about the image's axes.
    #[arg(long, value_name = "NAME")]
    pub view: Option<String>,
    /// Zoom and focus so that the visible part of the volume (where the transfer function's
    /// extinction is non-zero, found from the leaves' value ranges) fills the image.
    #[arg(long)]
    pub fit: bool,
    /// Render N frames turning about the image's vertical axis, written as IMAGE with the
    /// frame number before the extension (out.png: out_0000.png, out_0001.png, ...).
    #[arg(long, value_name = "N")]
    pub orbit: Option<u64>,
    /// Segment integrator: average, linear, exact, trilinear.
    #[arg(long)]
    pub integrator: Option<String>,
    /// Transfer function inline, `V:R,G,B,TAU;V:R,G,B,TAU;...` (overrides the scene's).
    #[arg(long)]
    pub tf: Option<String>,
    /// Pieces per segment for `trilinear`.
    #[arg(long)]
    pub subdivide: Option<u32>,
    /// For `slices`: keep every Nth plane of the axis the view looks most along (default 1).
    #[arg(long, value_name = "N")]
    pub slice_step: Option<u32>,
    /// Work split: tiles (image space) or leaves (object space).
    #[arg(long)]
    pub schedule: Option<String>,
    /// Per-leaf engine: traverse (per-pixel exact traversal, the default) or sweep (the
    /// vertex sweep with per-pixel lists); overrides the scene's `[render] engine`.
    #[arg(long)]
    pub engine: Option<String>,
    /// Render mode: composite (emission-absorption, the default), mip, minip or mean (the
    /// colour of the largest, smallest or mean value on each ray); overrides the scene's
    /// `[render] mode`.
    #[arg(long)]
    pub mode: Option<String>,
    /// Worker threads per process (default: all cores, shared among the ranks on a node).
    #[arg(long)]
    pub threads: Option<usize>,
    /// How work items reach the ranks under MPI: static (round-robin, fixed in advance) or
    /// dynamic (each worker asks rank 0 for its next item; the default).
    #[arg(long)]
    pub assignment: Option<String>,
    /// How results reach rank 0 under MPI: gather (rank 0 composites everything; the default,
    /// measured 2-10% faster than direct-send at 2 ranks on 128^3 at 512x512) or direct-send
    /// (each rank composites a band of rows, IceT style).
    #[arg(long)]
    pub compositing: Option<String>,
    /// Tile edge in pixels for --schedule tiles (default 160 in one process; 128 under MPI,
    /// where each tile is one work item, split into 64-pixel sub-tiles for the threads).
    #[arg(long)]
    pub tile_size: Option<u32>,
    /// Leaves per work item for --schedule leaves under MPI (default 4), consecutive in
    /// visibility order.
    #[arg(long)]
    pub group_size: Option<usize>,
    /// Write render statistics as JSON.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// Cells per leaf when rendering an input volume in core.
    #[arg(long)]
    pub leaf_size: Option<usize>,
    /// Skip leaf checksum verification.
    #[arg(long)]
    pub no_verify: bool,
    /// No progress bar even on a terminal.
    #[arg(long)]
    pub quiet: bool,
    /// How to read an input volume.
    #[command(flatten)]
    pub input_args: InputArgs,
    /// Transfer-function choices and image outputs (presets, colour maps, files, PNG kinds).
    #[command(flatten)]
    pub look: LookArgs,
}

/// Transfer-function choices and image outputs of `render`.
#[derive(Debug, Args, Clone, Default)]
pub struct LookArgs {
    /// A transfer-function preset: CT-AAA, CT-Bone, CT-Lung, CT-Muscle, CT-Soft-Tissue,
    /// MR-Angio, MR-Default, MR-T2-Brain (3D Slicer's, in HU / MR intensity) or ramp (over the
    /// volume's value range).
    #[arg(long, value_name = "NAME")]
    pub tf_preset: Option<String>,
    /// Added to the preset's control-point values (3D Slicer's Shift): `--tf-shift 1024` fits a
    /// Hounsfield-unit preset to CT data stored as HU + 1024.
    #[arg(long, value_name = "V", allow_hyphen_values = true)]
    pub tf_shift: Option<f64>,
    /// A colour map over the volume's value range with an opacity ramp: grayscale, viridis,
    /// magma, inferno, plasma, cool-to-warm.
    #[arg(long, value_name = "NAME")]
    pub colormap: Option<String>,
    /// A transfer function file: ParaView colour map .json or 3D Slicer .vp.
    #[arg(long, value_name = "FILE")]
    pub tf_file: Option<PathBuf>,
    /// What the last number of each --tf point is: extinction per world unit (the default) or
    /// opacity in [0, 1] per --unit-distance (ParaView's way).
    #[arg(long, value_name = "opacity|extinction")]
    pub tf_alpha: Option<String>,
    /// Scalar opacity unit distance in world units for opacities (--tf-alpha opacity,
    /// presets, colour maps, files; default 1).
    #[arg(long, value_name = "U")]
    pub unit_distance: Option<f64>,
    /// PNG with an alpha channel (straight alpha) instead of compositing over the background.
    #[arg(long)]
    pub transparent: bool,
    /// 16 bits per channel PNG.
    #[arg(long)]
    pub png16: bool,
    /// Draw a colour legend bar with the transfer function's colours and value labels.
    #[arg(long)]
    pub legend: bool,
}

/// Parses `X,Y,Z` into three sizes.
fn parse_dims(s: &str) -> Result<[usize; 3], String> {
    let v: Vec<&str> = s.split([',', 'x']).collect();
    if v.len() != 3 {
        return Err(format!("expected X,Y,Z, got {s:?}"));
    }
    let mut out = [0usize; 3];
    for (o, t) in out.iter_mut().zip(v) {
        *o = t.trim().parse().map_err(|_| format!("not a size: {t:?}"))?;
    }
    Ok(out)
}

/// Parses `A,B,C` into three finite floats.
fn parse_f64x3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<&str> = s.split(',').collect();
    if v.len() != 3 {
        return Err(format!("expected three comma-separated numbers, got {s:?}"));
    }
    let mut out = [0f64; 3];
    for (o, t) in out.iter_mut().zip(v) {
        *o = t
            .trim()
            .parse()
            .map_err(|_| format!("not a number: {t:?}"))?;
        if !o.is_finite() {
            return Err(format!("not a finite number: {t:?}"));
        }
    }
    Ok(out)
}

/// Parses `WxH`.
fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let (w, h) = s
        .split_once(['x', 'X', ','])
        .ok_or_else(|| format!("expected WxH, got {s:?}"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("not a width: {w:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("not a height: {h:?}"))?;
    Ok([w, h])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_lists() {
        assert_eq!(parse_dims("37,50,23"), Ok([37, 50, 23]));
        assert!(parse_dims("1,2").is_err());
        assert_eq!(parse_f64x3("30,-45.5,0"), Ok([30.0, -45.5, 0.0]));
        assert!(parse_f64x3("nan,0,0").is_err());
        assert_eq!(parse_size("800x600"), Ok([800, 600]));
        assert!(parse_size("800").is_err());
    }
}
