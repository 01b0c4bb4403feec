//! The rendered image and how it is written (docs/model.md, "Images"): `.exr` as 32-bit float
//! premultiplied linear RGBA, `.png` as 8-bit RGB over the background. Files are written through
//! [`AtomicOutput`] (a temp file beside the target, renamed into place), so no partial output is
//! left.
//! [`PngOptions`] asks for a PNG with alpha (straight alpha: colour `L / alpha` where
//! `alpha > 0`, and 0 where the pixel is empty) and/or 16 bits per channel.

use image::{ImageBuffer, ImageFormat, Rgb, RgbImage, Rgba, Rgba32FImage};
use przsweep_octree::store::AtomicOutput;
use przsweep_octree::Error;
use std::io::{BufWriter, Write as _};
use std::path::Path;

/// A premultiplied linear RGBA image, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels, row-major from the top row.
    pub pixels: Vec<[f32; 4]>,
}

impl Image {
    /// A transparent image.
    pub fn new(width: u32, height: u32) -> Image {
        Image {
            width,
            height,
            pixels: vec![[0.0; 4]; width as usize * height as usize],
        }
    }

    /// The pixel at column `x`, row `y`.
    pub fn get(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Largest absolute per-channel difference to `other` (infinite if the sizes differ).
    pub fn max_abs_diff(&self, other: &Image) -> f64 {
        if self.width != other.width || self.height != other.height {
            return f64::INFINITY;
        }
        self.pixels
            .iter()
            .zip(&other.pixels)
            .flat_map(|(a, b)| (0..4).map(move |c| (a[c] as f64 - b[c] as f64).abs()))
            .fold(0.0, f64::max)
    }
}

/// The PNG value of one channel: `L + (1 - alpha) * background`, clamped to [0, 1], times 255
/// rounded to nearest, no gamma (docs/model.md, "Images").
pub fn png_channel(l: f32, alpha: f32, background: f32) -> u8 {
    let v = (l as f64 + (1.0 - alpha as f64) * background as f64).clamp(0.0, 1.0);
    if v.is_nan() {
        return 0;
    }
    (v * 255.0).round() as u8
}

/// How a PNG is encoded (EXR ignores it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PngOptions {
    /// RGBA with straight alpha instead of RGB over the background.
    pub transparent: bool,
    /// 16 bits per channel instead of 8.
    pub sixteen_bit: bool,
}

/// Straight (un-premultiplied) colour and alpha of a premultiplied pixel, each in [0, 1]:
/// `rgb = L / alpha` where `alpha > 0`, else 0.
pub fn straight_alpha(px: [f32; 4]) -> [f64; 4] {
    let a = (px[3] as f64).clamp(0.0, 1.0);
    let c = |l: f32| {
        if a > 0.0 {
            (l as f64 / a).clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    let out = [c(px[0]), c(px[1]), c(px[2]), a];
    out.map(|v| if v.is_nan() { 0.0 } else { v })
}

/// One PNG channel value in [0, 1] at `max` (255 or 65535), rounded to nearest.
fn quantize(v: f64, max: f64) -> f64 {
    (v.clamp(0.0, 1.0) * max).round()
}

/// Writes `image` to `path` (`.exr` or `.png`, by extension), PNG over `background`.
pub fn write_image(path: &Path, image: &Image, background: [f32; 3]) -> Result<(), Error> {
    write_image_with(path, image, background, PngOptions::default())
}

/// [`write_image`] with the PNG encoded as `png` says.
pub fn write_image_with(
    path: &Path,
    image: &Image,
    background: [f32; 3],
    png: PngOptions,
) -> Result<(), Error> {
    image_format(path, image)?;
    let out = AtomicOutput::create(path)?;
    encode_image(&out, image, background, png)?;
    out.commit()
}

/// The format `path`'s extension asks for, once `image` is known to be writable.
fn image_format(path: &Path, image: &Image) -> Result<ImageFormat, Error> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let format = match ext.as_str() {
        "exr" => ImageFormat::OpenExr,
        "png" => ImageFormat::Png,
        _ => {
            return Err(Error::new(
                path,
                "unknown image type (the output name must end in .exr or .png)",
            ))
        }
    };
    if image.pixels.len() != image.width as usize * image.height as usize
        || image.width == 0
        || image.height == 0
    {
        return Err(Error::new(
            path,
            format!("cannot write a {}x{} image", image.width, image.height),
        ));
    }
    Ok(format)
}

/// Encodes `image` into the temp file of `out`, in the format of its target's extension (the
/// caller commits it, alone or together with other outputs); errors name the target.
pub fn encode_image(
    out: &AtomicOutput,
    image: &Image,
    background: [f32; 3],
    png: PngOptions,
) -> Result<(), Error> {
    let path = out.target();
    let format = image_format(path, image)?;
    let mut w = BufWriter::new(out.file());
    let encoded = match format {
        ImageFormat::OpenExr => {
            let flat: Vec<f32> = image.pixels.iter().flatten().copied().collect();
            match Rgba32FImage::from_raw(image.width, image.height, flat) {
                Some(buf) => buf.write_to(&mut w, ImageFormat::OpenExr),
                None => return Err(Error::new(path, "image buffer has the wrong size")),
            }
        }
        _ if png.transparent || png.sixteen_bit => {
            let max = if png.sixteen_bit { 65535.0 } else { 255.0 };
            let over = |px: &[f32; 4], c: usize| {
                px[c] as f64 + (1.0 - px[3] as f64) * background[c] as f64
            };
            let (w_, h_) = (image.width, image.height);
            match (png.transparent, png.sixteen_bit) {
                (true, false) => {
                    let mut buf: ImageBuffer<Rgba<u8>, Vec<u8>> = ImageBuffer::new(w_, h_);
                    for (p, px) in buf.pixels_mut().zip(&image.pixels) {
                        let s = straight_alpha(*px);
                        p.0 = s.map(|v| quantize(v, max) as u8);
                    }
                    buf.write_to(&mut w, ImageFormat::Png)
                }
                (true, true) => {
                    let mut buf: ImageBuffer<Rgba<u16>, Vec<u16>> = ImageBuffer::new(w_, h_);
                    for (p, px) in buf.pixels_mut().zip(&image.pixels) {
                        let s = straight_alpha(*px);
                        p.0 = s.map(|v| quantize(v, max) as u16);
                    }
                    buf.write_to(&mut w, ImageFormat::Png)
                }
                _ => {
                    let mut buf: ImageBuffer<Rgb<u16>, Vec<u16>> = ImageBuffer::new(w_, h_);
                    for (p, px) in buf.pixels_mut().zip(&image.pixels) {
                        p.0 = std::array::from_fn(|c| {
                            let v = over(px, c);
                            if v.is_nan() {
                                0
                            } else {
                                quantize(v, max) as u16
                            }
                        });
                    }
                    buf.write_to(&mut w, ImageFormat::Png)
                }
            }
        }
        _ => {
            let mut buf = RgbImage::new(image.width, image.height);
            for (p, px) in buf.pixels_mut().zip(&image.pixels) {
                p.0 = std::array::from_fn(|c| png_channel(px[c], px[3], background[c]));
            }
            buf.write_to(&mut w, ImageFormat::Png)
        }
    };
    encoded.map_err(|e| Error::new(path, format!("encoding the image: {e}")))?;
    w.flush()
        .map_err(|e| Error::io(path, "writing the image", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_image() -> Image {
        let mut img = Image::new(3, 2);
        img.pixels[0] = [0.25, 0.5, 0.0, 0.5];
        img.pixels[4] = [1.0, 0.0, 0.125, 1.0];
        img.pixels[5] = [0.9, 0.9, 0.9, 0.2];
        img
    }

    #[test]
    fn png_compositing_over_background() {
        // 0.25 + 0.5 * 0.5 = 0.5 -> 127.5 -> 128; clamped above 1.
        assert_eq!(png_channel(0.25, 0.5, 0.5), 128);
        assert_eq!(png_channel(0.9, 0.2, 1.0), 255);
        assert_eq!(png_channel(0.0, 0.0, 0.0), 0);
        assert_eq!(png_channel(f32::NAN, 0.0, 0.0), 0);
    }

    #[test]
    fn exr_and_png_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let img = sample_image();
        let exr = dir.path().join("out.exr");
        write_image(&exr, &img, [0.0; 3]).unwrap();
        let back = image::open(&exr).unwrap().into_rgba32f();
        assert_eq!((back.width(), back.height()), (3, 2));
        for (i, p) in back.pixels().enumerate() {
            assert_eq!(p.0, img.pixels[i], "pixel {i}");
        }
        let png = dir.path().join("out.png");
        write_image(&png, &img, [0.0, 0.0, 1.0]).unwrap();
        let back = image::open(&png).unwrap().into_rgb8();
        // Pixel 0: (0.25, 0.5, 0 + 0.5 * 1) -> (64, 128, 128).
        assert_eq!(back.get_pixel(0, 0).0, [64, 128, 128]);
        // Pixel 1 is transparent: the background.
        assert_eq!(back.get_pixel(1, 0).0, [0, 0, 255]);
        // No temporary files left behind.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }

    #[test]
    fn transparent_png_has_straight_alpha_to_8_bits() {
        let dir = tempfile::tempdir().unwrap();
        let img = sample_image();
        let png = dir.path().join("t.png");
        let opts = PngOptions {
            transparent: true,
            sixteen_bit: false,
        };
        write_image_with(&png, &img, [0.0, 0.0, 1.0], opts).unwrap();
        let back = image::open(&png).unwrap();
        assert_eq!(back.color(), image::ColorType::Rgba8);
        let back = back.into_rgba8();
        for (i, p) in back.pixels().enumerate() {
            let px = img.pixels[i];
            let want: [u8; 4] = if px[3] > 0.0 {
                let c = |l: f32| ((l / px[3]).min(1.0) as f64 * 255.0).round() as u8;
                [
                    c(px[0]),
                    c(px[1]),
                    c(px[2]),
                    (px[3] as f64 * 255.0).round() as u8,
                ]
            } else {
                [0; 4]
            };
            assert_eq!(p.0, want, "pixel {i}");
        }
        // Pixel 0: (0.25, 0.5, 0) / 0.5 = (0.5, 1, 0), alpha 0.5.
        assert_eq!(back.get_pixel(0, 0).0, [128, 255, 0, 128]);
    }

    #[test]
    fn sixteen_bit_png_has_depth_16() {
        let dir = tempfile::tempdir().unwrap();
        let img = sample_image();
        for transparent in [false, true] {
            let png = dir.path().join(format!("d{transparent}.png"));
            let opts = PngOptions {
                transparent,
                sixteen_bit: true,
            };
            write_image_with(&png, &img, [0.0, 0.0, 1.0], opts).unwrap();
            let back = image::open(&png).unwrap();
            let want = if transparent {
                image::ColorType::Rgba16
            } else {
                image::ColorType::Rgb16
            };
            assert_eq!(back.color(), want);
            if !transparent {
                // Pixel 0 over blue: (0.25, 0.5, 0.5) -> 65535 * that, rounded.
                let p = back.into_rgb16().get_pixel(0, 0).0;
                assert_eq!(p, [16384, 32768, 32768]);
            }
        }
    }

    #[test]
    fn unknown_extension_and_bad_directory_are_errors_naming_the_output() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("out.jpg");
        let err = write_image(&bad, &sample_image(), [0.0; 3]).unwrap_err();
        assert_eq!(err.path(), bad);
        assert!(!bad.exists());
        let missing = dir.path().join("no/such/dir/out.png");
        let err = write_image(&missing, &sample_image(), [0.0; 3]).unwrap_err();
        assert_eq!(err.path(), missing);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_failed_write_keeps_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("keep.png");
        std::fs::write(&out, b"old").unwrap();
        let empty = Image {
            width: 0,
            height: 0,
            pixels: vec![],
        };
        assert!(write_image(&out, &empty, [0.0; 3]).is_err());
        assert_eq!(std::fs::read(&out).unwrap(), b"old");
    }
}
