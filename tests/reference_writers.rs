//! Files written by each format's reference tool (SimpleITK for MetaImage, tifffile for TIFF,
//! vtk for `.vti`, pydicom for a DICOM series), read back through `input::open` and compared
//! sample for sample with the raw file the same script wrote, and the axis matrix with the
//! geometry the script gave; NIfTI files written by nibabel, compared with what nibabel reads
//! from them (physical values after scl_slope/scl_inter, the affine); DICOM decoded by pydicom
//! (the RT dose grid, plain and 32-bit RLE) or written by it (a 32-bit RLE series, a deflated
//! one). Needs the venv of `scripts/test-venv` (at target/test-venv or
//! $PRZSWEEP_TEST_VENV); without it the test says so and passes without checking.

use przsweep_octree::input::{self, InputOptions};
use przsweep_octree::{Axes, DType};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The venv's python, if the venv exists.
fn venv_python() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::var_os("PRZSWEEP_TEST_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/test-venv"));
    let python = dir.join("bin/python");
    python.exists().then_some(python)
}

/// Every sample of `path` as f64, with its info.
fn read(path: &Path) -> (Vec<f64>, input::VolumeInfo) {
    let mut src = input::open(path, &InputOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let info = src.info().clone();
    let mut buf = vec![0u8; info.slice_bytes()];
    let mut out = Vec::new();
    for _ in 0..info.dims[2] {
        src.read_slice(&mut buf)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        out.extend(
            buf.chunks_exact(info.dtype.size())
                .map(|c| info.dtype.decode_le_f64(c)),
        );
    }
    (out, info)
}

/// The raw file the script wrote for `dtype`.
fn raw(path: &Path, dtype: DType) -> Vec<f64> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(dtype.size())
        .map(|c| dtype.decode_le_f64(c))
        .collect()
}

#[test]
fn files_written_by_the_reference_tools_read_back_exactly() {
    let Some(python) = venv_python() else {
        eprintln!("skipped: no test venv (make it with scripts/test-venv)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference_writers/write.py");
    let status = Command::new(python)
        .arg(&script)
        .arg(dir.path())
        .status()
        .unwrap();
    assert!(status.success(), "{} failed", script.display());
    let at = |name: &str| dir.path().join(name);
    // SimpleITK: direction columns (LPS) i -> +y, j -> -x, spacing (0.5, 2, 3): in RAS.
    let itk = Axes::from_cols([[0.0, -0.5, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 3.0]]);
    // vtk: the same Direction matrix, world coordinates unchanged.
    let vti = Axes::from_cols([[0.0, 0.5, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 3.0]]);
    let mut checked = 0;
    for dtype in DType::ALL {
        let want = raw(&at(&format!("{dtype}.raw")), dtype);
        let mut files: Vec<(String, Option<Axes>)> = vec![
            (format!("{dtype}.mha"), Some(itk)),
            (format!("{dtype}_z.mha"), Some(itk)),
            (format!("{dtype}.mhd"), Some(itk)),
            (format!("{dtype}.tif"), Some(Axes::diagonal([1.0; 3]))),
            (format!("{dtype}_app.vti"), Some(vti)),
            (format!("{dtype}_b64z.vti"), Some(vti)),
        ];
        if matches!(dtype, DType::U8 | DType::U16 | DType::F32) {
            files.push((
                format!("{dtype}_ij.tif"),
                Some(Axes::diagonal([0.25, 0.5, 2.5])),
            ));
        }
        for (name, axes) in files {
            let (got, info) = read(&at(&name));
            assert_eq!((info.dims, info.dtype), ([7, 5, 3], dtype), "{name}");
            if let Some(a) = axes {
                assert_eq!(info.axes.cols, a.cols, "{name}");
            }
            assert!(got == want, "{name}: samples differ from the raw file");
            checked += 1;
        }
    }
    // pydicom: a shuffled series, stored u16 with intercept -1024; the same geometry as ITK's.
    let (got, info) = read(&at("ct"));
    assert_eq!((info.dims, info.dtype), ([7, 5, 3], DType::I16));
    assert_eq!(info.axes.cols, itk.cols);
    assert!(
        got == raw(&at("ct.raw"), DType::I16),
        "DICOM series differs"
    );
    assert_eq!(checked, 51);
}

/// Runs `tests/reference_writers/NAME` with the venv's python into a fresh folder; `None`
/// (after saying why) when there is no venv or the script exits 3 (a module it needs is
/// missing from an older venv).
fn run_script(name: &str, args: &[&Path]) -> Option<tempfile::TempDir> {
    let Some(python) = venv_python() else {
        eprintln!("skipped: no test venv (make it with scripts/test-venv)");
        return None;
    };
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/reference_writers")
        .join(name);
    let status = Command::new(python)
        .arg(&script)
        .arg(dir.path())
        .args(args)
        .status()
        .unwrap();
    if status.code() == Some(3) {
        eprintln!(
            "skipped: the test venv lacks a module {name} needs (remake it with scripts/test-venv)"
        );
        return None;
    }
    assert!(status.success(), "{} failed", script.display());
    Some(dir)
}

#[test]
fn nifti_files_written_by_nibabel_read_as_nibabel_reads_them() {
    let Some(dir) = run_script("nifti.py", &[]) else {
        return;
    };
    let at = |name: &str| dir.path().join(name);
    // (file, the type przsweep gives the physical values).
    let mut cases = vec![];
    for v in [1, 2] {
        cases.extend([
            (format!("v{v}_u8_2_m10.nii"), DType::I16),
            (format!("v{v}_u16_1_m1024.nii"), DType::I32),
            (format!("v{v}_i16_frac.nii"), DType::F32),
            (format!("v{v}_i32_1_1.nii"), DType::F64),
            (format!("v{v}_f32_2_1.nii"), DType::F32),
            (format!("v{v}_u8_noscale.nii"), DType::U8),
        ]);
    }
    for name in [
        "n1.nii",
        "n1gz.nii.gz",
        "n2.nii",
        "n2gz.nii.gz",
        "p1.hdr",
        "p2.img",
        "p1gz.hdr.gz",
    ] {
        // Float data nibabel stored as int16 with its own fractional slope and intercept.
        cases.push((name.to_string(), DType::F32));
    }
    for (name, dtype) in &cases {
        let stem = name.split('.').next().unwrap();
        let (got, info) = read(&at(name));
        assert_eq!((info.dims, info.dtype), ([7, 5, 3], *dtype), "{name}");
        let want: Vec<f64> = raw(&at(&format!("{stem}.f64")), DType::F64)
            .into_iter()
            // przsweep rounds f32 results once; nibabel keeps f64.
            .map(|v| {
                if *dtype == DType::F32 {
                    v as f32 as f64
                } else {
                    v
                }
            })
            .collect();
        assert!(
            got == want,
            "{name}: samples differ from nibabel's get_fdata()"
        );
        let affine: Vec<Vec<f64>> = std::fs::read_to_string(at(&format!("{stem}.affine")))
            .unwrap()
            .lines()
            .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
            .collect();
        // Column c of A is entry c of the affine's rows 0..3; the origin is its column 3.
        let mut from_nibabel = [[0.0; 3]; 4];
        for (r, row) in affine.iter().take(3).enumerate() {
            for (c, v) in row.iter().enumerate() {
                from_nibabel[c][r] = *v;
            }
        }
        let ours = info.axes.cols.iter().chain([&info.axes.origin]);
        for (a, b) in ours.flatten().zip(from_nibabel.iter().flatten()) {
            assert!((a - b).abs() < 1e-6, "{name}: axes {:?}", info.axes);
        }
    }
    assert_eq!(cases.len(), 19);
}

#[test]
fn dicom_decoded_or_written_by_pydicom_reads_the_same() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/octree/testdata/dicom/pydicom-test-files");
    let Some(dir) = run_script("dicom.py", &[&data]) else {
        return;
    };
    let at = |name: &str| dir.path().join(name);
    // The RT dose grid, uncompressed and RLE with 32-bit samples (decoded by przsweep's own
    // RLE decoder), against pydicom's pixel_array times DoseGridScaling.
    for name in ["rtdose", "rtdose_rle"] {
        let (got, info) = read(&data.join(format!("{name}.dcm")));
        assert_eq!(
            (info.dims, info.dtype),
            ([10, 10, 15], DType::F64),
            "{name}"
        );
        assert!(
            got == raw(&at(&format!("{name}.f64")), DType::F64),
            "{name}"
        );
    }
    // A series pydicom RLE-compressed with signed 32-bit samples, and a deflated one.
    for (name, dtype) in [("rle32", DType::I32), ("deflate", DType::I32)] {
        let (got, info) = read(&at(name));
        assert_eq!((info.dims, info.dtype), ([9, 6, 4], dtype), "{name}");
        assert!(
            got == raw(&at(&format!("{name}.raw")), DType::I32),
            "{name}"
        );
    }
}
