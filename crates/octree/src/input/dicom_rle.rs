//! DICOM RLE Lossless (transfer syntax 1.2.840.10008.1.2.5, PS3.5 Annex G) decoding of one
//! frame of greyscale samples of any whole byte width: used for the 32-bit samples that
//! dicom-pixeldata does not decode (RT dose grids), and tested on 8, 16 and 32 bits.
//!
//! A frame is one fragment (PS3.5 A.4.2): a 64-byte header (the number of segments, then 15
//! segment offsets, little-endian u32), then the segments. Segment `b` holds byte `b` of every
//! sample, most significant first (G.2), each PackBits-coded (G.3.1): a header byte `n` as
//! i8, `0..=127` copies the next `n + 1` bytes, `-127..=-1` repeats the next byte `1 - n`
//! times, and `-128` does nothing.

use crate::{Error, Result};
use std::path::Path;

/// The transfer syntax UID of RLE Lossless.
pub const RLE_LOSSLESS: &str = "1.2.840.10008.1.2.5";

/// Decodes one RLE frame of `pixels` samples of `bytes` bytes each into little-endian samples.
/// Errors are [`Error::Malformed`] about `path`, saying `what: PROBLEM` (`what` names the
/// frame), with the byte of the fragment the problem was found at.
pub fn decode_rle_frame(
    fragment: &[u8],
    pixels: usize,
    bytes: usize,
    path: &Path,
    what: &str,
) -> Result<Vec<u8>> {
    let bad =
        |at: usize, m: String| Error::malformed(path, Some(at as u64), format!("{what}: {m}"));
    if fragment.len() < 64 {
        return Err(bad(
            0,
            format!(
                "the RLE frame is {} bytes, shorter than its 64-byte header",
                fragment.len()
            ),
        ));
    }
    let word = |n: usize| u32::from_le_bytes(fragment[4 * n..4 * n + 4].try_into().expect("4"));
    let segments = word(0) as usize;
    if segments != bytes {
        return Err(bad(
            0,
            format!(
                "the RLE header gives {segments} segments, expected {bytes} (one per byte of a \
                 greyscale sample)"
            ),
        ));
    }
    let offsets: Vec<usize> = (1..=segments).map(|n| word(n) as usize).collect();
    let mut out = vec![0u8; pixels * bytes];
    let mut plane = vec![0u8; pixels];
    for (s, &start) in offsets.iter().enumerate() {
        let end = offsets.get(s + 1).copied().unwrap_or(fragment.len());
        if start < 64 || start > end || end > fragment.len() {
            return Err(bad(
                4 * (s + 1),
                format!(
                    "RLE segment {s} runs from byte {start} to {end} of a {}-byte frame",
                    fragment.len()
                ),
            ));
        }
        unpack_bits(&fragment[start..end], &mut plane, &|i, m| {
            bad(start + i, format!("RLE segment {s}: {m}"))
        })?;
        // Segment 0 is the most significant byte: byte `bytes - 1 - s` of a little-endian sample.
        let at = bytes - 1 - s;
        for (o, &b) in out.chunks_exact_mut(bytes).zip(&plane) {
            o[at] = b;
        }
    }
    Ok(out)
}

/// PackBits-decodes `src` into exactly `dst.len()` bytes (G.3.1). Bytes after the last
/// needed run (the segment's even-length padding) are ignored, as the standard allows.
/// `bad(i, message)` makes the error about byte `i` of `src`.
fn unpack_bits(src: &[u8], dst: &mut [u8], bad: &impl Fn(usize, String) -> Error) -> Result<()> {
    let (mut i, mut o) = (0usize, 0usize);
    while o < dst.len() {
        let Some(&h) = src.get(i) else {
            return Err(bad(i, format!("it ends after {o} of {} bytes", dst.len())));
        };
        let header = i;
        i += 1;
        let n = h as i8;
        if n >= 0 {
            let len = n as usize + 1;
            let run = src.get(i..i + len).ok_or_else(|| {
                bad(
                    header,
                    format!("a literal run of {len} bytes passes its end"),
                )
            })?;
            let room = dst.len() - o;
            if len > room {
                return Err(bad(
                    header,
                    format!("a run of {len} bytes overflows the frame ({room} left)"),
                ));
            }
            dst[o..o + len].copy_from_slice(run);
            i += len;
            o += len;
        } else if n != -128 {
            let len = 1 - n as isize;
            let len = len as usize;
            let &b = src
                .get(i)
                .ok_or_else(|| bad(header, "a repeat run has no byte to repeat".to_string()))?;
            let room = dst.len() - o;
            if len > room {
                return Err(bad(
                    header,
                    format!("a run of {len} bytes overflows the frame ({room} left)"),
                ));
            }
            dst[o..o + len].fill(b);
            i += 1;
            o += len;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error of byte `i` of a PackBits segment in these tests.
    fn at(i: usize, m: String) -> Error {
        Error::malformed("f.dcm", Some(i as u64), m)
    }

    /// A slow, plain PackBits encoder (literal runs only, and repeats of three or more).
    fn pack_bits(src: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < src.len() {
            let mut r = 1;
            while i + r < src.len() && src[i + r] == src[i] && r < 128 {
                r += 1;
            }
            if r >= 3 {
                out.push((1 - r as i32) as i8 as u8);
                out.push(src[i]);
                i += r;
            } else {
                let n = (src.len() - i).min(128);
                out.push((n - 1) as u8);
                out.extend_from_slice(&src[i..i + n]);
                i += n;
            }
        }
        if out.len() % 2 == 1 {
            out.push(0x80); // a no-op pad byte
        }
        out
    }

    /// An RLE frame of little-endian `samples` of `bytes` bytes (the layout of PS3.5 G.2).
    fn encode(samples: &[u8], bytes: usize) -> Vec<u8> {
        let pixels = samples.len() / bytes;
        let mut header = vec![0u8; 64];
        header[..4].copy_from_slice(&(bytes as u32).to_le_bytes());
        let mut body = Vec::new();
        for s in 0..bytes {
            let at = bytes - 1 - s;
            let plane: Vec<u8> = (0..pixels).map(|p| samples[p * bytes + at]).collect();
            let off = 64 + body.len() as u32;
            header[4 + 4 * s..8 + 4 * s].copy_from_slice(&off.to_le_bytes());
            body.extend(pack_bits(&plane));
        }
        header.extend(body);
        header
    }

    #[test]
    fn frames_of_every_width_round_trip_through_a_slow_encoder() {
        for bytes in [1, 2, 4] {
            for pixels in [1, 2, 127, 128, 129, 1000] {
                // Runs and noise: a sample pattern with long repeats in the high bytes.
                let samples: Vec<u8> = (0..pixels * bytes)
                    .map(|i| {
                        if i % bytes == 0 {
                            (i * 7 % 251) as u8
                        } else {
                            (i / 300) as u8
                        }
                    })
                    .collect();
                let frame = encode(&samples, bytes);
                assert_eq!(
                    decode_rle_frame(&frame, pixels, bytes, Path::new("f.dcm"), "frame 0").unwrap(),
                    samples
                );
            }
        }
    }

    #[test]
    fn packbits_cases_from_the_standard() {
        // -128 is a no-op; 0 copies one byte; -2 repeats three times; 2 copies three bytes.
        let mut dst = [0u8; 7];
        unpack_bits(&[0x80, 0x00, 9, 0xfe, 5, 0x02, 1, 2, 3], &mut dst, &at).unwrap();
        assert_eq!(dst, [9, 5, 5, 5, 1, 2, 3]);
        // Padding after the last run is ignored.
        let mut dst = [0u8; 1];
        unpack_bits(&[0x00, 4, 0x00], &mut dst, &at).unwrap();
        assert_eq!(dst, [4]);
    }

    #[test]
    fn broken_frames_are_refused_not_misread() {
        let samples: Vec<u8> = (0..400u32).flat_map(|v| (v * 1000).to_le_bytes()).collect();
        let frame = encode(&samples, 4);
        let err = |f: &[u8], pixels: usize| {
            decode_rle_frame(f, pixels, 4, Path::new("f.dcm"), "frame 0")
                .unwrap_err()
                .to_string()
        };
        assert!(err(&frame[..63], 400).contains("shorter than its 64-byte header"));
        assert!(err(&frame[..frame.len() - 3], 400).contains("RLE segment 3"));
        assert!(err(&frame, 401).contains("ends after"));
        let mut f = frame.clone();
        f[0] = 3;
        assert!(err(&f, 400).contains("3 segments, expected 4"));
        let mut f = frame.clone();
        let past = f.len() as u32 + 10;
        f[8..12].copy_from_slice(&past.to_le_bytes());
        assert!(err(&f, 400).contains("RLE segment 0 runs from byte"));
        let mut f = frame.clone();
        f[4..8].copy_from_slice(&10u32.to_le_bytes());
        assert!(err(&f, 400).contains("RLE segment 0 runs from byte 10"));
        let e = decode_rle_frame(&f, 400, 4, Path::new("f.dcm"), "frame 2").unwrap_err();
        assert!(
            matches!(
                e,
                Error::Malformed {
                    offset: Some(4),
                    ..
                }
            ),
            "the offset of segment 0's start: {e:?}"
        );
        assert!(
            e.to_string().starts_with("f.dcm: frame 2: RLE segment 0"),
            "{e}"
        );
        // A run longer than the frame.
        let mut dst = [0u8; 2];
        assert!(unpack_bits(&[0xfd, 1], &mut dst, &at)
            .unwrap_err()
            .to_string()
            .contains("overflows"));
        assert!(unpack_bits(&[0x02, 1, 2, 3], &mut dst, &at)
            .unwrap_err()
            .to_string()
            .contains("overflows"));
        assert!(unpack_bits(&[0x05, 1], &mut dst, &at)
            .unwrap_err()
            .to_string()
            .contains("passes its end"));
        assert!(unpack_bits(&[0xfe], &mut dst, &at)
            .unwrap_err()
            .to_string()
            .contains("no byte to repeat"));
    }
}
