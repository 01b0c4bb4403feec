//! Combines result pieces into one rectangle of the image: tiles are placed, leaf-group partial
//! images are composited front to back strictly in visibility order, buffering early arrivals.

use crate::pixel_bytes::{pixel, PIXEL_BYTES};
use crate::protocol::PixelRect;
use crate::result_wire::WirePixels;
use crate::schedule::Schedule;
use przsweep_sweep::integrate::over;
use przsweep_sweep::modes::RenderMode;
use std::collections::{BTreeMap, HashMap};

/// Composites the pieces of every work item that fall inside one rectangle (a region, or the
/// whole image), expecting exactly one piece (possibly empty) per item.
pub(crate) struct RegionCompositor<'a> {
    target: PixelRect,
    schedule: Schedule,
    mode: RenderMode,
    slot_of: &'a HashMap<u32, usize>,
    received: Vec<bool>,
    n_received: usize,
    next_slot: usize,
    /// Pieces that came before the ones in front of them: by first slot, with the slot
    /// after their last.
    early: BTreeMap<usize, (Piece, usize)>,
}

/// A piece's pixels: decoded, or still in the frame they came in (result_wire.rs).
enum Piece {
    /// Decoded pixels.
    Pixels(PixelRect),
    /// A result's pixels in its frame.
    Wire(WirePixels),
}

impl Piece {
    /// Its rectangle: x0, y0, width, height.
    fn rect(&self) -> (u32, u32, u32, u32) {
        match self {
            Piece::Pixels(p) => (p.x0, p.y0, p.width, p.height),
            Piece::Wire(p) => (p.x0, p.y0, p.width, p.height),
        }
    }
}

impl<'a> RegionCompositor<'a> {
    /// A transparent `width x height` target at (x0, y0), for the items of `slot_of`. Its
    /// pixels are allocated when the first piece is applied, unless that piece is the whole
    /// target and can be taken as it is (a one-rank job's one item): then the image is held
    /// once, not twice.
    pub fn new(
        rect: (u32, u32, u32, u32),
        schedule: Schedule,
        slot_of: &'a HashMap<u32, usize>,
    ) -> Self {
        let (x0, y0, width, height) = rect;
        let target = PixelRect {
            x0,
            y0,
            width,
            height,
            rgba: Vec::new(),
        };
        RegionCompositor {
            target,
            schedule,
            mode: RenderMode::Composite,
            slot_of,
            received: vec![false; slot_of.len()],
            n_received: 0,
            next_slot: 0,
            early: BTreeMap::new(),
        }
    }

    /// The same compositor combining leaf-group pieces under render `mode` (default
    /// compositing): a per-ray statistic combines in any order ([`RenderMode::combine`]).
    pub fn with_mode(mut self, mode: RenderMode) -> Self {
        self.mode = mode;
        self
    }

    /// Takes the piece of item `item_id`; checks that it is expected and fits the target.
    pub fn accept(&mut self, item_id: u32, piece: PixelRect) -> Result<(), String> {
        self.accept_run(&[item_id], piece)
    }

    /// Takes the piece of the items `ids`: one item, or a run of leaf groups consecutive in
    /// visibility order (run.rs), front to back; checks that they are expected and that the
    /// piece fits the target.
    pub fn accept_run(&mut self, ids: &[u32], piece: PixelRect) -> Result<(), String> {
        if piece.rgba.len() as u64 != u64::from(piece.width) * u64::from(piece.height) {
            let id = ids.first().copied().unwrap_or_default();
            return Err(format!(
                "result for work item {id} has the wrong number of pixels"
            ));
        }
        self.accept_piece(ids, Piece::Pixels(piece))
    }

    /// [`RegionCompositor::accept_run`] for pixels left in the frame they came in: they are
    /// composited from there (a piece that has to wait keeps its frame until then).
    pub fn accept_wire(&mut self, ids: &[u32], piece: WirePixels) -> Result<(), String> {
        self.accept_piece(ids, Piece::Wire(piece))
    }

    /// Takes a piece whose pixel count is checked already.
    fn accept_piece(&mut self, ids: &[u32], piece: Piece) -> Result<(), String> {
        let Some(&item_id) = ids.first() else {
            return Err("result for no work item".into());
        };
        let mut slots = Vec::with_capacity(ids.len());
        for &id in ids {
            let slot = *self
                .slot_of
                .get(&id)
                .ok_or_else(|| format!("result for unknown work item {id}"))?;
            if self.received[slot] {
                return Err(format!("second result for work item {id}"));
            }
            slots.push(slot);
        }
        // Consecutive slots are distinct, so an id named twice in one run is refused here.
        let consecutive = slots.windows(2).all(|w| w[1] == w[0] + 1);
        if ids.len() > 1 && (self.schedule == Schedule::Tiles || !consecutive) {
            return Err(format!(
                "one result for work items {ids:?}, which are not consecutive leaf groups"
            ));
        }
        for &slot in &slots {
            self.received[slot] = true;
        }
        self.n_received += slots.len();
        let (first_slot, end_slot) = (slots[0], slots[slots.len() - 1] + 1);
        let (x0, y0, width, height) = piece.rect();
        let t = &self.target;
        let inside = width == 0
            || height == 0
            || (x0 >= t.x0
                && y0 >= t.y0
                && u64::from(x0) + u64::from(width) <= u64::from(t.x0) + u64::from(t.width)
                && u64::from(y0) + u64::from(height) <= u64::from(t.y0) + u64::from(t.height));
        if !inside {
            return Err(format!(
                "result for work item {item_id} ({width}x{height} at {x0},{y0}) lies outside the {}x{} area at {},{}",
                t.width, t.height, t.x0, t.y0
            ));
        }
        match (self.schedule, piece) {
            // A tile that is the whole target (a one-rank job's one item) is taken, not
            // copied: tiles do not overlap, so it is the only one.
            (Schedule::Tiles, Piece::Pixels(p)) if self.covers(&p) => self.target.rgba = p.rgba,
            (Schedule::Tiles, piece) => self.apply(&piece),
            (Schedule::Leaves, piece) => {
                // A piece that waits for the ones in front keeps its frame (no larger than
                // its decoded pixels).
                self.early.insert(first_slot, (piece, end_slot));
                while let Some((next, end)) = self.early.remove(&self.next_slot) {
                    // The first piece `over` a transparent target is that piece (1 - 0 = 1,
                    // 0 + 1 s = s), so a whole first piece is taken as it is.
                    match next {
                        Piece::Pixels(p)
                            if self.covers(&p)
                                && self.target.rgba.is_empty()
                                && self.mode.is_composite() =>
                        {
                            self.target.rgba = p.rgba
                        }
                        next => self.apply(&next),
                    }
                    self.next_slot = end;
                }
            }
        }
        Ok(())
    }

    /// Allocates the target's pixels now (transparent) rather than at the first piece, so
    /// that their first writes are not paid at the end of a job, when the last pieces come.
    pub fn prepare(&mut self) {
        self.pixels();
    }

    /// Whether `piece` is exactly the target's rectangle.
    fn covers(&self, piece: &PixelRect) -> bool {
        let t = &self.target;
        (piece.x0, piece.y0, piece.width, piece.height) == (t.x0, t.y0, t.width, t.height)
    }

    /// The target's pixels, transparent until the first piece (allocated on first use).
    fn pixels(&mut self) -> &mut Vec<[f32; 4]> {
        let len = self.target.width as usize * self.target.height as usize;
        if self.target.rgba.len() != len {
            self.target.rgba = przsweep_sweep::prefault::written_vec([0.0; 4], len);
        }
        &mut self.target.rgba
    }

    /// True once every item's piece has arrived and been applied.
    pub fn is_complete(&self) -> bool {
        self.n_received == self.received.len() && self.early.is_empty()
    }

    /// The composited target.
    pub fn into_pixels(mut self) -> PixelRect {
        self.pixels();
        self.target
    }

    fn apply(&mut self, piece: &Piece) {
        let (tw, tx0, ty0) = (self.target.width as usize, self.target.x0, self.target.y0);
        let (schedule, mode) = (self.schedule, self.mode);
        let (x0, y0, width, height) = piece.rect();
        let w = width as usize;
        // One row of a piece in its frame at a time, copied out (its bytes need not be
        // aligned for f32): the compositing loop then runs on f32 pixels as for a decoded
        // piece (decoding each pixel inside it made it twice as slow).
        let mut row_pixels = match piece {
            Piece::Wire(_) => vec![[0.0f32; 4]; w],
            Piece::Pixels(_) => Vec::new(),
        };
        let target = self.pixels();
        for row in 0..height as usize {
            let ty = (y0 - ty0) as usize + row;
            let tx = (x0 - tx0) as usize;
            let dst = &mut target[ty * tw + tx..ty * tw + tx + w];
            let src = match piece {
                Piece::Pixels(p) => &p.rgba[row * w..(row + 1) * w],
                Piece::Wire(p) => {
                    let bytes = p.row(row);
                    if cfg!(target_endian = "little") {
                        bytemuck::cast_slice_mut::<[f32; 4], u8>(&mut row_pixels)
                            .copy_from_slice(bytes);
                    } else {
                        for (px, b) in row_pixels.iter_mut().zip(bytes.chunks_exact(PIXEL_BYTES)) {
                            *px = pixel(b);
                        }
                    }
                    &row_pixels[..]
                }
            };
            combine_row(schedule, mode, dst, src);
        }
    }
}

/// Combines one row of a piece's pixels into `dst`: placed (tiles), front-to-back `over` (in
/// f32, as the pieces are) or a per-ray statistic (leaf groups).
fn combine_row(schedule: Schedule, mode: RenderMode, dst: &mut [[f32; 4]], src: &[[f32; 4]]) {
    match schedule {
        Schedule::Tiles => dst.copy_from_slice(src),
        Schedule::Leaves if mode.is_composite() => {
            dst.iter_mut().zip(src).for_each(|(d, s)| over(d, *s))
        }
        Schedule::Leaves => dst
            .iter_mut()
            .zip(src)
            .for_each(|(d, s)| mode.combine_f32(d, s)),
    }
}

/// Copies `src` into `image` (row-major, `width` wide) at its position; `src` must fit.
pub(crate) fn place(image: &mut [[f32; 4]], width: u32, src: &PixelRect) {
    let (w, sw) = (width as usize, src.width as usize);
    for row in 0..src.height as usize {
        let start = (src.y0 as usize + row) * w + src.x0 as usize;
        image[start..start + sw].copy_from_slice(&src.rgba[row * sw..(row + 1) * sw]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solid(x0: u32, y0: u32, w: u32, h: u32, c: [f32; 4]) -> PixelRect {
        PixelRect {
            x0,
            y0,
            width: w,
            height: h,
            rgba: vec![c; (w * h) as usize],
        }
    }

    #[test]
    fn f32_pieces_composite_by_the_over_formula() {
        let mut acc = [0.2f32, 0.1, 0.0, 0.5];
        over(&mut acc, [0.4, 0.4, 0.8, 0.8]);
        // acc + (1 - 0.5) * src
        let expected = [0.4, 0.3, 0.4, 0.9];
        for c in 0..4 {
            assert!((acc[c] - expected[c]).abs() < 1e-6, "{acc:?}");
        }
    }

    #[test]
    fn leaves_are_composited_in_order_whatever_the_arrival_order() {
        // Three opaque-ish layers on one pixel; ids 7, 8, 9 have orders 0, 1, 2.
        let slot_of: HashMap<u32, usize> = [(7, 0), (8, 1), (9, 2)].into_iter().collect();
        let layers = [
            [0.5, 0.0, 0.0, 0.5],
            [0.0, 0.6, 0.0, 0.6],
            [0.0, 0.0, 0.9, 0.9],
        ];
        // Expected by hand: T = 1; red 0.5 (T 0.5); green 0.5*0.6 = 0.3 (T 0.2); blue 0.2*0.9 = 0.18.
        let expected = [0.5, 0.3, 0.18, 0.5 + 0.3 + 0.18];
        for arrival in [[7, 8, 9], [9, 8, 7], [8, 9, 7], [9, 7, 8]] {
            let mut c = RegionCompositor::new((0, 0, 1, 1), Schedule::Leaves, &slot_of);
            for id in arrival {
                assert!(!c.is_complete());
                c.accept(id, solid(0, 0, 1, 1, layers[(id - 7) as usize]))
                    .unwrap();
            }
            assert!(c.is_complete());
            let px = c.into_pixels().rgba[0];
            for ch in 0..4 {
                assert!((px[ch] - expected[ch]).abs() < 1e-6, "{arrival:?}: {px:?}");
            }
        }
    }

    #[test]
    fn pieces_in_their_frames_composite_as_decoded_ones_in_any_arrival_order() {
        let slot_of: HashMap<u32, usize> = [(7, 0), (8, 1), (9, 2)].into_iter().collect();
        let piece = |id: u32| {
            let (x0, y0, w, h) = (id - 7, 1, 3, 2);
            let rgba: Vec<[f32; 4]> = (0..w * h)
                .map(|i| {
                    [
                        0.1 * i as f32,
                        0.05 * id as f32,
                        0.3,
                        0.2 + 0.1 * (id - 7) as f32,
                    ]
                })
                .collect();
            PixelRect {
                x0,
                y0,
                width: w,
                height: h,
                rgba,
            }
        };
        let frame = |id: u32| {
            let p = piece(id);
            let message = crate::protocol::Message::Result {
                item_ids: vec![id],
                result: crate::protocol::ItemResult {
                    x0: p.x0,
                    y0: p.y0,
                    width: p.width,
                    height: p.height,
                    rgba: p.rgba,
                    counters: Default::default(),
                },
            };
            crate::result_wire::read_result(message.encode()).unwrap().1
        };
        for schedule in [Schedule::Leaves, Schedule::Tiles] {
            let slot_of = &slot_of;
            for arrival in [[7, 8, 9], [9, 8, 7], [8, 9, 7]] {
                let mut decoded = RegionCompositor::new((0, 0, 6, 4), schedule, slot_of);
                let mut wire = RegionCompositor::new((0, 0, 6, 4), schedule, slot_of);
                for id in arrival {
                    decoded.accept(id, piece(id)).unwrap();
                    wire.accept_wire(&[id], frame(id)).unwrap();
                }
                assert!(decoded.is_complete() && wire.is_complete());
                let bits = |c: RegionCompositor| -> Vec<u32> {
                    c.into_pixels()
                        .rgba
                        .iter()
                        .flatten()
                        .map(|v| v.to_bits())
                        .collect()
                };
                assert_eq!(bits(decoded), bits(wire), "{schedule:?} {arrival:?}");
            }
        }
        // A piece in its frame is checked like any other.
        let mut c = RegionCompositor::new((0, 0, 2, 2), Schedule::Leaves, &slot_of);
        let err = c.accept_wire(&[7], frame(7)).unwrap_err();
        assert!(err.contains("lies outside"), "{err}");
    }

    #[test]
    fn mode_pieces_combine_in_any_arrival_order() {
        let slot_of: HashMap<u32, usize> = [(7, 0), (8, 1), (9, 2)].into_iter().collect();
        // mip states [m, 0, 0, seen]; the unseen piece (value 9, seen 0) must not count.
        let pieces = [
            [3.0, 0.0, 0.0, 1.0],
            [9.0, 0.0, 0.0, 0.0],
            [5.0, 0.0, 0.0, 1.0],
        ];
        for arrival in [[7u32, 8, 9], [9, 8, 7], [8, 9, 7]] {
            let mut c = RegionCompositor::new((0, 0, 1, 1), Schedule::Leaves, &slot_of)
                .with_mode(RenderMode::Mip);
            for id in arrival {
                c.accept(id, solid(0, 0, 1, 1, pieces[(id - 7) as usize]))
                    .unwrap();
            }
            assert!(c.is_complete());
            assert_eq!(c.into_pixels().rgba[0], [5.0, 0.0, 0.0, 1.0], "{arrival:?}");
        }
    }

    #[test]
    fn tiles_are_placed_and_empty_pieces_count() {
        let slot_of: HashMap<u32, usize> = [(1, 0), (2, 1), (3, 2)].into_iter().collect();
        let mut c = RegionCompositor::new((0, 2, 3, 2), Schedule::Tiles, &slot_of);
        c.accept(2, solid(1, 3, 2, 1, [1.0; 4])).unwrap();
        c.accept(3, PixelRect::default()).unwrap();
        assert!(!c.is_complete());
        c.accept(1, solid(0, 2, 1, 1, [0.5; 4])).unwrap();
        assert!(c.is_complete());
        let px = c.into_pixels().rgba;
        assert_eq!(
            px,
            vec![[0.5; 4], [0.0; 4], [0.0; 4], [0.0; 4], [1.0; 4], [1.0; 4]]
        );
    }

    #[test]
    fn a_tile_of_the_whole_target_is_the_result() {
        let slot_of: HashMap<u32, usize> = [(7, 0)].into_iter().collect();
        let mut c = RegionCompositor::new((1, 2, 2, 3), Schedule::Tiles, &slot_of);
        let mut tile = solid(1, 2, 2, 3, [0.25; 4]);
        tile.rgba[4] = [0.75; 4];
        c.accept(7, tile.clone()).unwrap();
        assert!(c.is_complete());
        assert_eq!(c.into_pixels(), tile);
    }

    #[test]
    fn bad_pieces_are_errors() {
        let slot_of: HashMap<u32, usize> = [(1, 0)].into_iter().collect();
        let mut c = RegionCompositor::new((0, 2, 3, 2), Schedule::Leaves, &slot_of);
        assert!(c.accept(5, PixelRect::default()).is_err());
        assert!(c.accept(1, solid(0, 1, 1, 1, [0.0; 4])).is_err());
        let mut c = RegionCompositor::new((0, 2, 3, 2), Schedule::Leaves, &slot_of);
        assert!(c
            .accept(
                1,
                PixelRect {
                    x0: 0,
                    y0: 2,
                    width: 2,
                    height: 1,
                    rgba: vec![]
                }
            )
            .is_err());
        let mut c = RegionCompositor::new((0, 2, 3, 2), Schedule::Leaves, &slot_of);
        c.accept(1, solid(2, 3, 1, 1, [0.0; 4])).unwrap();
        assert!(c.accept(1, PixelRect::default()).is_err());
    }

    #[test]
    fn a_run_is_composited_once_in_its_place_and_bad_runs_are_errors() {
        // Four leaf groups, ids 10..13 in orders 0..3, on one pixel.
        let slot_of: HashMap<u32, usize> = (0..4).map(|k| (10 + k, k as usize)).collect();
        let layer = |a: f32| solid(0, 0, 1, 1, [a, 0.0, 0.0, a]);
        let mut c = RegionCompositor::new((0, 0, 1, 1), Schedule::Leaves, &slot_of);
        // The run of 11 and 12 comes first and waits for 10; 13 closes the image.
        c.accept_run(&[11, 12], layer(0.5)).unwrap();
        assert!(!c.is_complete());
        c.accept(10, layer(0.5)).unwrap();
        assert!(!c.is_complete());
        c.accept(13, layer(0.5)).unwrap();
        assert!(c.is_complete());
        // Three layers of alpha 0.5 front to back: 0.5 + 0.25 + 0.125.
        assert_eq!(c.into_pixels().rgba[0], [0.875, 0.0, 0.0, 0.875]);
        for bad in [
            vec![],
            vec![10, 12],
            vec![11, 10],
            vec![11, 11],
            vec![10, 99],
        ] {
            let mut c = RegionCompositor::new((0, 0, 1, 1), Schedule::Leaves, &slot_of);
            assert!(c.accept_run(&bad, layer(0.5)).is_err(), "{bad:?}");
        }
        // A group already in a run cannot come again, alone or in another run.
        let mut c = RegionCompositor::new((0, 0, 1, 1), Schedule::Leaves, &slot_of);
        c.accept_run(&[10, 11], layer(0.5)).unwrap();
        assert!(c.accept(11, layer(0.5)).is_err());
        assert!(c.accept_run(&[11, 12], layer(0.5)).is_err());
        // Tiles do not come in runs.
        let mut c = RegionCompositor::new((0, 0, 1, 1), Schedule::Tiles, &slot_of);
        assert!(c.accept_run(&[10, 11], layer(0.5)).is_err());
    }
}
