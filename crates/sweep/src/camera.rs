//! The orthographic camera of SPEC.md section 2: rotation, scale, and the affine map from
//! grid coordinates to screen pixels and depth.

use glam::{DMat3, DVec3};

/// What the scene or command line says about the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width and height in pixels.
    pub size: [u32; 2],
    /// Rotation angles (ax, ay, az) in degrees; `R = Rz(az) * Ry(ay) * Rx(ax)`.
    pub rotate: [f64; 3],
    /// Zoom factor (1 fits the volume's box diagonal in min(W, H)).
    pub zoom: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            size: [512, 512],
            rotate: [0.0; 3],
            zoom: 1.0,
        }
    }
}

/// The camera applied to a volume: everything needed to map grid coordinates to the screen.
///
/// Screen coordinates are continuous pixel units: pixel `(px, py)` has its centre at
/// `(px + 0.5, py + 0.5)`. Depth is view-space z in world units, growing away from the viewer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// `R = Rz(az) * Ry(ay) * Rx(ax)`.
    pub rotation: DMat3,
    /// Centre of the grid's box in world units.
    pub center: DVec3,
    /// Sample spacing (world units per grid step) per axis.
    pub spacing: DVec3,
    /// Pixels per world unit, `s = zoom * min(W, H) / D`.
    pub scale: f64,
    /// Grid coordinates to screen: `screen = grid_to_screen * g + screen_offset`, rows are
    /// (X pixels, Y pixels, depth world units).
    pub grid_to_screen: DMat3,
    /// The constant part of the grid-to-screen map.
    pub screen_offset: DVec3,
}

/// Rotation about x by `a` radians (right-handed, column vectors).
fn rot_x(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    DMat3::from_cols(DVec3::X, DVec3::new(0.0, c, s), DVec3::new(0.0, -s, c))
}

/// Rotation about y by `a` radians.
fn rot_y(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    DMat3::from_cols(DVec3::new(c, 0.0, -s), DVec3::Y, DVec3::new(s, 0.0, c))
}

/// Rotation about z by `a` radians.
fn rot_z(a: f64) -> DMat3 {
    let (s, c) = a.sin_cos();
    DMat3::from_cols(DVec3::new(c, s, 0.0), DVec3::new(-s, c, 0.0), DVec3::Z)
}

impl View {
    /// Applies `camera` to a volume of `dims` vertices with `spacing` (SPEC.md section 2).
    pub fn new(camera: &Camera, dims: [usize; 3], spacing: [f64; 3]) -> View {
        let spacing = DVec3::from_array(spacing);
        let extent = DVec3::new(
            (dims[0] as f64 - 1.0) * spacing.x,
            (dims[1] as f64 - 1.0) * spacing.y,
            (dims[2] as f64 - 1.0) * spacing.z,
        );
        let center = extent * 0.5;
        let diag = extent.length().max(f64::MIN_POSITIVE);
        let [w, h] = camera.size;
        let scale = camera.zoom * (w.min(h) as f64) / diag;
        let [ax, ay, az] = camera.rotate.map(f64::to_radians);
        let rotation = rot_z(az) * rot_y(ay) * rot_x(ax);
        // q = R (S g - c); X = s q.x + W/2; Y = -s q.y + H/2; depth = q.z.
        let flip = DMat3::from_diagonal(DVec3::new(scale, -scale, 1.0));
        let m = flip * rotation * DMat3::from_diagonal(spacing);
        let offset = -(flip * rotation * center) + DVec3::new(w as f64 * 0.5, h as f64 * 0.5, 0.0);
        View {
            width: w,
            height: h,
            rotation,
            center,
            spacing,
            scale,
            grid_to_screen: m,
            screen_offset: offset,
        }
    }

    /// Screen position (X, Y in pixels) and depth (world units) of grid coordinates `g`.
    #[inline]
    pub fn to_screen(&self, g: DVec3) -> DVec3 {
        self.grid_to_screen * g + self.screen_offset
    }

    /// The direction rays travel, in world (= grid axes) coordinates: `R^T (0, 0, 1)`.
    pub fn ray_dir_world(&self) -> DVec3 {
        self.rotation.transpose() * DVec3::Z
    }

    /// The ray through the centre of pixel `(px, py)`: a world-space point at view depth 0
    /// and the unit world-space direction. Points along it are `origin + t * dir`, `t` in
    /// world units; the volume lies at `t` in roughly `[-D/2, D/2]`.
    pub fn pixel_ray(&self, px: u32, py: u32) -> (DVec3, DVec3) {
        let x = (px as f64 + 0.5 - self.width as f64 * 0.5) / self.scale;
        let y = -(py as f64 + 0.5 - self.height as f64 * 0.5) / self.scale;
        let rt = self.rotation.transpose();
        (rt * DVec3::new(x, y, 0.0) + self.center, rt * DVec3::Z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_maps_to_image_centre() {
        let cam = Camera {
            size: [200, 100],
            rotate: [30.0, 45.0, 10.0],
            zoom: 1.0,
        };
        let v = View::new(&cam, [11, 21, 31], [1.0, 0.5, 2.0]);
        let c = v.to_screen(DVec3::new(5.0, 10.0, 15.0));
        assert!((c.x - 100.0).abs() < 1e-9 && (c.y - 50.0).abs() < 1e-9 && c.z.abs() < 1e-9);
    }

    #[test]
    fn rotation_order_is_z_y_x() {
        // Rx(90) takes +y to +z; then Rz(90) takes +x to +y.
        let cam = Camera {
            size: [100, 100],
            rotate: [90.0, 0.0, 90.0],
            zoom: 1.0,
        };
        let v = View::new(&cam, [3, 3, 3], [1.0; 3]);
        let y = v.rotation * DVec3::Y;
        assert!((y - DVec3::Z).length() < 1e-12);
        let x = v.rotation * DVec3::X;
        assert!((x - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn pixel_ray_hits_its_pixel_centre() {
        let cam = Camera {
            size: [64, 48],
            rotate: [12.0, -70.0, 33.0],
            zoom: 1.3,
        };
        let v = View::new(&cam, [9, 17, 5], [1.0, 2.0, 0.7]);
        let (o, d) = v.pixel_ray(10, 7);
        for t in [-3.0, 0.0, 4.5] {
            let p = o + d * t;
            let s = v.to_screen(p / v.spacing);
            assert!((s.x - 10.5).abs() < 1e-9 && (s.y - 7.5).abs() < 1e-9);
            assert!((s.z - t).abs() < 1e-9);
        }
    }

    #[test]
    fn box_fits_in_every_rotation() {
        let cam = Camera {
            size: [100, 80],
            rotate: [37.0, 11.0, 71.0],
            zoom: 1.0,
        };
        let v = View::new(&cam, [30, 5, 60], [1.0; 3]);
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
}
