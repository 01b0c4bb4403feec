//! Tests of the DICOM reader on real files: the headsq CT series (shuffled file names,
//! reversed InstanceNumber) against the NRRD it was made from, pydicom's test files in every
//! transfer syntax, and the multi-frame RT dose grid.

use super::*;
use crate::input::tests::read_all;
use crate::input::{open, open_nrrd};

fn testdata(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testdata")
        .join(rel)
}

#[test]
fn headsq_series_equals_the_nrrd_after_the_rescale() {
    let dir = testdata("dicom/headsq-series");
    let mut series = open(&dir, &InputOptions::default()).unwrap();
    let mut nrrd = open_nrrd(&testdata("headsq/quarter.nhdr"), &InputOptions::default()).unwrap();
    let (s, n) = (series.info().clone(), nrrd.info().clone());
    assert_eq!(s.dims, [64, 64, 93]);
    // The smallest type holding stored - 1024 for the stored values present (all >= 0).
    assert_eq!(s.dtype, DType::U16);
    // LPS to RAS: the series' axis matrix is the NRRD's with x and y negated.
    assert_eq!(
        s.axes.cols,
        [[-3.2, 0.0, 0.0], [0.0, -3.2, 0.0], [0.0, 0.0, 1.5]]
    );
    assert_eq!(
        n.axes.cols,
        [[3.2, 0.0, 0.0], [0.0, 3.2, 0.0], [0.0, 0.0, 1.5]]
    );
    assert_eq!(s.axes.orientation_code(), "LPS");
    let a = read_all(series.as_mut()).unwrap();
    let b = read_all(nrrd.as_mut()).unwrap();
    assert_eq!(a.len(), b.len());
    assert!(a == b, "the series and the NRRD differ");
    // --stored-values: the stored u16 samples, 1024 above the rescaled ones.
    let opts = InputOptions {
        stored_values: true,
        ..InputOptions::default()
    };
    let mut stored = open(&dir, &opts).unwrap();
    assert_eq!(stored.info().dtype, DType::U16);
    let c = read_all(stored.as_mut()).unwrap();
    assert!(c.iter().zip(&b).all(|(s, v)| *s == v + 1024.0));
}

#[test]
fn every_decodable_transfer_syntax_gives_the_same_samples() {
    let reference = |name: &str| {
        let p = testdata(&format!("dicom/pydicom-test-files/{name}"));
        let obj = open_file(&p).unwrap();
        let px = obj.decode_pixel_data().unwrap();
        px.frame_data(0).unwrap().to_vec()
    };
    let want = reference("MR_small.dcm");
    for name in [
        "MR_small_implicit.dcm",
        "MR_small_bigendian.dcm",
        "MR_small_RLE.dcm",
        "MR_small_jp2klossless.dcm",
        #[cfg(feature = "jpeg-ls")]
        "MR_small_jpeg_ls_lossless.dcm",
    ] {
        assert_eq!(reference(name), want, "{name}");
    }
}

#[test]
fn a_single_slice_and_12_bit_jpeg_are_refused() {
    let p = testdata("dicom/pydicom-test-files/MR_small.dcm");
    let e = open(&p, &InputOptions::default()).err().unwrap();
    assert!(e.message().contains("single plane"), "{e}");
    // 12-bit extended JPEG: jpeg-decoder reads 8-bit (baseline) and lossless JPEG only; it is
    // refused naming the file and the transfer syntax.
    let frame_of = |name: &str| {
        let p = testdata(&format!("dicom/pydicom-test-files/{name}"));
        let src = DicomSource {
            info: VolumeInfo {
                path: p.clone(),
                dims: [0, 0, 1],
                dtype: DType::U16,
                axes: Axes::default(),
            },
            attrs: read_attrs(&p).unwrap(),
            planes: Planes::Files(vec![p.clone()]),
            rescale: vec![(1.0, 0.0)],
            next_z: 0,
        };
        let mut src = src;
        src.info.dims = [src.attrs.cols, src.attrs.rows, 1];
        src.with_plane(0, |_, _| {})
    };
    // 12-bit extended JPEG: jpeg-decoder reads 8-bit (baseline) and lossless JPEG only.
    // Without the `jpeg-ls` feature JPEG-LS is refused the same way.
    #[cfg(not(feature = "jpeg-ls"))]
    {
        let e = frame_of("MR_small_jpeg_ls_lossless.dcm").unwrap_err();
        assert!(
            e.message()
                .contains("1.2.840.10008.1.2.4.80, JPEG-LS lossless"),
            "{e}"
        );
    }
    let e = frame_of("JPEG-lossy.dcm").unwrap_err();
    assert!(
        e.message()
            .contains("1.2.840.10008.1.2.4.51, JPEG extended (12-bit): not supported")
            && e.message().contains("SamplePrecision(12)"),
        "{e}"
    );
}

#[test]
fn our_rle_decoder_agrees_with_dicom_rs_on_16_bit_samples() {
    let p = testdata("dicom/pydicom-test-files/MR_small_RLE.dcm");
    let obj = open_file(&p).unwrap();
    let want = obj
        .decode_pixel_data()
        .unwrap()
        .frame_data(0)
        .unwrap()
        .to_vec();
    let fragment = obj
        .element(tags::PIXEL_DATA)
        .unwrap()
        .value()
        .fragments()
        .unwrap()[0]
        .clone();
    let got = crate::input::dicom_rle::decode_rle_frame(
        &fragment,
        64 * 64,
        2,
        Path::new("rle.dcm"),
        "frame 0",
    )
    .unwrap();
    assert_eq!(got, want);
    assert!(got.iter().any(|&b| b != 0));
}

#[test]
fn rt_dose_multi_frame_with_grid_frame_offsets() {
    for name in ["rtdose.dcm", "rtdose_rle.dcm"] {
        let p = testdata(&format!("dicom/pydicom-test-files/{name}"));
        let mut src = open(&p, &InputOptions::default()).unwrap();
        let info = src.info().clone();
        assert_eq!(info.dims, [10, 10, 15]);
        // 32-bit stored values times DoseGridScaling 1e-6.
        assert_eq!(info.dtype, DType::F64);
        assert_eq!(info.axes.cols[2], [0.0, 0.0, 5.0]);
        assert_eq!(info.axes.cols[0], [-10.0, 0.0, 0.0]);
        let got = read_all(src.as_mut()).unwrap();
        // The same frames decoded directly from the uncompressed file, scaled by hand.
        let obj = open_file(testdata("dicom/pydicom-test-files/rtdose.dcm")).unwrap();
        let px = obj.decode_pixel_data().unwrap();
        let raw = px.data();
        let want: Vec<f32> = raw
            .chunks_exact(4)
            .map(|c| (u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64 * 1e-6) as f32)
            .collect();
        assert_eq!(got, want, "{name}");
        assert!(got.iter().any(|&v| v > 0.0));
    }
}

/// Copies the headsq series into a fresh directory, leaving out the files `skip` names.
fn series_copy(skip: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for e in std::fs::read_dir(testdata("dicom/headsq-series")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if !skip.contains(&name.as_str()) {
            std::fs::copy(&p, dir.path().join(name)).unwrap();
        }
    }
    dir
}

#[test]
fn several_series_a_missing_slice_and_colour_are_refused() {
    // A second series (an MR slice) in the directory: both named, --series picks one.
    let dir = series_copy(&[]);
    std::fs::copy(
        testdata("dicom/pydicom-test-files/MR_small.dcm"),
        dir.path().join("zz_other.dcm"),
    )
    .unwrap();
    std::fs::write(dir.path().join("README.txt"), "not DICOM").unwrap();
    let e = open(dir.path(), &InputOptions::default()).err().unwrap();
    assert!(e.message().contains("2 series in the directory"), "{e}");
    assert!(e.message().contains("pick one with --series UID"), "{e}");
    assert!(
        e.message().contains("(93 files)") && e.message().contains("(1 files)"),
        "{e}"
    );
    let uid = read_attrs(&testdata("dicom/headsq-series/IM0000.dcm"))
        .unwrap()
        .series;
    let opts = InputOptions {
        series: Some(uid),
        ..InputOptions::default()
    };
    let src = open(dir.path(), &opts).unwrap();
    assert_eq!(src.info().dims, [64, 64, 93]);
    // A slice taken out of the middle of the stack (not the first or last by position).
    let mut by_z: Vec<(f64, String)> = std::fs::read_dir(testdata("dicom/headsq-series"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            let z = read_attrs(&p).unwrap().position.unwrap()[2];
            (z, p.file_name().unwrap().to_string_lossy().to_string())
        })
        .collect();
    by_z.sort_by(|a, b| a.0.total_cmp(&b.0));
    let dir = series_copy(&[by_z[40].1.as_str()]);
    let e = open(dir.path(), &InputOptions::default()).err().unwrap();
    assert!(
        e.message()
            .contains("a slice is missing between positions 58.5000 and 61.5000"),
        "{e}"
    );
    assert_eq!(e.path(), dir.path());
}

#[test]
fn stored_values_mask_and_sign_extend_bits_stored() {
    let mut a = read_attrs(&testdata("dicom/headsq-series/IM0000.dcm")).unwrap();
    a.bits_stored = 12;
    a.signed = true;
    let raw: Vec<u8> = [0x0FFFu16, 0x0800, 0xF001, 0x07FF]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let got: Vec<f64> = stored_values(&a, &raw).collect();
    assert_eq!(got, vec![-1.0, -2048.0, 1.0, 2047.0]);
    a.signed = false;
    let got: Vec<f64> = stored_values(&a, &raw).collect();
    assert_eq!(got, vec![4095.0, 2048.0, 1.0, 2047.0]);
}

#[test]
fn a_baseline_jpeg_series_decodes_as_libjpeg_decodes_it() {
    // scripts/make-jpeg-dicom: three 8-bit slices, JPEG Baseline (1.2.840.10008.1.2.4.50)
    // written by Pillow (libjpeg) and pydicom, file names against position order;
    // expected.raw is libjpeg's decoding. Two JPEG decoders may round the inverse DCT
    // differently, so samples agree to within 1.
    let dir = testdata("dicom/jpeg-baseline-series");
    let mut series = open(&dir, &InputOptions::default()).unwrap();
    let info = series.info().clone();
    assert_eq!(info.dims, [40, 32, 3]);
    assert_eq!(info.dtype, DType::U8);
    // PixelSpacing 0.5, slices 2 apart, LPS to RAS.
    assert_eq!(
        info.axes.cols,
        [[-0.5, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.0, 2.0]]
    );
    let got = read_all(series.as_mut()).unwrap();
    let want = std::fs::read(dir.join("expected.raw")).unwrap();
    assert_eq!(got.len(), want.len());
    let worst = got
        .iter()
        .zip(&want)
        .map(|(g, &w)| (g - f32::from(w)).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= 1.0, "off by {worst}");
    // Slice 2 is the brightest on average (the pattern adds 2 per slice): the order is by
    // position, not by file name.
    let mean = |k: usize| got[k * 1280..(k + 1) * 1280].iter().sum::<f32>() / 1280.0;
    assert!(mean(0) < mean(2), "{} {}", mean(0), mean(2));
}
