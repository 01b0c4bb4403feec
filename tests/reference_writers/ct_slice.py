"""One CT slice as a pydicom dataset, the part that dicom.py and write.py share.

`ct_slice(series_uid, rows, columns, bits, signed, intercept)` gives a dataset with its file
meta (CT image storage, a fresh SOP instance UID, explicit VR little endian), the series UID,
modality CT, one MONOCHROME2 sample of `bits` bits (signed or not) and rescale slope 1 with
`intercept`; the caller adds the geometry, the instance number and the pixel data.
"""
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, generate_uid


def ct_slice(series_uid, rows, columns, bits, signed, intercept):
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.SeriesInstanceUID = series_uid
    ds.Modality = "CT"
    ds.Rows, ds.Columns = rows, columns
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated, ds.BitsStored, ds.HighBit = bits, bits, bits - 1
    ds.PixelRepresentation = 1 if signed else 0
    ds.RescaleSlope, ds.RescaleIntercept = 1, intercept
    return ds
