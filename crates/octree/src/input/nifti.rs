//! The NIfTI-1 reader (`.nii`, `.nii.gz`): the header through the `nifti` crate, the samples
//! streamed from `vox_offset` (never through the crate's whole-volume API).
//!
//! Samples are the raw stored values: `scl_slope` and `scl_inter` are not applied (a
//! transfer function can be written for the stored values directly).

use super::stream::{SegmentLayout, SegmentStream};
use super::{check_header_agrees, InputOptions, SliceSource, VolumeInfo};
use crate::{DType, Endian, Error, Result};
use flate2::read::MultiGzDecoder;
use nifti::{NiftiError, NiftiHeader};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

/// Bytes in a NIfTI-1 header (`sizeof_hdr`).
pub const NIFTI1_HEADER_BYTES: usize = 348;

/// What a NIfTI-1 header says, restricted to what przsweep reads.
#[derive(Debug, Clone, PartialEq)]
pub struct NiftiVolumeHeader {
    /// Samples per axis from `dim[1..=3]`.
    pub dims: [usize; 3],
    /// Sample type from `datatype`.
    pub dtype: DType,
    /// `|pixdim[1..=3]|`.
    pub spacing: [f64; 3],
    /// Byte order of the header, and so of the samples.
    pub endian: Endian,
    /// Offset of the first sample in the (decompressed) file.
    pub vox_offset: u64,
}

/// Parses and checks a NIfTI-1 header from its first 348 bytes; `path` names it in errors.
pub fn parse_nifti_header(bytes: &[u8], path: &Path) -> Result<NiftiVolumeHeader> {
    let bad = |msg: String| Error::new(path, format!("bad NIfTI-1 header: {msg}"));
    let header = NiftiHeader::from_reader(bytes).map_err(|e| match e {
        NiftiError::InvalidFormat => bad("magic is not \"n+1\" (not a NIfTI-1 file)".into()),
        NiftiError::Io(_) => bad(format!(
            "it is {} bytes, expected {NIFTI1_HEADER_BYTES}",
            bytes.len()
        )),
        other => bad(other.to_string()),
    })?;
    if header.sizeof_hdr != NIFTI1_HEADER_BYTES as i32 {
        // The crate takes the byte order from dim[0] (1..=7 in the right order): a bad dim[0]
        // makes it read a good sizeof_hdr byte-swapped, so name dim[0] in that case.
        let raw =
            |order: fn([u8; 4]) -> i32| bytes.get(..4).map(|b| order([b[0], b[1], b[2], b[3]]));
        let little = raw(i32::from_le_bytes) == Some(NIFTI1_HEADER_BYTES as i32);
        let big = raw(i32::from_be_bytes) == Some(NIFTI1_HEADER_BYTES as i32);
        if let (true, Some(d)) = (little || big, bytes.get(40..42)) {
            let dim0 = if little {
                i16::from_le_bytes([d[0], d[1]])
            } else {
                i16::from_be_bytes([d[0], d[1]])
            };
            return Err(bad(format!(
                "dim[0] is {dim0}: expected 3 (a volume) or 4 (with one time point)"
            )));
        }
        let note = if header.sizeof_hdr == 540 {
            " (NIfTI-2 is not supported)"
        } else {
            ""
        };
        return Err(bad(format!(
            "sizeof_hdr is {}, expected {NIFTI1_HEADER_BYTES}{note}",
            header.sizeof_hdr
        )));
    }
    if &header.magic != b"n+1\0" {
        return Err(bad(
            "magic \"ni1\": a separate .hdr/.img pair is not supported".into(),
        ));
    }
    // `dim` holds signed 16-bit values; the crate reads them as u16.
    let dim: Vec<i64> = header.dim.iter().map(|&d| d as i16 as i64).collect();
    let rank = dim[0];
    if !(3..=7).contains(&rank) || dim[4..=rank as usize].iter().any(|&d| d != 1) {
        return Err(bad(format!(
            "dim is {:?}: expected a 3-D volume (or 4-D with one time point)",
            &dim[..(rank.clamp(0, 7) as usize + 1)]
        )));
    }
    let mut dims = [0usize; 3];
    for (axis, slot) in dims.iter_mut().enumerate() {
        let d = dim[axis + 1];
        *slot = usize::try_from(d)
            .ok()
            .filter(|&d| d > 0)
            .ok_or_else(|| bad(format!("dim[{}] is {d}: must be positive", axis + 1)))?;
    }
    let dtype = match header.datatype {
        2 => DType::U8,
        512 => DType::U16,
        4 => DType::I16,
        16 => DType::F32,
        code => {
            return Err(bad(format!(
                "datatype {code} is not supported (supported: 2 uint8, 512 uint16, 4 int16, 16 float32)"
            )))
        }
    };
    let mut spacing = [0.0; 3];
    for (axis, slot) in spacing.iter_mut().enumerate() {
        let p = header.pixdim[axis + 1];
        if !p.is_finite() || p == 0.0 {
            return Err(bad(format!(
                "pixdim[{}] is {p}: must be finite and non-zero",
                axis + 1
            )));
        }
        *slot = p.abs() as f64;
    }
    let offset = header.vox_offset;
    if !offset.is_finite()
        || offset < NIFTI1_HEADER_BYTES as f32
        || offset.fract() != 0.0
        || offset > 1e15
    {
        return Err(bad(format!(
            "vox_offset is {offset}: expected a whole number >= 348"
        )));
    }
    let endian = match header.endianness {
        nifti::Endianness::Little => Endian::Little,
        nifti::Endianness::Big => Endian::Big,
    };
    Ok(NiftiVolumeHeader {
        dims,
        dtype,
        spacing,
        endian,
        vox_offset: offset as u64,
    })
}

/// Opens a `.nii` or `.nii.gz` file (gzip when the name ends in `.gz`).
/// `opts.spacing` overrides the header's spacing; dims and dtype, if given, must agree.
pub fn open_nifti(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let gzip = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    let file = File::open(path).map_err(|e| Error::io(path, "opening", e))?;
    let reader: Box<dyn Read> = if gzip {
        Box::new(MultiGzDecoder::new(BufReader::new(file)))
    } else {
        Box::new(BufReader::new(file))
    };
    let mut bytes = Vec::with_capacity(NIFTI1_HEADER_BYTES);
    reader
        .take(NIFTI1_HEADER_BYTES as u64)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, "reading the header", e))?;
    let header = parse_nifti_header(&bytes, path)?;
    let info = VolumeInfo {
        path: path.to_path_buf(),
        dims: header.dims,
        dtype: header.dtype,
        axes: crate::Axes::diagonal(opts.spacing.unwrap_or(header.spacing)),
    };
    check_header_agrees(opts, &info)?;
    info.check_dims()?;
    let layout = SegmentLayout {
        start: 0,
        line_skip: 0,
        byte_skip: header.vox_offset,
        gzip,
        // check_dims proved that this product fits.
        len: (info.slice_bytes() * info.dims[2]) as u64,
    };
    SegmentStream::one_file(info, header.endian, layout, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::tests::{expected_samples, gzip, nifti_file, read_all, sample_bytes};
    use std::path::PathBuf;

    #[test]
    fn hand_written_nii_and_nii_gz_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        for dims in [[5, 4, 3], [37, 50, 23]] {
            for dtype in DType::ALL {
                for endian in [Endian::Little, Endian::Big] {
                    let values = expected_samples(dtype, dims);
                    let file =
                        nifti_file(dims, dtype, endian, &sample_bytes(dtype, endian, &values));
                    let tag = format!("{dtype}_{endian:?}_{}", dims[0]);
                    let plain = dir.path().join(format!("{tag}.nii"));
                    let packed = dir.path().join(format!("{tag}.nii.gz"));
                    std::fs::write(&plain, &file).unwrap();
                    std::fs::write(&packed, gzip(&file)).unwrap();
                    for path in [plain, packed] {
                        let mut src = open_nifti(&path, &InputOptions::default()).unwrap();
                        assert_eq!(src.info().dims, dims);
                        assert_eq!(src.info().dtype, dtype);
                        assert_eq!(src.info().axes, crate::Axes::diagonal([0.5, 2.0, 3.0]));
                        assert_eq!(
                            read_all(src.as_mut()).unwrap(),
                            values,
                            "{}",
                            path.display()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn real_fuel_nii_gz() {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testdata/fuel.nii.gz");
        let mut src = open_nifti(&path, &InputOptions::default()).unwrap();
        assert_eq!(src.info().dims, [64, 33, 32]);
        assert_eq!(src.info().dtype, DType::U8);
        let streamed = read_all(src.as_mut()).unwrap();
        // Decompress the whole file and take the samples at vox_offset (header byte 108).
        let mut whole = Vec::new();
        MultiGzDecoder::new(File::open(&path).unwrap())
            .read_to_end(&mut whole)
            .unwrap();
        let offset = f32::from_le_bytes(whole[108..112].try_into().unwrap()) as usize;
        let direct: Vec<f32> = whole[offset..offset + 64 * 33 * 32]
            .iter()
            .map(|&b| b as f32)
            .collect();
        assert_eq!(streamed, direct);
    }

    #[test]
    fn header_checks() {
        let p = Path::new("h.nii");
        let good = nifti_file([2, 2, 2], DType::U8, Endian::Little, &[]);
        assert!(parse_nifti_header(&good[..348], p).is_ok());
        let mut bad = good.clone();
        bad[0..4].copy_from_slice(&540i32.to_le_bytes());
        assert!(parse_nifti_header(&bad, p)
            .unwrap_err()
            .message
            .contains("sizeof_hdr is 540"));
        for dim0 in [0i16, 9, -3, 5000] {
            let mut bad = good.clone();
            bad[40..42].copy_from_slice(&dim0.to_le_bytes());
            let msg = parse_nifti_header(&bad, p).unwrap_err().message;
            let named = msg.contains(&format!("dim[0] is {dim0}"))
                || msg.contains(&format!("dim is [{dim0}]"));
            assert!(named && !msg.contains("sizeof_hdr"), "{msg}");
        }
        let mut bad = good.clone();
        bad[70..72].copy_from_slice(&64i16.to_le_bytes());
        assert!(parse_nifti_header(&bad, p)
            .unwrap_err()
            .message
            .contains("datatype 64"));
        let mut bad = good.clone();
        bad[80..84].copy_from_slice(&0f32.to_le_bytes());
        assert!(parse_nifti_header(&bad, p)
            .unwrap_err()
            .message
            .contains("pixdim[1]"));
        let mut bad = good.clone();
        bad[40..42].copy_from_slice(&4i16.to_le_bytes());
        bad[48..50].copy_from_slice(&5i16.to_le_bytes());
        assert!(parse_nifti_header(&bad, p)
            .unwrap_err()
            .message
            .contains("dim is"));
        bad[48..50].copy_from_slice(&1i16.to_le_bytes());
        assert!(
            parse_nifti_header(&bad, p).is_ok(),
            "4-D with one time point is a volume"
        );
        let mut bad = good.clone();
        bad[344..348].copy_from_slice(b"xyz\0");
        assert!(parse_nifti_header(&bad, p)
            .unwrap_err()
            .message
            .contains("magic"));
        assert!(parse_nifti_header(&good[..100], p)
            .unwrap_err()
            .message
            .contains("100 bytes"));
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..400)) {
            let _ = parse_nifti_header(&bytes, Path::new("p.nii"));
        }

        #[test]
        fn mutated_headers_never_panic(edits in proptest::collection::vec((0usize..348, proptest::num::u8::ANY), 1..8)) {
            let mut bytes = nifti_file([3, 4, 5], DType::I16, Endian::Big, &[]);
            for (at, b) in edits {
                bytes[at] = b;
            }
            if let Ok(h) = parse_nifti_header(&bytes[..348], Path::new("p.nii")) {
                proptest::prop_assert!(h.dims.iter().all(|&d| d > 0));
                proptest::prop_assert!(h.spacing.iter().all(|s| s.is_finite() && *s > 0.0));
            }
        }
    }
}
