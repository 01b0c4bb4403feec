//! A colour legend drawn into the image: a vertical bar of the transfer function's colours
//! along the right edge with three value labels (bottom, middle, top), written with a tiny
//! built-in 5x7 bitmap font (digits, `.`, `-`, `e`).

use crate::image_out::Image;
use crate::transfer::TransferFunction;

/// 5x7 glyphs, one byte per row (bit 4 is the left column).
const GLYPHS: &[(char, [u8; 7])] = &[
    ('0', [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E]),
    ('1', [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E]),
    ('2', [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F]),
    ('3', [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E]),
    ('4', [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02]),
    ('5', [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E]),
    ('6', [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E]),
    ('7', [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08]),
    ('8', [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E]),
    ('9', [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C]),
    ('.', [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C]),
    ('-', [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00]),
    ('e', [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E]),
];

/// The 5x7 glyph of `c` (blank for characters the font lacks).
pub fn glyph(c: char) -> [u8; 7] {
    GLYPHS.iter().find(|g| g.0 == c).map_or([0; 7], |g| g.1)
}

/// A short label for value `v`: whole numbers for large values, two decimals for small ones,
/// `1.5e5` style beyond.
pub fn format_label(v: f64) -> String {
    let a = v.abs();
    if a >= 1e5 || (a > 0.0 && a < 1e-2) {
        format!("{v:.1e}")
    } else if a >= 100.0 || v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

/// Sets pixel (x, y) to the opaque colour `rgb` if it is inside the image.
fn put(img: &mut Image, x: i64, y: i64, rgb: [f64; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width && (y as u32) < img.height {
        let i = y as usize * img.width as usize + x as usize;
        img.pixels[i] = [rgb[0] as f32, rgb[1] as f32, rgb[2] as f32, 1.0];
    }
}

/// Draws `text` with its top-left corner at (x, y), each font pixel `scale` pixels wide, white
/// on a black box one font pixel larger all round.
fn draw_text(img: &mut Image, text: &str, x: i64, y: i64, scale: i64) {
    let w = text.chars().count() as i64 * 6 * scale + scale;
    for yy in y - scale..y + 8 * scale {
        for xx in x - scale..x + w {
            put(img, xx, yy, [0.0; 3]);
        }
    }
    for (n, c) in text.chars().enumerate() {
        let g = glyph(c);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) != 0 {
                    let (px, py) = (x + (n as i64 * 6 + col) * scale, y + row as i64 * scale);
                    for dy in 0..scale {
                        for dx in 0..scale {
                            put(img, px + dx, py + dy, [1.0; 3]);
                        }
                    }
                }
            }
        }
    }
}

/// Draws the legend of `tf` over the values `range` (lowest at the bottom) into `img`.
pub fn draw_legend(img: &mut Image, tf: &TransferFunction, range: (f64, f64)) {
    let (lo, hi) = crate::presets::widen(range);
    let (w, h) = (img.width as i64, img.height as i64);
    let scale = (h / 240).max(1);
    let bar_w = (w / 40).max(6);
    let top = h / 10;
    let bottom = h - h / 10;
    if bottom - top < 8 * scale || w < bar_w + 8 {
        return; // too small an image for a legend
    }
    let right = w - 4 * scale - 2;
    let left = right - bar_w;
    for y in top..=bottom {
        let t = (bottom - y) as f64 / (bottom - top) as f64;
        let (rgb, _) = tf.eval(lo + (hi - lo) * t);
        for x in left..right {
            put(img, x, y, rgb);
        }
    }
    for (t, y) in [(1.0, top), (0.5, (top + bottom) / 2), (0.0, bottom)] {
        let label = format_label(lo + (hi - lo) * t);
        let text_w = label.len() as i64 * 6 * scale;
        draw_text(img, &label, left - text_w - 3 * scale, y - 3 * scale, scale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::ControlPoint;

    #[test]
    fn labels_are_short_and_drawable() {
        assert_eq!(format_label(-1024.0), "-1024");
        assert_eq!(format_label(0.5), "0.50");
        assert_eq!(format_label(3071.4), "3071");
        assert_eq!(format_label(150000.0), "1.5e5");
        assert_eq!(format_label(0.001), "1.0e-3");
        for c in "0123456789.-e".chars() {
            assert!(glyph(c).iter().any(|&r| r != 0), "{c}");
        }
        assert_eq!(glyph('x'), [0; 7]);
    }

    #[test]
    fn the_bar_shows_the_colours_and_the_labels_are_white() {
        let tf = TransferFunction::new(vec![
            ControlPoint {
                v: 0.0,
                rgb: [1.0, 0.0, 0.0],
                tau: 1.0,
            },
            ControlPoint {
                v: 10.0,
                rgb: [0.0, 0.0, 1.0],
                tau: 1.0,
            },
        ])
        .unwrap();
        let mut img = Image::new(200, 240);
        draw_legend(&mut img, &tf, (0.0, 10.0));
        // Right edge bar: blue at the top row of the bar, red at the bottom.
        let x = 200 - 4 - 2 - 3;
        assert_eq!(img.get(x, 24), [0.0, 0.0, 1.0, 1.0]);
        assert_eq!(img.get(x, 216), [1.0, 0.0, 0.0, 1.0]);
        let white = img.pixels.iter().filter(|p| **p == [1.0; 4]).count();
        assert!(white > 20, "{white}");
        // The left part of the image is untouched.
        assert_eq!(img.get(10, 120), [0.0; 4]);
        // An image too small for a legend is left alone.
        let mut tiny = Image::new(4, 4);
        draw_legend(&mut tiny, &tf, (0.0, 10.0));
        assert!(tiny.pixels.iter().all(|p| *p == [0.0; 4]));
    }
}
