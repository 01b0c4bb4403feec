//! The wire form of a message's pixels: one byte string (postcard: its length in bytes as a
//! varint, then the bytes) holding each pixel's four f32 channels little-endian, R G B A.
//!
//! Written and read as one block instead of pixel by pixel through serde's sequence calls: a
//! 512x512 image's worth of pixels (4 MiB) encodes in 0.5 ms instead of 1.0 ms and decodes in
//! 1.45 ms instead of 2.0 ms (warm runs; most of what is left is the page faults of the fresh
//! buffers and the copy).

use serde::de::Visitor;
use serde::{Deserializer, Serializer};
use std::fmt;

/// Bytes of one pixel on the wire.
pub(crate) const PIXEL_BYTES: usize = 16;

/// The number of pixels in a byte string of `len` bytes, or why it is not a whole number.
pub(crate) fn whole_pixels(len: usize) -> Result<usize, String> {
    if len.is_multiple_of(PIXEL_BYTES) {
        Ok(len / PIXEL_BYTES)
    } else {
        Err(format!(
            "{len} pixel bytes, not a multiple of {PIXEL_BYTES}"
        ))
    }
}

/// One pixel of the wire form ([`PIXEL_BYTES`] bytes).
pub(crate) fn pixel(bytes: &[u8]) -> [f32; 4] {
    std::array::from_fn(|c| {
        f32::from_le_bytes([
            bytes[4 * c],
            bytes[4 * c + 1],
            bytes[4 * c + 2],
            bytes[4 * c + 3],
        ])
    })
}

/// Writes `rgba` as one byte string.
pub(crate) fn serialize<S: Serializer>(rgba: &[[f32; 4]], s: S) -> Result<S::Ok, S::Error> {
    if cfg!(target_endian = "little") {
        s.serialize_bytes(bytemuck::cast_slice(rgba))
    } else {
        let bytes: Vec<u8> = rgba
            .iter()
            .flatten()
            .flat_map(|c| c.to_le_bytes())
            .collect();
        s.serialize_bytes(&bytes)
    }
}

/// Reads pixels written by [`serialize`]; a length that is not a whole number of pixels is an
/// error.
pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f32; 4]>, D::Error> {
    d.deserialize_bytes(PixelsVisitor)
}

/// The pixels of `bytes` (a whole number of pixels).
fn pixels_of(bytes: &[u8]) -> Vec<[f32; 4]> {
    bytes.chunks_exact(PIXEL_BYTES).map(pixel).collect()
}

/// Accepts the byte string in any of the forms a deserializer hands it over.
struct PixelsVisitor;

impl<'de> Visitor<'de> for PixelsVisitor {
    type Value = Vec<[f32; 4]>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a byte string of {PIXEL_BYTES}-byte RGBA pixels")
    }

    fn visit_bytes<E: serde::de::Error>(self, bytes: &[u8]) -> Result<Self::Value, E> {
        whole_pixels(bytes.len()).map_err(E::custom)?;
        Ok(pixels_of(bytes))
    }

    fn visit_borrowed_bytes<E: serde::de::Error>(self, b: &'de [u8]) -> Result<Self::Value, E> {
        self.visit_bytes(b)
    }

    fn visit_byte_buf<E: serde::de::Error>(self, b: Vec<u8>) -> Result<Self::Value, E> {
        self.visit_bytes(&b)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        // Self-describing formats (JSON in tests, say) hand bytes over as a sequence.
        let mut bytes = Vec::new();
        while let Some(b) = seq.next_element::<u8>()? {
            bytes.push(b);
        }
        self.visit_bytes::<A::Error>(&bytes)
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Pixels(#[serde(with = "super")] Vec<[f32; 4]>);

    #[test]
    fn round_trips_every_bit_pattern_and_writes_little_endian() {
        let px = Pixels(vec![
            [0.5, -0.25, 1e-40, f32::MAX],
            [f32::INFINITY, -0.0, f32::from_bits(0x7fc0_0001), 1.0],
        ]);
        let bytes = postcard::to_allocvec(&px).unwrap();
        // Length 32 as a varint, then 0.5 = 0x3f000000 little-endian.
        assert_eq!(&bytes[..5], &[32, 0, 0, 0, 0x3f]);
        assert_eq!(bytes.len(), 33);
        let back: Pixels = postcard::from_bytes(&bytes).unwrap();
        let bits = |p: &Pixels| -> Vec<u32> { p.0.iter().flatten().map(|c| c.to_bits()).collect() };
        assert_eq!(bits(&back), bits(&px));
    }

    #[test]
    fn a_partial_pixel_is_an_error() {
        let mut bytes = vec![17u8];
        bytes.extend([0u8; 17]);
        assert!(postcard::from_bytes::<Pixels>(&bytes).is_err());
        // The same with 16 bytes is one pixel.
        let mut whole = vec![16u8];
        whole.extend([0u8; 16]);
        assert_eq!(
            postcard::from_bytes::<Pixels>(&whole).unwrap().0,
            vec![[0.0; 4]]
        );
    }

    #[test]
    fn a_length_past_the_end_is_an_error_not_an_allocation() {
        // Claims 2^40 bytes and holds 16.
        let mut bytes = vec![0x80, 0x80, 0x80, 0x80, 0x80, 0x20];
        bytes.extend([0u8; 16]);
        assert!(postcard::from_bytes::<Pixels>(&bytes).is_err());
    }
}
