//! Tests of the MetaImage reader: every sample type, byte order, attached and detached data,
//! zlib compression, file lists and patterns, and the axis matrix.

use super::*;
use crate::input::tests::{expected_samples, read_all, sample_bytes};
use std::io::Write;

/// The ElementType of a sample type.
pub(crate) fn met_type(dtype: DType) -> &'static str {
    match dtype {
        DType::U8 => "MET_UCHAR",
        DType::I8 => "MET_CHAR",
        DType::U16 => "MET_USHORT",
        DType::I16 => "MET_SHORT",
        DType::U32 => "MET_UINT",
        DType::I32 => "MET_INT",
        DType::F32 => "MET_FLOAT",
        DType::F64 => "MET_DOUBLE",
    }
}

/// zlib-compresses `bytes`.
pub(crate) fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(bytes).unwrap();
    enc.finish().unwrap()
}

fn header(dims: [usize; 3], dtype: DType, endian: Endian, compressed: bool, data: &str) -> String {
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = {}\n\
         CompressedData = {}\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 10 20 30\n\
         CenterOfRotation = 0 0 0\nAnatomicalOrientation = RAI\nElementSpacing = 0.5 2 3\n\
         DimSize = {} {} {}\nElementType = {}\nElementDataFile = {data}\n",
        if endian == Endian::Big {
            "True"
        } else {
            "False"
        },
        if compressed { "True" } else { "False" },
        dims[0],
        dims[1],
        dims[2],
        met_type(dtype)
    )
}

#[test]
fn every_type_order_and_compression_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    for dims in [[7, 5, 3], [2, 2, 2]] {
        for dtype in DType::ALL {
            for endian in [Endian::Little, Endian::Big] {
                for compressed in [false, true] {
                    let values = expected_samples(dtype, dims);
                    let mut data = sample_bytes(dtype, endian, &values);
                    if compressed {
                        data = zlib(&data);
                    }
                    let tag = format!("{dtype}_{endian:?}_{compressed}_{}", dims[0]);
                    let mha = dir.path().join(format!("{tag}.mha"));
                    let mut bytes = header(dims, dtype, endian, compressed, "LOCAL").into_bytes();
                    bytes.extend_from_slice(&data);
                    std::fs::write(&mha, bytes).unwrap();
                    let mhd = dir.path().join(format!("{tag}.mhd"));
                    std::fs::write(dir.path().join(format!("{tag}.raw")), &data).unwrap();
                    let text = header(dims, dtype, endian, compressed, &format!("{tag}.raw"));
                    std::fs::write(&mhd, text).unwrap();
                    for path in [mha, mhd] {
                        let mut src = open_metaimage(&path, &InputOptions::default()).unwrap();
                        assert_eq!((src.info().dims, src.info().dtype), (dims, dtype));
                        let got = read_all(src.as_mut()).unwrap();
                        assert_eq!(got, values, "{}", path.display());
                    }
                }
            }
        }
    }
}

#[test]
fn transform_matrix_spacing_and_lps_give_the_axis_matrix() {
    let h = parse_metaimage_header(
        header([7, 5, 3], DType::U8, Endian::Little, false, "LOCAL").as_bytes(),
        Path::new("a.mha"),
    )
    .unwrap();
    assert_eq!(h.anatomical_orientation.as_deref(), Some("RAI"));
    // Axis i points along LPS +y (the first three numbers), axis j along LPS -x, k along +z;
    // spacing 0.5, 2, 3; LPS to RAS negates x and y.
    let a = h.axes();
    assert_eq!(a.cols, [[0.0, -0.5, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 3.0]]);
    assert_eq!(a.origin, [-10.0, -20.0, 30.0]);
    assert_eq!(a.orientation_code(), "PRS");
    // No TransformMatrix: diag(spacing) in LPS, so x and y flip.
    let h = parse_metaimage_header(
        b"NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementSpacing = 1 2 3\nElementDataFile = LOCAL\n",
        Path::new("b.mha"),
    )
    .unwrap();
    assert_eq!(
        h.axes().cols,
        [[-1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, 3.0]]
    );
}

#[test]
fn lists_patterns_and_header_size() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [7, 5, 3];
    let dtype = DType::I16;
    let values = expected_samples(dtype, dims);
    let slice = 7 * 5;
    let mut names = Vec::new();
    for z in 0..3 {
        let name = format!("sl{:02}.raw", 2 * z + 1);
        let mut bytes = vec![0xEEu8; 5];
        bytes.extend(sample_bytes(
            dtype,
            Endian::Little,
            &values[z * slice..(z + 1) * slice],
        ));
        std::fs::write(dir.path().join(&name), bytes).unwrap();
        names.push(name);
    }
    let base = "NDims = 3\nDimSize = 7 5 3\nElementType = MET_SHORT\nHeaderSize = 5\n";
    // HeaderSize is skipped at the start of every data file (as MetaIO does for slice files).
    let list = dir.path().join("l.mhd");
    std::fs::write(
        &list,
        format!("{base}ElementDataFile = LIST 2D\n{}\n", names.join("\n")),
    )
    .unwrap();
    let pattern = dir.path().join("p.mhd");
    std::fs::write(
        &pattern,
        format!("{base}ElementDataFile = sl%02d.raw 1 5 2\n"),
    )
    .unwrap();
    for path in [list, pattern] {
        let mut src = open_metaimage(&path, &InputOptions::default()).unwrap();
        assert_eq!(
            read_all(src.as_mut()).unwrap(),
            values,
            "{}",
            path.display()
        );
    }
    // HeaderSize = -1: the samples are the last bytes of the file.
    let mut bytes = vec![1u8; 13];
    bytes.extend(sample_bytes(dtype, Endian::Little, &values));
    std::fs::write(dir.path().join("tail.raw"), bytes).unwrap();
    let tail = dir.path().join("t.mhd");
    std::fs::write(
        &tail,
        "NDims = 3\nDimSize = 7 5 3\nElementType = MET_SHORT\nHeaderSize = -1\nElementDataFile = tail.raw\n",
    )
    .unwrap();
    let mut src = open_metaimage(&tail, &InputOptions::default()).unwrap();
    assert_eq!(read_all(src.as_mut()).unwrap(), values);
}

#[test]
fn bad_headers_are_refused_with_the_line() {
    let p = Path::new("bad.mha");
    let msg = |text: &str| {
        parse_metaimage_header(text.as_bytes(), p)
            .unwrap_err()
            .message()
    };
    let ok = "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    assert!(parse_metaimage_header(ok.as_bytes(), p).is_ok());
    assert!(msg("NDims = 3\nDimSize 2 2 2\n").contains("line 2: expected \"Key = Value\""));
    assert!(msg(&ok.replace("MET_UCHAR", "MET_LONG_LONG")).contains("line 3: ElementType"));
    assert!(msg(&ok.replace("NDims = 3", "NDims = 2")).contains("NDims is 2"));
    assert!(msg(&ok.replace("DimSize = 2 2 2", "DimSize = 2 2")).contains("line 2: DimSize"));
    assert!(msg(&format!("ElementNumberOfChannels = 3\n{ok}")).contains("one channel"));
    assert!(msg(&ok.replace("ElementDataFile = LOCAL\n", "")).contains("ElementDataFile"));
    assert!(msg(&format!("BinaryData = False\n{ok}")).contains("ASCII"));
}

#[test]
fn bad_values_name_their_key_and_line() {
    let p = Path::new("bad.mha");
    let text = "NDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 x 1\n";
    let e = parse_metaimage_header(text.as_bytes(), p).unwrap_err();
    assert!(
        matches!(&e, crate::Error::BadHeader { field, line: Some(3), .. } if field == "ElementSpacing"),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "bad.mha: line 3: ElementSpacing: not a finite number: \"x\""
    );
    let e = parse_metaimage_header(b"DimSize = 2 2 2\n", p).unwrap_err();
    assert!(matches!(&e, crate::Error::BadHeader { field, line: None, .. } if field == "NDims"));
}
