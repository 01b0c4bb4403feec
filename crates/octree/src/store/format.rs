//! The byte layout of a store file (version 2): encoding and bounds-checked decoding.
//!
//! All integers and floats are little-endian. A store file is:
//!
//! ```text
//! offset            size          field
//! 0                 8             magic b"PRZSWEEP"
//! 8                 4   u32       format version (2; version 1 had a spacing, no axes)
//! 12                1   u8        dtype code (DType::code: 1 u8, 2 u16, 3 i16, 4 f32,
//!                                 5 i8, 6 u32, 7 i32, 8 f64)
//! 13                3             reserved, zero
//! 16                24  u64 x 3   dims (vertices per axis, x fastest)
//! 40                72  f64 x 9   axis matrix A, column by column (RAS world vectors of
//!                                 one step along i, then j, then k)
//! 112               24  f64 x 3   origin (RAS world position of vertex (0, 0, 0))
//! 136               8   u64       leaf size (cells per leaf per axis)
//! 144               4   u32       octree depth
//! 148               4             reserved, zero
//! 152               8   u64       leaf count M
//! 160               8   u64       node count N
//! 168               4   f32       volume min (over all samples)
//! 172               4   f32       volume max
//! 176               8   u64       data start (offset of leaf 0)
//! 184               52 x N        node table, per node in node-id order (node 0 is the root):
//!                                   u32 level, u32 leaf_start, u32 leaf_end,
//!                                   u32 first_child (u32::MAX for a leaf node),
//!                                   u8 child_mask, 3 reserved zero bytes,
//!                                   u32 x 3 cell_lo, u32 x 3 cell_hi, f32 min, f32 max
//! 184 + 52 N        40 x M        leaf table, per leaf in leaf-id (octree) order:
//!                                   u64 data offset, u64 data length, u64 xxh3_64 of the data,
//!                                   f32 min, f32 max (owned vertices only, no ghosts),
//!                                   u32 flags (bit 0: constant, min == max), u32 reserved zero
//! 184 + 52 N + 40 M 8   u64       xxh3_64 of every byte above (header and both tables)
//! ...                             zero padding up to data start (a multiple of 4096)
//! data start                      leaf 0's padded samples (Leaf::padded_dims, x fastest,
//!                                 ghost layer included, native dtype), then each next leaf at
//!                                 the next multiple of 4096; the file ends with the last leaf.
//! ```

use crate::layout::{Layout, Node};
use crate::DType;

/// The 8 bytes every store starts with.
pub const MAGIC: [u8; 8] = *b"PRZSWEEP";
/// The format version this build writes and reads.
pub const VERSION: u32 = 2;
/// Every leaf starts at a multiple of this (a page, for madvise and typed views).
pub const ALIGN: u64 = 4096;
/// Bytes of the fixed part of the header, before the node table.
pub const FIXED_LEN: usize = 184;
/// Bytes of one node-table entry.
pub const NODE_ENTRY_LEN: usize = 52;
/// Bytes of one leaf-table entry.
pub const LEAF_ENTRY_LEN: usize = 40;
/// Bytes of the header checksum that follows the tables.
pub const CHECKSUM_LEN: usize = 8;
/// Leaf flag bit: every owned vertex has the same value.
pub const FLAG_CONSTANT: u32 = 1;

/// The fixed part of the header.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Vertices per axis.
    pub dims: [u64; 3],
    /// Raw dtype code (checked by the reader).
    pub dtype_code: u8,
    /// The axis matrix, as columns.
    pub axes: [[f64; 3]; 3],
    /// The world origin of vertex (0, 0, 0).
    pub origin: [f64; 3],
    /// Cells per leaf per axis.
    pub leaf_size: u64,
    /// Octree depth.
    pub depth: u32,
    /// Number of leaves.
    pub leaf_count: u64,
    /// Number of octree nodes.
    pub node_count: u64,
    /// Min over the volume.
    pub min: f32,
    /// Max over the volume.
    pub max: f32,
    /// Offset of the first leaf.
    pub data_start: u64,
}

/// One node-table entry: the node geometry and its value range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeEntry {
    /// The node as the layout defines it.
    pub node: Node,
    /// Min over the leaves under the node.
    pub min: f32,
    /// Max over the leaves under the node.
    pub max: f32,
}

/// One leaf-table entry: where the leaf's samples are and what they hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LeafEntry {
    /// Byte offset of the padded samples.
    pub offset: u64,
    /// Byte length of the padded samples.
    pub length: u64,
    /// xxh3_64 of the padded samples.
    pub checksum: u64,
    /// Min over owned vertices, as f32 bits (kept as bits so the entry is `Eq`).
    pub min_bits: u32,
    /// Max over owned vertices, as f32 bits.
    pub max_bits: u32,
    /// Flags (bit 0: constant).
    pub flags: u32,
}

impl LeafEntry {
    /// Min over owned vertices.
    pub fn min(&self) -> f32 {
        f32::from_bits(self.min_bits)
    }

    /// Max over owned vertices.
    pub fn max(&self) -> f32 {
        f32::from_bits(self.max_bits)
    }
}

/// Rounds `v` up to a multiple of [`ALIGN`], or None on overflow.
pub fn align_up(v: u64) -> Option<u64> {
    v.checked_add(ALIGN - 1).map(|x| x / ALIGN * ALIGN)
}

/// Bytes of header plus tables plus checksum for the given counts, or None on overflow.
pub fn header_len(node_count: u64, leaf_count: u64) -> Option<u64> {
    let nodes = node_count.checked_mul(NODE_ENTRY_LEN as u64)?;
    let leaves = leaf_count.checked_mul(LEAF_ENTRY_LEN as u64)?;
    (FIXED_LEN as u64 + CHECKSUM_LEN as u64)
        .checked_add(nodes)?
        .checked_add(leaves)
}

/// Where every leaf's data goes in a store file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    /// Offset of leaf 0 (after the header, tables and checksum, page aligned).
    pub data_start: u64,
    /// `(offset, length)` in bytes of each leaf, by leaf id.
    pub leaves: Vec<(u64, u64)>,
    /// Length of the whole file (the end of the last leaf).
    pub file_len: u64,
}

/// Plans the position of every leaf's data, or None if the sizes overflow.
pub fn plan(layout: &Layout, dtype: DType) -> Option<Plan> {
    // The largest padded leaf (at most min(L, n-1) + 3 vertices per axis) must fit a u64 in
    // bytes, so that no per-leaf size below can overflow.
    let (dims, l) = (layout.dims(), layout.leaf_size() as u64);
    dims.iter()
        .try_fold(dtype.size() as u64, |acc, &d| {
            acc.checked_mul(l.min(d as u64 - 1).checked_add(3)?)
        })
        .filter(|&b| usize::try_from(b).is_ok())?;
    let hlen = header_len(layout.nodes().len() as u64, layout.leaves().len() as u64)?;
    let start = align_up(hlen)?;
    let mut at = start;
    let mut end = start;
    let mut out = Vec::with_capacity(layout.leaves().len());
    for leaf in layout.leaves() {
        let len = (leaf.padded_len() as u64).checked_mul(dtype.size() as u64)?;
        end = at.checked_add(len)?;
        out.push((at, len));
        at = align_up(end)?;
    }
    Some(Plan {
        data_start: start,
        leaves: out,
        file_len: end,
    })
}

/// Encodes the header, the tables and the header checksum.
pub fn encode(h: &Header, nodes: &[NodeEntry], leaves: &[LeafEntry]) -> Vec<u8> {
    let mut b = Vec::with_capacity(
        FIXED_LEN + nodes.len() * NODE_ENTRY_LEN + leaves.len() * LEAF_ENTRY_LEN + 8,
    );
    b.extend_from_slice(&MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&[h.dtype_code, 0, 0, 0]);
    h.dims
        .iter()
        .for_each(|d| b.extend_from_slice(&d.to_le_bytes()));
    h.axes
        .iter()
        .flatten()
        .chain(&h.origin)
        .for_each(|s| b.extend_from_slice(&s.to_le_bytes()));
    b.extend_from_slice(&h.leaf_size.to_le_bytes());
    b.extend_from_slice(&h.depth.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.extend_from_slice(&h.leaf_count.to_le_bytes());
    b.extend_from_slice(&h.node_count.to_le_bytes());
    b.extend_from_slice(&h.min.to_le_bytes());
    b.extend_from_slice(&h.max.to_le_bytes());
    b.extend_from_slice(&h.data_start.to_le_bytes());
    debug_assert_eq!(b.len(), FIXED_LEN);
    for e in nodes {
        let n = &e.node;
        for v in [n.level, n.leaf_start, n.leaf_end, n.first_child] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&[n.child_mask, 0, 0, 0]);
        for v in n.cell_lo.iter().chain(n.cell_hi.iter()) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&e.min.to_le_bytes());
        b.extend_from_slice(&e.max.to_le_bytes());
    }
    for e in leaves {
        for v in [e.offset, e.length, e.checksum] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [e.min_bits, e.max_bits, e.flags, 0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    let sum = xxhash_rust::xxh3::xxh3_64(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

/// A little-endian cursor over a byte slice whose reads fail instead of panicking.
pub struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    /// A cursor at offset `at` of `bytes`.
    pub fn new(bytes: &'a [u8], at: usize) -> Self {
        Cursor { bytes, at }
    }

    /// The next `n` bytes, or None past the end.
    pub fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n)?;
        let s = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(s)
    }

    /// The next N bytes as an array.
    fn array<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.take(N).and_then(|s| s.try_into().ok())
    }

    /// Next u8.
    pub fn u8(&mut self) -> Option<u8> {
        self.array::<1>().map(|a| a[0])
    }

    /// Next u32.
    pub fn u32(&mut self) -> Option<u32> {
        self.array().map(u32::from_le_bytes)
    }

    /// Next u64.
    pub fn u64(&mut self) -> Option<u64> {
        self.array().map(u64::from_le_bytes)
    }

    /// Next f32.
    pub fn f32(&mut self) -> Option<f32> {
        self.array().map(f32::from_le_bytes)
    }

    /// Next f64.
    pub fn f64(&mut self) -> Option<f64> {
        self.array().map(f64::from_le_bytes)
    }
}

/// Decodes the fixed header after the magic and version (which the reader checks first).
pub fn decode_header(bytes: &[u8]) -> Option<Header> {
    let mut c = Cursor::new(bytes, 12);
    let dtype_code = c.u8()?;
    c.take(3)?;
    let dims = [c.u64()?, c.u64()?, c.u64()?];
    let mut axes = [[0.0; 3]; 3];
    for v in axes.iter_mut().flatten() {
        *v = c.f64()?;
    }
    let origin = [c.f64()?, c.f64()?, c.f64()?];
    let leaf_size = c.u64()?;
    let depth = c.u32()?;
    c.u32()?;
    Some(Header {
        dims,
        dtype_code,
        axes,
        origin,
        leaf_size,
        depth,
        leaf_count: c.u64()?,
        node_count: c.u64()?,
        min: c.f32()?,
        max: c.f32()?,
        data_start: c.u64()?,
    })
}

/// Decodes `count` node entries starting at the end of the fixed header.
pub fn decode_nodes(bytes: &[u8], count: usize) -> Option<Vec<NodeEntry>> {
    let mut c = Cursor::new(bytes, FIXED_LEN);
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let (level, leaf_start, leaf_end, first_child) = (c.u32()?, c.u32()?, c.u32()?, c.u32()?);
        let child_mask = c.u8()?;
        c.take(3)?;
        let cell_lo = [c.u32()?, c.u32()?, c.u32()?];
        let cell_hi = [c.u32()?, c.u32()?, c.u32()?];
        let node = Node {
            level,
            leaf_start,
            leaf_end,
            first_child,
            child_mask,
            cell_lo,
            cell_hi,
        };
        out.push(NodeEntry {
            node,
            min: c.f32()?,
            max: c.f32()?,
        });
    }
    Some(out)
}

/// Decodes `count` leaf entries starting right after `node_count` node entries.
pub fn decode_leaves(bytes: &[u8], node_count: usize, count: usize) -> Option<Vec<LeafEntry>> {
    let mut c = Cursor::new(
        bytes,
        FIXED_LEN.checked_add(node_count.checked_mul(NODE_ENTRY_LEN)?)?,
    );
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let (offset, length, checksum) = (c.u64()?, c.u64()?, c.u64()?);
        let (min_bits, max_bits, flags) = (c.u32()?, c.u32()?, c.u32()?);
        c.u32()?;
        out.push(LeafEntry {
            offset,
            length,
            checksum,
            min_bits,
            max_bits,
            flags,
        });
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trips_and_checksum_covers_it() {
        let h = Header {
            dims: [5, 6, 7],
            dtype_code: 2,
            axes: [[1.0, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.25, 2.0]],
            origin: [-10.0, 3.5, 0.25],
            leaf_size: 4,
            depth: 1,
            leaf_count: 1,
            node_count: 1,
            min: -1.0,
            max: 3.0,
            data_start: 4096,
        };
        let node = NodeEntry {
            node: Node {
                level: 0,
                leaf_start: 0,
                leaf_end: 1,
                first_child: u32::MAX,
                child_mask: 0,
                cell_lo: [0; 3],
                cell_hi: [4, 5, 6],
            },
            min: -1.0,
            max: 3.0,
        };
        let leaf = LeafEntry {
            offset: 4096,
            length: 77,
            checksum: 0xdead_beef,
            min_bits: (-1.0f32).to_bits(),
            max_bits: 3.0f32.to_bits(),
            flags: 0,
        };
        let b = encode(&h, &[node], &[leaf]);
        assert_eq!(b.len() as u64, header_len(1, 1).unwrap());
        assert_eq!(&b[..8], b"PRZSWEEP");
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), VERSION);
        assert_eq!(decode_header(&b), Some(h));
        assert_eq!(decode_nodes(&b, 1), Some(vec![node]));
        assert_eq!(decode_leaves(&b, 1, 1), Some(vec![leaf]));
        let body = b.len() - CHECKSUM_LEN;
        let stored = u64::from_le_bytes(b[body..].try_into().unwrap());
        assert_eq!(stored, xxhash_rust::xxh3::xxh3_64(&b[..body]));
        // Asking for more entries than there are bytes fails instead of panicking.
        assert_eq!(decode_leaves(&b, 1, 2), None);
    }

    #[test]
    fn plan_aligns_every_leaf() {
        let lay = Layout::new([37, 50, 23], 7);
        let Plan {
            data_start: start,
            leaves,
            file_len: end,
        } = plan(&lay, DType::I16).unwrap();
        assert_eq!(start % ALIGN, 0);
        assert!(start >= header_len(lay.nodes().len() as u64, lay.leaves().len() as u64).unwrap());
        for (w, leaf) in leaves.windows(2).zip(lay.leaves()) {
            assert_eq!(w[0].0 % ALIGN, 0);
            assert_eq!(w[0].1, leaf.padded_len() as u64 * 2);
            assert!(w[1].0 >= w[0].0 + w[0].1);
        }
        let last = leaves.last().unwrap();
        assert_eq!(end, last.0 + last.1);
    }
}
