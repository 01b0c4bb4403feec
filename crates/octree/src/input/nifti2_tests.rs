//! Tests of the NIfTI reader on hand-written NIfTI-2 files, `.hdr`/`.img` pairs and
//! `scl_slope`/`scl_inter` scaling, with their hostile cases.

use super::*;
use crate::input::tests::{
    expected_samples, gzip, nifti_datatype, nifti_file, nifti_round_trips, read_all, sample_bytes,
};
use crate::input::{open, parse_nifti_header};
use crate::{DType, Endian};

fn close(a: &Axes, b: &Axes) -> bool {
    let d = a.cols.iter().chain([&a.origin]).flatten();
    let e = b.cols.iter().chain([&b.origin]).flatten();
    d.zip(e).all(|(x, y)| (x - y).abs() < 1e-6)
}

/// Writes `v` at `at` in `endian` order.
fn put(h: &mut [u8], at: usize, endian: Endian, v: &[u8]) {
    let mut b = v.to_vec();
    if endian == Endian::Big {
        b.reverse();
    }
    h[at..at + b.len()].copy_from_slice(&b);
}

/// A NIfTI-2 file written by hand (field offsets from nifti2.h): the 540-byte header, four
/// zero extension bytes, then `samples` at vox_offset 544; pixdim is (1, 0.5, 2, 3), no
/// qform or sform, no scaling.
fn nifti2_file(dims: [usize; 3], dtype: DType, endian: Endian, samples: &[u8]) -> Vec<u8> {
    let mut h = vec![0u8; 544];
    put(&mut h, 0, endian, &540i32.to_le_bytes());
    h[4..12].copy_from_slice(b"n+2\0\r\n\x1a\n");
    put(&mut h, 12, endian, &nifti_datatype(dtype).to_le_bytes());
    put(&mut h, 14, endian, &(8 * dtype.size() as i16).to_le_bytes());
    for (n, d) in [3, dims[0], dims[1], dims[2], 1, 1, 1, 1]
        .into_iter()
        .enumerate()
    {
        put(&mut h, 16 + 8 * n, endian, &(d as i64).to_le_bytes());
    }
    for (n, p) in [1.0f64, 0.5, 2.0, 3.0, 1.0, 1.0, 1.0, 1.0]
        .into_iter()
        .enumerate()
    {
        put(&mut h, 104 + 8 * n, endian, &p.to_le_bytes());
    }
    put(&mut h, 168, endian, &544i64.to_le_bytes());
    h.extend_from_slice(samples);
    h
}

/// Sets a header's `scl_slope` and `scl_inter` (NIfTI-1 f32 at 112, NIfTI-2 f64 at 176).
fn set_scaling(h: &mut [u8], version: u8, endian: Endian, slope: f64, inter: f64) {
    if version == 1 {
        put(h, 112, endian, &(slope as f32).to_le_bytes());
        put(h, 116, endian, &(inter as f32).to_le_bytes());
    } else {
        put(h, 176, endian, &slope.to_le_bytes());
        put(h, 184, endian, &inter.to_le_bytes());
    }
}

/// Makes a single-file header a pair's: magic `ni1`/`ni2` and vox_offset 0. Returns the
/// header bytes (without the samples).
fn as_pair_header(file: &[u8], version: u8, endian: Endian) -> Vec<u8> {
    let mut h = file.to_vec();
    if version == 1 {
        h.truncate(352);
        h[344..348].copy_from_slice(b"ni1\0");
        put(&mut h, 108, endian, &0f32.to_le_bytes());
    } else {
        h.truncate(544);
        h[4..7].copy_from_slice(b"ni2");
        put(&mut h, 168, endian, &0i64.to_le_bytes());
    }
    h
}

#[test]
fn hand_written_nifti2_round_trips_in_both_byte_orders() {
    nifti_round_trips(nifti2_file, open, |file, path| {
        let h = parse_nifti_header(file, path).unwrap();
        assert_eq!((h.version, h.pair, h.vox_offset), (2, false, 544));
    });
}

#[test]
fn nifti2_sform_and_qform_are_read_as_f64() {
    let mut h = nifti2_file([2, 2, 2], DType::U8, Endian::Big, &[]);
    // A sform whose entries f32 cannot hold exactly.
    let rows = [
        [0.1f64, 0.0, 0.0, 1.0 / 3.0],
        [0.0, 0.2, 0.0, -7.25],
        [0.0, 0.0, 0.3, 1e-9],
    ];
    for (n, v) in rows.into_iter().flatten().enumerate() {
        put(&mut h, 400 + 8 * n, Endian::Big, &v.to_le_bytes());
    }
    put(&mut h, 348, Endian::Big, &2i32.to_le_bytes()); // sform_code
    let a = parse_nifti_header(&h, Path::new("s.nii")).unwrap();
    let want = Axes::diagonal([0.1, 0.2, 0.3]).with_origin([1.0 / 3.0, -7.25, 1e-9]);
    assert_eq!((a.axes, a.axes_from), (want, "sform"));
    // The qform: 90 degrees about z (i goes to +y, j to -x), qfac -1.
    let mut h = nifti2_file([2, 2, 2], DType::U8, Endian::Little, &[]);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    for (n, v) in [0.0, 0.0, s, 4.0, 5.0, 6.0].into_iter().enumerate() {
        put(&mut h, 352 + 8 * n, Endian::Little, &v.to_le_bytes());
    }
    put(&mut h, 104, Endian::Little, &(-1f64).to_le_bytes()); // qfac
    put(&mut h, 344, Endian::Little, &1i32.to_le_bytes()); // qform_code
    let a = parse_nifti_header(&h, Path::new("q.nii")).unwrap();
    let want = Axes::from_cols([[0.0, 0.5, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, -3.0]])
        .with_origin([4.0, 5.0, 6.0]);
    assert!(
        close(&a.axes, &want) && a.axes_from == "qform",
        "{:?}",
        a.axes
    );
}

#[test]
fn hdr_img_pairs_are_opened_by_either_name() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [6, 5, 4];
    for version in [1u8, 2] {
        for endian in [Endian::Little, Endian::Big] {
            for gz in [false, true] {
                let dtype = DType::I16;
                let values = expected_samples(dtype, dims);
                let samples = sample_bytes(dtype, endian, &values);
                let file = if version == 1 {
                    nifti_file(dims, dtype, endian, &samples)
                } else {
                    nifti2_file(dims, dtype, endian, &samples)
                };
                let header = as_pair_header(&file, version, endian);
                let ext = if gz { ".gz" } else { "" };
                let stem = format!("v{version}{endian:?}{gz}");
                let hdr = dir.path().join(format!("{stem}.hdr{ext}"));
                let img = dir.path().join(format!("{stem}.img{ext}"));
                let pack = |b: &[u8]| if gz { gzip(b) } else { b.to_vec() };
                std::fs::write(&hdr, pack(&header)).unwrap();
                std::fs::write(&img, pack(&samples)).unwrap();
                for path in [&hdr, &img] {
                    let mut src = open(path, &InputOptions::default()).unwrap();
                    assert_eq!(src.info().path, hdr);
                    assert_eq!(src.files(), vec![hdr.clone(), img.clone()]);
                    assert_eq!((src.info().dims, src.info().dtype), (dims, dtype));
                    assert_eq!(read_all(src.as_mut()).unwrap(), values, "{stem}");
                }
            }
        }
    }
    // A missing image, an image of the wrong size, and magics that disagree with the names.
    let values = expected_samples(DType::U8, dims);
    let samples = sample_bytes(DType::U8, Endian::Little, &values);
    let file = nifti_file(dims, DType::U8, Endian::Little, &samples);
    let header = as_pair_header(&file, 1, Endian::Little);
    let hdr = dir.path().join("lone.hdr");
    std::fs::write(&hdr, &header).unwrap();
    let e = open(&hdr, &InputOptions::default()).err().unwrap();
    assert!(e.message().contains("lone.img, lone.img.gz"), "{e}");
    std::fs::write(dir.path().join("lone.img"), &samples[1..]).unwrap();
    let e = open(&hdr, &InputOptions::default()).err().unwrap();
    assert!(
        e.to_string().contains("lone.img") && e.message().contains("truncated"),
        "{e}"
    );
    let nii = dir.path().join("pair-magic.nii");
    std::fs::write(&nii, &header).unwrap();
    let e = open(&nii, &InputOptions::default()).err().unwrap();
    assert!(
        e.message()
            .contains("magic \"ni1\" says the samples are in a separate"),
        "{e}"
    );
    let single = dir.path().join("single.hdr");
    std::fs::write(&single, &file).unwrap();
    std::fs::write(dir.path().join("single.img"), &samples).unwrap();
    let e = open(&single, &InputOptions::default()).err().unwrap();
    assert!(
        e.message()
            .contains("magic \"n+1\" says the samples follow"),
        "{e}"
    );
}

#[test]
fn scl_slope_and_inter_give_physical_values_in_the_smallest_exact_type() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [7, 6, 5];
    // (stored type, slope, inter, the type of the result).
    let cases = [
        (DType::U8, 2.0, -10.0, DType::I16),
        (DType::U8, 100.0, 0.0, DType::U16),
        (DType::I8, 1.0, 128.0, DType::U8),
        (DType::U16, 1.0, -1024.0, DType::I32),
        (DType::I16, -1.0, 0.0, DType::I32),
        (DType::U8, 0.5, 0.0, DType::F32),
        (DType::I16, 0.25, -3.5, DType::F32),
        (DType::I32, 1.0, 1.0, DType::F64),
        (DType::U32, 3.0, 0.0, DType::F64),
        (DType::F32, 2.0, 1.0, DType::F32),
        (DType::F64, -2.0, 1e-3, DType::F64),
        // No scaling: slope 0 or NaN (whatever the intercept), or the identity.
        (DType::U8, 0.0, 5.0, DType::U8),
        (DType::U8, f64::NAN, 5.0, DType::U8),
        (DType::I16, 1.0, 0.0, DType::I16),
    ];
    for version in [1u8, 2] {
        for (n, &(dtype, slope, inter, want_type)) in cases.iter().enumerate() {
            let endian = if n % 2 == 0 {
                Endian::Little
            } else {
                Endian::Big
            };
            let values = expected_samples(dtype, dims);
            let samples = sample_bytes(dtype, endian, &values);
            let mut file = if version == 1 {
                nifti_file(dims, dtype, endian, &samples)
            } else {
                nifti2_file(dims, dtype, endian, &samples)
            };
            set_scaling(&mut file, version, endian, slope, inter);
            let path = dir.path().join(format!("s{version}_{n}.nii"));
            std::fs::write(&path, &file).unwrap();
            let mut src = open(&path, &InputOptions::default()).unwrap();
            let info = src.info().clone();
            assert_eq!(
                info.dtype, want_type,
                "{dtype} * {slope} + {inter} (v{version})"
            );
            let got = read_all(src.as_mut()).unwrap();
            let applies = slope != 0.0 && !slope.is_nan();
            // NIfTI-1 stores the slope and intercept as f32.
            let (s, b) = match (applies, version) {
                (false, _) => (1.0, 0.0),
                (true, 1) => (slope as f32 as f64, inter as f32 as f64),
                (true, _) => (slope, inter),
            };
            let want: Vec<f32> = values.iter().map(|&v| (s * v as f64 + b) as f32).collect();
            assert_eq!(got, want, "{dtype} * {slope} + {inter} (v{version})");
            // --stored-values keeps the stored ones.
            let opts = InputOptions {
                stored_values: true,
                ..InputOptions::default()
            };
            let mut src = open(&path, &opts).unwrap();
            assert_eq!(src.info().dtype, dtype);
            assert_eq!(read_all(src.as_mut()).unwrap(), values);
        }
    }
}

#[test]
fn bad_scaling_and_overflowing_results_are_refused() {
    let p = Path::new("b.nii");
    for version in [1u8, 2] {
        let file = |slope: f64, inter: f64| {
            let mut f = if version == 1 {
                nifti_file([2, 2, 2], DType::F32, Endian::Little, &[0u8; 32])
            } else {
                nifti2_file([2, 2, 2], DType::F32, Endian::Little, &[0u8; 32])
            };
            set_scaling(&mut f, version, Endian::Little, slope, inter);
            f
        };
        let msg = parse_nifti_header(&file(f64::INFINITY, 0.0), p)
            .unwrap_err()
            .message();
        assert!(msg.contains("scl_slope is inf"), "{msg}");
        let msg = parse_nifti_header(&file(2.0, f64::NAN), p)
            .unwrap_err()
            .message();
        assert!(msg.contains("scl_inter is NaN"), "{msg}");
        // An intercept that is not finite does not matter without a slope.
        assert_eq!(
            parse_nifti_header(&file(0.0, f64::NAN), p).unwrap().scaling,
            None
        );
        // f32 samples times a slope beyond the f32 range: the sample is named.
        let dir = tempfile::tempdir().unwrap();
        let mut f = file(1e30, 0.0);
        let at = f.len() - 32 + 4 * 3;
        f[at..at + 4].copy_from_slice(&1e10f32.to_le_bytes());
        let path = dir.path().join("big.nii");
        std::fs::write(&path, &f).unwrap();
        let mut src = open(&path, &InputOptions::default()).unwrap();
        let e = read_all(src.as_mut()).unwrap_err();
        assert!(e.message().contains("sample (1, 1, 0) is inf"), "{e}");
    }
}

#[test]
fn nifti2_header_checks() {
    let p = Path::new("h2.nii");
    let good = nifti2_file([2, 3, 4], DType::U16, Endian::Little, &[]);
    assert!(parse_nifti_header(&good, p).is_ok());
    let msg = |edit: &dyn Fn(&mut Vec<u8>)| {
        let mut b = good.clone();
        edit(&mut b);
        parse_nifti_header(&b, p).unwrap_err().message()
    };
    let set_i64 =
        |at: usize, v: i64| move |b: &mut Vec<u8>| b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    assert!(msg(&set_i64(24, -2)).contains("dim[1] is -2"));
    assert!(msg(&set_i64(40, 0)).contains("dim[3] is 0"));
    assert!(msg(&set_i64(16, 8)).contains("dim[0] is 8"));
    assert!(msg(&set_i64(168, 100)).contains("vox_offset is 100: expected a whole number >= 540"));
    assert!(msg(&set_i64(168, i64::MAX)).contains("vox_offset"));
    let m = msg(&|b| b[8] = b'\n');
    assert!(m.contains("text-mode"), "{m}");
    let m = msg(&|b| b[4..7].copy_from_slice(b"n+1"));
    assert!(m.contains("not a NIfTI-2 file"), "{m}");
    let m = msg(&|b| b[14..16].copy_from_slice(&8i16.to_le_bytes()));
    assert!(
        m.contains("bitpix is 8 but datatype 512 (u16) has 16 bits"),
        "{m}"
    );
    let m = msg(&|b| b[112..120].copy_from_slice(&f64::NAN.to_le_bytes()));
    assert!(m.contains("pixdim[1] is NaN"), "{m}");
    let m = msg(&|b| b.truncate(539));
    assert!(m.contains("539 bytes, expected 540"), "{m}");
    // A dim beyond what any file holds passes the header and is refused by the size check.
    let mut huge = good.clone();
    huge[24..32].copy_from_slice(&(1i64 << 40).to_le_bytes());
    assert!(parse_nifti_header(&huge, p).is_ok());
}

proptest::proptest! {
    #[test]
    fn mutated_nifti2_headers_never_panic(edits in proptest::collection::vec((0usize..540, proptest::num::u8::ANY), 1..8)) {
        let mut bytes = nifti2_file([3, 4, 5], DType::I16, Endian::Big, &[]);
        for (at, b) in edits {
            bytes[at] = b;
        }
        if let Ok(h) = parse_nifti_header(&bytes, Path::new("p.nii")) {
            proptest::prop_assert!(h.dims.iter().all(|&d| d > 0));
            proptest::prop_assert_eq!(h.axes.check(), Ok(()));
        }
    }
}
