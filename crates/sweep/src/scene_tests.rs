//! Tests of the scene file: parsing, every key's checks and the error lines.

use super::*;

fn parse(text: &str) -> Result<Scene, Error> {
    Scene::from_toml_str(text, Path::new("scene.toml"))
}

fn err(text: &str) -> String {
    let e = parse(text).unwrap_err();
    assert_eq!(e.path(), Path::new("scene.toml"));
    let s = e.to_string();
    assert!(!s.contains('\n'), "multi-line error: {s}");
    s
}

const SPEC_EXAMPLE: &str = r#"
[camera]
size = [800, 600]        # W, H in pixels
rotate = [90.0, 0.0, 0.0] # degrees about x, y, z (section 2)
zoom = 1.5

[transfer]
# value, r, g, b, extinction per world unit
points = [[40, 0.0, 0.0, 0.0, 0.0], [60, 1.0, 0.6, 0.3, 0.08], [80, 1.0, 1.0, 1.0, 0.0]]

[render]
integrator = "exact"
background = [0.0, 0.1, 0.2]
"#;

#[test]
fn parses_the_spec_example() {
    let s = parse(SPEC_EXAMPLE).unwrap();
    assert_eq!(s.camera.size, [800, 600]);
    assert_eq!(s.camera.rotate, [90.0, 0.0, 0.0]);
    assert_eq!(s.camera.zoom, 1.5);
    let tf = s.transfer.unwrap();
    assert_eq!(tf.points().len(), 3);
    assert_eq!(
        tf.points()[1],
        ControlPoint {
            v: 60.0,
            rgb: [1.0, 0.6, 0.3],
            tau: 0.08
        }
    );
    assert_eq!(s.integrator, IntegratorKind::Exact);
    assert_eq!(s.background, [0.0, 0.1, 0.2]);
    assert_eq!(s.shading, None);
}

#[test]
fn view_and_fit_are_read_and_checked() {
    let s = parse("[camera]\nview = \"Superior\"\nfit = true\n").unwrap();
    assert_eq!(s.view, Some(NamedView::Superior));
    assert!(s.fit);
    let s = parse("[camera]\nzoom = 2.0\nfit = false\n").unwrap();
    assert!(!s.fit && s.view.is_none());
    assert!(err("[camera]\nview = \"front\"\n").contains("[camera] view: unknown view"));
    assert!(err("[camera]\nfit = true\nzoom = 2.0\n").contains("not both"));
    assert!(err("[camera]\nfit = true\nfocus = [1, 2, 3]\n").contains("not both"));
    assert!(err("[camera]\nfit = 1\n").contains("line 2"));
}

#[test]
fn focus_is_three_finite_numbers() {
    let s = parse("[camera]\nfocus = [1.0, -2.5, 30.0]\n").unwrap();
    assert_eq!(s.focus, Some([1.0, -2.5, 30.0]));
    assert!(parse("[camera]\nfocus = [1.0, 2.0]\n").is_err());
    assert!(parse("[camera]\nfocus = [1.0, 2.0, nan]\n").is_err());
}

#[test]
fn engine_key_parses_and_rejects_unknown_names() {
    assert_eq!(parse("").unwrap().engine, Engine::Traverse);
    let s = parse("[render]\nengine = \"sweep\"\n").unwrap();
    assert_eq!(s.engine, Engine::Sweep);
    let s = parse("[render]\nengine = \"traverse\"\n").unwrap();
    assert_eq!(s.engine, Engine::Traverse);
    let e = err("[render]\nengine = \"raycast\"\n");
    assert!(
        e.contains("[render] engine") && e.contains("unknown engine"),
        "{e}"
    );
}

#[test]
fn empty_scene_gets_defaults() {
    let s = parse("").unwrap();
    assert_eq!(s, Scene::default());
    assert_eq!(s.integrator, IntegratorKind::Exact);
    assert!(s.transfer.is_none());
}

#[test]
fn slices_takes_slice_step() {
    let s = parse("[render]\nintegrator = \"slices\"\nslice_step = 3\n").unwrap();
    assert_eq!(s.integrator, IntegratorKind::Slices { step: 3 });
    let s = parse("[render]\nintegrator = \"slices\"\n").unwrap();
    assert_eq!(s.integrator, IntegratorKind::Slices { step: 1 });
    assert!(err("[render]\nslice_step = 0\n").contains("slice_step"));
    assert!(err("[render]\nslice_step = 5000\n").contains("slice_step"));
}

#[test]
fn trilinear_takes_subdivide() {
    let s = parse("[render]\nintegrator = \"trilinear\"\nsubdivide = 7\n").unwrap();
    assert_eq!(s.integrator, IntegratorKind::Trilinear { subdivide: 7 });
    let s = parse("[render]\nintegrator = \"trilinear\"\n").unwrap();
    assert_eq!(s.integrator, IntegratorKind::Trilinear { subdivide: 4 });
    let s = parse("[render]\nintegrator = \"average\"\nsubdivide = 3\n").unwrap();
    assert_eq!(
        (s.integrator, s.subdivide),
        (IntegratorKind::Average, Some(3))
    );
    assert!(err("[render]\nsubdivide = 0\n").contains("subdivide"));
}

#[test]
fn shading_table_gets_defaults() {
    let s = parse("[shading]\ndiffuse = 0.5\nlight = [1.0, 0.0, 0.0]\n").unwrap();
    let sh = s.shading.unwrap();
    assert_eq!(sh.diffuse, 0.5);
    assert_eq!(sh.light, [1.0, 0.0, 0.0]);
    assert_eq!(sh.ambient, Shading::default().ambient);
    assert!(err("[shading]\nlight = [0.0, 0.0, 0.0]\n").contains("light"));
    assert!(err("[shading]\nambient = -1.0\n").contains("ambient"));
    assert!(err("[shading]\nglow = 1.0\n").contains("glow"));
}

#[test]
fn unknown_keys_and_tables_are_errors_with_position() {
    let e = err("[camera]\nsize = [10, 10]\nfov = 30\n");
    assert!(
        e.starts_with("scene.toml: ") && e.contains("fov") && e.contains("line 3"),
        "{e}"
    );
    assert!(err("[lights]\nx = 1\n").contains("lights"));
    assert!(err("[render]\ncolour = 1\n").contains("colour"));
    let e = err("[camera\nsize = 3");
    assert!(e.contains("line 1"), "{e}");
}

#[test]
fn bad_transfer_points_are_errors() {
    let e = err("[transfer]\npoints = [[10, 0, 0, 0, 0], [5, 1, 1, 1, 1]]\n");
    assert!(
        e.contains("control point 2") && e.contains("not strictly increasing"),
        "{e}"
    );
    assert!(err("[transfer]\npoints = [[10, 0, 0, 0]]\n").contains("expected 5 numbers"));
    assert!(err("[transfer]\npoints = [[10, 0, 0, 0, 0, 1]]\n").contains("found 6"));
    assert!(err("[transfer]\npoints = [[10, 0, 0, 0, -1]]\n").contains("negative"));
    assert!(err("[transfer]\npoints = [[nan, 0, 0, 0, 1]]\n").contains("finite"));
    assert!(err("[transfer]\npoints = [[inf, 0, 0, 0, 1]]\n").contains("finite"));
    assert!(err("[transfer]\npoints = [[1, 2, 0, 0, 1]]\n").contains("[0, 1]"));
    assert!(err("[transfer]\npoints = []\n").contains("at least one"));
    assert!(err("[transfer]\npoints = [[1, \"red\", 0, 0, 1]]\n").contains("line 2"));
}

#[test]
fn impossible_sizes_and_bad_camera_are_errors() {
    for size in ["[0, 10]", "[10, 0]", "[40000, 10]", "[20000, 20000]"] {
        let e = err(&format!("[camera]\nsize = {size}\n"));
        assert!(e.contains("impossible image size"), "{e}");
    }
    assert!(parse("[camera]\nsize = [16384, 16384]\n").is_ok());
    assert!(err("[camera]\nsize = [-5, 10]\n").contains("line 2"));
    assert!(err("[camera]\nsize = [5, 10, 3]\n").contains("expected 2 numbers, found 3"));
    assert!(err("[camera]\nrotate = [5, 10]\n").contains("expected 3 numbers"));
    assert!(err("[render]\nbackground = [0, 0, 0, 1]\n").contains("found 4"));
    assert!(err("[shading]\nlight = [0, 1]\n").contains("light"));
    assert!(err("[camera]\nzoom = 0.0\n").contains("zoom"));
    assert!(err("[camera]\nrotate = [nan, 0, 0]\n").contains("rotate"));
    assert!(err("[render]\nintegrator = \"cubic\"\n").contains("unknown integrator"));
    assert!(err("[render]\nbackground = [0, 2, 0]\n").contains("background"));
}

#[test]
fn load_names_the_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("none.toml");
    let e = Scene::load(&path).unwrap_err();
    assert_eq!(e.path(), path);
    assert!(e.message().contains("no such file"));
    std::fs::write(&path, SPEC_EXAMPLE).unwrap();
    assert_eq!(Scene::load(&path).unwrap().camera.size, [800, 600]);
}

#[test]
fn default_transfer_covers_the_upper_range() {
    let tf = default_transfer_for_range(0.0, 255.0);
    assert!(tf.is_zero_on(0.0, 100.0));
    assert!(!tf.is_zero_on(200.0, 255.0));
    assert_eq!(tf.eval(255.0).1, 0.2);
    assert!(default_transfer_for_range(3.0, 3.0).eval(3.0).1 > 0.0);
    assert!(!default_transfer_for_range(f64::NAN, 1.0)
        .points()
        .is_empty());
}
