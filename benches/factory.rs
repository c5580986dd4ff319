//! Factory throughput: cases per second on a 100 k-triangle shaft with every
//! output written (PLY + OBJ + STL fragments, 2048-point clouds, intact bone,
//! assembly layout, manifests), at 1 and 2 worker threads.
//!
//! `cargo bench --bench factory`; criterion reports the median time per run
//! of `CASES` cases, and the throughput in cases per second.

use bonefrac::config::Config;
use bonefrac::pipeline::{GenerateOptions, NoProgress, generate};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::path::Path;

const CASES: u32 = 8;

fn config() -> Config {
    let text = format!(
        r#"[dataset]
name = "bench"
cases = {CASES}
seed = 3
[bone]
target_triangles = 100000
[output]
formats = ["ply", "obj", "stl"]
intact = true
points_per_fragment = 2048
assembly = true
"#
    );
    Config::parse(&text, Path::new("<bench>")).expect("bench config")
}

fn factory(c: &mut Criterion) {
    let cfg = config();
    let root = std::env::temp_dir().join(format!("bonefrac-bench-{}", std::process::id()));
    let mut group = c.benchmark_group("factory");
    group.sample_size(10);
    group.throughput(Throughput::Elements(CASES as u64));
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        let out = root.join(format!("t{threads}"));
        group.bench_function(
            format!("{CASES}_cases_100k_triangles_all_outputs_{threads}_threads"),
            |b| {
                b.iter(|| {
                    // A fresh folder each time: no case is current, every file is written.
                    let _ = std::fs::remove_dir_all(&out);
                    pool.install(|| generate(&cfg, &out, &GenerateOptions::default(), &NoProgress))
                        .expect("generate")
                })
            },
        );
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, factory);
criterion_main!(benches);
