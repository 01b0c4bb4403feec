//! The VTK image data reader (`.vti`, VTK's XML format): the XML header is scanned tag by
//! tag (the text between tags, which may hold inline data, is skipped without being kept),
//! then one point-data array is streamed: ASCII, inline base64 (`format="binary"`) or
//! appended (`encoding="raw"` or `"base64"`), with or without `vtkZLibDataCompressor`.
//!
//! The axis matrix: VTK's `Direction` lists the 3x3 direction matrix row by row, its columns
//! being the axis directions, so `A = D diag(Spacing)`, in world coordinates unchanged.

use super::read_stream::ReadStream;
use super::vti_decode::{array_payload, AsciiReader, Base64Reader};
use super::{check_header_agrees, InputOptions, SliceSource, VolumeInfo};
use crate::{Axes, DType, Endian, Error, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

/// The longest single XML tag read.
const MAX_TAG_BYTES: usize = 1 << 16;

/// One point-data array as the header describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct VtiArray {
    /// `Name`.
    pub name: String,
    /// `type`, as a sample type.
    pub dtype: DType,
    /// `format`: `ascii`, `binary` (inline base64) or `appended`.
    pub format: String,
    /// Inline data: file offset just after the `<DataArray ...>` tag; appended: `offset`.
    pub at: u64,
}

/// What a `.vti` header says, restricted to what przsweep reads.
#[derive(Debug, Clone, PartialEq)]
pub struct VtiHeader {
    /// Vertices per axis from `WholeExtent`.
    pub dims: [usize; 3],
    /// The axis matrix `Direction diag(Spacing)` with `Origin`.
    pub axes: Axes,
    /// `byte_order`.
    pub endian: Endian,
    /// Bytes of a header word (`header_type` UInt32: 4, UInt64: 8).
    pub word: usize,
    /// `compressor="vtkZLibDataCompressor"`.
    pub compressed: bool,
    /// Every point-data array.
    pub arrays: Vec<VtiArray>,
    /// `PointData Scalars`: the active scalars, if named.
    pub active: Option<String>,
    /// `AppendedData encoding` (`raw` or `base64`) and the file offset after its `_`.
    pub appended: Option<(String, u64)>,
}

/// One XML tag: its name (with a leading `/` for a closing tag) and attributes.
struct Tag {
    name: String,
    attrs: Vec<(String, String)>,
}

impl Tag {
    fn get(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// `PATH: bad VTK image data: MESSAGE`, an [`Error::Invalid`].
fn bad(path: &Path, message: String) -> Error {
    Error::new(path, format!("bad VTK image data: {message}"))
}

/// `PATH: bad VTK image data: MESSAGE` about the XML at byte `offset` ([`Error::Malformed`]).
fn bad_xml(path: &Path, offset: Option<u64>, message: String) -> Error {
    Error::malformed(path, offset, format!("bad VTK image data: {message}"))
}

/// `PATH: bad VTK image data: MESSAGE` about the attribute `field` ([`Error::BadHeader`]).
fn bad_attribute(path: &Path, field: &str, message: String) -> Error {
    Error::header(path, field, format!("bad VTK image data: {message}"))
}

/// Reads the XML tags of a file one at a time, counting bytes so that data positions are known.
struct TagScanner<'p, R> {
    inner: R,
    pos: u64,
    /// The file, for errors.
    path: &'p Path,
}

impl<R: BufRead> TagScanner<'_, R> {
    /// Skips to the next tag and parses it; None at the end of the file. Comments, `<?...?>`
    /// and `<!...>` are skipped.
    fn next(&mut self) -> Result<Option<Tag>> {
        let path = self.path;
        let read_error = |e: std::io::Error| bad(path, e.to_string());
        loop {
            // Skip text up to '<'.
            loop {
                let buf = self.inner.fill_buf().map_err(read_error)?;
                if buf.is_empty() {
                    return Ok(None);
                }
                match buf.iter().position(|&b| b == b'<') {
                    Some(at) => {
                        self.inner.consume(at + 1);
                        self.pos += at as u64 + 1;
                        break;
                    }
                    None => {
                        let n = buf.len();
                        self.inner.consume(n);
                        self.pos += n as u64;
                    }
                }
            }
            let start = self.pos;
            let mut raw = Vec::new();
            let n = (&mut self.inner)
                .take(MAX_TAG_BYTES as u64)
                .read_until(b'>', &mut raw)
                .map_err(read_error)?;
            self.pos += n as u64;
            if raw.last() != Some(&b'>') {
                return Err(bad_xml(
                    path,
                    Some(start),
                    format!(
                        "an XML tag at byte {start} is not closed (or longer than \
                         {MAX_TAG_BYTES} bytes)"
                    ),
                ));
            }
            raw.pop();
            if raw.starts_with(b"!--") {
                while !raw.ends_with(b"--") {
                    raw.push(b'>');
                    let n = (&mut self.inner)
                        .take(MAX_TAG_BYTES as u64)
                        .read_until(b'>', &mut raw)
                        .map_err(read_error)?;
                    self.pos += n as u64;
                    if n == 0 || raw.len() > MAX_TAG_BYTES {
                        return Err(bad_xml(
                            path,
                            Some(start),
                            "an XML comment is not closed".into(),
                        ));
                    }
                    raw.pop();
                }
                continue;
            }
            if raw.starts_with(b"?") || raw.starts_with(b"!") {
                continue;
            }
            let text = String::from_utf8(raw)
                .map_err(|_| bad_xml(path, Some(start), "an XML tag is not UTF-8".into()))?;
            return parse_tag(text.trim_end_matches('/'), path, start).map(Some);
        }
    }
}

/// Parses `name a="1" b='2'` (the text between `<` and `>`, the tag starting at byte `start`
/// of `path`).
fn parse_tag(text: &str, path: &Path, start: u64) -> Result<Tag> {
    let malformed = |m: String| bad_xml(path, Some(start), m);
    let text = text.trim();
    let name_end = text
        .find(|c: char| c.is_ascii_whitespace())
        .unwrap_or(text.len());
    let name = text[..name_end].to_string();
    let mut attrs = Vec::new();
    let mut rest = text[name_end..].trim_start();
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .ok_or_else(|| malformed(format!("bad attribute in <{name}>: {rest:?}")))?;
        let key = rest[..eq].trim().to_string();
        let after = rest[eq + 1..].trim_start();
        let quote = after
            .chars()
            .next()
            .filter(|&c| c == '"' || c == '\'')
            .ok_or_else(|| malformed(format!("attribute {key} of <{name}> is not quoted")))?;
        let end = after[1..]
            .find(quote)
            .ok_or_else(|| malformed(format!("attribute {key} of <{name}> is not closed")))?;
        let value = after[1..1 + end]
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&amp;", "&");
        attrs.push((key, value));
        rest = after[end + 2..].trim_start();
    }
    Ok(Tag { name, attrs })
}

/// Parses `N` whitespace-separated numbers of the attribute `what` of `path`.
fn numbers<const N: usize>(v: &str, what: &str, path: &Path) -> Result<[f64; N]> {
    let parts: Vec<f64> = v
        .split_whitespace()
        .map(|p| p.parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| {
            bad_attribute(
                path,
                what,
                format!("{what} {v:?} is not a list of finite numbers"),
            )
        })?;
    parts
        .try_into()
        .map_err(|_| bad_attribute(path, what, format!("{what} {v:?}: expected {N} numbers")))
}

/// The sample type of a VTK `type` attribute of `path`.
fn parse_type(v: &str, path: &Path) -> Result<DType> {
    Ok(match v {
        "UInt8" => DType::U8,
        "Int8" => DType::I8,
        "UInt16" => DType::U16,
        "Int16" => DType::I16,
        "UInt32" => DType::U32,
        "Int32" => DType::I32,
        "Float32" => DType::F32,
        "Float64" => DType::F64,
        _ => {
            return Err(Error::unsupported(
                path,
                format!(
                    "bad VTK image data: DataArray type {v:?} is not supported (supported: Int8, \
                     UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64)"
                ),
            ))
        }
    })
}

/// Reads a `.vti` header: the tags up to `<AppendedData>` (or the end of the file).
pub fn read_vti_header(path: &Path) -> Result<VtiHeader> {
    let file = File::open(path).map_err(|e| Error::io(path, "opening", e))?;
    let mut scan = TagScanner {
        inner: BufReader::with_capacity(1 << 16, file),
        pos: 0,
        path,
    };
    let bad = |m: String| bad(path, m);
    let mut root = false;
    let mut endian = Endian::Little;
    let mut word = 4;
    let mut compressed = false;
    let mut extent = None;
    let mut axes = Axes::default();
    let mut pieces = 0;
    let mut in_points = false;
    let mut arrays = Vec::new();
    let mut active = None;
    let mut appended = None;
    while let Some(tag) = scan.next()? {
        match tag.name.as_str() {
            "VTKFile" => {
                root = true;
                if tag.get("type") != Some("ImageData") {
                    return Err(bad(format!(
                        "VTKFile type is {:?}, not ImageData",
                        tag.get("type").unwrap_or("")
                    )));
                }
                endian = match tag.get("byte_order") {
                    Some("BigEndian") => Endian::Big,
                    _ => Endian::Little,
                };
                word = match tag.get("header_type") {
                    None | Some("UInt32") => 4,
                    Some("UInt64") => 8,
                    Some(t) => {
                        return Err(bad(format!("header_type {t:?} is not UInt32 or UInt64")))
                    }
                };
                compressed = match tag.get("compressor") {
                    None | Some("") => false,
                    Some("vtkZLibDataCompressor") => true,
                    Some(c) => {
                        return Err(bad(format!(
                            "compressor {c:?} is not supported (only vtkZLibDataCompressor)"
                        )))
                    }
                };
            }
            "ImageData" => {
                let e = tag
                    .get("WholeExtent")
                    .ok_or_else(|| bad_attribute(path, "WholeExtent", "no WholeExtent".into()))?;
                extent = Some(numbers::<6>(e, "WholeExtent", path)?);
                let spacing = match tag.get("Spacing") {
                    Some(s) => numbers::<3>(s, "Spacing", path)?,
                    None => [1.0; 3],
                };
                let origin = match tag.get("Origin") {
                    Some(s) => numbers::<3>(s, "Origin", path)?,
                    None => [0.0; 3],
                };
                let d = match tag.get("Direction") {
                    Some(s) => numbers::<9>(s, "Direction", path)?,
                    None => [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                };
                // Column a of D (row-major in the file) times spacing a.
                let cols =
                    std::array::from_fn(|a| std::array::from_fn(|r| d[3 * r + a] * spacing[a]));
                axes = Axes::from_cols(cols).with_origin(origin);
            }
            "Piece" => {
                pieces += 1;
                if pieces > 1 {
                    return Err(bad("several pieces: only one piece is read".into()));
                }
                if let (Some(e), Some(whole)) = (tag.get("Extent"), extent) {
                    if numbers::<6>(e, "Extent", path)? != whole {
                        return Err(bad("the piece's Extent is not the WholeExtent".into()));
                    }
                }
            }
            "PointData" => {
                in_points = true;
                active = tag.get("Scalars").map(String::from);
            }
            "/PointData" => in_points = false,
            "DataArray" if in_points => {
                let name = tag.get("Name").unwrap_or("").to_string();
                let components = tag.get("NumberOfComponents").unwrap_or("1");
                if components != "1" {
                    return Err(bad(format!(
                        "array {name:?} has {components} components: only scalars are read"
                    )));
                }
                let dtype = parse_type(tag.get("type").unwrap_or(""), path)?;
                let format = tag.get("format").unwrap_or("ascii").to_string();
                let at = match format.as_str() {
                    "appended" => tag
                        .get("offset")
                        .and_then(|o| o.trim().parse::<u64>().ok())
                        .ok_or_else(|| bad(format!("array {name:?} has no valid offset")))?,
                    "binary" | "ascii" => scan.pos,
                    f => return Err(bad(format!("array {name:?}: unknown format {f:?}"))),
                };
                arrays.push(VtiArray {
                    name,
                    dtype,
                    format,
                    at,
                });
            }
            "AppendedData" => {
                let encoding = tag.get("encoding").unwrap_or("raw").to_string();
                if encoding != "raw" && encoding != "base64" {
                    return Err(bad(format!(
                        "AppendedData encoding {encoding:?} is unknown"
                    )));
                }
                // The data begins after the first '_' following the tag.
                let mut skipped = Vec::new();
                let n = (&mut scan.inner)
                    .take(MAX_TAG_BYTES as u64)
                    .read_until(b'_', &mut skipped)
                    .map_err(|e| Error::io(path, "reading the header", e))?;
                if skipped.last() != Some(&b'_')
                    || !skipped[..n - 1].iter().all(u8::is_ascii_whitespace)
                {
                    return Err(bad("AppendedData does not start with '_'".into()));
                }
                appended = Some((encoding, scan.pos + n as u64));
                break;
            }
            _ => {}
        }
    }
    if !root {
        return Err(bad("no <VTKFile> element (not a VTK XML file)".into()));
    }
    let e = extent.ok_or_else(|| bad("no <ImageData> element with WholeExtent".into()))?;
    let mut dims = [0usize; 3];
    for (a, d) in dims.iter_mut().enumerate() {
        let n = e[2 * a + 1] - e[2 * a] + 1.0;
        if e[2 * a].fract() != 0.0 || e[2 * a + 1].fract() != 0.0 || !(1.0..=1e15).contains(&n) {
            return Err(bad(format!("WholeExtent {e:?} is not a valid extent")));
        }
        *d = n as usize;
    }
    Ok(VtiHeader {
        dims,
        axes,
        endian,
        word,
        compressed,
        arrays,
        active,
        appended,
    })
}

/// Picks the array to read: `--array NAME`, else the only one, else the active scalars.
fn pick<'a>(h: &'a VtiHeader, want: Option<&str>, path: &Path) -> Result<&'a VtiArray> {
    let names = || {
        h.arrays
            .iter()
            .map(|a| format!("{:?}", a.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(w) = want {
        return h.arrays.iter().find(|a| a.name == w).ok_or_else(|| {
            Error::new(
                path,
                format!("no point-data array {w:?} (arrays: {})", names()),
            )
        });
    }
    match h.arrays.len() {
        0 => Err(Error::new(
            path,
            "no point-data array (cell data is not read)",
        )),
        1 => Ok(&h.arrays[0]),
        _ => h
            .active
            .as_ref()
            .and_then(|s| h.arrays.iter().find(|a| &a.name == s))
            .ok_or_else(|| {
                Error::new(
                    path,
                    format!(
                        "several point-data arrays ({}): pick one with --array NAME",
                        names()
                    ),
                )
            }),
    }
}

/// Opens a `.vti` file: one point-data array (`opts.array`, see [`pick`]) streamed slice by
/// slice. `opts.spacing` replaces the axis matrix; dims and dtype, if given, must agree.
pub fn open_vti(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let h = read_vti_header(path)?;
    let array = pick(&h, opts.array.as_deref(), path)?;
    let info = VolumeInfo {
        path: path.to_path_buf(),
        dims: h.dims,
        dtype: array.dtype,
        axes: opts.spacing.map_or(h.axes, Axes::diagonal),
    };
    check_header_agrees(opts, &info)?;
    info.check_dims()?;
    let want = (info.slice_bytes() * info.dims[2]) as u64;
    let (start, base64) = match array.format.as_str() {
        "appended" => {
            let (encoding, base) = h.appended.as_ref().ok_or_else(|| {
                Error::new(
                    path,
                    "bad VTK image data: an appended array but no <AppendedData>",
                )
            })?;
            let start = base
                .checked_add(array.at)
                .ok_or_else(|| Error::new(path, "array offset overflows"))?;
            (start, encoding == "base64")
        }
        "binary" => (array.at, true),
        _ => (array.at, false),
    };
    let mut file = File::open(path).map_err(|e| Error::io(path, "opening", e))?;
    file.seek(SeekFrom::Start(start))
        .map_err(|e| Error::io(path, "seeking to the data", e))?;
    let buffered = BufReader::with_capacity(1 << 16, file);
    if array.format == "ascii" {
        let reader = AsciiReader::new(buffered, array.dtype);
        return Ok(Box::new(ReadStream::new(
            info,
            Endian::Little,
            path.to_path_buf(),
            Box::new(reader),
            false,
        )));
    }
    let decoded: Box<dyn Read + Send> = if base64 {
        Box::new(Base64Reader::new(buffered))
    } else {
        Box::new(buffered)
    };
    let payload = array_payload(decoded, h.word, h.endian, h.compressed, want)
        .map_err(|e| Error::io(path, &format!("reading array {:?}", array.name), e))?;
    Ok(Box::new(ReadStream::new(
        info,
        h.endian,
        path.to_path_buf(),
        payload,
        false,
    )))
}

#[cfg(test)]
#[path = "vti_tests.rs"]
mod tests;
