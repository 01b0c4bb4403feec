//! Small input files: writing bytes, gzip, FIFOs, and one NIfTI-1 header builder (field
//! offsets from nifti1.h) for every test that needs a `.nii`.

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    p
}

/// gzip of `bytes` (fast level).
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// Makes a FIFO at `path`.
pub fn mkfifo(path: &Path) {
    use std::os::unix::ffi::OsStrExt as _;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: mkfifo reads a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
}

/// The NIfTI-1 header fields the tests choose; the rest are zero (no sform or qform, so the
/// spacings give the axes).
#[derive(Clone, Copy, Debug)]
pub struct Nifti1 {
    /// `dim[1..=3]` (`dim[0]` is 3, `dim[4..]` are 1).
    pub dims: [i16; 3],
    /// `datatype` (2 is DT_UNSIGNED_CHAR, 4 DT_SIGNED_SHORT, ...).
    pub datatype: i16,
    /// `bitpix`, bits per sample.
    pub bitpix: i16,
    /// `pixdim[1..=3]` (`pixdim[0]` and the rest are 1).
    pub spacing: [f32; 3],
    /// Every field in big-endian byte order, else little-endian.
    pub big_endian: bool,
    /// `scl_slope` and `scl_inter`, when set (else both zero: no scaling).
    pub scaling: Option<(f32, f32)>,
}

impl Nifti1 {
    /// A little-endian u8 volume of `dims`, unit spacing, no scaling.
    pub fn u8(dims: [i16; 3]) -> Nifti1 {
        Nifti1 {
            dims,
            datatype: 2,
            bitpix: 8,
            spacing: [1.0; 3],
            big_endian: false,
            scaling: None,
        }
    }

    /// The 348-byte header and four zero extension bytes (`vox_offset` 352, magic `n+1`).
    pub fn header(&self) -> Vec<u8> {
        let big = self.big_endian;
        let i16b = |v: i16| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let f32b = |v: f32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let mut h = vec![0u8; 352];
        let sizeof_hdr = if big {
            348i32.to_be_bytes()
        } else {
            348i32.to_le_bytes()
        };
        h[0..4].copy_from_slice(&sizeof_hdr);
        let [x, y, z] = self.dims;
        for (n, d) in [3, x, y, z, 1, 1, 1, 1].into_iter().enumerate() {
            h[40 + 2 * n..42 + 2 * n].copy_from_slice(&i16b(d));
        }
        h[70..72].copy_from_slice(&i16b(self.datatype));
        h[72..74].copy_from_slice(&i16b(self.bitpix));
        let [sx, sy, sz] = self.spacing;
        for (n, p) in [1.0, sx, sy, sz, 1.0, 1.0, 1.0, 1.0]
            .into_iter()
            .enumerate()
        {
            h[76 + 4 * n..80 + 4 * n].copy_from_slice(&f32b(p));
        }
        h[108..112].copy_from_slice(&f32b(352.0));
        if let Some((slope, inter)) = self.scaling {
            h[112..116].copy_from_slice(&f32b(slope));
            h[116..120].copy_from_slice(&f32b(inter));
        }
        h[344..348].copy_from_slice(b"n+1\0");
        h
    }

    /// A whole single-file `.nii`: [`Nifti1::header`], then `data`.
    pub fn file(&self, data: &[u8]) -> Vec<u8> {
        let mut h = self.header();
        h.extend_from_slice(data);
        h
    }
}
