//! Factory throughput: cases per second on a 100 k-triangle shaft with every
//! output kind written (fragments, displaced copies with poses, 2048-point
//! clouds, pattern JSON + SVG, case.json, intact bone, assembly layout,
//! manifests), at 1 and 2 worker threads; once with the fragments in PLY
//! (the default format) and once in all four formats (PLY, OBJ, STL, GLB).
//! The AO/OTA types follow the femur's rule-table frequencies.
//!
//! Two run sizes: 200 cases, where the once-per-run work (building and
//! preparing the bone, the manifests) is about 1 % of the run, for the
//! steady rate of a dataset job; and 40 cases, where it is about 5 %.
//!
//! `cargo bench --bench factory [-- FILTER]`; criterion reports the median
//! time per run and the throughput in cases per second. Before the timed
//! runs it prints, per setting, the peak heap of one run (a counting
//! allocator), from which the memory per worker follows, and how that run's
//! wall time splits into plan, cases and finalize.

use bonefrac::config::Config;
use bonefrac::dataset::{GenerateOptions, NoProgress, generate};
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use std::path::Path;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
#[path = "../src/cli/alloc.rs"]
mod mimalloc_tuning;
use counting_alloc::{counting, peak};

fn config(formats: &str, cases: u32) -> Config {
    let text = format!(
        r#"[dataset]
name = "bench"
cases = {cases}
seed = 3
[[bones]]
spec = "femur:male:right:mean:tris=100000"
[output]
formats = [{formats}]
intact = true
points_per_fragment = 2048
assembly = true
[output.displacement]
enabled = true
"#
    );
    Config::parse(&text, Path::new("<bench>")).expect("bench config")
}

fn factory(c: &mut Criterion) {
    // As the binary does (src/main.rs).
    mimalloc_tuning::keep_freed_memory();
    let root = std::env::temp_dir().join(format!("bonefrac-bench-{}", std::process::id()));
    let mut group = c.benchmark_group("factory");
    group.sample_size(10);
    for (name, formats, cases) in [
        ("ply", r#""ply""#, 200),
        ("ply", r#""ply""#, 40),
        ("four_formats", r#""ply", "obj", "stl", "glb""#, 40),
    ] {
        let cfg = config(formats, cases);
        group.throughput(Throughput::Elements(cases as u64));
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            let out = root.join(format!("{name}_{cases}_t{threads}"));
            // A fresh folder each time: no case is current, every file is
            // written. The removal of the previous run's folder is not timed.
            let clear = || {
                let _ = std::fs::remove_dir_all(&out);
            };
            let run = || {
                pool.install(|| generate(&cfg, &out, &GenerateOptions::default(), &NoProgress))
                    .expect("generate")
            };
            clear();
            // Peak heap in an untimed run: the counters are shared atomics,
            // which would slow the timed runs' threads down.
            counting(true);
            let s = run();
            counting(false);
            println!(
                "factory/{name}/{cases}_cases/{threads}_threads: peak heap {:.1} MiB above the start; \
                 {:.0} ms = plan {:.1} + cases {:.1} + finalize {:.1}",
                peak() as f64 / (1024.0 * 1024.0),
                s.total_ms,
                s.plan_ms,
                s.cases_ms,
                s.finalize_ms
            );
            group.bench_function(
                format!("{cases}_cases_100k_triangles_every_output_{name}_{threads}_threads"),
                |b| b.iter_batched(clear, |()| run(), BatchSize::PerIteration),
            );
        }
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, factory);
criterion_main!(benches);
