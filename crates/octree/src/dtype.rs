//! Sample types and byte orders.

use std::fmt;

/// The type of one sample on disk and in the store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DType {
    /// Unsigned 8-bit integer.
    U8,
    /// Unsigned 16-bit integer.
    U16,
    /// Signed 16-bit integer.
    I16,
    /// IEEE 754 single-precision float (finite values only).
    F32,
}

impl DType {
    /// Every sample type, in code order.
    pub const ALL: [DType; 4] = [DType::U8, DType::U16, DType::I16, DType::F32];

    /// Bytes per sample.
    pub fn size(self) -> usize {
        match self {
            DType::U8 => 1,
            DType::U16 | DType::I16 => 2,
            DType::F32 => 4,
        }
    }

    /// The name used on the command line and in `info`: `u8`, `u16`, `i16`, `f32`.
    pub fn name(self) -> &'static str {
        match self {
            DType::U8 => "u8",
            DType::U16 => "u16",
            DType::I16 => "i16",
            DType::F32 => "f32",
        }
    }

    /// Parses a command-line name (`u8`, `u16`, `i16`, `f32`, plus `uint8`-style aliases).
    pub fn parse(s: &str) -> Option<DType> {
        match s.trim().to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" => Some(DType::U8),
            "u16" | "uint16" | "ushort" => Some(DType::U16),
            "i16" | "int16" | "short" => Some(DType::I16),
            "f32" | "float32" | "float" => Some(DType::F32),
            _ => None,
        }
    }

    /// The code stored in a store header.
    pub fn code(self) -> u8 {
        match self {
            DType::U8 => 1,
            DType::U16 => 2,
            DType::I16 => 3,
            DType::F32 => 4,
        }
    }

    /// The inverse of [`DType::code`].
    pub fn from_code(c: u8) -> Option<DType> {
        DType::ALL.into_iter().find(|d| d.code() == c)
    }

    /// Decodes one little-endian sample at the start of `b` into f32.
    #[inline]
    pub fn decode_le(self, b: &[u8]) -> f32 {
        match self {
            DType::U8 => b[0] as f32,
            DType::U16 => u16::from_le_bytes([b[0], b[1]]) as f32,
            DType::I16 => i16::from_le_bytes([b[0], b[1]]) as f32,
            DType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        }
    }

    /// Decodes a run of little-endian samples into f32, appending to `out`.
    pub fn decode_le_into(self, bytes: &[u8], out: &mut Vec<f32>) {
        let n = self.size();
        out.extend(bytes.chunks_exact(n).map(|c| self.decode_le(c)));
    }
}

impl fmt::Display for DType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Byte order of multi-byte samples in an input file. The store is always little-endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Endian {
    /// Least significant byte first (the default).
    #[default]
    Little,
    /// Most significant byte first.
    Big,
}

impl Endian {
    /// Parses `little`/`le` or `big`/`be`.
    pub fn parse(s: &str) -> Option<Endian> {
        match s.trim().to_ascii_lowercase().as_str() {
            "little" | "le" => Some(Endian::Little),
            "big" | "be" => Some(Endian::Big),
            _ => None,
        }
    }

    /// Swaps the bytes of every sample in `buf` in place when this order is not little-endian.
    pub fn to_little_in_place(self, dtype: DType, buf: &mut [u8]) {
        if self == Endian::Little || dtype.size() == 1 {
            return;
        }
        for c in buf.chunks_exact_mut(dtype.size()) {
            c.reverse();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for d in DType::ALL {
            assert_eq!(DType::from_code(d.code()), Some(d));
            assert_eq!(DType::parse(d.name()), Some(d));
        }
        assert_eq!(DType::from_code(0), None);
        assert_eq!(DType::parse("f64"), None);
    }

    #[test]
    fn big_endian_swaps() {
        let mut b = vec![0x01, 0x02, 0x03, 0x04];
        Endian::Big.to_little_in_place(DType::U16, &mut b);
        assert_eq!(b, vec![0x02, 0x01, 0x04, 0x03]);
        assert_eq!(DType::U16.decode_le(&b[..2]), 0x0102 as f32);
    }
}
