//! A [`SliceSource`] that turns another source's stored values into physical ones,
//! `slope * stored + inter` (NIfTI's `scl_slope`/`scl_inter`), written as the smallest
//! sample type that holds every result ([`scaled_type`]).

use super::dicom_header::output_type;
use super::{check_samples, SliceSource, VolumeInfo};
use crate::{DType, Result};
use std::path::PathBuf;

/// The type of `slope * v + inter` for every value `v` that `stored` can hold:
/// - integer stored values with an integer slope and intercept stay integers, in the
///   smallest of u8, i8, u16, i16, u32, i32 that holds the whole range of `stored` mapped
///   (exact);
/// - otherwise f32 for stored types of up to 16 bits (the result rounded once to f32, whose
///   24-bit mantissa holds every 16-bit stored value exactly) and for f32 data, and f64 for
///   32-bit integers (which f32 would round) and f64 data.
pub fn scaled_type(stored: DType, slope: f64, inter: f64) -> DType {
    match stored {
        DType::F32 | DType::F64 => stored,
        _ => output_type(stored.range(), 8 * stored.size() as u16, &[(slope, inter)]),
    }
}

/// `inner`'s slices with every sample mapped to `slope * v + inter`, as [`scaled_type`].
pub(crate) struct Rescaled {
    inner: Box<dyn SliceSource>,
    info: VolumeInfo,
    slope: f64,
    inter: f64,
    /// One slice of stored samples.
    stored: Vec<u8>,
    /// The next slice to read.
    next: usize,
}

impl Rescaled {
    /// Wraps `inner` (whose info must have passed `check_dims`).
    pub fn new(inner: Box<dyn SliceSource>, slope: f64, inter: f64) -> Rescaled {
        let mut info = inner.info().clone();
        info.dtype = scaled_type(info.dtype, slope, inter);
        let stored = vec![0u8; inner.info().slice_bytes()];
        Rescaled {
            inner,
            info,
            slope,
            inter,
            stored,
            next: 0,
        }
    }
}

impl SliceSource for Rescaled {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn files(&self) -> Vec<PathBuf> {
        self.inner.files()
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<()> {
        // Checked before the inner read so that a bad call reads nothing.
        let z = self.next;
        self.info.check_slice_request(z, buf.len())?;
        self.inner.read_slice(&mut self.stored)?;
        let (from, to) = (self.inner.info().dtype, self.info.dtype);
        let (a, b) = (self.slope, self.inter);
        for (s, d) in self
            .stored
            .chunks_exact(from.size())
            .zip(buf.chunks_exact_mut(to.size()))
        {
            // nifti1.h: y = scl_slope * x + scl_inter, in f64 (exact for integer results).
            to.encode_le(a * from.decode_le_f64(s) + b, d);
        }
        self.next += 1;
        // f32 results beyond the f32 range became infinite: refused here.
        check_samples(&self.info.path, to, self.info.dims, z, buf)
    }
}
