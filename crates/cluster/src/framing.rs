//! The byte-level framing helpers of the protocol: a little-endian writer, a bounds-checked
//! reader that returns `Err` instead of panicking, and the payload checksum.

use crate::protocol::{Counters, DecodeError, PixelRect, RankStats, WorkItem};

/// FNV-1a (Fowler, Noll, Vo) applied to 64-bit little-endian words, then to the tail bytes:
/// a cheap integrity check of the payload, not a cryptographic one.
pub(crate) fn checksum(bytes: &[u8]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut hash = OFFSET;
    let mut words = bytes.chunks_exact(8);
    for word in &mut words {
        let mut w = [0u8; 8];
        w.copy_from_slice(word);
        hash = (hash ^ u64::from_le_bytes(w)).wrapping_mul(PRIME);
    }
    for &b in words.remainder() {
        hash = (hash ^ u64::from(b)).wrapping_mul(PRIME);
    }
    hash
}

#[derive(Default)]
pub(crate) struct Writer(pub(crate) Vec<u8>);

impl Writer {
    pub(crate) fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.0.extend_from_slice(b);
    }
    pub(crate) fn item(&mut self, item: &WorkItem) {
        match item {
            WorkItem::Tile { id, x0, y0, x1, y1 } => {
                self.0.push(0);
                for v in [*id, *x0, *y0, *x1, *y1] {
                    self.u32(v);
                }
            }
            WorkItem::Leaves { id, order, leaves } => {
                self.0.push(1);
                self.u32(*id);
                self.u32(*order);
                self.u64(leaves.len() as u64);
                for &leaf in leaves {
                    self.u32(leaf);
                }
            }
        }
    }
    pub(crate) fn counters(&mut self, c: &Counters) {
        for v in [
            c.leaves_loaded,
            c.bytes_read,
            c.faces_projected,
            c.crossings,
            c.segments,
            c.gradient_evaluations,
        ] {
            self.u64(v);
        }
        self.f64(c.busy_seconds);
    }
    pub(crate) fn pixels(&mut self, x0: u32, y0: u32, width: u32, height: u32, rgba: &[[f32; 4]]) {
        for v in [x0, y0, width, height] {
            self.u32(v);
        }
        self.u64(rgba.len() as u64);
        self.0.reserve(rgba.len() * 16);
        for px in rgba {
            for c in px {
                self.0.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    pub(crate) fn rect(&mut self, p: &PixelRect) {
        self.pixels(p.x0, p.y0, p.width, p.height, &p.rgba);
    }
    pub(crate) fn stats(&mut self, s: &RankStats) {
        self.u32(s.rank);
        self.u32(s.items_rendered);
        self.f64(s.render_seconds);
        self.f64(s.composite_seconds);
        self.u64(s.bytes_sent);
        self.u64(s.messages_sent);
        self.counters(&s.counters);
    }
}

pub(crate) struct Reader<'a>(pub(crate) &'a [u8]);

impl<'a> Reader<'a> {
    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.0.len() < n {
            return Err(DecodeError(format!(
                "needs {n} more bytes, {} left",
                self.0.len()
            )));
        }
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        Ok(head)
    }
    pub(crate) fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }
    pub(crate) fn u32(&mut self) -> Result<u32, DecodeError> {
        let mut b = [0u8; 4];
        b.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(b))
    }
    pub(crate) fn u64(&mut self) -> Result<u64, DecodeError> {
        let mut b = [0u8; 8];
        b.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(b))
    }
    pub(crate) fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// A count of `unit`-byte elements that must fit in the remaining bytes.
    pub(crate) fn count(&mut self, unit: usize) -> Result<usize, DecodeError> {
        let n = self.u64()?;
        let fits = usize::try_from(n)
            .ok()
            .and_then(|n| n.checked_mul(unit))
            .is_some_and(|b| b <= self.0.len());
        if !fits {
            return Err(DecodeError(format!(
                "count {n} exceeds the {} bytes left",
                self.0.len()
            )));
        }
        Ok(n as usize)
    }
    pub(crate) fn bytes(&mut self) -> Result<&'a [u8], DecodeError> {
        let n = self.count(1)?;
        self.take(n)
    }
    pub(crate) fn item(&mut self) -> Result<WorkItem, DecodeError> {
        match self.u8()? {
            0 => Ok(WorkItem::Tile {
                id: self.u32()?,
                x0: self.u32()?,
                y0: self.u32()?,
                x1: self.u32()?,
                y1: self.u32()?,
            }),
            1 => {
                let id = self.u32()?;
                let order = self.u32()?;
                let n = self.count(4)?;
                let leaves = (0..n).map(|_| self.u32()).collect::<Result<Vec<_>, _>>()?;
                Ok(WorkItem::Leaves { id, order, leaves })
            }
            other => Err(DecodeError(format!("unknown work item kind {other}"))),
        }
    }
    pub(crate) fn counters(&mut self) -> Result<Counters, DecodeError> {
        Ok(Counters {
            leaves_loaded: self.u64()?,
            bytes_read: self.u64()?,
            faces_projected: self.u64()?,
            crossings: self.u64()?,
            segments: self.u64()?,
            gradient_evaluations: self.u64()?,
            busy_seconds: self.f64()?,
        })
    }
    pub(crate) fn rect(&mut self) -> Result<PixelRect, DecodeError> {
        let (x0, y0, width, height) = (self.u32()?, self.u32()?, self.u32()?, self.u32()?);
        let n = self.count(16)?;
        if u64::from(width) * u64::from(height) != n as u64 {
            return Err(DecodeError(format!(
                "{width}x{height} rectangle carries {n} pixels"
            )));
        }
        let raw = self.take(n * 16)?;
        let rgba = raw
            .chunks_exact(16)
            .map(|px| {
                let c = |i: usize| f32::from_le_bytes([px[i], px[i + 1], px[i + 2], px[i + 3]]);
                [c(0), c(4), c(8), c(12)]
            })
            .collect();
        Ok(PixelRect {
            x0,
            y0,
            width,
            height,
            rgba,
        })
    }
    pub(crate) fn stats(&mut self) -> Result<RankStats, DecodeError> {
        Ok(RankStats {
            rank: self.u32()?,
            items_rendered: self.u32()?,
            render_seconds: self.f64()?,
            composite_seconds: self.f64()?,
            bytes_sent: self.u64()?,
            messages_sent: self.u64()?,
            counters: self.counters()?,
        })
    }
}
