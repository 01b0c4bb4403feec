//! Reading images the binary wrote (EXR, PNG) as RGBA f32, and the one measure the tests
//! compare images by: the largest absolute difference of any channel of any pixel (in
//! process, `Image::max_abs_diff` of the renderer's own images).

use std::path::Path;

/// An image as read back: RGBA f32 rows, top row first.
pub struct Picture {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `4 * width * height` channels, RGBA per pixel, rows top to bottom.
    pub rgba: Vec<f32>,
}

impl Picture {
    /// The alpha of pixel (x, y).
    pub fn alpha(&self, x: usize, y: usize) -> f32 {
        self.rgba[(y * self.width + x) * 4 + 3]
    }

    /// How many pixels have `keep(alpha)`.
    pub fn count_alpha(&self, keep: impl Fn(f32) -> bool) -> usize {
        self.rgba.chunks(4).filter(|p| keep(p[3])).count()
    }
}

/// The image at `path` (any format the `image` crate reads: EXR, PNG) as RGBA f32.
pub fn read_image(path: &Path) -> Picture {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_rgba32f();
    Picture {
        width: img.width() as usize,
        height: img.height() as usize,
        rgba: img.into_raw(),
    }
}

/// The largest absolute difference between two channel lists of the same length.
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "the images differ in size");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max)
}
