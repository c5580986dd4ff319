//! Cut + close + perturb on procedural femur shafts of the paper's sizes
//! (33 k and 335 k triangles) and 1 M, one thread: an A3 transverse and a C3
//! fragmentary segmental pattern from the rule tables.
//! Run: `cargo bench --bench fracture`.

use bonefrac::bone::{ShaftParams, shaft_bone};
use bonefrac::fracture::{FractureOptions, Placement, fracture};
use bonefrac::pattern::{AoType, Engine, Rules, TransverseParams, sample_transverse};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fracture");
    g.sample_size(20);
    let rules = Rules::embedded().expect("embedded rules");
    for target in [33_000usize, 335_000, 1_000_000] {
        let bone = shaft_bone(&ShaftParams {
            target_triangles: target,
            ..ShaftParams::default()
        })
        .unwrap();
        let tris = bone.mesh.face_count();
        let a3 = sample_transverse(
            &TransverseParams::default(),
            &mut rand_pcg::Pcg64::seed_from_u64(1),
        );
        let c3 = Engine::new(&rules, bone.meta.kind, AoType::C3)
            .expect("engine")
            .sample_valid(&mut rand_pcg::Pcg64::seed_from_u64(1), 200)
            .expect("a C3 pattern")
            .0;
        let v = 0.5 * (bone.diaphysis[0] + bone.diaphysis[1]);
        let placement = Placement {
            v_center: v,
            phi0: 0.4,
            radius: bone.profile_at(v).radius,
        };
        // The invariant checks are a test-time and --check cost, not part of cutting.
        let mut opts = FractureOptions::default();
        opts.check = false;
        for (name, pattern) in [("A3", &a3), ("C3", &c3)] {
            fracture(&bone, pattern, &placement, &FractureOptions::default(), 1)
                .expect("bench case must be valid");
            g.bench_function(format!("{name}/{tris}_triangles"), |b| {
                b.iter(|| {
                    fracture(black_box(&bone), black_box(pattern), &placement, &opts, 1).unwrap()
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
