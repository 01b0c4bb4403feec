//! Tests of the NRRD header parser: accepted spellings, refused values, and proptests that no
//! input makes it panic.

use super::*;
use proptest::prelude::*;

const BASE: &str =
    "NRRD0004\ndimension: 3\nsizes: 64 64 93\ntype: short\nendian: little\nencoding: raw\n";

fn parse(text: &str) -> Result<NrrdHeader> {
    parse_nrrd_header(text.as_bytes(), Path::new("h.nhdr"))
}

fn message(text: &str) -> String {
    parse(text).unwrap_err().message()
}

#[test]
fn real_headsq_header() {
    let text = "NRRD0004\ndimension: 3\nsizes: 64 64 93\nspacings: 3.2 3.2 1.5\nendian: little\ntype: short\nencoding: raw\nspace: 3D-left-handed\ndata file: quarter.%d 1 93 1\n";
    let h = parse(text).unwrap();
    assert_eq!(h.dims, [64, 64, 93]);
    assert_eq!(h.dtype, DType::I16);
    assert_eq!(h.endian, Endian::Little);
    // 3D-left-handed with spacings only: spacings carry no orientation, A = diag(spacings).
    assert_eq!(h.axes, Axes::diagonal([3.2, 3.2, 1.5]));
    assert!(!h.gzip);
    assert_eq!(h.data_files.count(), 93);
    assert_eq!(h.data_files.name(0), "quarter.1");
    assert_eq!(h.data_files.name(92), "quarter.93");
}

#[test]
fn type_spellings() {
    // Every spelling of teem's `_nrrdTypeStrEqv`, with the przsweep name of its type.
    let cases: [(&[&str], &str); 10] = [
        (&["signed char", "int8", "int8_t"], "i8"),
        (&["uchar", "unsigned char", "uint8", "uint8_t"], "u8"),
        (
            &[
                "short",
                "short int",
                "signed short",
                "signed short int",
                "int16",
                "int16_t",
            ],
            "i16",
        ),
        (
            &[
                "ushort",
                "unsigned short",
                "unsigned short int",
                "uint16",
                "uint16_t",
            ],
            "u16",
        ),
        (&["int", "signed int", "int32", "int32_t"], "i32"),
        (&["uint", "unsigned int", "uint32", "uint32_t"], "u32"),
        (
            &[
                "longlong",
                "long long",
                "long long int",
                "signed long long",
                "signed long long int",
                "int64",
                "int64_t",
            ],
            "i64",
        ),
        (
            &[
                "ulonglong",
                "unsigned long long",
                "unsigned long long int",
                "uint64",
                "uint64_t",
            ],
            "u64",
        ),
        (&["float"], "f32"),
        (&["double"], "f64"),
    ];
    let mut accepted = 0;
    for (names, ours) in cases {
        for name in names {
            // teem compares type names ignoring case; repeated spaces are tolerated here.
            let shouting = name.to_ascii_uppercase().replace(' ', "  ");
            for spelling in [name.to_string(), shouting] {
                let text = BASE.replace("type: short", &format!("type: {spelling}"));
                match DType::parse(ours) {
                    Some(dtype) => {
                        assert_eq!(parse(&text).unwrap().dtype, dtype, "{spelling}");
                        accepted += 1;
                    }
                    None => {
                        let msg = message(&text);
                        assert!(
                            msg.contains(&format!(
                                "line 4: type {spelling:?} ({ours}) is not supported"
                            )),
                            "{spelling}: {msg}"
                        );
                    }
                }
            }
        }
    }
    // At least u8 (4 spellings), i16 (6), u16 (5) and f32 (1), twice each.
    assert!(accepted >= 32, "{accepted}");
    assert!(
        message(&BASE.replace("type: short", "type: block")).contains("(block) is not supported")
    );
    assert!(message(&BASE.replace("type: short", "type: char")).contains("unknown type \"char\""));
    assert!(message(&BASE.replace("type: short", "type: quux")).contains("unknown type"));
}

#[test]
fn endian_and_field_names_ignore_case() {
    let h = parse(&BASE.replace("endian: little", "endian: BIG")).unwrap();
    assert_eq!(h.endian, Endian::Big);
    let h = parse(&BASE.replace("endian: little", "endian: Little")).unwrap();
    assert_eq!(h.endian, Endian::Little);
    let text = BASE
        .replace("sizes:", "SIZES:")
        .replace("type:", "Type:")
        .replace("encoding: raw", "Encoding: RAW");
    let h = parse(&format!(
        "{text}Space: LPS\nSpaceDirections: (2,0,0) (0,3,0) (0,0,4)\nspaceorigin: (1,2,3)\n"
    ))
    .unwrap();
    assert_eq!(h.dims, [64, 64, 93]);
    assert_eq!(
        h.axes,
        Axes::diagonal([-2.0, -3.0, 4.0]).with_origin([-1.0, -2.0, 3.0])
    );
    assert!(parse(&BASE.replace("NRRD0004", "NRRD00.01")).is_ok());
}

#[test]
fn attached_header_length_and_encodings() {
    let mut bytes = BASE.replace("encoding: raw", "encoding: gz").into_bytes();
    let header_end = bytes.len() + 1;
    bytes.extend_from_slice(b"\n\x00\x01binary");
    let h = parse_nrrd_header(&bytes, Path::new("a.nrrd")).unwrap();
    assert!(h.gzip);
    assert_eq!(h.header_len, header_end);
    assert_eq!(h.data_files, NrrdDataFiles::Attached);
    assert!(message(&BASE.replace("encoding: raw", "encoding: ascii"))
        .contains("line 6: encoding \"ascii\""));
}

#[test]
fn refused_headers_name_the_line() {
    let cases = [
        (
            BASE.replace("NRRD0004", "NRRD0009"),
            "line 1: not an NRRD file",
        ),
        (
            BASE.replace("dimension: 3", "dimension: 4"),
            "line 2: dimension \"4\"",
        ),
        (
            BASE.replace("sizes: 64 64 93", "sizes: 64 64"),
            "line 3: sizes",
        ),
        (
            BASE.replace("sizes: 64 64 93", "sizes: 64 -1 93"),
            "line 3: sizes",
        ),
        (
            BASE.replace("endian: little", "endian: middle"),
            "line 5: endian",
        ),
        (
            BASE.replace("endian: little\n", ""),
            "missing field \"endian\"",
        ),
        (
            BASE.replace("sizes: 64 64 93\n", ""),
            "missing required field \"sizes\"",
        ),
        (
            format!("{BASE}type: short\n"),
            "line 7: field \"type\" given twice",
        ),
        (format!("{BASE}byte skip: -1\n"), "line 7: byte skip -1"),
        (format!("{BASE}line skip: x\n"), "line 7: line skip"),
        (format!("{BASE}spacings: 1 0 1\n"), "line 7: spacings"),
        (
            format!("{BASE}spacings: 1 1 1\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n"),
            "line 8: both",
        ),
        (
            format!("{BASE}space directions: (1,0,0) none (0,0,1)\n"),
            "line 7: space directions",
        ),
        (
            format!("{BASE}space directions: (1,0,0) (0,1) (0,0,1)\n"),
            "line 7: space directions",
        ),
        (
            format!("{BASE}data file: q.%d 1 92 1\n"),
            "line 7: data file",
        ),
        (
            format!("{BASE}data file: q.%d%d 1 93 1\n"),
            "exactly one %d",
        ),
        (
            format!("{BASE}data file: q.%d 1 93 0\n"),
            "step must be non-zero",
        ),
        (format!("{BASE}data file: q.%d 1 93 1 4\n"), "subdim"),
        (
            format!("{BASE}data file: LIST\na\nb\n"),
            "2 file names listed, the sizes need 93",
        ),
        (
            format!("{BASE}thing\n"),
            "line 7: expected \"field: value\"",
        ),
        (
            format!("{BASE}Sizes: 1 2 3\n"),
            "line 7: field \"sizes\" given twice",
        ),
        (
            format!("{BASE}Flavour: 1 2 3\n"),
            "line 7: unknown field \"Flavour\"",
        ),
    ];
    for (text, says) in cases {
        let msg = message(&text);
        assert!(msg.contains(says), "{says:?} not in {msg:?}");
        assert!(!msg.contains('\n'));
    }
}

#[test]
fn accepted_optional_fields() {
    let text = format!(
        "{BASE}# comment\ncontent: head\nkinds: domain domain domain\nspace: left-posterior-superior\nspace directions: (0,0,3) (0,4,0) (1.5,0,0)\nspace origin: (0,0,0)\nbyte skip: 12\nline skip: 2\nmy key:=my value: with colon\ndata file: LIST 2\n{}",
        (1..=93).map(|k| format!("slice{k}.raw\n")).collect::<String>()
    );
    let h = parse(&text).unwrap();
    // LPS to RAS negates x and y of every direction.
    let cols = [[0.0, 0.0, 3.0], [0.0, -4.0, 0.0], [-1.5, 0.0, 0.0]];
    assert_eq!(h.axes, Axes::from_cols(cols));
    assert_eq!((h.byte_skip, h.line_skip), (12, 2));
    assert_eq!(h.data_files.count(), 93);
    assert_eq!(h.data_files.name(4), "slice5.raw");
}

#[test]
fn patterns_with_width_and_subdim() {
    let h = parse(&format!("{BASE}data file: img%03d.raw 0 92 1 2\n")).unwrap();
    assert_eq!(h.data_files.name(7), "img007.raw");
    let h = parse(&format!("{BASE}data file: 100%%_%4d 186 2 -2\n")).unwrap();
    assert_eq!(h.data_files.count(), 93);
    assert_eq!(h.data_files.name(0), "100%_ 186");
    let h = parse(&format!("{BASE}data file: whole.%d 5 5 1 3\n")).unwrap();
    assert_eq!(h.data_files.count(), 1);
    assert_eq!(h.data_files.name(0), "whole.5");
    let h = parse(&format!("{BASE}data file: my data.raw\n")).unwrap();
    assert_eq!(h.data_files, NrrdDataFiles::Single("my data.raw".into()));
}

#[path = "nrrd_space_tests.rs"]
mod space;

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = parse_nrrd_header(&bytes, Path::new("p.nrrd"));
        let mut with_magic = b"NRRD0004\n".to_vec();
        with_magic.extend_from_slice(&bytes);
        let _ = parse_nrrd_header(&with_magic, Path::new("p.nrrd"));
    }

    #[test]
    fn mutated_headers_never_panic(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in any::<prop::sample::Index>(),
    ) {
        let full = format!("{BASE}spacings: 1 2 3\ndata file: q.%03d 1 93 1\n\nrest");
        let mut bytes = full.into_bytes();
        for (at, b) in edits {
            let i = at.index(bytes.len());
            bytes[i] = b;
        }
        let n = cut.index(bytes.len() + 1);
        if let Ok(h) = parse_nrrd_header(&bytes[..n], Path::new("p.nhdr")) {
            prop_assert!(h.dims.iter().all(|&d| d > 0));
            prop_assert!(h.header_len <= n);
            for i in 0..h.data_files.count().min(3) {
                let _ = h.data_files.name(i);
            }
        }
    }

    #[test]
    fn random_field_lines_never_panic(lines in proptest::collection::vec("[a-z ]{0,12}:[ -~]{0,30}", 0..8)) {
        let text = format!("{BASE}{}\n", lines.join("\n"));
        let _ = parse(&text);
    }
}

#[test]
fn refusals_say_their_kind_and_field() {
    let missing = parse("NRRD0004\ndimension: 3\ntype: short\nencoding: raw\n").unwrap_err();
    assert!(
        matches!(&missing, Error::BadHeader { field, .. } if field == "sizes"),
        "{missing:?}"
    );
    let bad = parse(&BASE.replace("endian: little", "endian: middle")).unwrap_err();
    assert!(
        matches!(&bad, Error::BadHeader { field, .. } if field == "endian"),
        "{bad:?}"
    );
    let line = BASE.lines().position(|l| l.starts_with("type:")).unwrap() + 1;
    let bad = parse(&BASE.replace("type: short", "type: quaternion")).unwrap_err();
    assert!(
        matches!(&bad, Error::BadHeader { field, line: Some(l), .. } if field == "type" && *l == line),
        "{bad:?}"
    );
    assert!(bad
        .to_string()
        .ends_with(&format!("line {line}: unknown type \"quaternion\"")));
    let bz2 = parse(&BASE.replace("encoding: raw", "encoding: bzip2")).unwrap_err();
    assert!(matches!(bz2, Error::Unsupported { .. }), "{bz2:?}");
    assert_eq!(bz2.to_string(), format!("h.nhdr: {}", bz2.message()));
    assert!(
        bz2.message().starts_with("line 6: encoding \"bzip2\""),
        "{bz2}"
    );
}
