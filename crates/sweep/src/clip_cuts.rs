//! [`CutSegment`] for every segment function: the entry at a clip plane's depth on the
//! segment's own field model. The end-value integrators (`average`, `linear`, `exact`, and
//! the modes over them) model the field as linear between the two face values, so the cut
//! value is interpolated linearly (and a classified entry re-evaluates the transfer function
//! there, a shaded one interpolates its shade as the shaded integrators do). `trilinear`
//! models it by the true trilinear field, so its cut is the trilinear field (and, shaded, the
//! shading of its trilinear gradient) at the cut, in the cell containing the segment's
//! midpoint, as at its other cuts ([`crate::segments::fill_cuts`]).

use crate::camera::View;
use crate::classified::{ClassifiedSegments, TfEntry};
use crate::clip::{cut_weight, lerp_entry, CutSegment};
use crate::integrate::{EndValueIntegrator, Tint};
use crate::lists::Entry;
use crate::modes::{ModeLinear, ModeTrilinear};
use crate::segments::{EndValuesOf, FieldCuts, LeafSamples, TrilinearCuts};
use crate::shading::{Shade, ShadedEntry, ShadedTrilinearCuts};
use glam::DVec3;

/// The grid position of depth `t` on pixel `(px, py)`'s ray and the leaf cell containing the
/// midpoint of the segment from depth `front` to `back`.
#[inline]
fn cut_point(
    view: &View,
    samples: &LeafSamples,
    (px, py): (u32, u32),
    front: f64,
    back: f64,
    t: f64,
) -> (DVec3, [u32; 3]) {
    let (o, d) = view.grid_ray(px, py);
    (o + d * t, samples.cell_of(o + d * (0.5 * (front + back))))
}

impl<I: EndValueIntegrator> CutSegment<Entry> for EndValuesOf<'_, I> {
    #[inline]
    fn cut(&mut self, _px: u32, _py: u32, front: Entry, back: Entry, t: f64) -> Entry {
        lerp_entry(front, back, t)
    }
}

impl CutSegment<Entry> for ModeLinear {
    #[inline]
    fn cut(&mut self, _px: u32, _py: u32, front: Entry, back: Entry, t: f64) -> Entry {
        lerp_entry(front, back, t)
    }
}

impl FieldCuts<'_> {
    /// The entry at depth `t` of the segment `front`..`back` of pixel `(px, py)`: the true
    /// trilinear field there, in the cell containing the segment's midpoint.
    fn cut(&self, px: u32, py: u32, front: Entry, back: Entry, t: f64) -> Entry {
        let (g, cell) = cut_point(
            self.view,
            &self.samples,
            (px, py),
            front.depth,
            back.depth,
            t,
        );
        Entry {
            depth: t,
            value: self.samples.trilinear(g, cell),
        }
    }
}

impl CutSegment<Entry> for TrilinearCuts<'_> {
    fn cut(&mut self, px: u32, py: u32, front: Entry, back: Entry, t: f64) -> Entry {
        self.cuts.cut(px, py, front, back, t)
    }
}

impl CutSegment<Entry> for ModeTrilinear<'_> {
    fn cut(&mut self, px: u32, py: u32, front: Entry, back: Entry, t: f64) -> Entry {
        self.cuts.cut(px, py, front, back, t)
    }
}

impl<I: EndValueIntegrator> CutSegment<TfEntry> for ClassifiedSegments<'_, I> {
    #[inline]
    fn cut(&mut self, _px: u32, _py: u32, front: TfEntry, back: TfEntry, t: f64) -> TfEntry {
        let w = cut_weight(front.depth, back.depth, t);
        let value = front.value + w * (back.value - front.value);
        let (rgb, tau) = self.tf.eval(value);
        TfEntry {
            depth: t,
            value,
            rgb,
            tau,
            hi: self.tf.upper_index(value) as u32,
        }
    }
}

impl<I: EndValueIntegrator> CutSegment<ShadedEntry> for EndValuesOf<'_, I> {
    #[inline]
    fn cut(
        &mut self,
        _px: u32,
        _py: u32,
        front: ShadedEntry,
        back: ShadedEntry,
        t: f64,
    ) -> ShadedEntry {
        let w = cut_weight(front.entry.depth, back.entry.depth, t);
        ShadedEntry {
            entry: lerp_entry(front.entry, back.entry, t),
            shade: <Shade as Tint>::lerp(front.shade, back.shade, w),
        }
    }
}

impl CutSegment<ShadedEntry> for ShadedTrilinearCuts<'_> {
    fn cut(
        &mut self,
        px: u32,
        py: u32,
        front: ShadedEntry,
        back: ShadedEntry,
        t: f64,
    ) -> ShadedEntry {
        let (f, b) = (front.entry.depth, back.entry.depth);
        let (g, cell) = cut_point(self.view, &self.samples, (px, py), f, b, t);
        ShadedEntry {
            entry: Entry {
                depth: t,
                value: self.samples.trilinear(g, cell),
            },
            shade: self.model.shade(self.gradients.trilinear(g, cell)),
        }
    }
}
