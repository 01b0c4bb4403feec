//! The scene file (docs/model.md, "Scenes"): camera, transfer function, integrator, background
//! and the optional `[shading]` table, read from TOML with every problem a one-line error.

use crate::camera::{Camera, NamedView};
use crate::clip::ClipSpec;
use crate::integrate::IntegratorKind;
use crate::modes::RenderMode;
use crate::transfer::{ControlPoint, TransferFunction};
use crate::transfer_spec::TransferSpec;
use crate::traverse::Engine;
use przsweep_octree::Error;
use serde::Deserialize;
use std::path::Path;

/// Largest image width or height accepted.
pub const MAX_IMAGE_SIDE: u32 = 32_768;
/// Largest pixel count accepted (2^28).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;
/// Largest `subdivide` accepted.
pub const MAX_SUBDIVIDE: u32 = 1024;
/// Largest `slice_step` accepted (a step wider than a leaf keeps only the leaf's faces).
pub const MAX_SLICE_STEP: u32 = 1024;
/// Largest scene file read, in bytes (a scene is a few hundred bytes; a transfer function of
/// thousands of points still fits).
pub const MAX_SCENE_BYTES: u64 = 1 << 20;

/// Parameters of gradient shading (the optional `[shading]` table; used by a later stage).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shading {
    /// Ambient coefficient (default 0.3).
    pub ambient: f64,
    /// Diffuse coefficient (default 0.7).
    pub diffuse: f64,
    /// Specular coefficient (default 0.2).
    pub specular: f64,
    /// Specular exponent (default 20).
    pub shininess: f64,
    /// Direction towards the light in view space (default `[0, 0, 1]`, towards the viewer: a
    /// headlight).
    pub light: [f64; 3],
}

impl Default for Shading {
    fn default() -> Self {
        Shading {
            ambient: 0.3,
            diffuse: 0.7,
            specular: 0.2,
            shininess: 20.0,
            light: [0.0, 0.0, 1.0],
        }
    }
}

/// Everything a scene file says.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Image size, rotation and zoom (defaults of [`Camera::default`] for missing keys).
    pub camera: Camera,
    /// The transfer function, if the scene gives one (see [`default_transfer_for_range`]).
    pub transfer: Option<TransferFunction>,
    /// The integrator (default `exact`; `trilinear` carries `subdivide`).
    pub integrator: IntegratorKind,
    /// `[render] subdivide` as written, so a command-line `--integrator trilinear` can use it.
    pub subdivide: Option<u32>,
    /// `[render] slice_step` as written, so a command-line `--integrator slices` can use it.
    pub slice_step: Option<u32>,
    /// PNG background colour (default black).
    pub background: [f64; 3],
    /// `[render] engine` (default `traverse`).
    pub engine: Engine,
    /// `[render] mode` (default `composite`).
    pub mode: RenderMode,
    /// The `[clip]` table (world coordinates), if any.
    pub clip: Option<ClipSpec>,
    /// Gradient shading, present only when the scene has a `[shading]` table.
    pub shading: Option<Shading>,
    /// `[camera] focus`: the world point at the image centre (default: the grid centre).
    pub focus: Option<[f64; 3]>,
    /// `[camera] view`: a named anatomical view, turned further by `rotate`
    /// ([`crate::camera::view_rotation`]).
    pub view: Option<NamedView>,
    /// `[camera] fit`: zoom and focus on the visible part of the volume ([`crate::fit`]).
    pub fit: bool,
    /// The `[transfer]` table in any of its forms (`transfer` holds it too when it does not
    /// depend on the volume's value range).
    pub transfer_spec: Option<TransferSpec>,
    /// Where the transfer function came from, for `--stats`: `scene`, `preset` or `file`
    /// (empty without a `[transfer]` table).
    pub transfer_source: &'static str,
}

impl Default for Scene {
    /// A scene with no file: default camera, no transfer function, `exact`, black.
    fn default() -> Self {
        Scene {
            camera: Camera::default(),
            transfer: None,
            integrator: IntegratorKind::default(),
            subdivide: None,
            slice_step: None,
            background: [0.0; 3],
            engine: Engine::default(),
            mode: RenderMode::default(),
            clip: None,
            shading: None,
            focus: None,
            view: None,
            fit: false,
            transfer_spec: None,
            transfer_source: "",
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: Option<CameraTable>,
    transfer: Option<crate::transfer_spec::TransferTable>,
    render: Option<RenderTable>,
    shading: Option<ShadingTable>,
    clip: Option<ClipTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ClipTable {
    #[serde(rename = "box")]
    boxed: Option<Vec<Vec<f64>>>,
    planes: Option<Vec<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraTable {
    size: Option<Vec<u32>>,
    rotate: Option<Vec<f64>>,
    zoom: Option<f64>,
    focus: Option<Vec<f64>>,
    view: Option<String>,
    fit: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderTable {
    integrator: Option<String>,
    subdivide: Option<u32>,
    slice_step: Option<u32>,
    background: Option<Vec<f64>>,
    engine: Option<String>,
    mode: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ShadingTable {
    ambient: Option<f64>,
    diffuse: Option<f64>,
    specular: Option<f64>,
    shininess: Option<f64>,
    light: Option<Vec<f64>>,
}

/// A fixed-length row of the setting `key` in the scene `path`: serde's arrays silently drop
/// extra elements, so rows come in as vectors and are checked here.
fn fixed<T: Copy + Default, const N: usize>(
    row: Vec<T>,
    path: &Path,
    key: &str,
) -> Result<[T; N], Error> {
    <[T; N]>::try_from(row.as_slice()).map_err(|_| {
        bad_key(
            path,
            key,
            format!("expected {N} numbers, found {}", row.len()),
        )
    })
}

/// An error about the setting `key` (such as `[camera] size`) of the scene `path`, printed
/// `PATH: KEY: PROBLEM` ([`Error::BadHeader`] with the key as its field).
pub(crate) fn bad_key(path: &Path, key: &str, problem: impl std::fmt::Display) -> Error {
    Error::header(path, key, format!("{key}: {problem}"))
}

impl Scene {
    /// Reads and checks the scene file at `path`.
    pub fn load(path: &Path) -> Result<Scene, Error> {
        use std::io::Read;
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, "reading scene", e))?;
        let mut bytes = Vec::new();
        file.take(MAX_SCENE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| Error::io(path, "reading scene", e))?;
        if bytes.len() as u64 > MAX_SCENE_BYTES {
            return Err(Error::new(
                path,
                format!("scene file is larger than {MAX_SCENE_BYTES} bytes"),
            ));
        }
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::new(path, "reading scene: the file is not UTF-8 text"))?;
        Scene::from_toml_str(&text, path)
    }

    /// Parses and checks scene text; `path` names the file in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Scene, Error> {
        let file: SceneFile =
            toml::from_str(text).map_err(|e| Error::new(path, toml_message(text, &e)))?;
        let mut scene = Scene::default();
        if let Some(c) = file.camera {
            if let Some(size) = c.size {
                let size = fixed(size, path, "[camera] size")?;
                check_image_size(size).map_err(|m| bad_key(path, "[camera] size", m))?;
                scene.camera.size = size;
            }
            if let Some(r) = c.rotate {
                let r: [f64; 3] = fixed(r, path, "[camera] rotate")?;
                if r.iter().any(|a| !a.is_finite()) {
                    return Err(bad_key(
                        path,
                        "[camera] rotate",
                        format!("angles {r:?} must be finite"),
                    ));
                }
                scene.camera.rotate = r;
            }
            if let Some(z) = c.zoom {
                if !(z.is_finite() && z > 0.0) {
                    return Err(bad_key(
                        path,
                        "[camera] zoom",
                        format!("{z} must be finite and positive"),
                    ));
                }
                scene.camera.zoom = z;
            }
            if let Some(f) = c.focus {
                let f: [f64; 3] = fixed(f, path, "[camera] focus")?;
                if f.iter().any(|a| !a.is_finite()) {
                    return Err(bad_key(
                        path,
                        "[camera] focus",
                        format!("{f:?} must be finite"),
                    ));
                }
                scene.focus = Some(f);
            }
            if let Some(v) = c.view {
                scene.view = Some(v.parse().map_err(|m| bad_key(path, "[camera] view", m))?);
            }
            if let Some(fit) = c.fit {
                if fit && (c.zoom.is_some() || scene.focus.is_some()) {
                    return Err(Error::header(
                        path,
                        "[camera] fit",
                        "[camera] fit chooses zoom and focus: give fit or zoom and focus, not both",
                    ));
                }
                scene.fit = fit;
            }
        }
        if let Some(t) = file.transfer {
            let (spec, source) = crate::transfer_spec::spec_from_table(t, path)?;
            // Range-independent forms are complete functions already.
            scene.transfer = match &spec {
                TransferSpec::Fixed(tf) => Some(tf.clone()),
                TransferSpec::Preset { name, .. } if !name.eq_ignore_ascii_case("ramp") => {
                    spec.resolve((0.0, 1.0)).ok()
                }
                _ => None,
            };
            scene.transfer_spec = Some(spec);
            scene.transfer_source = source;
        }
        if let Some(r) = file.render {
            if let Some(n) = r.subdivide {
                if !(1..=MAX_SUBDIVIDE).contains(&n) {
                    return Err(bad_key(
                        path,
                        "[render] subdivide",
                        format!("{n} is not in 1..={MAX_SUBDIVIDE}"),
                    ));
                }
                scene.subdivide = Some(n);
            }
            if let Some(n) = r.slice_step {
                if !(1..=MAX_SLICE_STEP).contains(&n) {
                    return Err(bad_key(
                        path,
                        "[render] slice_step",
                        format!("{n} is not in 1..={MAX_SLICE_STEP}"),
                    ));
                }
                scene.slice_step = Some(n);
            }
            if let Some(name) = r.integrator {
                let kind: IntegratorKind = name
                    .parse()
                    .map_err(|m| bad_key(path, "[render] integrator", m))?;
                scene.integrator = kind
                    .with_subdivide(
                        scene
                            .subdivide
                            .unwrap_or(crate::integrate::DEFAULT_SUBDIVIDE),
                    )
                    .with_slice_step(scene.slice_step.unwrap_or(1));
            }
            if let Some(name) = r.engine {
                scene.engine = name
                    .parse()
                    .map_err(|m| bad_key(path, "[render] engine", m))?;
            }
            if let Some(name) = r.mode {
                scene.mode = name
                    .parse()
                    .map_err(|m| bad_key(path, "[render] mode", m))?;
            }
            if let Some(bg) = r.background {
                let bg: [f64; 3] = fixed(bg, path, "[render] background")?;
                if bg.iter().any(|c| !(0.0..=1.0).contains(c)) {
                    return Err(bad_key(
                        path,
                        "[render] background",
                        format!("{bg:?} must be in [0, 1]"),
                    ));
                }
                scene.background = bg;
            }
        }
        if let Some(c) = file.clip {
            let spec = ClipSpec::from_rows(c.boxed, c.planes).map_err(|e| {
                let key = match &e {
                    crate::Error::Clip { key, .. } => format!("[clip] {key}"),
                    _ => "[clip]".to_string(),
                };
                Error::header(path, &key, e.to_string())
            })?;
            scene.clip = Some(spec);
        }
        if let Some(s) = file.shading {
            let d = Shading::default();
            let light = match s.light {
                Some(l) => fixed(l, path, "[shading] light")?,
                None => d.light,
            };
            let sh = Shading {
                ambient: s.ambient.unwrap_or(d.ambient),
                diffuse: s.diffuse.unwrap_or(d.diffuse),
                specular: s.specular.unwrap_or(d.specular),
                shininess: s.shininess.unwrap_or(d.shininess),
                light,
            };
            for (name, v) in [
                ("ambient", sh.ambient),
                ("diffuse", sh.diffuse),
                ("specular", sh.specular),
                ("shininess", sh.shininess),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(bad_key(
                        path,
                        &format!("[shading] {name}"),
                        format!("{v} must be finite and >= 0"),
                    ));
                }
            }
            let l = sh.light;
            if l.iter().any(|x| !x.is_finite()) || l.iter().all(|&x| x == 0.0) {
                return Err(bad_key(
                    path,
                    "[shading] light",
                    format!("{l:?} must be a finite non-zero direction"),
                ));
            }
            scene.shading = Some(sh);
        }
        Ok(scene)
    }
}

/// Checks an image size `[W, H]`: each side in `1..=32768` and `W * H <= 2^28`.
pub fn check_image_size(size: [u32; 2]) -> Result<(), crate::Error> {
    let [w, h] = size;
    if w == 0
        || h == 0
        || w > MAX_IMAGE_SIDE
        || h > MAX_IMAGE_SIDE
        || w as u64 * h as u64 > MAX_IMAGE_PIXELS
    {
        return Err(crate::Error::ImageSize {
            width: w,
            height: h,
        });
    }
    Ok(())
}

/// Builds a transfer function from rows `[v, r, g, b, tau]`, checking each row's length.
pub fn transfer_from_rows(rows: &[Vec<f64>]) -> Result<TransferFunction, crate::Error> {
    let points = rows
        .iter()
        .enumerate()
        .map(|(n, row)| match row.as_slice() {
            &[v, r, g, b, tau] => Ok(ControlPoint {
                v,
                rgb: [r, g, b],
                tau,
            }),
            _ => Err(crate::Error::PointLength {
                point: n + 1,
                layout: "[v, r, g, b, tau]",
                found: row.len(),
            }),
        })
        .collect::<Result<Vec<_>, _>>()?;
    TransferFunction::new(points)
}

/// A simple transfer function from a value range alone (the command line's default is
/// [`crate::auto_transfer::default_transfer_for_leaves`], which also looks at the leaves):
/// transparent over the lower 40% of `[min, max]`, then a ramp from orange to white whose
/// extinction rises linearly to 0.2 per world unit at `max` (so the densest material
/// shows and the background values, usually low, stay clear). A degenerate or non-finite
/// range is widened to `[min - 1, min]` or `[0, 1]`.
pub fn default_transfer_for_range(min: f64, max: f64) -> TransferFunction {
    let (lo, hi) = if !(min.is_finite() && max.is_finite()) {
        (0.0, 1.0)
    } else if max > min {
        (min, max)
    } else {
        (min - 1.0, min)
    };
    let at = |f: f64| lo + (hi - lo) * f;
    let points = vec![
        ControlPoint {
            v: at(0.4),
            rgb: [1.0, 0.5, 0.2],
            tau: 0.0,
        },
        ControlPoint {
            v: at(0.7),
            rgb: [1.0, 0.8, 0.6],
            tau: 0.08,
        },
        ControlPoint {
            v: hi,
            rgb: [1.0, 1.0, 1.0],
            tau: 0.2,
        },
    ];
    // Strictly increasing unless the range is below f64 resolution; fall back to one point.
    TransferFunction::new(points).unwrap_or_else(|_| {
        TransferFunction::new(vec![ControlPoint {
            v: hi,
            rgb: [1.0; 3],
            tau: 0.2,
        }])
        .expect("one finite point")
    })
}

/// Condenses a toml error (several lines with a source excerpt) into one line with the
/// line and column of its span.
fn toml_message(text: &str, err: &toml::de::Error) -> String {
    let msg = err
        .message()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    match err.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let before = &text[..start];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("invalid scene at line {line}, column {col}: {msg}")
        }
        None => format!("invalid scene: {msg}"),
    }
}

/// Scene parsing for other modules' tests: `scene.toml` names the file in errors.
#[cfg(test)]
pub(crate) mod test_scenes {
    use super::Scene;
    use std::path::Path;

    /// The scene of `text`, which must parse.
    pub(crate) fn scene(text: &str) -> Scene {
        Scene::from_toml_str(text, Path::new("scene.toml")).unwrap()
    }

    /// The error of `text`, checked to name the file on one line.
    pub(crate) fn scene_err(text: &str) -> String {
        let e = Scene::from_toml_str(text, Path::new("scene.toml")).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("scene.toml") && !s.contains('\n'), "{s}");
        s
    }
}

#[cfg(test)]
#[path = "scene_tests.rs"]
mod tests;
