//! Accepted patterns per second of CPU time, per type (femur rules): a
//! complement to `cargo bench --bench patterns` on a shared machine, where
//! wall time counts other processes' load. Linux only for the CPU time
//! (`/proc/self/stat`); elsewhere it prints wall time.
//! `cargo run --release --example throughput [patterns per type]`

use bonefrac::bone::BoneKind;
use bonefrac::pattern::{AoType, Engine, Rules};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::time::Instant;

/// User + system CPU time of this process, seconds (clock ticks of 1/100 s).
fn cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (u, k): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((u + k) / 100.0)
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let rules = Rules::embedded().expect("rules");
    for ao in AoType::ALL {
        let e = Engine::new(&rules, BoneKind::Femur, ao).expect("engine");
        let mut rng = Pcg64::seed_from_u64(3);
        let (c0, t0) = (cpu_seconds(), Instant::now());
        let mut attempts = 0u64;
        for _ in 0..n {
            let (_, r) = e.sample_valid(&mut rng, 1000).expect("accepted");
            attempts += r.attempts as u64;
        }
        let wall = t0.elapsed().as_secs_f64();
        let cpu = match (c0, cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        println!(
            "{}: {n} accepted ({attempts} attempts) in {wall:.2} s wall, {cpu:.2} s CPU: {:.0}/s per core (CPU), {:.0}/s wall",
            ao.code(),
            n as f64 / cpu,
            n as f64 / wall
        );
    }
}
