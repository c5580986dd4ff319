//! Factory throughput: cases per second on a 100 k-triangle shaft with every
//! output kind written (fragments, displaced copies with poses, 2048-point
//! clouds, pattern JSON + SVG, case.json, intact bone, assembly layout,
//! manifests), at 1 and 2 worker threads; once with the fragments in PLY
//! (the default format) and once in all four formats (PLY, OBJ, STL, GLB).
//! The AO/OTA types follow the femur's rule-table frequencies.
//!
//! `cargo bench --bench factory [-- FILTER]`; criterion reports the median
//! time per run of `CASES` cases and the throughput in cases per second.
//! Before the timed runs it prints the peak heap of one run per setting (a
//! counting allocator), from which the memory per worker follows.

use bonefrac::config::Config;
use bonefrac::pipeline::{GenerateOptions, NoProgress, generate};
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use std::path::Path;

const CASES: u32 = 40;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{counting, peak};

fn config(formats: &str) -> Config {
    let text = format!(
        r#"[dataset]
name = "bench"
cases = {CASES}
seed = 3
[bone]
target_triangles = 100000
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
    bonefrac::alloc::keep_freed_memory();
    let root = std::env::temp_dir().join(format!("bonefrac-bench-{}", std::process::id()));
    let mut group = c.benchmark_group("factory");
    group.sample_size(10);
    group.throughput(Throughput::Elements(CASES as u64));
    for (name, formats) in [
        ("ply", r#""ply""#),
        ("four_formats", r#""ply", "obj", "stl", "glb""#),
    ] {
        let cfg = config(formats);
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            let out = root.join(format!("{name}_t{threads}"));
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
            run();
            counting(false);
            println!(
                "factory/{name}/{threads}_threads: peak heap {:.1} MiB above the start",
                peak() as f64 / (1024.0 * 1024.0)
            );
            group.bench_function(
                format!("{CASES}_cases_100k_triangles_every_output_{name}_{threads}_threads"),
                |b| b.iter_batched(clear, |()| run(), BatchSize::PerIteration),
            );
        }
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group!(benches, factory);
criterion_main!(benches);
