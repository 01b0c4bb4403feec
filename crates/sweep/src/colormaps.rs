//! Named colour maps (grayscale, viridis, magma, inferno, plasma, Cool to Warm) spread over a
//! value range and combined with an opacity curve into a transfer function.
//!
//! viridis, magma, inferno and plasma are matplotlib's 256-entry tables
//! (`colormap_data`). grayscale is 33 evenly spaced greys from black to white.
//! "Cool to Warm" is ParaView's default diverging map: its control points (0: 0.231373,
//! 0.298039, 0.752941; 0.5: 0.865003 grey; 1: 0.705882, 0.0156863, 0.14902) interpolated in
//! Moreland's Msh colour space (K. Moreland, "Diverging Color Maps for Scientific
//! Visualization", ISVC 2009: polar CIELAB, with the hue of the unsaturated middle spun toward
//! each side), as ParaView's `ColorSpace: Diverging` does, sampled at 33 points. Colours are
//! used as the display values they are (no gamma change).

use crate::colormap_data::{INFERNO, MAGMA, PLASMA, VIRIDIS};
use crate::opacity::from_colour_and_opacity;
use crate::presets::{widen, RAMP_OPACITY};
use crate::transfer::TransferFunction;

/// The colour map names, as `--help` lists them.
pub const COLORMAP_NAMES: &[&str] = &[
    "grayscale",
    "viridis",
    "magma",
    "inferno",
    "plasma",
    "cool-to-warm",
];

/// ParaView's "Cool to Warm" control points `(x, [r, g, b])`.
const COOL_TO_WARM: [(f64, [f64; 3]); 3] = [
    (0.0, [0.231373, 0.298039, 0.752941]),
    (0.5, [0.865003, 0.865003, 0.865003]),
    (1.0, [0.705882, 0.0156863, 0.14902]),
];

/// The colour map `name` as control points `(t, [r, g, b])` with `t` from 0 to 1. Names are
/// case-insensitive and ignore spaces, `-` and `_` ("Cool to Warm" = "cool-to-warm").
pub fn colormap(name: &str) -> Result<Vec<(f64, [f64; 3])>, crate::Error> {
    let key: String = name
        .chars()
        .filter(|c| !matches!(c, ' ' | '-' | '_'))
        .collect::<String>()
        .to_ascii_lowercase();
    let table = |t: &[[f64; 3]; 256]| {
        t.iter()
            .enumerate()
            .map(|(i, c)| (i as f64 / 255.0, *c))
            .collect()
    };
    Ok(match key.as_str() {
        "grayscale" | "greyscale" | "gray" | "grey" => (0..=32)
            .map(|i| (i as f64 / 32.0, [i as f64 / 32.0; 3]))
            .collect(),
        "viridis" => table(&VIRIDIS),
        "magma" => table(&MAGMA),
        "inferno" => table(&INFERNO),
        "plasma" => table(&PLASMA),
        "cooltowarm" | "coolwarm" => (0..=32)
            .map(|i| {
                let t = i as f64 / 32.0;
                (t, sample_diverging(&COOL_TO_WARM, t))
            })
            .collect(),
        _ => {
            return Err(crate::Error::UnknownColormap {
                name: name.to_string(),
            })
        }
    })
}

/// A transfer function with colour map `name` spread over `range` and the opacity curve
/// `opacity` (`(v, a)` in data values, per `unit_distance`), or when `None` an opacity ramp
/// from 0 at the bottom of the range to [`RAMP_OPACITY`] at the top.
pub fn colormap_transfer(
    name: &str,
    opacity: Option<&[(f64, f64)]>,
    range: (f64, f64),
    unit_distance: f64,
) -> Result<TransferFunction, crate::Error> {
    let (lo, hi) = widen(range);
    let colours: Vec<(f64, [f64; 3])> = colormap(name)?
        .into_iter()
        .map(|(t, c)| (lo + (hi - lo) * t, c))
        .collect();
    let ramp = [(lo, 0.0), (hi, RAMP_OPACITY)];
    from_colour_and_opacity(&colours, opacity.unwrap_or(&ramp), unit_distance)
}

/// Colour at `t` of control points interpolated in Msh space (each segment by
/// [`interpolate_diverging`]).
pub fn sample_diverging(points: &[(f64, [f64; 3])], t: f64) -> [f64; 3] {
    let hi = points.partition_point(|p| p.0 <= t);
    if hi == 0 {
        return points[0].1;
    }
    if hi == points.len() {
        return points[hi - 1].1;
    }
    let (a, b) = (points[hi - 1], points[hi]);
    interpolate_diverging(a.1, b.1, (t - a.0) / (b.0 - a.0))
}

/// Moreland's InterpolateColor (figure 12 of the paper): `c1` to `c2` at `w` in [0, 1] through
/// Msh, with white put in the middle of two distinct saturated colours and the hue of an
/// unsaturated end adjusted.
pub fn interpolate_diverging(c1: [f64; 3], c2: [f64; 3], w: f64) -> [f64; 3] {
    use std::f64::consts::PI;
    let (mut m1, mut m2) = (rgb_to_msh(c1), rgb_to_msh(c2));
    let mut w = w;
    let rad_diff = |a: f64, b: f64| {
        let d = (a - b).abs();
        if d > PI {
            2.0 * PI - d
        } else {
            d
        }
    };
    if m1[1] > 0.05 && m2[1] > 0.05 && rad_diff(m1[2], m2[2]) > PI / 3.0 {
        let mid = m1[0].max(m2[0]).max(88.0);
        if w < 0.5 {
            m2 = [mid, 0.0, 0.0];
            w *= 2.0;
        } else {
            m1 = [mid, 0.0, 0.0];
            w = 2.0 * w - 1.0;
        }
    }
    if m1[1] < 0.05 && m2[1] > 0.05 {
        m1[2] = adjust_hue(m2, m1[0]);
    } else if m2[1] < 0.05 && m1[1] > 0.05 {
        m2[2] = adjust_hue(m1, m2[0]);
    }
    let m: [f64; 3] = std::array::from_fn(|i| (1.0 - w) * m1[i] + w * m2[i]);
    msh_to_rgb(m)
}

/// Moreland's AdjustHue: the hue for an unsaturated colour of magnitude `m_unsat` next to the
/// saturated `sat = [M, s, h]` (spun away from purple).
fn adjust_hue(sat: [f64; 3], m_unsat: f64) -> f64 {
    let [m, s, h] = sat;
    if m >= m_unsat {
        return h;
    }
    let spin = s * (m_unsat * m_unsat - m * m).sqrt() / (m * s.sin());
    if h > -std::f64::consts::PI / 3.0 {
        h + spin
    } else {
        h - spin
    }
}

/// CIE D65 white in XYZ as VTK's vtkMath uses it.
const WHITE: [f64; 3] = [0.9505, 1.0, 1.089];

/// sRGB (gamma encoded) to Msh: sRGB -> linear -> XYZ -> CIELAB (vtkMath's constants) ->
/// `M = |Lab|`, `s = acos(L / M)`, `h = atan2(b, a)`.
pub fn rgb_to_msh(rgb: [f64; 3]) -> [f64; 3] {
    let lin = rgb.map(|c| {
        if c > 0.04045 {
            ((c + 0.055) / 1.055).powf(2.4)
        } else {
            c / 12.92
        }
    });
    let [r, g, b] = lin;
    let xyz = [
        r * 0.4124 + g * 0.3576 + b * 0.1805,
        r * 0.2126 + g * 0.7152 + b * 0.0722,
        r * 0.0193 + g * 0.1192 + b * 0.9505,
    ];
    let f = |t: f64| {
        if t > 0.008856 {
            t.cbrt()
        } else {
            7.787 * t + 16.0 / 116.0
        }
    };
    let [fx, fy, fz] = std::array::from_fn(|i| f(xyz[i] / WHITE[i]));
    let lab = [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)];
    let m = (lab[0] * lab[0] + lab[1] * lab[1] + lab[2] * lab[2]).sqrt();
    let s = if m > 0.0 {
        (lab[0] / m).clamp(-1.0, 1.0).acos()
    } else {
        0.0
    };
    let h = lab[2].atan2(lab[1]);
    [m, s, h]
}

/// Msh to sRGB, the inverse of [`rgb_to_msh`], clamped to [0, 1].
pub fn msh_to_rgb(msh: [f64; 3]) -> [f64; 3] {
    let [m, s, h] = msh;
    let lab = [m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()];
    let fy = (lab[0] + 16.0) / 116.0;
    let fx = fy + lab[1] / 500.0;
    let fz = fy - lab[2] / 200.0;
    let finv = |f: f64| {
        if f * f * f > 0.008856 {
            f * f * f
        } else {
            (f - 16.0 / 116.0) / 7.787
        }
    };
    let [x, y, z] = std::array::from_fn(|i| finv([fx, fy, fz][i]) * WHITE[i]);
    let lin = [
        x * 3.2406 + y * -1.5372 + z * -0.4986,
        x * -0.9689 + y * 1.8758 + z * 0.0415,
        x * 0.0557 + y * -0.2040 + z * 1.0570,
    ];
    lin.map(|c| {
        let c = if c > 0.0031308 {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        } else {
            12.92 * c
        };
        c.clamp(0.0, 1.0)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn end_colours_are_the_published_ones() {
        let v = colormap("viridis").unwrap();
        assert!(v.len() >= 32);
        assert!(close(v[0].1, [0.267, 0.005, 0.329], 5e-4), "{:?}", v[0]);
        assert!(close(v[255].1, [0.993, 0.906, 0.144], 5e-4), "{:?}", v[255]);
        assert_eq!((v[0].0, v[255].0), (0.0, 1.0));
        let m = colormap("magma").unwrap();
        assert!(close(m[0].1, [0.001462, 0.000466, 0.013866], 1e-9));
        assert!(close(m[255].1, [0.987053, 0.991438, 0.749504], 1e-9));
        let i = colormap("inferno").unwrap();
        assert!(close(i[255].1, [0.988362, 0.998364, 0.644924], 1e-9));
        let p = colormap("plasma").unwrap();
        assert!(close(p[0].1, [0.050383, 0.029803, 0.527975], 1e-9));
        let g = colormap("Grayscale").unwrap();
        assert_eq!((g.len(), g[0].1, g[32].1), (33, [0.0; 3], [1.0; 3]));
    }

    #[test]
    fn cool_to_warm_keeps_paraviews_points_and_is_lighter_in_the_middle() {
        let c = colormap("Cool to Warm").unwrap();
        assert_eq!(c.len(), 33);
        for (t, want) in COOL_TO_WARM {
            let got = c.iter().find(|p| p.0 == t).unwrap().1;
            assert!(close(got, want, 2e-3), "t {t}: {got:?} vs {want:?}");
        }
        // Lightness (L* = M cos s) rises to the middle and falls after it.
        let l: Vec<f64> = c
            .iter()
            .map(|p| {
                let [m, s, _] = rgb_to_msh(p.1);
                m * s.cos()
            })
            .collect();
        assert!(l[..=16].windows(2).all(|w| w[1] > w[0] - 1e-9), "{l:?}");
        assert!(l[16..].windows(2).all(|w| w[1] < w[0] + 1e-9), "{l:?}");
    }

    #[test]
    fn cool_to_warm_matches_morelands_published_table() {
        // Moreland's 33-entry "CoolWarmFloat33" table (from the exact end colours; ParaView's
        // ends are rounded to 1/255, hence the tolerance).
        let c = colormap("cool-to-warm").unwrap();
        for (i, want) in [
            (1, [0.266233880, 0.353094838, 0.801466763]),
            (8, [0.552953156, 0.688929332, 0.995375608]),
            (24, [0.958003065, 0.602842431, 0.481775914]),
            (31, [0.752534934, 0.157246067, 0.184115123]),
        ] {
            assert!(close(c[i].1, want, 3e-3), "entry {i}: {:?}", c[i].1);
        }
    }

    #[test]
    fn msh_round_trips() {
        for rgb in [
            [0.2, 0.5, 0.9],
            [0.9, 0.1, 0.1],
            [0.5, 0.5, 0.5],
            [0.01, 0.02, 0.0],
        ] {
            assert!(close(msh_to_rgb(rgb_to_msh(rgb)), rgb, 1e-3), "{rgb:?}");
        }
    }

    #[test]
    fn colormap_transfer_spreads_over_the_range() {
        let tf = colormap_transfer("viridis", None, (100.0, 200.0), 1.0).unwrap();
        let (c0, t0) = tf.eval(100.0);
        assert!(close(c0, VIRIDIS[0], 1e-12) && t0 == 0.0);
        let (c1, t1) = tf.eval(200.0);
        assert!(close(c1, VIRIDIS[255], 1e-12) && t1 > 0.0);
        let tf = colormap_transfer(
            "magma",
            Some(&[(150.0, 0.0), (160.0, 0.5)]),
            (100.0, 200.0),
            1.0,
        )
        .unwrap();
        assert!(tf.is_zero_on(100.0, 150.0));
        assert!(!tf.is_zero_on(150.0, 200.0));
        let e = colormap("jet").unwrap_err();
        assert!(matches!(e, crate::Error::UnknownColormap { ref name } if name == "jet"));
        assert!(e
            .to_string()
            .starts_with("unknown colour map \"jet\" (known: "));
        assert!(e.to_string().contains("viridis"));
    }
}
