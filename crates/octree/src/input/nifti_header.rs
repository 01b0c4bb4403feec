//! NIfTI-1 and NIfTI-2 headers, parsed from their bytes and checked field by field: the
//! 348-byte NIfTI-1 header (`nifti1.h`) and the 540-byte NIfTI-2 header (`nifti2.h`: the
//! same fields, dims and offsets as i64, pixdim, scaling and the affines as f64), in
//! either byte order (told by `sizeof_hdr`), single-file (`n+1`, `n+2`) or header/image
//! pair (`ni1`, `ni2`).
//!
//! The axis matrix `A` follows the three methods of the standard: the sform's 3x3 part when
//! `sform_code > 0`, else the qform (quaternion, `pixdim` and `qfac`) when
//! `qform_code > 0`, else `diag(|pixdim[1..=3]|)`. NIfTI's world frame is already RAS.

use crate::{Axes, DType, Endian, Error, Result};
use std::path::Path;

/// Bytes in a NIfTI-1 header (`sizeof_hdr`).
pub const NIFTI1_HEADER_BYTES: usize = 348;

/// Bytes in a NIfTI-2 header (`sizeof_hdr`).
pub const NIFTI2_HEADER_BYTES: usize = 540;

/// The NIfTI-2 magic after its first three bytes (`nifti2.h`: `\0\r\n\032\n`), which a
/// text-mode transfer would damage.
const NIFTI2_MAGIC_TAIL: &[u8; 5] = b"\0\r\n\x1a\n";

/// What a NIfTI header says, restricted to what przsweep reads.
#[derive(Debug, Clone, PartialEq)]
pub struct NiftiVolumeHeader {
    /// 1 (NIfTI-1) or 2 (NIfTI-2).
    pub version: u8,
    /// Whether the magic is `ni1`/`ni2`: the samples are in a separate `.img` file.
    pub pair: bool,
    /// Samples per axis from `dim[1..=3]`.
    pub dims: [usize; 3],
    /// Sample type from `datatype` (the stored values).
    pub dtype: DType,
    /// The axis matrix `A` and the origin (RAS), from the sform, the qform or pixdim.
    pub axes: Axes,
    /// Where `A` came from: `"sform"`, `"qform"` or `"pixdim"`.
    pub axes_from: &'static str,
    /// Byte order of the header, and so of the samples.
    pub endian: Endian,
    /// Offset of the first sample in the (decompressed) data file.
    pub vox_offset: u64,
    /// `(scl_slope, scl_inter)` when the header asks for scaling (slope neither 0 nor NaN,
    /// and not the identity `(1, 0)`): physical value = slope * stored + inter.
    pub scaling: Option<(f64, f64)>,
}

/// Reads the header's numbers at byte offsets, in its byte order.
struct Fields<'a> {
    bytes: &'a [u8],
    big: bool,
}

impl Fields<'_> {
    fn raw<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut b: [u8; N] = self.bytes[at..at + N].try_into().expect("N bytes");
        if self.big {
            b.reverse();
        }
        b
    }
    fn i16(&self, at: usize) -> i64 {
        i16::from_le_bytes(self.raw(at)) as i64
    }
    fn i32(&self, at: usize) -> i64 {
        i32::from_le_bytes(self.raw(at)) as i64
    }
    fn i64(&self, at: usize) -> i64 {
        i64::from_le_bytes(self.raw(at))
    }
    fn f32(&self, at: usize) -> f64 {
        f32::from_le_bytes(self.raw(at)) as f64
    }
    fn f64(&self, at: usize) -> f64 {
        f64::from_le_bytes(self.raw(at))
    }
}

/// The fields przsweep uses, at the offsets of one header version, widened to i64 and f64.
struct RawHeader {
    dim: [i64; 8],
    datatype: i64,
    bitpix: i64,
    pixdim: [f64; 8],
    vox_offset: f64,
    scl_slope: f64,
    scl_inter: f64,
    qform_code: i64,
    sform_code: i64,
    /// quatern_b, c, d, qoffset_x, y, z.
    quatern: [f64; 6],
    /// srow_x, srow_y, srow_z.
    srow: [[f64; 4]; 3],
}

impl RawHeader {
    /// NIfTI-1 offsets (`nifti1.h`).
    fn v1(f: &Fields) -> RawHeader {
        RawHeader {
            dim: std::array::from_fn(|n| f.i16(40 + 2 * n)),
            datatype: f.i16(70),
            bitpix: f.i16(72),
            pixdim: std::array::from_fn(|n| f.f32(76 + 4 * n)),
            vox_offset: f.f32(108),
            scl_slope: f.f32(112),
            scl_inter: f.f32(116),
            qform_code: f.i16(252),
            sform_code: f.i16(254),
            quatern: std::array::from_fn(|n| f.f32(256 + 4 * n)),
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f.f32(280 + 16 * r + 4 * c))),
        }
    }

    /// NIfTI-2 offsets (`nifti2.h`).
    fn v2(f: &Fields) -> RawHeader {
        RawHeader {
            dim: std::array::from_fn(|n| f.i64(16 + 8 * n)),
            datatype: f.i16(12),
            bitpix: f.i16(14),
            pixdim: std::array::from_fn(|n| f.f64(104 + 8 * n)),
            vox_offset: f.i64(168) as f64,
            scl_slope: f.f64(176),
            scl_inter: f.f64(184),
            qform_code: f.i32(344),
            sform_code: f.i32(348),
            quatern: std::array::from_fn(|n| f.f64(352 + 8 * n)),
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f.f64(400 + 32 * r + 8 * c))),
        }
    }
}

/// A [`Error::BadHeader`] about the header field `field` of `path`, printed
/// `PATH: bad NIfTI header: MESSAGE`.
fn bad(path: &Path, field: &str, message: String) -> Error {
    Error::header(path, field, format!("bad NIfTI header: {message}"))
}

/// Shows header bytes as text for a message (printable ASCII, others escaped).
fn shown(bytes: &[u8]) -> String {
    bytes.escape_ascii().to_string()
}

/// Parses and checks a NIfTI-1 or NIfTI-2 header from its first bytes (at least 348 or
/// 540); `path` names it in errors.
pub fn parse_nifti_header(bytes: &[u8], path: &Path) -> Result<NiftiVolumeHeader> {
    let expected =
        format!("expected {NIFTI1_HEADER_BYTES} (NIfTI-1) or {NIFTI2_HEADER_BYTES} (NIfTI-2)");
    let Some(first) = bytes.get(..4) else {
        return Err(bad(
            path,
            "sizeof_hdr",
            format!("it is {} bytes, {expected}", bytes.len()),
        ));
    };
    let first: [u8; 4] = first.try_into().expect("4 bytes");
    // sizeof_hdr tells the version and the byte order (as nifti1_io does).
    let (size, big) = [false, true]
        .into_iter()
        .find_map(|big| {
            let v = if big {
                i32::from_be_bytes(first)
            } else {
                i32::from_le_bytes(first)
            };
            [NIFTI1_HEADER_BYTES, NIFTI2_HEADER_BYTES]
                .into_iter()
                .find(|&s| v == s as i32)
                .map(|s| (s, big))
        })
        .ok_or_else(|| {
            bad(
                path,
                "sizeof_hdr",
                format!(
                    "sizeof_hdr is {}: {expected} (not a NIfTI file)",
                    i32::from_le_bytes(first)
                ),
            )
        })?;
    let version = if size == NIFTI1_HEADER_BYTES { 1 } else { 2 };
    if bytes.len() < size {
        return Err(bad(
            path,
            "sizeof_hdr",
            format!(
                "it is {} bytes, expected {size} (NIfTI-{version})",
                bytes.len()
            ),
        ));
    }
    let f = Fields { bytes, big };
    let (raw, pair) = if version == 1 {
        let pair = match &bytes[344..348] {
            b"n+1\0" => false,
            b"ni1\0" => true,
            other => {
                return Err(bad(
                    path,
                    "magic",
                    format!(
                        "magic is \"{}\", expected \"n+1\" or \"ni1\" (not a NIfTI-1 file)",
                        shown(other)
                    ),
                ))
            }
        };
        (RawHeader::v1(&f), pair)
    } else {
        let magic = &bytes[4..12];
        let pair = match &magic[..3] {
            b"n+2" => false,
            b"ni2" => true,
            _ => {
                return Err(bad(
                    path,
                    "magic",
                    format!(
                        "magic is \"{}\", expected \"n+2\" or \"ni2\" (not a NIfTI-2 file)",
                        shown(magic)
                    ),
                ))
            }
        };
        if &magic[3..] != NIFTI2_MAGIC_TAIL {
            return Err(bad(
                path,
                "magic",
                format!(
                    "magic is \"{}\", expected \"{}\" (damaged by a text-mode transfer?)",
                    shown(magic),
                    shown(&[&magic[..3], &NIFTI2_MAGIC_TAIL[..]].concat())
                ),
            ));
        }
        (RawHeader::v2(&f), pair)
    };
    let dims = volume_dims(&raw.dim, path)?;
    let dtype = nifti_dtype(raw.datatype, path)?;
    if raw.bitpix != 0 && raw.bitpix != 8 * dtype.size() as i64 {
        return Err(bad(
            path,
            "bitpix",
            format!(
                "bitpix is {} but datatype {} ({dtype}) has {} bits",
                raw.bitpix,
                raw.datatype,
                8 * dtype.size()
            ),
        ));
    }
    let (axes, axes_from) = nifti_axes(&raw, path)?;
    // A single file's samples follow the header; a pair's start anywhere in the .img file.
    let least = if pair { 0 } else { size };
    let offset = raw.vox_offset;
    if !offset.is_finite() || offset < least as f64 || offset.fract() != 0.0 || offset > 1e15 {
        return Err(bad(
            path,
            "vox_offset",
            format!("vox_offset is {offset}: expected a whole number >= {least}"),
        ));
    }
    Ok(NiftiVolumeHeader {
        version,
        pair,
        dims,
        dtype,
        axes,
        axes_from,
        endian: if big { Endian::Big } else { Endian::Little },
        vox_offset: offset as u64,
        scaling: scaling(raw.scl_slope, raw.scl_inter, path)?,
    })
}

/// `(scl_slope, scl_inter)` as the standard reads them: a slope of 0 means "no scaling"
/// (nifti1.h: "If the scl_slope field is nonzero, then each voxel value in the dataset
/// should be scaled as y = scl_slope * x + scl_inter"); NaN is taken the same way, as
/// nibabel and nifti1_io do. An infinite slope, or a non-finite intercept with a slope,
/// is refused. The identity `(1, 0)` is no scaling.
fn scaling(slope: f64, inter: f64, path: &Path) -> Result<Option<(f64, f64)>> {
    if slope == 0.0 || slope.is_nan() {
        return Ok(None);
    }
    if slope.is_infinite() {
        return Err(bad(
            path,
            "scl_slope",
            format!("scl_slope is {slope}: must be finite"),
        ));
    }
    if !inter.is_finite() {
        return Err(bad(
            path,
            "scl_inter",
            format!("scl_inter is {inter} with scl_slope {slope}: must be finite"),
        ));
    }
    Ok((slope, inter).ne(&(1.0, 0.0)).then_some((slope, inter)))
}

/// The three dims of a 3-D volume (or a 4-D one with one time point): `dim[0]` is the rank,
/// `dim[1..=3]` must be positive and every further used dim 1.
fn volume_dims(dim: &[i64; 8], path: &Path) -> Result<[usize; 3]> {
    let rank = dim[0];
    if !(3..=7).contains(&rank) {
        return Err(bad(
            path,
            "dim",
            format!("dim[0] is {rank}: expected 3 (a volume) or 4 (with one time point)"),
        ));
    }
    if dim[4..=rank as usize].iter().any(|&d| d != 1) {
        return Err(bad(
            path,
            "dim",
            format!(
                "dim is {:?}: expected a 3-D volume (or 4-D with one time point)",
                &dim[..=rank as usize]
            ),
        ));
    }
    let mut dims = [0usize; 3];
    for (axis, slot) in dims.iter_mut().enumerate() {
        let d = dim[axis + 1];
        *slot = usize::try_from(d).ok().filter(|&d| d > 0).ok_or_else(|| {
            bad(
                path,
                "dim",
                format!("dim[{}] is {d}: must be positive", axis + 1),
            )
        })?;
    }
    Ok(dims)
}

/// The sample type of NIfTI datatype `code` (`DT_*` in nifti1.h), refusing the types
/// przsweep cannot store.
fn nifti_dtype(code: i64, path: &Path) -> Result<DType> {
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
        _ => {
            return Err(bad(
                path,
                "datatype",
                format!("datatype {code} is not a NIfTI type"),
            ))
        }
    };
    let supported: Vec<String> = DType::ALL.iter().map(|d| d.name().to_string()).collect();
    DType::parse(name).ok_or_else(|| {
        Error::unsupported(
            path,
            format!(
                "bad NIfTI header: datatype {code} ({name}) is not supported (supported: {})",
                supported.join(", ")
            ),
        )
    })
}

/// `|pixdim[1 + axis]|`, refusing zero and non-finite values.
fn pixdim(raw: &RawHeader, axis: usize, path: &Path) -> Result<f64> {
    let p = raw.pixdim[axis + 1];
    if !p.is_finite() || p == 0.0 {
        return Err(bad(
            path,
            "pixdim",
            format!("pixdim[{}] is {p}: must be finite and non-zero", axis + 1),
        ));
    }
    Ok(p.abs())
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
fn nifti_axes(raw: &RawHeader, path: &Path) -> Result<(Axes, &'static str)> {
    let (axes, from) = if raw.sform_code > 0 {
        // METHOD 3: x = srow_x . (i, j, k, 1), and so on: column a of A is entry a of each row.
        let rows = raw.srow;
        let cols = std::array::from_fn(|a| [rows[0][a], rows[1][a], rows[2][a]]);
        let origin = [rows[0][3], rows[1][3], rows[2][3]];
        (Axes::from_cols(cols).with_origin(origin), "sform")
    } else if raw.qform_code > 0 {
        // METHOD 2: (x, y, z) = R (pixdim[1] i, pixdim[2] j, qfac pixdim[3] k) + qoffset,
        // qfac = pixdim[0] (-1 or 1; 0 is taken as 1).
        let [b, c, d, ox, oy, oz] = raw.quatern;
        let rotation = quaternion_rotation(b, c, d);
        let qfac = if raw.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let scale = [
            pixdim(raw, 0, path)?,
            pixdim(raw, 1, path)?,
            qfac * pixdim(raw, 2, path)?,
        ];
        // Adding 0 turns the -0 of a zero entry times qfac = -1 into +0 (printed as 0).
        let cols = std::array::from_fn(|a| rotation[a].map(|v| v * scale[a] + 0.0));
        (Axes::from_cols(cols).with_origin([ox, oy, oz]), "qform")
    } else {
        // METHOD 1 (ANALYZE 7.5): x = pixdim[1] i, and so on.
        let spacing = [
            pixdim(raw, 0, path)?,
            pixdim(raw, 1, path)?,
            pixdim(raw, 2, path)?,
        ];
        (Axes::diagonal(spacing), "pixdim")
    };
    axes.check().map_err(|e| {
        bad(
            path,
            from,
            format!("the {from} axis matrix {:?} {e}", axes.rows()),
        )
    })?;
    Ok((axes, from))
}
