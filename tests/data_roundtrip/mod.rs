//! Input files written by hand for the round-trip tests: a known function of (i, j, k) and
//! its encoding as headerless raw, NRRD (attached raw or gzip, detached, detached multi-file)
//! NIfTI-1 (`.nii`, `.nii.gz`), MetaImage (`.mha`, zlib), VTK image data (`.vti`) and TIFF.

use crate::support::{self, gzip, Nifti1};
use przsweep_octree::input::InputOptions;
use przsweep_octree::{DType, Endian};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The spacing every header in these tests declares (and raw inputs pass as an option).
pub const SPACING: [f64; 3] = [0.5, 1.25, 2.0];

/// How an input file is written.
#[derive(Debug, Clone, Copy)]
pub enum Format {
    /// Headerless little-endian, spacing passed as an option.
    RawLittle,
    /// Headerless big-endian, no spacing given (so 1, 1, 1).
    RawBig,
    /// `.nrrd` with raw little-endian samples after the header.
    NrrdAttachedRaw,
    /// `.nrrd` with gzip-compressed big-endian samples after the header.
    NrrdAttachedGzip,
    /// `.nhdr` naming one big-endian data file.
    NrrdDetached,
    /// `.nhdr` naming one little-endian file per slice (`s%02d.raw 0 N-1 1`).
    NrrdDetachedMulti,
    /// `.nii`, little-endian.
    Nifti,
    /// `.nii.gz`, big-endian (header and samples).
    NiftiGzip,
    /// `.mha`, zlib-compressed big-endian samples after the header.
    MetaImageZlib,
    /// `.vti`, appended raw little-endian samples with a UInt64 header.
    Vti,
    /// A multi-page `.tif`, spacing passed as an option.
    Tiff,
}

/// The known sample at vertex (i, j, k) of a volume of `dims`, exactly representable in
/// `dtype`: `support::field` (in [0, 1]) stretched over the dtype's range (negative values
/// for i16, fractions for f32), plus the dtype's extreme values at two fixed vertices.
pub fn known_value(dtype: DType, dims: [usize; 3], i: usize, j: usize, k: usize) -> f64 {
    let (lo, hi) = match dtype {
        DType::U8 => (0.0, 255.0),
        DType::U16 => (0.0, 65535.0),
        DType::I16 => (-32768.0, 32767.0),
        DType::F32 => (-3.0e38f32 as f64, 2.5e38f32 as f64),
        DType::I8 => (-128.0, 127.0),
        DType::U32 => (0.0, u32::MAX as f64),
        DType::I32 => (i32::MIN as f64, i32::MAX as f64),
        // Beyond f32 precision, within its range.
        DType::F64 => (-3.0e38 - 1e22, 2.5e38 + 1e22),
    };
    if [i, j, k] == [dims[0] / 2, dims[1] / 3, dims[2] - 1] {
        return lo;
    }
    if [i, j, k] == [dims[0] - 1, dims[1] / 2, dims[2] / 2] {
        return hi;
    }
    let v = support::field(i, j, k);
    // `+ 0.0` turns a rounded -0.0 into the integer 0 the store hands back.
    0.0 + match dtype {
        DType::U8 => (v * 255.0).round(),
        DType::U16 => (v * 65535.0).round(),
        DType::I16 => (v * 65535.0 - 32768.0).round(),
        // Non-integer values around zero, rounded to f32 so that they are exact.
        DType::F32 => ((v - 0.5) * 20000.0 + 0.1) as f32 as f64,
        DType::I8 => (v * 255.0 - 128.0).round(),
        // Above 2^24, where f32 rounds: the store keeps them exact.
        DType::U32 => (v * 4_294_967_295.0).round(),
        DType::I32 => (v * 4_294_967_295.0 - 2_147_483_648.0).round(),
        DType::F64 => (v - 0.5) * 20000.0 + 1e-9,
    }
}

/// Every known sample of `dims`, x fastest.
pub fn known_volume(dtype: DType, dims: [usize; 3]) -> Vec<f64> {
    let mut out = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                out.push(known_value(dtype, dims, i, j, k));
            }
        }
    }
    out
}

/// Encodes samples as `dtype` in byte order `endian`.
pub fn encode(dtype: DType, endian: Endian, values: &[f64]) -> Vec<u8> {
    let n = dtype.size();
    let mut out = vec![0u8; values.len() * n];
    for (c, &v) in out.chunks_exact_mut(n).zip(values) {
        dtype.encode_le(v, c);
        if endian == Endian::Big {
            c.reverse();
        }
    }
    out
}

/// An NRRD header (through the blank line) for `dims`, `dtype`, `endian`; `extra` holds the
/// encoding and data file lines.
fn nrrd_header(dims: [usize; 3], dtype: DType, endian: Endian, extra: &str) -> String {
    let type_name = match dtype {
        DType::U8 => "uchar",
        DType::U16 => "ushort",
        DType::I16 => "short",
        DType::F32 => "float",
        DType::I8 => "signed char",
        DType::U32 => "unsigned int",
        DType::I32 => "int",
        DType::F64 => "double",
    };
    let endian = if endian == Endian::Big {
        "big"
    } else {
        "little"
    };
    format!(
        "NRRD0004\n# written by tests/roundtrip.rs\ntype: {type_name}\ndimension: 3\n\
         sizes: {} {} {}\nspacings: {} {} {}\nendian: {endian}\n{extra}\n\n",
        dims[0], dims[1], dims[2], SPACING[0], SPACING[1], SPACING[2]
    )
}

/// A NIfTI-1 file: the 348-byte header (offsets from nifti1.h) in byte order `endian`, four
/// zero extension bytes, then the samples at vox_offset 352.
fn nifti_file(dims: [usize; 3], dtype: DType, endian: Endian, samples: &[u8]) -> Vec<u8> {
    let (datatype, bitpix) = match dtype {
        DType::U8 => (2, 8),
        DType::U16 => (512, 16),
        DType::I16 => (4, 16),
        DType::F32 => (16, 32),
        DType::I8 => (256, 8),
        DType::U32 => (768, 32),
        DType::I32 => (8, 32),
        DType::F64 => (64, 64),
    };
    let header = Nifti1 {
        dims: dims.map(|d| d as i16),
        datatype,
        bitpix,
        spacing: SPACING.map(|s| s as f32),
        big_endian: endian == Endian::Big,
        scaling: Some((1.0, 0.0)),
    };
    header.file(samples)
}

/// Writes `values` in `format` into the fresh directory `dir`; returns the file to open, the
/// options to open it with, and the spacing the store must report.
pub fn write_input(
    dir: &Path,
    format: Format,
    dtype: DType,
    dims: [usize; 3],
    values: &[f64],
) -> (PathBuf, InputOptions, [f64; 3]) {
    let header_opts = InputOptions::default();
    match format {
        Format::RawLittle | Format::RawBig => {
            let (endian, spacing) = match format {
                Format::RawLittle => (Endian::Little, Some(SPACING)),
                _ => (Endian::Big, None),
            };
            let path = support::write(dir, "volume.raw", &encode(dtype, endian, values));
            let opts = InputOptions {
                dims: Some(dims),
                dtype: Some(dtype),
                endian,
                spacing,
                ..InputOptions::default()
            };
            (path, opts, spacing.unwrap_or([1.0; 3]))
        }
        Format::NrrdAttachedRaw | Format::NrrdAttachedGzip => {
            let gz = matches!(format, Format::NrrdAttachedGzip);
            let endian = if gz { Endian::Big } else { Endian::Little };
            let encoding = if gz {
                "encoding: gzip"
            } else {
                "encoding: raw"
            };
            let mut bytes = nrrd_header(dims, dtype, endian, encoding).into_bytes();
            let samples = encode(dtype, endian, values);
            bytes.extend(if gz { gzip(&samples) } else { samples });
            (
                support::write(dir, "volume.nrrd", &bytes),
                header_opts,
                SPACING,
            )
        }
        Format::NrrdDetached => {
            let endian = Endian::Big;
            support::write(dir, "samples.bin", &encode(dtype, endian, values));
            let header = nrrd_header(dims, dtype, endian, "encoding: raw\ndata file: samples.bin");
            (
                support::write(dir, "volume.nhdr", header.as_bytes()),
                header_opts,
                SPACING,
            )
        }
        Format::NrrdDetachedMulti => {
            let endian = Endian::Little;
            let slice = dims[0] * dims[1];
            for (z, chunk) in values.chunks(slice).enumerate() {
                support::write(dir, &format!("s{z:02}.raw"), &encode(dtype, endian, chunk));
            }
            let files = format!("encoding: raw\ndata file: s%02d.raw 0 {} 1", dims[2] - 1);
            let header = nrrd_header(dims, dtype, endian, &files);
            (
                support::write(dir, "volume.nhdr", header.as_bytes()),
                header_opts,
                SPACING,
            )
        }
        Format::Nifti | Format::NiftiGzip => {
            let gz = matches!(format, Format::NiftiGzip);
            let endian = if gz { Endian::Big } else { Endian::Little };
            let file = nifti_file(dims, dtype, endian, &encode(dtype, endian, values));
            let path = if gz {
                support::write(dir, "volume.nii.gz", &gzip(&file))
            } else {
                support::write(dir, "volume.nii", &file)
            };
            (path, header_opts, SPACING)
        }
        Format::MetaImageZlib => {
            let type_name = match dtype {
                DType::U8 => "MET_UCHAR",
                DType::I8 => "MET_CHAR",
                DType::U16 => "MET_USHORT",
                DType::I16 => "MET_SHORT",
                DType::U32 => "MET_UINT",
                DType::I32 => "MET_INT",
                DType::F32 => "MET_FLOAT",
                DType::F64 => "MET_DOUBLE",
            };
            // The identity TransformMatrix in LPS: RAS negates x and y, the spacing stays.
            let mut bytes = format!(
                "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = True\n\
                 CompressedData = True\nTransformMatrix = 1 0 0 0 1 0 0 0 1\n\
                 ElementSpacing = {} {} {}\nDimSize = {} {} {}\nElementType = {type_name}\n\
                 ElementDataFile = LOCAL\n",
                SPACING[0], SPACING[1], SPACING[2], dims[0], dims[1], dims[2]
            )
            .into_bytes();
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
            z.write_all(&encode(dtype, Endian::Big, values)).unwrap();
            bytes.extend(z.finish().unwrap());
            (
                support::write(dir, "volume.mha", &bytes),
                header_opts,
                SPACING,
            )
        }
        Format::Vti => {
            let type_name = match dtype {
                DType::U8 => "UInt8",
                DType::I8 => "Int8",
                DType::U16 => "UInt16",
                DType::I16 => "Int16",
                DType::U32 => "UInt32",
                DType::I32 => "Int32",
                DType::F32 => "Float32",
                DType::F64 => "Float64",
            };
            let ext = format!("0 {} 0 {} 0 {}", dims[0] - 1, dims[1] - 1, dims[2] - 1);
            let mut bytes = format!(
                "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" \
                 byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<ImageData WholeExtent=\"{ext}\" \
                 Origin=\"0 0 0\" Spacing=\"{} {} {}\">\n<Piece Extent=\"{ext}\">\n<PointData>\n\
                 <DataArray type=\"{type_name}\" Name=\"v\" format=\"appended\" offset=\"0\"/>\n\
                 </PointData>\n</Piece>\n</ImageData>\n<AppendedData encoding=\"raw\">\n_",
                SPACING[0], SPACING[1], SPACING[2]
            )
            .into_bytes();
            let samples = encode(dtype, Endian::Little, values);
            bytes.extend((samples.len() as u64).to_le_bytes());
            bytes.extend(samples);
            bytes.extend(b"\n</AppendedData>\n</VTKFile>\n");
            (
                support::write(dir, "volume.vti", &bytes),
                header_opts,
                SPACING,
            )
        }
        Format::Tiff => {
            use tiff::encoder::{colortype as c, TiffEncoder};
            let mut out = std::io::Cursor::new(Vec::new());
            let mut enc = TiffEncoder::new(&mut out).unwrap();
            let (w, h) = (dims[0] as u32, dims[1] as u32);
            for page in values.chunks(dims[0] * dims[1]) {
                let r = match dtype {
                    DType::U8 => enc.write_image::<c::Gray8>(
                        w,
                        h,
                        &page.iter().map(|&v| v as u8).collect::<Vec<_>>(),
                    ),
                    DType::I8 => enc.write_image::<c::GrayI8>(
                        w,
                        h,
                        &page.iter().map(|&v| v as i8).collect::<Vec<_>>(),
                    ),
                    DType::U16 => enc.write_image::<c::Gray16>(
                        w,
                        h,
                        &page.iter().map(|&v| v as u16).collect::<Vec<_>>(),
                    ),
                    DType::I16 => enc.write_image::<c::GrayI16>(
                        w,
                        h,
                        &page.iter().map(|&v| v as i16).collect::<Vec<_>>(),
                    ),
                    DType::U32 => enc.write_image::<c::Gray32>(
                        w,
                        h,
                        &page.iter().map(|&v| v as u32).collect::<Vec<_>>(),
                    ),
                    DType::I32 => enc.write_image::<c::GrayI32>(
                        w,
                        h,
                        &page.iter().map(|&v| v as i32).collect::<Vec<_>>(),
                    ),
                    DType::F32 => enc.write_image::<c::Gray32Float>(
                        w,
                        h,
                        &page.iter().map(|&v| v as f32).collect::<Vec<_>>(),
                    ),
                    DType::F64 => enc.write_image::<c::Gray64Float>(w, h, page),
                };
                r.unwrap();
            }
            let opts = InputOptions {
                spacing: Some(SPACING),
                ..InputOptions::default()
            };
            (
                support::write(dir, "volume.tif", out.get_ref()),
                opts,
                SPACING,
            )
        }
    }
}
