//! Input readers: headerless raw, NRRD, NIfTI-1 and NIfTI-2, MetaImage, VTK image data, TIFF stacks and
//! DICOM, each a stream of z-slices.
//!
//! Every reader streams: it holds at most one slice (plus decoder state) in memory, so
//! inputs far larger than RAM can be preprocessed. Samples come out as little-endian bytes
//! of the input's own dtype; f32 inputs are checked for NaN and infinity as they stream.

mod dicom;
mod dicom_header;
mod dicom_rle;
mod metaimage;
mod nifti;
mod nifti_header;
mod nrrd;
mod nrrd_header;
mod raw;
mod read_stream;
mod rescale;
pub mod stats;
mod stream;
mod tiff_stack;
mod vti;
mod vti_decode;

pub use dicom::open_dicom;
pub use metaimage::{open_metaimage, parse_metaimage_header, MetaImageHeader};
pub use nifti::open_nifti;
pub use nifti_header::{parse_nifti_header, NiftiVolumeHeader};
pub use nrrd::{open_nrrd, read_nrrd_header_bytes};
pub use nrrd_header::{parse_nrrd_header, NrrdDataFiles, NrrdHeader};
pub use raw::open_raw;
pub use tiff_stack::open_tiff;
pub use vti::{open_vti, read_vti_header, VtiHeader};

use crate::{Axes, DType, Endian, Error, Result};
use std::path::{Path, PathBuf};

/// What a reader knows about a volume before reading a sample.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumeInfo {
    /// The file the samples come from (for messages).
    pub path: PathBuf,
    /// Vertices per axis, x fastest.
    pub dims: [usize; 3],
    /// Sample type.
    pub dtype: DType,
    /// The axis matrix `A`: vertex `(i, j, k)` sits at world position `A (i, j, k)` (RAS).
    pub axes: Axes,
}

impl VolumeInfo {
    /// Checks that every axis has at least 2 samples (a cell) and that the sample count fits.
    pub fn check_dims(&self) -> Result<()> {
        let [x, y, z] = self.dims;
        if self.dims.iter().any(|&d| d < 2) {
            return Err(Error::new(
                &self.path,
                format!("dims {x}x{y}x{z}: every axis needs at least 2 samples"),
            ));
        }
        let n = x
            .checked_mul(y)
            .and_then(|v| v.checked_mul(z))
            .and_then(|v| v.checked_mul(self.dtype.size()));
        if n.is_none() || n.is_some_and(|n| n > i64::MAX as usize) {
            return Err(Error::new(
                &self.path,
                format!("dims {x}x{y}x{z}: sample count overflows"),
            ));
        }
        if let Err(e) = self.axes.check() {
            return Err(Error::new(
                &self.path,
                format!("axis matrix {:?} {e}", self.axes.rows()),
            ));
        }
        Ok(())
    }

    /// Bytes in one z-slice.
    pub fn slice_bytes(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dtype.size()
    }

    /// Checks a [`SliceSource::read_slice`] call for slice `z` into a buffer of `buf_len`
    /// bytes: the slice exists and the buffer holds exactly one slice.
    pub fn check_slice_request(&self, z: usize, buf_len: usize) -> Result<()> {
        if z >= self.dims[2] {
            return Err(Error::new(
                &self.path,
                format!("no slice {z}: the volume has {} slices", self.dims[2]),
            ));
        }
        if buf_len != self.slice_bytes() {
            return Err(Error::new(
                &self.path,
                format!(
                    "slice buffer is {buf_len} bytes, expected {}",
                    self.slice_bytes()
                ),
            ));
        }
        Ok(())
    }
}

/// A volume read slice by slice, front (z = 0) to back.
pub trait SliceSource: Send {
    /// Dims, dtype and spacing.
    fn info(&self) -> &VolumeInfo;

    /// Reads the next z-slice into `buf` (exactly [`VolumeInfo::slice_bytes`] bytes) as
    /// little-endian samples. Errors name the file and, for bad f32 data, the first bad sample.
    fn read_slice(&mut self, buf: &mut [u8]) -> Result<()>;

    /// Every file the samples are read from (the header file first), so that a command can
    /// refuse to write its output over one of them.
    fn files(&self) -> Vec<PathBuf> {
        vec![self.info().path.clone()]
    }
}

/// Refuses `path` unless it is a regular file (following symlinks), looking with `stat`
/// before anything opens it: a FIFO would block the open forever, a device never ends.
/// `what` names the file's role in the message ("input", "store", "scene").
pub fn check_regular_file(path: &Path, what: &str) -> Result<std::fs::Metadata> {
    let meta =
        std::fs::metadata(path).map_err(|e| Error::io(path, &format!("opening {what}"), e))?;
    if meta.is_dir() {
        return Err(Error::new(
            path,
            format!("{what} is a directory, not a file"),
        ));
    }
    if !meta.is_file() {
        return Err(Error::new(
            path,
            format!("{what} is not a regular file (a FIFO, device or socket)"),
        ));
    }
    Ok(meta)
}

/// Options for inputs whose file does not say everything (raw) or to override a header.
#[derive(Debug, Clone, Default)]
pub struct InputOptions {
    /// `--dims X,Y,Z` (required for raw).
    pub dims: Option<[usize; 3]>,
    /// `--dtype T` (required for raw).
    pub dtype: Option<DType>,
    /// `--endian` (raw only; default little).
    pub endian: Endian,
    /// `--spacing SX,SY,SZ`: replaces a header's axis matrix by `diag(spacing)`.
    pub spacing: Option<[f64; 3]>,
    /// `--array NAME`: the point-data array of a `.vti` file with several.
    pub array: Option<String>,
    /// `--series UID`: the DICOM series of a directory with several.
    pub series: Option<String>,
    /// `--stored-values`: keep the stored samples, without a header's value scaling
    /// (NIfTI `scl_slope`/`scl_inter`, DICOM RescaleSlope/RescaleIntercept).
    pub stored_values: bool,
}

/// The input formats [`open`] tells apart by file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputFormat {
    /// Headerless samples (`.raw` or any unknown extension).
    Raw,
    /// NRRD, attached (`.nrrd`) or detached (`.nhdr`).
    Nrrd,
    /// NIfTI-1 or NIfTI-2: one file (`.nii`, `.nii.gz`) or a pair (`.hdr` + `.img`, either
    /// gzip).
    Nifti,
    /// MetaImage, attached (`.mha`) or detached (`.mhd`).
    MetaImage,
    /// VTK XML image data (`.vti`).
    Vti,
    /// A multi-page TIFF (`.tif`, `.tiff`).
    Tiff,
    /// DICOM: a series directory, or one (multi-frame) file (`.dcm`, or the `DICM` magic).
    Dicom,
}

impl InputFormat {
    /// The format a path says: a directory is a DICOM series, else the extension decides
    /// (case-insensitive), and a file with an unknown extension is DICOM when it has the
    /// `DICM` magic, else raw.
    pub fn of(path: &Path) -> InputFormat {
        if path.is_dir() {
            return InputFormat::Dicom;
        }
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
            InputFormat::Nrrd
        } else if [".nii", ".nii.gz", ".hdr", ".hdr.gz", ".img", ".img.gz"]
            .iter()
            .any(|s| name.ends_with(s))
        {
            InputFormat::Nifti
        } else if name.ends_with(".mha") || name.ends_with(".mhd") {
            InputFormat::MetaImage
        } else if name.ends_with(".vti") {
            InputFormat::Vti
        } else if name.ends_with(".tif") || name.ends_with(".tiff") {
            InputFormat::Tiff
        } else if name.ends_with(".dcm") || name.ends_with(".dicom") || dicom::has_dicom_magic(path)
        {
            InputFormat::Dicom
        } else {
            InputFormat::Raw
        }
    }
}

/// Opens `path` by its extension: `.nrrd`/`.nhdr`, `.nii`/`.nii.gz`/`.hdr`/`.img`, else headerless raw
/// (which needs `--dims` and `--dtype`). `opts.spacing` replaces a header's axis matrix; for a
/// header format, `opts.dims` and `opts.dtype`, when given, must agree with the header.
pub fn open(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    // A directory is a DICOM series (its reader takes only the regular files in it).
    if !path.is_dir() {
        check_regular_file(path, "input")?;
    }
    let source = match InputFormat::of(path) {
        InputFormat::Nrrd => open_nrrd(path, opts)?,
        InputFormat::Nifti => open_nifti(path, opts)?,
        InputFormat::MetaImage => open_metaimage(path, opts)?,
        InputFormat::Vti => open_vti(path, opts)?,
        InputFormat::Tiff => open_tiff(path, opts)?,
        InputFormat::Dicom => open_dicom(path, opts)?,
        InputFormat::Raw => open_raw(path, opts)?,
    };
    source.info().check_dims()?;
    Ok(source)
}

/// Refuses `--dims` or `--dtype` that disagree with what a header says.
fn check_header_agrees(opts: &InputOptions, info: &VolumeInfo) -> Result<()> {
    if let Some(dims) = opts.dims.filter(|d| *d != info.dims) {
        return Err(Error::new(
            &info.path,
            format!(
                "--dims {dims:?} disagrees with the header's dims {:?}",
                info.dims
            ),
        ));
    }
    if let Some(dtype) = opts.dtype.filter(|d| *d != info.dtype) {
        return Err(Error::new(
            &info.path,
            format!(
                "--dtype {dtype} disagrees with the header's type {}",
                info.dtype
            ),
        ));
    }
    Ok(())
}

/// Checks a slice of little-endian f32 samples for NaN or infinity; `z` and the dims place
/// the first bad one in the error.
pub fn check_finite_f32(path: &Path, dims: [usize; 3], z: usize, buf: &[u8]) -> Result<()> {
    for (n, c) in buf.chunks_exact(4).enumerate() {
        let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        if !v.is_finite() {
            let (i, j) = (n % dims[0], n / dims[0]);
            return Err(Error::new(
                path,
                format!("sample ({i}, {j}, {z}) is {v}: f32 data must be finite"),
            ));
        }
    }
    Ok(())
}

/// Checks a slice of little-endian samples of `dtype` for bad floats: f32 NaN or infinity,
/// f64 NaN, infinity or a magnitude beyond f32 (the renderer reads samples as f32). Integer
/// types always pass. `z` and the dims place the first bad sample in the error.
pub fn check_samples(
    path: &Path,
    dtype: DType,
    dims: [usize; 3],
    z: usize,
    buf: &[u8],
) -> Result<()> {
    match dtype {
        DType::F32 => check_finite_f32(path, dims, z, buf),
        DType::F64 => {
            for (n, c) in buf.chunks_exact(8).enumerate() {
                let v = f64::from_le_bytes(c.try_into().expect("8 bytes"));
                if v.is_nan() || v.abs() > f32::MAX as f64 {
                    let (i, j) = (n % dims[0], n / dims[0]);
                    let shown = if v.is_finite() {
                        format!("{v:e}")
                    } else {
                        v.to_string()
                    };
                    return Err(Error::new(
                        path,
                        format!(
                            "sample ({i}, {j}, {z}) is {shown}: f64 data must be finite and within \
                             the f32 range (|v| <= {:e})",
                            f32::MAX
                        ),
                    ));
                }
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests;
