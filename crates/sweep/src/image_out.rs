//! The rendered image and how it is written (SPEC.md section 5): `.exr` as 32-bit float
//! premultiplied linear RGBA, `.png` as 8-bit RGB over the background. Files are written to a
//! temporary name beside the target and renamed into place, so no partial output is left.

use image::{ImageFormat, RgbImage, Rgba32FImage};
use przsweep_octree::Error;
use std::io::BufWriter;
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
/// rounded to nearest, no gamma (SPEC.md section 5).
pub fn png_channel(l: f32, alpha: f32, background: f32) -> u8 {
    let v = (l as f64 + (1.0 - alpha as f64) * background as f64).clamp(0.0, 1.0);
    if v.is_nan() {
        return 0;
    }
    (v * 255.0).round() as u8
}

/// Writes `image` to `path` (`.exr` or `.png`, by extension), PNG over `background`.
pub fn write_image(path: &Path, image: &Image, background: [f32; 3]) -> Result<(), Error> {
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
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = write_to_file(&tmp, image, background, format).and_then(|()| {
        std::fs::rename(&tmp, path)
            .map_err(|e| Error::io(path, "moving the finished image into place", e))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| Error::new(path, e.message))
}

/// Encodes `image` in `format` into the new file `tmp`.
fn write_to_file(
    tmp: &Path,
    image: &Image,
    background: [f32; 3],
    format: ImageFormat,
) -> Result<(), Error> {
    let file = std::fs::File::create(tmp).map_err(|e| Error::io(tmp, "creating the image", e))?;
    let mut w = BufWriter::new(file);
    let encoded = match format {
        ImageFormat::OpenExr => {
            let flat: Vec<f32> = image.pixels.iter().flatten().copied().collect();
            match Rgba32FImage::from_raw(image.width, image.height, flat) {
                Some(buf) => buf.write_to(&mut w, ImageFormat::OpenExr),
                None => return Err(Error::new(tmp, "image buffer has the wrong size")),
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
    encoded.map_err(|e| Error::new(tmp, format!("encoding the image: {e}")))?;
    let file = w
        .into_inner()
        .map_err(|e| Error::io(tmp, "writing the image", e.into_error()))?;
    file.sync_all()
        .map_err(|e| Error::io(tmp, "writing the image", e))?;
    Ok(())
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
    fn unknown_extension_and_bad_directory_are_errors_naming_the_output() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("out.jpg");
        let err = write_image(&bad, &sample_image(), [0.0; 3]).unwrap_err();
        assert_eq!(err.path, bad);
        assert!(!bad.exists());
        let missing = dir.path().join("no/such/dir/out.png");
        let err = write_image(&missing, &sample_image(), [0.0; 3]).unwrap_err();
        assert_eq!(err.path, missing);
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
