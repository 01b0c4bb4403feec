//! How a volume is split into leaf bricks, and the octree over them.
//!
//! A leaf of leaf size `L` owns the cells `[l*L, min((l+1)*L, n-1))` along each axis, so every
//! cell lies in exactly one leaf and neighbouring leaves share the vertices on their common
//! face (docs/out-of-core.md). Border leaves may be smaller (ragged). A leaf is stored
//! with a ghost layer of one vertex on every side, `[c0-1, c1+1]`, clamped into the volume by
//! replicating the border sample, so that gradients by central differences need no neighbour.
//!
//! The octree is the implicit one over a cube of `2^depth` leaves per axis, keeping only the
//! nodes that meet the leaf grid. Leaves are numbered in depth-first order with children in
//! Morton order (x bit lowest), so the leaves of every subtree are contiguous: a node is a
//! leaf range, and the store writes leaves in this order, so that a subtree's leaves are
//! contiguous on disk too.

/// The ghost layer width, in vertices, stored on each side of a leaf.
pub const GHOST: usize = 1;

/// One leaf: its position in the leaf grid and the cells and vertices it owns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Leaf {
    /// Index in the leaf grid `(lx, ly, lz)`.
    pub grid: [u32; 3],
    /// First cell (= first owned vertex) per axis.
    pub cell_lo: [u32; 3],
    /// One past the last cell per axis; the last owned vertex is `cell_hi`.
    pub cell_hi: [u32; 3],
}

impl Leaf {
    /// Cells per axis.
    pub fn cells(&self) -> [usize; 3] {
        std::array::from_fn(|a| (self.cell_hi[a] - self.cell_lo[a]) as usize)
    }

    /// Stored (padded) vertices per axis: owned vertices plus the ghost layer on both sides.
    pub fn padded_dims(&self) -> [usize; 3] {
        std::array::from_fn(|a| (self.cell_hi[a] - self.cell_lo[a]) as usize + 1 + 2 * GHOST)
    }

    /// Number of stored samples.
    pub fn padded_len(&self) -> usize {
        self.padded_dims().iter().product()
    }

    /// The volume vertex index of padded sample index `p` along axis `a` (clamped into the volume).
    pub fn padded_to_volume(&self, a: usize, p: usize, dims: [usize; 3]) -> usize {
        let v = self.cell_lo[a] as i64 + p as i64 - GHOST as i64;
        v.clamp(0, dims[a] as i64 - 1) as usize
    }
}

/// One octree node: a box of leaves and the contiguous range of leaf ids under it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Node {
    /// Level: 0 is the root, `depth` the leaves.
    pub level: u32,
    /// First leaf id under this node.
    pub leaf_start: u32,
    /// One past the last leaf id under this node.
    pub leaf_end: u32,
    /// First child node id, or `u32::MAX` for a leaf node.
    pub first_child: u32,
    /// Which of the 8 Morton children exist (bit c = child c); children are stored in bit order.
    pub child_mask: u8,
    /// First cell of the node's box per axis.
    pub cell_lo: [u32; 3],
    /// One past the last cell of the node's box per axis.
    pub cell_hi: [u32; 3],
}

impl Node {
    /// A node at `level` whose leaves, children and box are filled in later by the build.
    fn unfilled(level: u32) -> Node {
        Node {
            level,
            leaf_start: 0,
            leaf_end: 0,
            first_child: u32::MAX,
            child_mask: 0,
            cell_lo: [0; 3],
            cell_hi: [0; 3],
        }
    }

    /// True for a node at the leaf level.
    pub fn is_leaf(&self) -> bool {
        self.first_child == u32::MAX
    }
}

/// The split of a volume of `dims` vertices into leaves of `leaf_size` cells, and its octree.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    dims: [usize; 3],
    leaf_size: usize,
    grid: [usize; 3],
    depth: u32,
    leaves: Vec<Leaf>,
    nodes: Vec<Node>,
    /// Leaf id of each leaf-grid position, x fastest.
    id_of_grid: Vec<u32>,
}

impl Layout {
    /// Builds the layout. Needs `dims[a] >= 2` and `leaf_size >= 1`; the caller checks both
    /// and reports them against the input file.
    pub fn new(dims: [usize; 3], leaf_size: usize) -> Layout {
        assert!(
            dims.iter().all(|&d| d >= 2) && leaf_size >= 1,
            "invalid layout"
        );
        let grid: [usize; 3] = std::array::from_fn(|a| (dims[a] - 1).div_ceil(leaf_size));
        let max_grid = *grid.iter().max().unwrap_or(&1);
        let depth = max_grid.next_power_of_two().trailing_zeros();
        let mut layout = Layout {
            dims,
            leaf_size,
            grid,
            depth,
            leaves: Vec::new(),
            nodes: Vec::new(),
            id_of_grid: vec![u32::MAX; grid.iter().product()],
        };
        // Breadth of the tree is built depth-first: the root first, then each subtree.
        layout.nodes.push(Node::unfilled(0));
        layout.build(0, [0; 3]);
        layout
    }

    /// Fills node `id`, whose box starts at leaf-grid position `origin` and spans
    /// `2^(depth-level)` leaves per axis.
    fn build(&mut self, id: usize, origin: [usize; 3]) {
        let level = self.nodes[id].level;
        let span = 1usize << (self.depth - level);
        let leaf_start = self.leaves.len() as u32;
        let lo: [u32; 3] = std::array::from_fn(|a| (origin[a] * self.leaf_size) as u32);
        let hi: [u32; 3] = std::array::from_fn(|a| {
            (((origin[a] + span).min(self.grid[a])) * self.leaf_size).min(self.dims[a] - 1) as u32
        });
        if level == self.depth {
            let leaf = Leaf {
                grid: origin.map(|g| g as u32),
                cell_lo: lo,
                cell_hi: hi,
            };
            let gi = origin[0] + self.grid[0] * (origin[1] + self.grid[1] * origin[2]);
            self.id_of_grid[gi] = self.leaves.len() as u32;
            self.leaves.push(leaf);
        } else {
            let half = span / 2;
            let mut children = Vec::with_capacity(8);
            let mut mask = 0u8;
            for c in 0..8usize {
                let o: [usize; 3] = std::array::from_fn(|a| origin[a] + ((c >> a) & 1) * half);
                if (0..3).all(|a| o[a] < self.grid[a]) {
                    mask |= 1 << c;
                    children.push(o);
                }
            }
            let first = self.nodes.len();
            for _ in &children {
                self.nodes.push(Node::unfilled(level + 1));
            }
            self.nodes[id].first_child = first as u32;
            self.nodes[id].child_mask = mask;
            for (k, o) in children.into_iter().enumerate() {
                self.build(first + k, o);
            }
        }
        let n = &mut self.nodes[id];
        n.leaf_start = leaf_start;
        n.leaf_end = self.leaves.len() as u32;
        n.cell_lo = lo;
        n.cell_hi = hi;
    }

    /// Vertices per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Cells per leaf per axis (border leaves may have fewer).
    pub fn leaf_size(&self) -> usize {
        self.leaf_size
    }

    /// Leaves per axis.
    pub fn grid(&self) -> [usize; 3] {
        self.grid
    }

    /// Levels below the root (0 for a single leaf).
    pub fn depth(&self) -> u32 {
        self.depth
    }

    /// Every leaf, indexed by leaf id (octree order).
    pub fn leaves(&self) -> &[Leaf] {
        &self.leaves
    }

    /// Leaf `id`.
    pub fn leaf(&self, id: usize) -> &Leaf {
        &self.leaves[id]
    }

    /// Every node; node 0 is the root.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The leaf id at leaf-grid position `g`, in O(1).
    pub fn leaf_at(&self, g: [usize; 3]) -> usize {
        self.id_of_grid[g[0] + self.grid[0] * (g[1] + self.grid[1] * g[2])] as usize
    }

    /// The children of node `id`, as `(morton child index, node id)`.
    pub fn children(&self, id: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let n = self.nodes[id];
        let mut k = 0usize;
        (0..8usize).filter_map(move |c| {
            if n.is_leaf() || n.child_mask & (1 << c) == 0 {
                return None;
            }
            let child = n.first_child as usize + k;
            k += 1;
            Some((c, child))
        })
    }

    /// The ids of the leaves whose cells meet the half-open cell box `[lo, hi)`, in leaf-id
    /// order, found by walking the octree (O(log n) nodes per hit).
    pub fn leaves_in_box(&self, lo: [usize; 3], hi: [usize; 3]) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = vec![0usize];
        while let Some(id) = stack.pop() {
            let n = &self.nodes[id];
            let meets =
                (0..3).all(|a| (n.cell_lo[a] as usize) < hi[a] && lo[a] < n.cell_hi[a] as usize);
            if !meets {
                continue;
            }
            if n.is_leaf() {
                out.push(n.leaf_start as usize);
            } else {
                let kids: Vec<usize> = self.children(id).map(|(_, c)| c).collect();
                stack.extend(kids.into_iter().rev());
            }
        }
        out
    }

    /// Visits the nodes in front-to-back visibility order for rays travelling along `dir`
    /// (volume coordinates). `visit(node)` returns false to skip the node's subtree (for
    /// empty-space skipping). Children are taken in Morton order XOR a mask with bit `a`
    /// set when `dir[a] < 0`: for axis-aligned boxes split by planes and an orthographic
    /// view this order never puts a box behind one that it occludes.
    pub fn walk_front_to_back(&self, dir: [f64; 3], mut visit: impl FnMut(usize, &Node) -> bool) {
        let mask = (0..3).fold(0usize, |m, a| m | (((dir[a] < 0.0) as usize) << a));
        let mut stack = vec![0usize];
        while let Some(id) = stack.pop() {
            let n = &self.nodes[id];
            if !visit(id, n) || n.is_leaf() {
                continue;
            }
            let mut kids: [usize; 8] = [usize::MAX; 8];
            for (c, child) in self.children(id) {
                kids[c ^ mask] = child;
            }
            // Push in reverse so that the first in visibility order is popped first.
            for &child in kids.iter().rev() {
                if child != usize::MAX {
                    stack.push(child);
                }
            }
        }
    }

    /// The leaf ids in front-to-back visibility order for rays along `dir`.
    pub fn leaves_front_to_back(&self, dir: [f64; 3]) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.leaves.len());
        self.walk_front_to_back(dir, |_, n| {
            if n.is_leaf() {
                out.push(n.leaf_start as usize);
            }
            true
        });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cell_in_exactly_one_leaf() {
        for (dims, l) in [
            ([37, 50, 23], 8),
            ([2, 2, 2], 32),
            ([65, 3, 17], 16),
            ([9, 9, 9], 4),
        ] {
            let lay = Layout::new(dims, l);
            let mut count = vec![0u8; (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1)];
            for leaf in lay.leaves() {
                for k in leaf.cell_lo[2]..leaf.cell_hi[2] {
                    for j in leaf.cell_lo[1]..leaf.cell_hi[1] {
                        for i in leaf.cell_lo[0]..leaf.cell_hi[0] {
                            let idx = i as usize
                                + (dims[0] - 1) * (j as usize + (dims[1] - 1) * k as usize);
                            count[idx] += 1;
                        }
                    }
                }
            }
            assert!(count.iter().all(|&c| c == 1), "dims {dims:?} leaf {l}");
            assert_eq!(lay.leaves().len(), lay.grid().iter().product::<usize>());
        }
    }

    #[test]
    fn subtrees_are_contiguous_leaf_ranges() {
        let lay = Layout::new([100, 70, 40], 8);
        for (id, n) in lay.nodes().iter().enumerate() {
            if n.is_leaf() {
                assert_eq!(n.leaf_end, n.leaf_start + 1);
                continue;
            }
            let mut expect = n.leaf_start;
            for (_, c) in lay.children(id) {
                assert_eq!(lay.nodes()[c].leaf_start, expect);
                expect = lay.nodes()[c].leaf_end;
            }
            assert_eq!(expect, n.leaf_end);
        }
        for (id, leaf) in lay.leaves().iter().enumerate() {
            assert_eq!(lay.leaf_at(leaf.grid.map(|g| g as usize)), id);
        }
    }

    #[test]
    fn box_query_matches_brute_force() {
        let lay = Layout::new([61, 45, 30], 8);
        let (lo, hi) = ([10, 3, 7], [33, 20, 9]);
        let got = lay.leaves_in_box(lo, hi);
        let want: Vec<usize> = (0..lay.leaves().len())
            .filter(|&i| {
                let l = lay.leaf(i);
                (0..3).all(|a| (l.cell_lo[a] as usize) < hi[a] && lo[a] < l.cell_hi[a] as usize)
            })
            .collect();
        assert_eq!(got, want);
    }

    #[test]
    fn front_to_back_never_puts_an_occluder_later() {
        // Leaf A must come before leaf B whenever A is adjacent to B on the side rays enter from.
        let lay = Layout::new([50, 40, 30], 8);
        for dir in [
            [0.3, -0.5, 0.8],
            [-1.0, 0.0, 0.0],
            [0.2, 0.9, -0.4],
            [0.0, 0.0, 1.0],
        ] {
            let order = lay.leaves_front_to_back(dir);
            assert_eq!(order.len(), lay.leaves().len());
            let mut pos = vec![0usize; order.len()];
            for (p, &id) in order.iter().enumerate() {
                pos[id] = p;
            }
            for (id, leaf) in lay.leaves().iter().enumerate() {
                for a in 0..3 {
                    let mut g = leaf.grid.map(|v| v as usize);
                    if dir[a] == 0.0 || g[a] + 1 >= lay.grid()[a] {
                        continue;
                    }
                    g[a] += 1;
                    let next = lay.leaf_at(g);
                    if dir[a] > 0.0 {
                        assert!(pos[id] < pos[next]);
                    } else {
                        assert!(pos[id] > pos[next]);
                    }
                }
            }
        }
    }
}
