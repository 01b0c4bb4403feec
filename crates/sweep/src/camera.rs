//! The orthographic camera: rotation, scale, the affine map from grid coordinates to screen
//! pixels and depth, and every pixel's ray in grid coordinates (docs/model.md, "Camera").
//!
//! The frame is right-handed and is VTK's: view space is `q = R (p - c)` with `p = A g` the
//! world position of grid point `g`; the viewer sits at `q.z = +inf` and looks along `-z`,
//! `+x` is right and `+y` up on screen. Depth is `-q.z` (world units, growing away from the
//! viewer). Entries of `R` below [`SNAP`] are set to exactly zero, so that an axis-aligned
//! view (angles that are multiples of 90 degrees) is exactly axis-aligned: its rays lie
//! exactly in grid planes, which the boundary rule of `lattice` then decides.
//!
//! Named anatomical views ([`NamedView`], `--view`) and turntable frames ([`orbit_rotation`],
//! `--orbit`) are rotations composed with `R`: see [`view_rotation`].

use glam::{DMat3, DVec3};
use przsweep_octree::Axes;
use std::str::FromStr;

/// What the scene or command line says about the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width and height in pixels.
    pub size: [u32; 2],
    /// Rotation angles (ax, ay, az) in degrees; `R = Rz(az) * Ry(ay) * Rx(ax)`.
    pub rotate: [f64; 3],
    /// Zoom factor (1 fits the grid's longest body diagonal in min(W, H)).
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

/// Rotation-matrix entries and ray-direction components smaller than this (relative) are
/// taken as exactly zero: `cos(90 deg)` is 6e-17 in floating point, not 0.
pub const SNAP: f64 = 1e-12;

/// The camera applied to a volume: everything needed to map grid coordinates to the screen.
///
/// Screen coordinates are continuous pixel units: pixel `(px, py)` has its centre at
/// `(px + 0.5, py + 0.5)`. Depth is `-q.z` in world units, growing away from the viewer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// `R = Rz(az) * Ry(ay) * Rx(ax)`, entries below [`SNAP`] set to zero.
    pub rotation: DMat3,
    /// Centre of the grid in world units, `c = A (n - 1) / 2`.
    pub center: DVec3,
    /// The centre in grid coordinates, `(n - 1) / 2`.
    pub grid_center: DVec3,
    /// The axis matrix `A` (grid to world).
    pub axes: DMat3,
    /// `A^-1` (world to grid).
    pub world_to_grid: DMat3,
    /// Pixels per world unit, `s = zoom * min(W, H) / D`.
    pub scale: f64,
    /// Grid coordinates to screen: `screen = grid_to_screen * g + screen_offset`, rows are
    /// (X pixels, Y pixels, depth world units): `diag(s, -s, -1) R A`.
    pub grid_to_screen: DMat3,
    /// The constant part of the grid-to-screen map.
    pub screen_offset: DVec3,
    /// The ray direction in grid coordinates per world unit of depth, `A^-1 R^T (0, 0, -1)`,
    /// components below [`SNAP`] (relative) set to zero.
    pub ray_dir_grid: DVec3,
    /// Grid coordinates per unit of view x and view y on the plane of depth 0:
    /// the first two columns of `A^-1 R^T`.
    grid_per_view: [DVec3; 2],
    /// View-space `(x, y)` at the image centre: `R (focus - c)`, zero without a focus.
    pan: [f64; 2],
}

/// Rotation about x by `a` radians (right-handed, column vectors).
fn rot_x(a: f64) -> DMat3 {
    let (s, c) = snapped_sin_cos(a);
    DMat3::from_cols(DVec3::X, DVec3::new(0.0, c, s), DVec3::new(0.0, -s, c))
}

/// Rotation about y by `a` radians.
fn rot_y(a: f64) -> DMat3 {
    let (s, c) = snapped_sin_cos(a);
    DMat3::from_cols(DVec3::new(c, 0.0, -s), DVec3::Y, DVec3::new(s, 0.0, c))
}

/// Rotation about z by `a` radians.
fn rot_z(a: f64) -> DMat3 {
    let (s, c) = snapped_sin_cos(a);
    DMat3::from_cols(DVec3::new(c, s, 0.0), DVec3::new(-s, c, 0.0), DVec3::Z)
}

/// `(sin a, cos a)` with values below [`SNAP`] set to zero (and the other to exactly +-1).
fn snapped_sin_cos(a: f64) -> (f64, f64) {
    let (s, c) = a.sin_cos();
    if s.abs() < SNAP {
        (0.0, c.signum())
    } else if c.abs() < SNAP {
        (s.signum(), 0.0)
    } else {
        (s, c)
    }
}

/// `v` with every component below `tol` in magnitude set to zero.
fn snap_vec(v: DVec3, tol: f64) -> DVec3 {
    DVec3::from_array(v.to_array().map(|x| if x.abs() < tol { 0.0 } else { x }))
}

/// `m` with every entry below `tol` in magnitude set to zero.
fn snap_matrix(m: DMat3, tol: f64) -> DMat3 {
    DMat3::from_cols(
        snap_vec(m.x_axis, tol),
        snap_vec(m.y_axis, tol),
        snap_vec(m.z_axis, tol),
    )
}

/// The rotation `R = Rz(az) Ry(ay) Rx(ax)` of angles in degrees, snapped (see [`SNAP`]).
pub fn rotation_of(rotate: [f64; 3]) -> DMat3 {
    let [ax, ay, az] = rotate.map(f64::to_radians);
    snap_matrix(rot_z(az) * rot_y(ay) * rot_x(ax), SNAP)
}

/// The anatomical views of RAS data (3D Slicer's view buttons): where the viewer stands, and
/// which world direction points up on screen.
///
/// The world frame is RAS (+x towards the subject's right, +y anterior, +z superior) and the
/// camera's rotation acts on world positions `p = A g`, so a named view is one fixed rotation
/// in that frame: the axis matrix `A` (LPS, flipped, oblique grids) enters only through `p`.
/// Directions of view and up vectors are those of 3D Slicer's `vtkMRMLCameraNode::RotateTo`:
/// superior up for the four side views, posterior up seen from above (`superior`), anterior up
/// seen from below (`inferior`); screen right is `look x up`, VTK's rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NamedView {
    /// The viewer in front of the subject (at +y), looking along -y; the subject's left on the
    /// right of the image.
    Anterior,
    /// The viewer behind the subject (at -y), looking along +y.
    Posterior,
    /// The viewer at the subject's left (at -x), looking along +x; anterior to the left.
    Left,
    /// The viewer at the subject's right (at +x), looking along -x; anterior to the right.
    Right,
    /// The viewer above the head (at +z), looking along -z; posterior up.
    Superior,
    /// The viewer below the feet (at -z), looking along +z; anterior up.
    Inferior,
}

impl NamedView {
    /// Every named view.
    pub const ALL: [NamedView; 6] = [
        NamedView::Anterior,
        NamedView::Posterior,
        NamedView::Left,
        NamedView::Right,
        NamedView::Superior,
        NamedView::Inferior,
    ];

    /// The command-line and scene name (`anterior`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            NamedView::Anterior => "anterior",
            NamedView::Posterior => "posterior",
            NamedView::Left => "left",
            NamedView::Right => "right",
            NamedView::Superior => "superior",
            NamedView::Inferior => "inferior",
        }
    }

    /// The world (RAS) direction the viewer looks along and the world direction shown up.
    pub fn look_and_up(&self) -> (DVec3, DVec3) {
        match self {
            NamedView::Anterior => (-DVec3::Y, DVec3::Z),
            NamedView::Posterior => (DVec3::Y, DVec3::Z),
            NamedView::Left => (DVec3::X, DVec3::Z),
            NamedView::Right => (-DVec3::X, DVec3::Z),
            NamedView::Superior => (-DVec3::Z, -DVec3::Y),
            NamedView::Inferior => (DVec3::Z, DVec3::Y),
        }
    }

    /// The rotation `V` whose rows are the world directions of screen right (`look x up`), up
    /// and towards the viewer (`-look`): view space is `q = V (p - c)`. A proper rotation
    /// (determinant +1) with entries 0 and +-1.
    pub fn rotation(&self) -> DMat3 {
        let (look, up) = self.look_and_up();
        DMat3::from_cols(look.cross(up), up, -look).transpose()
    }
}

impl FromStr for NamedView {
    type Err = String;

    /// Parses a view name, case-insensitively.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.to_ascii_lowercase();
        NamedView::ALL
            .into_iter()
            .find(|v| v.name() == lower)
            .ok_or_else(|| {
                let names: Vec<&str> = NamedView::ALL.iter().map(|v| v.name()).collect();
                format!("unknown view {s:?} ({})", names.join(", "))
            })
    }
}

/// The camera rotation of `rotate` (degrees) after the named `view`: `R = Rz Ry Rx V`, so the
/// angles turn the volume about the axes of the named view's screen (x right, y up, z towards
/// the viewer); without a view `V = I`. Snapped (see [`SNAP`]).
pub fn view_rotation(rotate: [f64; 3], view: Option<NamedView>) -> DMat3 {
    let r = rotation_of(rotate);
    match view {
        Some(v) => snap_matrix(r * v.rotation(), SNAP),
        None => r,
    }
}

/// Frame `frame` of an `frames`-frame turntable about the view's vertical axis:
/// `Ry(360 frame / frames) R` (`--orbit`), snapped (see [`SNAP`]).
pub fn orbit_rotation(base: DMat3, frame: u32, frames: u32) -> DMat3 {
    let angle = 360.0 * f64::from(frame) / f64::from(frames.max(1));
    snap_matrix(rotation_of([0.0, angle, 0.0]) * base, SNAP)
}

impl View {
    /// Applies `camera` to a grid of `dims` vertices with axis matrix `axes` (a spacing
    /// `[sx, sy, sz]` converts to `diag(sx, sy, sz)`).
    pub fn new(camera: &Camera, dims: [usize; 3], axes: impl Into<Axes>) -> View {
        View::with_rotation(camera, dims, axes.into(), rotation_of(camera.rotate))
    }

    /// [`View::new`] with the rotation matrix given (a turntable frame, for one).
    pub fn with_rotation(camera: &Camera, dims: [usize; 3], axes: Axes, rotation: DMat3) -> View {
        let a = DMat3::from_cols_array_2d(&axes.cols);
        let world_to_grid = a.inverse();
        let grid_center = DVec3::from_array(dims.map(|n| (n as f64 - 1.0) * 0.5));
        let center = a * grid_center;
        // D: the longest of the four body diagonals E0 +- E1 +- E2, E_a = (n_a - 1) A e_a.
        let e: [DVec3; 3] = std::array::from_fn(|k| a.col(k) * (dims[k] as f64 - 1.0));
        let diag = [
            e[0] + e[1] + e[2],
            e[0] + e[1] - e[2],
            e[0] - e[1] + e[2],
            -e[0] + e[1] + e[2],
        ]
        .iter()
        .map(|d| d.length())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
        let [w, h] = camera.size;
        let scale = camera.zoom * (w.min(h) as f64) / diag;
        // q = R (A g - c); X = s q.x + W/2; Y = -s q.y + H/2; depth = -q.z.
        let flip = DMat3::from_diagonal(DVec3::new(scale, -scale, -1.0));
        let m = flip * rotation * a;
        let offset = -(flip * rotation * center) + DVec3::new(w as f64 * 0.5, h as f64 * 0.5, 0.0);
        let rt = rotation.transpose();
        let to_grid = world_to_grid * rt;
        let dir = -to_grid.col(2);
        let big = dir.abs().max_element();
        let ray_dir_grid = snap_vec(dir, SNAP * big);
        View {
            width: w,
            height: h,
            rotation,
            center,
            grid_center,
            axes: a,
            world_to_grid,
            scale,
            grid_to_screen: m,
            screen_offset: offset,
            ray_dir_grid,
            grid_per_view: [to_grid.col(0), to_grid.col(1)].map(|v| snap_vec(v, SNAP * big)),
            pan: [0.0; 2],
        }
    }

    /// The view panned so that the world point `focus` (same frame as `A (i, j, k)`) is at the
    /// image centre; the rotation still turns the volume about the grid centre `c`. Depth is
    /// unchanged: `-q.z` with `q = R (p - c)`.
    pub fn with_focus(self, focus: [f64; 3]) -> View {
        let f = self.rotation * (DVec3::from_array(focus) - self.center);
        let pan = [f.x, f.y];
        let d = [pan[0] - self.pan[0], pan[1] - self.pan[1]];
        // X = s (q.x - pan.x) + W/2, Y = -s (q.y - pan.y) + H/2.
        let offset = self.screen_offset + DVec3::new(-self.scale * d[0], self.scale * d[1], 0.0);
        View {
            pan,
            screen_offset: offset,
            ..self
        }
    }

    /// Screen position (X, Y in pixels) and depth (world units) of grid coordinates `g`.
    #[inline]
    pub fn to_screen(&self, g: DVec3) -> DVec3 {
        self.grid_to_screen * g + self.screen_offset
    }

    /// The direction rays travel, in world coordinates: `R^T (0, 0, -1)`.
    pub fn ray_dir_world(&self) -> DVec3 {
        -(self.rotation.transpose() * DVec3::Z)
    }

    /// Whether rays run inside the grid planes perpendicular to axis `axis` (the planes'
    /// faces are seen edge-on and cover nothing).
    #[inline]
    pub fn edge_on(&self, axis: usize) -> bool {
        self.ray_dir_grid[axis] == 0.0
    }

    /// The ray through the centre of pixel `(px, py)` in world space: the point at depth 0
    /// and the unit direction. Points along it are `origin + t * dir`, `t` the depth.
    pub fn pixel_ray(&self, px: u32, py: u32) -> (DVec3, DVec3) {
        let (x, y) = self.view_xy(px, py);
        let rt = self.rotation.transpose();
        (
            rt * DVec3::new(x, y, 0.0) + self.center,
            self.ray_dir_world(),
        )
    }

    /// View-space `(x, y)` of pixel `(px, py)`'s centre: `x = (px + 0.5 - W/2) / s`,
    /// `y = -(py + 0.5 - H/2) / s`, plus the pan of [`View::with_focus`].
    #[inline]
    pub fn view_xy(&self, px: u32, py: u32) -> (f64, f64) {
        let x = (px as f64 + 0.5 - self.width as f64 * 0.5) / self.scale + self.pan[0];
        let y = -(py as f64 + 0.5 - self.height as f64 * 0.5) / self.scale + self.pan[1];
        (x, y)
    }

    /// The ray of pixel `(px, py)` in grid coordinates: the grid point at depth 0 (computed
    /// as `A^-1 R^T (x, y, 0) + (n - 1) / 2`, so a pixel centre on a grid plane of an
    /// axis-aligned view gives that plane's coordinate exactly) and [`View::ray_dir_grid`].
    /// Every engine and the boundary rule use this one computation.
    #[inline]
    pub fn grid_ray(&self, px: u32, py: u32) -> (DVec3, DVec3) {
        let (x, y) = self.view_xy(px, py);
        let [gx, gy] = self.grid_per_view;
        let o = DVec3::new(
            gx.x * x + gy.x * y + self.grid_center.x,
            gx.y * x + gy.y * y + self.grid_center.y,
            gx.z * x + gy.z * y + self.grid_center.z,
        );
        (o, self.ray_dir_grid)
    }

    /// The world gradient of a field whose gradient in grid coordinates (per index step) is
    /// `g`: `A^-T g` (the chain rule through `p = A g`).
    #[inline]
    pub fn world_gradient(&self, g: DVec3) -> DVec3 {
        self.world_to_grid.transpose() * g
    }
}

#[cfg(test)]
#[path = "camera_tests.rs"]
mod tests;
