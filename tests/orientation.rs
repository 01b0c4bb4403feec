//! The axis matrix `A` from headers, across crates: one asymmetric volume written five ways
//! that place the same field at the same world points (plain sform, flipped along i with the
//! sform's column negated, i and j exchanged with the columns exchanged, qform only with
//! qfac = -1 and the data flipped along k, an LPS NRRD flipped along i and j) renders to the
//! same image, and ignoring `A` makes the flipped files render differently; a sheared grid
//! (gantry tilt) renders like the independent reference ray marcher; a store keeps `A` and
//! `przsweep info` reports its orientation and origin.

mod support;

use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use przsweep_octree::input::{self, InputOptions};
use przsweep_octree::Axes;
use przsweep_sweep::camera::{Camera, View};
use przsweep_sweep::image_out::Image;
use przsweep_sweep::integrate::IntegratorKind;
use przsweep_sweep::reference::render_reference;
use przsweep_sweep::render::{render, RenderOptions};
use przsweep_sweep::scene::transfer_from_rows;
use przsweep_sweep::transfer::TransferFunction;
use std::path::{Path, PathBuf};
use support::{camera, run_ok, write, Nifti1};

/// The volume's dims in the plain file (a): odd, distinct sizes, so no flip is a symmetry.
const DIMS: [usize; 3] = [21, 17, 13];

/// The field at world point `(x, y, z)` (vertex `(i, j, k)` of the plain file): three blobs
/// of different heights and widths near three different corners, on a gentle ramp in x.
fn field(x: f64, y: f64, z: f64) -> f32 {
    let [nx, ny, nz] = DIMS.map(|n| n as f64 - 1.0);
    let blob = |c: [f64; 3], sigma: f64, h: f64| {
        let d2 = (x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2);
        h * (-d2 / (2.0 * sigma * sigma)).exp()
    };
    let v = blob([3.0, 3.0, 2.0], 3.0, 0.9)
        + blob([nx - 4.0, ny - 3.0, nz - 3.0], 2.5, 0.6)
        + blob([nx - 5.0, 2.0, nz - 2.0], 4.0, 0.35)
        + 0.05 * x / nx;
    v as f32
}

/// Samples of `dims` (x fastest) where vertex `(i, j, k)` holds `field(world(i, j, k))`.
fn samples(dims: [usize; 3], world: impl Fn(usize, usize, usize) -> [f64; 3]) -> Vec<f32> {
    let mut out = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let [x, y, z] = world(i, j, k);
                out.push(field(x, y, z));
            }
        }
    }
    out
}

/// The orientation fields of a NIfTI-1 header.
struct NiftiGeometry {
    /// `pixdim[0]`.
    qfac: f32,
    /// `quatern_b, c, d` and `qoffset_x, y, z`, with qform_code 1.
    qform: Option<([f32; 3], [f32; 3])>,
    /// The sform's three rows, with sform_code 1.
    sform: Option<[[f32; 4]; 3]>,
}

/// A little-endian f32 NIfTI-1 file (field offsets from nifti1.h), data at vox_offset 352.
fn nifti_bytes(dims: [usize; 3], g: &NiftiGeometry, data: &[f32]) -> Vec<u8> {
    let mut h = Nifti1 {
        datatype: 16, // DT_FLOAT32
        bitpix: 32,
        ..Nifti1::u8(dims.map(|d| d as i16))
    }
    .header();
    let mut put = |at: usize, v: f32| h[at..at + 4].copy_from_slice(&v.to_le_bytes());
    put(76, g.qfac);
    if let Some((bcd, offset)) = g.qform {
        for (n, v) in bcd.into_iter().chain(offset).enumerate() {
            put(256 + 4 * n, v);
        }
    }
    if let Some(rows) = g.sform {
        for (n, v) in rows.into_iter().flatten().enumerate() {
            put(280 + 4 * n, v);
        }
    }
    h[252..254].copy_from_slice(&(g.qform.is_some() as i16).to_le_bytes());
    h[254..256].copy_from_slice(&(g.sform.is_some() as i16).to_le_bytes());
    h.extend(data.iter().flat_map(|v| v.to_le_bytes()));
    h
}

/// An attached little-endian f32 NRRD with the given geometry lines.
fn nrrd_bytes(dims: [usize; 3], geometry: &str, data: &[f32]) -> Vec<u8> {
    let mut bytes = format!(
        "NRRD0005\n# written by tests/orientation.rs\ntype: float\ndimension: 3\nsizes: {} {} {}\n\
         endian: little\nencoding: raw\n{geometry}\n\n",
        dims[0], dims[1], dims[2]
    )
    .into_bytes();
    bytes.extend(data.iter().flat_map(|v| v.to_le_bytes()));
    bytes
}

/// The identity sform with origin `o`, and columns `cols` (world vectors of i, j, k).
fn sform(cols: [[f32; 3]; 3], o: [f32; 3]) -> [[f32; 4]; 3] {
    std::array::from_fn(|r| [cols[0][r], cols[1][r], cols[2][r], o[r]])
}

/// Writes the five encodings of the volume (and a sixth, the LPS NRRD unflipped with its
/// directions negated); returns (name, path, whether the samples are reordered).
fn write_cases(dir: &Path) -> Vec<(&'static str, PathBuf, bool)> {
    let [nx, ny, nz] = DIMS;
    let (fx, fy, fz) = ((nx - 1) as f64, (ny - 1) as f64, (nz - 1) as f64);
    let id = |i: usize, j: usize, k: usize| [i as f64, j as f64, k as f64];
    let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut cases = Vec::new();
    let mut nifti = |name, dims, g: NiftiGeometry, data: Vec<f32>, reordered| {
        let path = write(dir, &format!("{name}.nii"), &nifti_bytes(dims, &g, &data));
        cases.push((name, path, reordered));
    };
    let plain = NiftiGeometry {
        qfac: 1.0,
        qform: None,
        sform: Some(sform(eye, [0.0; 3])),
    };
    nifti("a_plain", DIMS, plain, samples(DIMS, id), false);
    // (b) Flipped along i: vertex i' sits at world x = (nx - 1) - i'.
    let flip_i = NiftiGeometry {
        qfac: 1.0,
        qform: None,
        sform: Some(sform(
            [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [fx as f32, 0.0, 0.0],
        )),
    };
    let data = samples(DIMS, |i, j, k| [fx - i as f64, j as f64, k as f64]);
    nifti("b_flip_i", DIMS, flip_i, data, true);
    // (c) i and j exchanged: the file's i runs along world y, its j along world x.
    let swap = NiftiGeometry {
        qfac: 1.0,
        qform: None,
        sform: Some(sform(
            [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0; 3],
        )),
    };
    let data = samples([ny, nx, nz], |i, j, k| [j as f64, i as f64, k as f64]);
    nifti("c_swap_ij", [ny, nx, nz], swap, data, true);
    // (d) qform only, identity quaternion, qfac = -1 (k runs along -z), offset at the top.
    let qform = NiftiGeometry {
        qfac: -1.0,
        qform: Some(([0.0; 3], [0.0, 0.0, fz as f32])),
        sform: None,
    };
    let data = samples(DIMS, |i, j, k| [i as f64, j as f64, fz - k as f64]);
    nifti("d_qform_flip_k", DIMS, qform, data, true);
    // (e) LPS: the RAS columns (-1,0,0), (0,-1,0) are (1,0,0), (0,1,0) in LPS, and the RAS
    // origin (nx-1, ny-1, 0) is (-(nx-1), -(ny-1), 0) there.
    let lps = format!(
        "space: left-posterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n\
         space origin: ({}, {}, 0)",
        -fx, -fy
    );
    let data = samples(DIMS, |i, j, k| [fx - i as f64, fy - j as f64, k as f64]);
    let path = write(dir, "e_lps_flip_ij.nrrd", &nrrd_bytes(DIMS, &lps, &data));
    cases.push(("e_lps_flip_ij", path, true));
    // (e') LPS, samples in plain order: the LPS directions are the RAS ones negated.
    let lps_plain = "space: LPS\nspace directions: (-1, 0, 0) (0, -1, 0) (0, 0, 1)";
    let bytes = nrrd_bytes(DIMS, lps_plain, &samples(DIMS, id));
    let path = write(dir, "e_lps_plain.nrrd", &bytes);
    cases.push(("e_lps_plain", path, false));
    cases
}

/// A transfer function over the field's range [0, 1] with optical depths of order 1.
fn tf() -> TransferFunction {
    transfer_from_rows(&[
        vec![0.0, 0.1, 0.2, 0.9, 0.0],
        vec![0.15, 0.2, 0.8, 0.4, 0.05],
        vec![0.4, 1.0, 0.9, 0.2, 0.3],
        vec![0.7, 1.0, 0.3, 0.1, 0.6],
        vec![1.0, 1.0, 1.0, 1.0, 0.8],
    ])
    .unwrap()
}

/// Reads `path` in core (leaf size 8).
fn load(path: &Path) -> InCoreVolume {
    let mut source = input::open(path, &InputOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    InCoreVolume::from_source(source.as_mut(), 8).unwrap()
}

/// Renders `volume` under `camera` with axis matrix `axes`.
fn image(volume: &InCoreVolume, camera: &Camera, axes: Axes, opts: &RenderOptions) -> Image {
    let view = View::new(camera, volume.info().dims, axes);
    render(volume, &view, &tf(), opts).unwrap().image
}

#[test]
fn five_encodings_of_one_volume_render_alike() {
    let dir = tempfile::tempdir().unwrap();
    let cases = write_cases(dir.path());
    let volumes: Vec<(&str, InCoreVolume, bool)> = cases
        .iter()
        .map(|(name, path, reordered)| (*name, load(path), *reordered))
        .collect();
    // The readers' A: a flip, a swap, a flip along k, and LPS converted to RAS.
    let axes: Vec<Axes> = volumes.iter().map(|v| v.1.info().axes).collect();
    assert_eq!(axes[0], Axes::diagonal([1.0; 3]));
    assert_eq!(axes[1].cols, Axes::diagonal([-1.0, 1.0, 1.0]).cols);
    assert_eq!(axes[2].orientation_code(), "ARS");
    assert_eq!(axes[3].cols, Axes::diagonal([1.0, 1.0, -1.0]).cols);
    assert_eq!(axes[4].cols, Axes::diagonal([-1.0, -1.0, 1.0]).cols);
    assert_eq!(axes[4].origin, [20.0, 16.0, 0.0]);
    assert_eq!(axes[5], Axes::diagonal([1.0; 3]));
    let opts = RenderOptions::default();
    for rotate in [[25.0, -40.0, 0.0], [-30.0, 50.0, 70.0]] {
        let camera = camera([48, 40], rotate, 1.1);
        let reference = image(&volumes[0].1, &camera, axes[0], &opts);
        let lit = reference.pixels.iter().filter(|p| p[3] > 0.05).count();
        assert!(lit > 200, "{rotate:?}: only {lit} pixels show the volume");
        for ((name, volume, reordered), a) in volumes.iter().zip(&axes).skip(1) {
            let got = image(volume, &camera, *a, &opts);
            let err = got.max_abs_diff(&reference);
            eprintln!("{name} {rotate:?}: max difference from the plain file {err:e}");
            assert!(
                err <= 1e-5,
                "{name} {rotate:?}: differs from the plain file by {err:e}"
            );
            // With A ignored, a reordered file shows a mirrored or turned volume.
            if *reordered {
                let ignored = image(volume, &camera, Axes::diagonal([1.0; 3]), &opts);
                let off = ignored.max_abs_diff(&reference);
                eprintln!("{name} {rotate:?}: with A ignored {off:e}");
                assert!(
                    off > 0.05,
                    "{name} {rotate:?}: ignoring A changes only {off:e}"
                );
            }
        }
    }
}

#[test]
fn sheared_grid_matches_the_reference() {
    // A gantry tilt: the k axis leans along y, column k = (0, 0.3, 1).
    let dir = tempfile::tempdir().unwrap();
    let data = samples(DIMS, |i, j, k| {
        [i as f64, j as f64 + 0.3 * k as f64, k as f64]
    });
    let geometry = "space: RAS\nspace directions: (1,0,0) (0,1,0) (0,0.3,1)";
    let path = write(dir.path(), "tilt.nrrd", &nrrd_bytes(DIMS, geometry, &data));
    let volume = load(&path);
    let a = volume.info().axes;
    assert_eq!(a.cols[2], [0.0, 0.3, 1.0]);
    assert_eq!(a.orientation_code(), "oblique");
    let opts = RenderOptions {
        integrator: IntegratorKind::Trilinear { subdivide: 16 },
        ..RenderOptions::default()
    };
    let camera = camera([40, 36], [35.0, -20.0, 15.0], 1.1);
    let view = View::new(&camera, DIMS, a);
    let reference = Image {
        width: view.width,
        height: view.height,
        pixels: render_reference(&volume, &view, &tf(), 0.01),
    };
    let got = render(&volume, &view, &tf(), &opts).unwrap().image;
    let err = got.max_abs_diff(&reference);
    eprintln!("sheared grid: max difference from the reference {err:e}");
    // Measured 1.7e-5 (trilinear with 16 pieces against a midpoint march of step 0.01).
    assert!(
        err <= 3e-4,
        "sheared grid: render differs from the reference by {err:e}"
    );
    // The shear matters: the same samples on the unsheared grid are far from the reference.
    let plain = image(&volume, &camera, Axes::diagonal([1.0; 3]), &opts);
    let off = plain.max_abs_diff(&reference);
    eprintln!("sheared grid with the shear ignored: {off:e}");
    assert!(off > 0.05, "ignoring the shear changes only {off:e}");
}

#[test]
fn stores_keep_the_axis_matrix_and_info_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let cases = write_cases(dir.path());
    // (name, orientation code, origin) of each file through a store.
    let want = [
        ("a_plain", "RAS", [0.0, 0.0, 0.0]),
        ("b_flip_i", "LAS", [20.0, 0.0, 0.0]),
        ("c_swap_ij", "ARS", [0.0, 0.0, 0.0]),
        ("d_qform_flip_k", "RAI", [0.0, 0.0, 12.0]),
        ("e_lps_flip_ij", "LPS", [20.0, 16.0, 0.0]),
        ("e_lps_plain", "RAS", [0.0, 0.0, 0.0]),
    ];
    for ((name, path, _), (want_name, code, origin)) in cases.iter().zip(want) {
        assert_eq!(*name, want_name);
        let mut source = input::open(path, &InputOptions::default()).unwrap();
        let axes = source.info().axes;
        let output = dir.path().join(format!("{name}.przs"));
        support::write_store(source.as_mut(), &output, 8).unwrap();
        let store = support::open_store(&output);
        assert_eq!(store.info().axes, axes, "{name}");
        let s = store.summary();
        assert_eq!((s.orientation.as_str(), s.origin), (code, origin), "{name}");
        assert_eq!(s.axes, axes.rows(), "{name}");
        assert_eq!(s.spacing, [1.0; 3], "{name}");
    }
    // The binary: preprocess the LPS NRRD and read what `info` prints.
    run_ok(
        dir.path(),
        &["preprocess", "e_lps_flip_ij.nrrd", "--output", "cli.przs"],
    );
    let text = run_ok(dir.path(), &["info", "cli.przs"]).stdout;
    let line = |key: &str| {
        text.lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("no {key} in {text}"))
            .split_whitespace()
            .skip(key.split_whitespace().count())
            .collect::<Vec<_>>()
            .join(" ")
    };
    assert_eq!(line("orientation"), "LPS", "{text}");
    assert_eq!(line("origin"), "20 16 0", "{text}");
    assert_eq!(line("axes (A)"), "[-1 0 0]", "{text}");
}
