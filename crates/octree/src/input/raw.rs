//! The headerless raw reader: samples x fastest, then y, then z, with dims and dtype from
//! the command line (`--dims`, `--dtype`, `--endian`, `--spacing`).

use super::stream::{SegmentLayout, SegmentStream};
use super::{InputOptions, SliceSource, VolumeInfo};
use crate::{Error, Result};
use std::path::Path;

/// Opens a headerless raw file; the file must hold exactly dims product * dtype size bytes.
pub fn open_raw(path: &Path, opts: &InputOptions) -> Result<Box<dyn SliceSource>> {
    let (Some(dims), Some(dtype)) = (opts.dims, opts.dtype) else {
        return Err(Error::new(
            path,
            "--dims and --dtype are required for a raw file",
        ));
    };
    let info = VolumeInfo {
        path: path.to_path_buf(),
        dims,
        dtype,
        axes: crate::Axes::diagonal(opts.spacing.unwrap_or([1.0; 3])),
    };
    info.check_dims()?;
    // check_dims proved that this product fits.
    let need = (info.slice_bytes() * dims[2]) as u64;
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, "opening", e))?;
    if !meta.is_file() {
        return Err(Error::new(path, "not a regular file"));
    }
    if meta.len() != need {
        let [x, y, z] = dims;
        return Err(Error::new(
            path,
            format!(
                "file is {} bytes but dims {x}x{y}x{z} of {dtype} need {need} bytes",
                meta.len()
            ),
        ));
    }
    let layout = SegmentLayout {
        start: 0,
        line_skip: 0,
        byte_skip: 0,
        gzip: false,
        len: need,
    };
    SegmentStream::one_file(info, opts.endian, layout, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::tests::{expected_samples, read_all, sample_bytes};
    use crate::{DType, Endian};

    #[test]
    fn round_trip_every_dtype_and_endian() {
        let dir = tempfile::tempdir().unwrap();
        for dims in [[5, 4, 3], [37, 50, 23]] {
            for dtype in DType::ALL {
                for endian in [Endian::Little, Endian::Big] {
                    let values = expected_samples(dtype, dims);
                    let path = dir
                        .path()
                        .join(format!("v_{dtype}_{endian:?}_{}.raw", dims[0]));
                    std::fs::write(&path, sample_bytes(dtype, endian, &values)).unwrap();
                    let opts = InputOptions {
                        dims: Some(dims),
                        dtype: Some(dtype),
                        endian,
                        spacing: Some([0.5, 1.0, 2.0]),
                        ..InputOptions::default()
                    };
                    let mut src = open_raw(&path, &opts).unwrap();
                    assert_eq!(src.info().axes, crate::Axes::diagonal([0.5, 1.0, 2.0]));
                    assert_eq!(
                        read_all(src.as_mut()).unwrap(),
                        values,
                        "{dtype} {endian:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn missing_dims_or_dtype_is_refused() {
        let opts = InputOptions {
            dims: Some([2, 2, 2]),
            ..InputOptions::default()
        };
        let err = open_raw(Path::new("x.raw"), &opts).err().unwrap();
        assert!(
            err.message().contains("--dims and --dtype are required"),
            "{err}"
        );
    }

    #[test]
    fn reading_past_the_end_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.raw");
        std::fs::write(&path, [0u8; 8]).unwrap();
        let opts = InputOptions {
            dims: Some([2, 2, 2]),
            dtype: Some(DType::U8),
            ..InputOptions::default()
        };
        let mut src = open_raw(&path, &opts).unwrap();
        let mut buf = [0u8; 4];
        src.read_slice(&mut buf).unwrap();
        src.read_slice(&mut buf).unwrap();
        assert!(src.read_slice(&mut buf).is_err());
        let mut wrong = [0u8; 3];
        assert!(src.read_slice(&mut wrong).is_err());
    }
}
