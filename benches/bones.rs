//! Bone library benchmarks: procedural generation at 100 k and 1 M
//! triangles, and import + refine + canal for each shared mesh. Prints the
//! median wall time of a few runs of each case (a plain timing harness, so a
//! 1 M-triangle case does not need criterion's ten samples).
//!
//! CT-sized imports: `llp26_femur_l_mean.ply` (6,642 faces) subdivided
//! uniformly (`mesh::subdivide`, k = 5, 10, 20: 166 k, 664 k and 2.66 M
//! faces, the same surface), written as binary STL and imported from the
//! file, beside the time to read that file alone.
//!
//! `cargo bench --bench bones [-- FILTER]` (add `--profile dev` on a shared machine).

use bonefrac::bone::{
    BoneKind, ImportOptions, ProceduralSpec, Resolution, import_bone, procedural_bone,
};
use bonefrac::mesh::io::{read_mesh, write_mesh};
use bonefrac::mesh::subdivide;
use std::path::Path;
use std::time::Instant;

fn median_ms(runs: usize, f: impl FnMut() -> usize) -> (f64, usize) {
    let (wall, _, n) = median_wall_cpu_ms(runs, f);
    (wall, n)
}

/// CPU time of every thread of this process so far, ns (the first field of
/// each `/proc/self/task/*/schedstat`; 0 where there is no /proc).
fn cpu_ns() -> u64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// Medians of the wall time and of the CPU time (all threads; steadier on
/// a loaded machine) of `runs` runs, ms, and the last run's count.
fn median_wall_cpu_ms(runs: usize, mut f: impl FnMut() -> usize) -> (f64, f64, usize) {
    let (mut t, mut c) = (Vec::with_capacity(runs), Vec::with_capacity(runs));
    let mut n = 0;
    for _ in 0..runs {
        let (t0, c0) = (Instant::now(), cpu_ns());
        n = std::hint::black_box(f());
        t.push(t0.elapsed().as_secs_f64() * 1e3);
        c.push((cpu_ns() - c0) as f64 * 1e-6);
    }
    t.sort_by(f64::total_cmp);
    c.sort_by(f64::total_cmp);
    (t[t.len() / 2], c[c.len() / 2], n)
}

fn main() {
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let want = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));
    for kind in [BoneKind::Femur, BoneKind::Tibia, BoneKind::Ulna] {
        for (tris, runs) in [(100_000usize, 5), (390_000, 3), (1_000_000, 3)] {
            let name = format!("procedural/{}_{}k", kind.name(), tris / 1000);
            if !want(&name) {
                continue;
            }
            let mut s = ProceduralSpec::new(kind);
            s.resolution = Resolution::Triangles(tris);
            let (ms, n) = median_ms(runs, || procedural_bone(&s).unwrap().mesh.face_count());
            println!("{name:<48} median {ms:>9.1} ms over {runs} runs, {n} triangles");
        }
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("bones");
    let files = [
        ("opensim_femur_r.stl", None),
        ("opensim_tibia_r.stl", None),
        ("opensim_fibula_r.stl", None),
        ("opensim_humerus_r.stl", None),
        ("opensim_radius_r.stl", None),
        ("opensim_ulna_r.stl", None),
        ("llp26_femur_l_mean.ply", None),
        ("llp26_femur_l_sample1.ply", None),
        ("llp26_tibia_fibula_l_mean.ply", Some(0)),
        ("llp26_tibia_fibula_l_mean.ply", Some(1)),
    ];
    for (file, comp) in files {
        let name = match comp {
            Some(c) => format!("import/{file}:component={c}"),
            None => format!("import/{file}"),
        };
        if !want(&name) {
            continue;
        }
        let mut o = ImportOptions::default();
        o.component = comp;
        let path = dir.join(file);
        let (ms, n) = median_ms(5, || import_bone(&path, &o).unwrap().0.mesh.face_count());
        println!("{name:<48} median {ms:>9.1} ms over 5 runs, {n} triangles (edge 1.5 mm)");
    }
    let tmp = tempfile::tempdir().expect("temporary folder");
    for (k, runs) in [(5u32, 7usize), (10, 5), (20, 3)] {
        let base = dir.join("llp26_femur_l_mean.ply");
        let faces = 6642 * (k * k) as usize;
        let read_name = format!("read/femur_{}k", faces / 1000);
        let import_name = format!("import/femur_{}k", faces / 1000);
        if !want(&read_name) && !want(&import_name) {
            continue;
        }
        let fine = subdivide(&read_mesh(&base).unwrap(), k);
        let path = tmp.path().join(format!("llp26_femur_l_mean_x{k}.stl"));
        write_mesh(&fine, &path).unwrap();
        drop(fine);
        if want(&read_name) {
            let (ms, cpu, n) = median_wall_cpu_ms(runs, || read_mesh(&path).unwrap().face_count());
            println!(
                "{read_name:<48} median {ms:>9.1} ms (cpu {cpu:>9.1} ms) over {runs} runs, {n} triangles (binary STL)"
            );
        }
        if want(&import_name) {
            let o = ImportOptions::default();
            let (ms, cpu, n) =
                median_wall_cpu_ms(runs, || import_bone(&path, &o).unwrap().0.mesh.face_count());
            println!(
                "{import_name:<48} median {ms:>9.1} ms (cpu {cpu:>9.1} ms) over {runs} runs, {n} triangles out"
            );
        }
    }
}
