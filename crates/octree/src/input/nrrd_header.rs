//! The strict NRRD header parser: a pure function from header bytes to an [`NrrdHeader`].
//!
//! Follows the NRRD file format spec (teem.sourceforge.net/nrrd/format.html) and accepts what
//! teem's reader accepts for a 3-D volume: field names, types, endians, encodings and spaces in
//! any of teem's spellings and in any case, raw or gzip encoding, attached or detached data
//! (one file, a `printf` pattern, or a `LIST`). The geometry fields become the axis matrix
//! (see `nrrd_space.rs`). Sample types that przsweep cannot store, unknown fields and
//! malformed values are errors naming the line.

use crate::{Axes, DType, Endian, Error, Result};
use space::{header_axes, GeometryLines};
use std::path::Path;

#[path = "nrrd_space.rs"]
mod space;

/// The largest header accepted, in bytes (a `LIST` of many file names still fits).
pub const MAX_NRRD_HEADER_BYTES: u64 = 64 << 20;

/// Where an NRRD header says its samples are.
#[derive(Debug, Clone, PartialEq)]
pub enum NrrdDataFiles {
    /// In the header's own file, right after the blank line that ends the header.
    Attached,
    /// In one named file (relative to the header's directory unless absolute).
    Single(String),
    /// In files named by a `printf`-style pattern for `min, min + step, ...` up to `max`.
    Pattern {
        /// The text before the `%d` conversion.
        prefix: String,
        /// The text after it.
        suffix: String,
        /// Minimum field width, zero-padded when `zero_pad`.
        width: usize,
        /// Whether the number is padded with zeros (`%03d`) rather than spaces (`%3d`).
        zero_pad: bool,
        /// First number.
        min: i64,
        /// Number of files.
        count: usize,
        /// Increment between numbers (non-zero).
        step: i64,
        /// Axes held by each file (1..=3).
        subdim: usize,
    },
    /// In the listed files, in order.
    List {
        /// File names, one per header line after `data file: LIST`.
        names: Vec<String>,
        /// Axes held by each file (1..=3).
        subdim: usize,
    },
}

impl NrrdDataFiles {
    /// Number of data files (1 for attached or single).
    pub fn count(&self) -> usize {
        match self {
            NrrdDataFiles::Attached | NrrdDataFiles::Single(_) => 1,
            NrrdDataFiles::Pattern { count, .. } => *count,
            NrrdDataFiles::List { names, .. } => names.len(),
        }
    }

    /// The name of data file `index` (`index < count()`); empty for attached data.
    pub fn name(&self, index: usize) -> String {
        match self {
            NrrdDataFiles::Attached => String::new(),
            NrrdDataFiles::Single(name) => name.clone(),
            NrrdDataFiles::List { names, .. } => names[index].clone(),
            NrrdDataFiles::Pattern {
                prefix,
                suffix,
                width,
                zero_pad,
                min,
                step,
                ..
            } => {
                let n = min.saturating_add(step.saturating_mul(index as i64));
                if *zero_pad {
                    format!("{prefix}{n:0width$}{suffix}")
                } else {
                    format!("{prefix}{n:width$}{suffix}")
                }
            }
        }
    }
}

/// What an NRRD header says, restricted to what przsweep reads.
#[derive(Debug, Clone, PartialEq)]
pub struct NrrdHeader {
    /// Samples per axis, x fastest (`sizes`).
    pub dims: [usize; 3],
    /// Sample type (`type`).
    pub dtype: DType,
    /// Byte order (`endian`; little when the type has one byte and no endian is given).
    pub endian: Endian,
    /// Whether the data is gzip-compressed (`encoding: gzip`), else raw.
    pub gzip: bool,
    /// The axis matrix `A` and origin in the RAS world frame, from `space directions` (or
    /// `spacings`), `space` and `space origin`; checked with [`Axes::check`].
    pub axes: Axes,
    /// `line skip`: lines skipped at the start of each data file.
    pub line_skip: usize,
    /// `byte skip`: bytes skipped after line skip (after decompression for gzip).
    pub byte_skip: u64,
    /// Where the samples are.
    pub data_files: NrrdDataFiles,
    /// Bytes of header through the blank line that ends it (where attached data begins).
    pub header_len: usize,
}

/// One `field: value` line, with its 1-based number for messages.
pub(super) struct Line<'a> {
    /// 1-based line number.
    pub number: usize,
    /// The value after the colon, trimmed.
    pub value: &'a str,
}

/// Parses an NRRD header from `bytes` (the start of the file, at least through the blank line
/// that ends the header, or the whole file for a detached header); `path` names it in errors.
pub fn parse_nrrd_header(bytes: &[u8], path: &Path) -> Result<NrrdHeader> {
    let err = |number: usize, msg: String| Error::new(path, format!("line {number}: {msg}"));
    // A named field with a bad value, and a valid header this reader does not handle.
    let bad_field = |field: &str, number: usize, msg: String| {
        Error::header_line(path, field, number, format!("line {number}: {msg}"))
    };
    let unsupported =
        |number: usize, msg: String| Error::unsupported(path, format!("line {number}: {msg}"));
    let mut lines = split_lines(bytes);
    let Some((first, _)) = lines.next() else {
        return Err(Error::new(path, "empty file: not an NRRD header"));
    };
    let magic = std::str::from_utf8(first).unwrap_or("");
    if !matches!(
        magic.trim_end(),
        "NRRD00.01" | "NRRD0001" | "NRRD0002" | "NRRD0003" | "NRRD0004" | "NRRD0005"
    ) {
        return Err(err(
            1,
            "not an NRRD file (expected magic NRRD0001 to NRRD0005)".into(),
        ));
    }
    let mut fields: Vec<(&'static str, Line)> = Vec::new();
    let mut list_names: Option<Vec<String>> = None;
    let mut header_len = bytes.len();
    for (index, (raw, end)) in lines.by_ref().enumerate() {
        let number = index + 2;
        if raw.iter().all(|b| b.is_ascii_whitespace()) {
            header_len = end;
            break;
        }
        let text =
            std::str::from_utf8(raw).map_err(|_| err(number, "not valid UTF-8 text".into()))?;
        if let Some(names) = list_names.as_mut() {
            names.push(text.trim().to_string());
            continue;
        }
        if text.starts_with('#') {
            continue;
        }
        let Some(colon) = text.find(':') else {
            return Err(err(
                number,
                format!("expected \"field: value\", found {text:?}"),
            ));
        };
        if text[colon + 1..].starts_with('=') {
            continue; // a key:=value pair: free-form, ignored
        }
        let (name, value) = (text[..colon].trim(), text[colon + 1..].trim());
        let Some(canonical) = canonical_field(&name.to_ascii_lowercase()) else {
            return Err(err(number, format!("unknown field {name:?}")));
        };
        if fields.iter().any(|(n, _)| *n == canonical) {
            return Err(err(number, format!("field {canonical:?} given twice")));
        }
        if canonical == "data file" && value.split_whitespace().next() == Some("LIST") {
            list_names = Some(Vec::new());
        }
        fields.push((canonical, Line { number, value }));
    }
    let get = |name: &str| fields.iter().find(|(n, _)| *n == name).map(|(_, l)| l);
    let required = |name: &str| {
        get(name)
            .ok_or_else(|| Error::header(path, name, format!("missing required field {name:?}")))
    };

    let dimension = required("dimension")?;
    if dimension.value != "3" {
        return Err(unsupported(
            dimension.number,
            format!(
                "dimension {:?}: only 3-D volumes are supported",
                dimension.value
            ),
        ));
    }
    let sizes = required("sizes")?;
    let dims = parse_three(sizes.value, |s| s.parse::<usize>().ok().filter(|&v| v > 0))
        .ok_or_else(|| {
            bad_field(
                "sizes",
                sizes.number,
                format!("sizes {:?}: expected 3 positive integers", sizes.value),
            )
        })?;
    let type_line = required("type")?;
    let dtype = parse_type(type_line.value, |m| bad_field("type", type_line.number, m))?;
    let encoding = required("encoding")?;
    let gzip = match encoding.value.to_ascii_lowercase().as_str() {
        "raw" => false,
        "gzip" | "gz" => true,
        other => {
            return Err(unsupported(
                encoding.number,
                format!("encoding {other:?} is not supported (supported: raw, gzip)"),
            ))
        }
    };
    let endian = match get("endian") {
        Some(l) => match l.value.to_ascii_lowercase().as_str() {
            "little" => Endian::Little,
            "big" => Endian::Big,
            v => {
                return Err(bad_field(
                    "endian",
                    l.number,
                    format!("endian {v:?}: expected little or big"),
                ))
            }
        },
        None if dtype.size() == 1 => Endian::Little,
        None => {
            return Err(Error::header(
                path,
                "endian",
                format!("missing field \"endian\" (required for type {dtype})"),
            ))
        }
    };
    let axes = header_axes(
        &GeometryLines {
            space: get("space"),
            space_dimension: get("space dimension"),
            directions: get("space directions"),
            origin: get("space origin"),
            spacings: get("spacings"),
        },
        &err,
    )?;
    let skip = |name: &str| -> Result<u64> {
        match get(name) {
            None => Ok(0),
            Some(l) if l.value == "-1" => Err(unsupported(
                l.number,
                format!("{name} -1 (data at the end of the file) is not supported"),
            )),
            Some(l) => l.value.parse::<u64>().map_err(|_| {
                bad_field(
                    name,
                    l.number,
                    format!("{name} {:?}: expected a non-negative integer", l.value),
                )
            }),
        }
    };
    let byte_skip = skip("byte skip")?;
    let line_skip = usize::try_from(skip("line skip")?)
        .map_err(|_| Error::new(path, "line skip is too large"))?;
    let data_files = match get("data file") {
        None => NrrdDataFiles::Attached,
        Some(l) => parse_data_file(l, list_names.unwrap_or_default(), dims, &err)?,
    };
    Ok(NrrdHeader {
        dims,
        dtype,
        endian,
        gzip,
        axes,
        line_skip,
        byte_skip,
        data_files,
        header_len,
    })
}

/// Splits `bytes` into lines without their `\n` (and `\r`), each with the offset just past it.
fn split_lines(bytes: &[u8]) -> impl Iterator<Item = (&[u8], usize)> {
    let mut at = 0;
    std::iter::from_fn(move || {
        if at >= bytes.len() {
            return None;
        }
        let rest = &bytes[at..];
        let (line, used) = match rest.iter().position(|&b| b == b'\n') {
            Some(n) => (&rest[..n], n + 1),
            None => (rest, rest.len()),
        };
        at += used;
        Some((line.strip_suffix(b"\r").unwrap_or(line), at))
    })
}

/// Maps a lower-case field name (with teem's other spellings) to its canonical name, or None
/// if unknown (teem compares field names ignoring case).
fn canonical_field(name: &str) -> Option<&'static str> {
    Some(match name {
        "dimension" => "dimension",
        "type" => "type",
        "sizes" => "sizes",
        "endian" => "endian",
        "encoding" => "encoding",
        "spacings" => "spacings",
        "space directions" | "spacedirections" => "space directions",
        "space" => "space",
        "space dimension" | "spacedimension" => "space dimension",
        "space origin" | "spaceorigin" => "space origin",
        "byte skip" | "byteskip" => "byte skip",
        "line skip" | "lineskip" => "line skip",
        "data file" | "datafile" => "data file",
        // Informational fields: checked for presence only, their values are not used.
        "content" => "content",
        "min" => "min",
        "max" => "max",
        "old min" | "oldmin" => "old min",
        "old max" | "oldmax" => "old max",
        "thicknesses" => "thicknesses",
        "axis mins" | "axismins" => "axis mins",
        "axis maxs" | "axismaxs" => "axis maxs",
        "centers" | "centerings" => "centers",
        "labels" => "labels",
        "units" => "units",
        "kinds" => "kinds",
        "space units" | "spaceunits" => "space units",
        "measurement frame" | "measurementframe" => "measurement frame",
        "sample units" | "sampleunits" => "sample units",
        "block size" | "blocksize" => "block size",
        "number" => "number",
        _ => return None,
    })
}

/// teem's spellings of each NRRD type (`_nrrdTypeStrEqv` in teem's `enumsNrrd.c`) with the
/// name przsweep gives that type (`None` for `block`, which has no fixed size).
const NRRD_TYPES: [(&[&str], Option<&str>); 11] = [
    (&["signed char", "int8", "int8_t"], Some("i8")),
    (&["uchar", "unsigned char", "uint8", "uint8_t"], Some("u8")),
    (
        &[
            "short",
            "short int",
            "signed short",
            "signed short int",
            "int16",
            "int16_t",
        ],
        Some("i16"),
    ),
    (
        &[
            "ushort",
            "unsigned short",
            "unsigned short int",
            "uint16",
            "uint16_t",
        ],
        Some("u16"),
    ),
    (&["int", "signed int", "int32", "int32_t"], Some("i32")),
    (&["uint", "unsigned int", "uint32", "uint32_t"], Some("u32")),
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
        Some("i64"),
    ),
    (
        &[
            "ulonglong",
            "unsigned long long",
            "unsigned long long int",
            "uint64",
            "uint64_t",
        ],
        Some("u64"),
    ),
    (&["float"], Some("f32")),
    (&["double"], Some("f64")),
    (&["block"], None),
];

/// Maps an NRRD `type` (any of teem's spellings, ignoring case and repeated spaces) to a
/// sample type, refusing the types przsweep cannot store; `bad` makes the error of a message.
fn parse_type(value: &str, bad: impl Fn(String) -> Error) -> Result<DType> {
    let want = value
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_ascii_lowercase();
    let Some((_, name)) = NRRD_TYPES
        .iter()
        .find(|(names, _)| names.contains(&want.as_str()))
    else {
        return Err(bad(format!("unknown type {value:?}")));
    };
    let supported: Vec<&str> = DType::ALL.iter().map(|d| d.name()).collect();
    name.and_then(DType::parse).ok_or_else(|| {
        bad(format!(
            "type {value:?} ({}) is not supported (supported: {})",
            name.unwrap_or("block"),
            supported.join(", ")
        ))
    })
}

/// Parses exactly three whitespace-separated values with `parse`.
fn parse_three<T: Copy + Default>(
    value: &str,
    parse: impl Fn(&str) -> Option<T>,
) -> Option<[T; 3]> {
    let mut out = [T::default(); 3];
    let mut words = value.split_whitespace();
    for slot in &mut out {
        *slot = parse(words.next()?)?;
    }
    words.next().is_none().then_some(out)
}

/// Parses `data file: NAME`, `data file: PATTERN MIN MAX STEP [SUBDIM]` or `LIST [SUBDIM]`.
fn parse_data_file(
    line: &Line,
    list_names: Vec<String>,
    dims: [usize; 3],
    err: &impl Fn(usize, String) -> Error,
) -> Result<NrrdDataFiles> {
    let words: Vec<&str> = line.value.split_whitespace().collect();
    let bad = |what: &str| err(line.number, format!("data file {:?}: {what}", line.value));
    let subdim_of = |word: Option<&&str>| -> Result<usize> {
        match word {
            None => Ok(2),
            Some(w) => w
                .parse::<usize>()
                .ok()
                .filter(|d| (1..=3).contains(d))
                .ok_or_else(|| bad("subdim must be 1, 2 or 3")),
        }
    };
    // Each file holds the first `subdim` axes; the files run over the remaining ones.
    let files_needed = |subdim: usize| {
        dims[subdim..]
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
    };
    if words.first() == Some(&"LIST") {
        if words.len() > 2 {
            return Err(bad("expected LIST [SUBDIM]"));
        }
        let subdim = subdim_of(words.get(1))?;
        if list_names.iter().any(|n| n.is_empty()) || Some(list_names.len()) != files_needed(subdim)
        {
            return Err(bad(&format!(
                "{} file names listed, the sizes need {}",
                list_names.len(),
                files_needed(subdim).unwrap_or(usize::MAX)
            )));
        }
        return Ok(NrrdDataFiles::List {
            names: list_names,
            subdim,
        });
    }
    if (4..=5).contains(&words.len()) && words[0].contains('%') {
        let (prefix, width, zero_pad, suffix) =
            split_pattern(words[0]).ok_or_else(|| bad("the pattern needs exactly one %d"))?;
        let number = |w: &str| {
            w.parse::<i64>()
                .map_err(|_| bad(&format!("{w:?} is not an integer")))
        };
        let (min, max, step) = (number(words[1])?, number(words[2])?, number(words[3])?);
        let subdim = subdim_of(words.get(4))?;
        let span = max.checked_sub(min).ok_or_else(|| bad("range overflows"))?;
        if step == 0 || (span != 0 && (span < 0) != (step < 0)) {
            return Err(bad("step must be non-zero and go from min towards max"));
        }
        let count = usize::try_from(span / step)
            .ok()
            .and_then(|c| c.checked_add(1));
        if count.is_none() || count != files_needed(subdim) {
            return Err(bad(&format!(
                "the pattern names {} files, the sizes need {}",
                count.map_or("too many".to_string(), |c| c.to_string()),
                files_needed(subdim).unwrap_or(usize::MAX)
            )));
        }
        let count = count.unwrap_or(0);
        return Ok(NrrdDataFiles::Pattern {
            prefix,
            suffix,
            width,
            zero_pad,
            min,
            count,
            step,
            subdim,
        });
    }
    if line.value.is_empty() {
        return Err(bad("empty file name"));
    }
    Ok(NrrdDataFiles::Single(line.value.to_string()))
}

/// Splits a `printf` pattern with one `%d`/`%i`/`%u` (optionally `%0Nd`/`%Nd`; `%%` is a
/// literal `%`) into prefix, width, zero padding and suffix.
fn split_pattern(pattern: &str) -> Option<(String, usize, bool, String)> {
    let (mut prefix, mut suffix) = (String::new(), String::new());
    let mut found: Option<(usize, bool)> = None;
    let mut chars = pattern.chars().peekable();
    while let Some(c) = chars.next() {
        let out = if found.is_some() {
            &mut suffix
        } else {
            &mut prefix
        };
        if c != '%' {
            out.push(c);
            continue;
        }
        if chars.peek() == Some(&'%') {
            chars.next();
            out.push('%');
            continue;
        }
        if found.is_some() {
            return None;
        }
        let zero_pad = chars.peek() == Some(&'0');
        let mut digits = String::new();
        while let Some(d) = chars.peek().filter(|d| d.is_ascii_digit()) {
            digits.push(*d);
            chars.next();
        }
        let width = if digits.is_empty() {
            0
        } else {
            digits.parse::<usize>().ok().filter(|w| *w <= 32)?
        };
        if !matches!(chars.next(), Some('d' | 'i' | 'u')) {
            return None;
        }
        found = Some((width, zero_pad));
    }
    let (width, zero_pad) = found?;
    Some((prefix, width, zero_pad, suffix))
}

#[cfg(test)]
#[path = "nrrd_header_tests.rs"]
mod tests;
