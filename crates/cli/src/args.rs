//! The command line (the subcommands and flags the README lists), as clap types.

use crate::choice::{choice, Choice};
use clap::{Args, Parser, Subcommand, ValueEnum};
use przsweep_cluster::{Assignment, Compositing};
use przsweep_octree::{DType, Endian};
use przsweep_sweep::camera::NamedView;
use przsweep_sweep::colormaps::{colormap, COLORMAP_NAMES};
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::modes::RenderMode;
use przsweep_sweep::presets::PRESET_NAMES;
use przsweep_sweep::render::Schedule;
use przsweep_sweep::traverse::Engine;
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
    /// Sample type of a raw file.
    #[arg(long, value_parser = dtype_choice())]
    pub dtype: Option<DType>,
    /// Byte order of a raw file.
    #[arg(long, default_value = "little", value_parser = endian_choice())]
    pub endian: Endian,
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
    /// Sample type.
    #[arg(long, default_value = "u8", value_parser = dtype_choice())]
    pub dtype: DType,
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
    /// A scene file (TOML; the keys are described in docs/model.md).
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
    /// A named view of RAS data (3D Slicer's); --rotate then turns it about the image's axes.
    #[arg(long, value_name = "NAME", value_parser = view_choice())]
    pub view: Option<NamedView>,
    /// Zoom and focus so that the visible part of the volume (where the transfer function's
    /// extinction is non-zero, found from the leaves' value ranges) fills the image.
    #[arg(long)]
    pub fit: bool,
    /// Render N frames turning about the image's vertical axis, written as IMAGE with the
    /// frame number before the extension (out.png: out_0000.png, out_0001.png, ...).
    #[arg(long, value_name = "N")]
    pub orbit: Option<u64>,
    /// Segment integrator.
    #[arg(long, value_parser = choice(&IntegratorKind::NAMES, |s| s.parse::<IntegratorKind>().ok()))]
    pub integrator: Option<IntegratorKind>,
    /// Transfer function inline, `V:R,G,B,TAU;V:R,G,B,TAU;...` (overrides the scene's).
    #[arg(long)]
    pub tf: Option<String>,
    /// Pieces per segment for `trilinear`.
    #[arg(long)]
    pub subdivide: Option<u32>,
    /// For `slices`: keep every Nth plane of the axis the view looks most along (default 1).
    #[arg(long, value_name = "N")]
    pub slice_step: Option<u32>,
    /// Work split: tiles (image space) or leaves (object space). Default: leaves where the
    /// traversal's SIMD lanes render them in place (unshaded, unclipped `composite` renders
    /// with `slices`, `average`, `linear` or `exact`: each leaf read once), else tiles.
    #[arg(long, value_parser = schedule_choice())]
    pub schedule: Option<Schedule>,
    /// Per-leaf engine: traverse (per-pixel exact traversal, the default) or sweep (the
    /// vertex sweep with per-pixel lists); overrides the scene's `[render] engine`.
    #[arg(long, value_parser = choice(&Engine::NAMES, |s| s.parse::<Engine>().ok()))]
    pub engine: Option<Engine>,
    /// Render mode: composite (emission-absorption, the default), mip, minip or mean (the
    /// colour of the largest, smallest or mean value on each ray); overrides the scene's
    /// `[render] mode`.
    #[arg(long, value_parser = choice(&RenderMode::NAMES, |s| s.parse::<RenderMode>().ok()))]
    pub mode: Option<RenderMode>,
    /// Worker threads per process (default: all cores, shared among the ranks on a node).
    #[arg(long)]
    pub threads: Option<usize>,
    /// How work items reach the ranks under MPI: static (round-robin, fixed in advance) or
    /// dynamic (each worker asks rank 0 for its next item; the default).
    #[arg(long, value_parser = assignment_choice())]
    pub assignment: Option<Assignment>,
    /// How results reach rank 0 under MPI: gather (rank 0 composites everything; the default,
    /// measured 2-4% faster than direct-send at 2 ranks on 128^3 at 512x512 with the other
    /// defaults) or direct-send (each rank composites a band of rows, IceT style).
    #[arg(long, value_parser = compositing_choice())]
    pub compositing: Option<Compositing>,
    /// Tile edge in pixels for --schedule tiles (default 160 in one process; 128 under MPI,
    /// where each tile is one work item, split into 64-pixel sub-tiles for the threads).
    #[arg(long)]
    pub tile_size: Option<u32>,
    /// Leaves per work item for --schedule leaves under MPI, consecutive in visibility order
    /// (default: guided, one lane of leaves per rank cut into items of at most leaves/(16 x
    /// ranks), shrinking to 4 at each lane's end, so that the ranks finish together).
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
    /// A transfer-function preset: 3D Slicer's (in HU / MR intensity; any letter case) or ramp
    /// (over the volume's value range).
    #[arg(long, value_name = "NAME", value_parser = preset_choice())]
    pub tf_preset: Option<String>,
    /// Added to the preset's control-point values (3D Slicer's Shift): `--tf-shift 1024` fits a
    /// Hounsfield-unit preset to CT data stored as HU + 1024.
    #[arg(long, value_name = "V", allow_hyphen_values = true)]
    pub tf_shift: Option<f64>,
    /// A colour map over the volume's value range with an opacity ramp.
    #[arg(long, value_name = "NAME", value_parser = colormap_choice())]
    pub colormap: Option<String>,
    /// A transfer function file: ParaView colour map .json or 3D Slicer .vp.
    #[arg(long, value_name = "FILE")]
    pub tf_file: Option<PathBuf>,
    /// What the last number of each --tf point is: extinction per world unit (the default) or
    /// opacity in [0, 1] per --unit-distance (ParaView's way).
    #[arg(long, value_enum)]
    pub tf_alpha: Option<TfAlpha>,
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

/// What the last number of each `--tf` point is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TfAlpha {
    /// Opacity in [0, 1] per --unit-distance.
    Opacity,
    /// Extinction per world unit.
    Extinction,
}

/// `--dtype`: the sample type names (and the aliases, such as `uint8`, that [`DType::parse`] takes).
fn dtype_choice() -> Choice<DType> {
    let names: Vec<&'static str> = DType::NAMES.split(", ").collect();
    choice(&names, DType::parse)
}

/// `--endian`: `little` or `big` (or `le`, `be`).
fn endian_choice() -> Choice<Endian> {
    choice(&["little", "big"], Endian::parse)
}

/// `--view`: the named views, in any letter case.
fn view_choice() -> Choice<NamedView> {
    let names: Vec<&'static str> = NamedView::ALL.iter().map(|v| v.name()).collect();
    choice(&names, |s| s.parse().ok())
}

/// `--schedule`: `tiles` or `leaves`.
fn schedule_choice() -> Choice<Schedule> {
    let names = [Schedule::Tiles.name(), Schedule::Leaves.name()];
    choice(&names, |s| s.parse().ok())
}

/// `--assignment`: `static` or `dynamic`.
fn assignment_choice() -> Choice<Assignment> {
    choice(&["static", "dynamic"], |s| match s {
        "static" => Some(Assignment::Static),
        "dynamic" => Some(Assignment::Dynamic),
        _ => None,
    })
}

/// `--compositing`: `gather` or `direct-send`.
fn compositing_choice() -> Choice<Compositing> {
    choice(&["gather", "direct-send"], |s| match s {
        "gather" => Some(Compositing::Gather),
        "direct-send" => Some(Compositing::DirectSend),
        _ => None,
    })
}

/// `--tf-preset`: the preset names, in any letter case.
fn preset_choice() -> Choice<String> {
    choice(PRESET_NAMES, |s| {
        PRESET_NAMES
            .iter()
            .any(|n| n.eq_ignore_ascii_case(s))
            .then(|| s.to_string())
    })
}

/// `--colormap`: the colour map names (and the spellings [`colormap`] also takes).
fn colormap_choice() -> Choice<String> {
    choice(COLORMAP_NAMES, |s| colormap(s).ok().map(|_| s.to_string()))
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

    #[test]
    fn every_listed_choice_parses() {
        assert!(dtype_choice().takes_every_name());
        assert!(endian_choice().takes_every_name());
        assert!(view_choice().takes_every_name());
        assert!(schedule_choice().takes_every_name());
        assert!(assignment_choice().takes_every_name());
        assert!(compositing_choice().takes_every_name());
        assert!(preset_choice().takes_every_name());
        assert!(colormap_choice().takes_every_name());
        assert!(
            choice(&IntegratorKind::NAMES, |s| s.parse::<IntegratorKind>().ok()).takes_every_name()
        );
        assert!(choice(&Engine::NAMES, |s| s.parse::<Engine>().ok()).takes_every_name());
        assert!(choice(&RenderMode::NAMES, |s| s.parse::<RenderMode>().ok()).takes_every_name());
    }

    #[test]
    fn a_bad_choice_names_the_flag_and_the_choices() {
        let e = Cli::try_parse_from([
            "przsweep",
            "render",
            "v.przs",
            "-o",
            "i.png",
            "--integrator",
            "cubic",
        ])
        .unwrap_err()
        .to_string();
        assert!(e.contains("cubic") && e.contains("--integrator"), "{e}");
        assert!(e.contains("average, linear, exact, trilinear"), "{e}");
        let ok = Cli::try_parse_from([
            "przsweep",
            "preprocess",
            "v.raw",
            "-o",
            "s",
            "--dtype",
            "UINT16",
        ]);
        assert!(ok.is_ok(), "an alias DType::parse takes");
    }
}
