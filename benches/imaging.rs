//! The synthetic CT and its radiographs, on a B2 fracture of a 100 k-triangle
//! procedural femur (assembled), one thread: each stage's median printed
//! (voxelise on the CT's grid; the whole CT; the NIfTI bytes at gzip 1 and
//! uncompressed; one 512 × 512 AP radiograph), then criterion on the CT and
//! the radiograph. Run: `cargo bench --bench imaging [-- FILTER]`; set
//! `IMAGING_VOXEL_MM` for another voxel size (default 0.5).

use bonefrac::bone::{BoneKind, ProceduralSpec, Resolution, procedural_bone};
use bonefrac::fracture::{FractureOptions, PreparedBone};
use bonefrac::imaging::{RadiographOptions, View, render_ct, render_view};
use bonefrac::pattern::{AoType, Rules};
use bonefrac::volume::{VolumeOptions, ct_nifti_bytes, voxelize};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn median(mut f: impl FnMut(), runs: usize) -> f64 {
    let mut v: Vec<f64> = (0..runs)
        .map(|_| {
            let t0 = std::time::Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(c: &mut Criterion) {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .ok();
    let rules = Rules::embedded().expect("embedded rules");
    let mut spec = ProceduralSpec::new(BoneKind::Femur);
    spec.resolution = Resolution::Triangles(100_000);
    let prepared = PreparedBone::new(procedural_bone(&spec).expect("femur")).expect("prepared");
    let case = bonefrac::roundtrip::make_case(
        &prepared,
        &rules,
        AoType::B2,
        4,
        &FractureOptions::default(),
    )
    .expect("a B2 case");
    let meshes: Vec<_> = case.fractured.fragments.iter().map(|f| &f.mesh).collect();
    let voxel: f64 = std::env::var("IMAGING_VOXEL_MM")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.5);
    let opts = VolumeOptions {
        voxel_mm: voxel,
        ..VolumeOptions::default()
    };
    let ct = render_ct(&meshes, &[], BoneKind::Femur, &opts, 1).expect("ct");
    let tris: usize = meshes.iter().map(|m| m.triangles.len()).sum();
    let n = ct.grid.len();
    let labels = median(|| drop(black_box(voxelize(&meshes, ct.grid).unwrap())), 3);
    let full = median(
        || {
            drop(black_box(
                render_ct(&meshes, &[], BoneKind::Femur, &opts, 1).unwrap(),
            ))
        },
        3,
    );
    let gz = median(
        || {
            drop(black_box(
                ct_nifti_bytes(&ct.grid, &ct.hu, "b", Some(1)).unwrap(),
            ))
        },
        3,
    );
    let raw = median(
        || {
            drop(black_box(
                ct_nifti_bytes(&ct.grid, &ct.hu, "b", None).unwrap(),
            ))
        },
        3,
    );
    let view = View::default();
    let r = RadiographOptions::default();
    let xray = median(
        || {
            drop(black_box(render_view(
                &ct.grid, &ct.hu, &meshes, &view, &r, 1,
            )))
        },
        3,
    );
    println!(
        "imaging: {tris} fragment triangles, {:?} voxels ({:.1} M) at {voxel} mm, one thread: labels {:.2} s, CT (labels, tissues, texture, blur, noise) {:.2} s, NIfTI gzip-1 {:.2} s / uncompressed {:.2} s, AP 512² radiograph {:.0} ms",
        ct.grid.dims,
        n as f64 / 1e6,
        labels,
        full,
        gz,
        raw,
        xray * 1e3
    );
    let mut g = c.benchmark_group("imaging");
    g.sample_size(10);
    g.bench_function(format!("ct/{voxel}mm"), |b| {
        b.iter(|| render_ct(black_box(&meshes), &[], BoneKind::Femur, &opts, 1).unwrap())
    });
    g.bench_function("radiograph/ap_512", |b| {
        b.iter(|| render_view(&ct.grid, black_box(&ct.hu), &meshes, &view, &r, 1))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
