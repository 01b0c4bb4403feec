//! Tests of the NIfTI reader and its header parser on hand-written NIfTI-1 files: round trips,
//! the fuel volume, the axis methods and hostile headers.

use super::*;
use crate::input::nifti_header::{quaternion_rotation, NIFTI1_HEADER_BYTES};
use crate::input::parse_nifti_header;
use crate::input::tests::{nifti_file, nifti_round_trips, read_all};
use crate::{DType, Endian};
use std::path::PathBuf;

#[test]
fn hand_written_nii_and_nii_gz_round_trip() {
    nifti_round_trips(nifti_file, open_nifti, |_, _| {});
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
    bad[0..4].copy_from_slice(&349i32.to_le_bytes());
    assert!(parse_nifti_header(&bad, p)
        .unwrap_err()
        .message()
        .contains("sizeof_hdr is 349"));
    // sizeof_hdr 540 is NIfTI-2, whose header is longer.
    bad[0..4].copy_from_slice(&540i32.to_le_bytes());
    let msg = parse_nifti_header(&bad, p).unwrap_err().message();
    assert!(msg.contains("352 bytes, expected 540 (NIfTI-2)"), "{msg}");
    let mut bad = good.clone();
    bad[72..74].copy_from_slice(&16i16.to_le_bytes());
    let msg = parse_nifti_header(&bad, p).unwrap_err().message();
    assert!(msg.contains("bitpix is 16"), "{msg}");
    for dim0 in [0i16, 9, -3, 5000] {
        let mut bad = good.clone();
        bad[40..42].copy_from_slice(&dim0.to_le_bytes());
        let msg = parse_nifti_header(&bad, p).unwrap_err().message();
        let named =
            msg.contains(&format!("dim[0] is {dim0}")) || msg.contains(&format!("dim is [{dim0}]"));
        assert!(named && !msg.contains("sizeof_hdr"), "{msg}");
    }
    let mut bad = good.clone();
    bad[70..72].copy_from_slice(&1024i16.to_le_bytes());
    assert!(parse_nifti_header(&bad, p)
        .unwrap_err()
        .message()
        .contains("datatype 1024"));
    let mut bad = good.clone();
    bad[80..84].copy_from_slice(&0f32.to_le_bytes());
    assert!(parse_nifti_header(&bad, p)
        .unwrap_err()
        .message()
        .contains("pixdim[1]"));
    let mut bad = good.clone();
    bad[40..42].copy_from_slice(&4i16.to_le_bytes());
    bad[48..50].copy_from_slice(&5i16.to_le_bytes());
    assert!(parse_nifti_header(&bad, p)
        .unwrap_err()
        .message()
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
        .message()
        .contains("magic"));
    assert!(parse_nifti_header(&good[..100], p)
        .unwrap_err()
        .message()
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
    let h = parse_nifti_header(&bytes[..NIFTI1_HEADER_BYTES], Path::new("o.nii")).unwrap();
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
        msg.message().contains("the sform axis matrix") && msg.message().contains("singular"),
        "{msg}"
    );
    let nan = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, f32::NAN, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ];
    let msg = parse_nifti_header(&oriented(1.0, None, Some(nan))[..348], p).unwrap_err();
    assert!(msg.message().contains("non-finite"), "{msg}");
    let msg = parse_nifti_header(
        &oriented(1.0, Some(([f32::NAN, 0.0, 0.0], [0.0; 3])), None)[..348],
        p,
    )
    .unwrap_err();
    assert!(msg.message().contains("the qform axis matrix"), "{msg}");
    let huge = [
        [1e35, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ];
    let msg = parse_nifti_header(&oriented(1.0, None, Some(huge))[..348], p).unwrap_err();
    assert!(msg.message().contains("outside [1e-30, 1e30]"), "{msg}");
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

#[test]
fn refusals_name_the_header_field() {
    let p = Path::new("h.nii");
    let mut bad = nifti_file([2, 2, 2], DType::U8, Endian::Little, &[]);
    bad[70..72].copy_from_slice(&32i16.to_le_bytes()); // datatype complex64
    let e = parse_nifti_header(&bad[..348], p).unwrap_err();
    assert!(matches!(e, crate::Error::Unsupported { .. }), "{e:?}");
    assert!(e
        .to_string()
        .starts_with("h.nii: bad NIfTI header: datatype 32 (complex64)"));
    bad[70..72].copy_from_slice(&3i16.to_le_bytes());
    let e = parse_nifti_header(&bad[..348], p).unwrap_err();
    assert!(
        matches!(&e, crate::Error::BadHeader { field, .. } if field == "datatype"),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "h.nii: bad NIfTI header: datatype 3 is not a NIfTI type"
    );
}
