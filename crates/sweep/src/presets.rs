//! Named transfer-function presets in physical units, picked by `--tf-preset NAME` or
//! `[transfer] preset = "NAME"`.
//!
//! The CT and MR presets are 3D Slicer's volume-rendering presets (the `scalarOpacity` and
//! `colorTransfer` attributes of `Modules/Loadable/VolumeRendering/Resources/presets.xml` in
//! the Slicer repository, the same tables as ParaView's and VTK's volume property presets),
//! copied number for number. CT values are Hounsfield units. The MR presets are stated over
//! their own intensity ranges: MR-Default over 0..1024, MR-T2-Brain over 0..641, and MR-Angio
//! over -2048..3661 with its opacity rising between 151 and 201 (the range of a typical
//! time-of-flight angiogram's vessels). Slicer gives opacity per unit distance, so each preset
//! goes through [`crate::opacity::from_colour_and_opacity`] with the unit distance (1 world
//! unit unless the scene says otherwise). Slicer's shading parameters and gradient opacity are
//! not used.
//!
//! `ramp` is generic: over the volume's value range `[lo, hi]`, grey from black to white and
//! opacity from 0 at `lo` to [`RAMP_OPACITY`] at `hi`.

use crate::opacity::from_colour_and_opacity;
use crate::tf_import::parse_vtk_function;
use crate::transfer::TransferFunction;

/// Opacity per unit distance at the top of the `ramp` preset (and of a colour map without an
/// opacity curve).
pub const RAMP_OPACITY: f64 = 0.2;

/// One of Slicer's presets: the two VTK function strings (count first, then the numbers).
struct SlicerPreset {
    name: &'static str,
    scalar_opacity: &'static str,
    colour_transfer: &'static str,
}

/// Slicer's presets.xml, the presets the issue asks for.
const SLICER: &[SlicerPreset] = &[
    SlicerPreset {
        name: "CT-AAA",
        scalar_opacity: "12 -3024 0 143.556 0 166.222 0.686275 214.389 0.696078 419.736 0.833333 3071 0.803922",
        colour_transfer: "24 -3024 0 0 0 143.556 0.615686 0.356863 0.184314 166.222 0.882353 0.603922 0.290196 214.389 1 1 1 419.736 1 0.937033 0.954531 3071 0.827451 0.658824 1",
    },
    SlicerPreset {
        name: "CT-Bone",
        scalar_opacity: "8 -3024 0 -16.4458 0 641.385 0.715686 3071 0.705882",
        colour_transfer: "16 -3024 0 0 0 -16.4458 0.729412 0.254902 0.301961 641.385 0.905882 0.815686 0.552941 3071 1 1 1",
    },
    SlicerPreset {
        name: "CT-Lung",
        scalar_opacity: "12 -1000 0 -600 0 -599 0.15 -400 0.15 -399 0 2952 0",
        colour_transfer: "24 -1000 0.3 0.3 1 -600 0 0 1 -530 0.134704 0.781726 0.0724558 -460 0.929244 1 0.109473 -400 0.888889 0.254949 0.0240258 2952 1 0.3 0.3",
    },
    SlicerPreset {
        name: "CT-Muscle",
        scalar_opacity: "10 -3024 0 -155.407 0 217.641 0.676471 419.736 0.833333 3071 0.803922",
        colour_transfer: "20 -3024 0 0 0 -155.407 0.54902 0.25098 0.14902 217.641 0.882353 0.603922 0.290196 419.736 1 0.937033 0.954531 3071 0.827451 0.658824 1",
    },
    SlicerPreset {
        name: "CT-Soft-Tissue",
        scalar_opacity: "10 -2048 0 -167.01 0 -160 1 240 1 3661 1",
        colour_transfer: "20 -2048 0 0 0 -167.01 0 0 0 -160 0.0556356 0.0556356 0.0556356 240 1 1 1 3661 1 1 1",
    },
    SlicerPreset {
        name: "MR-Angio",
        scalar_opacity: "12 -2048 0 151.354 0 158.279 0.4375 190.112 0.580357 200.873 0.732143 3661 0.741071",
        colour_transfer: "24 -2048 0 0 0 151.354 0 0 0 158.279 0.74902 0.376471 0 190.112 1 0.866667 0.733333 200.873 0.937255 0.937255 0.937255 3661 1 1 1",
    },
    SlicerPreset {
        name: "MR-Default",
        scalar_opacity: "12 0 0 20 0 40 0.15 120 0.3 220 0.375 1024 0.5",
        colour_transfer: "24 0 0 0 0 20 0.168627 0 0 40 0.403922 0.145098 0.0784314 120 0.780392 0.607843 0.380392 220 0.847059 0.835294 0.788235 1024 1 1 1",
    },
    SlicerPreset {
        name: "MR-T2-Brain",
        scalar_opacity: "10 0 0 36.05 0 218.302 0.171429 412.406 1 641 1",
        colour_transfer: "16 0 0 0 0 98.7223 0.956863 0.839216 0.192157 412.406 0 0.592157 0.807843 641 1 1 1",
    },
];

/// The preset names, as `--help` lists them.
pub const PRESET_NAMES: &[&str] = &[
    "CT-AAA",
    "CT-Bone",
    "CT-Lung",
    "CT-Muscle",
    "CT-Soft-Tissue",
    "MR-Angio",
    "MR-Default",
    "MR-T2-Brain",
    "ramp",
];

/// The preset `name` (case-insensitive) with opacity per `unit_distance` world units;
/// `data_range` is the volume's value range, used by `ramp` only.
pub fn preset(
    name: &str,
    unit_distance: f64,
    data_range: (f64, f64),
) -> Result<TransferFunction, crate::Error> {
    if name.eq_ignore_ascii_case("ramp") {
        let (lo, hi) = widen(data_range);
        return from_colour_and_opacity(
            &[(lo, [0.0; 3]), (hi, [1.0; 3])],
            &[(lo, 0.0), (hi, RAMP_OPACITY)],
            unit_distance,
        );
    }
    let p = SLICER
        .iter()
        .find(|p| p.name.eq_ignore_ascii_case(name))
        .ok_or_else(|| crate::Error::UnknownPreset {
            name: name.to_string(),
        })?;
    let opacity = parse_vtk_function(p.scalar_opacity, 2)?;
    let colour = parse_vtk_function(p.colour_transfer, 4)?;
    let opacity: Vec<(f64, f64)> = opacity.iter().map(|r| (r[0], r[1])).collect();
    let colour: Vec<(f64, [f64; 3])> = colour.iter().map(|r| (r[0], [r[1], r[2], r[3]])).collect();
    from_colour_and_opacity(&colour, &opacity, unit_distance)
}

/// `tf` moved along the value axis by `shift` (every control point's value plus `shift`),
/// like the Shift slider of 3D Slicer's volume rendering module: a CT preset in Hounsfield
/// units fits data stored as `HU + 1024` with `shift = 1024`.
pub fn shifted(tf: &TransferFunction, shift: f64) -> Result<TransferFunction, crate::Error> {
    if !shift.is_finite() {
        return Err(crate::Error::Shift { value: shift });
    }
    let points = tf
        .points()
        .iter()
        .map(|p| crate::transfer::ControlPoint {
            v: p.v + shift,
            ..*p
        })
        .collect();
    TransferFunction::new(points)
}

/// A value range made usable: non-finite becomes `[0, 1]`, an empty one `[lo, lo + 1]`.
pub fn widen((lo, hi): (f64, f64)) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo, lo + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opacity::opacity_to_extinction;

    #[test]
    fn every_preset_parses_and_emits_somewhere_in_its_range() {
        for name in PRESET_NAMES {
            let tf = preset(name, 1.0, (-1024.0, 3071.0)).unwrap();
            let (lo, hi) = (tf.points()[0].v, tf.points().last().unwrap().v);
            assert!(!tf.is_zero_on(lo, hi), "{name} is zero on its range");
            assert!(tf.max_tau().is_finite());
        }
        assert!(preset("ct-bone", 1.0, (0.0, 1.0)).is_ok());
        let e = preset("CT-Nothing", 1.0, (0.0, 1.0)).unwrap_err();
        assert!(matches!(e, crate::Error::UnknownPreset { ref name } if name == "CT-Nothing"));
        assert!(e.to_string().contains("CT-Bone"));
        let e = shifted(&preset("ct-bone", 1.0, (0.0, 1.0)).unwrap(), f64::NAN).unwrap_err();
        assert_eq!(e.to_string(), "shift NaN must be a finite number");
    }

    #[test]
    fn ct_bone_matches_slicer_at_its_control_points() {
        let tf = preset("CT-Bone", 1.0, (0.0, 1.0)).unwrap();
        // Transparent below -16.4458 HU (air, fat, water), 0.715686 per mm at 641.385 HU.
        assert!(tf.is_zero_on(-3024.0, -16.4458));
        let (rgb, tau) = tf.eval(641.385);
        assert_eq!(rgb, [0.905882, 0.815686, 0.552941]);
        assert!((tau - opacity_to_extinction(0.715686, 1.0)).abs() < 1e-15);
        // Unit distance 2 halves the extinction.
        let half = preset("CT-Bone", 2.0, (0.0, 1.0)).unwrap();
        assert!((half.eval(641.385).1 - tau / 2.0).abs() < 1e-15);
    }

    #[test]
    fn soft_tissue_is_opaque_but_finite_and_lung_is_a_window() {
        let tf = preset("CT-Soft-Tissue", 1.0, (0.0, 1.0)).unwrap();
        assert!((tf.eval(0.0).1 - opacity_to_extinction(1.0, 1.0)).abs() < 1e-12);
        let lung = preset("CT-Lung", 1.0, (0.0, 1.0)).unwrap();
        assert!(lung.is_zero_on(-1000.0, -600.0));
        assert!(!lung.is_zero_on(-550.0, -450.0));
        assert!(lung.is_zero_on(-399.0, 2952.0));
    }

    #[test]
    fn a_shift_moves_every_control_point() {
        let tf = preset("CT-Bone", 1.0, (0.0, 1.0)).unwrap();
        let moved = shifted(&tf, 1024.0).unwrap();
        for v in [-2000.0, -16.4458, 100.0, 641.385, 2000.0] {
            let ((a, ta), (b, tb)) = (moved.eval(v + 1024.0), tf.eval(v));
            // Equal up to the rounding of v + 1024 and the interpolation weights.
            assert!((ta - tb).abs() < 1e-12, "{v}: {ta} {tb}");
            assert!(
                (0..3).all(|c| (a[c] - b[c]).abs() < 1e-12),
                "{v}: {a:?} {b:?}"
            );
        }
        assert!(moved.is_zero_on(0.0, 1024.0 - 16.4458));
        assert!(shifted(&tf, f64::NAN).is_err());
    }

    #[test]
    fn ramp_spans_the_data_range() {
        let tf = preset("ramp", 1.0, (10.0, 50.0)).unwrap();
        assert_eq!(tf.eval(10.0), ([0.0; 3], 0.0));
        let (rgb, tau) = tf.eval(50.0);
        assert_eq!(rgb, [1.0; 3]);
        assert!((tau - opacity_to_extinction(RAMP_OPACITY, 1.0)).abs() < 1e-15);
        assert!(preset("ramp", 1.0, (5.0, 5.0)).is_ok());
        assert!(preset("ramp", 1.0, (f64::NAN, 5.0)).is_ok());
    }
}
