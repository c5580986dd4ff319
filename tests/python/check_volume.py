"""Independent check of the voxel volumes and radiographs (output.volume,
output.radiographs) with nibabel, SimpleITK, numpy/scipy and pyarrow.

Usage: python3 tests/python/check_volume.py DATASET_DIR

For every ok case:
- labels, CT and tissue volumes load in nibabel; shape, spacing and affine
  equal the manifest's (cases.parquet volume_affine, case.json volume); the
  affine's axes read R, A, S (nibabel's aff2axcodes);
- SimpleITK reads the same files in LPS (direction diag(-1, -1, 1), origin
  with x and y negated) with the same voxels, and the labels sit on the CT's
  grid voxel for voxel;
- the frame is anatomical: the proximal fragment (label 1) lies above the
  distal one (+z proximal);
- the labels are 0 and one value per fragment, each fragment's voxel count
  times the voxel volume is its mesh volume within 5 %;
- the HU of each tissue class lie in the configured ranges;
- each radiograph equals a numpy ray sum through the CT (rays from the
  projection matrix in case.json, scipy's trilinear map_coordinates) with
  normalised cross-correlation >= 0.99, and each fragment's mask covers the
  projections of that fragment's voxels (the mask and the CT agree).
"""
import json
import sys
from pathlib import Path

import nibabel as nib
import numpy as np
import pyarrow.parquet as pq
import SimpleITK as sitk
from PIL import Image
from scipy.ndimage import map_coordinates

MU_WATER_60KEV = 0.02059  # per mm, NIST XCOM


def ray_sums(ct, affine, proj, source, pixels, step, cols, rows):
    """The line integral of mu = mu_w (1 + HU/1000) from the source to each
    asked pixel's centre, rays from the projection matrix: the detector point
    of pixel (c, r) is where the back-projected ray M^-1 (c, r, 1) meets the
    detector, found as the point that projects there at the source distance
    set by the pixel geometry."""
    m = np.asarray(proj)[:, :3]
    inv_aff = np.linalg.inv(affine)
    mu = np.clip(1000.0 + ct.astype(np.float64), 0, None)
    out = np.zeros((len(rows), len(cols)))
    # Ray length: well past the volume (the source is about 1 m away).
    for a, r in enumerate(rows):
        for b, c in enumerate(cols):
            d = np.linalg.solve(m, np.array([c, r, 1.0]))
            d /= np.linalg.norm(d)
            ts = np.arange(0, 3000.0, step) + step / 2
            pts = source[None, :] + ts[:, None] * d[None, :]
            ijk = (inv_aff[:3, :3] @ pts.T) + inv_aff[:3, 3:4]
            inside = np.all((ijk >= -1) & (ijk <= np.array(ct.shape)[:, None]), axis=0)
            if not inside.any():
                continue
            v = map_coordinates(mu, ijk[:, inside], order=1, mode="constant", cval=0.0)
            out[a, b] = v.sum() * step
    return MU_WATER_60KEV * out / 1000.0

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
    labels = set(np.unique(data).tolist())
    n = len(case["fragments"])
    assert labels == set(range(n + 1)), (labels, n)
    v3 = float(np.prod(vol["spacing_mm"]))
    for k, frag in enumerate(case["fragments"]):
        got = float((data == k + 1).sum()) * v3
        rel = abs(got - frag["volume_mm3"]) / frag["volume_mm3"]
        assert rel < 0.05, (k, got, frag["volume_mm3"])
    ct = nib.load(root / vol["ct_path"])
    hu = np.asarray(ct.dataobj)
    assert hu.dtype == np.int16, hu.dtype
    assert np.allclose(ct.affine, img.affine)
    assert hu[data > 0].mean() > hu[data == 0].mean() + 500
    # RAS, and the same voxels through SimpleITK's LPS reading.
    assert nib.aff2axcodes(ct.affine) == ("R", "A", "S"), nib.aff2axcodes(ct.affine)
    assert np.allclose(zooms, vol["spacing_mm"]), (zooms, vol["spacing_mm"])
    for path, arr in [(vol["ct_path"], hu), (vol["labels_path"], data)]:
        im = sitk.ReadImage(str(root / path))
        assert im.GetSize() == tuple(vol["dims"]), (im.GetSize(), vol["dims"])
        assert np.allclose(im.GetDirection(), [-1, 0, 0, 0, -1, 0, 0, 0, 1]), im.GetDirection()
        o = np.array(vol["affine"])[:3, 3]
        assert np.allclose(im.GetOrigin(), [-o[0], -o[1], o[2]], atol=1e-3), (im.GetOrigin(), o)
        assert np.allclose(im.GetSpacing(), vol["spacing_mm"])
        # SimpleITK's array is (z, y, x); nibabel's (x, y, z).
        assert np.array_equal(sitk.GetArrayFromImage(im).transpose(2, 1, 0), arr), path
    # +z proximal: the proximal fragment above the distal one.
    zs = np.nonzero(data)[2]
    lab = data[np.nonzero(data)]
    assert zs[lab == 1].mean() > zs[lab == 2].mean(), "proximal fragment below the distal one"
    # HU per tissue class, against the configured values (blur and partial
    # volume spread them at the boundaries: medians, with room for that).
    tissue = np.asarray(nib.load(root / vol["tissue_path"]).dataobj)
    assert tissue.shape == hu.shape
    med = {t: float(np.median(hu[tissue == t])) for t in range(7) if (tissue == t).any()}
    assert set(med) == set(range(7)), f"tissue classes present: {sorted(med)}"
    assert med[0] < -950, med
    assert abs(med[3] - 50) < 20, med
    assert abs(med[2] - (-100)) < 40, med
    assert abs(med[4] - (-80)) < 80, med
    assert 1200 < med[6] < 1900, med
    canc = hu[tissue == 5].astype(float)
    assert 150 < canc.mean() < 500, canc.mean()
    # Radiographs: a numpy ray sum through the CT, and the masks on the CT.
    for r in vol.get("radiographs", []):
        pix = np.asarray(Image.open(root / r["path"])).astype(np.float64) / r["png_scale"]
        w, h = r["pixels"]
        assert pix.shape == (h, w), (pix.shape, r["pixels"])
        cols = list(range(4, w, 12))
        rows = list(range(4, h, 12))
        ours = pix[np.ix_(rows, cols)]
        theirs = ray_sums(hu, ct.affine, r["projection"], np.array(r["source_mm"]),
                          r["pixels"], 0.5 * min(vol["spacing_mm"]), cols, rows)
        a, b = ours - ours.mean(), theirs - theirs.mean()
        ncc = float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))
        assert ncc >= 0.99, f"{r['path']}: NCC {ncc:.4f} against the numpy ray sum"
        p = np.asarray(r["projection"])
        ijk = np.argwhere(data > 0)
        world = (ct.affine[:3, :3] @ ijk.T) + ct.affine[:3, 3:4]
        hom = p @ np.vstack([world, np.ones(world.shape[1])])
        cr = np.round(hom[:2] / hom[2]).astype(int)
        labs = data[tuple(ijk.T)]
        for m in r["masks"]:
            mask = np.asarray(Image.open(root / m["path"])) > 0
            assert mask.sum() == m["area"], (m["path"], mask.sum(), m["area"])
            sel = labs == m["fragment_id"] + 1
            c, rr = cr[0][sel], cr[1][sel]
            ok = (c >= 0) & (c < w) & (rr >= 0) & (rr < h)
            hit = mask[rr[ok], c[ok]].mean()
            assert hit > 0.97, f"{m['path']}: {hit:.3f} of the fragment's voxels project inside its mask"
        print(f"{r['path']}: NCC {ncc:.6f} against the numpy ray sum; masks on the CT")
    for m in vol["ct_meshes"]:
        assert (root / m).stat().st_size > 0
    checked += 1
assert checked > 0, "no ok case with a volume"
# The COCO files, read by pycocotools: every mask decodes to its PNG.
from pycocotools.coco import COCO  # noqa: E402
from pycocotools import mask as mask_util  # noqa: E402

annotated = 0
for split in ["train", "val", "test"]:
    path = root / "coco" / f"radiographs_{split}.json"
    if not any(r["radiographs"] for r in cases):
        break
    coco = COCO(str(path))
    for ann in coco.loadAnns(coco.getAnnIds()):
        img = coco.loadImgs(ann["image_id"])[0]
        assert (root / img["file_name"]).exists(), img["file_name"]
        m = coco.annToMask(ann).astype(bool)
        png = np.asarray(Image.open(root / ann["mask_path"])) > 0
        assert np.array_equal(m, png), ann["mask_path"]
        assert float(mask_util.area(mask_util.frPyObjects(ann["segmentation"], *ann["segmentation"]["size"]))) == ann["area"]
        ys, xs = np.nonzero(m)
        assert ann["bbox"] == [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]
        annotated += 1
if any(r["radiographs"] for r in cases):
    assert annotated > 0, "no COCO annotation"
    print(f"COCO: {annotated} fragment masks decode to their PNGs (pycocotools)")
print(f"volumes ok: {checked} cases (nibabel {nib.__version__}, SimpleITK {sitk.Version_VersionString()})")
