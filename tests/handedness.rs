//! The camera shows what VTK shows for the same `--rotate`, not its mirror image.
//!
//! tests/data/handedness holds an asymmetric 72x56x40 volume and VTK's own images of it
//! (vtkFixedPointVolumeRayCastMapper, made by scripts/vtk-handedness at two rotations, one
//! with all three angles non-zero). przsweep renders the same volume at the same angles; its
//! image must agree with VTK's far better (RMSE at least 3x lower) than either of its own
//! mirror images does. With a left-handed camera the agreement is the other way round.

mod support;

use std::path::Path;
use support::{read_image, run_ok};

const CHECK_TF: &str =
    "0:0,0,0,0;30:0,0,1,0.2;80:0,1,0,0.2;130:1,0,0,0.2;180:1,1,0,0.2;230:1,0,1,0.2;255:1,1,1,0.5";

/// RGB in [0, 1], rows top to bottom.
fn read_rgb(path: &Path) -> (usize, Vec<[f64; 3]>) {
    let pic = read_image(path);
    let px = pic
        .rgba
        .chunks(4)
        .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
        .collect();
    (pic.width, px)
}

fn rmse(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).powi(2)))
        .sum();
    (s / (3 * a.len()) as f64).sqrt()
}

/// `img` (w wide) mirrored left-right or top-bottom.
fn mirror(img: &[[f64; 3]], w: usize, left_right: bool) -> Vec<[f64; 3]> {
    let h = img.len() / w;
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            if left_right {
                img[y * w + (w - 1 - x)]
            } else {
                img[(h - 1 - y) * w + x]
            }
        })
        .collect()
}

#[test]
fn przsweep_agrees_with_vtk_not_with_its_mirror() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/handedness");
    let tmp = tempfile::tempdir().unwrap();
    let vol = data.join("asym_72x56x40_u8.raw");
    for rotate in ["20,-35,0", "60,20,75"] {
        let vtk = data.join(format!("vtk_{}.png", rotate.replace(',', "_")));
        let out = tmp.path().join("p.png");
        run_ok(
            tmp.path(),
            &[
                "render",
                vol.to_str().unwrap(),
                "--dims",
                "72,56,40",
                "--dtype",
                "u8",
                "--size",
                "128x128",
                "--rotate",
                rotate,
                "--tf",
                CHECK_TF,
                "--integrator",
                "trilinear",
                "--subdivide",
                "4",
                "--output",
                out.to_str().unwrap(),
            ],
        );
        let (w, ours) = read_rgb(&out);
        let (vw, theirs) = read_rgb(&vtk);
        assert_eq!((w, ours.len()), (vw, theirs.len()));
        let direct = rmse(&ours, &theirs);
        let lr = rmse(&mirror(&ours, w, true), &theirs);
        let tb = rmse(&mirror(&ours, w, false), &theirs);
        println!("--rotate {rotate}: RMSE vs VTK {direct:.4}, mirrored left-right {lr:.4}, top-bottom {tb:.4}");
        assert!(
            3.0 * direct < lr.min(tb),
            "--rotate {rotate}: RMSE {direct} against VTK, mirrors {lr} / {tb}"
        );
    }
}
