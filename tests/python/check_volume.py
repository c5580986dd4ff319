"""Independent check of the voxel volumes (output.volume) with nibabel and pyarrow.

Usage: python3 tests/python/check_volume.py DATASET_DIR

For every ok case: labels.nii.gz and ct.nii.gz load, their shape and affine
equal the manifest's (cases.parquet volume_affine, case.json volume), the
labels are 0 and one value per fragment, each fragment's voxel count times the
voxel volume is its mesh volume within 5 %, and the CT is int16 with bone
brighter than the background.
"""
import json
import sys
from pathlib import Path

import nibabel as nib
import numpy as np
import pyarrow.parquet as pq

root = Path(sys.argv[1])
cases = pq.read_table(root / "cases.parquet").to_pylist()
checked = 0
for row in cases:
    if row["status"] != "ok":
        continue
    case = json.loads((root / row["path"] / "case.json").read_text())
    vol = case["volume"]
    img = nib.load(root / vol["labels_path"])
    data = np.asarray(img.dataobj)
    assert data.dtype == np.uint8, data.dtype
    assert list(data.shape) == vol["dims"], (data.shape, vol["dims"])
    affine = np.array(json.loads(row["volume_affine"]))
    assert np.allclose(img.affine, affine, atol=1e-4), (img.affine, affine)
    assert np.allclose(affine, np.array(vol["affine"]), atol=1e-9)
    assert abs(row["voxel_mm"] - vol["voxel_mm"]) < 1e-12
    zooms = img.header.get_zooms()
    assert np.allclose(zooms, [vol["voxel_mm"]] * 3), zooms
    labels = set(np.unique(data).tolist())
    n = len(case["fragments"])
    assert labels == set(range(n + 1)), (labels, n)
    v3 = vol["voxel_mm"] ** 3
    for k, frag in enumerate(case["fragments"]):
        got = float((data == k + 1).sum()) * v3
        rel = abs(got - frag["volume_mm3"]) / frag["volume_mm3"]
        assert rel < 0.05, (k, got, frag["volume_mm3"])
    ct = nib.load(root / vol["ct_path"])
    hu = np.asarray(ct.dataobj)
    assert hu.dtype == np.int16, hu.dtype
    assert np.allclose(ct.affine, img.affine)
    assert hu[data > 0].mean() > hu[data == 0].mean() + 500
    for m in vol["ct_meshes"]:
        assert (root / m).stat().st_size > 0
    checked += 1
assert checked > 0, "no ok case with a volume"
print(f"volumes ok: {checked} cases (nibabel {nib.__version__})")
