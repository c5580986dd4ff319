//! The fuzz targets (fuzz/targets.rs) replayed over the kept corpus
//! (fuzz/seeds/TARGET/: the repository's own files and hand-made variants)
//! and every input a fuzzer ever crashed on (fuzz/regressions/TARGET/), with
//! no fuzzer: each input must be read without a panic, and its error must
//! name the file and a line that exists. See fuzz/README.md for running the
//! fuzzers themselves.

#[path = "../fuzz/targets.rs"]
mod targets;

use std::path::Path;

fn replay(kind: &str) -> usize {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(kind);
    let mut n = 0;
    for (name, target) in targets::TARGETS {
        let dir = root.join(name);
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut files: Vec<_> = rd.flatten().map(|e| e.path()).collect();
        files.sort();
        for f in files {
            let data = std::fs::read(&f).unwrap();
            if let Err(p) = bonefrac::panics::catch(|| target(&data)) {
                panic!("{}: {p}", f.display());
            }
            n += 1;
        }
    }
    n
}

#[test]
fn every_target_has_a_seed_corpus() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds");
    for (name, _) in targets::TARGETS {
        let n = std::fs::read_dir(root.join(name)).map_or(0, |rd| rd.count());
        assert!(n > 0, "fuzz/seeds/{name} is empty");
    }
}

#[test]
fn the_seed_corpus_reads_without_a_panic() {
    assert!(replay("seeds") > 0);
}

#[test]
fn every_crash_the_fuzzers_found_stays_fixed() {
    replay("regressions");
}
