//! A [`SliceSource`] over one byte stream that holds the samples back to back, x fastest
//! (a zlib stream, or any other decoder a reader sets up), with byte-order fixing and the
//! float checks of [`check_samples`].

use super::{check_samples, SliceSource, VolumeInfo};
use crate::{Endian, Error, Result};
use std::io::{self, Read};
use std::path::PathBuf;

/// Slices read one after the other from `reader`.
pub(crate) struct ReadStream {
    info: VolumeInfo,
    endian: Endian,
    /// The file the bytes come from (for messages; may differ from `info.path`).
    data_path: PathBuf,
    reader: Box<dyn Read + Send>,
    /// Read the stream to its end after the last slice (so that a checksum trailer is checked).
    drain_at_end: bool,
    next_z: usize,
}

impl ReadStream {
    /// A stream of `info`'s slices from `reader` (positioned at the first sample).
    pub fn new(
        info: VolumeInfo,
        endian: Endian,
        data_path: PathBuf,
        reader: Box<dyn Read + Send>,
        drain_at_end: bool,
    ) -> ReadStream {
        ReadStream {
            info,
            endian,
            data_path,
            reader,
            drain_at_end,
            next_z: 0,
        }
    }
}

impl SliceSource for ReadStream {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<()> {
        let z = self.next_z;
        self.info.check_slice_request(z, buf.len())?;
        self.reader
            .read_exact(buf)
            .map_err(|e| Error::io(&self.data_path, &format!("reading slice {z}"), e))?;
        self.next_z += 1;
        if self.next_z == self.info.dims[2] && self.drain_at_end {
            io::copy(&mut self.reader, &mut io::sink())
                .map_err(|e| Error::io(&self.data_path, "reading the end of the data", e))?;
        }
        self.endian.to_little_in_place(self.info.dtype, buf);
        check_samples(&self.info.path, self.info.dtype, self.info.dims, z, buf)
    }
}
