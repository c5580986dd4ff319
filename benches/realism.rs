//! Extraction and volume writing at the sizes, one case each:
//! `extract/labelled` and `extract/ct_like` (a B2 case on a procedural femur
//! of 100 k triangles: surfaces found, both layers charted, lines joined,
//! classified), and `volume/femur_0.5mm` (the whole femur's fragments
//! voxelised at 0.5 mm and written as a gzipped NIfTI label volume), plus
//! `volume/ct_like_meshes` (iso-surfaces of the same volume).
//! Run: `cargo bench --bench realism [-- FILTER]`.

use bonefrac::bone::{BoneKind, ProceduralSpec, Resolution, procedural_bone};
use bonefrac::extract::{ExtractOptions, ShaftFrame, extract, find_surfaces};
use bonefrac::fracture::{FractureOptions, PreparedBone};
use bonefrac::pattern::{AoType, Rules};
use bonefrac::roundtrip::make_case;
use bonefrac::volume::{ct_like_meshes, grid_around, labels_nifti_bytes, voxelize};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("realism");
    g.sample_size(10);
    let rules = Rules::embedded().expect("embedded rules");
    let mut spec = ProceduralSpec::new(BoneKind::Femur);
    spec.resolution = Resolution::Triangles(100_000);
    let bone = procedural_bone(&spec).expect("procedural femur");
    let tris = bone.mesh.face_count();
    let frame = ShaftFrame::of_bone(&bone);
    let pb = PreparedBone::new(bone).expect("prepared");
    let case = make_case(&pb, &rules, AoType::B2, 3, &FractureOptions::default()).expect("case");
    let frag_tris: usize = case
        .fractured
        .fragments
        .iter()
        .map(|f| f.mesh.face_count())
        .sum();
    println!("realism: femur of {tris} triangles, fragments {frag_tris} triangles");
    let meshes: Vec<_> = case
        .fractured
        .fragments
        .iter()
        .map(|f| f.mesh.clone())
        .collect();
    let opts = ExtractOptions::default();
    g.bench_function("extract/labelled_100k", |b| {
        b.iter(|| {
            let s: Vec<_> = meshes
                .iter()
                .map(|m| find_surfaces(m.clone(), &frame, "f").unwrap())
                .collect();
            black_box(extract(&s, &frame, Some(case.placement), &opts).unwrap())
        })
    });
    let refs: Vec<_> = meshes.iter().collect();
    let grid = grid_around(&refs, 0.5, 2.0).expect("grid");
    println!(
        "realism: volume {:?} voxels at 0.5 mm ({:.1} M)",
        grid.dims,
        grid.len() as f64 / 1e6
    );
    g.bench_function("volume/femur_0.5mm_labels_nifti", |b| {
        b.iter(|| {
            let v = voxelize(&refs, grid).unwrap();
            black_box(labels_nifti_bytes(&v.grid, &v.labels, "bench").unwrap())
        })
    });
    let vol = voxelize(&refs, grid).unwrap();
    let ct = ct_like_meshes(&vol, 4);
    let ct_tris: usize = ct.iter().map(|m| m.face_count()).sum();
    println!("realism: CT-like meshes {ct_tris} triangles");
    g.bench_function("volume/ct_like_meshes", |b| {
        b.iter(|| black_box(ct_like_meshes(&vol, 4)))
    });
    g.bench_function("extract/ct_like", |b| {
        b.iter(|| {
            let s: Vec<_> = ct
                .iter()
                .map(|m| find_surfaces(m.clone(), &frame, "f").unwrap())
                .collect();
            black_box(extract(&s, &frame, Some(case.placement), &opts).unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
