use super::*;
use crate::camera::{orbit_rotation, rotation_of};
use crate::test_fields::{tf, vertex_volume};

/// The screen bounding rectangle (x0, x1, y0, y1) of the boxes' corners under `view`.
fn screen_rect(view: &View, axes: &Axes, boxes: &[GridBox]) -> (f64, f64, f64, f64) {
    let mut r = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in world_corners(*axes, boxes) {
        let s = view.to_screen(view.world_to_grid * p);
        r = (r.0.min(s.x), r.1.max(s.x), r.2.min(s.y), r.3.max(s.y));
    }
    r
}

fn fitted(camera: &Camera, dims: [usize; 3], axes: Axes, rotation: DMat3, fit: Fit) -> View {
    let cam = Camera {
        zoom: fit.zoom,
        ..*camera
    };
    View::with_rotation(&cam, dims, axes, rotation).with_focus(fit.focus)
}

#[test]
fn a_fitted_frame_is_centred_and_fills_the_limiting_side() {
    let axes = Axes::from_cols([[1.0, 0.0, 0.1], [0.0, -0.8, 0.0], [0.2, 0.0, 1.5]]);
    let dims = [40, 30, 20];
    let boxes = [([24, 8, 4], [32, 16, 8]), ([30, 10, 6], [36, 14, 12])];
    for (size, rotate) in [([200, 100], [0.0; 3]), ([90, 160], [30.0, -50.0, 20.0])] {
        let camera = Camera {
            size,
            rotate,
            zoom: 1.0,
        };
        let r = rotation_of(rotate);
        let fit = fit_frame(&camera, dims, axes, r, &boxes).unwrap();
        let view = fitted(&camera, dims, axes, r, fit);
        let (x0, x1, y0, y1) = screen_rect(&view, &axes, &boxes);
        let (w, h) = (size[0] as f64, size[1] as f64);
        assert!(
            ((x0 + x1) / 2.0 - w / 2.0).abs() < 1e-9 && ((y0 + y1) / 2.0 - h / 2.0).abs() < 1e-9
        );
        // One side fills 90% exactly, the other at most that.
        let (fx, fy) = ((x1 - x0) / w, (y1 - y0) / h);
        assert!((fx.max(fy) - FIT_FILL).abs() < 1e-9, "{fx} {fy}");
        assert!(fx <= FIT_FILL + 1e-9 && fy <= FIT_FILL + 1e-9);
    }
}

#[test]
fn a_turntable_fit_keeps_every_frame_inside_and_is_tight() {
    let axes = Axes::from_cols([[0.5, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]);
    let dims = [64, 40, 30];
    let boxes = [([40, 0, 16], [56, 8, 24])];
    let camera = Camera {
        size: [120, 100],
        rotate: [20.0, 0.0, 10.0],
        zoom: 1.0,
    };
    let base = rotation_of(camera.rotate);
    let fit = fit_turntable(&camera, dims, axes, base, &boxes).unwrap();
    let mut widest: f64 = 0.0;
    let n = 720;
    for f in 0..n {
        let r = orbit_rotation(base, f, n);
        let view = fitted(&camera, dims, axes, r, fit);
        let (x0, x1, y0, y1) = screen_rect(&view, &axes, &boxes);
        let m = (1.0 - FIT_FILL) / 2.0;
        assert!(
            x0 >= 120.0 * m - 1e-9 && x1 <= 120.0 * (1.0 - m) + 1e-9,
            "frame {f}"
        );
        assert!(
            y0 >= 100.0 * m - 1e-9 && y1 <= 100.0 * (1.0 - m) + 1e-9,
            "frame {f}"
        );
        widest = widest.max((120.0 / 2.0 - x0).max(x1 - 120.0 / 2.0) / 60.0);
        widest = widest.max((100.0 / 2.0 - y0).max(y1 - 100.0 / 2.0) / 50.0);
    }
    // Some frame reaches the margin (to the angular sampling of 0.5 degrees).
    assert!(widest > FIT_FILL - 2e-3, "{widest}");
}

#[test]
fn visible_boxes_are_the_leaves_the_transfer_function_sees() {
    // Non-zero only strictly inside cells [16, 24)^3 of leaf size 8: only that leaf's range
    // reaches above 0 (its neighbours' shared faces hold 0).
    let inside = |i: usize| (17..24).contains(&i);
    let vol = vertex_volume([41, 41, 41], [1.0; 3], 8, |i, j, k| {
        if inside(i) && inside(j) && inside(k) {
            1.0
        } else {
            0.0
        }
    });
    let t = tf(&[(0.0, [1.0; 3], 0.0), (1.0, [1.0; 3], 2.0)]);
    assert_eq!(visible_boxes(&vol, &t), vec![([16, 16, 16], [24, 24, 24])]);
    // A transfer function zero everywhere sees nothing, and nothing fits.
    let none = tf(&[(0.0, [1.0; 3], 0.0), (1.0, [1.0; 3], 0.0)]);
    assert!(visible_boxes(&vol, &none).is_empty());
    let camera = Camera::default();
    let axes = Axes::from([1.0; 3]);
    assert_eq!(
        fit_frame(&camera, [41; 3], axes, DMat3::IDENTITY, &[]),
        None
    );
    assert_eq!(
        fit_turntable(&camera, [41; 3], axes, DMat3::IDENTITY, &[]),
        None
    );
}
