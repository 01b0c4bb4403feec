//! Reading transfer functions from other programs' files: a ParaView colour-map JSON file
//! (`.json`) and a 3D Slicer volume property file (`.vp`).
//!
//! ParaView JSON (as "Export" in ParaView's colour map editor writes it) is a list of colour
//! maps, or one map, each an object with `RGBPoints` (x, r, g, b quadruples), optionally
//! `Points` (x, opacity, midpoint, sharpness quadruples) and `ColorSpace`. The first map is
//! used. Of `Points` only x and opacity are used: the midpoint and sharpness (VTK's
//! non-linear shaping between two points) are ignored, so the opacity is linear between
//! points. Without `Points` the opacity ramps from 0 to [`RAMP_OPACITY`] over the RGBPoints'
//! range. `ColorSpace` "Diverging" is interpolated in Msh space (sampled 8 times per segment,
//! [`crate::colormaps::interpolate_diverging`]); every other colour space linearly in RGB.
//!
//! A Slicer `.vp` file is text, one item per line: interpolation type, shading, ambient,
//! diffuse, specular, specular power, then the scalar opacity function, the gradient opacity
//! function and the colour transfer function, each written as VTK writes a function: a count
//! `N` and then `N` numbers (x, opacity pairs; x, r, g, b quadruples). Only the scalar opacity
//! and the colour are used.
//!
//! Opacity in both is per unit distance and is converted by
//! [`crate::opacity::from_colour_and_opacity`].

use crate::colormaps::interpolate_diverging;
use crate::opacity::from_colour_and_opacity;
use crate::presets::RAMP_OPACITY;
use crate::transfer::TransferFunction;
use crate::Error as SettingError;
use przsweep_octree::Error;
use std::path::Path;

/// A [`SettingError::VtkFunction`] saying `message`.
fn vtk_function(message: String) -> SettingError {
    SettingError::VtkFunction { message }
}

/// A [`SettingError::ParaviewJson`] about the member `key` (when one is at fault).
fn json(key: Option<&'static str>, message: impl Into<String>) -> SettingError {
    SettingError::ParaviewJson {
        key,
        message: message.into(),
    }
}

/// Parses a VTK function string `N x0 y0 ...`: the count `N` (a multiple of `stride`) and
/// then exactly `N` finite numbers, returned as rows of `stride`.
pub fn parse_vtk_function(text: &str, stride: usize) -> Result<Vec<Vec<f64>>, SettingError> {
    let mut words = text.split_whitespace();
    let count_word = words
        .next()
        .ok_or_else(|| vtk_function("an empty function line".into()))?;
    let count: usize = count_word
        .parse()
        .map_err(|_| vtk_function(format!("the count {count_word:?} is not a whole number")))?;
    let numbers = words
        .map(|w| {
            w.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| vtk_function(format!("{w:?} is not a finite number")))
        })
        .collect::<Result<Vec<f64>, SettingError>>()?;
    if count == 0 || !count.is_multiple_of(stride) || numbers.len() != count {
        return Err(vtk_function(format!(
            "the count {count} must be a positive multiple of {stride} and match the {} numbers after it",
            numbers.len()
        )));
    }
    Ok(numbers.chunks(stride).map(<[f64]>::to_vec).collect())
}

/// Reads a transfer function file by its extension (`.json` ParaView, `.vp` Slicer); errors
/// name the file.
pub fn load_transfer_file(path: &Path, unit_distance: f64) -> Result<TransferFunction, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::io(path, "reading the transfer function", e))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let parsed = match ext.as_str() {
        "json" => parse_paraview_json(&text, unit_distance),
        "vp" => parse_slicer_vp(&text, unit_distance),
        _ => {
            return Err(Error::unsupported(
                path,
                "unknown transfer function file type (the name must end in .json or .vp)",
            ))
        }
    };
    parsed.map_err(|e| Error::new(path, e.to_string()))
}

/// Parses ParaView colour-map JSON (see the module doc).
pub fn parse_paraview_json(
    text: &str,
    unit_distance: f64,
) -> Result<TransferFunction, SettingError> {
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| json(None, format!("invalid ParaView colour map JSON: {e}")))?;
    let map = match &value {
        serde_json::Value::Array(maps) => maps
            .first()
            .ok_or_else(|| json(None, "an empty list of colour maps"))?,
        other => other,
    };
    let map = map
        .as_object()
        .ok_or_else(|| json(None, "a colour map must be a JSON object"))?;
    let numbers = |key: &'static str| -> Result<Option<Vec<f64>>, SettingError> {
        let Some(v) = map.get(key) else {
            return Ok(None);
        };
        let list = v
            .as_array()
            .ok_or_else(|| json(Some(key), format!("{key} must be a list of numbers")))?;
        list.iter()
            .map(|x| {
                x.as_f64()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| json(Some(key), format!("{key} holds {x}, not a finite number")))
            })
            .collect::<Result<Vec<f64>, SettingError>>()
            .map(Some)
    };
    let rgb = numbers("RGBPoints")?
        .ok_or_else(|| json(Some("RGBPoints"), "no RGBPoints in the colour map"))?;
    if rgb.is_empty() || rgb.len() % 4 != 0 {
        return Err(json(
            Some("RGBPoints"),
            format!(
                "RGBPoints has {} numbers, not a positive multiple of 4 (x, r, g, b)",
                rgb.len()
            ),
        ));
    }
    let mut colours: Vec<(f64, [f64; 3])> =
        rgb.chunks(4).map(|c| (c[0], [c[1], c[2], c[3]])).collect();
    let diverging = map
        .get("ColorSpace")
        .and_then(|c| c.as_str())
        .is_some_and(|c| c.eq_ignore_ascii_case("diverging"));
    if diverging {
        colours = resample_diverging(&colours, 8);
    }
    let opacity: Vec<(f64, f64)> = match numbers("Points")? {
        Some(p) if p.is_empty() || p.len() % 4 != 0 => {
            return Err(json(
                Some("Points"),
                format!(
                    "Points has {} numbers, not a positive multiple of 4 (x, opacity, midpoint, sharpness)",
                    p.len()
                ),
            ))
        }
        Some(p) => p.chunks(4).map(|c| (c[0], c[1])).collect(),
        None => {
            let lo = colours.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
            let hi = colours
                .iter()
                .map(|c| c.0)
                .fold(f64::NEG_INFINITY, f64::max);
            vec![(lo, 0.0), (hi, RAMP_OPACITY)]
        }
    };
    from_colour_and_opacity(&colours, &opacity, unit_distance)
}

/// Adds `n - 1` Msh-interpolated points inside each segment of a colour curve.
fn resample_diverging(colours: &[(f64, [f64; 3])], n: usize) -> Vec<(f64, [f64; 3])> {
    let mut out = vec![colours[0]];
    for w in colours.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.0 > a.0 {
            for k in 1..n {
                let t = k as f64 / n as f64;
                out.push((a.0 + (b.0 - a.0) * t, interpolate_diverging(a.1, b.1, t)));
            }
        }
        out.push(b);
    }
    out
}

/// Parses a Slicer `.vp` volume property file (see the module doc).
pub fn parse_slicer_vp(text: &str, unit_distance: f64) -> Result<TransferFunction, SettingError> {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.len() < 9 {
        return Err(SettingError::VpTooShort { found: lines.len() });
    }
    let function = |line: usize, part: &'static str, stride: usize| {
        parse_vtk_function(lines[line - 1], stride).map_err(|e| SettingError::VpLine {
            line,
            part,
            source: Box::new(e),
        })
    };
    let opacity = function(7, "scalar opacity", 2)?;
    let colour = function(9, "colour", 4)?;
    let opacity: Vec<(f64, f64)> = opacity.iter().map(|r| (r[0], r[1])).collect();
    let colour: Vec<(f64, [f64; 3])> = colour.iter().map(|r| (r[0], [r[1], r[2], r[3]])).collect();
    from_colour_and_opacity(&colour, &opacity, unit_distance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opacity::opacity_to_extinction;

    const VP: &str = "1\n1\n0.1\n0.9\n0.2\n10\n8 -3024 0 -16.4458 0 641.385 0.715686 3071 0.705882\n4 0 1 255 1\n16 -3024 0 0 0 -16.4458 0.729412 0.254902 0.301961 641.385 0.905882 0.815686 0.552941 3071 1 1 1\n";

    #[test]
    fn slicer_vp_gives_the_same_function_as_the_preset() {
        let tf = parse_slicer_vp(VP, 1.0).unwrap();
        assert_eq!(
            tf,
            crate::presets::preset("CT-Bone", 1.0, (0.0, 1.0)).unwrap()
        );
    }

    #[test]
    fn paraview_json_uses_x_and_opacity() {
        let text = r#"[{"ColorSpace": "RGB", "Name": "test",
            "RGBPoints": [0, 0, 0, 0, 100, 1, 0.5, 0],
            "Points": [10, 0, 0.5, 0, 100, 0.5, 0.3, 1]}]"#;
        let tf = parse_paraview_json(text, 1.0).unwrap();
        let v: Vec<f64> = tf.points().iter().map(|p| p.v).collect();
        assert_eq!(v, vec![0.0, 10.0, 100.0]);
        assert_eq!(tf.points()[1].rgb, [0.1, 0.05, 0.0]);
        assert_eq!(tf.points()[1].tau, 0.0);
        assert!((tf.points()[2].tau - opacity_to_extinction(0.5, 1.0)).abs() < 1e-15);
        // One object (not a list), no Points: a ramp over the colour range.
        let tf = parse_paraview_json(r#"{"RGBPoints": [0, 0, 0, 1, 1, 1, 0, 0]}"#, 1.0).unwrap();
        assert_eq!(tf.eval(0.0).1, 0.0);
        assert!(tf.eval(1.0).1 > 0.0);
        // Diverging is resampled in Msh: the middle of blue to red is light.
        let tf = parse_paraview_json(
            r#"{"ColorSpace": "Diverging", "RGBPoints": [0, 0.23, 0.299, 0.754, 1, 0.706, 0.016, 0.15]}"#,
            1.0,
        )
        .unwrap();
        assert!(
            tf.eval(0.5).0.iter().all(|&c| c > 0.8),
            "{:?}",
            tf.eval(0.5)
        );
    }

    #[test]
    fn bad_files_are_one_line_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let cases: [(&str, &str, &str); 7] = [
            ("a.json", "{", "invalid ParaView"),
            ("b.json", r#"{"RGBPoints": [0, 0, 0]}"#, "multiple of 4"),
            ("c.json", r#"{"Points": [0, 0, 0, 0]}"#, "no RGBPoints"),
            (
                "d.json",
                r#"{"RGBPoints": [0, 0, 0, 0], "Points": [0, 2, 0.5, 0]}"#,
                "outside [0, 1]",
            ),
            ("e.vp", "1\n1\n", "9 lines"),
            ("f.vp", &VP.replace("8 -3024", "6 -3024"), "line 7"),
            ("g.txt", "", "must end in .json or .vp"),
        ];
        for (name, text, want) in cases {
            let path = dir.path().join(name);
            std::fs::write(&path, text).unwrap();
            let e = load_transfer_file(&path, 1.0).unwrap_err();
            assert_eq!(e.path(), path);
            let s = e.to_string();
            assert!(s.contains(want) && !s.contains('\n'), "{name}: {s}");
        }
        let missing = dir.path().join("none.vp");
        assert_eq!(
            load_transfer_file(&missing, 1.0).unwrap_err().path(),
            missing
        );
    }

    #[test]
    fn vtk_function_strings() {
        assert_eq!(
            parse_vtk_function("4 0 1 255 1", 2).unwrap(),
            vec![vec![0.0, 1.0], vec![255.0, 1.0]]
        );
        assert!(parse_vtk_function("3 0 1 2", 2).is_err());
        assert!(parse_vtk_function("4 0 1 2", 2).is_err());
        assert!(parse_vtk_function("2 0 nan", 2).is_err());
        assert!(parse_vtk_function("", 2).is_err());
    }

    #[test]
    fn parse_errors_say_the_line_or_member() {
        let e = parse_slicer_vp("1\n1\n", 1.0).unwrap_err();
        assert_eq!(e, SettingError::VpTooShort { found: 2 });
        assert_eq!(
            e.to_string(),
            "a Slicer volume property file has 9 lines (6 numbers, then the scalar opacity, \
             gradient opacity and colour functions), found 2"
        );
        let e = parse_slicer_vp(&VP.replace("8 -3024", "6 -3024"), 1.0).unwrap_err();
        assert!(matches!(
            e,
            SettingError::VpLine {
                line: 7,
                part: "scalar opacity",
                ..
            }
        ));
        assert_eq!(
            e.to_string(),
            "line 7 (scalar opacity): the count 6 must be a positive multiple of 2 and match \
             the 8 numbers after it"
        );
        let e = parse_paraview_json(r#"{"RGBPoints": [0, 0, 0]}"#, 1.0).unwrap_err();
        assert!(matches!(
            e,
            SettingError::ParaviewJson {
                key: Some("RGBPoints"),
                ..
            }
        ));
        let e = parse_paraview_json(r#"[{"RGBPoints": [0, 0, 0, 0], "Points": "x"}]"#, 1.0);
        assert_eq!(
            e.unwrap_err().to_string(),
            "Points must be a list of numbers"
        );
    }
}
