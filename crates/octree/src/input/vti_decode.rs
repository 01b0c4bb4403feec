//! The byte-level decoders of VTK XML data arrays, each a streaming [`Read`]: base64 text,
//! the block header and zlib blocks of `vtkZLibDataCompressor`, and ASCII numbers.

use crate::{DType, Endian};
use flate2::read::ZlibDecoder;
use std::io::{self, BufRead, Read};

/// Decodes base64 text (RFC 4648), skipping whitespace; `=` padding ends a quad and the
/// decoding goes on after it (VTK encodes a compressed array's header and its blocks as two
/// separately padded runs). Stops at `<` (the end of an element) or at the end of the input.
pub(crate) struct Base64Reader<R> {
    inner: R,
    /// Decoded bytes not handed out yet.
    out: [u8; 3],
    out_len: usize,
    out_at: usize,
    done: bool,
}

impl<R: BufRead> Base64Reader<R> {
    /// Decodes the text `inner` yields.
    pub fn new(inner: R) -> Self {
        Base64Reader {
            inner,
            out: [0; 3],
            out_len: 0,
            out_at: 0,
            done: false,
        }
    }

    /// Decodes the next quad into `out`; false at the end of the text.
    fn next_quad(&mut self) -> io::Result<bool> {
        let mut quad = [0u8; 4];
        let mut n = 0;
        let mut pad = 0;
        while n < 4 {
            let buf = self.inner.fill_buf()?;
            if buf.is_empty() {
                break;
            }
            let c = buf[0];
            if c == b'<' {
                self.done = true;
                break;
            }
            self.inner.consume(1);
            let v = match c {
                b'A'..=b'Z' => c - b'A',
                b'a'..=b'z' => c - b'a' + 26,
                b'0'..=b'9' => c - b'0' + 52,
                b'+' => 62,
                b'/' => 63,
                b'=' if n >= 2 => {
                    pad += 1;
                    0
                }
                c if c.is_ascii_whitespace() => continue,
                c => {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!("bad base64 character {:?}", c as char),
                    ))
                }
            };
            if pad > 0 && c != b'=' {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    "base64 data after padding inside a quad",
                ));
            }
            quad[n] = v;
            n += 1;
        }
        if n == 0 {
            self.done = true;
            return Ok(false);
        }
        if n < 4 {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "base64 text ends inside a quad",
            ));
        }
        let bits = (quad[0] as u32) << 18
            | (quad[1] as u32) << 12
            | (quad[2] as u32) << 6
            | quad[3] as u32;
        self.out = [(bits >> 16) as u8, (bits >> 8) as u8, bits as u8];
        self.out_len = 3 - pad;
        self.out_at = 0;
        Ok(true)
    }
}

impl<R: BufRead> Read for Base64Reader<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut n = 0;
        while n < buf.len() {
            if self.out_at == self.out_len {
                if self.done || !self.next_quad()? {
                    break;
                }
                continue;
            }
            buf[n] = self.out[self.out_at];
            self.out_at += 1;
            n += 1;
        }
        Ok(n)
    }
}

/// Reads one header integer (UInt32 or UInt64 per `header_type`).
fn read_word(r: &mut dyn Read, word: usize, endian: Endian) -> io::Result<u64> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b[..word])?;
    if endian == Endian::Big {
        b[..word].reverse();
    }
    Ok(if word == 4 {
        u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64
    } else {
        u64::from_le_bytes(b)
    })
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

/// Reads the array's header from `inner` and returns a reader of exactly `want` array bytes:
/// uncompressed, one word (the byte count) then the bytes; compressed, the words
/// `nblocks, block_size, last_block_size` and `nblocks` compressed sizes, then the zlib
/// blocks back to back, each inflated as it is reached (one block in memory at a time).
pub(crate) fn array_payload(
    mut inner: Box<dyn Read + Send>,
    word: usize,
    endian: Endian,
    compressed: bool,
    want: u64,
) -> io::Result<Box<dyn Read + Send>> {
    if !compressed {
        let n = read_word(inner.as_mut(), word, endian)?;
        if n != want {
            return Err(invalid(format!(
                "the array header says {n} bytes, the extent needs {want}"
            )));
        }
        return Ok(Box::new(inner.take(want)));
    }
    let nblocks = read_word(inner.as_mut(), word, endian)?;
    let block = read_word(inner.as_mut(), word, endian)?;
    let last = read_word(inner.as_mut(), word, endian)?;
    let last = if last == 0 { block } else { last };
    let total = nblocks
        .checked_sub(1)
        .and_then(|n| n.checked_mul(block))
        .and_then(|t| t.checked_add(last));
    if total != Some(want) || block == 0 || last > block {
        return Err(invalid(format!(
            "the compression header ({nblocks} blocks of {block}, last {last}) does not give \
             the {want} bytes the extent needs"
        )));
    }
    if nblocks > want {
        return Err(invalid(format!(
            "{nblocks} compressed blocks for {want} bytes"
        )));
    }
    let mut sizes = Vec::with_capacity(nblocks as usize);
    for _ in 0..nblocks {
        sizes.push(read_word(inner.as_mut(), word, endian)?);
    }
    Ok(Box::new(Blocks {
        inner,
        sizes,
        block,
        last,
        next: 0,
        current: None,
    }))
}

/// The block being inflated and the bytes it has left to give.
type OpenBlock = (ZlibDecoder<io::Take<Box<dyn Read + Send>>>, u64);

/// The zlib blocks of a compressed array, inflated one at a time.
struct Blocks {
    inner: Box<dyn Read + Send>,
    sizes: Vec<u64>,
    block: u64,
    last: u64,
    next: usize,
    current: Option<OpenBlock>,
}

impl Read for Blocks {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            if let Some((dec, left)) = self.current.as_mut() {
                if *left > 0 {
                    let cap = buf.len().min(usize::try_from(*left).unwrap_or(usize::MAX));
                    let n = dec.read(&mut buf[..cap])?;
                    if n == 0 {
                        return Err(invalid(format!(
                            "compressed block {} inflates to fewer bytes than its header says",
                            self.next - 1
                        )));
                    }
                    *left -= n as u64;
                    return Ok(n);
                }
                // The block is done: check its zlib trailer, skip what is left of its
                // compressed bytes and hand the reader back for the next block.
                let (mut dec, _) = self.current.take().expect("a block");
                let extra = io::copy(&mut dec, &mut io::sink())?;
                if extra > 0 {
                    return Err(invalid(format!(
                        "compressed block {} inflates to more bytes than its header says",
                        self.next - 1
                    )));
                }
                let mut rest = dec.into_inner();
                io::copy(&mut rest, &mut io::sink())?;
                self.inner = rest.into_inner();
            }
            if self.next == self.sizes.len() {
                return Ok(0);
            }
            let size = self.sizes[self.next];
            let out = if self.next + 1 == self.sizes.len() {
                self.last
            } else {
                self.block
            };
            self.next += 1;
            let inner = std::mem::replace(&mut self.inner, Box::new(io::empty()));
            self.current = Some((ZlibDecoder::new(inner.take(size)), out));
        }
    }
}

/// Parses whitespace-separated ASCII numbers and yields them as little-endian samples of
/// `dtype` (an integer type refuses fractions and values out of its range).
pub(crate) struct AsciiReader<R> {
    inner: R,
    dtype: DType,
    out: [u8; 8],
    out_len: usize,
    out_at: usize,
}

impl<R: BufRead> AsciiReader<R> {
    /// Parses the text `inner` yields, up to a `<`.
    pub fn new(inner: R, dtype: DType) -> Self {
        AsciiReader {
            inner,
            dtype,
            out: [0; 8],
            out_len: 0,
            out_at: 0,
        }
    }

    /// The next number token, or None at `<` or the end.
    fn token(&mut self) -> io::Result<Option<String>> {
        let mut t = String::new();
        loop {
            let buf = self.inner.fill_buf()?;
            if buf.is_empty() || buf[0] == b'<' {
                break;
            }
            let c = buf[0];
            self.inner.consume(1);
            if c.is_ascii_whitespace() {
                if t.is_empty() {
                    continue;
                }
                break;
            }
            if t.len() > 64 {
                return Err(invalid("an ASCII number longer than 64 characters".into()));
            }
            t.push(c as char);
        }
        Ok((!t.is_empty()).then_some(t))
    }
}

impl<R: BufRead> Read for AsciiReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut n = 0;
        while n < buf.len() {
            if self.out_at == self.out_len {
                let Some(t) = self.token()? else { break };
                let v: f64 = t
                    .parse()
                    .map_err(|_| invalid(format!("not a number: {t:?}")))?;
                let (lo, hi) = self.dtype.range();
                let whole = self.dtype.is_float() || v.fract() == 0.0;
                // Floats out of range are left to the finiteness check after decoding.
                if !whole || (!self.dtype.is_float() && !(lo..=hi).contains(&v)) {
                    return Err(invalid(format!("{t} is not a {} value", self.dtype)));
                }
                self.dtype.encode_le(v, &mut self.out);
                self.out_len = self.dtype.size();
                self.out_at = 0;
                continue;
            }
            buf[n] = self.out[self.out_at];
            self.out_at += 1;
            n += 1;
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b64(bytes: &[u8]) -> String {
        const T: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut s = String::new();
        for c in bytes.chunks(3) {
            let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
            let v = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
            for q in 0..4 {
                if q <= c.len() {
                    s.push(T[(v >> (18 - 6 * q) & 63) as usize] as char);
                } else {
                    s.push('=');
                }
            }
        }
        s
    }

    #[test]
    fn base64_runs_with_padding_in_the_middle() {
        let a: Vec<u8> = (0..16u8).collect();
        let b: Vec<u8> = (100..=200u8).collect();
        let text = format!("  {}\n {}  </DataArray>", b64(&a), b64(&b));
        let mut out = Vec::new();
        Base64Reader::new(text.as_bytes())
            .read_to_end(&mut out)
            .unwrap();
        assert_eq!(out, [a, b].concat());
        let mut out = Vec::new();
        assert!(Base64Reader::new(&b"QUJD*"[..])
            .read_to_end(&mut out)
            .is_err());
        assert!(Base64Reader::new(&b"QUJ"[..])
            .read_to_end(&mut out)
            .is_err());
    }

    #[test]
    fn ascii_numbers_are_checked_against_the_type() {
        let mut out = Vec::new();
        AsciiReader::new(&b" -3 4\n127 </D"[..], DType::I8)
            .read_to_end(&mut out)
            .unwrap();
        assert_eq!(out, vec![253, 4, 127]);
        assert!(AsciiReader::new(&b"128"[..], DType::I8)
            .read_to_end(&mut out)
            .is_err());
        assert!(AsciiReader::new(&b"1.5"[..], DType::U16)
            .read_to_end(&mut out)
            .is_err());
    }
}
