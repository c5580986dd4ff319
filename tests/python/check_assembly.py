#!/usr/bin/env python3
"""Read a bonefrac dataset's assembly layout the way the reassembly benchmarks do.

Usage: check_assembly.py DATASET_DIR

Reimplements, from each project's loader code (the files named in
src/dataset/assembly.rs and docs/assembly.md), the folder walk and the
sampling, reads every train and val sample (and test) and checks them
against cases.parquet / fragments.parquet:

- multi_part_assembly GeometryPartDataset._read_data / _get_pcs (also the
  walk of PuzzleFusion++ and DiffAssemble): DATA_DIR/<subset>.<split>.txt,
  object folders, sub-folders containing 'fractured' or 'mode',
  len(os.listdir()) parts in [2, 20], trimesh.load each file in sorted order,
  trimesh.sample.sample_surface(mesh, 1000) per part;
- Jigsaw AllPieceMatchingDataset: trimesh.load(force="mesh"), 5000 points per
  object split by area with at least 30 per part (sample_reweighted_points_by_areas);
- DiffAssemble: the category is line.split("/")[1];
- GARF scripts/process_breakingbad.py read_data_list / process_obj (flavour
  garf): data_split/<subset>.<split>.txt, *.ply pieces;
- Rectified Point Flow PointCloudDataset._build_fragment_list /
  _load_from_folder (flavour rpf): data_split/<split>.txt listing samples,
  glob *.ply, trimesh.exchange.ply.load_ply.

Exits non-zero on the first mismatch.
"""

import glob
import json
import os
import sys
import tomllib

import numpy as np
import pyarrow.parquet as pq
import trimesh
from trimesh.exchange.ply import load_ply

MIN_PARTS, MAX_PARTS = 2, 20  # the Breaking Bad loaders' defaults
PER_PART, PER_OBJECT, MIN_PART_POINTS = 1000, 5000, 30


def fail(msg):
    print(f"check_assembly: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def bb_read_data(data_dir, data_fn, category=""):
    """multi_part_assembly GeometryPartDataset._read_data, verbatim logic."""
    with open(os.path.join(data_dir, data_fn), "r") as f:
        mesh_list = [line.strip() for line in f.readlines()]
        if category:
            mesh_list = [line for line in mesh_list if category in line.split("/")]
    data_list = []
    for mesh in mesh_list:
        mesh_dir = os.path.join(data_dir, mesh)
        if not os.path.isdir(mesh_dir):
            fail(f"{mesh} does not exist")
        for frac in os.listdir(mesh_dir):
            if "fractured" not in frac and "mode" not in frac:
                continue
            frac = os.path.join(mesh, frac)
            num_parts = len(os.listdir(os.path.join(data_dir, frac)))
            if MIN_PARTS <= num_parts <= MAX_PARTS:
                data_list.append(frac)
    return data_list


def bb_get_meshes(data_dir, data_folder, force=None):
    """_get_pcs: every file of the sample folder, string-sorted, trimesh.load."""
    data_folder = os.path.join(data_dir, data_folder)
    mesh_files = os.listdir(data_folder)
    mesh_files.sort()
    if not MIN_PARTS <= len(mesh_files) <= MAX_PARTS:
        raise ValueError
    kw = {"force": force} if force else {}
    return mesh_files, [trimesh.load(os.path.join(data_folder, m), **kw) for m in mesh_files]


def jigsaw_points_by_areas(areas, num_points, min_part_point):
    """Jigsaw sample_points_by_areas + sample_reweighted_points_by_areas."""
    total_area = np.sum(areas)
    nps = np.ceil(areas * num_points / total_area).astype(np.int32)
    nps[np.argmax(nps)] -= np.sum(nps) - num_points
    delta = 0
    for i in range(len(nps)):
        if nps[i] < min_part_point:
            delta += min_part_point - nps[i]
            nps[i] = min_part_point
    while delta > 0:
        k = np.argmax(nps)
        if nps[k] - delta >= min_part_point:
            nps[k] -= delta
            delta = 0
        else:
            delta -= nps[k] - min_part_point
            nps[k] = min_part_point
    return np.array(nps, dtype=np.int64)


def garf_read_data_list(base_path, splits_path, categories, splits=("train", "val")):
    """GARF scripts/process_breakingbad.py read_data_list."""
    data_list = {}
    for category in categories:
        data_list[category] = {}
        for split in splits:
            data_list[category][split] = []
            with open(f"{splits_path}/{category}.{split}.txt", "r", encoding="utf-8") as f:
                lines = [line.strip() for line in f.readlines()]
            for line in lines:
                obj_path = os.path.join(base_path, line)
                if not os.path.exists(obj_path):
                    fail(f"GARF: missing {obj_path}")
                fractures = os.listdir(obj_path)
                if all([x.endswith(".obj") or x.endswith(".ply") for x in fractures]):
                    data_list[category][split].append(line)
                    continue
                fractures = filter(lambda x: x.startswith("fractured") or x.startswith("mode"), fractures)
                for fracture in fractures:
                    data_list[category][split].append(os.path.join(line, fracture))
    return data_list


def rpf_fragment_list(data_path, split, min_parts=2, max_parts=64):
    """Rectified Point Flow PointCloudDataset._build_fragment_list (folder)."""
    split_file = os.path.join(data_path, "data_split", f"{split}.txt")
    with open(split_file, "r") as f:
        frags = [line.strip() for line in f if line.strip()]
    out = []
    for frag in frags:
        parts = glob.glob(os.path.join(data_path, frag, "*.ply"))
        if min_parts <= len(parts) <= max_parts:
            out.append(frag)
    return out


def main(root):
    with open(os.path.join(root, "config.toml"), "rb") as f:
        cfg = tomllib.load(f)
    acfg = cfg["output"]["assembly"]
    per_object = cfg["output"].get("points_per_object", 0)
    cases = pq.read_table(os.path.join(root, "cases.parquet")).to_pylist()
    frags = pq.read_table(os.path.join(root, "fragments.parquet")).to_pylist()
    by_case = {}
    for f in frags:
        by_case.setdefault(f["case_id"], []).append(f)
    ok = [c for c in cases if c["status"] == "ok"]
    if not ok or not all(c["assembly_path"] for c in ok):
        fail("no ok case, or an ok case without assembly_path (is output.assembly enabled?)")
    data_dir = os.path.join(root, "assembly")
    subset = ok[0]["assembly_path"].split("/")[1]
    flavour = acfg["flavour"]
    unit = acfg["scale"] == "unit"
    if subset != acfg["subset"]:
        fail(f"assembly_path subset {subset}, config {acfg['subset']}")
    by_path = {c["assembly_path"][len("assembly/"):]: c for c in ok}

    counts = {}
    rng_state = np.random.get_state()
    np.random.seed(0)
    for split in ("train", "val", "test"):
        expected = sorted(p for p, c in by_path.items() if c["assembly_split"] == split
                          and MIN_PARTS <= c["fragments"] <= MAX_PARTS)
        got = bb_read_data(data_dir, f"{subset}.{split}.txt")
        if sorted(got) != expected:
            fail(f"{split}: the walk found {len(got)} samples, the manifest has {len(expected)}")
        # Objects are whole in one split.
        for line in open(os.path.join(data_dir, f"{subset}.{split}.txt")):
            parts = line.strip().split("/")
            if len(parts) != 3 or parts[0] != subset:
                fail(f"{split} list line {line!r} is not <subset>/<Category>/<object>")
        for sample in got:
            c = by_path[sample]
            rows = sorted(by_case[c["case_id"]], key=lambda r: r["fragment_id"])
            # DiffAssemble's and PuzzleFusion++'s category.
            if sample.split("/")[1] != c["bone"]:
                fail(f"{sample}: category {sample.split('/')[1]} is not the bone {c['bone']}")
            names, meshes = bb_get_meshes(data_dir, sample)
            if len(meshes) != c["fragments"]:
                fail(f"{sample}: {len(meshes)} parts, manifest {c['fragments']}")
            # multi_part_assembly: 1000 points per part.
            for m in meshes:
                if not isinstance(m, trimesh.Trimesh):
                    fail(f"{sample}: trimesh.load gave {type(m).__name__}, not a Trimesh")
                pts, _ = trimesh.sample.sample_surface(m, PER_PART)
                if pts.shape != (PER_PART, 3):
                    fail(f"{sample}: sampled {pts.shape}")
            # Jigsaw: force="mesh", 5000 points over the object by area.
            _, jm = bb_get_meshes(data_dir, sample, force="mesh")
            areas = np.array([m.area for m in jm])
            nps = jigsaw_points_by_areas(areas, PER_OBJECT, MIN_PART_POINTS)
            if nps.sum() != PER_OBJECT or nps.min() < MIN_PART_POINTS:
                fail(f"{sample}: Jigsaw allocation {nps}")
            s = c["assembly_scale"]
            off = np.array([c["assembly_offset_x"], c["assembly_offset_y"], c["assembly_offset_z"]])
            lo = np.full(3, np.inf)
            hi = np.full(3, -np.inf)
            for k, (name, m, r) in enumerate(zip(names, meshes, rows)):
                if r["assembly_path"] != f"assembly/{sample}/{name}":
                    fail(f"{sample}: piece {k} is {name}, fragments.parquet says {r['assembly_path']}")
                if not m.is_watertight:
                    fail(f"{sample}/{name}: not watertight")
                want = r["volume_mm3"] * s ** 3
                if abs(m.volume - want) > 1e-4 * abs(want):
                    fail(f"{sample}/{name}: volume {m.volume}, manifest {want}")
                # Back to millimetres: one multiplication (and the offset).
                mm = (m.vertices - off) / s
                bmin = np.array([r["bbox_min_x"], r["bbox_min_y"], r["bbox_min_z"]])
                bmax = np.array([r["bbox_max_x"], r["bbox_max_y"], r["bbox_max_z"]])
                if np.abs(mm.min(0) - bmin).max() > 1e-3 or np.abs(mm.max(0) - bmax).max() > 1e-3:
                    fail(f"{sample}/{name}: bounding box back in mm {mm.min(0)}..{mm.max(0)}, manifest {bmin}..{bmax}")
                lo, hi = np.minimum(lo, m.vertices.min(0)), np.maximum(hi, m.vertices.max(0))
            if unit:
                if abs((hi - lo).max() - 1.0) > 1e-5 or np.abs(lo + hi).max() > 1e-5:
                    fail(f"{sample}: the unit box is {lo}..{hi}")
            counts[split] = counts.get(split, 0) + 1
        print(f"breaking bad walk, {split}: {len(got)} samples (manifest: {len(expected)}) ok")

    # Per-point labels and the object cloud, as written in the case folders.
    for c in ok:
        rows = sorted(by_case[c["case_id"]], key=lambda r: r["fragment_id"])
        if c.get("points_path"):
            with open(os.path.join(root, c["points_path"]), "rb") as f:
                ply = load_ply(f)
            v = ply["metadata"]["_ply_raw"]["vertex"]["data"]
            areas = np.array([r["area_outer_mm2"] + r["area_canal_mm2"] + r["area_fracture_mm2"] for r in rows])
            nps = jigsaw_points_by_areas(areas, per_object, MIN_PART_POINTS) if len(rows) * MIN_PART_POINTS < per_object else None
            got = np.array([(v["fragment"] == r["fragment_id"]).sum() for r in rows])
            if nps is not None and not np.array_equal(got, nps):
                fail(f"case {c['case_id']}: object points per fragment {got}, Jigsaw's allocation {nps}")
            if not set(np.unique(v["label"])) <= {1, 2, 3} or 3 not in v["label"]:
                fail(f"case {c['case_id']}: object point labels {np.unique(v['label'])}")
    np.random.set_state(rng_state)

    if flavour == "garf":
        here = os.getcwd()
        os.chdir(data_dir)
        try:
            dl = garf_read_data_list(".", "./data_split", [subset])
        finally:
            os.chdir(here)
        for split in ("train", "val"):
            names = dl[subset][split]
            expected = sorted(p for p, c in by_path.items() if c["assembly_split"] == split)
            if sorted(n.lstrip("./") for n in names) != expected:
                fail(f"GARF {split}: {len(names)} samples, manifest {len(expected)}")
            for n in names:
                pieces = [p for p in os.listdir(os.path.join(data_dir, n)) if p.endswith(".ply")]
                meshes = [trimesh.load(os.path.join(data_dir, n, p)) for p in pieces]
                if len(meshes) != by_path[n]["fragments"] or not all(m.is_watertight for m in meshes):
                    fail(f"GARF {n}: {len(meshes)} pieces")
            print(f"GARF read_data_list, {split}: {len(names)} samples (manifest: {len(expected)}) ok")
    if flavour == "rpf":
        for split in ("train", "val", "test"):
            got = rpf_fragment_list(data_dir, split)
            expected = sorted(p for p, c in by_path.items() if c["assembly_split"] == split)
            if sorted(got) != expected:
                fail(f"RPF {split}: {len(got)} samples, manifest {len(expected)}")
            for frag in got:
                files = sorted(glob.glob(os.path.join(data_dir, frag, "*.ply")))
                for p in files:
                    with open(p, "rb") as f:
                        d = load_ply(f)
                    m = trimesh.Trimesh(vertices=d["vertices"], faces=d["faces"], process=False)
                    if len(m.faces) == 0 or m.area <= 0:
                        fail(f"RPF {p}: empty")
            print(f"Rectified Point Flow list, {split}: {len(got)} samples (manifest: {len(expected)}) ok")
    total = sum(counts.values())
    print(json.dumps({"dataset": root, "flavour": flavour, "unit": unit, "ok_cases": len(ok),
                      "samples_read": counts, "samples_total": total}))
    if total != len([c for c in ok if MIN_PARTS <= c["fragments"] <= MAX_PARTS]):
        fail(f"read {total} samples, the manifest has {len(ok)} ok cases")


if __name__ == "__main__":
    main(sys.argv[1])
