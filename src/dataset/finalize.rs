//! The derived files of a dataset, rebuilt from its `case.json` records: manifests, splits, layout, `dataset.json`.

use super::journal::{JournalEntry, write_journal};
use crate::config::Config;
use crate::export::{
    CaseRecord, CaseTimings, RunColumns, write_cases_parquet, write_fragments_parquet,
    write_timings_parquet,
};
use crate::fsutil::write_if_changed;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

use super::*;
use super::{assembly::*, case_output::*, plan::*, splits::*};

/// Run-level facts stored beside the data (`dataset.json`), compared by merge.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub(crate) struct DatasetInfo {
    pub(crate) name: String,
    pub(crate) cases: u32,
    pub(crate) config_hash: String,
    pub(crate) rules_hash: String,
    pub(crate) tool_version: String,
}

/// Rebuild the derived files of a dataset from its case folders: manifests,
/// split lists, the assembly layout, `config.toml`, `dataset.json` and the
/// compacted journal. `entries` are the complete cases (journal entries).
pub fn finalize(
    out: &Path,
    cfg: &Config,
    run: &RunColumns,
    entries: &BTreeMap<u32, JournalEntry>,
) -> Result<RunSummary, RunError> {
    let ids: Vec<u32> = entries.keys().copied().collect();
    let records: Vec<CaseRecord> = ids
        .par_iter()
        .map(|&i| {
            let p = out.join("cases").join(case_name(i)).join("case.json");
            let text = std::fs::read(&p).map_err(|e| werr(&p, e))?;
            serde_json::from_slice(&text).map_err(|e| werr(&p, e))
        })
        .collect::<Result<_, RunError>>()?;
    let splits = assign_splits(&records, &cfg.dataset.splits);
    let fsync = cfg.output.fsync;
    let places = if cfg.output.assembly.enabled {
        let objects = object_splits(&records, &splits, &cfg.dataset.splits);
        assembly_places(
            &records,
            &objects,
            &cfg.output.assembly,
            &cfg.output.formats,
        )
    } else {
        Vec::new()
    };
    // The three manifests, and the plain-file layout beside them, are independent: in parallel.
    let manifests = || -> Result<(), RunError> {
        let (cases, rest) = rayon::join(
            || {
                let cp = out.join("cases.parquet");
                write_cases_parquet(&records, &splits, run, &places, &cp, fsync)
                    .map_err(|e| werr(&cp, e))
            },
            || {
                let fp = out.join("fragments.parquet");
                write_fragments_parquet(&records, &splits, &places, &fp, fsync)
                    .map_err(|e| werr(&fp, e))?;
                let timings: Vec<CaseTimings> = entries
                    .values()
                    .map(|e| CaseTimings {
                        case_id: e.case_id,
                        generate_ms: e.generate_ms,
                        write_ms: e.write_ms,
                    })
                    .collect();
                let tp = out.join("timings.parquet");
                write_timings_parquet(&timings, &tp, fsync).map_err(|e| werr(&tp, e))
            },
        );
        cases.and(rest)
    };
    let layout = || -> Result<(), RunError> {
        let sd = out.join("splits");
        std::fs::create_dir_all(&sd).map_err(|e| werr(&sd, e))?;
        for name in ["train", "val", "test"] {
            let text: String = records
                .iter()
                .zip(&splits)
                .filter(|(_, s)| *s == name)
                .map(|(r, _)| format!("cases/{}\n", case_name(r.case_id)))
                .collect();
            let p = sd.join(format!("{name}.txt"));
            write_if_changed(&p, text.as_bytes(), fsync).map_err(|e| werr(&p, e))?;
        }
        if cfg.output.assembly.enabled {
            write_assembly(out, cfg, &records, &places, fsync)?;
        }
        if cfg.output.volume.enabled && cfg.output.radiographs.enabled {
            let cd = out.join("coco");
            std::fs::create_dir_all(&cd).map_err(|e| werr(&cd, e))?;
            for name in ["train", "val", "test"] {
                let doc = crate::export::coco_radiographs(&records, &splits, name);
                let p = cd.join(format!("radiographs_{name}.json"));
                let json = serde_json::to_vec(&doc).map_err(|e| werr(&p, e))?;
                write_if_changed(&p, &json, fsync).map_err(|e| werr(&p, e))?;
            }
        }
        let cfgp = out.join("config.toml");
        let canonical = canonical_config(cfg).map_err(|e| werr(&cfgp, e))?;
        write_if_changed(&cfgp, canonical.as_bytes(), fsync).map_err(|e| werr(&cfgp, e))?;
        let info = DatasetInfo {
            name: cfg.dataset.name.clone(),
            cases: cfg.dataset.cases,
            config_hash: run.config_hash.clone(),
            rules_hash: run.rules_hash.clone(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
        };
        let ip = out.join("dataset.json");
        let json = serde_json::to_string_pretty(&info).map_err(|e| werr(&ip, e))?;
        write_if_changed(&ip, json.as_bytes(), fsync).map_err(|e| werr(&ip, e))?;
        let jp = out.join("journal.jsonl");
        write_journal(&jp, entries, fsync).map_err(|e| werr(&jp, e))
    };
    let (m, l) = rayon::join(manifests, layout);
    m.and(l)?;
    Ok(RunSummary {
        output: out.to_path_buf(),
        ok: records.iter().filter(|r| r.status == "ok").count() as u32,
        failed: records.iter().filter(|r| r.status == "failed").count() as u32,
        panicked: records.iter().filter(|r| r.status == "panicked").count() as u32,
        panics: records
            .iter()
            .filter_map(|r| {
                r.panic.as_ref().map(|p| CasePanic {
                    case_id: r.case_id,
                    message: p.message.clone(),
                    location: p.location.clone(),
                })
            })
            .collect(),
        rejections: records.iter().map(|r| r.rejections.len() as u32).sum(),
        fragments: records.iter().map(|r| r.fragments.len() as u32).sum(),
        ..RunSummary::default()
    })
}
