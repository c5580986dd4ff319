//! `merge`: the shard folders of one run into one dataset, identical to an unsharded run.

use super::journal::{FileEntry, JournalEntry, file_entry, read_journal};
use crate::config::Config;
use crate::export::RunColumns;
use crate::fsutil::write_if_changed;
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::*;
use super::{case_output::*, finalize::*, run::*, store::*};

/// Merge the outputs of the shards of one run into `out`: case folders are
/// copied (skipping those already current in `out`), and the manifests rebuilt
/// as for an unsharded run. Every shard must come from the same config, rules
/// and version.
pub fn merge(
    shards: &[PathBuf],
    out: &Path,
    progress: &dyn Progress,
) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    let first = shards
        .first()
        .ok_or_else(|| RunError::Merge("give at least one shard folder".into()))?;
    let read = |p: PathBuf| std::fs::read_to_string(&p).map_err(|e| werr(&p, e));
    let cfg_text = read(first.join("config.toml"))?;
    let info_text = read(first.join("dataset.json"))?;
    for s in &shards[1..] {
        if read(s.join("config.toml"))? != cfg_text || read(s.join("dataset.json"))? != info_text {
            return Err(RunError::Merge(format!(
                "{} and {} come from different configs, rule tables or versions",
                first.display(),
                s.display()
            )));
        }
    }
    let cfg = Config::parse(&cfg_text, &first.join("config.toml"))
        .map_err(|e| RunError::Merge(crate::errors::chain(&e)))?;
    let info: DatasetInfo =
        serde_json::from_str(&info_text).map_err(|e| werr(&first.join("dataset.json"), e))?;
    let run = RunColumns {
        config_hash: info.config_hash.clone(),
        rules_hash: info.rules_hash.clone(),
        intact: cfg.output.intact,
    };
    let _lock = open_output(out)?;
    if let Ok(existing) = std::fs::read_to_string(out.join("dataset.json"))
        && existing != info_text
    {
        return Err(RunError::Merge(format!(
            "{} holds a dataset from another config; merge into an empty folder",
            out.display()
        )));
    }
    let all: BTreeSet<u32> = (0..cfg.dataset.cases).collect();
    let jpath = out.join("journal.jsonl");
    let have = read_journal(&jpath).map_err(|e| werr(&jpath, e))?;
    let mut sources: BTreeMap<u32, (PathBuf, JournalEntry)> = BTreeMap::new();
    for s in shards {
        let jp = s.join("journal.jsonl");
        for (id, e) in read_journal(&jp).map_err(|e| werr(&jp, e))? {
            if !all.contains(&id) {
                continue;
            }
            if let Some((other, prev)) = sources.get(&id) {
                if prev.input_hash != e.input_hash {
                    return Err(RunError::Merge(format!(
                        "case {id} differs between {} and {}",
                        other.display(),
                        s.display()
                    )));
                }
                continue;
            }
            sources.insert(id, (s.clone(), e));
        }
    }
    clean_cases_dir(out, &sources.keys().copied().collect())?;
    progress.start(sources.len() as u32);
    let merged: Vec<Option<(JournalEntry, bool)>> = sources
        .par_iter()
        .map(
            |(&id, (src, e))| -> Result<Option<(JournalEntry, bool)>, RunError> {
                let event = |skipped: bool, reason: &str| CaseEvent {
                    case_id: id,
                    ok: e.status == "ok",
                    rejections: e.rejections,
                    skipped,
                    reason: reason.into(),
                };
                if let Some(h) = have.get(&id)
                    && h.input_hash == e.input_hash
                    && h.verify(out)
                {
                    progress.case_done(&event(true, ""));
                    return Ok(Some((h.clone(), true)));
                }
                let dir = src.join("cases").join(case_name(id));
                let mut files = Vec::new();
                for f in &e.files {
                    let p = src.join(&f.path);
                    let name = Path::new(&f.path)
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .ok_or_else(|| werr(&p, "a journal file entry without a file name"))?;
                    let bytes = std::fs::read(&p).map_err(|err| werr(&p, err))?;
                    files.push((name, bytes));
                }
                let entries: Vec<FileEntry> = files
                    .iter()
                    .map(|(n, b)| file_entry(format!("cases/{}/{n}", case_name(id)), b))
                    .collect();
                let mut sorted = entries.clone();
                sorted.sort_by(|a, b| a.path.cmp(&b.path));
                if sorted != e.files {
                    progress.case_done(&CaseEvent {
                        ok: false,
                        ..event(
                            false,
                            &format!("{}: files do not match the shard's journal", dir.display()),
                        )
                    });
                    return Ok(None);
                }
                write_case_dir(out, id, &files, cfg.output.fsync)?;
                progress.case_done(&event(false, ""));
                Ok(Some((e.clone(), false)))
            },
        )
        .collect::<Result<_, _>>()?;
    let current = merged.iter().flatten().filter(|m| m.1).count() as u32;
    let entries: BTreeMap<u32, JournalEntry> = merged
        .into_iter()
        .flatten()
        .map(|(e, _)| (e.case_id, e))
        .collect();
    for s in shards {
        let bd = s.join("bones");
        if let Ok(rd) = std::fs::read_dir(&bd) {
            std::fs::create_dir_all(out.join("bones")).map_err(|e| werr(out, e))?;
            for f in rd.flatten() {
                let n = f.file_name();
                if n.to_string_lossy().starts_with('.') {
                    continue;
                }
                let bytes = std::fs::read(f.path()).map_err(|e| werr(&f.path(), e))?;
                let dst = out.join("bones").join(&n);
                write_if_changed(&dst, &bytes, cfg.output.fsync).map_err(|e| werr(&dst, e))?;
            }
        }
    }
    let mut summary = finalize(out, &cfg, &run, &entries)?;
    summary.planned = cfg.dataset.cases;
    summary.current = current;
    summary.generated = entries.len() as u32 - current;
    summary.missing = cfg.dataset.cases - entries.len() as u32;
    summary.total_ms = t0.elapsed().as_secs_f64() * 1e3;
    write_run_report(out, &summary, cfg.output.fsync)?;
    Ok(summary)
}
