"""DICOM files decoded or written by pydicom, for tests/reference_writers.rs.

Usage: python dicom.py OUT_DIR DATA_DIR
- `rtdose.f64`, `rtdose_rle.f64`: pydicom's pixel_array of the RT dose files in DATA_DIR
  (pydicom's own test files) times DoseGridScaling, little-endian f64, frames in file order.
- `rle32/`: a series of signed 32-bit slices that pydicom compressed with RLE Lossless, and
  `rle32.raw` (little-endian i32) the values it was given.
- `deflate/`: a series of unsigned 16-bit slices in deflated explicit VR little endian, with
  RescaleIntercept -1024, and `deflate.raw` (little-endian i32) the rescaled values.
"""
import os, sys
import numpy as np
import pydicom
from pydicom.encaps import encapsulate
from pydicom.pixels.encoders.native import _encode_frame
from pydicom.uid import DeflatedExplicitVRLittleEndian, RLELossless, generate_uid
from ct_slice import ct_slice

out, data = sys.argv[1], sys.argv[2]
for name in ("rtdose", "rtdose_rle"):
    ds = pydicom.dcmread(os.path.join(data, name + ".dcm"))
    a = ds.pixel_array.astype(np.float64) * float(ds.DoseGridScaling)
    a.astype("<f8").tofile(os.path.join(out, name + ".f64"))

nx, ny, nz = 9, 6, 4


class Runner:
    """What pydicom's native RLE frame encoder asks of its runner."""
    bits_allocated, samples_per_pixel, columns = 32, 1, nx

    def get_option(self, name, default):
        return default

rng = np.random.default_rng(5)


def series(folder, values, bits, signed, intercept, syntax):
    os.makedirs(os.path.join(out, folder))
    uid = generate_uid()
    for k in range(nz):
        ds = ct_slice(uid, ny, nx, bits, signed, intercept)
        ds.PixelSpacing = [1.0, 1.0]
        ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
        ds.ImagePositionPatient = [0, 0, 2.0 * k]
        ds.InstanceNumber = k + 1
        ds.PixelData = values[k].tobytes()
        path = os.path.join(out, folder, f"s{k}.dcm")
        if syntax == RLELossless:
            # pydicom's RLE encoder (its encoding profile allows only 8 and 16 bits; the
            # encoder itself writes one segment per byte, PS3.5 Annex G).
            ds.PixelData = encapsulate([_encode_frame(values[k].tobytes(), Runner())])
        ds.file_meta.TransferSyntaxUID = syntax
        ds.save_as(path, enforce_file_format=True)
        back = pydicom.dcmread(path)
        assert back.file_meta.TransferSyntaxUID == syntax
        assert (back.pixel_array == values[k]).all()


# Signed 32-bit values spread over the whole range, with runs (RLE repeats) in some rows.
v = rng.integers(-2**31, 2**31 - 1, size=(nz, ny, nx), endpoint=True).astype("<i4")
v[:, 2, :] = 123456789
v[:, 4, 3:] = -7
series("rle32", v, 32, True, 0, RLELossless)
v.astype("<i4").tofile(os.path.join(out, "rle32.raw"))
u = rng.integers(0, 65535, size=(nz, ny, nx), endpoint=True).astype("<u2")
series("deflate", u, 16, False, -1024, DeflatedExplicitVRLittleEndian)
(u.astype(np.int32) - 1024).astype("<i4").tofile(os.path.join(out, "deflate.raw"))
