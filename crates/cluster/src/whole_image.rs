//! The renderer of a one-rank render job: its one work item is the whole image, which the
//! render driver ([`przsweep_sweep::render::render`]) renders on all the rank's threads (tiles
//! in parallel, or the leaves pipeline), so that one rank is the single-process render: the
//! same image bit for bit, at the same speed.

use crate::protocol::{Counters, ItemResult, WorkItem};
use crate::WorkRenderer;
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::Error;
use przsweep_sweep::camera::View;
use przsweep_sweep::render::{render, RenderOptions};
use przsweep_sweep::transfer::TransferFunction;
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

/// The renderer of a one-rank job: its one item is the whole image, which the render driver
/// renders on all the rank's threads (tiles in parallel, or the leaves pipeline).
pub(crate) struct WholeImage<'a> {
    source: &'a dyn BrickSource,
    view: &'a View,
    tf: &'a TransferFunction,
    opts: RenderOptions,
    /// The driver's own error, kept for [`crate::RenderJobError::Render`].
    error: Mutex<Option<Error>>,
    /// The driver's leaves skipped as empty and clipped.
    planning: Mutex<(u64, u64)>,
}

impl<'a> WholeImage<'a> {
    /// The renderer of the whole image of `view` with the driver's `opts`.
    pub(crate) fn new(
        source: &'a dyn BrickSource,
        view: &'a View,
        tf: &'a TransferFunction,
        opts: RenderOptions,
    ) -> WholeImage<'a> {
        WholeImage {
            source,
            view,
            tf,
            opts,
            error: Mutex::new(None),
            planning: Mutex::new((0, 0)),
        }
    }

    /// The driver's own error, if its render failed.
    pub(crate) fn into_error(self) -> Option<Error> {
        self.error
            .into_inner()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// The leaves the driver skipped as empty and as clipped (zeros before it rendered).
    pub(crate) fn planning(&self) -> (u64, u64) {
        *self.planning.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl WorkRenderer for WholeImage<'_> {
    fn render(&self, item: &WorkItem) -> Result<ItemResult, String> {
        let (width, height) = (self.view.width, self.view.height);
        if *item
            != (WorkItem::Tile {
                id: item.id(),
                x0: 0,
                y0: 0,
                x1: width,
                y1: height,
            })
        {
            return Err(format!(
                "work item {} is not the whole {width}x{height} image",
                item.id()
            ));
        }
        let start = Instant::now();
        let (loaded0, bytes0) = (self.source.leaves_loaded(), self.source.bytes_read());
        let out = render(self.source, self.view, self.tf, &self.opts).map_err(|e| {
            let text = e.to_string();
            *self.error.lock().unwrap_or_else(PoisonError::into_inner) = Some(e);
            text
        })?;
        let st = &out.stats;
        *self.planning.lock().unwrap_or_else(PoisonError::into_inner) =
            (st.leaves_skipped_empty, st.leaves_clipped);
        let counters = Counters::of_render(
            st,
            self.source.leaves_loaded().saturating_sub(loaded0),
            self.source.bytes_read().saturating_sub(bytes0),
            start.elapsed().as_secs_f64(),
        );
        Ok(ItemResult {
            x0: 0,
            y0: 0,
            width,
            height,
            // Finished and clamped by the driver already; placed as they are.
            rgba: out.image.pixels,
            counters,
        })
    }
}
