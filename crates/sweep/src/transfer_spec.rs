//! The `[transfer]` table of a scene in all its forms, and what it becomes once the volume's
//! value range is known.
//!
//! Exactly one of these gives the function:
//! - `points = [[v, r, g, b, tau], ...]`: extinction per world unit (docs/model.md);
//! - `points_opacity = [[v, r, g, b, a], ...]`: opacity `a` in [0, 1] per `unit_distance`
//!   world units (ParaView's way, [`crate::opacity`]);
//! - `preset = "NAME"`: [`crate::presets`];
//! - `colormap = "NAME"` with optional `opacity = [[v, a], ...]` (per `unit_distance`) and
//!   `range = [lo, hi]` (default: the volume's value range): [`crate::colormaps`];
//! - `file = "PATH"`: a ParaView `.json` or Slicer `.vp` file, relative to the scene's folder
//!   ([`crate::tf_import`]).
//!
//! `unit_distance` (default 1) applies to every form given in opacity.

use crate::colormaps::colormap_transfer;
use crate::opacity::{check_unit_distance, opacity_to_extinction};
use crate::presets::preset;
use crate::scene::{bad_key, transfer_from_rows};
use crate::tf_import::load_transfer_file;
use crate::transfer::TransferFunction;
use przsweep_octree::Error;
use serde::Deserialize;
use std::path::Path;

/// The `[transfer]` table as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct TransferTable {
    points: Option<Vec<Vec<f64>>>,
    points_opacity: Option<Vec<Vec<f64>>>,
    preset: Option<String>,
    colormap: Option<String>,
    opacity: Option<Vec<Vec<f64>>>,
    range: Option<Vec<f64>>,
    file: Option<String>,
    unit_distance: Option<f64>,
    shift: Option<f64>,
}

/// A transfer function as a scene or the command line gives it, before the volume is open.
#[derive(Debug, Clone, PartialEq)]
pub enum TransferSpec {
    /// A complete function (control points, or a file already read).
    Fixed(TransferFunction),
    /// A named preset (`ramp` needs the value range).
    Preset {
        /// Preset name.
        name: String,
        /// Scalar opacity unit distance in world units.
        unit_distance: f64,
        /// Added to every control point's value ([`crate::presets::shifted`]).
        shift: f64,
    },
    /// A named colour map over a value range with an opacity curve.
    Colormap {
        /// Colour map name.
        name: String,
        /// `(v, a)` opacity points; `None` for the default ramp.
        opacity: Option<Vec<(f64, f64)>>,
        /// The value range the colours span; `None` for the volume's.
        range: Option<(f64, f64)>,
        /// Scalar opacity unit distance in world units.
        unit_distance: f64,
    },
}

impl TransferSpec {
    /// The transfer function for a volume whose values span `data_range`.
    pub fn resolve(&self, data_range: (f64, f64)) -> Result<TransferFunction, crate::Error> {
        match self {
            TransferSpec::Fixed(tf) => Ok(tf.clone()),
            TransferSpec::Preset {
                name,
                unit_distance,
                shift,
            } => {
                let tf = preset(name, *unit_distance, data_range)?;
                if *shift == 0.0 {
                    Ok(tf)
                } else {
                    crate::presets::shifted(&tf, *shift)
                }
            }
            TransferSpec::Colormap {
                name,
                opacity,
                range,
                unit_distance,
            } => colormap_transfer(
                name,
                opacity.as_deref(),
                range.unwrap_or(data_range),
                *unit_distance,
            ),
        }
    }
}

/// Builds a transfer function from rows `[v, r, g, b, a]` with opacity `a` per
/// `unit_distance` (converted to extinction, [`crate::opacity`]).
pub fn transfer_from_opacity_rows(
    rows: &[Vec<f64>],
    unit_distance: f64,
) -> Result<TransferFunction, crate::Error> {
    check_unit_distance(unit_distance)?;
    let mut converted = Vec::with_capacity(rows.len());
    for (n, row) in rows.iter().enumerate() {
        let &[v, r, g, b, a] = row.as_slice() else {
            return Err(crate::Error::PointLength {
                point: n + 1,
                layout: "[v, r, g, b, opacity]",
                found: row.len(),
            });
        };
        if !(0.0..=1.0).contains(&a) {
            return Err(crate::Error::PointOpacity {
                point: n + 1,
                value: a,
            });
        }
        converted.push(vec![v, r, g, b, opacity_to_extinction(a, unit_distance)]);
    }
    transfer_from_rows(&converted)
}

/// Checks a `[transfer]` table and makes it a spec plus the source name for `--stats`
/// (`scene`, `preset` or `file`); `scene_path` names the file in errors and anchors `file`.
pub(crate) fn spec_from_table(
    t: TransferTable,
    scene_path: &Path,
) -> Result<(TransferSpec, &'static str), Error> {
    let bad = |m: String| Error::header(scene_path, "[transfer]", format!("[transfer] {m}"));
    let keyed = |key: &str, m: crate::Error| bad_key(scene_path, &format!("[transfer] {key}"), m);
    let given: Vec<&str> = [
        ("points", t.points.is_some()),
        ("points_opacity", t.points_opacity.is_some()),
        ("preset", t.preset.is_some()),
        ("colormap", t.colormap.is_some()),
        ("file", t.file.is_some()),
    ]
    .iter()
    .filter(|g| g.1)
    .map(|g| g.0)
    .collect();
    if given.len() != 1 {
        return Err(bad(format!(
            "give exactly one of points, points_opacity, preset, colormap, file (found {})",
            if given.is_empty() {
                "none".to_string()
            } else {
                given.join(", ")
            }
        )));
    }
    if t.colormap.is_none() && (t.opacity.is_some() || t.range.is_some()) {
        return Err(bad("opacity and range go with colormap".into()));
    }
    if t.preset.is_none() && t.shift.is_some() {
        return Err(bad("shift goes with preset".into()));
    }
    if t.points.is_some() && t.unit_distance.is_some() {
        return Err(bad(
            "unit_distance goes with opacities (points_opacity, opacity, preset, file), not with points".into(),
        ));
    }
    let u = t.unit_distance.unwrap_or(1.0);
    check_unit_distance(u).map_err(|m| keyed("unit_distance", m))?;
    if let Some(rows) = t.points {
        let tf = transfer_from_rows(&rows).map_err(|m| keyed("points", m))?;
        return Ok((TransferSpec::Fixed(tf), "scene"));
    }
    if let Some(rows) = t.points_opacity {
        let tf = transfer_from_opacity_rows(&rows, u).map_err(|m| keyed("points_opacity", m))?;
        return Ok((TransferSpec::Fixed(tf), "scene"));
    }
    if let Some(name) = t.preset {
        // Checked now so a misspelt name fails before the volume is opened.
        let tf = preset(&name, u, (0.0, 1.0)).map_err(|m| keyed("preset", m))?;
        let shift = t.shift.unwrap_or(0.0);
        crate::presets::shifted(&tf, shift).map_err(|m| keyed("shift", m))?;
        let spec = TransferSpec::Preset {
            name,
            unit_distance: u,
            shift,
        };
        return Ok((spec, "preset"));
    }
    if let Some(file) = t.file {
        let dir = scene_path.parent().unwrap_or(Path::new(""));
        let tf = load_transfer_file(&dir.join(file), u)?;
        return Ok((TransferSpec::Fixed(tf), "file"));
    }
    let name = t.colormap.unwrap_or_default();
    let opacity = t
        .opacity
        .map(|rows| {
            rows.iter()
                .enumerate()
                .map(|(n, r)| match r.as_slice() {
                    &[v, a] => Ok((v, a)),
                    _ => Err(bad_key(
                        scene_path,
                        "[transfer] opacity",
                        format!(
                            "opacity point {}: expected 2 numbers [v, opacity], found {}",
                            n + 1,
                            r.len()
                        ),
                    )),
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .transpose()?;
    let range = match t.range {
        None => None,
        Some(r) => match r.as_slice() {
            &[lo, hi] if lo.is_finite() && hi.is_finite() && hi > lo => Some((lo, hi)),
            _ => {
                return Err(bad_key(
                    scene_path,
                    "[transfer] range",
                    format!("{r:?} must be two finite numbers lo < hi"),
                ))
            }
        },
    };
    let spec = TransferSpec::Colormap {
        name,
        opacity,
        range,
        unit_distance: u,
    };
    // Checked now against a stand-in range so that bad names and curves fail early.
    spec.resolve((0.0, 1.0)).map_err(|m| keyed("colormap", m))?;
    Ok((spec, "scene"))
}

#[cfg(test)]
mod tests {
    use crate::scene::Scene;
    use crate::transfer_spec::TransferSpec;
    use std::path::Path;

    fn parse(text: &str) -> Result<Scene, przsweep_octree::Error> {
        Scene::from_toml_str(text, Path::new("dir/scene.toml"))
    }

    #[test]
    fn each_form_parses() {
        let s = parse("[transfer]\npoints_opacity = [[0, 0, 0, 0, 0], [10, 1, 1, 1, 0.5]]\nunit_distance = 2\n").unwrap();
        let tf = s.transfer.clone().unwrap();
        assert!((tf.eval(10.0).1 - std::f64::consts::LN_2 / 2.0).abs() < 1e-15);
        assert_eq!(s.transfer_source, "scene");
        let s = parse("[transfer]\npreset = \"CT-Bone\"\n").unwrap();
        assert_eq!(s.transfer_source, "preset");
        assert!(s.transfer.is_some());
        let s = parse("[transfer]\npreset = \"ramp\"\n").unwrap();
        assert!(s.transfer.is_none());
        let tf = s.transfer_spec.unwrap().resolve((0.0, 10.0)).unwrap();
        assert_eq!(tf.points().last().unwrap().v, 10.0);
        let s =
            parse("[transfer]\ncolormap = \"viridis\"\nopacity = [[5, 0], [10, 0.3]]\n").unwrap();
        let Some(TransferSpec::Colormap { opacity, .. }) = &s.transfer_spec else {
            panic!("{:?}", s.transfer_spec)
        };
        assert_eq!(opacity.as_deref(), Some(&[(5.0, 0.0), (10.0, 0.3)][..]));
    }

    #[test]
    fn file_is_relative_to_the_scene() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("tf")).unwrap();
        std::fs::write(
            dir.path().join("tf/map.json"),
            r#"{"RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1], "Points": [0, 0, 0.5, 0, 1, 0.5, 0.5, 0]}"#,
        )
        .unwrap();
        let scene = dir.path().join("s.toml");
        std::fs::write(&scene, "[transfer]\nfile = \"tf/map.json\"\n").unwrap();
        let s = Scene::load(&scene).unwrap();
        assert_eq!(s.transfer_source, "file");
        assert!(s.transfer.unwrap().eval(1.0).1 > 0.0);
        std::fs::write(&scene, "[transfer]\nfile = \"tf/none.vp\"\n").unwrap();
        let e = Scene::load(&scene).unwrap_err();
        assert!(e.path().ends_with("tf/none.vp"), "{e}");
    }

    #[test]
    fn bad_tables_are_errors() {
        let err = |t: &str| parse(t).unwrap_err().to_string();
        let field = |t: &str| match parse(t).unwrap_err() {
            przsweep_octree::Error::BadHeader { field, .. } => field,
            e => panic!("{t}: {e:?}"),
        };
        assert_eq!(
            field("[transfer]\npreset = \"CT-Bones\"\n"),
            "[transfer] preset"
        );
        assert_eq!(field("[transfer]\nunit_distance = 2\n"), "[transfer]");
        assert_eq!(
            err("[transfer]\ncolormap = \"magma\"\nrange = [3, 1]\n"),
            "dir/scene.toml: [transfer] range: [3.0, 1.0] must be two finite numbers lo < hi"
        );
        assert_eq!(
            err("[transfer]\npoints_opacity = [[0, 0, 0, 0, 1.5]]\n"),
            "dir/scene.toml: [transfer] points_opacity: control point 1: opacity 1.5 is outside [0, 1]"
        );
        assert!(
            err("[transfer]\npreset = \"CT-Bone\"\ncolormap = \"viridis\"\n")
                .contains("exactly one")
        );
        assert!(err("[transfer]\nunit_distance = 2\n").contains("found none"));
        assert!(err("[transfer]\npreset = \"CT-Bones\"\n").contains("unknown preset"));
        let s = parse("[transfer]\npreset = \"CT-Bone\"\nshift = 1024\n").unwrap();
        let tf = s.transfer.unwrap();
        assert!(tf.is_zero_on(0.0, 1000.0) && !tf.is_zero_on(1100.0, 1200.0));
        assert!(err("[transfer]\npoints = [[0, 1, 1, 1, 1]]\nshift = 5\n")
            .contains("shift goes with preset"));
        assert!(err("[transfer]\npreset = \"CT-Bone\"\nshift = inf\n").contains("shift"));
        assert!(err("[transfer]\ncolormap = \"jet\"\n").contains("unknown colour map"));
        assert!(
            err("[transfer]\npreset = \"ramp\"\nopacity = [[0, 1]]\n").contains("go with colormap")
        );
        assert!(
            err("[transfer]\ncolormap = \"magma\"\nopacity = [[0, 1, 2]]\n").contains("expected 2")
        );
        assert!(err("[transfer]\ncolormap = \"magma\"\nrange = [3, 1]\n").contains("range"));
        assert!(
            err("[transfer]\npoints_opacity = [[0, 0, 0, 0, 1.5]]\n").contains("outside [0, 1]")
        );
        assert!(
            err("[transfer]\npoints = [[0, 0, 0, 0, 1]]\nunit_distance = 1\n")
                .contains("not with points")
        );
        assert!(err("[transfer]\npreset = \"ramp\"\nunit_distance = 0\n").contains("unit_distance"));
        assert!(err("[transfer]\npreset = \"ramp\"\nwhat = 0\n").contains("what"));
    }
}
