//! Tests of the `.vti` reader: every sample type in every data format (ASCII, inline base64,
//! appended raw and base64), zlib blocks, both header types, both byte orders, the array
//! choice and the axis matrix.

use super::*;
use crate::input::metaimage::tests::zlib;
use crate::input::tests::{expected_samples, read_all, sample_bytes};

/// The VTK `type` of a sample type.
pub(crate) fn vtk_type(dtype: DType) -> &'static str {
    match dtype {
        DType::U8 => "UInt8",
        DType::I8 => "Int8",
        DType::U16 => "UInt16",
        DType::I16 => "Int16",
        DType::U32 => "UInt32",
        DType::I32 => "Int32",
        DType::F32 => "Float32",
        DType::F64 => "Float64",
    }
}

/// Base64 (RFC 4648, padded).
pub(crate) fn base64(bytes: &[u8]) -> String {
    const T: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let v = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for q in 0..4 {
            s.push(if q <= c.len() {
                T[(v >> (18 - 6 * q) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    s
}

/// How the array is stored.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Ascii,
    Inline,
    AppendedRaw,
    AppendedBase64,
}

/// A header word in `endian`.
fn word(v: u64, word: usize, endian: Endian) -> Vec<u8> {
    let mut b = if word == 4 {
        (v as u32).to_le_bytes().to_vec()
    } else {
        v.to_le_bytes().to_vec()
    };
    if endian == Endian::Big {
        b.reverse();
    }
    b
}

/// The encoded array: header plus data, compressed in blocks of `block` bytes when asked.
fn payload(data: &[u8], w: usize, endian: Endian, block: Option<usize>) -> (Vec<u8>, Vec<u8>) {
    match block {
        None => (word(data.len() as u64, w, endian), data.to_vec()),
        Some(b) => {
            let blocks: Vec<Vec<u8>> = data.chunks(b).map(zlib).collect();
            let last = data.len() % b;
            let mut h = word(blocks.len() as u64, w, endian);
            h.extend(word(b as u64, w, endian));
            h.extend(word(last as u64, w, endian));
            for c in &blocks {
                h.extend(word(c.len() as u64, w, endian));
            }
            (h, blocks.concat())
        }
    }
}

/// Writes a `.vti` with the array `values` (and a decoy array before it).
#[allow(clippy::too_many_arguments)]
fn vti_file(
    dims: [usize; 3],
    dtype: DType,
    values: &[f32],
    mode: Mode,
    endian: Endian,
    w: usize,
    block: Option<usize>,
) -> Vec<u8> {
    let data = sample_bytes(dtype, endian, values);
    let (head, body) = payload(&data, w, endian, block);
    let comp = if block.is_some() {
        " compressor=\"vtkZLibDataCompressor\""
    } else {
        ""
    };
    let order = if endian == Endian::Big {
        "BigEndian"
    } else {
        "LittleEndian"
    };
    let ht = if w == 4 { "UInt32" } else { "UInt64" };
    let ext = format!("0 {} 0 {} 0 {}", dims[0] - 1, dims[1] - 1, dims[2] - 1);
    let format = match mode {
        Mode::Ascii => "ascii",
        Mode::Inline => "binary",
        _ => "appended",
    };
    let inline = match mode {
        Mode::Ascii => values
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(" "),
        Mode::Inline if block.is_some() => format!("{}{}", base64(&head), base64(&body)),
        Mode::Inline => base64(&[head.clone(), body.clone()].concat()),
        _ => String::new(),
    };
    let mut out = format!(
        "<?xml version=\"1.0\"?>\n<!-- written by vti_tests.rs > -->\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"{order}\" header_type=\"{ht}\"{comp}>\n\
         <ImageData WholeExtent=\"{ext}\" Origin=\"1 2 3\" Spacing=\"0.5 2 3\" Direction=\"0 -1 0 1 0 0 0 0 1\">\n\
         <Piece Extent=\"{ext}\">\n<PointData Scalars=\"density\">\n\
         <DataArray type=\"UInt8\" Name=\"decoy\" format=\"ascii\">{}</DataArray>\n\
         <DataArray type=\"{}\" Name=\"density\" format=\"{format}\" offset=\"0\">\n{inline}\n</DataArray>\n\
         </PointData>\n<CellData>\n</CellData>\n</Piece>\n</ImageData>\n",
        "9 ".repeat(values.len()),
        vtk_type(dtype)
    )
    .into_bytes();
    let appended = match mode {
        Mode::AppendedRaw => Some(("raw", [head, body].concat())),
        Mode::AppendedBase64 if block.is_some() => Some((
            "base64",
            format!("{}{}", base64(&head), base64(&body)).into_bytes(),
        )),
        Mode::AppendedBase64 => Some(("base64", base64(&[head, body].concat()).into_bytes())),
        _ => None,
    };
    if let Some((enc, bytes)) = appended {
        out.extend(format!("<AppendedData encoding=\"{enc}\">\n   _").as_bytes());
        out.extend(bytes);
        out.extend(b"\n</AppendedData>\n");
    }
    out.extend(b"</VTKFile>\n");
    out
}

#[test]
fn every_type_format_and_compression_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [7, 5, 3];
    for dtype in DType::ALL {
        let values = expected_samples(dtype, dims);
        for mode in [
            Mode::Ascii,
            Mode::Inline,
            Mode::AppendedRaw,
            Mode::AppendedBase64,
        ] {
            for (endian, w) in [(Endian::Little, 4), (Endian::Big, 8), (Endian::Little, 8)] {
                // No compression, one block, and several blocks with a ragged last one.
                for block in [None, Some(1 << 15), Some(4 * dtype.size() * 7 + 1)] {
                    if mode == Mode::Ascii && (block.is_some() || endian == Endian::Big) {
                        continue;
                    }
                    let path = dir
                        .path()
                        .join(format!("{dtype}{mode:?}{endian:?}{w}{block:?}.vti"));
                    std::fs::write(
                        &path,
                        vti_file(dims, dtype, &values, mode, endian, w, block),
                    )
                    .unwrap();
                    let ctx = path.display().to_string();
                    let mut src = open_vti(&path, &InputOptions::default())
                        .unwrap_or_else(|e| panic!("{ctx}: {e}"));
                    assert_eq!((src.info().dims, src.info().dtype), (dims, dtype), "{ctx}");
                    let got = read_all(src.as_mut()).unwrap_or_else(|e| panic!("{ctx}: {e}"));
                    assert_eq!(got, values, "{ctx}");
                }
            }
        }
    }
}

#[test]
fn direction_spacing_and_the_array_choice() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [7, 5, 3];
    let values = expected_samples(DType::I16, dims);
    let path = dir.path().join("a.vti");
    let file = vti_file(
        dims,
        DType::I16,
        &values,
        Mode::AppendedRaw,
        Endian::Little,
        4,
        None,
    );
    std::fs::write(&path, &file).unwrap();
    let h = read_vti_header(&path).unwrap();
    // Direction rows (0 -1 0), (1 0 0), (0 0 1): axis i points along +y, j along -x.
    assert_eq!(
        h.axes.cols,
        [[0.0, 0.5, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 3.0]]
    );
    assert_eq!(h.axes.origin, [1.0, 2.0, 3.0]);
    // Two arrays: the active scalars by default, the other with --array.
    let src = open_vti(&path, &InputOptions::default()).unwrap();
    assert_eq!(src.info().dtype, DType::I16);
    let opts = InputOptions {
        array: Some("decoy".into()),
        ..InputOptions::default()
    };
    let mut src = open_vti(&path, &opts).unwrap();
    assert_eq!(read_all(src.as_mut()).unwrap(), vec![9.0; values.len()]);
    let opts = InputOptions {
        array: Some("nope".into()),
        ..InputOptions::default()
    };
    let e = open_vti(&path, &opts).err().unwrap();
    assert!(e.message().contains("no point-data array \"nope\""), "{e}");
    let text = String::from_utf8_lossy(&file).replace(" Scalars=\"density\"", "");
    std::fs::write(&path, text.as_bytes()).unwrap();
    let e = open_vti(&path, &InputOptions::default()).err().unwrap();
    assert!(e.message().contains("pick one with --array NAME"), "{e}");
}

#[test]
fn bad_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [7, 5, 3];
    let values = expected_samples(DType::U16, dims);
    let good = vti_file(
        dims,
        DType::U16,
        &values,
        Mode::AppendedRaw,
        Endian::Little,
        4,
        Some(64),
    );
    let text = String::from_utf8_lossy(&good).to_string();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated", good[..good.len() - 80].to_vec(), "truncated"),
        (
            "type",
            text.replace("\"UInt16\"", "\"Int64\"").into_bytes(),
            "Int64",
        ),
        (
            "rgb",
            text.replace(
                "format=\"appended\"",
                "NumberOfComponents=\"3\" format=\"appended\"",
            )
            .into_bytes(),
            "3 components",
        ),
        (
            "poly",
            text.replace("type=\"ImageData\"", "type=\"PolyData\"")
                .into_bytes(),
            "not ImageData",
        ),
        (
            "unclosed",
            b"<VTKFile type=\"ImageData\"".to_vec(),
            "not closed",
        ),
    ];
    for (name, bytes, says) in cases {
        let path = dir.path().join(format!("{name}.vti"));
        std::fs::write(&path, bytes).unwrap();
        let e = match open_vti(&path, &InputOptions::default()) {
            Ok(mut s) => read_all(s.as_mut()).err().unwrap(),
            Err(e) => e,
        };
        assert!(e.message().contains(says), "{name}: {e}");
        assert_eq!(e.path(), path);
    }
}

#[test]
fn broken_xml_says_the_byte() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("open.vti");
    std::fs::write(
        &path,
        b"<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\"",
    )
    .unwrap();
    let e = open_vti(&path, &InputOptions::default()).err().unwrap();
    assert!(
        matches!(
            e,
            crate::Error::Malformed {
                offset: Some(23),
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e
        .message()
        .starts_with("bad VTK image data: an XML tag at byte 23 is not closed"));
    std::fs::write(&path, b"<VTKFile type=ImageData>").unwrap();
    let e = open_vti(&path, &InputOptions::default()).err().unwrap();
    assert!(
        matches!(
            e,
            crate::Error::Malformed {
                offset: Some(1),
                ..
            }
        ),
        "{e:?}"
    );
}
