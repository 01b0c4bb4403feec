//! The NRRD reader: reads only the header into memory (see [`parse_nrrd_header`]), then
//! streams the samples from the attached data or the detached data file(s).

use super::nrrd_header::{parse_nrrd_header, NrrdDataFiles, MAX_NRRD_HEADER_BYTES};
use super::stream::{SegmentLayout, SegmentStream};
use super::{check_header_agrees, InputOptions, SliceSource, VolumeInfo};
use crate::{Error, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// Reads the header bytes of an NRRD file: through the first blank line, or the whole file
/// when it has none (a detached header), never more than [`MAX_NRRD_HEADER_BYTES`].
pub fn read_nrrd_header_bytes(path: &Path) -> Result<Vec<u8>> {
    let file = File::open(path).map_err(|e| Error::io(path, "opening", e))?;
    let mut reader = BufReader::new(file).take(MAX_NRRD_HEADER_BYTES);
    let mut bytes = Vec::new();
    (&mut reader)
        .take(4)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, "reading the header", e))?;
    if bytes != b"NRRD" {
        return Err(Error::new(
            path,
            "line 1: not an NRRD file (expected magic NRRD0001 to NRRD0005)",
        ));
    }
    let mut line_number = 1;
    loop {
        let start = bytes.len();
        let n = reader
            .read_until(b'\n', &mut bytes)
            .map_err(|e| Error::io(path, "reading the header", e))?;
        let blank = line_number > 1 && bytes[start..].iter().all(|b| b.is_ascii_whitespace());
        line_number += 1;
        if n == 0 || blank {
            break;
        }
        if bytes.len() as u64 >= MAX_NRRD_HEADER_BYTES {
            return Err(Error::new(
                path,
                format!("header is longer than {MAX_NRRD_HEADER_BYTES} bytes"),
            ));
        }
    }
    Ok(bytes)
}

/// Opens an NRRD file (`.nrrd` with attached or detached data, `.nhdr` with detached data).
/// `opts.spacing` replaces the header's axis matrix; dims and dtype, if given, must agree.
pub fn open_nrrd(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let bytes = read_nrrd_header_bytes(path)?;
    let header = parse_nrrd_header(&bytes, path)?;
    let info = VolumeInfo {
        path: path.to_path_buf(),
        dims: header.dims,
        dtype: header.dtype,
        // `--spacing` replaces A (the origin stays the header's).
        axes: match opts.spacing {
            Some(s) => crate::Axes::diagonal(s).with_origin(header.axes.origin),
            None => header.axes,
        },
    };
    check_header_agrees(opts, &info)?;
    info.check_dims()?;
    // check_dims proved that the byte count fits.
    let total = (info.slice_bytes() * info.dims[2]) as u64;
    let count = header.data_files.count();
    let attached = header.data_files == NrrdDataFiles::Attached;
    let layout = SegmentLayout {
        start: if attached {
            header.header_len as u64
        } else {
            0
        },
        line_skip: header.line_skip,
        byte_skip: header.byte_skip,
        gzip: header.gzip,
        len: total / count.max(1) as u64,
    };
    let header_path = path.to_path_buf();
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let files = header.data_files;
    let namer = Box::new(move |index: usize| {
        if attached {
            header_path.clone()
        } else {
            dir.join(files.name(index))
        }
    });
    Ok(Box::new(SegmentStream::new(
        info,
        header.endian,
        layout,
        count,
        namer,
    )?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::tests::{expected_samples, gzip, read_all, sample_bytes};
    use crate::{DType, Endian};
    use std::path::PathBuf;

    /// The NRRD `type` and `endian` lines for a sample type and byte order.
    fn type_lines(dtype: DType, endian: Endian) -> String {
        let name = match dtype {
            DType::U8 => "uchar",
            DType::U16 => "unsigned short",
            DType::I16 => "int16",
            DType::F32 => "float",
            DType::I8 => "int8",
            DType::U32 => "uint",
            DType::I32 => "int32_t",
            DType::F64 => "double",
        };
        let e = if endian == Endian::Big {
            "big"
        } else {
            "little"
        };
        format!("type: {name}\nendian: {e}\n")
    }

    fn header(dims: [usize; 3], dtype: DType, endian: Endian, gzip: bool) -> String {
        format!(
            "NRRD0004\n# a comment\ndimension: 3\nsizes: {} {} {}\n{}encoding: {}\nspacings: 0.5 1 2\nkey:=value\n",
            dims[0],
            dims[1],
            dims[2],
            type_lines(dtype, endian),
            if gzip { "gzip" } else { "raw" }
        )
    }

    #[test]
    fn attached_and_detached_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        for dims in [[5, 4, 3], [37, 50, 23]] {
            for dtype in DType::ALL {
                for endian in [Endian::Little, Endian::Big] {
                    for gz in [false, true] {
                        let values = expected_samples(dtype, dims);
                        let mut data = sample_bytes(dtype, endian, &values);
                        if gz {
                            data = gzip(&data);
                        }
                        let tag = format!("{dtype}_{endian:?}_{gz}_{}", dims[0]);
                        let attached = dir.path().join(format!("a_{tag}.nrrd"));
                        let mut bytes =
                            format!("{}\n", header(dims, dtype, endian, gz)).into_bytes();
                        bytes.extend_from_slice(&data);
                        std::fs::write(&attached, bytes).unwrap();
                        let detached = dir.path().join(format!("d_{tag}.nhdr"));
                        let data_name = format!("d_{tag}.data");
                        std::fs::write(dir.path().join(&data_name), &data).unwrap();
                        let text = format!(
                            "{}data file: {data_name}\n",
                            header(dims, dtype, endian, gz)
                        );
                        std::fs::write(&detached, text).unwrap();
                        for path in [attached, detached] {
                            let mut src = open_nrrd(&path, &InputOptions::default()).unwrap();
                            assert_eq!(src.info().dims, dims);
                            assert_eq!(src.info().axes, crate::Axes::diagonal([0.5, 1.0, 2.0]));
                            assert_eq!(
                                read_all(src.as_mut()).unwrap(),
                                values,
                                "{}",
                                path.display()
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn multi_file_pattern_list_and_skips() {
        let dir = tempfile::tempdir().unwrap();
        let dims = [5, 4, 3];
        let dtype = DType::I16;
        let values = expected_samples(dtype, dims);
        let slice = 5 * 4;
        let mut names = Vec::new();
        for z in 0..3 {
            let mut bytes = b"skipped line\n".to_vec();
            bytes.extend_from_slice(&[9u8; 3]);
            bytes.extend(sample_bytes(
                dtype,
                Endian::Big,
                &values[z * slice..(z + 1) * slice],
            ));
            let name = format!("s{:03}.raw", 10 - 2 * z);
            std::fs::write(dir.path().join(&name), bytes).unwrap();
            names.push(name);
        }
        let base = format!(
            "NRRD0005\ndimension: 3\nsizes: 5 4 3\n{}encoding: raw\nspace directions: (0,2,0) (3,0,4) (0,0,-1)\nline skip: 1\nbyte skip: 3\n",
            type_lines(dtype, Endian::Big)
        );
        let pattern = dir.path().join("p.nhdr");
        std::fs::write(&pattern, format!("{base}data file: s%03d.raw 10 6 -2 2\n")).unwrap();
        let list = dir.path().join("l.nhdr");
        std::fs::write(
            &list,
            format!("{base}data file: LIST\n{}\n", names.join("\n")),
        )
        .unwrap();
        for path in [pattern, list] {
            let mut src = open_nrrd(&path, &InputOptions::default()).unwrap();
            // No `space`: the direction vectors are the columns of A unchanged.
            let cols = [[0.0, 2.0, 0.0], [3.0, 0.0, 4.0], [0.0, 0.0, -1.0]];
            assert_eq!(src.info().axes, crate::Axes::from_cols(cols));
            assert_eq!(
                read_all(src.as_mut()).unwrap(),
                values,
                "{}",
                path.display()
            );
        }
    }

    fn headsq() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testdata/headsq/quarter.nhdr")
    }

    #[test]
    fn real_headsq_detached_multi_file() {
        let path = headsq();
        let mut src = open_nrrd(&path, &InputOptions::default()).unwrap();
        assert_eq!(src.info().dims, [64, 64, 93]);
        assert_eq!(src.info().dtype, DType::I16);
        assert_eq!(src.info().axes, crate::Axes::diagonal([3.2, 3.2, 1.5]));
        let streamed = read_all(src.as_mut()).unwrap();
        // The same samples read directly, one file per slice, without the reader.
        let mut direct = Vec::new();
        for k in 1..=93 {
            let bytes = std::fs::read(path.with_file_name(format!("quarter.{k}"))).unwrap();
            direct.extend(
                bytes
                    .chunks_exact(2)
                    .map(|c| i16::from_le_bytes([c[0], c[1]]) as f32),
            );
        }
        let range = |v: &[f32]| {
            v.iter()
                .fold((f32::MAX, f32::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)))
        };
        assert_eq!(range(&streamed), range(&direct));
        assert_eq!(streamed, direct);
        // The data README says bone reaches 3926.
        assert_eq!(range(&streamed).1, 3926.0);
    }

    #[test]
    fn spacing_option_overrides_and_dims_must_agree() {
        let opts = InputOptions {
            spacing: Some([1.0, 2.0, 3.0]),
            ..InputOptions::default()
        };
        let src = open_nrrd(&headsq(), &opts).unwrap();
        assert_eq!(src.info().axes, crate::Axes::diagonal([1.0, 2.0, 3.0]));
        let opts = InputOptions {
            dims: Some([64, 64, 92]),
            ..InputOptions::default()
        };
        assert!(open_nrrd(&headsq(), &opts).is_err());
    }
}
