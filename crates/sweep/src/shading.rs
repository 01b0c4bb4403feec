//! Gradient shading, the optional effect of a scene's `[shading]` table (docs/model.md, "Scenes"):
//! normals from the field's gradient, Blinn–Phong on the emitted colour.
//!
//! # Definition
//!
//! Normals come from the gradient of the field. At each vertex the central-difference
//! gradient `g = ((f[i+1] - f[i-1]) / (2 sx), (f[j+1] - f[j-1]) / (2 sy), (f[k+1] - f[k-1]) / (2 sz))`
//! is taken in world units; at the volume border one-sided differences are used
//! (`(f[1] - f[0]) / sx` at `i = 0`, `(f[n-1] - f[n-2]) / sx` at `i = n-1`; border vertices
//! are found from the leaf's position in the volume, since the ghost layer there is a
//! replicated copy). The gradient at a point inside a cell is the trilinear interpolation of
//! its 8 vertex gradients (on a face: the bilinear interpolation of its 4 corners).
//!
//! Blinn–Phong on the emitted colour: with `n = g / |g|`, `l` = the light direction given in
//! VIEW space (normalised, turned to world with `R^T`), `v` = the direction towards the viewer
//! (`-` the ray direction), `h = normalize(l + v)`, two-sided (`|n.l|` and `|n.h|`):
//!
//! ```text
//! c_shaded = min(1, c (ka + kd |n.l|) + ks |n.h|^shininess)     per channel.
//! ```
//!
//! Where `|g| < 1e-12` (flat field) `c_shaded = c (ka + kd)` (a documented choice: fully lit,
//! no highlight); where `l = -v` exactly, `h` is undefined and taken as 0. Extinction is
//! unchanged. Along a segment the shading factor `ka + kd |n.l|` and the specular term
//! `ks |n.h|^shininess` are taken linear between the segment's end points (the treatment
//! `linear` gives colour), and the shaded colour is formed at every end of every piece the
//! integrator integrates: so `exact` stays exact for unshaded colour, and shading converges
//! under `trilinear` subdivision, which evaluates the gradient at its cuts.
//!
//! # Cost
//!
//! The effect is chosen once per tile or leaf by type ([`ShadedEntry`] lists and the
//! `Shaded*` segment functions); an unshaded render computes no gradient and its lists carry
//! plain [`Entry`]s. A shaded render computes the leaf's vertex gradients once per leaf visit
//! into [`LeafGradients`] (3 f32 per vertex) and the shading factors once per list entry.

use crate::camera::View;
use crate::integrate::{integrate_pieces, EndValueIntegrator, Rgba, Tint};
use crate::lists::{Entry, ListEntry, MakeEntry, SegmentFn};
use crate::scene::Shading;
use crate::segments::{fill_cuts, trilinear_weights, EndValuesOf, LeafSamples};
use crate::transfer::TransferFunction;
use glam::{DMat3, DVec3};

/// Gradients shorter than this are flat: `c_shaded = c (ka + kd)` (module doc).
pub const FLAT_GRADIENT: f64 = 1e-12;

/// The shading at one point: `c_shaded = min(1, c * factor + specular)` per channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shade {
    /// `ka + kd |n.l|`.
    pub factor: f64,
    /// `ks |n.h|^shininess`.
    pub specular: f64,
}

impl Default for Shade {
    /// No shading: factor 1, no highlight.
    fn default() -> Self {
        Shade::NONE
    }
}

impl Shade {
    /// The identity: `c_shaded = c`.
    pub const NONE: Shade = Shade {
        factor: 1.0,
        specular: 0.0,
    };

    /// `a + (b - a) w`, component-wise (the shading linear along a segment).
    #[inline]
    pub fn lerp(a: Shade, b: Shade, w: f64) -> Shade {
        Shade {
            factor: a.factor + (b.factor - a.factor) * w,
            specular: a.specular + (b.specular - a.specular) * w,
        }
    }

    /// The shaded colour `min(1, c * factor + specular)` per channel.
    #[inline]
    pub fn apply(&self, c: [f64; 3]) -> [f64; 3] {
        c.map(|x| (x * self.factor + self.specular).min(1.0))
    }
}

/// Shading as the integrators' tint: linear along the segment, applied at every piece end.
impl Tint for Shade {
    #[inline]
    fn lerp(front: Shade, back: Shade, w: f64) -> Shade {
        Shade::lerp(front, back, w)
    }

    #[inline]
    fn apply(&self, c: [f64; 3]) -> [f64; 3] {
        Shade::apply(self, c)
    }
}

/// A [`Shading`] applied to a view: coefficients and the world-space light and half vectors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadingModel {
    ka: f64,
    kd: f64,
    ks: f64,
    shininess: f64,
    /// `Some(e)` when the exponent is a small whole number (`powi`, cheaper than `powf`).
    shininess_int: Option<i32>,
    light: DVec3,
    half: DVec3,
}

impl ShadingModel {
    /// The model of `shading` under `view` (light from view to world by `R^T`).
    pub fn new(shading: &Shading, view: &View) -> ShadingModel {
        let rt = view.rotation.transpose();
        let light = rt * DVec3::from_array(shading.light).normalize_or_zero();
        let towards_viewer = -view.ray_dir_world();
        let sum = light + towards_viewer;
        let half = if sum.length() < FLAT_GRADIENT {
            DVec3::ZERO
        } else {
            sum.normalize()
        };
        let s = shading.shininess;
        let shininess_int = (s.fract() == 0.0 && (0.0..=64.0).contains(&s)).then_some(s as i32);
        ShadingModel {
            ka: shading.ambient,
            kd: shading.diffuse,
            ks: shading.specular,
            shininess: s,
            shininess_int,
            light,
            half,
        }
    }

    /// The shading for world-space gradient `g` (module doc).
    #[inline]
    pub fn shade(&self, g: [f64; 3]) -> Shade {
        let g = DVec3::from_array(g);
        let len = g.length();
        if len.is_nan() || len < FLAT_GRADIENT {
            return Shade {
                factor: self.ka + self.kd,
                specular: 0.0,
            };
        }
        let n = g / len;
        let nh = n.dot(self.half).abs();
        let highlight = match self.shininess_int {
            Some(e) => nh.powi(e),
            None => nh.powf(self.shininess),
        };
        Shade {
            factor: self.ka + self.kd * n.dot(self.light).abs(),
            specular: self.ks * highlight,
        }
    }
}

/// A list entry of a shaded render: the crossing and the shading there.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ShadedEntry {
    /// The crossing (depth, value).
    pub entry: Entry,
    /// The shading at the crossing.
    pub shade: Shade,
}

impl ListEntry for ShadedEntry {
    #[inline]
    fn depth(&self) -> f64 {
        self.entry.depth
    }

    #[inline]
    fn with_depth(self, depth: f64) -> Self {
        ShadedEntry {
            entry: self.entry.with_depth(depth),
            ..self
        }
    }
}

/// Shaded list entries: the face's 4 corner gradients per face, the bilinear gradient and
/// its shading per crossing.
pub struct ShadedEntries<'a> {
    gradients: &'a LeafGradients,
    model: &'a ShadingModel,
    corners: [[f64; 3]; 4],
}

impl<'a> ShadedEntries<'a> {
    /// Entries shaded by `model` from the vertex gradients `gradients`.
    pub fn new(gradients: &'a LeafGradients, model: &'a ShadingModel) -> ShadedEntries<'a> {
        ShadedEntries {
            gradients,
            model,
            corners: [[0.0; 3]; 4],
        }
    }
}

impl MakeEntry<ShadedEntry> for ShadedEntries<'_> {
    #[inline]
    fn face(&mut self, corners: &[[u32; 3]; 4]) {
        self.corners = corners.map(|c| self.gradients.at(c));
    }

    #[inline]
    fn entry(&self, depth: f64, value: f64, u: f64, v: f64) -> ShadedEntry {
        ShadedEntry {
            entry: Entry { depth, value },
            shade: self.model.shade(bilinear3(&self.corners, u, v)),
        }
    }
}

/// The vertex gradients of one leaf's owned vertices (module doc), 3 f32 per vertex.
#[derive(Debug, Default)]
pub struct LeafGradients {
    lo: [u32; 3],
    n: [usize; 3],
    grad: Vec<[f32; 3]>,
}

impl LeafGradients {
    /// Computes the world gradient at every owned vertex of `samples`' leaf in a volume of
    /// `dims` vertices: grid differences taken to world units by `a_inv_t = A^-T`
    /// ([`View::world_gradient`]); returns the number of gradients evaluated.
    pub fn compute(&mut self, samples: &LeafSamples, dims: [usize; 3], a_inv_t: DMat3) -> u64 {
        let leaf = *samples.leaf();
        self.lo = leaf.cell_lo;
        self.n = std::array::from_fn(|a| (leaf.cell_hi[a] - leaf.cell_lo[a]) as usize + 1);
        self.grad.clear();
        self.grad.reserve(self.n.iter().product());
        for k in leaf.cell_lo[2]..=leaf.cell_hi[2] {
            for j in leaf.cell_lo[1]..=leaf.cell_hi[1] {
                for i in leaf.cell_lo[0]..=leaf.cell_hi[0] {
                    let g = [i, j, k];
                    let d = DVec3::from_array(std::array::from_fn(|a| {
                        vertex_derivative(samples, g, a, dims[a], 1.0)
                    }));
                    self.grad.push((a_inv_t * d).as_vec3().to_array());
                }
            }
        }
        self.grad.len() as u64
    }

    /// The gradient at owned vertex `g` (volume coordinates).
    #[inline]
    pub fn at(&self, g: [u32; 3]) -> [f64; 3] {
        let i = (g[0] - self.lo[0]) as usize
            + self.n[0] * ((g[1] - self.lo[1]) as usize + self.n[1] * (g[2] - self.lo[2]) as usize);
        self.grad[i].map(f64::from)
    }

    /// The gradient at grid position `g`: trilinear in the 8 vertex gradients of the cell
    /// whose lowest corner is `cell` (local coordinates clamped into [0, 1]).
    pub fn trilinear(&self, g: DVec3, cell: [u32; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (corner, w) in trilinear_weights(g, cell) {
            let d = self.at(corner);
            for a in 0..3 {
                out[a] += w * d[a];
            }
        }
        out
    }
}

/// `df/dx_axis` at owned vertex `g` of a volume with `n` vertices and spacing `h` along
/// `axis`: central difference inside, one-sided at the volume border (module doc).
#[inline]
fn vertex_derivative(samples: &LeafSamples, g: [u32; 3], axis: usize, n: usize, h: f64) -> f64 {
    if n < 2 {
        return 0.0;
    }
    let f = |delta: i32| samples.padded_at(g, axis, delta);
    let i = g[axis] as usize;
    if i == 0 {
        (f(1) - f(0)) / h
    } else if i == n - 1 {
        (f(0) - f(-1)) / h
    } else {
        (f(1) - f(-1)) / (2.0 * h)
    }
}

/// The bilinear interpolation of four corner vectors in the order (00, 10, 01, 11).
#[inline]
pub fn bilinear3(c: &[[f64; 3]; 4], u: f64, v: f64) -> [f64; 3] {
    std::array::from_fn(|a| {
        (1.0 - v) * (c[0][a] + u * (c[1][a] - c[0][a])) + v * (c[2][a] + u * (c[3][a] - c[2][a]))
    })
}

impl Shade {
    /// The transfer function at `s` with the colour shaded: `(c_shaded, tau)`.
    #[inline]
    pub fn eval(&self, tf: &TransferFunction, s: f64) -> ([f64; 3], f64) {
        let (c, tau) = tf.eval(s);
        (self.apply(c), tau)
    }
}

/// [`EndValuesOf`] for shaded entries (static dispatch of `I`).
pub type ShadedEndValuesOf<'a, I> = EndValuesOf<'a, I>;

impl<I: EndValueIntegrator> SegmentFn<ShadedEntry> for EndValuesOf<'_, I> {
    #[inline]
    fn segment(&mut self, _px: u32, _py: u32, front: ShadedEntry, back: ShadedEntry) -> Rgba {
        self.guarded(front.entry, back.entry, |tf, integrator, length| {
            integrator.shaded(
                tf,
                length,
                (front.entry.value, front.shade),
                (back.entry.value, back.shade),
            )
        })
    }
}

/// [`crate::segments::TrilinearCuts`] with shading: at every cut the trilinear field and the
/// trilinear gradient (hence the shading) of the cell containing the segment's midpoint.
pub struct ShadedTrilinearCuts<'a> {
    /// The transfer function.
    pub tf: &'a TransferFunction,
    /// The view, for the pixel rays.
    pub view: &'a View,
    /// The leaf's samples.
    pub samples: LeafSamples<'a>,
    /// The leaf's vertex gradients.
    pub gradients: &'a LeafGradients,
    /// The shading.
    pub model: &'a ShadingModel,
    /// Number of pieces per segment.
    pub pieces: u32,
    /// Scratch for the cut values and shades.
    pub cuts: Vec<(f64, Shade)>,
}

impl SegmentFn<ShadedEntry> for ShadedTrilinearCuts<'_> {
    fn segment(&mut self, px: u32, py: u32, front: ShadedEntry, back: ShadedEntry) -> Rgba {
        let (samples, gradients, model) = (&self.samples, self.gradients, self.model);
        let ends = [front, back].map(|e| (e.entry.depth, (e.entry.value, e.shade)));
        let cut = |g, cell| {
            let shade = model.shade(gradients.trilinear(g, cell));
            (samples.trilinear(g, cell), shade)
        };
        match fill_cuts(
            self.view,
            samples,
            self.pieces,
            (px, py),
            ends,
            cut,
            &mut self.cuts,
        ) {
            Some(length) => integrate_pieces(self.tf, length, &self.cuts),
            None => [0.0; 4],
        }
    }
}

#[cfg(test)]
#[path = "shading_tests.rs"]
mod tests;
