//! The one streaming engine behind every reader: a volume's samples stored as a run of
//! equally sized data files ("segments"), each raw or gzip-compressed, read slice by slice.

use super::{check_samples, SliceSource, VolumeInfo};
use crate::{Endian, Error, Result};
use flate2::bufread::GzDecoder;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Where the samples sit inside each data file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SegmentLayout {
    /// File offset where the encoded data begins (the end of an attached header, else 0).
    pub start: u64,
    /// Lines skipped in the file before decoding (NRRD `line skip`).
    pub line_skip: usize,
    /// Bytes skipped after decoding (NRRD `byte skip`, NIfTI `vox_offset`).
    pub byte_skip: u64,
    /// Whether the data is gzip-compressed (every member is read, as `gzip -d` does; bytes
    /// after the last member are refused).
    pub gzip: bool,
    /// Sample bytes each file holds.
    pub len: u64,
}

/// Gives the path of data file number `index`.
pub(crate) type SegmentNamer = Box<dyn Fn(usize) -> PathBuf + Send>;

/// The data file being read and the sample bytes left in it.
struct OpenSegment {
    path: PathBuf,
    reader: SegmentReader,
    remaining: u64,
}

/// The largest ratio of decompressed to compressed bytes DEFLATE can reach (a 258-byte match
/// coded in two bits, RFC 1951), so gzip data of `n` bytes decodes to at most `1032 n`.
const DEFLATE_MAX_RATIO: u64 = 1032;

/// The decoded bytes of one data file.
enum SegmentReader {
    /// Uncompressed bytes.
    Plain(BufReader<File>),
    /// gzip members one after another.
    Gzip(Box<GzMembers>),
}

/// gzip members read one after another, the next one started only where the file goes on.
struct GzMembers {
    /// The member being decoded (`None` only while switching members).
    member: Option<GzDecoder<BufReader<File>>>,
}

impl GzMembers {
    fn new(reader: BufReader<File>) -> GzMembers {
        GzMembers {
            member: Some(GzDecoder::new(reader)),
        }
    }

    /// The file after the current member's trailer: `None` at the end of the file.
    fn next_member(&mut self) -> io::Result<bool> {
        let Some(done) = self.member.take() else {
            return Ok(false);
        };
        let mut inner = done.into_inner();
        let more = !inner.fill_buf()?.is_empty();
        self.member = Some(GzDecoder::new(inner));
        Ok(more)
    }
}

impl Read for GzMembers {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            let Some(member) = self.member.as_mut() else {
                return Ok(0);
            };
            let n = member.read(buf)?;
            if n > 0 || buf.is_empty() {
                return Ok(n);
            }
            if !self.next_member()? {
                self.member = None;
                return Ok(0);
            }
        }
    }
}

impl Read for SegmentReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            SegmentReader::Plain(r) => r.read(buf),
            SegmentReader::Gzip(r) => r.read(buf),
        }
    }
}

/// A [`SliceSource`] over `count` data files laid out as `layout` says.
pub(crate) struct SegmentStream {
    info: VolumeInfo,
    endian: Endian,
    layout: SegmentLayout,
    count: usize,
    name_of: SegmentNamer,
    current: Option<OpenSegment>,
    next_segment: usize,
    next_z: usize,
}

impl SegmentStream {
    /// Makes a stream after checking that every data file exists and, for raw data without a
    /// line skip, is long enough. `info.check_dims()` must have passed.
    /// A stream over the one data file `path` (raw and NIfTI inputs).
    pub fn one_file(
        info: VolumeInfo,
        endian: Endian,
        layout: SegmentLayout,
        path: &Path,
    ) -> Result<Box<dyn SliceSource>> {
        let file = path.to_path_buf();
        let stream = SegmentStream::new(info, endian, layout, 1, Box::new(move |_| file.clone()))?;
        Ok(Box::new(stream))
    }

    pub fn new(
        info: VolumeInfo,
        endian: Endian,
        layout: SegmentLayout,
        count: usize,
        name_of: SegmentNamer,
    ) -> Result<SegmentStream> {
        let total = info.slice_bytes() as u64 * info.dims[2] as u64;
        if count == 0 || layout.len.checked_mul(count as u64) != Some(total) {
            return Err(Error::new(
                &info.path,
                format!(
                    "{count} data files of {} bytes cannot hold {total} bytes",
                    layout.len
                ),
            ));
        }
        for index in 0..count {
            check_segment_file(&name_of(index), &layout)?;
        }
        Ok(SegmentStream {
            info,
            endian,
            layout,
            count,
            name_of,
            current: None,
            next_segment: 0,
            next_z: 0,
        })
    }

    /// Opens data file number `next_segment` and skips to its first sample.
    fn open_next(&mut self) -> Result<OpenSegment> {
        let path = (self.name_of)(self.next_segment);
        self.next_segment += 1;
        let reader = open_segment(&path, &self.layout)?;
        Ok(OpenSegment {
            path,
            reader,
            remaining: self.layout.len,
        })
    }
}

/// Checks that a data file is a regular file whose size fits the samples: raw data must
/// hold exactly the samples (at least, with a line skip), and gzip data cannot decode to
/// more than [`DEFLATE_MAX_RATIO`] times its size, so a small file claiming a huge volume is
/// refused before anything is allocated.
fn check_segment_file(path: &Path, layout: &SegmentLayout) -> Result<()> {
    let meta = super::check_regular_file(path, "data file")?;
    let need = layout.byte_skip.saturating_add(layout.len);
    let have = meta.len().saturating_sub(layout.start);
    if layout.gzip {
        let most = have.saturating_mul(DEFLATE_MAX_RATIO);
        if need > most {
            return Err(Error::new(
                path,
                format!(
                    "{have} bytes of gzip data decode to at most {most} bytes, but the header's \
                     samples need {need}"
                ),
            ));
        }
        return Ok(());
    }
    if have < need {
        return Err(Error::new(
            path,
            format!("file is truncated: it holds {have} data bytes but the samples need {need}"),
        ));
    }
    if layout.line_skip == 0 && have > need {
        return Err(Error::new(
            path,
            format!(
                "file holds {have} data bytes but the header's samples need {need} ({} bytes \
                 too many)",
                have - need
            ),
        ));
    }
    Ok(())
}

/// Opens one data file positioned at its first sample: seek to `start`, skip `line_skip`
/// lines, start decoding, skip `byte_skip` decoded bytes.
fn open_segment(path: &Path, layout: &SegmentLayout) -> Result<SegmentReader> {
    let truncated = |what: &str| Error::new(path, format!("file is truncated ({what})"));
    let file = File::open(path).map_err(|e| Error::io(path, "opening data file", e))?;
    let mut reader = BufReader::with_capacity(1 << 16, file);
    if layout.start > 0 {
        reader
            .seek(SeekFrom::Start(layout.start))
            .map_err(|e| Error::io(path, "seeking to the data", e))?;
    }
    for _ in 0..layout.line_skip {
        let skipped = skip_line(&mut reader).map_err(|e| Error::io(path, "skipping lines", e))?;
        if !skipped {
            return Err(truncated("it ends inside the skipped lines"));
        }
    }
    if !layout.gzip {
        if layout.byte_skip > 0 {
            let skip = i64::try_from(layout.byte_skip).map_err(|_| {
                Error::new(path, format!("byte skip {} is too large", layout.byte_skip))
            })?;
            reader
                .seek_relative(skip)
                .map_err(|e| Error::io(path, "skipping bytes", e))?;
        }
        return Ok(SegmentReader::Plain(reader));
    }
    let mut decoded = SegmentReader::Gzip(Box::new(GzMembers::new(reader)));
    if layout.byte_skip > 0 {
        let copied = io::copy(&mut (&mut decoded).take(layout.byte_skip), &mut io::sink())
            .map_err(|e| Error::io(path, "skipping bytes", e))?;
        if copied < layout.byte_skip {
            return Err(truncated("it ends inside the skipped bytes"));
        }
    }
    Ok(decoded)
}

/// Skips one line (through its `\n`); false when the file ends first.
fn skip_line(reader: &mut impl BufRead) -> io::Result<bool> {
    loop {
        let buf = reader.fill_buf()?;
        if buf.is_empty() {
            return Ok(false);
        }
        if let Some(at) = buf.iter().position(|&b| b == b'\n') {
            reader.consume(at + 1);
            return Ok(true);
        }
        let n = buf.len();
        reader.consume(n);
    }
}

/// Checks that a data file ends where its samples do: the gzip member holding the last
/// sample is read to its end (so a bad CRC shows up), and nothing may follow, neither more
/// decoded samples (an extra member) nor bytes that are not gzip (trailing zeros).
fn finish_segment(segment: &mut OpenSegment, want: u64) -> Result<()> {
    let path = &segment.path;
    let longer = |what: &str| {
        Error::new(
            path,
            format!("the data is longer than the header's {want} sample bytes ({what})"),
        )
    };
    let mut one = [0u8; 1];
    match &mut segment.reader {
        SegmentReader::Plain(r) => {
            if r.read(&mut one)
                .map_err(|e| Error::io(path, "reading data", e))?
                > 0
            {
                return Err(longer("bytes follow the samples"));
            }
        }
        SegmentReader::Gzip(g) => {
            let Some(member) = g.member.as_mut() else {
                return Ok(());
            };
            let n = member
                .read(&mut one)
                .map_err(|e| Error::io(path, "reading gzip data", e))?;
            if n > 0 {
                return Err(longer("the gzip data decodes to more"));
            }
            if g.next_member()
                .map_err(|e| Error::io(path, "reading gzip data", e))?
            {
                return Err(longer(
                    "bytes follow the gzip member that holds the last sample",
                ));
            }
        }
    }
    Ok(())
}

impl SliceSource for SegmentStream {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn files(&self) -> Vec<PathBuf> {
        let mut files = vec![self.info.path.clone()];
        for index in 0..self.count {
            let f = (self.name_of)(index);
            if !files.contains(&f) {
                files.push(f);
            }
        }
        files
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<()> {
        let z = self.next_z;
        self.info.check_slice_request(z, buf.len())?;
        let mut filled = 0;
        while filled < buf.len() {
            let segment = match self.current.as_mut() {
                Some(s) if s.remaining > 0 => s,
                _ => {
                    if let Some(mut done) = self.current.take() {
                        finish_segment(&mut done, self.layout.len)?;
                    }
                    if self.next_segment >= self.count {
                        return Err(Error::new(&self.info.path, "ran out of data files"));
                    }
                    let next = self.open_next()?;
                    self.current.insert(next)
                }
            };
            let n =
                (buf.len() - filled).min(usize::try_from(segment.remaining).unwrap_or(usize::MAX));
            segment
                .reader
                .read_exact(&mut buf[filled..filled + n])
                .map_err(|e| Error::io(&segment.path, &format!("reading slice {z}"), e))?;
            segment.remaining -= n as u64;
            filled += n;
        }
        self.next_z += 1;
        if self.next_z == self.info.dims[2] {
            if let Some(mut done) = self.current.take() {
                finish_segment(&mut done, self.layout.len)?;
            }
        }
        self.endian.to_little_in_place(self.info.dtype, buf);
        check_samples(&self.info.path, self.info.dtype, self.info.dims, z, buf)?;
        Ok(())
    }
}
