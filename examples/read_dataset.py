#!/usr/bin/env python3
"""Read a bonefrac dataset: manifests with polars, fragments with trimesh.

    pip install polars pyarrow trimesh numpy
    python examples/read_dataset.py DATASET_DIR [--max-cases N]

Checks, for every ok case: each fragment loads, is watertight and has the
volume the manifest records, and the fragments' volumes add up to the intact
bone's volume; with displaced fragments, each displaced mesh is its pose
applied to the assembled mesh. Exits 1 on the first failed check, 0 otherwise.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import polars as pl
import trimesh

# Meshes are stored with float32 positions: volumes agree to about 1e-6
# relative in double precision inside bonefrac, to this after the round trip.
VOLUME_RTOL = 1e-4


def load_mesh(path: Path) -> trimesh.Trimesh:
    mesh = trimesh.load(path, force="mesh", process=False)
    if path.suffix == ".glb":
        # One primitive per label (vertices repeated per primitive) under a node
        # scale of 0.001 (metres): back to one shell in millimetres.
        mesh.apply_scale(1000.0)
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return mesh


def fail(msg: str) -> None:
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--max-cases", type=int, default=None, help="check only the first N ok cases")
    args = ap.parse_args()
    # Pin the published version: resolve the dataset link once and read every
    # file under the resolved folder, so a nightly run that publishes a new
    # version meanwhile cannot mix two versions into one read.
    root: Path = args.dataset.resolve()
    print(f"reading {args.dataset} = {root.name}")

    cases = pl.read_parquet(root / "cases.parquet")
    frags = pl.read_parquet(root / "fragments.parquet")
    print(f"{cases.height} cases, {frags.height} fragments")
    print(cases.group_by("ao_type", "status", "split").len().sort("ao_type", "status", "split"))

    # Schema essentials.
    for col, dtype in [("case_id", pl.UInt32), ("seed", pl.UInt64), ("status", pl.String), ("intact_volume_mm3", pl.Float64)]:
        if cases.schema.get(col) != dtype:
            fail(f"cases.parquet column {col} is {cases.schema.get(col)}, expected {dtype}")
    if any(c.endswith("_ms") for c in cases.columns):
        fail("timings belong in timings.parquet, not cases.parquet")

    ok = cases.filter(pl.col("status") == "ok").sort("case_id")
    if args.max_cases is not None:
        ok = ok.head(args.max_cases)
    for case in ok.iter_rows(named=True):
        rows = frags.filter(pl.col("case_id") == case["case_id"]).sort("fragment_id")
        if rows.height != case["fragments"]:
            fail(f"case {case['case_id']}: {rows.height} fragment rows, manifest says {case['fragments']}")
        total = 0.0
        for frag in rows.iter_rows(named=True):
            mesh = load_mesh(root / frag["path"])
            # Welding is not needed: bonefrac writes shared vertices.
            if not mesh.is_watertight:
                fail(f"{frag['path']}: not watertight")
            if not mesh.is_winding_consistent:
                fail(f"{frag['path']}: inconsistent winding")
            vol = float(mesh.volume)
            if not np.isclose(vol, frag["volume_mm3"], rtol=VOLUME_RTOL):
                fail(f"{frag['path']}: volume {vol:.3f} mm³, manifest {frag['volume_mm3']:.3f} mm³")
            total += vol
            if frag.get("displaced_path"):
                # displaced = pose · assembled, pose row-major 4×4.
                pose = np.asarray(frag["pose"], dtype=np.float64).reshape(4, 4)
                moved = load_mesh(root / frag["displaced_path"])
                if not np.allclose(trimesh.transform_points(mesh.vertices, pose), moved.vertices, atol=1e-2):
                    fail(f"{frag['displaced_path']}: not the pose applied to {frag['path']}")
        intact = case["intact_volume_mm3"]
        if not np.isclose(total, intact, rtol=VOLUME_RTOL):
            fail(f"case {case['case_id']}: fragments sum to {total:.3f} mm³, intact {intact:.3f} mm³")
        record = json.loads((root / case["path"] / "case.json").read_text())
        if record["input_hash"] != case["input_hash"]:
            fail(f"case {case['case_id']}: case.json and cases.parquet disagree on the input hash")
        print(f"case {case['case_id']:6d} {case['ao_code']:>6} {case['split']:>5}: "
              f"{rows.height} fragments, watertight, volumes add up ({total:.0f} mm³)")
    print("all checks passed")


if __name__ == "__main__":
    main()
