//! A [`Message::Result`]'s pixels written and read in place in its frame: a worker's run
//! piece (run.rs) goes from the run's f64 pixels straight into the frame, and rank 0
//! composites it from the received bytes, with no vector of pixels on either side.
//!
//! A run's piece is 2 MB on ML 256^3 at 512x512 (2 ranks). Converting it to an f32 vector
//! and copying that into the frame took the worker 1.2-1.5 ms near the job's end (fresh
//! memory and copies), and decoding it into another vector took rank 0 about 1.2 ms more.

use crate::framing::{seal, unframe, HEADER_BYTES};
use crate::pixel_bytes::{whole_pixels, PIXEL_BYTES};
use crate::protocol::{Counters, DecodeError, ItemResult, Message};
use serde::Deserialize;

/// The encoded [`Message::Result`] of `item_ids` over `rect` (x0, y0, width, height) with
/// default counters and an empty pixel string: its frame, and the counters' bytes that end
/// its payload (after the pixel string's length, one 0 byte).
fn empty_result(item_ids: Vec<u32>, rect: (u32, u32, u32, u32)) -> (Vec<u8>, Vec<u8>) {
    let (x0, y0, width, height) = rect;
    let counters = Counters::default();
    let message = Message::Result {
        item_ids,
        result: ItemResult {
            x0,
            y0,
            width,
            height,
            rgba: Vec::new(),
            counters,
        },
    };
    let tail = match postcard::to_allocvec(&counters) {
        Ok(tail) => tail,
        Err(e) => unreachable!("postcard cannot encode counters: {e}"),
    };
    (message.encode(), tail)
}

/// The frame of a [`Message::Result`] of `item_ids` over `rect` (x0, y0, width, height) with
/// default counters, whose width x height pixels `write_pixels` writes straight into it,
/// [`PIXEL_BYTES`] each: the bytes of that message's [`Message::encode`].
pub(crate) fn result_frame(
    item_ids: Vec<u32>,
    rect: (u32, u32, u32, u32),
    write_pixels: impl FnOnce(&mut [u8]),
) -> Vec<u8> {
    let (mut frame, tail) = empty_result(item_ids, rect);
    // The payload ends in the empty pixel string (its length, 0) and the counters.
    frame.truncate(frame.len() - tail.len() - 1);
    let bytes = rect.2 as usize * rect.3 as usize * PIXEL_BYTES;
    frame.reserve(10 + bytes + tail.len());
    // postcard's byte string: its length as postcard writes a usize, then the bytes.
    let mut frame = match postcard::to_extend(&bytes, frame) {
        Ok(frame) => frame,
        Err(e) => unreachable!("postcard cannot encode a length: {e}"),
    };
    let start = frame.len();
    frame.resize(start + bytes, 0);
    write_pixels(&mut frame[start..]);
    frame.extend_from_slice(&tail);
    seal(&mut frame);
    frame
}

/// The pixels of a received [`Message::Result`], left in its frame.
#[derive(Debug)]
pub(crate) struct WirePixels {
    /// Left column in the image.
    pub x0: u32,
    /// Top row in the image.
    pub y0: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The frame.
    frame: Vec<u8>,
    /// Where the pixels start in it.
    start: usize,
}

impl WirePixels {
    /// The pixels of row `row` (from the top), as they are on the wire.
    pub fn row(&self, row: usize) -> &[u8] {
        let w = self.width as usize * PIXEL_BYTES;
        &self.frame[self.start + row * w..self.start + (row + 1) * w]
    }
}

/// The fields of a [`Message::Result`] in front of its pixels, in encoding order.
#[derive(Deserialize)]
struct ResultHead {
    item_ids: Vec<u32>,
    x0: u32,
    y0: u32,
    width: u32,
    height: u32,
}

/// Reads a received [`Message::Result`] frame (transport tag [`Message::RESULT_TAG`]) with
/// the checks of [`Message::decode`]: its item ids and its pixels, left in the frame.
pub(crate) fn read_result(frame: Vec<u8>) -> Result<(Vec<u32>, WirePixels), DecodeError> {
    let (kind, payload) = unframe(Message::RESULT_TAG, &frame)?;
    let malformed = |e: postcard::Error| DecodeError::Payload {
        kind,
        detail: e.to_string(),
    };
    // The variant's index, as the encoder writes it.
    let (empty, _) = empty_result(Vec::new(), (0, 0, 0, 0));
    let (expected, _): (u32, _) =
        postcard::take_from_bytes(&empty[HEADER_BYTES..]).map_err(malformed)?;
    let (variant, rest): (u32, _) = postcard::take_from_bytes(payload).map_err(malformed)?;
    if variant != expected {
        return Err(DecodeError::Payload {
            kind,
            detail: format!("variant {variant} in a result's frame"),
        });
    }
    let (head, rest): (ResultHead, _) = postcard::take_from_bytes(rest).map_err(malformed)?;
    let (pixels, rest): (&[u8], _) = postcard::take_from_bytes(rest).map_err(malformed)?;
    let count =
        whole_pixels(pixels.len()).map_err(|detail| DecodeError::Payload { kind, detail })?;
    let (_, rest): (Counters, _) = postcard::take_from_bytes(rest).map_err(malformed)?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes { count: rest.len() });
    }
    if u64::from(head.width) * u64::from(head.height) != count as u64 {
        return Err(DecodeError::PixelCount {
            width: head.width,
            height: head.height,
            pixels: count,
        });
    }
    let start = pixels.as_ptr() as usize - frame.as_ptr() as usize;
    let wire = WirePixels {
        x0: head.x0,
        y0: head.y0,
        width: head.width,
        height: head.height,
        frame,
        start,
    };
    Ok((head.item_ids, wire))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(w: u32, h: u32) -> (Message, Vec<[f32; 4]>) {
        let rgba: Vec<[f32; 4]> = (0..w * h)
            .map(|i| [i as f32 * 0.5, -0.25, f32::from_bits(i * 7919), 1.0])
            .collect();
        let message = Message::Result {
            item_ids: vec![7, 8, 9],
            result: ItemResult {
                x0: 5,
                y0: 300,
                width: w,
                height: h,
                rgba: rgba.clone(),
                counters: Counters::default(),
            },
        };
        (message, rgba)
    }

    #[test]
    fn a_result_frame_written_in_place_is_the_encoded_result() {
        for (w, h) in [(0u32, 0u32), (1, 1), (3, 2), (100, 90)] {
            let (message, rgba) = message(w, h);
            let frame = result_frame(vec![7, 8, 9], (5, 300, w, h), |bytes| {
                for (out, p) in bytes.chunks_exact_mut(PIXEL_BYTES).zip(&rgba) {
                    for (c, v) in out.chunks_exact_mut(4).zip(p) {
                        c.copy_from_slice(&v.to_le_bytes());
                    }
                }
            });
            assert_eq!(frame, message.encode(), "{w}x{h}");
            assert_eq!(Message::decode(Message::RESULT_TAG, &frame), Ok(message));
        }
    }

    #[test]
    fn a_result_read_in_place_has_the_ids_and_pixels_of_its_decoding() {
        for (w, h) in [(0u32, 0u32), (1, 1), (3, 2), (100, 90)] {
            let (message, rgba) = message(w, h);
            let (ids, wire) = read_result(message.encode()).unwrap();
            assert_eq!(ids, vec![7, 8, 9]);
            assert_eq!((wire.x0, wire.y0, wire.width, wire.height), (5, 300, w, h));
            for row in 0..h as usize {
                let decoded: Vec<[f32; 4]> = wire
                    .row(row)
                    .chunks_exact(PIXEL_BYTES)
                    .map(crate::pixel_bytes::pixel)
                    .collect();
                assert_eq!(decoded, rgba[row * w as usize..(row + 1) * w as usize]);
            }
        }
    }

    #[test]
    fn a_bad_result_frame_is_the_error_decode_gives() {
        let (message, _) = message(3, 2);
        let good = message.encode();
        let mut checksum = good.clone();
        *checksum.last_mut().unwrap() ^= 1;
        let mut tag = good.clone();
        tag[5] = 5;
        let other = Message::NoMoreWork.encode();
        for frame in [checksum, tag, good[..good.len() - 1].to_vec(), other] {
            let read = read_result(frame.clone()).map(|_| ()).unwrap_err();
            assert_eq!(
                Some(read),
                Message::decode(Message::RESULT_TAG, &frame).err(),
                "{frame:?}"
            );
        }
        // A rectangle that does not match its pixels: 3x2 with 5 pixels.
        let mismatched = Message::Result {
            item_ids: vec![1],
            result: ItemResult {
                x0: 0,
                y0: 0,
                width: 3,
                height: 2,
                rgba: vec![[0.5; 4]; 5],
                counters: Counters::default(),
            },
        }
        .encode();
        let read = read_result(mismatched.clone()).map(|_| ()).unwrap_err();
        assert_eq!(
            read,
            DecodeError::PixelCount {
                width: 3,
                height: 2,
                pixels: 5
            }
        );
        assert_eq!(Message::decode(Message::RESULT_TAG, &mismatched), Err(read));
    }
}
