//! Tests of the NRRD geometry fields: every named space and its conversion to RAS, the
//! written forms of `space directions` and `space origin`, `none`, spacings, and the axis
//! matrices refused.

use super::super::space::parse_space;
use super::*;

/// The header `BASE` plus `lines`.
fn with(lines: &str) -> String {
    format!("{BASE}{lines}")
}

/// The axis matrix (and origin) the header `BASE` plus `lines` gives.
fn axes_of(lines: &str) -> Axes {
    parse(&with(lines))
        .unwrap_or_else(|e| panic!("{lines:?}: {e}"))
        .axes
}

/// A sheared, flipped direction set with distinct entries, so every negation shows.
const DIRECTIONS: &str = "(1,2,0.5) (0,-3,0.25) (0.1,0,4)";
const COLS: [[f64; 3]; 3] = [[1.0, 2.0, 0.5], [0.0, -3.0, 0.25], [0.1, 0.0, 4.0]];

#[test]
fn every_named_space_converts_to_ras() {
    // (spellings, negated world axes): teem's `_nrrdSpaceStrEqv`, compared ignoring case.
    let spaces: [(&[&str], [bool; 3]); 12] = [
        (
            &[
                "right-anterior-superior",
                "right anterior superior",
                "rightanteriorsuperior",
                "RAS",
            ],
            [false; 3],
        ),
        (
            &[
                "left-anterior-superior",
                "left anterior superior",
                "leftanteriorsuperior",
                "LAS",
            ],
            [true, false, false],
        ),
        (
            &[
                "left-posterior-superior",
                "left posterior superior",
                "leftposteriorsuperior",
                "LPS",
            ],
            [true, true, false],
        ),
        (&["right-anterior-superior-time", "RAST"], [false; 3]),
        (
            &["left-anterior-superior-time", "LAST"],
            [true, false, false],
        ),
        (
            &["left-posterior-superior-time", "lpst"],
            [true, true, false],
        ),
        (&["scanner-xyz"], [false; 3]),
        (&["scanner-xyz-time", "scanner-xyzt"], [false; 3]),
        (
            &["3D-right-handed", "3D right handed", "3Drighthanded"],
            [false; 3],
        ),
        // Decided (module doc of nrrd_space.rs): a left-handed frame is mirrored along x.
        (
            &["3D-left-handed", "3d left handed", "3Dlefthanded"],
            [true, false, false],
        ),
        (&["3D-right-handed-time", "3Drighthandedtime"], [false; 3]),
        (
            &["3D-left-handed-time", "3D left handed time"],
            [true, false, false],
        ),
    ];
    for (names, negate) in spaces {
        for name in names {
            let space = parse_space(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!(space.negate, negate, "{name}");
            let time = name.to_ascii_lowercase().contains("time")
                || name.ends_with('T')
                || name.ends_with('t');
            assert_eq!(space.dimension, if time { 4 } else { 3 }, "{name}");
            // Time spaces write 4 components; the time one is ignored.
            let (directions, origin) = if time {
                ("(1,2,0.5,0) (0,-3,0.25,0) (0.1,0,4,7)", "(5,6,7,8)")
            } else {
                (DIRECTIONS, "(5,6,7)")
            };
            let got = axes_of(&format!(
                "space: {name}\nspace directions: {directions}\nspace origin: {origin}\n"
            ));
            let want = Axes::from_cols(COLS)
                .with_origin([5.0, 6.0, 7.0])
                .negate_rows(negate);
            assert_eq!(got, want, "{name}");
        }
    }
    assert_eq!(parse_space("right-anterior"), None);
    let msg = message(&with("space: up-down-sideways\n"));
    assert!(
        msg.contains("line 7: space \"up-down-sideways\": unknown space"),
        "{msg}"
    );
}

#[test]
fn written_forms_of_directions_and_origin() {
    let want = Axes::from_cols(COLS);
    for directions in [
        DIRECTIONS,
        "(1, 2, 0.5) (0, -3, 0.25) (0.1, 0, 4)",
        "  (1 ,2 , 0.5)(0,-3,0.25)\t(0.1,0,4)  ",
        "(1e0,2.0,5e-1) (-0,-3,+0.25) (0.1,0.,4)",
    ] {
        assert_eq!(
            axes_of(&format!("space: RAS\nspace directions: {directions}\n")),
            want
        );
        // Without a space (teem wants one; przsweep takes the vectors as world coordinates).
        assert_eq!(axes_of(&format!("space directions: {directions}\n")), want);
        assert_eq!(
            axes_of(&format!(
                "space dimension: 3\nspace directions: {directions}\n"
            )),
            want
        );
    }
    // An unknown origin, spelled none or nan, stays zero.
    for origin in ["none", "(nan,nan,nan)", "(0, 0, 0)"] {
        let a = axes_of(&format!(
            "space: LPS\nspace directions: {DIRECTIONS}\nspace origin: {origin}\n"
        ));
        assert_eq!(a.origin, [0.0; 3], "{origin}");
    }
    let a =
        axes_of("space: left-posterior-superior\nspace origin: (-10.5, 20, 3)\nspacings: 1 2 3\n");
    // Spacings carry no orientation (A unchanged); the origin is a point of the space.
    assert_eq!(
        a,
        Axes::diagonal([1.0, 2.0, 3.0]).with_origin([10.5, -20.0, 3.0])
    );
}

#[test]
fn spacings_without_directions() {
    assert_eq!(axes_of(""), Axes::diagonal([1.0; 3]));
    assert_eq!(
        axes_of("spacings: 0.5 nan 2\n"),
        Axes::diagonal([0.5, 1.0, 2.0])
    );
    // teem allows any non-zero spacing: a negative one flips the axis.
    assert_eq!(
        axes_of("spacings: -0.5 1 2\n"),
        Axes::diagonal([-0.5, 1.0, 2.0])
    );
    assert_eq!(
        axes_of("spacings: NaN nan nan\nspace: RAS\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n"),
        Axes::diagonal([1.0; 3])
    );
    for bad in ["1 0 1", "1 inf 1", "1 2", "1 2 3 4", "a b c"] {
        let msg = message(&with(&format!("spacings: {bad}\n")));
        assert!(msg.contains("line 7: spacings"), "{bad}: {msg}");
    }
}

#[test]
fn refused_geometry_names_the_line() {
    let cases = [
        // The one rule for extreme axes (Axes::check): lengths outside [1e-30, 1e30].
        (
            "spacings: 1e160 1 1\n",
            "line 7: spacings \"1e160 1 1\": the axis matrix",
        ),
        ("spacings: 1e160 1 1\n", "outside [1e-30, 1e30]"),
        (
            "space directions: (1e-300,0,0) (0,1,0) (0,0,1)\n",
            "outside [1e-30, 1e30]",
        ),
        (
            "space: LPS\nspace directions: (1,0,0) (0,1,0) (1,1,0)\n",
            "line 8: space directions \"(1,0,0) (0,1,0) (1,1,0)\": the axis matrix",
        ),
        ("space directions: (1,0,0) (0,1,0) (2,0,0)\n", "is singular"),
        ("space directions: (1,0,0) (0,0,0) (0,0,1)\n", "is singular"),
        (
            "space directions: (1,0,0) (0,1,nan) (0,0,1)\n",
            "non-finite",
        ),
        (
            "space directions: (1,0,0) (0,inf,0) (0,0,1)\n",
            "non-finite",
        ),
        (
            "space: RAS\nspace directions: (1,0,0) none (0,0,1)\n",
            "line 8: space directions \"(1,0,0) none (0,0,1)\": axis 1 is \"none\"",
        ),
        (
            "space directions: (1,0,0) (0,1,0) (nan,nan,nan)\n",
            "axis 2 is \"none\"",
        ),
        ("space directions: (1,0,0) (0,1,0)\n", "expected 3 vectors"),
        (
            "space directions: (1,0,0) (0,1,0) (0,0,1) (1,1,1)\n",
            "expected 3 vectors",
        ),
        (
            "space directions: (1,0,0) (0,1,0) nonsense\n",
            "expected 3 vectors",
        ),
        (
            "space directions: (1,0,0) (0,1,0) (0,0,1\n",
            "expected 3 vectors",
        ),
        (
            "space directions: (1,0,0) (0,1,0) (0,0,x)\n",
            "expected 3 vectors",
        ),
        (
            "space: RAS\nspace directions: (1,0) (0,1) (0,0)\n",
            "a vector has 2 components, the space has 3",
        ),
        (
            "space: RAST\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n",
            "the space has 4",
        ),
        (
            "space dimension: 4\nspace directions: (1,0,0,0) (0,1,0,0) (0,0,1,0)\n",
            "a 4-D space cannot place a 3-D volume",
        ),
        ("space dimension: 0\n", "line 7: space dimension \"0\""),
        (
            "space: RAS\nspace dimension: 3\n",
            "line 8: both \"space\" and \"space dimension\"",
        ),
        (
            "spacings: 1 nan nan\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n",
            "line 8: both \"spacings\" and \"space directions\" given for axis 0",
        ),
        ("space: RAS\nspace origin: (1,2)\n", "line 8: space origin"),
        ("space: RAS\nspace origin: (1,2,inf)\n", "must be finite"),
        ("space: RAS\nspace origin: (1,2,nan)\n", "must be finite"),
        (
            "space: RAS\nspace origin: (1,2,3) (4,5,6)\n",
            "expected one vector",
        ),
    ];
    for (lines, says) in cases {
        let msg = message(&with(lines));
        assert!(msg.contains(says), "{lines:?}: {says:?} not in {msg:?}");
        assert!(!msg.contains('\n'));
    }
}
