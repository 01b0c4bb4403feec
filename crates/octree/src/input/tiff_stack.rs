//! The TIFF stack reader: one multi-page `.tif`/`.tiff`, each page one z-slice, decoded one
//! page at a time through the `tiff` crate (any compression it decodes). Pages must be
//! greyscale with one sample per pixel (8, 16 or 32-bit integers, 32 or 64-bit floats), all
//! of the same size and type.
//!
//! The axis matrix is `diag(spacing)`: `--spacing`, else ImageJ's metadata (the
//! `ImageDescription` starting `ImageJ=`: `spacing=` for z, and the `XResolution` and
//! `YResolution` tags, pixels per unit, for x and y), else 1.

use super::{check_header_agrees, check_samples, InputOptions, SliceSource, VolumeInfo};
use crate::{Axes, DType, Error, Result};
use std::fs::File;
use std::io::BufReader;
use std::path::Path;
use tiff::decoder::{ifd::Value, Decoder, DecodingResult, Limits};
use tiff::tags::{SampleFormat, Tag};
use tiff::ColorType;

type TiffDecoder = Decoder<BufReader<File>>;

/// A TIFF stack streamed page by page.
pub struct TiffStack {
    info: VolumeInfo,
    decoder: TiffDecoder,
    next_z: usize,
}

fn tiff_error(path: &Path, what: &str, e: tiff::TiffError) -> Error {
    match e {
        tiff::TiffError::IoError(io) => Error::io(path, what, io),
        other => Error::new(path, format!("{what}: {other}")),
    }
}

/// A tag of `path` that the `tiff` crate could not read, said as it says it.
fn tag_error(path: &Path, e: tiff::TiffError) -> Error {
    Error::new(path, e.to_string())
}

/// The sample type of the current page of `path`, refusing colour and multi-sample pages.
fn page_type(d: &mut TiffDecoder, page: usize, path: &Path) -> Result<DType> {
    let color = d.colortype().map_err(|e| tag_error(path, e))?;
    let bits = match color {
        ColorType::Gray(b) => b,
        ColorType::RGB(_) | ColorType::RGBA(_) | ColorType::YCbCr(_) | ColorType::Palette(_) => {
            return Err(Error::unsupported(
                path,
                format!(
                    "page {page} is a colour image ({color:?}): only greyscale stacks are read"
                ),
            ))
        }
        other => {
            return Err(Error::unsupported(
                path,
                format!("page {page} has several samples per pixel ({other:?}): only one is read"),
            ))
        }
    };
    let format = d
        .find_tag_unsigned_vec::<u16>(Tag::SampleFormat)
        .map_err(|e| tag_error(path, e))?
        .and_then(|v| v.first().copied())
        .map_or(SampleFormat::Uint, SampleFormat::from_u16_exhaustive);
    Ok(match (format, bits) {
        (SampleFormat::Uint, 8) => DType::U8,
        (SampleFormat::Uint, 16) => DType::U16,
        (SampleFormat::Uint, 32) => DType::U32,
        (SampleFormat::Int, 8) => DType::I8,
        (SampleFormat::Int, 16) => DType::I16,
        (SampleFormat::Int, 32) => DType::I32,
        (SampleFormat::IEEEFP, 32) => DType::F32,
        (SampleFormat::IEEEFP, 64) => DType::F64,
        (f, b) => {
            return Err(Error::unsupported(
                path,
                format!(
                    "page {page}: {b}-bit {f:?} samples are not supported (8, 16, 32-bit \
                     integers, 32 and 64-bit floats)"
                ),
            ))
        }
    })
}

/// Spacing from ImageJ's metadata, if the first page has it (module doc).
fn imagej_spacing(d: &mut TiffDecoder, path: &Path) -> Result<Option<[f64; 3]>> {
    let Ok(text) = d.get_tag_ascii_string(Tag::ImageDescription) else {
        return Ok(None);
    };
    if !text.starts_with("ImageJ=") {
        return Ok(None);
    }
    let field = |key: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
            .map(str::trim)
    };
    if let Some(c) = field("channels").filter(|c| *c != "1") {
        return Err(Error::unsupported(
            path,
            format!("an ImageJ hyperstack with {c} channels: only one channel is read"),
        ));
    }
    let resolution = |d: &mut TiffDecoder, tag: Tag| -> Result<f64> {
        let per_unit = match d.find_tag(tag).map_err(|e| tag_error(path, e))? {
            Some(Value::Rational(n, m)) => n as f64 / m as f64,
            Some(Value::RationalBig(n, m)) => n as f64 / m as f64,
            Some(v) => v.into_f64().map_err(|e| tag_error(path, e))?,
            None => return Ok(1.0),
        };
        if per_unit.is_finite() && per_unit > 0.0 {
            Ok(1.0 / per_unit)
        } else {
            Err(Error::header(
                path,
                &format!("{tag:?}"),
                format!("{tag:?} {per_unit} is not a positive resolution"),
            ))
        }
    };
    let z = match field("spacing") {
        Some(s) => s
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v != 0.0)
            .ok_or_else(|| {
                Error::header(
                    path,
                    "ImageDescription",
                    format!("ImageJ spacing={s} is not a number"),
                )
            })?,
        None => 1.0,
    };
    let x = resolution(d, Tag::XResolution)?;
    let y = resolution(d, Tag::YResolution)?;
    Ok(Some([x, y, z]))
}

/// Opens a multi-page TIFF: checks every page's size and type (reading only the directories),
/// then rewinds to the first page.
pub fn open_tiff(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let file = File::open(path).map_err(|e| Error::io(path, "opening", e))?;
    let mut limits = Limits::default();
    limits.decoding_buffer_size = usize::MAX;
    let mut d = Decoder::new(BufReader::with_capacity(1 << 16, file))
        .map_err(|e| tiff_error(path, "not a TIFF file", e))?
        .with_limits(limits);
    let bad = |m: String| Error::new(path, m);
    let (w, h) = d
        .dimensions()
        .map_err(|e| tiff_error(path, "reading page 0", e))?;
    let dtype = page_type(&mut d, 0, path)?;
    let spacing = match opts.spacing {
        Some(s) => s,
        None => imagej_spacing(&mut d, path)?.unwrap_or([1.0; 3]),
    };
    let mut pages = 1usize;
    while d.more_images() {
        d.next_image()
            .map_err(|e| tiff_error(path, &format!("reading page {pages}"), e))?;
        let size = d
            .dimensions()
            .map_err(|e| tiff_error(path, &format!("reading page {pages}"), e))?;
        if size != (w, h) {
            return Err(bad(format!(
                "page {pages} is {}x{}, page 0 is {w}x{h}: all pages must be the same size",
                size.0, size.1
            )));
        }
        let t = page_type(&mut d, pages, path)?;
        if t != dtype {
            return Err(bad(format!(
                "page {pages} holds {t} samples, page 0 {dtype}: all pages must be the same type"
            )));
        }
        pages += 1;
    }
    d.seek_to_image(0)
        .map_err(|e| tiff_error(path, "rewinding to page 0", e))?;
    let info = VolumeInfo {
        path: path.to_path_buf(),
        dims: [w as usize, h as usize, pages],
        dtype,
        axes: Axes::diagonal(spacing),
    };
    check_header_agrees(opts, &info)?;
    info.check_dims()?;
    Ok(Box::new(TiffStack {
        info,
        decoder: d,
        next_z: 0,
    }))
}

/// Writes decoded samples into `buf` as little-endian bytes; false when they do not fill it
/// exactly (a page whose decoded size or type is not the one its directory declared).
fn to_le(result: DecodingResult, buf: &mut [u8]) -> bool {
    fn put<T: Copy, const N: usize>(v: &[T], buf: &mut [u8], le: fn(T) -> [u8; N]) -> bool {
        if v.len() * N != buf.len() {
            return false;
        }
        for (c, &x) in buf.chunks_exact_mut(N).zip(v) {
            c.copy_from_slice(&le(x));
        }
        true
    }
    match &result {
        DecodingResult::U8(v) => put(v, buf, |x: u8| [x]),
        DecodingResult::I8(v) => put(v, buf, i8::to_le_bytes),
        DecodingResult::U16(v) => put(v, buf, u16::to_le_bytes),
        DecodingResult::I16(v) => put(v, buf, i16::to_le_bytes),
        DecodingResult::U32(v) => put(v, buf, u32::to_le_bytes),
        DecodingResult::I32(v) => put(v, buf, i32::to_le_bytes),
        DecodingResult::F32(v) => put(v, buf, f32::to_le_bytes),
        DecodingResult::F64(v) => put(v, buf, f64::to_le_bytes),
        _ => false,
    }
}

impl SliceSource for TiffStack {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<()> {
        let z = self.next_z;
        self.info.check_slice_request(z, buf.len())?;
        let path = &self.info.path;
        if z > 0 {
            self.decoder
                .next_image()
                .map_err(|e| tiff_error(path, &format!("reading page {z}"), e))?;
        }
        let page = self
            .decoder
            .read_image()
            .map_err(|e| tiff_error(path, &format!("decoding page {z}"), e))?;
        if !to_le(page, buf) {
            return Err(Error::new(
                path,
                format!("page {z}: the decoded page does not match its declared size and type"),
            ));
        }
        self.next_z += 1;
        check_samples(path, self.info.dtype, self.info.dims, z, buf)
    }
}

#[cfg(test)]
#[path = "tiff_stack_tests.rs"]
mod tests;
