//! The MetaImage reader (`.mha` with the samples after the header, `.mhd` naming its data
//! file, a `LIST` of slice files or a `printf` pattern): the text header is parsed here, the
//! samples are streamed, raw or zlib-compressed (`CompressedData = True`).
//!
//! The axis matrix: ITK writes `TransformMatrix` as nine numbers, the direction of grid axis
//! `a` being numbers `3a..3a+3` (ITK's `MetaImageIO` reads `direction(a)[r] = m[3a + r]`), in
//! ITK's physical frame, which is LPS; `A = D diag(ElementSpacing)` with `D` the directions as
//! columns, then x and y negated for RAS. `Offset` (or `Position`, `Origin`) is the origin.

use super::read_stream::ReadStream;
use super::stream::{SegmentLayout, SegmentStream};
use super::{check_header_agrees, InputOptions, SliceSource, VolumeInfo};
use crate::{Axes, DType, Endian, Error, Result};
use flate2::read::ZlibDecoder;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The longest header read (the header is text; the samples follow it).
pub const MAX_METAIMAGE_HEADER_BYTES: u64 = 1 << 20;

/// Where the samples of a MetaImage are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MetaDataFiles {
    /// `ElementDataFile = LOCAL`: right after the header.
    Local,
    /// One or more files (relative to the header's folder), each holding an equal share.
    Files(Vec<String>),
}

/// What a MetaImage header says, restricted to what przsweep reads.
#[derive(Debug, Clone, PartialEq)]
pub struct MetaImageHeader {
    /// `DimSize`.
    pub dims: [usize; 3],
    /// `ElementType`.
    pub dtype: DType,
    /// `BinaryDataByteOrderMSB` / `ElementByteOrderMSB`.
    pub endian: Endian,
    /// `ElementSpacing` (else `ElementSize`, else 1).
    pub spacing: [f64; 3],
    /// `TransformMatrix` (or `Rotation`, `Orientation`) as the file lists it.
    pub transform: Option<[f64; 9]>,
    /// `Offset` (or `Position`, `Origin`), LPS.
    pub offset: [f64; 3],
    /// `AnatomicalOrientation`, e.g. `RAI` (informational only).
    pub anatomical_orientation: Option<String>,
    /// `CompressedData = True`: the data is one zlib stream.
    pub compressed: bool,
    /// `HeaderSize`: bytes skipped at the start of the data (-1: the data ends the file).
    pub header_size: i64,
    /// `ElementDataFile`.
    pub data_files: MetaDataFiles,
    /// Bytes of the header (the data of a `LOCAL` file starts here).
    pub header_len: u64,
}

impl MetaImageHeader {
    /// The axis matrix in RAS (module doc).
    pub fn axes(&self) -> Axes {
        let d = self
            .transform
            .unwrap_or([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let cols: [[f64; 3]; 3] =
            std::array::from_fn(|a| std::array::from_fn(|r| d[3 * a + r] * self.spacing[a]));
        Axes::from_cols(cols)
            .with_origin(self.offset)
            .negate_rows([true, true, false])
    }
}

/// The sample type of a MetaImage `ElementType`; `e` makes the error of a message (as the
/// helpers below do).
fn parse_element_type(v: &str, e: &impl Fn(String) -> Error) -> Result<DType> {
    Ok(match v {
        "MET_UCHAR" => DType::U8,
        "MET_CHAR" => DType::I8,
        "MET_USHORT" => DType::U16,
        "MET_SHORT" => DType::I16,
        "MET_UINT" | "MET_ULONG" => DType::U32,
        "MET_INT" | "MET_LONG" => DType::I32,
        "MET_FLOAT" => DType::F32,
        "MET_DOUBLE" => DType::F64,
        _ => {
            return Err(e(format!(
                "ElementType {v:?} is not supported (supported: MET_UCHAR, MET_CHAR, MET_USHORT, \
                 MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE)"
            )))
        }
    })
}

/// Parses `n` numbers.
fn numbers<const N: usize>(v: &str, e: &impl Fn(String) -> Error) -> Result<[f64; N]> {
    let parts: Vec<&str> = v.split_whitespace().collect();
    if parts.len() != N {
        return Err(e(format!("expected {N} numbers, got {:?}", v)));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| e(format!("not a finite number: {p:?}")))?;
    }
    Ok(out)
}

/// `True`/`False` (any case, also `1`/`0`).
fn boolean(v: &str, e: &impl Fn(String) -> Error) -> Result<bool> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(e(format!("expected True or False, got {v:?}"))),
    }
}

/// Expands `ElementDataFile = FORMAT MIN MAX STEP` (a `printf` pattern with one integer).
fn pattern_files(fmt: &str, range: &[&str], e: &impl Fn(String) -> Error) -> Result<Vec<String>> {
    let nums: Vec<i64> = range
        .iter()
        .map(|s| {
            s.parse::<i64>()
                .map_err(|_| e(format!("not an integer: {s:?}")))
        })
        .collect::<Result<_>>()?;
    let (min, max, step) = match nums[..] {
        [min, max] => (min, max, 1),
        [min, max, step] => (min, max, step),
        _ => return Err(e("a file pattern needs MIN MAX [STEP]".into())),
    };
    if step == 0 || (max - min).signum() * step.signum() < 0 {
        return Err(e(format!("file pattern range {min} {max} {step} is empty")));
    }
    let at = fmt
        .find('%')
        .ok_or_else(|| e(format!("file pattern {fmt:?} has no %d")))?;
    let rest = &fmt[at + 1..];
    let end = rest
        .find('d')
        .ok_or_else(|| e(format!("file pattern {fmt:?}: only %d, %0Nd are supported")))?;
    let spec = &rest[..end];
    let bad_width = |_| e(format!("file pattern {fmt:?}: bad width"));
    let width: usize = if spec.is_empty() {
        0
    } else if spec.starts_with('0') && spec.len() > 1 {
        spec[1..].parse().map_err(bad_width)?
    } else {
        spec.parse().map_err(bad_width)?
    };
    let zero = spec.starts_with('0');
    let mut out = Vec::new();
    let mut n = min;
    while (step > 0 && n <= max) || (step < 0 && n >= max) {
        let num = if zero {
            format!("{n:0width$}")
        } else {
            format!("{n:width$}")
        };
        out.push(format!("{}{num}{}", &fmt[..at], &rest[end + 1..]));
        if out.len() > 1 << 20 {
            return Err(e("file pattern names more than 2^20 files".into()));
        }
        n += step;
    }
    Ok(out)
}

/// Parses a MetaImage header from the start of a file (`bytes`, at most
/// [`MAX_METAIMAGE_HEADER_BYTES`]); `path` names it in errors.
pub fn parse_metaimage_header(bytes: &[u8], path: &Path) -> Result<MetaImageHeader> {
    let err = |line: usize, m: String| Error::new(path, format!("line {line}: {m}"));
    let mut ndims = None;
    let mut dims = None;
    let mut dtype = None;
    let mut msb = false;
    let mut spacing = None;
    let mut size = None;
    let mut transform = None;
    let mut offset = [0.0; 3];
    let mut orientation = None;
    let mut compressed = false;
    let mut header_size = 0i64;
    let mut channels = 1;
    let mut data = None;
    let mut at = 0usize;
    let mut line_no = 0;
    while at < bytes.len() {
        let end = bytes[at..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |p| at + p + 1);
        let raw = &bytes[at..end];
        at = end;
        line_no += 1;
        let text = std::str::from_utf8(raw)
            .map_err(|_| err(line_no, "not text (expected \"Key = Value\")".into()))?;
        let line = text.trim();
        if line.is_empty() {
            continue;
        }
        let (key, value) = line
            .split_once('=')
            .ok_or_else(|| err(line_no, format!("expected \"Key = Value\", got {line:?}")))?;
        let (key, value) = (key.trim(), value.trim());
        let e = |m: String| {
            Error::header_line(path, key, line_no, format!("line {line_no}: {key}: {m}"))
        };
        match key.to_ascii_lowercase().as_str() {
            "objecttype" if !value.eq_ignore_ascii_case("image") => {
                return Err(e(format!("{value:?} is not an Image")));
            }
            "ndims" => {
                ndims = Some(
                    value
                        .parse::<usize>()
                        .map_err(|_| e("not a number".into()))?,
                )
            }
            "dimsize" => {
                let d: [f64; 3] =
                    numbers(value, &|m| e(format!("{m} (only 3-D images are read)")))?;
                if d.iter().any(|&x| x < 1.0 || x.fract() != 0.0 || x > 1e15) {
                    return Err(e(format!("{value:?} are not positive sizes")));
                }
                dims = Some(d.map(|x| x as usize));
            }
            "elementtype" => dtype = Some(parse_element_type(value, &e)?),
            "binarydatabyteordermsb" | "elementbyteordermsb" => msb = boolean(value, &e)?,
            "elementspacing" => spacing = Some(numbers::<3>(value, &e)?),
            "elementsize" => size = Some(numbers::<3>(value, &e)?),
            "transformmatrix" | "rotation" | "orientation" => {
                transform = Some(numbers::<9>(value, &e)?)
            }
            "offset" | "position" | "origin" => offset = numbers::<3>(value, &e)?,
            "anatomicalorientation" => orientation = Some(value.to_string()),
            "compresseddata" => compressed = boolean(value, &e)?,
            "binarydata" if !boolean(value, &e)? => {
                return Err(e("ASCII data (BinaryData = False) is not supported".into()));
            }
            "headersize" => {
                header_size = value
                    .parse::<i64>()
                    .ok()
                    .filter(|&h| h >= -1)
                    .ok_or_else(|| e(format!("{value:?} is not -1 or a byte count")))?
            }
            "elementnumberofchannels" => {
                channels = value
                    .parse::<usize>()
                    .map_err(|_| e("not a number".into()))?
            }
            "elementdatafile" => {
                let parts: Vec<&str> = value.split_whitespace().collect();
                data = Some(match parts.as_slice() {
                    [] => return Err(e("no file named".into())),
                    ["LOCAL"] | ["local"] => MetaDataFiles::Local,
                    ["LIST", ..] => {
                        let rest = std::str::from_utf8(&bytes[at..])
                            .map_err(|_| e("the file list is not text".into()))?;
                        let names: Vec<String> = rest
                            .lines()
                            .map(str::trim)
                            .filter(|l| !l.is_empty())
                            .map(String::from)
                            .collect();
                        if names.is_empty() {
                            return Err(e("LIST names no files".into()));
                        }
                        at = bytes.len();
                        MetaDataFiles::Files(names)
                    }
                    [fmt, range @ ..] if fmt.contains('%') && !range.is_empty() => {
                        MetaDataFiles::Files(pattern_files(fmt, range, &e)?)
                    }
                    _ => MetaDataFiles::Files(vec![value.to_string()]),
                });
                break;
            }
            _ => {}
        }
    }
    let need = |what: &str| Error::header(path, what, format!("missing field {what:?}"));
    match ndims {
        Some(3) => {}
        Some(n) => {
            return Err(Error::header(
                path,
                "NDims",
                format!("NDims is {n}: only 3-D images are read"),
            ))
        }
        None => return Err(need("NDims")),
    }
    if channels != 1 {
        return Err(Error::header(
            path,
            "ElementNumberOfChannels",
            format!("ElementNumberOfChannels is {channels}: only one channel (scalars) is read"),
        ));
    }
    let data_files = data.ok_or_else(|| need("ElementDataFile"))?;
    let spacing = spacing.or(size).unwrap_or([1.0; 3]);
    if spacing.contains(&0.0) {
        return Err(Error::header(
            path,
            "ElementSpacing",
            format!("ElementSpacing {spacing:?} has a zero"),
        ));
    }
    if compressed && matches!(&data_files, MetaDataFiles::Files(f) if f.len() > 1) {
        return Err(Error::unsupported(
            path,
            "compressed data in several files is not supported",
        ));
    }
    if compressed && header_size == -1 {
        return Err(Error::unsupported(
            path,
            "HeaderSize = -1 with compressed data is not supported",
        ));
    }
    Ok(MetaImageHeader {
        dims: dims.ok_or_else(|| need("DimSize"))?,
        dtype: dtype.ok_or_else(|| need("ElementType"))?,
        endian: if msb { Endian::Big } else { Endian::Little },
        spacing,
        transform,
        offset,
        anatomical_orientation: orientation,
        compressed,
        header_size,
        data_files,
        header_len: at as u64,
    })
}

/// Reads the header bytes: lines up to and including `ElementDataFile` (and a `LIST`'s
/// names), never more than [`MAX_METAIMAGE_HEADER_BYTES`].
pub fn read_metaimage_header(path: &Path) -> Result<MetaImageHeader> {
    let file = File::open(path).map_err(|e| Error::io(path, "opening", e))?;
    let mut reader = BufReader::new(file).take(MAX_METAIMAGE_HEADER_BYTES);
    let mut bytes = Vec::new();
    loop {
        let start = bytes.len();
        let n = reader
            .read_until(b'\n', &mut bytes)
            .map_err(|e| Error::io(path, "reading the header", e))?;
        if n == 0 {
            break;
        }
        let line = String::from_utf8_lossy(&bytes[start..]);
        let key = line.split('=').next().unwrap_or("").trim();
        if key.eq_ignore_ascii_case("ElementDataFile") && !line.contains("LIST") {
            break;
        }
    }
    parse_metaimage_header(&bytes, path)
}

/// Opens a `.mha` or `.mhd` file. `opts.spacing` replaces the axis matrix; dims and dtype,
/// if given, must agree with the header.
pub fn open_metaimage(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let h = read_metaimage_header(path)?;
    let axes = match opts.spacing {
        Some(s) => Axes::diagonal(s),
        None => h.axes(),
    };
    let info = VolumeInfo {
        path: path.to_path_buf(),
        dims: h.dims,
        dtype: h.dtype,
        axes,
    };
    check_header_agrees(opts, &info)?;
    info.check_dims()?;
    let total = (info.slice_bytes() * info.dims[2]) as u64;
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let files: Vec<PathBuf> = match &h.data_files {
        MetaDataFiles::Local => vec![path.to_path_buf()],
        MetaDataFiles::Files(names) => names.iter().map(|n| dir.join(n)).collect(),
    };
    let local = h.data_files == MetaDataFiles::Local;
    let base = if local { h.header_len } else { 0 };
    if h.compressed {
        let data = files[0].clone();
        let mut file = File::open(&data).map_err(|e| Error::io(&data, "opening data file", e))?;
        let skip = base + h.header_size.max(0) as u64;
        file.seek(SeekFrom::Start(skip))
            .map_err(|e| Error::io(&data, "seeking to the data", e))?;
        let reader = ZlibDecoder::new(BufReader::with_capacity(1 << 16, file));
        return Ok(Box::new(ReadStream::new(
            info,
            h.endian,
            data,
            Box::new(reader),
            true,
        )));
    }
    let count = files.len();
    let len = total / count as u64;
    let start = if h.header_size == -1 {
        // The data ends the file: it starts `len` bytes before the end.
        let size = std::fs::metadata(&files[0])
            .map_err(|e| Error::io(&files[0], "opening data file", e))?
            .len();
        size.checked_sub(len).ok_or_else(|| {
            Error::new(
                &files[0],
                format!("file is truncated: it is {size} bytes but the samples need {len}"),
            )
        })?
    } else {
        base + h.header_size as u64
    };
    let layout = SegmentLayout {
        start,
        line_skip: 0,
        byte_skip: 0,
        gzip: false,
        len,
    };
    let namer = Box::new(move |i: usize| files[i].clone());
    Ok(Box::new(SegmentStream::new(
        info, h.endian, layout, count, namer,
    )?))
}

#[cfg(test)]
#[path = "metaimage_tests.rs"]
pub(crate) mod tests;
