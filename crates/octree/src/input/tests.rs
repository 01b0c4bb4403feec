//! Shared test helpers for the readers, and the table of bad inputs that [`open`] and the
//! readers must refuse with a one-line error naming the right file.

use super::*;
use std::io::Write;

/// Known samples for `dims`: a pseudo-random spread over the dtype's range (negative values
/// for i16, values above 255 for u16, fractions for f32), each exactly representable.
pub(crate) fn expected_samples(dtype: DType, dims: [usize; 3]) -> Vec<f32> {
    let n = dims[0] * dims[1] * dims[2];
    (0..n as u64)
        .map(|i| {
            let h = i.wrapping_mul(2_654_435_761) ^ (i >> 3);
            match dtype {
                DType::U8 => (h % 256) as f32,
                DType::U16 => (h % 65_536) as f32,
                DType::I16 => (h % 65_536) as f32 - 32_768.0,
                DType::F32 => (h % 100_000) as f32 * 0.25 - 12_345.5,
                DType::I8 => (h % 256) as f32 - 128.0,
                // Multiples of 256 reach beyond 2^24 and stay exact in f32.
                DType::U32 => ((h % 16_777_216) * 256) as f32,
                DType::I32 => ((h % 16_777_216) * 256) as f32 - 2_147_483_648.0,
                DType::F64 => (h % 100_000) as f32 * 0.125 - 6_000.25,
            }
        })
        .collect()
}

/// Encodes samples as `dtype` in byte order `endian`.
pub(crate) fn sample_bytes(dtype: DType, endian: Endian, values: &[f32]) -> Vec<u8> {
    let n = dtype.size();
    let mut out = vec![0u8; values.len() * n];
    for (c, &v) in out.chunks_exact_mut(n).zip(values) {
        dtype.encode_le(v as f64, c);
        if endian == Endian::Big {
            c.reverse();
        }
    }
    out
}

/// Gzip-compresses `bytes`.
pub(crate) fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(bytes).unwrap();
    enc.finish().unwrap()
}

/// Reads every slice of `src` and decodes the samples.
pub(crate) fn read_all(src: &mut dyn SliceSource) -> Result<Vec<f32>> {
    let info = src.info().clone();
    let mut buf = vec![0u8; info.slice_bytes()];
    let mut out = Vec::new();
    for _ in 0..info.dims[2] {
        src.read_slice(&mut buf)?;
        info.dtype.decode_le_into(&buf, &mut out);
    }
    Ok(out)
}

/// The NIfTI datatype code of `dtype` (nifti1.h `DT_*`).
pub(crate) fn nifti_datatype(dtype: DType) -> i16 {
    match dtype {
        DType::U8 => 2,
        DType::U16 => 512,
        DType::I16 => 4,
        DType::F32 => 16,
        DType::I8 => 256,
        DType::U32 => 768,
        DType::I32 => 8,
        DType::F64 => 64,
    }
}

/// The round trip of a NIfTI writer: the known samples of every dtype at two sizes, in both
/// byte orders, written by `write(dims, dtype, endian, samples)` as `.nii` and gzipped as
/// `.nii.gz`; `check(file, path)` sees each file first, then `open` must read it back with
/// its dims, dtype, the axes diag(0.5, 2, 3) (the writers' pixdim) and every sample.
pub(crate) fn nifti_round_trips<E: std::fmt::Debug>(
    write: impl Fn([usize; 3], DType, Endian, &[u8]) -> Vec<u8>,
    open: impl Fn(&Path, &InputOptions) -> std::result::Result<Box<dyn SliceSource>, E>,
    check: impl Fn(&[u8], &Path),
) {
    let dir = tempfile::tempdir().unwrap();
    for dims in [[5, 4, 3], [37, 50, 23]] {
        for dtype in DType::ALL {
            for endian in [Endian::Little, Endian::Big] {
                let values = expected_samples(dtype, dims);
                let file = write(dims, dtype, endian, &sample_bytes(dtype, endian, &values));
                let tag = format!("{dtype}_{endian:?}_{}", dims[0]);
                let plain = dir.path().join(format!("{tag}.nii"));
                let packed = dir.path().join(format!("{tag}.nii.gz"));
                std::fs::write(&plain, &file).unwrap();
                std::fs::write(&packed, gzip(&file)).unwrap();
                for path in [plain, packed] {
                    check(&file, &path);
                    let mut src = open(&path, &InputOptions::default()).unwrap();
                    assert_eq!(src.info().dims, dims);
                    assert_eq!(src.info().dtype, dtype);
                    assert_eq!(src.info().axes, crate::Axes::diagonal([0.5, 2.0, 3.0]));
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

/// A NIfTI-1 file written by hand: the 348-byte header (field offsets from nifti1.h), four
/// zero extension bytes, then `samples` at vox_offset 352; pixdim is (1, -0.5, 2, 3).
pub(crate) fn nifti_file(
    dims: [usize; 3],
    dtype: DType,
    endian: Endian,
    samples: &[u8],
) -> Vec<u8> {
    let big = endian == Endian::Big;
    let mut h = vec![0u8; 352];
    let mut put = |at: usize, b: &[u8]| h[at..at + b.len()].copy_from_slice(b);
    let i16b = |v: i16| {
        if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    let f32b = |v: f32| {
        if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    put(
        0,
        &if big {
            348i32.to_be_bytes()
        } else {
            348i32.to_le_bytes()
        },
    );
    for (n, d) in [3, dims[0], dims[1], dims[2], 1, 1, 1, 1]
        .into_iter()
        .enumerate()
    {
        put(40 + 2 * n, &i16b(d as i16));
    }
    put(70, &i16b(nifti_datatype(dtype)));
    put(72, &i16b(8 * dtype.size() as i16));
    for (n, p) in [1.0, -0.5, 2.0, 3.0, 1.0, 1.0, 1.0, 1.0]
        .into_iter()
        .enumerate()
    {
        put(76 + 4 * n, &f32b(p));
    }
    put(108, &f32b(352.0));
    put(112, &f32b(0.0)); // scl_slope 0: no scaling
    put(344, b"n+1\0");
    h.extend_from_slice(samples);
    h
}

/// Opens `path` and reads every slice.
fn open_and_read(path: &Path, opts: &InputOptions) -> Result<Vec<f32>> {
    read_all(open(path, opts)?.as_mut())
}

/// One bad input: its name, the path to open, the options, the file the error must name and
/// a phrase the message must contain.
struct BadCase {
    name: &'static str,
    open: PathBuf,
    opts: InputOptions,
    blamed: PathBuf,
    says: String,
}

fn raw_opts(dims: [usize; 3], dtype: DType) -> InputOptions {
    InputOptions {
        dims: Some(dims),
        dtype: Some(dtype),
        ..InputOptions::default()
    }
}

/// The index of sample (i, j, k) in a 5x4x3 volume (x fastest: i + nx * (j + ny * k)).
fn index_5x4x3(i: usize, j: usize, k: usize) -> usize {
    i + 5 * (j + 4 * k)
}

const NRRD_U8_2X2X2: &str = "NRRD0004\ndimension: 3\nsizes: 2 2 2\ntype: uchar\nencoding: raw\n";

#[test]
fn bad_inputs_give_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let at = |name: &str| dir.path().join(name);
    let write = |name: &str, bytes: &[u8]| std::fs::write(at(name), bytes).unwrap();
    let none = InputOptions::default();
    let mut cases = Vec::new();
    let mut case = |name, open: PathBuf, opts: InputOptions, blamed: PathBuf, says: &str| {
        cases.push(BadCase {
            name,
            open,
            opts,
            blamed,
            says: says.to_string(),
        })
    };

    write("short.raw", &[0u8; 100]);
    case(
        "truncated raw",
        at("short.raw"),
        raw_opts([5, 4, 3], DType::U16),
        at("short.raw"),
        "file is 100 bytes but dims 5x4x3 of u16 need 120 bytes",
    );
    write("long.raw", &[0u8; 130]);
    case(
        "dims do not match file size",
        at("long.raw"),
        raw_opts([5, 4, 3], DType::U16),
        at("long.raw"),
        "130 bytes",
    );
    case(
        "product overflow",
        at("long.raw"),
        raw_opts([usize::MAX / 2, 4, 4], DType::U8),
        at("long.raw"),
        "overflows",
    );
    case(
        "zero dims",
        at("long.raw"),
        raw_opts([0, 4, 4], DType::U8),
        at("long.raw"),
        "at least 2 samples",
    );
    case(
        "raw without dims",
        at("long.raw"),
        none.clone(),
        at("long.raw"),
        "--dims and --dtype are required for a raw file",
    );
    case(
        "missing raw file",
        at("absent.raw"),
        raw_opts([2, 2, 2], DType::U8),
        at("absent.raw"),
        "no such file",
    );

    write("nocolon.nhdr", b"NRRD0004\ndimension: 3\nsizes 2 2 2\n");
    case(
        "NRRD line without colon",
        at("nocolon.nhdr"),
        none.clone(),
        at("nocolon.nhdr"),
        "line 3: expected \"field: value\"",
    );
    write(
        "unknown.nhdr",
        format!("{NRRD_U8_2X2X2}foo: bar\ndata file: x.raw\n").as_bytes(),
    );
    case(
        "unknown NRRD field",
        at("unknown.nhdr"),
        none.clone(),
        at("unknown.nhdr"),
        "line 6: unknown field \"foo\"",
    );
    write(
        "bzip.nrrd",
        b"NRRD0004\ndimension: 3\nsizes: 2 2 2\ntype: uchar\nencoding: bzip2\n\n12345678",
    );
    case(
        "unknown encoding",
        at("bzip.nrrd"),
        none.clone(),
        at("bzip.nrrd"),
        "line 5: encoding \"bzip2\" is not supported",
    );
    write(
        "missing.nhdr",
        format!("{NRRD_U8_2X2X2}data file: gone.raw\n").as_bytes(),
    );
    case(
        "detached data file missing",
        at("missing.nhdr"),
        none.clone(),
        at("gone.raw"),
        "no such file",
    );
    write("shortdata.raw", &[1u8; 7]);
    write(
        "shortdata.nhdr",
        format!("{NRRD_U8_2X2X2}data file: shortdata.raw\n").as_bytes(),
    );
    case(
        "detached data file truncated",
        at("shortdata.nhdr"),
        none.clone(),
        at("shortdata.raw"),
        "truncated",
    );

    let dims = [37, 50, 23];
    let values = expected_samples(DType::U16, dims);
    let mut packed = gzip(&sample_bytes(DType::U16, Endian::Little, &values));
    let middle = packed.len() / 2;
    for b in &mut packed[middle..middle + 16] {
        *b ^= 0xA5;
    }
    write("corrupt.gz", &packed);
    let text = "NRRD0004\ndimension: 3\nsizes: 37 50 23\ntype: ushort\nendian: little\nencoding: gzip\ndata file: corrupt.gz\n";
    write("corrupt.nhdr", text.as_bytes());
    case(
        "corrupted gzip stream",
        at("corrupt.nhdr"),
        none.clone(),
        at("corrupt.gz"),
        "",
    );

    let mut nii = nifti_file([2, 2, 2], DType::U8, Endian::Little, &[7; 8]);
    nii[0..4].copy_from_slice(&349i32.to_le_bytes());
    write("sizeof.nii", &nii);
    case(
        "NIfTI bad sizeof_hdr",
        at("sizeof.nii"),
        none.clone(),
        at("sizeof.nii"),
        "sizeof_hdr is 349",
    );
    let nii = nifti_file([5, 4, 3], DType::I16, Endian::Big, &[0; 100]);
    write("cut.nii", &nii);
    case(
        "NIfTI truncated data",
        at("cut.nii"),
        none.clone(),
        at("cut.nii"),
        "truncated",
    );
    let full = nifti_file(
        dims,
        DType::U16,
        Endian::Little,
        &sample_bytes(DType::U16, Endian::Little, &values),
    );
    let packed = gzip(&full);
    write("cut.nii.gz", &packed[..packed.len() / 2]);
    case(
        "NIfTI .nii.gz truncated",
        at("cut.nii.gz"),
        none.clone(),
        at("cut.nii.gz"),
        "truncated",
    );

    let mut floats = vec![1.5f32; 5 * 4 * 3];
    floats[index_5x4x3(2, 3, 1)] = f32::NAN;
    write(
        "nan.raw",
        &sample_bytes(DType::F32, Endian::Little, &floats),
    );
    case(
        "f32 NaN",
        at("nan.raw"),
        raw_opts([5, 4, 3], DType::F32),
        at("nan.raw"),
        "sample (2, 3, 1) is NaN",
    );
    let mut floats = vec![-2.0f32; 5 * 4 * 3];
    floats[index_5x4x3(4, 0, 2)] = f32::NEG_INFINITY;
    let mut bytes =
        b"NRRD0004\ndimension: 3\nsizes: 5 4 3\ntype: float\nendian: big\nencoding: raw\n\n"
            .to_vec();
    bytes.extend(sample_bytes(DType::F32, Endian::Big, &floats));
    write("inf.nrrd", &bytes);
    case(
        "f32 infinity",
        at("inf.nrrd"),
        none.clone(),
        at("inf.nrrd"),
        "sample (4, 0, 2) is -inf",
    );

    let mut doubles = vec![0.25f32; 5 * 4 * 3];
    doubles[index_5x4x3(1, 2, 2)] = 0.0;
    let mut bytes = sample_bytes(DType::F64, Endian::Little, &doubles);
    let at_bad = 8 * index_5x4x3(1, 2, 2);
    bytes[at_bad..at_bad + 8].copy_from_slice(&1e300f64.to_le_bytes());
    write("huge.raw", &bytes);
    case(
        "f64 beyond the f32 range",
        at("huge.raw"),
        raw_opts([5, 4, 3], DType::F64),
        at("huge.raw"),
        "sample (1, 2, 2) is 1e300: f64 data must be finite",
    );
    bytes[at_bad..at_bad + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    write("nan64.raw", &bytes);
    case(
        "f64 NaN",
        at("nan64.raw"),
        raw_opts([5, 4, 3], DType::F64),
        at("nan64.raw"),
        "sample (1, 2, 2) is NaN",
    );

    for c in cases {
        let err = match open_and_read(&c.open, &c.opts) {
            Ok(_) => panic!("{}: expected an error", c.name),
            Err(e) => e,
        };
        let line = err.to_string();
        assert!(!line.contains('\n'), "{}: {line}", c.name);
        assert_eq!(err.path(), c.blamed, "{}: {line}", c.name);
        assert!(err.message().contains(&c.says), "{}: {line}", c.name);
    }
}

#[test]
fn open_dispatches_by_extension() {
    assert_eq!(InputFormat::of(Path::new("a/b.NRRD")), InputFormat::Nrrd);
    assert_eq!(InputFormat::of(Path::new("b.nhdr")), InputFormat::Nrrd);
    assert_eq!(InputFormat::of(Path::new("b.nii")), InputFormat::Nifti);
    assert_eq!(InputFormat::of(Path::new("b.nii.gz")), InputFormat::Nifti);
    assert_eq!(InputFormat::of(Path::new("b.raw")), InputFormat::Raw);
    assert_eq!(InputFormat::of(Path::new("b.gz")), InputFormat::Raw);
    let dir = tempfile::tempdir().unwrap();
    let values = expected_samples(DType::I16, [5, 4, 3]);
    let path = dir.path().join("v.nii");
    std::fs::write(
        &path,
        nifti_file(
            [5, 4, 3],
            DType::I16,
            Endian::Little,
            &sample_bytes(DType::I16, Endian::Little, &values),
        ),
    )
    .unwrap();
    let opts = InputOptions {
        spacing: Some([4.0, 5.0, 6.0]),
        ..InputOptions::default()
    };
    let mut src = open(&path, &opts).unwrap();
    assert_eq!(src.info().axes, crate::Axes::diagonal([4.0, 5.0, 6.0]));
    assert_eq!(read_all(src.as_mut()).unwrap(), values);
}
