//! The checked frame around every message: a fixed header that is verified (magic, protocol
//! version, kind, length, xxh3 checksum) before a payload byte is decoded.
//!
//! A frame is `magic "PRZC" | version u8 | kind u8 | reserved u16 | payload length u64 |
//! checksum u64 | payload`, integers little-endian, the checksum the 64-bit XXH3 of the
//! payload. The payload is the message in postcard's binary encoding (protocol.rs).

use crate::protocol::DecodeError;

/// The first four bytes of every frame.
pub(crate) const MAGIC: [u8; 4] = *b"PRZC";

/// The protocol version this build speaks; a frame of another version is refused. Version 4
/// sends pixels as one byte string (pixel_bytes.rs); in version 5 a worker starts an opening
/// item that every rank derives from the plan (deal.rs `opening`) and gets its next ones with
/// the start handshake's Go, without sending its first requests; in version 6 a result or
/// piece names every item of a run (run.rs) and a request names the items finished into one.
pub const PROTOCOL_VERSION: u8 = 6;

/// Size of the frame header in bytes.
pub const HEADER_BYTES: usize = 24;

/// The payload checksum: XXH3, 64 bits (an integrity check, not a cryptographic one).
pub(crate) fn checksum(bytes: &[u8]) -> u64 {
    xxhash_rust::xxh3::xxh3_64(bytes)
}

/// A header for a payload still to come: `kind`, zero length and checksum (see [`seal`]).
pub(crate) fn open_frame(kind: u8, payload_hint: usize) -> Vec<u8> {
    let mut frame = Vec::with_capacity(HEADER_BYTES + payload_hint);
    frame.extend_from_slice(&MAGIC);
    frame.push(PROTOCOL_VERSION);
    frame.push(kind);
    frame.extend_from_slice(&[0; 2 + 8 + 8]);
    frame
}

/// Writes the length and checksum of the payload that follows the header of `frame`.
pub(crate) fn seal(frame: &mut [u8]) {
    let (header, payload) = frame.split_at_mut(HEADER_BYTES);
    header[8..16].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    header[16..24].copy_from_slice(&checksum(payload).to_le_bytes());
}

/// Checks the header of `frame`, received under transport tag `tag`, and the payload's length
/// and checksum; the kind and the payload.
pub(crate) fn unframe(tag: u32, frame: &[u8]) -> Result<(u8, &[u8]), DecodeError> {
    if frame.len() < HEADER_BYTES {
        return Err(DecodeError::Short { len: frame.len() });
    }
    let (header, payload) = frame.split_at(HEADER_BYTES);
    if header[0..4] != MAGIC {
        return Err(DecodeError::BadMagic);
    }
    if header[4] != PROTOCOL_VERSION {
        return Err(DecodeError::Version { got: header[4] });
    }
    let kind = header[5];
    if header[6..8] != [0, 0] {
        return Err(DecodeError::Reserved);
    }
    if u32::from(kind) != tag {
        return Err(DecodeError::KindNotTag { kind, tag });
    }
    let word = |at: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&header[at..at + 8]);
        u64::from_le_bytes(b)
    };
    let length = word(8);
    if length != payload.len() as u64 {
        return Err(DecodeError::Length {
            declared: length,
            actual: payload.len(),
        });
    }
    if checksum(payload) != word(16) {
        return Err(DecodeError::Checksum);
    }
    Ok((kind, payload))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sealed_frame_unframes_to_its_kind_and_payload() {
        let mut frame = open_frame(7, 3);
        frame.extend_from_slice(b"abc");
        seal(&mut frame);
        assert_eq!(frame.len(), HEADER_BYTES + 3);
        assert_eq!(unframe(7, &frame), Ok((7, &b"abc"[..])));
    }

    #[test]
    fn another_protocol_version_is_named_with_ours() {
        let mut frame = open_frame(9, 0);
        seal(&mut frame);
        frame[4] = 1;
        let err = unframe(9, &frame).unwrap_err().to_string();
        assert!(
            err.contains("protocol version 1 from the sender")
                && err.contains(&format!("speaks version {PROTOCOL_VERSION}")),
            "{err}"
        );
    }

    #[test]
    fn checksum_is_xxh3_64() {
        // The XXH3-64 of the empty input (seed 0), from the reference implementation.
        assert_eq!(checksum(b""), 0x2d06_8005_38d3_94c2);
        assert_ne!(checksum(b"a"), checksum(b"b"));
    }
}
