"""Independent check of a bonefrac dataset with trimesh, pyarrow and polars.

Usage: python3 tests/python/check_outputs.py DATASET_DIR

Every fragment must load as watertight and consistently wound in trimesh, and
the fragments of each case must add up to the intact bone's volume within
1e-6 relative. Both manifests must read with pyarrow and with polars.
"""
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import trimesh


def main(root: Path) -> int:
    cases = pl.read_parquet(root / "cases.parquet")
    frags = pl.read_parquet(root / "fragments.parquet")
    pq.read_table(root / "cases.parquet")
    pq.read_table(root / "fragments.parquet")
    assert frags.height > 0, "no fragments"
    for col in ["case_id", "fragment_id", "role", "area_outer_mm2", "area_canal_mm2",
                "area_fracture_mm2", "volume_mm3", "path"]:
        assert col in frags.columns, f"fragments.parquet lacks {col}"
    failures = 0
    for case in cases.filter(pl.col("status") == "ok").iter_rows(named=True):
        rows = frags.filter(pl.col("case_id") == case["case_id"])
        total = 0.0
        for fr in rows.iter_rows(named=True):
            m = trimesh.load(root / fr["path"], process=False, force="mesh")
            if not m.is_watertight or not m.is_winding_consistent:
                print(f"case {case['case_id']} fragment {fr['fragment_id']}: watertight={m.is_watertight} "
                      f"winding={m.is_winding_consistent}")
                failures += 1
            if m.volume <= 0:
                print(f"case {case['case_id']} fragment {fr['fragment_id']}: volume {m.volume} not positive")
                failures += 1
            total += m.volume
            if abs(m.volume - fr["volume_mm3"]) > 1e-4 * abs(fr["volume_mm3"]):
                print(f"fragment volume {m.volume} differs from manifest {fr['volume_mm3']}")
                failures += 1
        intact = case["intact_volume_mm3"]
        rel = abs(total - intact) / intact
        print(f"case {case['case_id']}: {rows.height} fragments, volume sum {total:.4f} vs intact {intact:.4f} "
              f"(relative {rel:.2e})")
        if rel > 1e-6:
            failures += 1
    for intact_path in sorted((root / "bones").glob("*.ply")):
        m = trimesh.load(intact_path, process=False, force="mesh")
        assert m.is_watertight and m.is_winding_consistent, f"{intact_path} not watertight"
        print(f"intact bone {intact_path.name}: {len(m.faces)} faces, volume {m.volume:.3f}")
    print("FAILED" if failures else "ok")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
