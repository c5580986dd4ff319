//! Sample + validate + classify throughput of the pattern engine, per type
//! (femur rules). One iteration = one accepted pattern, rejections included.

use bonefrac::bone::BoneKind;
use bonefrac::pattern::{AoType, Engine, Rules};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::hint::black_box;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let rules = Rules::embedded().expect("embedded rules");
    let mut g = c.benchmark_group("patterns");
    g.throughput(Throughput::Elements(1));
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));
    g.sample_size(30);
    for ao in AoType::ALL {
        let e = Engine::new(&rules, BoneKind::Femur, ao).expect("engine");
        let mut rng = Pcg64::seed_from_u64(7);
        g.bench_function(format!("sample_valid_{}", ao.code()), |b| {
            b.iter(|| black_box(e.sample_valid(&mut rng, 1000).expect("accepted")))
        });
    }
    // The parts, for A3 and C3.
    for ao in [AoType::A3, AoType::C3] {
        let e = Engine::new(&rules, BoneKind::Femur, ao).expect("engine");
        let mut rng = Pcg64::seed_from_u64(9);
        g.bench_function(format!("sample_only_{}", ao.code()), |b| {
            b.iter(|| black_box(e.sample(&mut rng)))
        });
        let p = e.sample(&mut rng);
        g.bench_function(format!("evaluate_only_{}", ao.code()), |b| {
            b.iter(|| black_box(e.evaluate(black_box(&p))))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
