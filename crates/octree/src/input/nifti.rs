//! The NIfTI reader: single files (`.nii`, `.nii.gz`) and header/image pairs (`.hdr` +
//! `.img`, either gzip-compressed), NIfTI-1 or NIfTI-2 ([`super::nifti_header`]); the samples
//! are streamed from `vox_offset`, a slice at a time.
//!
//! Values are physical: when the header sets `scl_slope` (neither 0 nor NaN), each sample is
//! `scl_slope * stored + scl_inter`, as the type [`super::rescale::scaled_type`] picks;
//! `InputOptions::stored_values` keeps the stored values.

use super::nifti_header::{parse_nifti_header, NIFTI2_HEADER_BYTES};
use super::rescale::Rescaled;
use super::stream::{SegmentLayout, SegmentStream};
use super::{check_header_agrees, InputOptions, SliceSource, VolumeInfo};
use crate::{Axes, Error, Result};
use flate2::read::MultiGzDecoder;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// Whether a file name ends in `.gz` (any case).
fn is_gzip(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"))
}

/// For a `.hdr`/`.img` name (either `.gz`, any case): the pair's stem and the suffix given.
fn pair_stem(path: &Path) -> Option<(String, &'static str)> {
    let name = path.file_name()?.to_string_lossy().to_string();
    let lower = name.to_ascii_lowercase();
    [".hdr", ".hdr.gz", ".img", ".img.gz"]
        .into_iter()
        .find(|s| lower.ends_with(s))
        .map(|s| (name[..name.len() - s.len()].to_string(), s))
}

/// The first of `stem` + each suffix that exists beside `path`, or an error listing them.
fn sibling(path: &Path, stem: &str, suffixes: [&str; 4], what: &str) -> Result<PathBuf> {
    let dir = path.parent().unwrap_or(Path::new(""));
    let tried: Vec<PathBuf> = suffixes
        .iter()
        .map(|s| dir.join(format!("{stem}{s}")))
        .collect();
    if let Some(p) = tried.iter().find(|p| p.exists()) {
        return Ok(p.clone());
    }
    let names: Vec<String> = tried
        .iter()
        .map(|p| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .to_string()
        })
        .collect();
    Err(Error::new(
        path,
        format!(
            "no {what} file of the pair beside it (looked for {})",
            names.join(", ")
        ),
    ))
}

/// The header file and the data file of a NIfTI input: the same file for `.nii`, the two
/// files of a `.hdr`/`.img` pair (found from either name).
fn nifti_files(path: &Path) -> Result<(PathBuf, PathBuf, bool)> {
    let Some((stem, given)) = pair_stem(path) else {
        return Ok((path.to_path_buf(), path.to_path_buf(), false));
    };
    let header = if given.starts_with(".hdr") {
        path.to_path_buf()
    } else {
        sibling(
            path,
            &stem,
            [".hdr", ".hdr.gz", ".HDR", ".HDR.GZ"],
            "header",
        )?
    };
    let data = if given.starts_with(".img") {
        path.to_path_buf()
    } else {
        sibling(path, &stem, [".img", ".img.gz", ".IMG", ".IMG.GZ"], "image")?
    };
    Ok((header, data, true))
}

/// Opens a NIfTI input: `.nii`/`.nii.gz`, or a `.hdr`/`.img` pair named by either file.
/// `opts.spacing` replaces the header's axis matrix; dims and dtype, if given, must agree
/// with the header's (stored) ones.
pub fn open_nifti(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let (header_path, data_path, pair) = nifti_files(path)?;
    super::check_regular_file(&header_path, "header")?;
    let file = File::open(&header_path).map_err(|e| Error::io(&header_path, "opening", e))?;
    let reader: Box<dyn Read> = if is_gzip(&header_path) {
        Box::new(MultiGzDecoder::new(BufReader::new(file)))
    } else {
        Box::new(BufReader::new(file))
    };
    let mut bytes = Vec::with_capacity(NIFTI2_HEADER_BYTES);
    reader
        .take(NIFTI2_HEADER_BYTES as u64)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(&header_path, "reading the header", e))?;
    let header = parse_nifti_header(&bytes, &header_path)?;
    let magic = if header.pair { "ni" } else { "n+" };
    let magic = format!("{magic}{}", header.version);
    if header.pair && !pair {
        return Err(Error::new(
            &header_path,
            format!(
                "magic \"{magic}\" says the samples are in a separate .img file: open the \
                 .hdr/.img pair (name one of them)"
            ),
        ));
    }
    if pair && !header.pair {
        return Err(Error::new(
            &header_path,
            format!(
                "magic \"{magic}\" says the samples follow the header in one file, but it is \
                 named as a .hdr/.img pair"
            ),
        ));
    }
    let info = VolumeInfo {
        path: header_path.clone(),
        dims: header.dims,
        dtype: header.dtype,
        // `--spacing` replaces A (the origin stays the header's).
        axes: match opts.spacing {
            Some(s) => Axes::diagonal(s).with_origin(header.axes.origin),
            None => header.axes,
        },
    };
    check_header_agrees(opts, &info)?;
    info.check_dims()?;
    let layout = SegmentLayout {
        start: 0,
        line_skip: 0,
        byte_skip: header.vox_offset,
        gzip: is_gzip(&data_path),
        // check_dims proved that this product fits.
        len: (info.slice_bytes() * info.dims[2]) as u64,
    };
    let stream = SegmentStream::one_file(info, header.endian, layout, &data_path)?;
    match header.scaling {
        Some((slope, inter)) if !opts.stored_values => {
            Ok(Box::new(Rescaled::new(stream, slope, inter)))
        }
        _ => Ok(stream),
    }
}

#[cfg(test)]
#[path = "nifti_tests.rs"]
mod tests;

#[cfg(test)]
#[path = "nifti2_tests.rs"]
mod tests2;
