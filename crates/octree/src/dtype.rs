//! Sample types and byte orders: sizes, names, store codes and little-endian decoding.

use std::fmt;

/// The type of one sample on disk and in the store.
///
/// The renderer reads every sample as f32: integers above 2^24 in magnitude (u32, i32) and
/// f64 values lose precision there (f32 has a 24-bit significand); the store keeps the
/// native samples exactly.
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
    /// Signed 8-bit integer.
    I8,
    /// Unsigned 32-bit integer.
    U32,
    /// Signed 32-bit integer.
    I32,
    /// IEEE 754 double-precision float (finite values within the f32 range only).
    F64,
}

impl DType {
    /// Every sample type, in code order.
    pub const ALL: [DType; 8] = [
        DType::U8,
        DType::U16,
        DType::I16,
        DType::F32,
        DType::I8,
        DType::U32,
        DType::I32,
        DType::F64,
    ];

    /// The names [`DType::parse`] accepts, for messages.
    pub const NAMES: &'static str = "u8, i8, u16, i16, u32, i32, f32, f64";

    /// Bytes per sample.
    pub fn size(self) -> usize {
        match self {
            DType::U8 | DType::I8 => 1,
            DType::U16 | DType::I16 => 2,
            DType::F32 | DType::U32 | DType::I32 => 4,
            DType::F64 => 8,
        }
    }

    /// The name used on the command line and in `info`: `u8`, `i8`, `u16`, `i16`, `u32`,
    /// `i32`, `f32`, `f64`.
    pub fn name(self) -> &'static str {
        match self {
            DType::U8 => "u8",
            DType::U16 => "u16",
            DType::I16 => "i16",
            DType::F32 => "f32",
            DType::I8 => "i8",
            DType::U32 => "u32",
            DType::I32 => "i32",
            DType::F64 => "f64",
        }
    }

    /// Parses a command-line name (see [`DType::NAMES`], plus `uint8`-style aliases).
    pub fn parse(s: &str) -> Option<DType> {
        match s.trim().to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" => Some(DType::U8),
            "i8" | "int8" | "char" => Some(DType::I8),
            "u16" | "uint16" | "ushort" => Some(DType::U16),
            "i16" | "int16" | "short" => Some(DType::I16),
            "u32" | "uint32" | "uint" => Some(DType::U32),
            "i32" | "int32" | "int" => Some(DType::I32),
            "f32" | "float32" | "float" => Some(DType::F32),
            "f64" | "float64" | "double" => Some(DType::F64),
            _ => None,
        }
    }

    /// The code stored in a store header (codes 1-4 are those of store format 2 before the
    /// wider types were added; they keep their meaning).
    pub fn code(self) -> u8 {
        match self {
            DType::U8 => 1,
            DType::U16 => 2,
            DType::I16 => 3,
            DType::F32 => 4,
            DType::I8 => 5,
            DType::U32 => 6,
            DType::I32 => 7,
            DType::F64 => 8,
        }
    }

    /// The inverse of [`DType::code`].
    pub fn from_code(c: u8) -> Option<DType> {
        DType::ALL.into_iter().find(|d| d.code() == c)
    }

    /// Whether the type is a float (f32, f64).
    pub fn is_float(self) -> bool {
        matches!(self, DType::F32 | DType::F64)
    }

    /// The smallest and largest value the type holds (for floats, the f32 range the renderer
    /// accepts).
    pub fn range(self) -> (f64, f64) {
        match self {
            DType::U8 => (0.0, u8::MAX as f64),
            DType::I8 => (i8::MIN as f64, i8::MAX as f64),
            DType::U16 => (0.0, u16::MAX as f64),
            DType::I16 => (i16::MIN as f64, i16::MAX as f64),
            DType::U32 => (0.0, u32::MAX as f64),
            DType::I32 => (i32::MIN as f64, i32::MAX as f64),
            DType::F32 | DType::F64 => (f32::MIN as f64, f32::MAX as f64),
        }
    }

    /// Decodes one little-endian sample at the start of `b` into f64 (exact for every type).
    #[inline]
    pub fn decode_le_f64(self, b: &[u8]) -> f64 {
        match self {
            DType::F64 => f64::from_le_bytes(b[..8].try_into().expect("8 bytes")),
            DType::U32 => u32::from_le_bytes(b[..4].try_into().expect("4 bytes")) as f64,
            DType::I32 => i32::from_le_bytes(b[..4].try_into().expect("4 bytes")) as f64,
            other => other.decode_le(b) as f64,
        }
    }

    /// Decodes one little-endian sample at the start of `b` into f32 (rounded to nearest for
    /// u32, i32 and f64 values that f32 cannot hold exactly).
    #[inline]
    pub fn decode_le(self, b: &[u8]) -> f32 {
        match self {
            DType::U8 => b[0] as f32,
            DType::I8 => b[0] as i8 as f32,
            DType::U16 => u16::from_le_bytes([b[0], b[1]]) as f32,
            DType::I16 => i16::from_le_bytes([b[0], b[1]]) as f32,
            DType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
            DType::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
            DType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            DType::F64 => f64::from_le_bytes(b[..8].try_into().expect("8 bytes")) as f32,
        }
    }

    /// Encodes `v` (which must be a value of this type) as a little-endian sample into the
    /// start of `out`.
    #[inline]
    pub fn encode_le(self, v: f64, out: &mut [u8]) {
        match self {
            DType::U8 => out[0] = v as u8,
            DType::I8 => out[0] = v as i8 as u8,
            DType::U16 => out[..2].copy_from_slice(&(v as u16).to_le_bytes()),
            DType::I16 => out[..2].copy_from_slice(&(v as i16).to_le_bytes()),
            DType::U32 => out[..4].copy_from_slice(&(v as u32).to_le_bytes()),
            DType::I32 => out[..4].copy_from_slice(&(v as i32).to_le_bytes()),
            DType::F32 => out[..4].copy_from_slice(&(v as f32).to_le_bytes()),
            DType::F64 => out[..8].copy_from_slice(&v.to_le_bytes()),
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
        assert_eq!(DType::from_code(9), None);
        assert_eq!(DType::parse("f16"), None);
        // Store codes of format 2 keep their meaning.
        let old = [
            (1, DType::U8),
            (2, DType::U16),
            (3, DType::I16),
            (4, DType::F32),
        ];
        for (code, d) in old {
            assert_eq!(DType::from_code(code), Some(d));
        }
    }

    #[test]
    fn encode_decode_round_trip_at_the_extremes() {
        let mut b = [0u8; 8];
        for d in DType::ALL {
            let (lo, hi) = d.range();
            for v in [lo, hi, 0.0, if d.is_float() { -1.5 } else { 1.0 }] {
                d.encode_le(v, &mut b);
                assert_eq!(d.decode_le_f64(&b), v, "{d} {v}");
                assert_eq!(d.decode_le(&b), v as f32, "{d} {v}");
            }
        }
        // i8 is two's complement; u32 above 2^24 rounds in f32.
        assert_eq!(DType::I8.decode_le(&[0xFF]), -1.0);
        assert_eq!(
            DType::U32.decode_le(&16_777_217u32.to_le_bytes()),
            16_777_216.0
        );
    }

    #[test]
    fn big_endian_swaps() {
        let mut b = vec![0x01, 0x02, 0x03, 0x04];
        Endian::Big.to_little_in_place(DType::U16, &mut b);
        assert_eq!(b, vec![0x02, 0x01, 0x04, 0x03]);
        assert_eq!(DType::U16.decode_le(&b[..2]), 0x0102 as f32);
    }
}
