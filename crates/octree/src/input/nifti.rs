//! The NIfTI-1 reader (`.nii`, `.nii.gz`): the header through the `nifti` crate, the samples
//! streamed from `vox_offset` (never through the crate's whole-volume API).
//!
//! Samples are the raw stored values: `scl_slope` and `scl_inter` are not applied (a
//! transfer function can be written for the stored values directly).
//!
//! The axis matrix `A` follows the three methods of the NIfTI-1 standard (`nifti1.h`): the
//! sform's 3x3 part when `sform_code > 0`, else the qform (quaternion, `pixdim` and `qfac`)
//! when `qform_code > 0`, else `diag(|pixdim[1..=3]|)`. NIfTI's world frame is already RAS.

use super::stream::{SegmentLayout, SegmentStream};
use super::{check_header_agrees, InputOptions, SliceSource, VolumeInfo};
use crate::{Axes, DType, Endian, Error, Result};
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
    /// The axis matrix `A` and the origin (RAS), from the sform, the qform or pixdim.
    pub axes: Axes,
    /// Where `A` came from: `"sform"`, `"qform"` or `"pixdim"`.
    pub axes_from: &'static str,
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
    let dtype = nifti_dtype(header.datatype).map_err(bad)?;
    let (axes, axes_from) = nifti_axes(&header).map_err(bad)?;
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
        axes,
        axes_from,
        endian,
        vox_offset: offset as u64,
    })
}

/// The sample type of NIfTI-1 datatype `code` (`DT_*` in nifti1.h), refusing the types
/// przsweep cannot store.
fn nifti_dtype(code: i16) -> std::result::Result<DType, String> {
    let name = match code {
        2 => "u8",
        4 => "i16",
        8 => "i32",
        16 => "f32",
        64 => "f64",
        256 => "i8",
        512 => "u16",
        768 => "u32",
        1024 => "i64",
        1280 => "u64",
        1 => "binary",
        32 => "complex64",
        128 => "rgb24",
        1536 => "float128",
        1792 => "complex128",
        2048 => "complex256",
        2304 => "rgba32",
        _ => return Err(format!("datatype {code} is not a NIfTI-1 type")),
    };
    let supported: Vec<String> = DType::ALL.iter().map(|d| d.name().to_string()).collect();
    DType::parse(name).ok_or_else(|| {
        format!(
            "datatype {code} ({name}) is not supported (supported: {})",
            supported.join(", ")
        )
    })
}

/// `|pixdim[1 + axis]|`, refusing zero and non-finite values.
fn pixdim(header: &NiftiHeader, axis: usize) -> std::result::Result<f64, String> {
    let p = header.pixdim[axis + 1];
    if !p.is_finite() || p == 0.0 {
        return Err(format!(
            "pixdim[{}] is {p}: must be finite and non-zero",
            axis + 1
        ));
    }
    Ok(p.abs() as f64)
}

/// The rotation matrix of the unit quaternion `(a, b, c, d)` whose `b, c, d` the qform
/// stores, as columns: the formula of nifti1.h ("METHOD 2") and `nifti_quatern_to_mat44`,
/// `a = sqrt(1 - b^2 - c^2 - d^2)`, or, when that is below 1e-7, `(b, c, d)` normalised
/// and `a = 0` (a 180 degree rotation).
pub fn quaternion_rotation(b: f64, c: f64, d: f64) -> [[f64; 3]; 3] {
    let rest = 1.0 - (b * b + c * c + d * d);
    let (a, b, c, d) = if rest < 1e-7 {
        let n = (b * b + c * c + d * d).sqrt();
        (0.0, b / n, c / n, d / n)
    } else {
        (rest.sqrt(), b, c, d)
    };
    // Rows of R (nifti1.h):
    //   [ a*a+b*b-c*c-d*d   2*b*c-2*a*d       2*b*d+2*a*c     ]
    //   [ 2*b*c+2*a*d       a*a+c*c-b*b-d*d   2*c*d-2*a*b     ]
    //   [ 2*b*d-2*a*c       2*c*d+2*a*b       a*a+d*d-c*c-b*b ]
    let rows = [
        [
            a * a + b * b - c * c - d * d,
            2.0 * (b * c - a * d),
            2.0 * (b * d + a * c),
        ],
        [
            2.0 * (b * c + a * d),
            a * a + c * c - b * b - d * d,
            2.0 * (c * d - a * b),
        ],
        [
            2.0 * (b * d - a * c),
            2.0 * (c * d + a * b),
            a * a + d * d - c * c - b * b,
        ],
    ];
    std::array::from_fn(|col| std::array::from_fn(|row| rows[row][col]))
}

/// The axis matrix and origin of a header (the three methods of nifti1.h), checked with
/// [`Axes::check`], and which method gave it.
fn nifti_axes(header: &NiftiHeader) -> std::result::Result<(Axes, &'static str), String> {
    let (axes, from) = if header.sform_code > 0 {
        // METHOD 3: x = srow_x . (i, j, k, 1), and so on: column a of A is entry a of each row.
        let rows = [header.srow_x, header.srow_y, header.srow_z].map(|r| r.map(f64::from));
        let cols = std::array::from_fn(|a| [rows[0][a], rows[1][a], rows[2][a]]);
        let origin = [rows[0][3], rows[1][3], rows[2][3]];
        (Axes::from_cols(cols).with_origin(origin), "sform")
    } else if header.qform_code > 0 {
        // METHOD 2: (x, y, z) = R (pixdim[1] i, pixdim[2] j, qfac pixdim[3] k) + qoffset,
        // qfac = pixdim[0] (-1 or 1; 0 is taken as 1).
        let [b, c, d] = [header.quatern_b, header.quatern_c, header.quatern_d].map(f64::from);
        let rotation = quaternion_rotation(b, c, d);
        let qfac = if header.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let scale = [
            pixdim(header, 0)?,
            pixdim(header, 1)?,
            qfac * pixdim(header, 2)?,
        ];
        // Adding 0 turns the -0 of a zero entry times qfac = -1 into +0 (printed as 0).
        let cols = std::array::from_fn(|a| rotation[a].map(|v| v * scale[a] + 0.0));
        let origin = [header.quatern_x, header.quatern_y, header.quatern_z].map(f64::from);
        (Axes::from_cols(cols).with_origin(origin), "qform")
    } else {
        // METHOD 1 (ANALYZE 7.5): x = pixdim[1] i, and so on.
        let spacing = [pixdim(header, 0)?, pixdim(header, 1)?, pixdim(header, 2)?];
        (Axes::diagonal(spacing), "pixdim")
    };
    axes.check()
        .map_err(|e| format!("the {from} axis matrix {:?} {e}", axes.rows()))?;
    Ok((axes, from))
}

/// Opens a `.nii` or `.nii.gz` file (gzip when the name ends in `.gz`).
/// `opts.spacing` replaces the header's axis matrix; dims and dtype, if given, must agree.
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
        // Its sform (code 1) is the identity with the origin at (-31, -16, -16).
        let want = Axes::diagonal([1.0; 3]).with_origin([-31.0, -16.0, -16.0]);
        assert_eq!(src.info().axes, want);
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
        bad[70..72].copy_from_slice(&1024i16.to_le_bytes());
        assert!(parse_nifti_header(&bad, p)
            .unwrap_err()
            .message
            .contains("datatype 1024"));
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

    /// A little-endian u8 header of dims 2x2x2 with pixdim (qfac, 0.5, 2, 3) and the given
    /// qform and sform; `srow` are the sform's three rows.
    fn oriented(
        qfac: f32,
        qform: Option<([f32; 3], [f32; 3])>,
        srow: Option<[[f32; 4]; 3]>,
    ) -> Vec<u8> {
        let mut h = nifti_file([2, 2, 2], DType::U8, Endian::Little, &[]);
        let mut put = |at: usize, v: f32| h[at..at + 4].copy_from_slice(&v.to_le_bytes());
        put(76, qfac);
        put(80, 0.5);
        if let Some((bcd, offset)) = qform {
            for (n, v) in bcd.into_iter().chain(offset).enumerate() {
                put(256 + 4 * n, v); // quatern_b, c, d, qoffset_x, y, z
            }
        }
        if let Some(rows) = srow {
            for (n, v) in rows.into_iter().flatten().enumerate() {
                put(280 + 4 * n, v); // srow_x, srow_y, srow_z
            }
        }
        let codes = [qform.is_some() as i16, srow.is_some() as i16];
        h[252..254].copy_from_slice(&codes[0].to_le_bytes());
        h[254..256].copy_from_slice(&codes[1].to_le_bytes());
        h
    }

    fn axes_of(bytes: &[u8]) -> (Axes, &'static str) {
        let h = parse_nifti_header(&bytes[..348], Path::new("o.nii")).unwrap();
        (h.axes, h.axes_from)
    }

    fn close(a: &Axes, b: &Axes) -> bool {
        let d = a.cols.iter().chain([&a.origin]).flatten();
        let e = b.cols.iter().chain([&b.origin]).flatten();
        d.zip(e).all(|(x, y)| (x - y).abs() < 1e-6)
    }

    #[test]
    fn sform_then_qform_then_pixdim() {
        // No codes: diag(|pixdim|) (nifti1.h method 1).
        let (a, from) = axes_of(&oriented(1.0, None, None));
        assert_eq!((a, from), (Axes::diagonal([0.5, 2.0, 3.0]), "pixdim"));
        // sform (method 3): A is its 3x3 part, the origin its 4th column; it wins over a qform.
        let rows = [
            [0.0, -2.0, 0.0, 10.0],
            [0.5, 0.0, 0.3, -20.0],
            [0.0, 0.0, 3.0, 5.5],
        ];
        let q = Some(([0.0, 0.0, 1.0], [1.0, 2.0, 3.0]));
        for qform in [None, q] {
            let (a, from) = axes_of(&oriented(-1.0, qform, Some(rows)));
            let cols = [[0.0, 0.5, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.3, 3.0]];
            let want = Axes::from_cols(cols).with_origin([10.0, -20.0, 5.5]);
            assert!(close(&a, &want) && from == "sform", "{a:?}");
        }
    }

    #[test]
    fn qform_quaternions() {
        let h = std::f32::consts::FRAC_1_SQRT_2;
        // (b, c, d, qfac, expected columns before pixdim scaling).
        let cases = [
            // Identity: b = c = d = 0, a = 1.
            (
                [0.0, 0.0, 0.0],
                1.0,
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            ),
            // qfac = -1 negates the third column (the k axis).
            (
                [0.0, 0.0, 0.0],
                -1.0,
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
            ),
            // qfac = 0 is taken as 1.
            (
                [0.0, 0.0, 0.0],
                0.0,
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            ),
            // 90 degrees about z: a = cos 45, d = sin 45; i goes to +y, j to -x.
            (
                [0.0, 0.0, h],
                1.0,
                [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            ),
            (
                [0.0, 0.0, h],
                -1.0,
                [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]],
            ),
            // 90 degrees about x: j goes to +z, k to -y.
            (
                [h, 0.0, 0.0],
                1.0,
                [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
            ),
            // 180 degrees about y (a = 0, the special case): i to -x, k to -z.
            (
                [0.0, 1.0, 0.0],
                1.0,
                [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
            ),
        ];
        for (bcd, qfac, rotation) in cases {
            let (a, from) = axes_of(&oriented(qfac, Some((bcd, [7.0, -8.0, 9.5])), None));
            let scale = [0.5, 2.0, 3.0];
            let cols = std::array::from_fn(|c| rotation[c].map(|v: f64| v * scale[c]));
            let want = Axes::from_cols(cols).with_origin([7.0, -8.0, 9.5]);
            assert!(close(&a, &want) && from == "qform", "{bcd:?} {qfac}: {a:?}");
        }
        // A rotation keeps lengths and orthogonality for any unit quaternion.
        let r = quaternion_rotation(0.3, -0.5, 0.1);
        let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((dot(r[i], r[j]) - want).abs() < 1e-12);
            }
        }
        assert!((Axes::from_cols(r).determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn singular_or_non_finite_axes_are_refused() {
        let p = Path::new("s.nii");
        let flat = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 0.0],
        ];
        let msg = parse_nifti_header(&oriented(1.0, None, Some(flat))[..348], p).unwrap_err();
        assert!(
            msg.message.contains("the sform axis matrix") && msg.message.contains("singular"),
            "{msg}"
        );
        let nan = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, f32::NAN, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        let msg = parse_nifti_header(&oriented(1.0, None, Some(nan))[..348], p).unwrap_err();
        assert!(msg.message.contains("non-finite"), "{msg}");
        let msg = parse_nifti_header(
            &oriented(1.0, Some(([f32::NAN, 0.0, 0.0], [0.0; 3])), None)[..348],
            p,
        )
        .unwrap_err();
        assert!(msg.message.contains("the qform axis matrix"), "{msg}");
        let huge = [
            [1e35, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        let msg = parse_nifti_header(&oriented(1.0, None, Some(huge))[..348], p).unwrap_err();
        assert!(msg.message.contains("outside [1e-30, 1e30]"), "{msg}");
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
                proptest::prop_assert_eq!(h.axes.check(), Ok(()));
            }
        }
    }
}
