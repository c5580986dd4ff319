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
use super::{case_output::*, finalize::*, publish::*, run::*, store::*};

/// Merge the outputs of the shards of one run into `out`, refusing (and
/// publishing nothing) when cases are missing: [`merge_with`] with the
/// default options.
pub fn merge(
    shards: &[PathBuf],
    out: &Path,
    progress: &dyn Progress,
) -> Result<RunSummary, RunError> {
    merge_with(shards, out, &MergeOptions::default(), progress)
}

/// Merge the outputs of the shards of one run into a new version of `out`:
/// case folders are copied (those already current in `out` are shared with
/// its current version), and the manifests rebuilt as for an unsharded run.
/// Every shard must come from the same config, rules and version; each shard
/// folder is resolved once (the version it links to). Shard folders that do
/// not exist are skipped and listed. When cases are missing the summary names
/// them by shard and nothing is published, unless `opts.allow_missing`.
pub fn merge_with(
    shards: &[PathBuf],
    out: &Path,
    opts: &MergeOptions,
    progress: &dyn Progress,
) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    if shards.is_empty() {
        return Err(RunError::Merge("give at least one shard folder".into()));
    }
    let mut absent = Vec::new();
    let mut pinned = Vec::new();
    for s in shards {
        match pin(s) {
            Ok(p) => pinned.push(p),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => absent.push(s.clone()),
            Err(e) => return Err(werr(s, e)),
        }
    }
    let shards = &pinned[..];
    let first = shards.first().ok_or_else(|| {
        RunError::Merge(format!(
            "none of the shard folders exists ({})",
            absent
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    })?;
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
    let all: BTreeSet<u32> = (0..cfg.dataset.cases).collect();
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
    let refused = |present: &BTreeSet<u32>| -> Result<Option<RunSummary>, RunError> {
        let missing: Vec<u32> = all.difference(present).copied().collect();
        if missing.is_empty() {
            return Ok(None);
        }
        let summary = RunSummary {
            output: out.to_path_buf(),
            planned: cfg.dataset.cases,
            missing: missing.len() as u32,
            missing_shards: missing_by_shard(shards, &missing)?,
            absent_shards: absent.clone(),
            total_ms: t0.elapsed().as_secs_f64() * 1e3,
            ..RunSummary::default()
        };
        Ok((!opts.allow_missing).then_some(summary))
    };
    if let Some(s) = refused(&sources.keys().copied().collect())? {
        return Ok(s);
    }
    let staging = stage(out, Seed::Resume, cfg.output.fsync)?;
    let given = out;
    let out = staging.dir.as_path();
    if let Ok(existing) = std::fs::read_to_string(out.join("dataset.json"))
        && existing != info_text
    {
        return Err(RunError::Merge(format!(
            "{} holds a dataset from another config; merge into an empty folder",
            given.display()
        )));
    }
    let jpath = out.join("journal.jsonl");
    let have = read_journal(&jpath).map_err(|e| werr(&jpath, e))?;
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
    if let Some(s) = refused(&entries.keys().copied().collect())? {
        return Ok(s);
    }
    let mut summary = finalize(out, &cfg, &run, &entries)?;
    summary.output = given.to_path_buf();
    summary.planned = cfg.dataset.cases;
    summary.current = current;
    summary.generated = entries.len() as u32 - current;
    summary.missing = cfg.dataset.cases - entries.len() as u32;
    if summary.missing > 0 {
        let present = entries.keys().copied().collect::<BTreeSet<u32>>();
        let missing: Vec<u32> = all.difference(&present).copied().collect();
        summary.missing_shards = missing_by_shard(shards, &missing)?;
        summary.absent_shards = absent;
    }
    summary.version = Some(staging.version.clone());
    summary.total_ms = t0.elapsed().as_secs_f64() * 1e3;
    write_run_report(out, &summary, cfg.output.fsync)?;
    staging.publish()?;
    Ok(summary)
}

/// The shard a shard folder's run report (`run.json`) says it holds.
fn shard_of(dir: &Path) -> Option<Shard> {
    let text = std::fs::read(dir.join("run.json")).ok()?;
    let v: serde_json::Value = serde_json::from_slice(&text).ok()?;
    serde_json::from_value(v.get("shard")?.clone()).ok()
}

/// `missing` cases grouped by the shard that should have held them, when the
/// shard folders' run reports agree on a shard count (else one group).
fn missing_by_shard(shards: &[PathBuf], missing: &[u32]) -> Result<Vec<MissingShard>, RunError> {
    let counts: BTreeSet<u32> = shards
        .iter()
        .filter_map(|s| shard_of(s))
        .map(|s| s.count)
        .collect();
    let count = match counts.len() {
        1 => counts.first().copied(),
        _ => None,
    };
    let Some(count) = count else {
        return Ok(vec![MissingShard {
            shard: None,
            cases: missing.to_vec(),
        }]);
    };
    let mut by: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for &c in missing {
        by.entry(c % count).or_default().push(c);
    }
    by.into_iter()
        .map(|(index, cases)| {
            let shard = Shard::new(index, count).map_err(RunError::Merge)?;
            Ok(MissingShard {
                shard: Some(shard),
                cases,
            })
        })
        .collect()
}
