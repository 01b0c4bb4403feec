//! The slow, independent reference renderer: a fine fixed-step ray marcher through the
//! trilinear field that integrates the emission-absorption model (docs/model.md) directly,
//! for tests and accuracy runs.
//!
//! Each pixel's ray, in grid coordinates ([`View::grid_ray`]), is clipped to the grid's box
//! `[0, n - 1]` by the slab method (a ray inside a boundary plane is inside under the
//! half-open rule of `lattice`: `0 <= g < n - 1`) and cut into `m = ceil(chord / step)` equal steps of `h = chord / m <= step`.
//! On each step the transfer function is taken at the midpoint value `s_mid` of the
//! trilinear field (interpolated here from [`InCoreVolume::sample`], not shared with the
//! sweep) and the step integrated exactly for that constant colour and extinction:
//!
//! ```text
//! L += T_k c(s_mid) (1 - exp(-tau(s_mid) h)),   T_(k+1) = T_k exp(-tau(s_mid) h).
//! ```
//!
//! This is the midpoint rule on the optical depth and on the emission integral, so where
//! `c(s(t))` and `tau(s(t))` are smooth it converges to the exact integral with error
//! `O(h^2)`; kinks (control points, cell faces) keep `O(h^2)`, and a jump (a transfer
//! function end point with non-zero extinction) costs `O(h)` per jump.
//!
//! With shading ([`reference_ray_shaded`]) the colour at each midpoint is shaded as
//! `docs/shading.md` and `crate::shading` define it, from the gradient of the trilinear
//! field's vertex central differences ([`gradient_at`], implemented here independently of
//! the sweep's): `c_shaded = min(1, c (ka + kd |n.l|) + ks |n.h|^shininess)`.

use crate::camera::View;
use crate::integrate::Rgba;
use crate::scene::Shading;
use crate::transfer::TransferFunction;
use glam::DVec3;
use przsweep_octree::bricks::{BrickSource, InCoreVolume};
use rayon::prelude::*;

/// Transparency below which a ray is considered opaque and marching stops.
const OPAQUE_T: f64 = 1e-15;

/// The cell holding grid coordinates `g` (clamped to the grid's box): its lowest vertex, in
/// `0..=n-2` per axis so that the upper vertex exists, and `g`'s offset from it.
fn cell_at(dims: [usize; 3], g: DVec3) -> ([usize; 3], [f64; 3]) {
    let mut base = [0usize; 3];
    let mut frac = [0.0f64; 3];
    for axis in 0..3 {
        let x = g[axis].clamp(0.0, (dims[axis] - 1) as f64);
        let i = (x.floor() as usize).min(dims[axis].saturating_sub(2));
        base[axis] = i;
        frac[axis] = x - i as f64;
    }
    (base, frac)
}

/// The trilinear field of the volume (docs/model.md) at grid coordinates `g` (vertex `(i,j,k)` at
/// `g = (i,j,k)`), clamped to the grid's box.
pub fn trilinear_at(volume: &InCoreVolume, g: DVec3) -> f64 {
    let (base, frac) = cell_at(volume.info().dims, g);
    let [i, j, k] = base;
    let [fx, fy, fz] = frac;
    let s = |di: usize, dj: usize, dk: usize| volume.sample(i + di, j + dj, k + dk) as f64;
    let lerp = |a: f64, b: f64, w: f64| a + (b - a) * w;
    let x00 = lerp(s(0, 0, 0), s(1, 0, 0), fx);
    let x10 = lerp(s(0, 1, 0), s(1, 1, 0), fx);
    let x01 = lerp(s(0, 0, 1), s(1, 0, 1), fx);
    let x11 = lerp(s(0, 1, 1), s(1, 1, 1), fx);
    lerp(lerp(x00, x10, fy), lerp(x01, x11, fy), fz)
}

/// The vertex gradient of `volume` at vertex `(i, j, k)` in world units: central
/// differences `(f[i+1] - f[i-1]) / 2` per grid step inside, one-sided `f[1] - f[0]`,
/// `f[n-1] - f[n-2]` on the border, taken to world units by `A^-T` (docs/shading.md).
pub fn vertex_gradient(volume: &InCoreVolume, v: [usize; 3]) -> DVec3 {
    let info = volume.info();
    let a_inv_t = glam::DMat3::from_cols_array_2d(&info.axes.cols)
        .inverse()
        .transpose();
    let mut g = DVec3::ZERO;
    for axis in 0..3 {
        let n = info.dims[axis];
        if n < 2 {
            continue;
        }
        let at = |i: usize| {
            let mut p = v;
            p[axis] = i;
            volume.sample(p[0], p[1], p[2]) as f64
        };
        let (lo, hi) = (v[axis].saturating_sub(1), (v[axis] + 1).min(n - 1));
        // One-sided at the border (hi - lo = 1), central inside (hi - lo = 2).
        g[axis] = (at(hi) - at(lo)) / (hi - lo) as f64;
    }
    a_inv_t * g
}

/// The gradient at grid coordinates `g`: the trilinear interpolation of the 8 vertex
/// gradients ([`vertex_gradient`]) of the cell [`trilinear_at`] would use.
pub fn gradient_at(volume: &InCoreVolume, g: DVec3) -> DVec3 {
    let dims = volume.info().dims;
    let (base, frac) = cell_at(dims, g);
    let mut out = DVec3::ZERO;
    for corner in 0..8usize {
        let bit = |a: usize| (corner >> a) & 1;
        let v: [usize; 3] = std::array::from_fn(|a| (base[a] + bit(a)).min(dims[a] - 1));
        let w: f64 = (0..3)
            .map(|a| if bit(a) == 1 { frac[a] } else { 1.0 - frac[a] })
            .product();
        out += w * vertex_gradient(volume, v);
    }
    out
}

/// Blinn–Phong of docs/shading.md on colour `c` with world gradient `grad`, light `l` and
/// half vector `h` (world, unit or zero).
fn shaded_colour(c: [f64; 3], grad: DVec3, s: &Shading, l: DVec3, h: DVec3) -> [f64; 3] {
    let len = grad.length();
    if len.is_nan() || len < 1e-12 {
        return c.map(|x| (x * (s.ambient + s.diffuse)).min(1.0));
    }
    let n = grad / len;
    let factor = s.ambient + s.diffuse * n.dot(l).abs();
    let specular = s.specular * n.dot(h).abs().powf(s.shininess);
    c.map(|x| (x * factor + specular).min(1.0))
}

/// The ray parameters `(t_in, t_out)` where `origin + t dir` is inside the box
/// `[0, extent]` (slab method), or `None` if it misses the box. A ray parallel to a slab
/// (`dir[a] == 0`) is inside it when `0 <= origin[a] < extent[a]` (half-open, the rule of
/// `lattice`).
pub fn clip_to_box(origin: DVec3, dir: DVec3, extent: DVec3) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for axis in 0..3 {
        let (o, d, e) = (origin[axis], dir[axis], extent[axis]);
        if d == 0.0 {
            if !(0.0..e).contains(&o) {
                return None;
            }
        } else {
            let (a, b) = ((0.0 - o) / d, (e - o) / d);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    (t1 > t0).then_some((t0, t1))
}

/// One ray's march, shared by the composite and the mode references: the ray
/// `g(t) = origin + t dir` in grid coordinates (`t` the depth in world units) over its chord
/// `[t_in, t_in + steps h]`, cut into `steps` equal steps of `h`.
pub(crate) struct March {
    /// The ray's origin in grid coordinates.
    pub(crate) origin: DVec3,
    /// The ray's direction in grid units per world unit of depth.
    pub(crate) dir: DVec3,
    /// The depth where the chord starts.
    pub(crate) t_in: f64,
    /// The chord's length, `steps h`.
    pub(crate) chord: f64,
    /// The step length.
    pub(crate) h: f64,
    /// How many steps (at least 1).
    pub(crate) steps: u64,
}

/// The march of pixel `(px, py)`'s ray (see the module doc): its chord in the grid's box
/// ([`clip_to_box`]) cut to the depths in `window`, in `ceil(chord / step)` equal steps; a
/// non-positive or non-finite `step` would never finish, so it takes the whole chord as one
/// step. `None` where the cut chord is empty (or NaN).
pub(crate) fn march(
    volume: &InCoreVolume,
    view: &View,
    (px, py): (u32, u32),
    step: f64,
    window: (f64, f64),
) -> Option<March> {
    let extent = DVec3::from_array(volume.info().dims.map(|n| (n - 1) as f64));
    let (origin, dir) = view.grid_ray(px, py);
    let (t_in, t_out) = clip_to_box(origin, dir, extent)?;
    let (t_in, t_out) = (t_in.max(window.0), t_out.min(window.1));
    if t_in.is_nan() || t_out.is_nan() || t_out <= t_in {
        return None;
    }
    let chord = t_out - t_in;
    let steps = if step > 0.0 && step.is_finite() {
        (chord / step).ceil().max(1.0)
    } else {
        1.0
    };
    Some(March {
        origin,
        dir,
        t_in,
        chord,
        h: chord / steps,
        steps: steps as u64,
    })
}

/// The image of `pixel(px, py)` over `view`'s pixels, rows top to bottom, parallel over
/// rows: how every reference image is made.
pub(crate) fn render_pixels(view: &View, pixel: impl Fn(u32, u32) -> Rgba + Sync) -> Vec<[f32; 4]> {
    let (w, h) = (view.width as usize, view.height as usize);
    let mut image = vec![[0.0f32; 4]; w * h];
    if w == 0 {
        return image;
    }
    image.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
        for (px, out) in row.iter_mut().enumerate() {
            *out = pixel(px as u32, py as u32).map(|x| x as f32);
        }
    });
    image
}

/// Premultiplied RGBA of the ray through pixel `(px, py)`, marched with steps of at most
/// `step` world units (see the module doc; `step` must be positive).
pub fn reference_ray(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    px: u32,
    py: u32,
    step: f64,
) -> Rgba {
    reference_ray_shaded(volume, view, tf, None, px, py, step)
}

/// [`reference_ray`] with optional gradient `shading` of the colour at each midpoint.
pub fn reference_ray_shaded(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    shading: Option<&Shading>,
    px: u32,
    py: u32,
    step: f64,
) -> Rgba {
    let all = (f64::NEG_INFINITY, f64::INFINITY);
    reference_ray_window(volume, view, tf, shading, (px, py), step, all)
}

/// [`reference_ray_shaded`] on the part of the ray with depth in `window` only (a clip
/// region's interval): the chord in the grid is cut to it before marching.
pub fn reference_ray_window(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    shading: Option<&Shading>,
    (px, py): (u32, u32),
    step: f64,
    window: (f64, f64),
) -> Rgba {
    // Light and half vector in world space: l = R^T normalize(light), towards the viewer
    // R^T z (rays travel along -z of view space).
    let rt = view.rotation.transpose();
    let lights = shading.map(|s| {
        let l = rt * DVec3::from_array(s.light).normalize();
        let sum = l + rt * DVec3::Z;
        let h = if sum.length() < 1e-12 {
            DVec3::ZERO
        } else {
            sum / sum.length()
        };
        (s, l, h)
    });
    let Some(March {
        origin,
        dir,
        t_in,
        h,
        steps,
        ..
    }) = march(volume, view, (px, py), step, window)
    else {
        return [0.0; 4];
    };
    let mut out = [0.0; 4];
    let mut transparency = 1.0;
    for n in 0..steps {
        let t = t_in + (n as f64 + 0.5) * h;
        let g = origin + t * dir;
        let (c, tau) = tf.eval(trilinear_at(volume, g));
        if tau == 0.0 {
            continue;
        }
        let c = match lights {
            Some((s, l, h)) => shaded_colour(c, gradient_at(volume, g), s, l, h),
            None => c,
        };
        let absorbed = -(-tau * h).exp_m1();
        for ch in 0..3 {
            out[ch] += transparency * c[ch] * absorbed;
        }
        transparency *= 1.0 - absorbed;
        if transparency < OPAQUE_T {
            break;
        }
    }
    out[3] = 1.0 - transparency;
    out
}

/// The whole image by [`reference_ray`]: premultiplied RGBA, rows top to bottom, parallel
/// over rows.
pub fn render_reference(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    step: f64,
) -> Vec<[f32; 4]> {
    render_reference_shaded(volume, view, tf, None, step)
}

/// [`render_reference`] with optional gradient `shading` ([`reference_ray_shaded`]).
pub fn render_reference_shaded(
    volume: &InCoreVolume,
    view: &View,
    tf: &TransferFunction,
    shading: Option<&Shading>,
    step: f64,
) -> Vec<[f32; 4]> {
    render_pixels(view, |px, py| {
        reference_ray_shaded(volume, view, tf, shading, px, py, step)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::integrate::linear::linear_segment;
    use crate::transfer::ControlPoint;
    use przsweep_octree::input::VolumeInfo;
    use przsweep_octree::DType;

    fn volume(
        dims: [usize; 3],
        spacing: [f64; 3],
        f: impl Fn(f64, f64, f64) -> f64,
    ) -> InCoreVolume {
        let mut data = Vec::new();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    data.push(f(
                        i as f64 * spacing[0],
                        j as f64 * spacing[1],
                        k as f64 * spacing[2],
                    ) as f32);
                }
            }
        }
        let info = VolumeInfo {
            path: "test".into(),
            dims,
            dtype: DType::F32,
            axes: spacing.into(),
        };
        InCoreVolume::from_f32(info, data, 8).unwrap()
    }

    fn cp(v: f64, rgb: [f64; 3], tau: f64) -> ControlPoint {
        ControlPoint { v, rgb, tau }
    }

    #[test]
    fn constant_field_gives_beer_lambert_over_the_chord() {
        let dims = [9, 11, 13];
        let spacing = [1.0, 0.5, 2.0];
        let vol = volume(dims, spacing, |_, _, _| 5.0);
        let c = [0.2, 0.5, 0.9];
        let tau = 0.07;
        let tf = TransferFunction::new(vec![cp(0.0, c, tau), cp(10.0, c, tau)]).unwrap();
        let half = [4.0, 2.5, 12.0]; // half extents (n - 1) s / 2
        for rotate in [[0.0, 0.0, 0.0], [0.0, 30.0, 0.0], [20.0, -35.0, 10.0]] {
            // Odd size: the centre pixel's ray goes through the box centre.
            let cam = Camera {
                size: [33, 33],
                rotate,
                zoom: 1.0,
            };
            let view = View::new(&cam, dims, spacing);
            let d = view.ray_dir_world();
            // A ray through the centre leaves the box where the first slab ends.
            let chord = 2.0
                * (0..3)
                    .map(|a| half[a] / d[a].abs())
                    .fold(f64::INFINITY, f64::min);
            let got = reference_ray(&vol, &view, &tf, 16, 16, 0.01);
            let alpha = 1.0 - (-tau * chord).exp();
            assert!(
                (got[3] - alpha).abs() < 1e-12,
                "{rotate:?}: {got:?} vs alpha {alpha}"
            );
            for ch in 0..3 {
                assert!((got[ch] - c[ch] * alpha).abs() < 1e-12);
            }
        }
        // Unrotated: every ray inside the x-y footprint has chord (nz - 1) sz = 24; the
        // corner pixel misses the box (the box fills the image diagonal, not its corner).
        let cam = Camera {
            size: [40, 30],
            rotate: [0.0; 3],
            zoom: 1.0,
        };
        let view = View::new(&cam, dims, spacing);
        let got = reference_ray(&vol, &view, &tf, 20, 12, 0.5);
        assert!((got[3] - (1.0 - (-tau * 24.0f64).exp())).abs() < 1e-12);
        assert_eq!(reference_ray(&vol, &view, &tf, 0, 0, 0.01), [0.0; 4]);
    }

    #[test]
    fn linear_field_along_x_matches_the_closed_form() {
        // s = 10 + 3 x is reproduced exactly by trilinear interpolation; a TF ramp covering
        // [10, 34] makes colour and extinction linear along an x-aligned ray.
        let dims = [9, 5, 5];
        let spacing = [1.0, 1.0, 1.0];
        let vol = volume(dims, spacing, |x, _, _| 10.0 + 3.0 * x);
        let (c0, c1) = ([1.0, 0.0, 0.2], [0.0, 1.0, 0.6]);
        let tf = TransferFunction::new(vec![cp(0.0, c0, 0.0), cp(40.0, c1, 0.8)]).unwrap();
        // ay = 90 turns the ray direction R^T (0, 0, -1) to +x.
        let cam = Camera {
            size: [21, 21],
            rotate: [0.0, 90.0, 0.0],
            zoom: 1.0,
        };
        let view = View::new(&cam, dims, spacing);
        assert!((view.ray_dir_world() - DVec3::X).length() < 1e-12);
        let got = reference_ray(&vol, &view, &tf, 10, 10, 0.002);
        let (cf, tf_) = tf.eval(10.0);
        let (cb, tb) = tf.eval(34.0);
        let want = linear_segment(8.0, cf, tf_, cb, tb);
        for ch in 0..4 {
            assert!((got[ch] - want[ch]).abs() < 2e-7, "{got:?} vs {want:?}");
        }
        // Halving the step cuts the error by about 4 (second order).
        let err = |h: f64| (reference_ray(&vol, &view, &tf, 10, 10, h)[0] - want[0]).abs();
        let (e1, e2) = (err(0.2), err(0.1));
        assert!(e2 < e1 / 3.0 && e2 > e1 / 5.0, "{e1} {e2}");
    }

    #[test]
    fn image_rows_run_top_to_bottom() {
        // s = y: only high y emits, and row 0 is the top of the image (view +y up).
        let dims = [5, 9, 5];
        let vol = volume(dims, [1.0; 3], |_, y, _| y);
        let tf =
            TransferFunction::new(vec![cp(5.0, [1.0; 3], 0.0), cp(8.0, [1.0; 3], 1.0)]).unwrap();
        let cam = Camera {
            size: [16, 16],
            rotate: [0.0; 3],
            zoom: 1.0,
        };
        let view = View::new(&cam, dims, [1.0; 3]);
        let img = render_reference(&vol, &view, &tf, 0.05);
        assert_eq!(img.len(), 256);
        let row_alpha = |py: usize| img[py * 16 + 8][3];
        assert!(row_alpha(4) > 0.1, "top row {}", row_alpha(4));
        assert_eq!(row_alpha(11), 0.0);
        // The image agrees with single rays.
        let one = reference_ray(&vol, &view, &tf, 3, 5, 0.05);
        assert_eq!(img[5 * 16 + 3], one.map(|x| x as f32));
    }

    #[test]
    fn trilinear_interpolates_and_clips() {
        let vol = volume([2, 2, 2], [1.0; 3], |x, y, z| {
            x + 2.0 * y + 4.0 * z + x * y * z
        });
        let g = DVec3::new(0.25, 0.5, 0.75);
        let want = 0.25 + 1.0 + 3.0 + 0.25 * 0.5 * 0.75;
        assert!((trilinear_at(&vol, g) - want).abs() < 1e-6);
        assert_eq!(trilinear_at(&vol, DVec3::new(1.0, 1.0, 1.0)), 8.0);
        assert_eq!(
            clip_to_box(DVec3::new(-1.0, 0.5, 0.5), DVec3::X, DVec3::ONE),
            Some((1.0, 2.0))
        );
        assert_eq!(
            clip_to_box(DVec3::new(-1.0, 1.5, 0.5), DVec3::X, DVec3::ONE),
            None
        );
    }
}
