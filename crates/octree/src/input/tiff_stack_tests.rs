//! Tests of the TIFF stack reader: every sample type, odd page sizes, ImageJ spacing, and the
//! stacks it must refuse (colour, mixed sizes or types, truncated).

use super::*;
use crate::input::tests::{expected_samples, read_all};
use std::io::Cursor;
use tiff::encoder::{colortype, Rational, TiffEncoder};
use tiff::tags::ResolutionUnit;

/// Writes pages of one colour type; the first page gets `description` and `resolution`.
fn pages<C: colortype::ColorType>(
    dims: [usize; 3],
    data: &[C::Inner],
    description: Option<&str>,
    resolution: Option<(u32, u32)>,
) -> Vec<u8>
where
    [C::Inner]: tiff::encoder::TiffValue,
{
    let mut out = Cursor::new(Vec::new());
    let mut enc = TiffEncoder::new(&mut out).unwrap();
    let per = dims[0] * dims[1];
    for z in 0..dims[2] {
        let mut image = enc.new_image::<C>(dims[0] as u32, dims[1] as u32).unwrap();
        if z == 0 {
            if let Some(text) = description {
                image
                    .encoder()
                    .write_tag(Tag::ImageDescription, text)
                    .unwrap();
            }
            if let Some((x, y)) = resolution {
                image.resolution_unit(ResolutionUnit::None);
                image.x_resolution(Rational { n: x, d: 1 });
                image.y_resolution(Rational { n: y, d: 1 });
            }
        }
        image.write_data(&data[z * per..(z + 1) * per]).unwrap();
    }
    out.into_inner()
}

/// A stack of `values` as `dtype`.
pub(crate) fn stack(
    dims: [usize; 3],
    dtype: DType,
    values: &[f32],
    description: Option<&str>,
) -> Vec<u8> {
    let r = None;
    match dtype {
        DType::U8 => pages::<colortype::Gray8>(
            dims,
            &values.iter().map(|&v| v as u8).collect::<Vec<_>>(),
            description,
            r,
        ),
        DType::I8 => pages::<colortype::GrayI8>(
            dims,
            &values.iter().map(|&v| v as i8).collect::<Vec<_>>(),
            description,
            r,
        ),
        DType::U16 => pages::<colortype::Gray16>(
            dims,
            &values.iter().map(|&v| v as u16).collect::<Vec<_>>(),
            description,
            r,
        ),
        DType::I16 => pages::<colortype::GrayI16>(
            dims,
            &values.iter().map(|&v| v as i16).collect::<Vec<_>>(),
            description,
            r,
        ),
        DType::U32 => pages::<colortype::Gray32>(
            dims,
            &values.iter().map(|&v| v as u32).collect::<Vec<_>>(),
            description,
            r,
        ),
        DType::I32 => pages::<colortype::GrayI32>(
            dims,
            &values.iter().map(|&v| v as i32).collect::<Vec<_>>(),
            description,
            r,
        ),
        DType::F32 => pages::<colortype::Gray32Float>(dims, values, description, r),
        DType::F64 => pages::<colortype::Gray64Float>(
            dims,
            &values.iter().map(|&v| v as f64).collect::<Vec<_>>(),
            description,
            r,
        ),
    }
}

#[test]
fn every_sample_type_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    for dims in [[7, 5, 3], [2, 2, 2], [31, 3, 4]] {
        for dtype in DType::ALL {
            let values = expected_samples(dtype, dims);
            let path = dir.path().join(format!("{dtype}_{}.tif", dims[0]));
            std::fs::write(&path, stack(dims, dtype, &values, None)).unwrap();
            let mut src = open_tiff(&path, &InputOptions::default()).unwrap();
            assert_eq!((src.info().dims, src.info().dtype), (dims, dtype));
            assert_eq!(src.info().axes, Axes::diagonal([1.0; 3]));
            assert_eq!(read_all(src.as_mut()).unwrap(), values, "{dtype} {dims:?}");
        }
    }
}

#[test]
fn imagej_spacing_and_the_spacing_option() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [7, 5, 3];
    let data: Vec<u16> = (0..105).collect();
    let text = "ImageJ=1.11a\nimages=3\nslices=3\nunit=micron\nspacing=2.5\nloop=false\n";
    let path = dir.path().join("ij.tif");
    std::fs::write(
        &path,
        pages::<colortype::Gray16>(dims, &data, Some(text), Some((4, 2))),
    )
    .unwrap();
    let src = open_tiff(&path, &InputOptions::default()).unwrap();
    assert_eq!(src.info().axes, Axes::diagonal([0.25, 0.5, 2.5]));
    let opts = InputOptions {
        spacing: Some([1.0, 2.0, 3.0]),
        ..InputOptions::default()
    };
    let src = open_tiff(&path, &opts).unwrap();
    assert_eq!(src.info().axes, Axes::diagonal([1.0, 2.0, 3.0]));
    // Resolution tags without ImageJ metadata (often a print resolution) are not spacing.
    let plain = dir.path().join("plain.tif");
    std::fs::write(
        &plain,
        pages::<colortype::Gray16>(dims, &data, Some("a scan"), Some((72, 72))),
    )
    .unwrap();
    let src = open_tiff(&plain, &InputOptions::default()).unwrap();
    assert_eq!(src.info().axes, Axes::diagonal([1.0; 3]));
    // A hyperstack with channels is refused.
    let hyper = dir.path().join("hyper.tif");
    let text = "ImageJ=1.11a\nimages=3\nchannels=3\n";
    std::fs::write(
        &hyper,
        pages::<colortype::Gray16>(dims, &data, Some(text), None),
    )
    .unwrap();
    let e = open_tiff(&hyper, &InputOptions::default()).err().unwrap();
    assert!(e.message().contains("3 channels"), "{e}");
}

#[test]
fn colour_mixed_and_truncated_stacks_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: Vec<u8>| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let rgb = {
        let mut out = Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut out).unwrap();
        enc.write_image::<colortype::RGB8>(4, 3, &[7u8; 36])
            .unwrap();
        enc.write_image::<colortype::RGB8>(4, 3, &[7u8; 36])
            .unwrap();
        out.into_inner()
    };
    let mixed = {
        let mut out = Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut out).unwrap();
        enc.write_image::<colortype::Gray8>(4, 3, &[7u8; 12])
            .unwrap();
        enc.write_image::<colortype::Gray8>(3, 4, &[7u8; 12])
            .unwrap();
        enc.write_image::<colortype::Gray16>(4, 3, &[7u16; 12])
            .unwrap();
        out.into_inner()
    };
    let mixed_type = {
        let mut out = Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut out).unwrap();
        enc.write_image::<colortype::Gray8>(4, 3, &[7u8; 12])
            .unwrap();
        enc.write_image::<colortype::Gray16>(4, 3, &[7u16; 12])
            .unwrap();
        out.into_inner()
    };
    let values = expected_samples(DType::U16, [7, 5, 3]);
    let good = stack([7, 5, 3], DType::U16, &values, None);
    let cases = [
        (write("rgb.tif", rgb), "colour image"),
        (write("mixed.tif", mixed), "page 1 is 3x4, page 0 is 4x3"),
        (
            write("type.tif", mixed_type),
            "page 1 holds u16 samples, page 0 u8",
        ),
        (write("cut.tif", good[..good.len() / 2].to_vec()), ""),
        (
            write("text.tif", b"not a tiff at all".to_vec()),
            "not a TIFF file",
        ),
    ];
    for (path, says) in cases {
        let e = match open_tiff(&path, &InputOptions::default()) {
            Ok(mut s) => read_all(s.as_mut()).err().unwrap(),
            Err(e) => e,
        };
        assert!(e.message().contains(says), "{}: {e}", path.display());
        assert_eq!(e.path(), path);
        assert!(!e.to_string().contains('\n'));
    }
}
