//! Bad input through the binary, table-driven: each case gives a non-zero exit, exactly one
//! `error:` line on stderr naming the file, no panic, and no output file (nor a temporary
//! file) left behind; a good output already in place is never overwritten.

mod support;

use std::path::Path;
use support::{assert_one_error, gzip, listing, ml_store, run, run_ok, write, Nifti1};

/// A minimal NIfTI-1 header (348 bytes + 4 extension bytes) for u8 data of `dims`.
fn nifti_header(dims: [i16; 3]) -> Vec<u8> {
    Nifti1::u8(dims).header()
}

/// Makes every input file of the table in `dir`.
fn make_inputs(dir: &Path) {
    let good: Vec<u8> = (0..6 * 5 * 4).map(|n| (n * 7 % 256) as u8).collect();
    write(dir, "good.raw", &good);
    write(dir, "short.raw", &good[..good.len() - 7]);
    let mut nan = vec![0u8; 4 * 4 * 4 * 4];
    nan[4 * 37..4 * 38].copy_from_slice(&f32::NAN.to_le_bytes());
    write(dir, "nan.raw", &nan);
    let mut inf = vec![0u8; 4 * 4 * 4 * 4];
    inf[4 * 5..4 * 6].copy_from_slice(&f32::INFINITY.to_le_bytes());
    write(dir, "inf.raw", &inf);
    let nhdr = |body: &str| format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 6 5 4\n{body}");
    write(
        dir,
        "malformed.nhdr",
        nhdr("encoding raw\ndata file: good.raw\n").as_bytes(),
    );
    write(
        dir,
        "encoding.nhdr",
        nhdr("encoding: bzip2\ndata file: good.raw\n").as_bytes(),
    );
    write(
        dir,
        "field.nhdr",
        nhdr("encoding: raw\nflavour: strawberry\ndata file: good.raw\n").as_bytes(),
    );
    write(
        dir,
        "missing.nhdr",
        nhdr("encoding: raw\ndata file: nowhere.raw\n").as_bytes(),
    );
    let mut gz = gzip(&good);
    let mid = gz.len() / 2;
    for b in &mut gz[mid..mid + 8] {
        *b ^= 0xA5;
    }
    let mut att = nhdr("encoding: gzip\n").into_bytes();
    att.push(b'\n');
    att.extend_from_slice(&gz);
    write(dir, "corrupt.nrrd", &att);
    let mut bad = nifti_header([6, 5, 4]);
    bad[0..4].copy_from_slice(&123i32.to_le_bytes());
    bad.extend_from_slice(&good);
    write(dir, "badheader.nii", &bad);
    let mut trunc = nifti_header([6, 5, 4]);
    trunc.extend_from_slice(&good[..50]);
    write(dir, "truncated.nii.gz", &gzip(&trunc));
    write(
        dir,
        "garbage.przs",
        b"this is not a store at all, just some bytes that go on for a while",
    );
    write(dir, "bad-mode.toml", b"[render]\nmode = \"brightest\"\n");
    write(
        dir,
        "bad-clip.toml",
        b"[clip]\nbox = [[5, 0, 0], [1, 1, 1]]\n",
    );
    write(
        dir,
        "unknown-key.toml",
        b"[camera]\nsize = [32, 32]\nfov = 30\n",
    );
    write(
        dir,
        "unsorted.toml",
        b"[transfer]\npoints = [[50, 1, 1, 1, 0.1], [40, 1, 1, 1, 0.1]]\n",
    );
    write(
        dir,
        "nan-tf.toml",
        b"[transfer]\npoints = [[0, 1, 1, 1, nan], [40, 1, 1, 1, 0.1]]\n",
    );
    write(
        dir,
        "negative.toml",
        b"[transfer]\npoints = [[0, 1, 1, 1, -1], [40, 1, 1, 1, 0.1]]\n",
    );
    make_axis_inputs(dir, &good);
    make_format_inputs(dir, &good);
}

/// Inputs whose header gives an unusable axis matrix: NRRD space directions that are
/// singular or hold a NaN, a NIfTI sform that is singular.
fn make_axis_inputs(dir: &Path, good: &[u8]) {
    let nhdr = |directions: &str| {
        format!(
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 6 5 4\nencoding: raw\n\
             space: RAS\nspace directions: {directions}\ndata file: good.raw\n"
        )
    };
    let singular = nhdr("(1,0,0) (0,1,0) (1,1,0)");
    write(dir, "singular-dirs.nhdr", singular.as_bytes());
    write(
        dir,
        "nan-dirs.nhdr",
        nhdr("(1,0,0) (0,nan,0) (0,0,1)").as_bytes(),
    );
    let mut nii = nifti_header([6, 5, 4]);
    nii[254..256].copy_from_slice(&1i16.to_le_bytes()); // sform_code
    let rows = [
        [1f32, 0.0, 0.0, 0.0],
        [0.0, 2.0, 0.0, 0.0],
        [1.0, 2.0, 0.0, 0.0],
    ];
    for (n, v) in rows.iter().flatten().enumerate() {
        nii[280 + 4 * n..284 + 4 * n].copy_from_slice(&v.to_le_bytes()); // srow_x, y, z
    }
    nii.extend_from_slice(good);
    write(dir, "singular-sform.nii", &nii);
}

/// The bad inputs of the MetaImage, VTK image data, TIFF and DICOM readers, and f64 data.
fn make_format_inputs(dir: &Path, good: &[u8]) {
    let mha = "NDims = 3\nDimSize = 6 5 4\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    let mut cut = mha.as_bytes().to_vec();
    cut.extend_from_slice(&good[..good.len() / 2]);
    write(dir, "truncated.mha", &cut);
    write(
        dir,
        "badline.mhd",
        b"NDims = 3\nDimSize 6 5 4\nElementType = MET_UCHAR\nElementDataFile = good.raw\n",
    );
    write(
        dir,
        "type.mha",
        mha.replace("MET_UCHAR", "MET_LONG_LONG").as_bytes(),
    );
    let mut vti = b"<VTKFile type=\"ImageData\" byte_order=\"LittleEndian\">\n<ImageData WholeExtent=\"0 5 0 4 0 3\">\n<Piece Extent=\"0 5 0 4 0 3\"><PointData>\n<DataArray type=\"UInt8\" Name=\"v\" format=\"appended\" offset=\"0\"/>\n</PointData></Piece></ImageData>\n<AppendedData encoding=\"raw\">\n_".to_vec();
    vti.extend_from_slice(&120u32.to_le_bytes());
    vti.extend_from_slice(&good[..60]);
    write(dir, "truncated.vti", &vti);
    let mut rgb = std::io::Cursor::new(Vec::new());
    let mut enc = tiff::encoder::TiffEncoder::new(&mut rgb).unwrap();
    for _ in 0..3 {
        enc.write_image::<tiff::encoder::colortype::RGB8>(4, 3, &[9u8; 36])
            .unwrap();
    }
    write(dir, "rgb.tif", rgb.get_ref());
    let mut huge = vec![0u8; 8 * 4 * 4 * 4];
    huge[8 * 9..8 * 10].copy_from_slice(&1e300f64.to_le_bytes());
    write(dir, "huge.raw", &huge);
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/octree/testdata/dicom");
    let two = dir.join("twoseries");
    std::fs::create_dir(&two).unwrap();
    for e in std::fs::read_dir(data.join("headsq-series")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, two.join(p.file_name().unwrap())).unwrap();
    }
    std::fs::copy(
        data.join("pydicom-test-files/MR_small.dcm"),
        two.join("mr.dcm"),
    )
    .unwrap();
}

/// Makes a good store `ml.przs` and its damaged copies.
fn make_stores(dir: &Path) {
    ml_store(dir, "ml.przs", "20,18,16", Some("8"));
    let good = std::fs::read(dir.join("ml.przs")).unwrap();
    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0xFF; // the last sample of the last leaf
    write(dir, "flipped.przs", &flipped);
    write(dir, "truncated.przs", &good[..good.len() - 1000]);
    let mut version = good.clone();
    version[8..12].copy_from_slice(&999u32.to_le_bytes()); // the version follows the 8-byte magic
    write(dir, "version.przs", &version);
}

const TF: &str = "0:0,0,0,0;255:1,1,1,0.05";

#[test]
fn bad_input_gives_one_error_line_and_no_output() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_inputs(dir);
    make_stores(dir);
    fn scene_render(scene: &str) -> Vec<&str> {
        vec!["render", "ml.przs", "--scene", scene]
    }
    // (arguments, the file the error must name)
    let mut cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "preprocess",
                "short.raw",
                "--dims",
                "6,5,4",
                "--dtype",
                "u8",
            ],
            "short.raw",
        ),
        (
            vec!["preprocess", "good.raw", "--dims", "6,5,5", "--dtype", "u8"],
            "good.raw",
        ),
        (
            vec!["preprocess", "good.raw", "--dims", "7,5,4", "--dtype", "u8"],
            "good.raw",
        ),
        (
            vec![
                "preprocess",
                "good.raw",
                "--dims",
                "4294967296,4294967296,4294967296",
                "--dtype",
                "u8",
            ],
            "good.raw",
        ),
        (
            vec!["preprocess", "good.raw", "--dims", "0,5,4", "--dtype", "u8"],
            "good.raw",
        ),
        (vec!["preprocess", "good.raw"], "good.raw"),
        (
            vec![
                "preprocess",
                "absent.raw",
                "--dims",
                "6,5,4",
                "--dtype",
                "u8",
            ],
            "absent.raw",
        ),
        (
            vec!["preprocess", "nan.raw", "--dims", "4,4,4", "--dtype", "f32"],
            "nan.raw",
        ),
        (
            vec!["preprocess", "inf.raw", "--dims", "4,4,4", "--dtype", "f32"],
            "inf.raw",
        ),
        (vec!["preprocess", "malformed.nhdr"], "malformed.nhdr"),
        (vec!["preprocess", "encoding.nhdr"], "encoding.nhdr"),
        (vec!["preprocess", "field.nhdr"], "field.nhdr"),
        (vec!["preprocess", "missing.nhdr"], "nowhere.raw"),
        (vec!["preprocess", "corrupt.nrrd"], "corrupt.nrrd"),
        (vec!["preprocess", "badheader.nii"], "badheader.nii"),
        (vec!["preprocess", "truncated.nii.gz"], "truncated.nii.gz"),
        (vec!["info", "garbage.przs"], "garbage.przs"),
        (vec!["info", "truncated.przs"], "truncated.przs"),
        (vec!["info", "version.przs"], "version.przs"),
        (vec!["render", "flipped.przs", "--tf", TF], "flipped.przs"),
        (vec!["render", "truncated.przs"], "truncated.przs"),
        (scene_render("unknown-key.toml"), "unknown-key.toml"),
        (scene_render("bad-mode.toml"), "bad-mode.toml"),
        (scene_render("bad-clip.toml"), "bad-clip.toml"),
        (vec!["render", "ml.przs", "--mode", "brightest"], "--mode"),
        (scene_render("unsorted.toml"), "unsorted.toml"),
        (scene_render("nan-tf.toml"), "nan-tf.toml"),
        (scene_render("negative.toml"), "negative.toml"),
        (scene_render("absent.toml"), "absent.toml"),
        (vec!["render", "ml.przs", "--size", "0x10"], "ml.przs"),
        (
            vec!["render", "ml.przs", "--integrator", "magic"],
            "--integrator",
        ),
        (
            vec!["preprocess", "singular-dirs.nhdr"],
            "singular-dirs.nhdr",
        ),
        (vec!["preprocess", "nan-dirs.nhdr"], "nan-dirs.nhdr"),
        (
            vec!["preprocess", "singular-sform.nii"],
            "singular-sform.nii",
        ),
        (vec!["preprocess", "truncated.mha"], "truncated.mha"),
        (vec!["preprocess", "badline.mhd"], "badline.mhd"),
        (vec!["preprocess", "type.mha"], "type.mha"),
        (vec!["preprocess", "truncated.vti"], "truncated.vti"),
        (vec!["preprocess", "rgb.tif"], "rgb.tif"),
        (vec!["preprocess", "twoseries"], "twoseries"),
        (vec!["info", "twoseries"], "--series UID"),
        (
            vec![
                "preprocess",
                "huge.raw",
                "--dims",
                "4,4,4",
                "--dtype",
                "f64",
            ],
            "huge.raw",
        ),
    ];
    // Every case writes to its own output; preprocess cases to a store, render cases to an image.
    let outputs: Vec<String> = (0..cases.len())
        .map(|n| {
            if cases[n].0[0] == "render" {
                format!("out{n}.png")
            } else {
                format!("out{n}.przs")
            }
        })
        .collect();
    for (n, (args, _)) in cases.iter_mut().enumerate() {
        if args[0] != "info" {
            args.push("--output");
            args.push(&outputs[n]);
        }
    }
    assert!(cases.len() >= 15);
    for (n, (args, names)) in cases.iter().enumerate() {
        let before = listing(dir);
        let out = run(dir, args);
        assert_one_error(&out, &format!("case {n} {args:?}"), names, "");
        assert_eq!(before, listing(dir), "case {n} {args:?} left files behind");
    }
}

#[test]
fn a_failed_render_keeps_the_good_image() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    make_inputs(dir);
    make_stores(dir);
    run_ok(
        dir,
        &[
            "render", "ml.przs", "--size", "16x16", "--tf", TF, "--output", "img.png",
        ],
    );
    let good = std::fs::read(dir.join("img.png")).unwrap();
    let out = run(
        dir,
        &[
            "render",
            "flipped.przs",
            "--size",
            "16x16",
            "--tf",
            TF,
            "--output",
            "img.png",
        ],
    );
    assert!(!out.status.success());
    assert_eq!(std::fs::read(dir.join("img.png")).unwrap(), good);
}
