"""Independent check of `bonefrac bones inspect`'s surface fidelity.

For each single-shell mesh in bones/: import it with bonefrac (`bones export`
writes the built bone, `bones inspect --json` reports the distances), then
with numpy alone (no bonefrac code):
  - the distance from bonefrac's reported worst point (`max_at_mm`) to the
    input's triangles, by brute force, must equal the reported maximum;
  - 3000 random points on the built outer surface (area-weighted, label 1)
    give a median within 0.015 mm of bonefrac's and a maximum no larger
    than bonefrac's (+ 2 %, 0.02 mm): bonefrac samples densely.
Usage: check_fidelity.py BONEFRAC_BINARY REPO_DIR
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh


def point_triangle_distances(p, a, b, c):
    """Distances from one point p (3,) to triangles (a, b, c) (n, 3) each:
    the closest point by Ericson's region tests, vectorised."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        q = a + ab * (vb * denom)[:, None] + ac * (vc * denom)[:, None]  # interior
        # Edges.
        v_ab = d1 / (d1 - d3)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        q[m] = (a + ab * v_ab[:, None])[m]
        w_ac = d2 / (d2 - d6)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        q[m] = (a + ac * w_ac[:, None])[m]
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        q[m] = (b + (c - b) * w_bc[:, None])[m]
    # Vertices (the tests in Ericson's order take precedence).
    m = (d6 >= 0) & (d5 <= d6)
    q[m] = c[m]
    m = (d3 >= 0) & (d4 <= d3)
    q[m] = b[m]
    m = (d1 <= 0) & (d2 <= 0)
    q[m] = a[m]
    return np.linalg.norm(p - q, axis=1)


def main():
    binary, repo = sys.argv[1], Path(sys.argv[2])
    names = [
        "opensim_femur_r.stl",
        "opensim_tibia_r.stl",
        "opensim_fibula_r.stl",
        "opensim_humerus_r.stl",
        "opensim_radius_r.stl",
        "opensim_ulna_r.stl",
        "llp26_femur_l_mean.ply",
        "llp26_femur_l_sample1.ply",
    ]
    rng = np.random.default_rng(13)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            src = repo / "bones" / name
            out = Path(tmp) / (Path(name).stem + ".ply")
            report = json.loads(
                subprocess.run(
                    [binary, "bones", "inspect", str(src), "--json"],
                    check=True, capture_output=True, text=True,
                ).stdout
            )
            subprocess.run(
                [binary, "bones", "export", str(src), "--out", str(out)],
                check=True, capture_output=True,
            )
            d = report["surface"]["built_to_input"]
            inp = trimesh.load(src, process=False)
            tri = np.asarray(inp.vertices, dtype=float)[np.asarray(inp.faces)]
            a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
            # The reported worst point, measured by brute force.
            at = np.array(d["max_at_mm"])
            worst = point_triangle_distances(at, a, b, c).min()
            assert abs(worst - d["max_mm"]) < 1e-5, (name, worst, d["max_mm"])
            # Random points on the built outer surface.
            built = trimesh.load(out, process=False)
            labels = built.metadata["_ply_raw"]["face"]["data"]["label"]
            outer = np.asarray(built.faces)[np.asarray(labels).reshape(-1) == 1]
            bt = np.asarray(built.vertices, dtype=float)[outer]
            area = 0.5 * np.linalg.norm(
                np.cross(bt[:, 1] - bt[:, 0], bt[:, 2] - bt[:, 0]), axis=1
            )
            pick = rng.choice(len(bt), size=3000, p=area / area.sum())
            r1, r2 = rng.random(3000), rng.random(3000)
            flip = r1 + r2 > 1
            r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
            t = bt[pick]
            pts = t[:, 0] + (t[:, 1] - t[:, 0]) * r1[:, None] + (t[:, 2] - t[:, 0]) * r2[:, None]
            dist = np.array([point_triangle_distances(p, a, b, c).min() for p in pts])
            med, mx = float(np.median(dist)), float(dist.max())
            print(
                f"{name}: bonefrac median {d['median_mm']:.4f} max {d['max_mm']:.4f} mm; "
                f"numpy (3000 random points) median {med:.4f} max {mx:.4f}; worst point {worst:.5f}"
            )
            assert abs(med - d["median_mm"]) < 0.015, (name, med, d["median_mm"])
            assert mx <= d["max_mm"] * 1.02 + 0.02, (name, mx, d["max_mm"])
    print("fidelity: bonefrac's distances agree with numpy's on", len(names), "meshes")


if __name__ == "__main__":
    main()
