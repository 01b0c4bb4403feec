use super::*;

fn cam(size: [u32; 2], rotate: [f64; 3], zoom: f64) -> Camera {
    Camera { size, rotate, zoom }
}

#[test]
fn centre_maps_to_image_centre() {
    let v = View::new(
        &cam([200, 100], [30.0, 45.0, 10.0], 1.0),
        [11, 21, 31],
        [1.0, 0.5, 2.0],
    );
    let c = v.to_screen(DVec3::new(5.0, 10.0, 15.0));
    assert!((c.x - 100.0).abs() < 1e-9 && (c.y - 50.0).abs() < 1e-9 && c.z.abs() < 1e-9);
}

#[test]
fn rotation_order_is_z_y_x() {
    // Rx(90) takes +y to +z; then Rz(90) takes +x to +y.
    let v = View::new(
        &cam([100, 100], [90.0, 0.0, 90.0], 1.0),
        [3, 3, 3],
        [1.0; 3],
    );
    assert_eq!(v.rotation * DVec3::Y, DVec3::Z);
    assert_eq!(v.rotation * DVec3::X, DVec3::Y);
}

/// The grid corner nearest to the viewer among the 8 (smallest depth), as (i, j, k) in {0, 1}.
fn nearest_face_normal(rotate: [f64; 3]) -> (usize, bool) {
    let v = View::new(&cam([64, 64], rotate, 1.0), [9, 9, 9], [1.0; 3]);
    // The face centre with the smallest depth: axis a, side hi or lo.
    let mut best = (0, false, f64::INFINITY);
    for a in 0..3 {
        for hi in [false, true] {
            let mut g = DVec3::splat(4.0);
            g[a] = if hi { 8.0 } else { 0.0 };
            let d = v.to_screen(g).z;
            if d < best.2 {
                best = (a, hi, d);
            }
        }
    }
    (best.0, best.1)
}

#[test]
fn right_handed_frame_viewer_at_plus_z() {
    // No rotation: the viewer looks down -z onto the x-y plane, x right, y up.
    assert_eq!(nearest_face_normal([0.0; 3]), (2, true));
    let v = View::new(&cam([64, 64], [0.0; 3], 1.0), [9, 9, 9], [1.0; 3]);
    let o = v.to_screen(DVec3::ZERO);
    let x = v.to_screen(DVec3::X * 8.0);
    let y = v.to_screen(DVec3::Y * 8.0);
    assert!(x.x > o.x && x.y == o.y, "+x points right");
    assert!(
        y.y < o.y && y.x == o.x,
        "+y points up (row 0 is the top row)"
    );
    assert_eq!(v.ray_dir_world(), -DVec3::Z);
    // A quarter turn about x brings +y to the viewer; about y, -x; about z the front stays.
    assert_eq!(nearest_face_normal([90.0, 0.0, 0.0]), (1, true));
    assert_eq!(nearest_face_normal([-90.0, 0.0, 0.0]), (1, false));
    assert_eq!(nearest_face_normal([0.0, 90.0, 0.0]), (0, false));
    assert_eq!(nearest_face_normal([0.0, -90.0, 0.0]), (0, true));
    assert_eq!(nearest_face_normal([0.0, 0.0, 90.0]), (2, true));
    // ... and after the turn about z, +x points up on screen.
    let v = View::new(&cam([64, 64], [0.0, 0.0, 90.0], 1.0), [9, 9, 9], [1.0; 3]);
    let (o, x) = (v.to_screen(DVec3::ZERO), v.to_screen(DVec3::X * 8.0));
    assert!(x.y < o.y && x.x == o.x);
}

#[test]
fn quarter_turns_are_exact() {
    let v = View::new(&cam([64, 64], [90.0, 30.0, 0.0], 1.0), [9, 9, 9], [1.0; 3]);
    // Rays lie exactly in the k planes: the k component of the direction is exactly zero.
    assert_eq!(v.ray_dir_grid.z, 0.0);
    assert!(v.edge_on(2) && !v.edge_on(0) && !v.edge_on(1));
    let v = View::new(&cam([64, 64], [0.0, 90.0, 0.0], 1.0), [9, 9, 9], [1.0; 3]);
    assert_eq!(v.ray_dir_grid, DVec3::new(1.0, 0.0, 0.0));
    // 1e-9 degrees off is a real tilt, not snapped.
    let v = View::new(
        &cam([64, 64], [90.0 + 1e-9, 30.0, 0.0], 1.0),
        [9, 9, 9],
        [1.0; 3],
    );
    assert!(v.ray_dir_grid.z != 0.0);
}

#[test]
fn pixel_ray_hits_its_pixel_centre() {
    let axes = Axes::from_cols([[1.0, 0.0, 0.2], [0.0, -2.0, 0.0], [0.3, 0.0, 0.7]]);
    let v = View::new(&cam([64, 48], [12.0, -70.0, 33.0], 1.3), [9, 17, 5], axes);
    let (o, d) = v.pixel_ray(10, 7);
    let (go, gd) = v.grid_ray(10, 7);
    for t in [-3.0, 0.0, 4.5] {
        let p = o + d * t;
        let g = v.world_to_grid * p;
        assert!((g - (go + gd * t)).length() < 1e-9);
        let s = v.to_screen(g);
        assert!((s.x - 10.5).abs() < 1e-9 && (s.y - 7.5).abs() < 1e-9);
        assert!((s.z - t).abs() < 1e-9);
    }
}

#[test]
fn pixel_centre_on_a_grid_plane_is_exact() {
    // 65 vertices, odd width: the centre column's ray lies in the plane i = 32 exactly.
    let v = View::new(
        &cam([97, 97], [30.0, 0.0, 0.0], 1.0),
        [65, 65, 65],
        [1.0; 3],
    );
    let (o, d) = v.grid_ray(48, 10);
    assert_eq!(o.x, 32.0);
    assert_eq!(d.x, 0.0);
    let v = View::new(
        &cam([97, 97], [0.0, 90.0, 0.0], 1.0),
        [65, 65, 65],
        [0.5, 0.5, 0.5],
    );
    let (o, _) = v.grid_ray(48, 48);
    assert_eq!((o.y, o.z), (32.0, 32.0));
}

#[test]
fn box_fits_in_every_rotation() {
    let v = View::new(
        &cam([100, 80], [37.0, 11.0, 71.0], 1.0),
        [30, 5, 60],
        [1.0; 3],
    );
    for c in 0..8 {
        let g = DVec3::new(
            (c & 1) as f64 * 29.0,
            ((c >> 1) & 1) as f64 * 4.0,
            ((c >> 2) & 1) as f64 * 59.0,
        );
        let s = v.to_screen(g);
        assert!(s.x >= 0.0 && s.x <= 100.0 && s.y >= 0.0 && s.y <= 80.0);
    }
}

#[test]
fn sheared_grid_fits_by_its_longest_diagonal() {
    let axes = Axes::from_cols([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.8, 1.0]]);
    for rotate in [
        [0.0; 3],
        [30.0, 45.0, 0.0],
        [90.0, 0.0, 0.0],
        [10.0, 200.0, -40.0],
    ] {
        let v = View::new(&cam([100, 100], rotate, 1.0), [20, 20, 20], axes);
        for c in 0..8 {
            let g = DVec3::new(
                (c & 1) as f64 * 19.0,
                ((c >> 1) & 1) as f64 * 19.0,
                ((c >> 2) & 1) as f64 * 19.0,
            );
            let s = v.to_screen(g);
            assert!(s.x >= -1e-9 && s.x <= 100.0 + 1e-9 && s.y >= -1e-9 && s.y <= 100.0 + 1e-9);
        }
    }
}

#[test]
fn world_gradient_is_a_inverse_transpose() {
    // f(p) = w . p has grid gradient A^T w; the world gradient must come back as w.
    let axes = Axes::from_cols([[0.0, 2.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.5, 3.0]]);
    let v = View::new(&Camera::default(), [4, 4, 4], axes);
    let w = DVec3::new(0.3, -1.2, 2.0);
    let grid = v.axes.transpose() * w;
    assert!((v.world_gradient(grid) - w).length() < 1e-12);
}

#[test]
fn focus_pans_without_turning() {
    let axes = Axes::from_cols([[1.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.2, 2.0]]);
    let plain = View::new(&cam([90, 70], [25.0, -40.0, 10.0], 1.5), [11, 21, 9], axes);
    let focus = plain.axes * DVec3::new(2.0, 15.0, 7.0);
    let v = plain.with_focus(focus.to_array());
    // The focus lands on the image centre, at the depth it had.
    let s = v.to_screen(DVec3::new(2.0, 15.0, 7.0));
    assert!((s.x - 45.0).abs() < 1e-9 && (s.y - 35.0).abs() < 1e-9);
    assert!((s.z - plain.to_screen(DVec3::new(2.0, 15.0, 7.0)).z).abs() < 1e-12);
    // Rays still hit their pixel centres, and the centre pixel's ray meets the focus.
    let (o, d) = v.grid_ray(12, 50);
    let g = o + d * 1.7;
    let p = v.to_screen(g);
    assert!((p.x - 12.5).abs() < 1e-9 && (p.y - 50.5).abs() < 1e-9);
    // Focusing on the grid centre changes nothing.
    let same = plain.with_focus(plain.center.to_array());
    assert!((same.screen_offset - plain.screen_offset).length() < 1e-9);
}

#[test]
fn named_views_are_proper_rotations_looking_where_they_say() {
    for v in NamedView::ALL {
        let r = v.rotation();
        assert_eq!(r * r.transpose(), DMat3::IDENTITY);
        assert_eq!(r.determinant(), 1.0, "{v:?}");
        let (look, up) = v.look_and_up();
        // The viewer looks along -z of view space, +y is up.
        assert_eq!(r * look, -DVec3::Z, "{v:?}");
        assert_eq!(r * up, DVec3::Y, "{v:?}");
        assert_eq!(v.name().parse::<NamedView>(), Ok(v));
        assert_eq!(v.name().to_uppercase().parse::<NamedView>(), Ok(v));
    }
    assert!("front"
        .parse::<NamedView>()
        .unwrap_err()
        .contains("anterior"));
}

/// Which side of the image the world point `p` lands on: (right half, top half).
fn side(view: &View, p: DVec3) -> (bool, bool) {
    let s = view.to_screen(view.world_to_grid * p);
    (
        s.x > view.width as f64 / 2.0,
        s.y < view.height as f64 / 2.0,
    )
}

#[test]
fn a_left_anterior_superior_point_lands_where_anatomy_says() {
    // By anatomy (not by the formula): facing the subject (anterior) their left is on the
    // viewer's right; from behind, on the left; seen from their left side, their front points
    // left of the image, from the right side, right; from above with posterior up (Slicer),
    // their left is on the right and the front at the bottom; from below, anterior up.
    let expected = [
        (NamedView::Anterior, (true, true)),
        (NamedView::Posterior, (false, true)),
        (NamedView::Left, (false, true)),
        (NamedView::Right, (true, true)),
        (NamedView::Superior, (true, false)),
        (NamedView::Inferior, (true, true)),
    ];
    // An RAS grid and an LPS grid (i towards the left, j posterior) of the same box.
    let dims = [11, 13, 9];
    let ras = Axes::from_cols([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    let lps = Axes::from_cols([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]);
    // An oblique grid: RAS turned 30 degrees about z.
    let (s, c) = 30f64.to_radians().sin_cos();
    let oblique = Axes::from_cols([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]);
    for axes in [ras, lps, oblique] {
        for (v, want) in expected {
            let cam = cam([100, 80], [0.0; 3], 1.0);
            let view = View::with_rotation(&cam, dims, axes, view_rotation([0.0; 3], Some(v)));
            // 3 units to the subject's left, anterior and superior of the grid centre.
            let p = view.center + DVec3::new(-3.0, 3.0, 3.0);
            assert_eq!(side(&view, p), want, "{v:?} {axes:?}");
        }
    }
}

#[test]
fn rotate_turns_the_named_view_about_its_screen_axes() {
    // A quarter turn about the screen's vertical axis brings the subject's right side to the
    // viewer: the anterior view turned by rotate (0, 90, 0) is the right view.
    let turned = view_rotation([0.0, 90.0, 0.0], Some(NamedView::Anterior));
    assert_eq!(turned, NamedView::Right.rotation());
    // Half a turn: the posterior view; and without a view the angles alone.
    let half = view_rotation([0.0, 180.0, 0.0], Some(NamedView::Anterior));
    assert_eq!(half, NamedView::Posterior.rotation());
    assert_eq!(
        view_rotation([10.0, 20.0, 30.0], None),
        rotation_of([10.0, 20.0, 30.0])
    );
}

#[test]
fn orbit_frames_turn_about_the_screen_vertical() {
    let base = rotation_of([25.0, -40.0, 10.0]);
    assert_eq!(orbit_rotation(base, 0, 7), base);
    // Frame N/4 of an unrotated view is exactly rotate (0, 90, 0).
    assert_eq!(
        orbit_rotation(DMat3::IDENTITY, 2, 8),
        rotation_of([0.0, 90.0, 0.0])
    );
    // The screen's vertical (view y) is fixed: R^T y is the world axis of the turn.
    for f in 0..12 {
        let r = orbit_rotation(base, f, 12);
        let axis = r.transpose() * DVec3::Y;
        assert!((axis - base.transpose() * DVec3::Y).length() < 1e-12);
        let angle = (r * base.transpose()).x_axis;
        let want = (360.0 * f as f64 / 12.0).to_radians();
        assert!((angle.x - want.cos()).abs() < 1e-12 && (angle.z + want.sin()).abs() < 1e-12);
    }
}
