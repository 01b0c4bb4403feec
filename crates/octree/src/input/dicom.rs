//! The DICOM reader (through dicom-rs: `dicom-object` parses, `dicom-pixeldata` decodes every
//! transfer syntax its enabled codecs know): a directory holding one series, one file per
//! slice, or one multi-frame file.
//!
//! - Slices are sorted by their position along the slice normal (ImagePositionPatient
//!   projected on ImageOrientationPatient's row x column), never by file name or
//!   InstanceNumber; a multi-frame file's frames by GridFrameOffsetVector or the per-frame
//!   ImagePositionPatient. The stack must be uniform ([`dicom_header::stack_geometry`]).
//! - Values are `RescaleSlope * stored + RescaleIntercept` (times DoseGridScaling for RT
//!   dose), as the smallest sample type that holds them ([`dicom_header::output_type`]; when
//!   the stored range the header allows needs a wider type than the stored one, one extra
//!   streaming pass finds the actual range first).
//! - RLE with 32-bit samples (which dicom-pixeldata does not decode) is decoded by
//!   [`super::dicom_rle`].
//! - A series directory is read one file at a time. A multi-frame file is held in memory as
//!   dicom-object reads it (the crate reads a whole file), and decoded one frame at a time.

use super::dicom_header::{self, output_type, stack_geometry, ImageAttrs};
use super::dicom_rle::{decode_rle_frame, RLE_LOSSLESS};
use super::{check_header_agrees, check_samples, InputOptions, SliceSource, VolumeInfo};
use crate::{Axes, DType, Error, Result};
use dicom_dictionary_std::tags;
use dicom_object::{open_file, DefaultDicomObject, OpenFileOptions};
use dicom_pixeldata::PixelDecoder;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Whether `path` starts like a DICOM file (the `DICM` magic after the 128-byte preamble).
pub fn has_dicom_magic(path: &Path) -> bool {
    let mut head = [0u8; 132];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head[128..] == b"DICM"
}

/// The image planes, in z order.
enum Planes {
    /// One file per slice.
    Files(Vec<PathBuf>),
    /// Frames of one multi-frame file (frame numbers in z order).
    Frames(Box<DefaultDicomObject>, Vec<u32>),
}

/// A DICOM series or multi-frame file streamed slice by slice.
pub struct DicomSource {
    info: VolumeInfo,
    planes: Planes,
    /// `(slope, intercept)` of each slice in z order.
    rescale: Vec<(f64, f64)>,
    /// The sample layout (from the first plane).
    attrs: ImageAttrs,
    next_z: usize,
}

/// An error about `path`: `what`, then the dicom-rs error and its causes.
fn dicom_error(path: &Path, what: &str, e: impl std::error::Error) -> Error {
    let mut text = format!("{what}: {e}");
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(&format!(": {c}"));
        cause = c.source();
    }
    Error::new(path, text)
}

/// Reads the attributes of one file, without its pixel data.
fn read_attrs(path: &Path) -> Result<ImageAttrs> {
    let obj = OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
        .map_err(|e| dicom_error(path, "not a readable DICOM file", e))?;
    ImageAttrs::read(&obj, path)
}

/// Opens a DICOM input: a directory (one series; `opts.series` picks one of several) or one
/// file (a multi-frame image). `opts.spacing` replaces the axis matrix.
pub fn open_dicom(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let source = if path.is_dir() {
        open_series_dir(path, opts)?
    } else {
        open_multi_frame(path)?
    };
    let mut source = source;
    if let Some(s) = opts.spacing {
        source.info.axes = Axes::diagonal(s);
    }
    if opts.stored_values {
        source.rescale.fill((1.0, 0.0));
    }
    check_header_agrees(opts, &source.info)?;
    source.info.check_dims()?;
    source.choose_type()?;
    Ok(Box::new(source))
}

/// A series directory: every DICOM image file in it (not in subdirectories).
fn open_series_dir(dir: &Path, opts: &InputOptions) -> Result<DicomSource> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, "listing the directory", e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && has_dicom_magic(p))
        .collect();
    names.sort();
    let mut series: BTreeMap<String, Vec<(PathBuf, ImageAttrs)>> = BTreeMap::new();
    for p in names {
        let a = read_attrs(&p)?;
        series.entry(a.series.clone()).or_default().push((p, a));
    }
    if series.is_empty() {
        return Err(Error::new(dir, "no DICOM image files in the directory"));
    }
    let list = |s: &BTreeMap<String, Vec<(PathBuf, ImageAttrs)>>| {
        s.iter()
            .map(|(uid, files)| {
                let d = &files[0].1.description;
                let d = if d.is_empty() {
                    String::new()
                } else {
                    format!(" {d:?}")
                };
                format!("{uid}{d} ({} files)", files.len())
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let files = match &opts.series {
        Some(uid) => series.remove(uid).ok_or_else(|| {
            Error::new(
                dir,
                format!(
                    "no series {uid} in the directory (series: {})",
                    list(&series)
                ),
            )
        })?,
        None if series.len() > 1 => {
            return Err(Error::new(
                dir,
                format!(
                    "{} series in the directory: {}; pick one with --series UID",
                    series.len(),
                    list(&series)
                ),
            ))
        }
        None => series.into_values().next().expect("one series"),
    };
    if files.len() == 1 && files[0].1.frames > 1 {
        return open_multi_frame(&files[0].0);
    }
    let (first_path, first) = &files[0];
    first.check_greyscale(first_path)?;
    let orientation = first
        .orientation
        .ok_or_else(|| Error::new(first_path, "no ImageOrientationPatient"))?;
    let spacing = first
        .pixel_spacing
        .ok_or_else(|| Error::new(first_path, "no PixelSpacing"))?;
    let mut positions = Vec::with_capacity(files.len());
    for (p, a) in &files {
        let fail = |m: String| Err(Error::new(p, m));
        if a.frames > 1 {
            return fail("a multi-frame file inside a series directory: open it alone".into());
        }
        if (a.rows, a.cols) != (first.rows, first.cols) {
            return fail(format!(
                "{}x{} pixels, but {} has {}x{}: mixed sizes in one series",
                a.cols,
                a.rows,
                first_path.display(),
                first.cols,
                first.rows
            ));
        }
        let same = a
            .orientation
            .is_some_and(|o| ImageAttrs::same_orientation(&o, &orientation));
        if !same {
            return fail(format!(
                "ImageOrientationPatient {:?} differs from {:?} of {}: mixed orientations",
                a.orientation,
                orientation,
                first_path.display()
            ));
        }
        let same_layout = (a.bits_allocated, a.bits_stored, a.signed)
            == (first.bits_allocated, first.bits_stored, first.signed);
        if !same_layout || a.pixel_spacing != Some(spacing) {
            return fail(format!(
                "its PixelSpacing or sample layout differs from {}",
                first_path.display()
            ));
        }
        a.check_greyscale(p)?;
        positions.push(
            a.position
                .ok_or_else(|| Error::new(p, "no ImagePositionPatient"))?,
        );
    }
    let g = stack_geometry(orientation, spacing, &positions, dir)?;
    let rescale = g
        .order
        .iter()
        .map(|&i| (files[i].1.slope, files[i].1.intercept))
        .collect();
    let paths = g.order.iter().map(|&i| files[i].0.clone()).collect();
    Ok(DicomSource {
        info: VolumeInfo {
            path: dir.to_path_buf(),
            dims: [first.cols, first.rows, files.len()],
            dtype: DType::F32,
            axes: g.axes,
        },
        planes: Planes::Files(paths),
        rescale,
        attrs: first.clone(),
        next_z: 0,
    })
}

/// One multi-frame file: frame positions from the per-frame functional groups, or
/// GridFrameOffsetVector along the normal from ImagePositionPatient.
fn open_multi_frame(path: &Path) -> Result<DicomSource> {
    let obj = open_file(path).map_err(|e| dicom_error(path, "not a readable DICOM file", e))?;
    let a = ImageAttrs::read(&obj, path)?;
    a.check_greyscale(path)?;
    let bad = |m: &str| Error::new(path, m.to_string());
    let orientation = a
        .orientation
        .ok_or_else(|| bad("no ImageOrientationPatient"))?;
    let spacing = a.pixel_spacing.ok_or_else(|| bad("no PixelSpacing"))?;
    let per_frame = dicom_header::items(&obj, tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE);
    let positions: Vec<[f64; 3]> = if a.frames == 1 {
        vec![a.position.ok_or_else(|| bad("no ImagePositionPatient"))?]
    } else if let Some(groups) = per_frame.filter(|g| g.len() == a.frames) {
        groups
            .iter()
            .map(|g| {
                dicom_header::group_item(g, tags::PLANE_POSITION_SEQUENCE)
                    .and_then(|p| dicom_header::numbers(p, tags::IMAGE_POSITION_PATIENT))
                    .and_then(|v| <[f64; 3]>::try_from(v).ok())
            })
            .collect::<Option<_>>()
            .ok_or_else(|| bad("a frame has no ImagePositionPatient in its functional groups"))?
    } else {
        let origin = a.position.ok_or_else(|| bad("no ImagePositionPatient"))?;
        let offsets =
            dicom_header::numbers(&obj, tags::GRID_FRAME_OFFSET_VECTOR).ok_or_else(|| {
                bad("a multi-frame file without GridFrameOffsetVector or per-frame positions")
            })?;
        if offsets.len() != a.frames {
            return Err(bad(&format!(
                "GridFrameOffsetVector has {} offsets for {} frames",
                offsets.len(),
                a.frames
            )));
        }
        let [r0, r1, r2, c0, c1, c2] = orientation;
        let n = [r1 * c2 - r2 * c1, r2 * c0 - r0 * c2, r0 * c1 - r1 * c0];
        // Offsets are along the normal; relative to the first frame (PS3.3 C.8.8.3.2).
        offsets
            .iter()
            .map(|&o| std::array::from_fn(|r| origin[r] + (o - offsets[0]) * n[r]))
            .collect()
    };
    let g = stack_geometry(orientation, spacing, &positions, path)?;
    Ok(DicomSource {
        info: VolumeInfo {
            path: path.to_path_buf(),
            dims: [a.cols, a.rows, a.frames],
            dtype: DType::F32,
            axes: g.axes,
        },
        rescale: vec![(a.slope, a.intercept); a.frames],
        planes: Planes::Frames(Box::new(obj), g.order.iter().map(|&i| i as u32).collect()),
        attrs: a,
        next_z: 0,
    })
}

impl DicomSource {
    /// Sets the output type from the stored range and the rescales; when the header's range
    /// needs a type wider than the stored samples, reads every plane once for the actual range.
    fn choose_type(&mut self) -> Result<()> {
        let bits = self.attrs.bits_stored;
        let mut t = output_type(self.attrs.stored_range(), bits, &self.rescale);
        let integral = self
            .rescale
            .iter()
            .all(|r| r.0.fract() == 0.0 && r.1.fract() == 0.0);
        let wider = t.is_float() || t.size() * 8 > self.attrs.bits_allocated as usize;
        if integral && wider {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for z in 0..self.info.dims[2] {
                self.with_plane(z, |a, raw| {
                    for v in stored_values(a, raw) {
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                })?;
            }
            t = output_type((lo, hi), bits, &self.rescale);
        }
        self.info.dtype = t;
        Ok(())
    }

    /// Decodes plane `z` and hands its raw little-endian stored samples to `f`.
    fn with_plane(&self, z: usize, mut f: impl FnMut(&ImageAttrs, &[u8])) -> Result<()> {
        let frame_bytes =
            self.info.dims[0] * self.info.dims[1] * (self.attrs.bits_allocated as usize / 8);
        let mut run = |obj: &DefaultDicomObject, frame: u32, file: &Path| -> Result<()> {
            let ts = obj
                .meta()
                .transfer_syntax()
                .trim_end_matches('\0')
                .to_string();
            let what = format!(
                "decoding the pixel data (transfer syntax {ts}{})",
                transfer_syntax_name(&ts)
            );
            // dicom-pixeldata decodes RLE of 8 and 16 bits only: 32-bit RLE is decoded here.
            if ts == RLE_LOSSLESS && self.attrs.bits_allocated == 32 {
                let fragment = obj
                    .element(tags::PIXEL_DATA)
                    .ok()
                    .and_then(|e| e.value().fragments())
                    .and_then(|f| f.get(frame as usize))
                    .ok_or_else(|| {
                        Error::new(file, format!("{what}: no RLE fragment for frame {frame}"))
                    })?;
                let pixels = self.info.dims[0] * self.info.dims[1];
                let data = decode_rle_frame(fragment, pixels, 4, file, &what)?;
                f(&self.attrs, &data);
                return Ok(());
            }
            let px = obj
                .decode_pixel_data_frame(frame)
                .map_err(|e| dicom_error(file, &what, e))?;
            let data = px.frame_data(0).map_err(|e| dicom_error(file, &what, e))?;
            if data.len() != frame_bytes || px.bits_allocated() != self.attrs.bits_allocated {
                return Err(Error::new(
                    file,
                    format!(
                        "decoded frame is {} bytes, expected {frame_bytes}",
                        data.len()
                    ),
                ));
            }
            f(&self.attrs, data);
            Ok(())
        };
        match &self.planes {
            Planes::Files(paths) => {
                let p = &paths[z];
                let obj =
                    open_file(p).map_err(|e| dicom_error(p, "not a readable DICOM file", e))?;
                let a = ImageAttrs::read(&obj, p)?;
                if (a.rows, a.cols, a.bits_allocated)
                    != (self.attrs.rows, self.attrs.cols, self.attrs.bits_allocated)
                {
                    return Err(Error::new(p, "the file changed while it was read"));
                }
                run(&obj, 0, p)
            }
            Planes::Frames(obj, order) => run(obj, order[z], &self.info.path),
        }
    }
}

/// `", NAME"` for the transfer syntaxes a message may name (PS3.6 Annex A), else `""`.
fn transfer_syntax_name(uid: &str) -> &'static str {
    match uid {
        "1.2.840.10008.1.2" => ", implicit VR little endian",
        "1.2.840.10008.1.2.1" => ", explicit VR little endian",
        "1.2.840.10008.1.2.1.99" => ", deflated explicit VR little endian",
        "1.2.840.10008.1.2.2" => ", explicit VR big endian",
        "1.2.840.10008.1.2.4.50" => ", JPEG baseline (8-bit)",
        "1.2.840.10008.1.2.4.51" => ", JPEG extended (12-bit): not supported by this build",
        "1.2.840.10008.1.2.4.57" | "1.2.840.10008.1.2.4.70" => ", JPEG lossless",
        "1.2.840.10008.1.2.4.80" if cfg!(feature = "jpeg-ls") => ", JPEG-LS lossless",
        "1.2.840.10008.1.2.4.80" => ", JPEG-LS lossless: this build lacks the jpeg-ls feature",
        "1.2.840.10008.1.2.4.81" => ", JPEG-LS near-lossless",
        "1.2.840.10008.1.2.4.90" => ", JPEG 2000 lossless",
        "1.2.840.10008.1.2.4.91" => ", JPEG 2000",
        "1.2.840.10008.1.2.5" => ", RLE lossless",
        _ => "",
    }
}

/// The stored values of a plane's raw little-endian samples: BitsStored bits, sign-extended
/// when PixelRepresentation is 1.
fn stored_values<'a>(a: &ImageAttrs, raw: &'a [u8]) -> impl Iterator<Item = f64> + 'a {
    let bytes = a.bits_allocated as usize / 8;
    let bits = a.bits_stored as u32;
    let signed = a.signed;
    raw.chunks_exact(bytes).map(move |c| {
        let mut w = [0u8; 4];
        w[..bytes].copy_from_slice(c);
        let u = u32::from_le_bytes(w);
        let u = if bits < 32 {
            u & ((1u32 << bits) - 1)
        } else {
            u
        };
        if signed && bits < 32 && u >> (bits - 1) & 1 == 1 {
            u as f64 - 2f64.powi(bits as i32)
        } else if signed && bits == 32 {
            u as i32 as f64
        } else {
            u as f64
        }
    })
}

impl SliceSource for DicomSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<()> {
        let z = self.next_z;
        self.info.check_slice_request(z, buf.len())?;
        let (slope, intercept) = self.rescale[z];
        let out = self.info.dtype;
        let n = out.size();
        self.with_plane(z, |a, raw| {
            for (c, v) in buf.chunks_exact_mut(n).zip(stored_values(a, raw)) {
                // PS3.3 C.11.1.1.2: output units = m * stored + b.
                out.encode_le(slope * v + intercept, c);
            }
        })?;
        self.next_z += 1;
        check_samples(&self.info.path, out, self.info.dims, z, buf)
    }
}

#[cfg(test)]
#[path = "dicom_tests.rs"]
mod tests;
