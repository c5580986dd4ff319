#!/usr/bin/env python3
"""Side by side: `bonefrac fracture --bone FILE` against splitting the same
mesh with a Manifold boolean (pip's manifold3d), whole processes, same
machine, same files.

    pip install manifold3d numpy
    cargo build --release --example subdivide
    python3 benches/manifold_split.py [--k 5 10] [--runs 3] [--bonefrac target/release/bonefrac]

For each k, `bones/llp26_femur_l_mean.ply` (6,642 faces) is subdivided into
k × k per face (examples/subdivide.rs: 166 k faces at k = 5, 664 k at
k = 10) and written as binary STL. The peer is a Python process that reads
that STL (numpy), builds a Manifold, splits it by the plane through the
middle of its long axis (split_by_plane) and writes both halves as binary
STL. bonefrac fractures it with an A3 transverse pattern at the middle of
the diaphysis (import, canal, cut both shells, close, two fragment PLYs and
case files). The two commands take turns, `--runs` rounds; the medians of wall time
and of CPU time (user + system, every thread; steadier on a loaded machine)
are printed with their ratios (Manifold / bonefrac: above 1, bonefrac is faster).
A `--cache DIR` is not used, so every bonefrac run imports the mesh.
"""

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PEER = r'''
import sys
import numpy as np
import manifold3d as m3d

def read_stl(path):
    data = open(path, "rb").read()
    n = int.from_bytes(data[80:84], "little")
    rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=n, offset=84)
    corners = np.ascontiguousarray(rec["v"].reshape(-1, 3))
    # Weld identical corners (unique over 12-byte rows, much faster than axis=0).
    _, first, inverse = np.unique(corners.view("V12").ravel(), return_index=True, return_inverse=True)
    return corners[first], inverse.reshape(-1, 3).astype(np.uint32)

def write_stl(path, verts, tris):
    tri = verts[tris]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    rec = np.zeros(len(tris), dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    rec["n"], rec["v"] = nrm, tri
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + len(tris).to_bytes(4, "little"))
        f.write(rec.tobytes())

verts, tris = read_stl(sys.argv[1])
solid = m3d.Manifold(m3d.Mesh(vert_properties=verts, tri_verts=tris))
if solid.status() != m3d.Error.NoError:
    sys.exit(f"not a manifold: {solid.status()}")
# The long axis: the largest principal direction of the vertices.
c = verts.mean(axis=0)
_, _, vt = np.linalg.svd(verts - c, full_matrices=False)
axis = vt[0]
a, b = solid.split_by_plane(axis.tolist(), float(c @ axis))
for part, name in ((a, "proximal.stl"), (b, "distal.stl")):
    mesh = part.to_mesh()
    write_stl(sys.argv[2] + "/" + name, np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))
'''


def run_s(cmd):
    """Wall and CPU (user + system, all threads) seconds of one run of `cmd`."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime


def median_s(cmds, runs):
    """Median wall and CPU seconds of each of `cmds` over `runs` rounds. The
    commands take turns within a round, so that a machine whose speed
    drifts (a shared VM's does, by a third over minutes) slows both alike."""
    times = [[] for _ in cmds]
    for _ in range(runs):
        for t, cmd in zip(times, cmds):
            t.append(run_s(cmd))
    return [(statistics.median(w for w, _ in t), statistics.median(c for _, c in t)) for t in times]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--k", type=int, nargs="+", default=[5, 10])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--bonefrac", default=str(ROOT / "target/release/bonefrac"))
    ap.add_argument("--subdivide", default=str(ROOT / "target/release/examples/subdivide"))
    args = ap.parse_args()
    base = ROOT / "bones/llp26_femur_l_mean.ply"
    pattern = ROOT / "tests/fixtures/patterns/a3_transverse.json"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        peer = tmp / "peer.py"
        peer.write_text(PEER)
        print(f"{'faces':>9} {'manifold wall s':>16} {'bonefrac wall s':>16} {'ratio':>6}   {'manifold cpu s':>15} {'bonefrac cpu s':>15} {'ratio':>6}")
        for k in args.k:
            mesh = tmp / f"femur_x{k}.stl"
            subprocess.run([args.subdivide, str(base), str(k), str(mesh)], check=True, stdout=subprocess.DEVNULL)
            faces = (mesh.stat().st_size - 84) // 50
            out_m, out_b = tmp / f"m{k}", tmp / f"b{k}"
            out_m.mkdir()
            (wm, cm), (wb, cb) = median_s(
                [
                    [sys.executable, str(peer), str(mesh), str(out_m)],
                    [args.bonefrac, "fracture", "--bone", f"{mesh}:kind=femur:side=left", "--pattern", str(pattern), "--out", str(out_b)],
                ],
                args.runs,
            )
            print(f"{faces:>9} {wm:>16.3f} {wb:>16.3f} {wm / wb:>6.2f}   {cm:>15.3f} {cb:>15.3f} {cm / cb:>6.2f}", flush=True)


if __name__ == "__main__":
    main()
