"""Pictures of a dataset's synthetic CTs and radiographs, one PNG per case.

Usage: python3 examples/render_imaging.py DATASET_DIR OUT_DIR

For the first ok case with a volume of each bone kind: `<bone>_ct.png` (axial slices at mid-shaft
and near both ends, and a coronal slice, window -200..1600 HU, proximal at
the top, the patient's right on the left as a radiologist reads them) and
`<bone>_xray.png` (each radiograph with its fragments' masks outlined, one
colour per fragment, and the fracture surfaces' mask in white). Needs
nibabel, numpy, pillow, pyarrow and matplotlib.
"""
import json
import sys
from pathlib import Path

import matplotlib
import nibabel as nib
import numpy as np
import pyarrow.parquet as pq
from PIL import Image

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

root, out = Path(sys.argv[1]), Path(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
done = set()
for row in pq.read_table(root / "cases.parquet").to_pylist():
    if row["status"] != "ok" or not row["ct_path"] or row["bone"] in done:
        continue
    done.add(row["bone"])
    case = json.loads((root / row["path"] / "case.json").read_text())
    vol = case["volume"]
    ct = np.asarray(nib.load(root / vol["ct_path"]).dataobj)
    labels = np.asarray(nib.load(root / vol["labels_path"]).dataobj)
    sp = vol["spacing_mm"]
    z = np.nonzero(labels.any(axis=(0, 1)))[0]
    z0, z1 = z[0], z[-1]
    # Display: x (RAS +x = patient's right) to the left, y anterior up.
    axial = lambda k: ct[:, :, k].T[::-1, ::-1]
    window = dict(cmap="gray", vmin=-200, vmax=1600)
    fig, ax = plt.subplots(1, 4, figsize=(20, 6))
    for a, k, name in [(ax[0], z0 + (z1 - z0) // 30, "distal end"),
                       (ax[1], (z0 + z1) // 2, "mid-shaft"),
                       (ax[2], z1 - (z1 - z0) // 12, "proximal end")]:
        a.imshow(axial(k), **window)
        a.set_title(f"axial, {name}")
        a.axis("off")
    j = int(np.median(np.nonzero(labels)[1]))
    ax[3].imshow(ct[:, j, :].T[::-1, ::-1], aspect=sp[2] / sp[0], **window)
    ax[3].set_title("coronal")
    ax[3].axis("off")
    fig.suptitle(f"{row['bone']} case {row['case_id']} ({row['ao_code']}, displaced): synthetic CT, {sp} mm")
    plt.tight_layout()
    plt.savefig(out / f"{row['bone']}_ct.png", dpi=60)
    plt.close(fig)
    rads = vol["radiographs"]
    fig, ax = plt.subplots(1, len(rads), figsize=(6 * len(rads), 7))
    for a, r in zip(np.atleast_1d(ax), rads):
        a.imshow(np.asarray(Image.open(root / r["path"])), cmap="gray")
        for k, m in enumerate(r["masks"]):
            mask = np.asarray(Image.open(root / m["path"])) > 0
            a.contour(mask, levels=[0.5], colors=["tab:red", "tab:green", "tab:blue", "tab:orange", "tab:purple"][k % 5], linewidths=1)
        frac = np.asarray(Image.open(root / r["fracture_mask"])) > 0
        a.contour(frac, levels=[0.5], colors="white", linewidths=0.6)
        a.set_title(f"{r['view']}: {r['pixels'][0]}×{r['pixels'][1]} px at {r['pixel_mm']:.2f} mm")
        a.axis("off")
    plt.tight_layout()
    plt.savefig(out / f"{row['bone']}_xray.png", dpi=60)
    plt.close(fig)
    print(f"{row['bone']}: {out / (row['bone'] + '_ct.png')}, {out / (row['bone'] + '_xray.png')}")
