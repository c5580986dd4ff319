//! Shards: a run's share of the cases (`--shard I/N`, or the index from the scheduler's environment).

use serde::{Deserialize, Serialize};

/// This run's share of the cases: case `i` belongs to shard `i % count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based shard index, below `count`.
    pub index: u32,
    /// Number of shards, at least 1.
    pub count: u32,
}

impl Shard {
    /// Parse `I/N` (0-based I).
    pub fn parse(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}' must be I/N, e.g. 0/4"))?;
        let index: u32 = i
            .trim()
            .parse()
            .map_err(|_| format!("shard index '{i}' is not a number"))?;
        let count: u32 = n
            .trim()
            .parse()
            .map_err(|_| format!("shard count '{n}' is not a number"))?;
        Shard::new(index, count)
    }

    /// A shard, checked: `count ≥ 1` and `index < count`.
    pub fn new(index: u32, count: u32) -> Result<Shard, String> {
        if count == 0 {
            return Err("shard count must be at least 1".into());
        }
        if index >= count {
            return Err(format!(
                "shard index {index} must be below the shard count {count} (indices are 0-based)"
            ));
        }
        Ok(Shard { index, count })
    }

    /// The shard index from `JOB_COMPLETION_INDEX` (Kubernetes Indexed Job) or
    /// `SLURM_ARRAY_TASK_ID` (Slurm array, `--array=0-(N-1)`), with `count` shards.
    /// `lookup` reads an environment variable.
    pub fn from_env(count: u32, lookup: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        for var in ["JOB_COMPLETION_INDEX", "SLURM_ARRAY_TASK_ID"] {
            if let Some(v) = lookup(var) {
                let index: u32 = v
                    .trim()
                    .parse()
                    .map_err(|_| format!("{var}='{v}' is not a shard index"))?;
                return Shard::new(index, count);
            }
        }
        Err("--shard-count needs JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID in the environment (or give --shard I/N)".into())
    }

    /// Whether case `case_id` belongs to this shard.
    pub fn owns(&self, case_id: u32) -> bool {
        case_id % self.count == self.index
    }
}
