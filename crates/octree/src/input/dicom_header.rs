//! What przsweep reads from a DICOM image's attributes (through dicom-rs): size, sample
//! layout, rescale, geometry; and the geometry of a stack of planes (sorting, spacing checks,
//! the axis matrix), shared by series directories and multi-frame files.

use crate::{Axes, DType, Error, Result};
use dicom_core::VR;
use dicom_dictionary_std::tags;
use dicom_object::{InMemDicomObject, Tag};
use std::path::Path;

/// Relative tolerance on the step between neighbouring planes: every plane must sit within
/// 1% of the mean step of where a uniform grid puts it.
pub const SPACING_TOLERANCE: f64 = 0.01;

/// Tolerance on the direction cosines when comparing orientations.
const ORIENTATION_TOLERANCE: f64 = 1e-4;

/// The attributes of one DICOM image that the reader needs.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageAttrs {
    /// SeriesInstanceUID.
    pub series: String,
    /// SeriesDescription (may be empty).
    pub description: String,
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// NumberOfFrames (1 without it).
    pub frames: usize,
    /// BitsAllocated.
    pub bits_allocated: u16,
    /// BitsStored.
    pub bits_stored: u16,
    /// PixelRepresentation 1: signed.
    pub signed: bool,
    /// RescaleSlope times DoseGridScaling (1 without them).
    pub slope: f64,
    /// RescaleIntercept (0 without it).
    pub intercept: f64,
    /// ImageOrientationPatient (row direction, column direction; LPS).
    pub orientation: Option<[f64; 6]>,
    /// ImagePositionPatient (LPS).
    pub position: Option<[f64; 3]>,
    /// PixelSpacing (between rows, between columns), mm.
    pub pixel_spacing: Option<[f64; 2]>,
    /// PhotometricInterpretation.
    pub photometric: String,
    /// SamplesPerPixel.
    pub samples: u16,
}

/// The raw value bytes of an element whose VR is UN (unknown: an explicit-VR file written
/// from implicit-VR data keeps some attributes so); None for any other VR.
fn unknown_bytes(obj: &InMemDicomObject, tag: Tag) -> Option<Vec<u8>> {
    let e = obj.element_opt(tag).ok()??;
    (e.vr() == VR::UN).then(|| e.value().to_bytes().ok().map(|b| b.into_owned()))?
}

/// A string attribute, trimmed.
pub fn text(obj: &InMemDicomObject, tag: Tag) -> Option<String> {
    if let Some(b) = unknown_bytes(obj, tag) {
        return Some(
            String::from_utf8_lossy(&b)
                .trim()
                .trim_end_matches('\0')
                .to_string(),
        );
    }
    let e = obj.element_opt(tag).ok()??;
    Some(e.to_str().ok()?.trim().trim_end_matches('\0').to_string())
}

/// A multi-valued number attribute (DS, FD, ...; a UN value is read as DS text).
pub fn numbers(obj: &InMemDicomObject, tag: Tag) -> Option<Vec<f64>> {
    let v = if unknown_bytes(obj, tag).is_some() {
        text(obj, tag)?
            .split('\\')
            .map(|p| p.trim().parse::<f64>().ok())
            .collect::<Option<Vec<f64>>>()?
    } else {
        obj.element_opt(tag).ok()??.to_multi_float64().ok()?
    };
    v.iter().all(|x| x.is_finite()).then_some(v)
}

/// A single integer attribute (a UN value of 2 or 4 bytes is read as little-endian US/UL).
fn int(obj: &InMemDicomObject, tag: Tag) -> Option<i64> {
    if let Some(b) = unknown_bytes(obj, tag) {
        return match b.len() {
            2 => Some(u16::from_le_bytes([b[0], b[1]]) as i64),
            4 => Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as i64),
            _ => String::from_utf8_lossy(&b).trim().parse().ok(),
        };
    }
    let e = obj.element_opt(tag).ok()??;
    e.to_int::<i64>().ok()
}

/// The first item of `item`'s sub-sequence `sub` (in a functional groups item).
pub fn group_item(item: &InMemDicomObject, sub: Tag) -> Option<&InMemDicomObject> {
    item.element_opt(sub).ok()??.items()?.first()
}

/// The items of a sequence attribute.
pub fn items(obj: &InMemDicomObject, seq: Tag) -> Option<&[InMemDicomObject]> {
    obj.element_opt(seq).ok()??.items()
}

fn fixed<const N: usize>(v: Option<Vec<f64>>) -> Option<[f64; N]> {
    v.and_then(|v| v.try_into().ok())
}

impl ImageAttrs {
    /// Reads the attributes of the file `path`; `Err` is an [`Error::BadHeader`] naming the
    /// required one that is missing or bad.
    pub fn read(obj: &InMemDicomObject, path: &Path) -> Result<ImageAttrs> {
        let need = |tag: Tag, name: &str| {
            int(obj, tag)
                .filter(|&v| v > 0)
                .ok_or_else(|| Error::header(path, name, format!("missing or bad {name}")))
        };
        let shared = items(obj, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE).and_then(|s| s.first());
        let from_shared =
            |sub: Tag, tag: Tag| -> Option<Vec<f64>> { numbers(group_item(shared?, sub)?, tag) };
        let orientation = fixed(numbers(obj, tags::IMAGE_ORIENTATION_PATIENT).or_else(|| {
            from_shared(
                tags::PLANE_ORIENTATION_SEQUENCE,
                tags::IMAGE_ORIENTATION_PATIENT,
            )
        }));
        let pixel_spacing = fixed(
            numbers(obj, tags::PIXEL_SPACING)
                .or_else(|| from_shared(tags::PIXEL_MEASURES_SEQUENCE, tags::PIXEL_SPACING)),
        );
        let rescale = |tag: Tag| {
            numbers(obj, tag)
                .or_else(|| from_shared(tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE, tag))
                .and_then(|v| v.first().copied())
        };
        let dose = numbers(obj, tags::DOSE_GRID_SCALING).and_then(|v| v.first().copied());
        let bits_allocated = need(tags::BITS_ALLOCATED, "BitsAllocated")? as u16;
        Ok(ImageAttrs {
            series: text(obj, tags::SERIES_INSTANCE_UID).unwrap_or_default(),
            description: text(obj, tags::SERIES_DESCRIPTION).unwrap_or_default(),
            rows: need(tags::ROWS, "Rows")? as usize,
            cols: need(tags::COLUMNS, "Columns")? as usize,
            frames: int(obj, tags::NUMBER_OF_FRAMES).unwrap_or(1).max(1) as usize,
            bits_allocated,
            bits_stored: int(obj, tags::BITS_STORED).map_or(bits_allocated, |b| b as u16),
            signed: int(obj, tags::PIXEL_REPRESENTATION) == Some(1),
            slope: rescale(tags::RESCALE_SLOPE).unwrap_or(1.0) * dose.unwrap_or(1.0),
            intercept: rescale(tags::RESCALE_INTERCEPT).unwrap_or(0.0),
            orientation,
            position: fixed(numbers(obj, tags::IMAGE_POSITION_PATIENT)),
            pixel_spacing,
            photometric: text(obj, tags::PHOTOMETRIC_INTERPRETATION).unwrap_or_default(),
            samples: int(obj, tags::SAMPLES_PER_PIXEL).unwrap_or(1) as u16,
        })
    }

    /// Refuses colour images and sample layouts przsweep does not read ([`Error::Unsupported`]
    /// about `path`, the file these attributes are of).
    pub fn check_greyscale(&self, path: &Path) -> Result<()> {
        if self.samples != 1 || !self.photometric.starts_with("MONOCHROME") {
            return Err(Error::unsupported(
                path,
                format!(
                    "a colour image (PhotometricInterpretation {}, {} samples per pixel): only \
                     greyscale is read",
                    self.photometric, self.samples
                ),
            ));
        }
        if ![8, 16, 32].contains(&self.bits_allocated)
            || self.bits_stored == 0
            || self.bits_stored > self.bits_allocated
        {
            return Err(Error::unsupported(
                path,
                format!(
                    "BitsAllocated {} with BitsStored {} is not supported (8, 16 or 32 bits)",
                    self.bits_allocated, self.bits_stored
                ),
            ));
        }
        Ok(())
    }

    /// The range of stored values BitsStored and PixelRepresentation allow.
    pub fn stored_range(&self) -> (f64, f64) {
        let b = self.bits_stored as i32;
        if self.signed {
            (-(2f64.powi(b - 1)), 2f64.powi(b - 1) - 1.0)
        } else {
            (0.0, 2f64.powi(b) - 1.0)
        }
    }

    /// Whether two images have the same orientation (within [`ORIENTATION_TOLERANCE`]).
    pub fn same_orientation(a: &[f64; 6], b: &[f64; 6]) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= ORIENTATION_TOLERANCE)
    }
}

/// The sample type that holds `slope * v + intercept` for every stored `v` in `stored`
/// (over all planes' `(slope, intercept)`): the smallest integer type when every slope and
/// intercept is an integer and the result fits one, else f32 (f64 for 32-bit stored values).
pub fn output_type(stored: (f64, f64), bits_stored: u16, rescales: &[(f64, f64)]) -> DType {
    let integral = rescales
        .iter()
        .all(|&(s, b)| s.fract() == 0.0 && b.fract() == 0.0);
    if integral {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(s, b) in rescales {
            for v in [s * stored.0 + b, s * stored.1 + b] {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        let order = [
            DType::U8,
            DType::I8,
            DType::U16,
            DType::I16,
            DType::U32,
            DType::I32,
        ];
        if let Some(t) = order.into_iter().find(|t| {
            let (tl, th) = t.range();
            tl <= lo && hi <= th
        }) {
            return t;
        }
    }
    if bits_stored > 16 {
        DType::F64
    } else {
        DType::F32
    }
}

/// The geometry of a stack of planes: the order of the planes along the slice normal and the
/// axis matrix (RAS).
#[derive(Debug, Clone, PartialEq)]
pub struct StackGeometry {
    /// `order[z]` is the index of the plane that becomes slice `z`.
    pub order: Vec<usize>,
    /// The axis matrix, LPS converted to RAS, with the first plane's position as origin.
    pub axes: Axes,
}

/// Sorts planes at `positions` (LPS) by their position along the normal of `orientation`
/// and checks that they form a uniform grid (module doc of [`SPACING_TOLERANCE`]).
/// `pixel_spacing` is (between rows, between columns). Errors are about `path` (the series'
/// directory or the multi-frame file).
pub fn stack_geometry(
    orientation: [f64; 6],
    pixel_spacing: [f64; 2],
    positions: &[[f64; 3]],
    path: &Path,
) -> Result<StackGeometry> {
    let row = [orientation[0], orientation[1], orientation[2]];
    let col = [orientation[3], orientation[4], orientation[5]];
    let normal = [
        row[1] * col[2] - row[2] * col[1],
        row[2] * col[0] - row[0] * col[2],
        row[0] * col[1] - row[1] * col[0],
    ];
    let norm = normal.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm.is_nan() || norm <= 0.5 {
        return Err(Error::header(
            path,
            "ImageOrientationPatient",
            format!("ImageOrientationPatient {orientation:?} is not two independent directions"),
        ));
    }
    let dot = |p: &[f64; 3]| (p[0] * normal[0] + p[1] * normal[1] + p[2] * normal[2]) / norm;
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by(|&a, &b| dot(&positions[a]).total_cmp(&dot(&positions[b])));
    let n = positions.len();
    if n < 2 {
        return Err(Error::new(
            path,
            "a single plane: a volume needs at least 2 slices",
        ));
    }
    let along: Vec<f64> = order.iter().map(|&i| dot(&positions[i])).collect();
    let first = positions[order[0]];
    let last = positions[order[n - 1]];
    let step: [f64; 3] = std::array::from_fn(|r| (last[r] - first[r]) / (n - 1) as f64);
    let step_len = step.iter().map(|v| v * v).sum::<f64>().sqrt();
    if let Some(w) = along
        .windows(2)
        .position(|w| w[1] - w[0] <= 1e-6 * step_len.max(1e-6))
    {
        return Err(Error::new(
            path,
            format!(
                "two slices at the same position {} mm along the slice normal",
                along[w]
            ),
        ));
    }
    let gaps: Vec<f64> = along.windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = gaps.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let tolerance = SPACING_TOLERANCE * step_len;
    for (k, &i) in order.iter().enumerate() {
        let p = positions[i];
        let off = (0..3)
            .map(|r| (p[r] - first[r] - k as f64 * step[r]).powi(2))
            .sum::<f64>()
            .sqrt();
        if off > tolerance {
            if let Some(g) = gaps.iter().position(|&g| g > 1.5 * median) {
                return Err(Error::new(
                    path,
                    format!(
                        "a slice is missing between positions {:.4} and {:.4} mm along the \
                         slice normal (gap {:.4} mm, spacing {:.4} mm)",
                        along[g],
                        along[g + 1],
                        gaps[g],
                        median
                    ),
                ));
            }
            return Err(Error::new(
                path,
                format!(
                    "uneven slice spacing: slice {k} is {off:.4} mm off a uniform grid of step \
                     {step_len:.4} mm (tolerance {}% of the step)",
                    SPACING_TOLERANCE * 100.0
                ),
            ));
        }
    }
    // Column i steps along the row direction by the spacing between columns, column j along
    // the column direction by the spacing between rows (DICOM PS3.3 C.7.6.2.1.1).
    let cols = [
        row.map(|v| v * pixel_spacing[1]),
        col.map(|v| v * pixel_spacing[0]),
        step,
    ];
    let axes = Axes::from_cols(cols)
        .with_origin(first)
        .negate_rows([true, true, false]);
    Ok(StackGeometry { order, axes })
}

#[cfg(test)]
mod tests {
    use super::*;

    const AXIAL: [f64; 6] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

    #[test]
    fn planes_sort_by_position_and_give_the_axis_matrix() {
        let positions: Vec<[f64; 3]> = [3, 0, 2, 1]
            .iter()
            .map(|&k| [5.0, 6.0, 1.5 * k as f64])
            .collect();
        let g = stack_geometry(AXIAL, [3.2, 0.8], &positions, Path::new("d")).unwrap();
        assert_eq!(g.order, vec![1, 3, 2, 0]);
        assert_eq!(
            g.axes.cols,
            [[-0.8, 0.0, 0.0], [0.0, -3.2, 0.0], [0.0, 0.0, 1.5]]
        );
        assert_eq!(g.axes.origin, [-5.0, -6.0, 0.0]);
        // A sagittal stack: rows along LPS +y, columns along -z, slices along +x.
        let sag = [0.0, 1.0, 0.0, 0.0, 0.0, -1.0];
        let positions: Vec<[f64; 3]> = (0..3).map(|k| [2.0 * k as f64, 0.0, 0.0]).collect();
        let g = stack_geometry(sag, [1.0, 1.0], &positions, Path::new("d")).unwrap();
        // The normal row x col is LPS -x: the plane at x = 4 comes first, k steps by -2 in
        // LPS x, +2 in RAS x.
        assert_eq!(g.order, vec![2, 1, 0]);
        assert_eq!(
            g.axes.cols,
            [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [2.0, 0.0, 0.0]]
        );
    }

    #[test]
    fn missing_duplicate_and_uneven_planes_are_refused() {
        let at = |zs: &[f64]| zs.iter().map(|&z| [0.0, 0.0, z]).collect::<Vec<_>>();
        let e = stack_geometry(
            AXIAL,
            [1.0, 1.0],
            &at(&[0.0, 1.0, 2.0, 4.0, 5.0]),
            Path::new("d"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("a slice is missing between positions 2.0000 and 4.0000"),
            "{e}"
        );
        let e = stack_geometry(
            AXIAL,
            [1.0, 1.0],
            &at(&[0.0, 1.0, 1.0, 2.0]),
            Path::new("d"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("same position"), "{e}");
        let e = stack_geometry(
            AXIAL,
            [1.0, 1.0],
            &at(&[0.0, 1.0, 2.3, 3.0]),
            Path::new("d"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("uneven slice spacing"), "{e}");
        // Within the tolerance (0.5% of the step) is accepted.
        assert!(stack_geometry(
            AXIAL,
            [1.0, 1.0],
            &at(&[0.0, 1.005, 2.0, 3.0]),
            Path::new("d")
        )
        .is_ok());
    }

    #[test]
    fn colour_and_odd_sample_layouts_are_refused() {
        let grey = ImageAttrs {
            series: "1.2".into(),
            description: String::new(),
            rows: 4,
            cols: 4,
            frames: 1,
            bits_allocated: 16,
            bits_stored: 12,
            signed: false,
            slope: 1.0,
            intercept: 0.0,
            orientation: Some(AXIAL),
            position: Some([0.0; 3]),
            pixel_spacing: Some([1.0, 1.0]),
            photometric: "MONOCHROME2".into(),
            samples: 1,
        };
        assert!(grey.check_greyscale(Path::new("a.dcm")).is_ok());
        assert_eq!(grey.stored_range(), (0.0, 4095.0));
        let rgb = ImageAttrs {
            photometric: "RGB".into(),
            samples: 3,
            ..grey.clone()
        };
        assert!(rgb
            .check_greyscale(Path::new("a.dcm"))
            .unwrap_err()
            .to_string()
            .contains("colour image (PhotometricInterpretation RGB"));
        let palette = ImageAttrs {
            photometric: "PALETTE COLOR".into(),
            ..grey.clone()
        };
        assert!(palette.check_greyscale(Path::new("a.dcm")).is_err());
        let odd = ImageAttrs {
            bits_allocated: 12,
            ..grey.clone()
        };
        assert!(odd
            .check_greyscale(Path::new("a.dcm"))
            .unwrap_err()
            .to_string()
            .contains("BitsAllocated 12"));
        let signed = ImageAttrs {
            signed: true,
            ..grey
        };
        assert_eq!(signed.stored_range(), (-2048.0, 2047.0));
    }

    #[test]
    fn output_types_are_the_smallest_that_hold_the_result() {
        assert_eq!(
            output_type((0.0, 4095.0), 12, &[(1.0, -1024.0)]),
            DType::I16
        );
        assert_eq!(
            output_type((0.0, 65535.0), 16, &[(1.0, -1024.0)]),
            DType::I32
        );
        assert_eq!(output_type((0.0, 65535.0), 16, &[(1.0, 0.0)]), DType::U16);
        assert_eq!(output_type((0.0, 200.0), 8, &[(1.0, -100.0)]), DType::I8);
        assert_eq!(output_type((0.0, 4095.0), 12, &[(0.5, 0.0)]), DType::F32);
        assert_eq!(output_type((0.0, 4e9), 32, &[(1e-6, 0.0)]), DType::F64);
        assert_eq!(output_type((0.0, 4e9), 32, &[(1.0, -5e9)]), DType::F64);
    }
}
