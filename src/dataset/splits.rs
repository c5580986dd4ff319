//! Train / val / test assignment of the ok cases (by type, or by bone instance), from a seeded order key.

use crate::config::SplitConfig;
use crate::export::CaseRecord;
use std::collections::{BTreeMap, BTreeSet};

use crate::seeds::SPLIT_STREAM;
use crate::seeds::case_seed;

/// Assign `train` / `val` / `test` to the ok cases among `records` (failed cases get `""`).
///
/// Cases are grouped by AO/OTA type (when `stratify`), ordered within a group
/// by a hash of their seed, and the first `round(n·train)` go to train, the
/// next up to `round(n·(train+val))` to val, the rest to test. With `by_bone`
/// the same is done over bone instances and each case takes its bone's split.
/// The assignment depends only on the set of cases, so a merged dataset
/// splits exactly like an unsharded one.
pub fn assign_splits(records: &[CaseRecord], cfg: &SplitConfig) -> Vec<String> {
    pub(crate) fn split_name(k: usize, n: usize, cfg: &SplitConfig) -> &'static str {
        let a = (n as f64 * cfg.train).round() as usize;
        let b = (n as f64 * (cfg.train + cfg.val)).round() as usize;
        if k < a {
            "train"
        } else if k < b {
            "val"
        } else {
            "test"
        }
    }
    let mut out = vec![String::new(); records.len()];
    let ok: Vec<usize> = (0..records.len())
        .filter(|&i| records[i].status == "ok")
        .collect();
    if cfg.by_bone {
        let mut bones: Vec<&str> = ok
            .iter()
            .map(|&i| records[i].bone.id.as_str())
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        bones.sort_by_key(|b| {
            (
                blake3::hash(b.as_bytes()).to_hex().to_string(),
                b.to_string(),
            )
        });
        let of: BTreeMap<&str, &str> = bones
            .iter()
            .enumerate()
            .map(|(k, b)| (*b, split_name(k, bones.len(), cfg)))
            .collect();
        for &i in &ok {
            out[i] = of[records[i].bone.id.as_str()].to_string();
        }
        return out;
    }
    let mut groups: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for &i in &ok {
        groups
            .entry(if cfg.stratify {
                records[i].ao_type.as_str()
            } else {
                ""
            })
            .or_default()
            .push(i);
    }
    for g in groups.values_mut() {
        g.sort_by_key(|&i| (case_seed(records[i].seed, SPLIT_STREAM), records[i].case_id));
        let n = g.len();
        for (k, &i) in g.iter().enumerate() {
            out[i] = split_name(k, n, cfg).to_string();
        }
    }
    out
}
