"""Writes the same known volume with each format's reference tool, for tests/reference_writers.rs.

Usage: python write.py OUT_DIR
Writes, for each sample type, `<type>.raw` (little-endian, x fastest) and the same samples as
SimpleITK MetaImage (.mha raw, .mha zlib, .mhd), tifffile (ImageJ stack), vtk (.vti appended
raw, inline base64 with zlib) and, for int16, a shuffled pydicom CT series. Geometry written
to each header is in `geometry.txt`.
"""
import os, random, sys
import numpy as np
import SimpleITK as sitk
import tifffile
import vtk
from vtk.util import numpy_support
import pydicom
from pydicom.uid import generate_uid
from ct_slice import ct_slice

out = sys.argv[1]
nx, ny, nz = 7, 5, 3
types = {"u8": np.uint8, "i8": np.int8, "u16": np.uint16, "i16": np.int16,
         "u32": np.uint32, "i32": np.int32, "f32": np.float32, "f64": np.float64}
rng = np.random.default_rng(7)
for name, t in types.items():
    if np.issubdtype(t, np.integer):
        info = np.iinfo(t)
        a = rng.integers(info.min, info.max, size=(nz, ny, nx), endpoint=True, dtype=t)
    else:
        a = (rng.standard_normal((nz, ny, nx)) * 1000).astype(t)
    a.astype(a.dtype.newbyteorder("<")).tofile(os.path.join(out, f"{name}.raw"))
    img = sitk.GetImageFromArray(a)
    img.SetSpacing((0.5, 2.0, 3.0))
    # Direction columns: i along +y, j along -x, k along +z (LPS).
    img.SetDirection((0, -1, 0, 1, 0, 0, 0, 0, 1))
    img.SetOrigin((10, 20, 30))
    sitk.WriteImage(img, os.path.join(out, f"{name}.mha"))
    sitk.WriteImage(img, os.path.join(out, f"{name}_z.mha"), True)
    sitk.WriteImage(img, os.path.join(out, f"{name}.mhd"))
    tifffile.imwrite(os.path.join(out, f"{name}.tif"), a, photometric="minisblack")
    if name in ("u8", "u16", "f32"):  # the types ImageJ stacks hold
        tifffile.imwrite(os.path.join(out, f"{name}_ij.tif"), a, imagej=True,
                         resolution=(4.0, 2.0), metadata={"axes": "ZYX", "spacing": 2.5, "unit": "um"})
    vimg = vtk.vtkImageData()
    vimg.SetDimensions(nx, ny, nz)
    vimg.SetSpacing(0.5, 2, 3)
    vimg.SetOrigin(1, 2, 3)
    vimg.SetDirectionMatrix(0, -1, 0, 1, 0, 0, 0, 0, 1)
    arr = numpy_support.numpy_to_vtk(a.ravel(), deep=True)
    arr.SetName("density")
    vimg.GetPointData().SetScalars(arr)
    for tag, mode, zlib in (("app", "Appended", False), ("b64z", "Binary", True)):
        w = vtk.vtkXMLImageDataWriter()
        w.SetInputData(vimg)
        w.SetFileName(os.path.join(out, f"{name}_{tag}.vti"))
        getattr(w, "SetDataModeTo" + mode)()
        if zlib:
            w.SetCompressorTypeToZLib()
            w.SetBlockSize(64)
        else:
            w.SetCompressorTypeToNone()
            w.SetEncodeAppendedData(False)
        w.SetHeaderTypeToUInt64() if zlib else w.SetHeaderTypeToUInt32()
        w.Write()

# A CT series of int16 values stored as uint16 with intercept -1024, shuffled.
a = np.fromfile(os.path.join(out, "i16.raw"), dtype="<i2").reshape(nz, ny, nx)
a = (a // 32).astype(np.int16)  # -1024..1023: stored = a + 1024 fits uint16
a.astype("<i2").tofile(os.path.join(out, "ct.raw"))
series = os.path.join(out, "ct")
os.makedirs(series, exist_ok=True)
uid = generate_uid()
order = list(range(nz))
random.Random(3).shuffle(order)
for n, k in enumerate(order):
    ds = ct_slice(uid, ny, nx, 16, False, -1024)
    ds.StudyInstanceUID = uid + ".1"
    ds.PixelSpacing = [2.0, 0.5]
    ds.ImageOrientationPatient = [0, 1, 0, -1, 0, 0]
    ds.ImagePositionPatient = [10, 20, 30 + 3.0 * k]
    ds.InstanceNumber = nz - k
    ds.PixelData = (a[k].astype(np.int32) + 1024).astype("<u2").tobytes()
    ds.save_as(os.path.join(series, f"s{n}.dcm"), enforce_file_format=True)
