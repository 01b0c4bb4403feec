//! Per-pixel intersection lists with early compositing (ZSweep's target-z idea).
//!
//! Every covered pixel keeps its pending face crossings `(depth, value)` sorted by depth.
//! Faces arrive in sweep order, so once the sweep plane is at depth `z` no later crossing can
//! be nearer than `z`: every segment between consecutive entries whose back entry is at depth
//! `<= z` is final. Those segments are integrated and composited front to back (premultiplied
//! `over`, in f64) the next time the pixel is touched, and all the rest when the leaf ends,
//! which keeps the lists a few entries long.
//!
//! The entry type is generic ([`ListEntry`]): plain crossings are [`Entry`]; an effect that
//! needs more per crossing (shading, [`crate::shading::ShadedEntry`]) brings its own type,
//! so the plain lists carry no extra payload.

use crate::integrate::{over, Rgba};
use crate::raster::Rect;

/// One crossing of a pixel's ray with a face: view depth (world units) and scalar value.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Entry {
    /// View-space depth in world units.
    pub depth: f64,
    /// Scalar value of the face at the crossing.
    pub value: f64,
}

/// What a per-pixel list holds: a crossing with a view depth (and whatever else it carries).
pub trait ListEntry: Copy + Default {
    /// View-space depth in world units.
    fn depth(&self) -> f64;
    /// The same crossing moved to depth `depth`.
    fn with_depth(self, depth: f64) -> Self;
}

impl ListEntry for Entry {
    #[inline]
    fn depth(&self) -> f64 {
        self.depth
    }

    #[inline]
    fn with_depth(self, depth: f64) -> Self {
        Entry { depth, ..self }
    }
}

/// Makes the list entry of a rasterized crossing: [`PlainEntries`] or, for a shaded
/// render, [`crate::shading::ShadedEntries`] (chosen by type, no per-crossing branch).
pub trait MakeEntry<E> {
    /// Called once per face before its crossings, with its corners in the order
    /// (00, 10, 01, 11) of [`crate::sweep::Face::corners`].
    fn face(&mut self, corners: &[[u32; 3]; 4]);
    /// The entry at `depth` with face `value`, at face parameters `(u, v)`.
    fn entry(&self, depth: f64, value: f64, u: f64, v: f64) -> E;
}

/// Plain crossings `(depth, value)`: nothing per face, `u` and `v` unused.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlainEntries;

impl MakeEntry<Entry> for PlainEntries {
    #[inline]
    fn face(&mut self, _corners: &[[u32; 3]; 4]) {}

    #[inline]
    fn entry(&self, depth: f64, value: f64, _u: f64, _v: f64) -> Entry {
        Entry { depth, value }
    }
}

/// Integrates the ray segment of pixel `(px, py)` between two consecutive crossings.
pub trait SegmentFn<E = Entry> {
    /// Premultiplied colour and opacity of the segment from `front` to `back` alone.
    fn segment(&mut self, px: u32, py: u32, front: E, back: E) -> Rgba;

    /// Adds the segment to the pixel's accumulated `acc` and says whether it was integrated:
    /// by default composited behind with `over`, unless `acc` is already opaque. (A render
    /// mode, [`crate::modes`], combines its states here instead.)
    #[inline(always)]
    fn accumulate(&mut self, px: u32, py: u32, front: E, back: E, acc: &mut Rgba) -> bool {
        if acc[3] < 1.0 {
            over(acc, self.segment(px, py, front, back));
            true
        } else {
            false
        }
    }
}

/// The lists and the composited colour of every pixel of one rectangle.
#[derive(Debug)]
pub struct PixelLists<E = Entry> {
    rect: Rect,
    cap: usize,
    len: Vec<u32>,
    entries: Vec<E>,
    accum: Vec<Rgba>,
    /// Longest list seen (entries pending in one pixel).
    pub longest: usize,
    /// Segments integrated.
    pub segments: u64,
}

/// Entries per list at first (lists grow by doubling; on fine grids they hold about 3).
const INITIAL_CAP: usize = 4;

impl<E> Default for PixelLists<E> {
    fn default() -> Self {
        PixelLists {
            rect: Rect::default(),
            cap: 0,
            len: Vec::new(),
            entries: Vec::new(),
            accum: Vec::new(),
            longest: 0,
            segments: 0,
        }
    }
}

impl<E: ListEntry> PixelLists<E> {
    /// Clears every list and the composited colours, for the pixels of `rect`.
    pub fn reset(&mut self, rect: Rect) {
        let n = (rect.width() as usize) * (rect.height() as usize);
        self.rect = rect;
        if self.cap == 0 {
            self.cap = INITIAL_CAP;
        }
        self.len.clear();
        self.len.resize(n, 0);
        self.entries.clear();
        self.entries.resize(n * self.cap, E::default());
        self.accum.clear();
        self.accum.resize(n, [0.0; 4]);
    }

    /// [`PixelLists::reset`] for a user of the colours alone (the traversal engine): the
    /// lists get no room, so inserting into them is an error.
    pub fn reset_colors(&mut self, rect: Rect) {
        let n = (rect.width() as usize) * (rect.height() as usize);
        self.rect = rect;
        self.len.clear();
        self.len.resize(n, 0);
        self.entries.clear();
        self.accum.clear();
        self.accum.resize(n, [0.0; 4]);
    }

    /// The rectangle these lists cover.
    pub fn rect(&self) -> Rect {
        self.rect
    }

    /// The composited premultiplied RGBA of every pixel, rows top to bottom.
    pub fn colors(&self) -> &[Rgba] {
        &self.accum
    }

    /// The composited colours, for compositing more in behind (e.g. from earlier leaves).
    pub fn colors_mut(&mut self) -> &mut [Rgba] {
        &mut self.accum
    }

    /// Whether every pixel of the rectangle has alpha at least `opaque`, scanning on from
    /// pixel `*from` (those before it are known to have it) and leaving `*from` at the first
    /// that has not. Alphas only grow while a tile is walked, so over a whole walk the scans
    /// read each pixel about once, however many leaves there are.
    pub fn opaque_from(&self, from: &mut usize, opaque: f64) -> bool {
        while *from < self.accum.len() && self.accum[*from][3] >= opaque {
            *from += 1;
        }
        *from == self.accum.len()
    }

    #[inline]
    fn index(&self, px: u32, py: u32) -> usize {
        (py - self.rect.y0) as usize * self.rect.width() as usize + (px - self.rect.x0) as usize
    }

    /// Composites the segments of pixel `p` from its list's front up to entry `k` and drops
    /// the entries before `k` (entry `k` stays as the front of the next segment).
    #[inline]
    fn composite_front(
        &mut self,
        p: usize,
        k: usize,
        px: u32,
        py: u32,
        seg: &mut impl SegmentFn<E>,
    ) {
        let base = p * self.cap;
        let n = self.len[p] as usize;
        let mut acc = self.accum[p];
        for i in 0..k {
            let (front, back) = (self.entries[base + i], self.entries[base + i + 1]);
            if seg.accumulate(px, py, front, back, &mut acc) {
                self.segments += 1;
            }
        }
        self.accum[p] = acc;
        // Lists are a few entries long: an element loop beats a memmove call.
        let list = &mut self.entries[base..base + n];
        for i in k..n {
            list[i - k] = list[i];
        }
        self.len[p] = (n - k) as u32;
    }

    /// Adds the crossing `entry` to pixel `(px, py)` (inside the rectangle) while the sweep
    /// is at depth `sweep_depth`: first composites the pixel's final segments, then inserts.
    #[inline]
    pub fn insert(
        &mut self,
        px: u32,
        py: u32,
        entry: E,
        sweep_depth: f64,
        seg: &mut impl SegmentFn<E>,
    ) {
        let p = self.index(px, py);
        let base = p * self.cap;
        let mut n = self.len[p] as usize;
        // Final segments: those whose back entry is no deeper than the sweep plane.
        let mut k = 0;
        while k + 1 < n && self.entries[base + k + 1].depth() <= sweep_depth {
            k += 1;
        }
        if k > 0 {
            self.composite_front(p, k, px, py, seg);
            n -= k;
        }
        if n == self.cap {
            self.grow();
            return self.insert(px, py, entry, sweep_depth, seg);
        }
        // A crossing is never nearer than the sweep plane (its face's nearest vertex); the
        // clamp only removes rounding, so that no entry lands before a composited one.
        let entry = entry.with_depth(entry.depth().max(sweep_depth));
        // Insertion from the back: shift the deeper entries up by one (usually none).
        let list = &mut self.entries[base..base + n + 1];
        let mut pos = n;
        while pos > 0 && list[pos - 1].depth() > entry.depth() {
            list[pos] = list[pos - 1];
            pos -= 1;
        }
        list[pos] = entry;
        self.len[p] = (n + 1) as u32;
        self.longest = self.longest.max(n + 1);
    }

    /// Doubles the capacity of every list (rare: lists are short).
    fn grow(&mut self) {
        let new_cap = self.cap * 2;
        let mut entries = vec![E::default(); self.len.len() * new_cap];
        for (p, &n) in self.len.iter().enumerate() {
            let n = n as usize;
            entries[p * new_cap..p * new_cap + n]
                .copy_from_slice(&self.entries[p * self.cap..p * self.cap + n]);
        }
        self.entries = entries;
        self.cap = new_cap;
    }

    /// Composites every pending segment of every pixel and empties the lists (end of a leaf:
    /// segments never span two leaves).
    pub fn flush_all(&mut self, seg: &mut impl SegmentFn<E>) {
        let w = self.rect.width() as usize;
        for p in 0..self.len.len() {
            let n = self.len[p] as usize;
            if n >= 2 {
                let (px, py) = (self.rect.x0 + (p % w) as u32, self.rect.y0 + (p / w) as u32);
                self.composite_front(p, n - 1, px, py, seg);
            }
            self.len[p] = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records the segments it is asked for; alpha = length / 100 so compositing is visible.
    struct Recorder(Vec<(u32, u32, f64, f64)>);

    impl SegmentFn for Recorder {
        fn segment(&mut self, px: u32, py: u32, f: Entry, b: Entry) -> Rgba {
            self.0.push((px, py, f.depth, b.depth));
            let a = (b.depth - f.depth) / 100.0;
            [a * f.value, 0.0, 0.0, a]
        }
    }

    fn e(depth: f64) -> Entry {
        Entry { depth, value: 1.0 }
    }

    #[test]
    fn segments_come_out_in_depth_order_and_only_when_final() {
        let mut lists = PixelLists::default();
        lists.reset(Rect {
            x0: 2,
            y0: 3,
            x1: 5,
            y1: 5,
        });
        let mut rec = Recorder(Vec::new());
        // Sweep at 1: entries 1, 3, 2 arrive (unsorted beyond the plane).
        lists.insert(4, 4, e(1.0), 1.0, &mut rec);
        lists.insert(4, 4, e(3.0), 1.0, &mut rec);
        lists.insert(4, 4, e(2.0), 1.0, &mut rec);
        assert!(rec.0.is_empty(), "nothing is final at depth 1");
        // Sweep at 2.5: segment 1-2 is final, 2-3 is not.
        lists.insert(4, 4, e(2.7), 2.5, &mut rec);
        assert_eq!(rec.0, vec![(4, 4, 1.0, 2.0)]);
        lists.flush_all(&mut rec);
        assert_eq!(
            rec.0,
            vec![(4, 4, 1.0, 2.0), (4, 4, 2.0, 2.7), (4, 4, 2.7, 3.0)]
        );
        // over of alphas 0.01, 0.007, 0.003.
        let mut want = [0.0; 4];
        for a in [0.01, 0.007, 0.003] {
            over(&mut want, [a, 0.0, 0.0, a]);
        }
        let got = lists.colors()[lists.index(4, 4)];
        assert!((got[3] - want[3]).abs() < 1e-15 && (got[0] - want[0]).abs() < 1e-15);
        assert_eq!(lists.segments, 3);
        assert_eq!(lists.longest, 3);
        // Other pixels untouched.
        assert_eq!(lists.colors()[0], [0.0; 4]);
    }

    #[test]
    fn long_lists_grow_and_stay_sorted() {
        let mut lists = PixelLists::default();
        lists.reset(Rect {
            x0: 0,
            y0: 0,
            x1: 2,
            y1: 1,
        });
        let mut rec = Recorder(Vec::new());
        let depths: Vec<f64> = (0..40).map(|i| ((i * 17) % 40) as f64).collect();
        for &d in &depths {
            lists.insert(1, 0, e(d), -1.0, &mut rec);
            lists.insert(0, 0, e(d), -1.0, &mut rec);
        }
        assert_eq!(lists.longest, 40);
        lists.flush_all(&mut rec);
        let px1: Vec<(f64, f64)> = rec
            .0
            .iter()
            .filter(|s| s.0 == 1)
            .map(|s| (s.2, s.3))
            .collect();
        let want: Vec<(f64, f64)> = (0..39).map(|i| (i as f64, i as f64 + 1.0)).collect();
        assert_eq!(px1, want);
    }

    #[test]
    fn entries_nearer_than_the_plane_are_clamped_to_it() {
        let mut lists = PixelLists::default();
        lists.reset(Rect {
            x0: 0,
            y0: 0,
            x1: 1,
            y1: 1,
        });
        let mut rec = Recorder(Vec::new());
        lists.insert(0, 0, e(1.0), 1.0, &mut rec);
        lists.insert(0, 0, e(2.0), 2.0, &mut rec);
        // Rounding put this one a hair in front of the plane at 3 (behind 2, composited).
        lists.insert(0, 0, e(3.0), 3.0, &mut rec);
        lists.insert(0, 0, e(3.0 - 1e-15), 3.0, &mut rec);
        lists.flush_all(&mut rec);
        // Segments never overlap: each starts where (or behind where) the previous one ended.
        assert!(rec.0.windows(2).all(|w| w[1].2 >= w[0].3), "{:?}", rec.0);
        assert!(rec.0.iter().all(|s| s.3 >= s.2));
    }
}
