"""Writes NIfTI files with nibabel and what nibabel reads back from them, for
tests/reference_writers.rs.

Usage: python nifti.py OUT_DIR
For each case `<name>`: the file(s) nibabel wrote (`<name>.nii`, `.nii.gz`, or a
`.hdr`/`.img` pair), `<name>.f64` (nibabel's get_fdata(), little-endian f64, x fastest) and
`<name>.affine` (nibabel's affine, 4 rows). Exits with status 3 when nibabel is missing.
"""
import os, sys
try:
    import nibabel as nib
except ImportError:
    sys.exit(3)
import numpy as np

out = sys.argv[1]
shape = (7, 5, 3)  # nibabel's order is (i, j, k): x fastest on disk
rng = np.random.default_rng(11)
affine = np.array([[0.0, -2.0, 0.0, 10.0],
                   [0.5, 0.0, 0.0, -20.0],
                   [0.0, 0.0, 3.0, 5.5],
                   [0.0, 0.0, 0.0, 1.0]])


def done(name, path):
    img = nib.load(path)
    np.asarray(img.get_fdata(), dtype="<f8").ravel(order="F").tofile(os.path.join(out, name + ".f64"))
    np.savetxt(os.path.join(out, name + ".affine"), img.affine)


def raw_header_file(name, klass, dtype, stored, slope, inter, endian):
    """A header nibabel makes (with the slope and intercept given), the samples written raw."""
    hdr = klass(endianness=endian)
    hdr.set_data_shape(shape)
    hdr.set_data_dtype(dtype)
    hdr.set_slope_inter(slope, inter)
    hdr.set_sform(affine, code=1)
    offset = hdr.single_vox_offset if hasattr(hdr, "single_vox_offset") else 352
    hdr["vox_offset"] = offset
    path = os.path.join(out, name + ".nii")
    with open(path, "wb") as f:
        hdr.write_to(f)
        f.write(b"\0" * (offset - f.tell()))
        stored.astype(np.dtype(dtype).newbyteorder(endian)).ravel(order="F").tofile(f)
    done(name, path)


# Integer slopes and intercepts (przsweep keeps an integer type) and fractional ones.
u8 = rng.integers(0, 255, size=shape, endpoint=True).astype(np.uint8)
u16 = rng.integers(0, 65535, size=shape, endpoint=True).astype(np.uint16)
i16 = rng.integers(-32768, 32767, size=shape, endpoint=True).astype(np.int16)
i32 = rng.integers(-2**31, 2**31 - 1, size=shape, endpoint=True).astype(np.int32)
f32 = (rng.standard_normal(shape) * 100).astype(np.float32)
for klass, v in ((nib.Nifti1Header, 1), (nib.Nifti2Header, 2)):
    raw_header_file(f"v{v}_u8_2_m10", klass, np.uint8, u8, 2, -10, "<")
    raw_header_file(f"v{v}_u16_1_m1024", klass, np.uint16, u16, 1, -1024, ">")
    raw_header_file(f"v{v}_i16_frac", klass, np.int16, i16, 0.3, -7.25, "<")
    raw_header_file(f"v{v}_i32_1_1", klass, np.int32, i32, 1, 1, ">")
    raw_header_file(f"v{v}_f32_2_1", klass, np.float32, f32, 2, 1, "<")
    raw_header_file(f"v{v}_u8_noscale", klass, np.uint8, u8, np.nan, np.nan, "<")

# Float data nibabel scales into int16 itself, in each container it writes.
data = rng.standard_normal(shape) * 500 + 20
for name, klass, ext in (("n1", nib.Nifti1Image, ".nii"), ("n1gz", nib.Nifti1Image, ".nii.gz"),
                         ("n2", nib.Nifti2Image, ".nii"), ("n2gz", nib.Nifti2Image, ".nii.gz"),
                         ("p1", nib.Nifti1Pair, ".hdr"), ("p2", nib.Nifti2Pair, ".img"),
                         ("p1gz", nib.Nifti1Pair, ".hdr.gz")):
    img = klass(data, affine)
    img.header.set_data_dtype(np.int16)
    img.header.set_sform(affine, code=1)
    path = os.path.join(out, name + ext)
    nib.save(img, path)
    done(name, path)
