//! Counters of one render, for `--stats` and for the report.

use serde::Serialize;

/// What a render did: counted per thread and summed at the end (no atomics in hot loops).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RenderStats {
    /// Faces handed to the rasterizer (per tile in the tile schedule).
    pub faces_projected: u64,
    /// Ray-plane crossings found by the traversal engine (0 for the sweep).
    pub crossings: u64,
    /// Ray segments integrated and composited.
    pub segments: u64,
    /// The longest per-pixel intersection list seen.
    pub longest_list: u64,
    /// Leaves in the volume's layout.
    pub leaves_total: u64,
    /// Leaf loads (a leaf under several tiles is loaded once per tile).
    pub leaves_rendered: u64,
    /// Leaves skipped because the transfer function is zero on their value range.
    pub leaves_skipped_empty: u64,
    /// Leaf visits skipped because every pixel of the tile was already opaque.
    pub leaves_skipped_opaque: u64,
    /// Leaf visits skipped in a `mip` / `minip` render because no pixel of the tile under
    /// the leaf could change (its maximum already at least the leaf's largest value, or its
    /// minimum at most the smallest).
    pub leaves_skipped_mode: u64,
    /// Leaves never read because they lie entirely outside the clip region.
    pub leaves_clipped: u64,
    /// Gradient evaluations (shading; 0 until shading exists).
    pub gradient_evaluations: u64,
    /// Render wall time in seconds.
    pub seconds: f64,
}

impl RenderStats {
    /// Adds the counters of `other` (the longest list is the larger one; seconds are kept).
    pub fn merge(&mut self, other: &RenderStats) {
        self.faces_projected += other.faces_projected;
        self.crossings += other.crossings;
        self.segments += other.segments;
        self.longest_list = self.longest_list.max(other.longest_list);
        self.leaves_total += other.leaves_total;
        self.leaves_rendered += other.leaves_rendered;
        self.leaves_skipped_empty += other.leaves_skipped_empty;
        self.leaves_skipped_opaque += other.leaves_skipped_opaque;
        self.leaves_skipped_mode += other.leaves_skipped_mode;
        self.leaves_clipped += other.leaves_clipped;
        self.gradient_evaluations += other.gradient_evaluations;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_sums_counts_and_maxes_the_longest_list() {
        let mut a = RenderStats {
            faces_projected: 3,
            longest_list: 7,
            leaves_rendered: 1,
            ..Default::default()
        };
        let b = RenderStats {
            faces_projected: 4,
            longest_list: 5,
            leaves_rendered: 2,
            segments: 9,
            ..Default::default()
        };
        a.merge(&b);
        assert_eq!(
            (
                a.faces_projected,
                a.longest_list,
                a.leaves_rendered,
                a.segments
            ),
            (7, 7, 3, 9)
        );
    }
}
