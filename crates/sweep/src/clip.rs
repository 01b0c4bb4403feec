//! Clipping (`[clip] box`, `[clip] planes`): the region of world space kept, as half-spaces
//! in grid coordinates, the interval of depth each pixel's ray spends inside it, and the cut
//! of a ray segment at that interval's ends.
//!
//! World points are `p = A g` (the frame of `[camera] focus`: `A` the volume's axis matrix,
//! vertex `(0, 0, 0)` at the world origin). A world half-space `n . p <= d` is, in grid
//! coordinates, `(A^T n) . g <= d`; a box `[x0, x1]` is six of them. Along a ray
//! `g(t) = o + t dir` each half-space `m . g <= d` keeps `t <= (d - m . o) / (m . dir)` when
//! `m . dir > 0`, `t >=` the same when `< 0`, and everything or nothing when `m . dir = 0`; the
//! intersection of those is one interval `[t_in, t_out]` ([`ClipRegion::interval`]). A segment
//! between two face crossings is cut exactly at `t_in` and `t_out`, the value at a cut taken
//! on the segment's own field model ([`CutSegment::cut`]), and nothing outside the interval
//! emits, absorbs or counts for a render mode.

use crate::camera::View;
use crate::integrate::Rgba;
use crate::lists::{Entry, ListEntry, SegmentFn};
use glam::{DMat3, DVec3};

/// The clip region as the scene gives it, in world coordinates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClipSpec {
    /// `[[x0, y0, z0], [x1, y1, z1]]`: keep the world points inside this box.
    pub boxed: Option<[[f64; 3]; 2]>,
    /// `[nx, ny, nz, d]` rows: keep the world points `p` with `n . p <= d`.
    pub planes: Vec<[f64; 4]>,
}

impl ClipSpec {
    /// The `[clip]` table's rows: `box` two rows of 3 numbers, `planes` rows of 4; checked
    /// ([`ClipSpec::check`]).
    pub fn from_rows(
        boxed: Option<Vec<Vec<f64>>>,
        planes: Option<Vec<Vec<f64>>>,
    ) -> Result<ClipSpec, crate::Error> {
        let boxed = match boxed {
            None => None,
            Some(rows) => {
                let corner = |r: &Vec<f64>| -> Result<[f64; 3], crate::Error> {
                    r.as_slice().try_into().map_err(|_| {
                        clip_error(
                            "box",
                            None,
                            format!("a corner has {} numbers, expected 3", r.len()),
                        )
                    })
                };
                match rows.as_slice() {
                    [a, b] => Some([corner(a)?, corner(b)?]),
                    _ => {
                        return Err(clip_error(
                            "box",
                            None,
                            format!(
                                "{} corners, expected 2 ([[x0, y0, z0], [x1, y1, z1]])",
                                rows.len()
                            ),
                        ))
                    }
                }
            }
        };
        let planes = planes
            .unwrap_or_default()
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r.as_slice().try_into().map_err(|_| {
                    clip_error(
                        "planes",
                        Some(i),
                        format!("has {} numbers, expected 4 (nx, ny, nz, d)", r.len()),
                    )
                })
            })
            .collect::<Result<Vec<[f64; 4]>, crate::Error>>()?;
        let spec = ClipSpec { boxed, planes };
        spec.check()?;
        Ok(spec)
    }

    /// Checks the numbers: finite, a box with `x0 <= x1` per axis, planes with a non-zero
    /// normal. The message names the key.
    pub fn check(&self) -> Result<(), crate::Error> {
        if let Some([lo, hi]) = self.boxed {
            if lo.iter().chain(&hi).any(|v| !v.is_finite()) {
                return Err(clip_error(
                    "box",
                    None,
                    format!("{:?} must be finite", [lo, hi]),
                ));
            }
            if (0..3).any(|a| lo[a] > hi[a]) {
                return Err(clip_error(
                    "box",
                    None,
                    format!(
                        "the first corner {lo:?} must not exceed the second {hi:?} on any axis"
                    ),
                ));
            }
        }
        for (i, p) in self.planes.iter().enumerate() {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(clip_error(
                    "planes",
                    Some(i),
                    format!("{p:?} must be finite"),
                ));
            }
            if p[..3].iter().all(|&v| v == 0.0) {
                return Err(clip_error("planes", Some(i), "has a zero normal".into()));
            }
        }
        Ok(())
    }

    /// The world half-spaces `(n, d)`, `n . p <= d`: the box's six, then the planes.
    pub fn world_half_spaces(&self) -> Vec<(DVec3, f64)> {
        let mut out = Vec::new();
        if let Some([lo, hi]) = self.boxed {
            for a in 0..3 {
                let e = DVec3::from_array(std::array::from_fn(|k| f64::from(k == a)));
                out.push((e, hi[a]));
                out.push((-e, -lo[a]));
            }
        }
        for p in &self.planes {
            out.push((DVec3::new(p[0], p[1], p[2]), p[3]));
        }
        out
    }
}

/// A [`crate::Error::Clip`] about the `[clip]` key `key` (in plane row `row`, when in one).
fn clip_error(key: &'static str, row: Option<usize>, problem: String) -> crate::Error {
    crate::Error::Clip { key, row, problem }
}

/// The clip region in grid coordinates: keep `g` with `m . g <= d` for every `(m, d)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipRegion {
    half_spaces: Vec<(DVec3, f64)>,
}

impl ClipRegion {
    /// `spec` for a grid whose world points are `p = axes g` (`axes` = `View::axes`).
    pub fn new(spec: &ClipSpec, axes: DMat3) -> ClipRegion {
        let at = axes.transpose();
        ClipRegion {
            half_spaces: spec
                .world_half_spaces()
                .into_iter()
                .map(|(n, d)| (at * n, d))
                .collect(),
        }
    }

    /// The depths `[t_in, t_out]` where the ray `o + t dir` is inside the region (`t_in >
    /// t_out`, or NaN, when it never is; infinite ends where nothing bounds it).
    #[inline]
    pub fn interval(&self, o: DVec3, dir: DVec3) -> (f64, f64) {
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for &(m, d) in &self.half_spaces {
            let k = m.dot(dir);
            let c = d - m.dot(o);
            if k > 0.0 {
                t1 = t1.min(c / k);
            } else if k < 0.0 {
                t0 = t0.max(c / k);
            } else if c < 0.0 {
                // Parallel to the plane and outside it (NaN c keeps the ray: no constraint).
                return (f64::INFINITY, f64::NEG_INFINITY);
            }
        }
        (t0, t1)
    }

    /// True if the box `[lo, hi]` (grid coordinates) lies entirely outside one of the
    /// half-spaces: its smallest `m . g` over the box exceeds `d` (a conservative test for
    /// "outside the region": a box outside the intersection but not outside any one
    /// half-space is kept).
    pub fn box_outside(&self, lo: [f64; 3], hi: [f64; 3]) -> bool {
        self.half_spaces.iter().any(|&(m, d)| {
            let min: f64 = (0..3)
                .map(|a| {
                    if m[a] >= 0.0 {
                        m[a] * lo[a]
                    } else {
                        m[a] * hi[a]
                    }
                })
                .sum();
            min > d
        })
    }
}

/// A segment function that can cut its segments: the entry at depth `t` between `front` and
/// `back`, on the segment's own field model.
pub trait CutSegment<E>: SegmentFn<E> {
    /// The entry at depth `t` (strictly between the ends' depths) of pixel `(px, py)`.
    fn cut(&mut self, px: u32, py: u32, front: E, back: E, t: f64) -> E;
}

/// The plain crossing at depth `t` on the line from `front` to `back` (the field model of
/// the end-value integrators: linear between the face values).
#[inline]
pub fn lerp_entry(front: Entry, back: Entry, t: f64) -> Entry {
    let w = cut_weight(front.depth, back.depth, t);
    Entry {
        depth: t,
        value: front.value + w * (back.value - front.value),
    }
}

/// How far `t` lies from `front` towards `back`, in `[0, 1]`.
#[inline]
pub fn cut_weight(front: f64, back: f64, t: f64) -> f64 {
    let l = back - front;
    if l > 0.0 {
        ((t - front) / l).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// `inner`'s segments cut to each pixel's clip interval ([`ClipRegion::interval`] of the
/// pixel's ray, computed once per pixel).
pub struct Clipped<'a, 's, S> {
    /// The segment function cut.
    pub inner: &'s mut S,
    /// The region.
    pub region: &'a ClipRegion,
    /// The view, for the pixel rays.
    pub view: &'a View,
    /// The last pixel and its interval.
    last: Option<(u32, u32, f64, f64)>,
}

impl<'a, 's, S> Clipped<'a, 's, S> {
    /// `inner` clipped to `region`.
    pub fn new(inner: &'s mut S, region: &'a ClipRegion, view: &'a View) -> Self {
        Clipped {
            inner,
            region,
            view,
            last: None,
        }
    }

    #[inline]
    fn interval(&mut self, px: u32, py: u32) -> (f64, f64) {
        match self.last {
            Some((x, y, t0, t1)) if (x, y) == (px, py) => (t0, t1),
            _ => {
                let (o, d) = self.view.grid_ray(px, py);
                let (t0, t1) = self.region.interval(o, d);
                self.last = Some((px, py, t0, t1));
                (t0, t1)
            }
        }
    }
}

impl<E: ListEntry, S: CutSegment<E>> SegmentFn<E> for Clipped<'_, '_, S> {
    fn segment(&mut self, px: u32, py: u32, front: E, back: E) -> Rgba {
        let mut acc = [0.0; 4];
        self.accumulate(px, py, front, back, &mut acc);
        acc
    }

    #[inline]
    fn accumulate(&mut self, px: u32, py: u32, front: E, back: E, acc: &mut Rgba) -> bool {
        let (t0, t1) = self.interval(px, py);
        let (f, b) = (front.depth(), back.depth());
        // Disjoint (or touching, or NaN): nothing of the segment is inside.
        if !(b > t0 && f < t1) {
            return false;
        }
        // Both cuts on the whole segment's model.
        let cut_front = if f < t0 {
            self.inner.cut(px, py, front, back, t0)
        } else {
            front
        };
        let cut_back = if b > t1 {
            self.inner.cut(px, py, front, back, t1)
        } else {
            back
        };
        self.inner.accumulate(px, py, cut_front, cut_back, acc)
    }
}

#[cfg(test)]
#[path = "clip_tests.rs"]
mod render_tests;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_and_a_plane_give_the_ray_interval() {
        let spec = ClipSpec {
            boxed: Some([[1.0, -5.0, -5.0], [4.0, 5.0, 5.0]]),
            planes: vec![[1.0, 1.0, 0.0, 5.0]],
        };
        spec.check().unwrap();
        // Spacing 2 along x: grid x = world x / 2.
        let r = ClipRegion::new(&spec, DMat3::from_diagonal(DVec3::new(2.0, 1.0, 1.0)));
        // Along +x at y = 2 in grid (world y = 2): box x in [1, 4], plane x <= 3.
        let (t0, t1) = r.interval(DVec3::new(0.0, 2.0, 0.0), DVec3::X);
        assert!(
            (t0 - 0.5).abs() < 1e-12 && (t1 - 1.5).abs() < 1e-12,
            "{t0} {t1}"
        );
        // Parallel to a face of the box and outside it: empty.
        let (t0, t1) = r.interval(DVec3::new(0.0, 7.0, 0.0), DVec3::X);
        assert!(t0 > t1);
        assert!(
            r.box_outside([3.0, -1.0, -1.0], [4.0, 1.0, 1.0]),
            "grid x >= 3 is world x >= 6"
        );
        assert!(!r.box_outside([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]));
    }

    #[test]
    fn bad_specs_are_refused() {
        let b = |lo: [f64; 3], hi| ClipSpec {
            boxed: Some([lo, hi]),
            planes: vec![],
        };
        assert!(b([0.0; 3], [1.0, f64::NAN, 1.0]).check().is_err());
        let e = b([0.0, 2.0, 0.0], [1.0; 3]).check().unwrap_err();
        assert!(
            matches!(
                e,
                crate::Error::Clip {
                    key: "box",
                    row: None,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().starts_with("[clip] box: the first corner"));
        let p = ClipSpec {
            boxed: None,
            planes: vec![[1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]],
        };
        let e = p.check().unwrap_err();
        assert!(matches!(
            e,
            crate::Error::Clip {
                key: "planes",
                row: Some(1),
                ..
            }
        ));
        assert_eq!(e.to_string(), "[clip] planes: row 1 has a zero normal");
    }

    #[test]
    fn cuts_interpolate_linearly() {
        let f = Entry {
            depth: 1.0,
            value: 10.0,
        };
        let b = Entry {
            depth: 3.0,
            value: 20.0,
        };
        assert_eq!(lerp_entry(f, b, 1.5).value, 12.5);
        assert_eq!(cut_weight(1.0, 1.0, 1.0), 0.0);
    }

    use crate::scene::test_scenes::{scene, scene_err};

    #[test]
    fn clip_table_parses_and_rejects_bad_rows() {
        let s = scene("[clip]\nbox = [[0, 1, 2], [3, 4, 5]]\nplanes = [[1, 0, 0, 2.5]]\n");
        let c = s.clip.unwrap();
        assert_eq!(c.boxed, Some([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]));
        assert_eq!(c.planes, vec![[1.0, 0.0, 0.0, 2.5]]);
        for (text, want) in [
            ("[clip]\nbox = [[0, 1, 2]]\n", "[clip] box"),
            ("[clip]\nbox = [[0, 1], [3, 4, 5]]\n", "[clip] box"),
            ("[clip]\nbox = [[5, 1, 2], [3, 4, 5]]\n", "[clip] box"),
            ("[clip]\nplanes = [[1, 0, 0]]\n", "[clip] planes"),
            ("[clip]\nplanes = [[0, 0, 0, 1]]\n", "zero normal"),
            ("[clip]\nsphere = 1\n", "sphere"),
        ] {
            let e = scene_err(text);
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
