//! The dataset run: cases in parallel (rayon), each with a seed derived from
//! the run seed and its index, each written into a temporary folder that is
//! renamed into place when complete and then recorded in the journal
//! (`journal.jsonl`, see [`crate::dataset::journal`]).
//!
//! The manifests, split lists and the assembly layout are derived data:
//! [`finalize`] rebuilds them at the end of every run (and of every merge)
//! from the `case.json` records of the case folders, leaving files whose
//! bytes are current untouched.
//!
//! Each run writes a new version and publishes it atomically behind the
//! dataset path ([`publish`]: `DIR` → `.DIR.versions/vNNNNNN`). Output
//! layout of a version (relative to the dataset root):
//!
//! ```text
//! config.toml                the resolved config (every default filled in)
//! dataset.json               config hash, rules hash, tool version
//! journal.jsonl              one line per completed case: input hash, files, sizes, hashes, _ms timings
//! cases/case_NNNNNN/         case.json, pattern.json, pattern.svg, fragment_KK_<role>.<ext>, points_KK_<role>.ply
//!                            fragment_KK_<role>.displaced.<ext> (output.displacement; poses in case.json)
//! bones/<bone_id>.ply        intact bones (output.intact)
//! cases.parquet  fragments.parquet  timings.parquet
//! splits/{train,val,test}.txt
//! assembly/<subset>/<bone>/<bone_id>/fractured_<case>/piece_KK.<ext>, assembly/<subset>.{train,val,test}.txt (output.assembly)
//! run.json                   the run report (counts and wall-clock times)
//! ```

mod assembly;
mod case;
mod case_imaging;
mod case_output;
mod finalize;
#[doc(hidden)]
pub mod journal;
mod merge;
mod plan;
#[doc(hidden)]
pub mod publish;
mod run;
mod shard;
mod splits;
mod store;

pub use crate::seeds::case_seed;
pub use finalize::finalize;
pub use merge::{merge, merge_with};
pub use plan::canonical_config;
pub use publish::{VersionState, pin, prune};
pub use run::generate;
pub use shard::Shard;
pub use splits::assign_splits;

use serde::Serialize;
use std::path::{Path, PathBuf};

/// The cause of a [`RunError`] that is not one of the library's own errors
/// (an I/O, Parquet, JSON or TOML error), kept as its `source`.
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// A run failed as a whole (as opposed to a case failing). Each variant says
/// what failed; its `source` says why (the CLI prints the chain).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A bone could not be built.
    #[error("bone '{spec}'")]
    Bone {
        /// The spec as given.
        spec: String,
        /// Why.
        source: crate::bone::BoneError,
    },
    /// A bone could not be prepared for cutting.
    #[error("bone '{spec}': preparing it for cutting")]
    Prepare {
        /// The spec as given.
        spec: String,
        /// Why.
        source: crate::fracture::FractureError,
    },
    /// The rule tables could not be loaded.
    #[error("rule tables")]
    Rules(#[source] crate::pattern::RulesError),
    /// The rule tables make a configured bone and type impossible.
    #[error("rule tables: {bone} {ao_type}")]
    Engine {
        /// The bone spec.
        bone: String,
        /// The AO/OTA type.
        ao_type: String,
        /// Why.
        source: crate::pattern::SampleError,
    },
    /// The frequency table gives a bone no type.
    #[error("rule tables: {spec}: the frequency table gives no type for {kind}")]
    NoTypes {
        /// The bone spec.
        spec: String,
        /// Its kind.
        kind: String,
    },
    /// A case panicked and the run was asked to stop at the first one
    /// (`--fail-fast`); the case is recorded in its folder and the journal.
    #[error("case {case_id} panicked at {location}: {message} (stopped by --fail-fast)")]
    CasePanicked {
        /// Case index.
        case_id: u32,
        /// The panic's message.
        message: String,
        /// Where it was raised.
        location: String,
    },
    /// Another run holds the output folder.
    #[error(
        "{0}: another bonefrac run is writing to this folder (lock file .lock is held); wait for it or choose another --out"
    )]
    Locked(PathBuf),
    /// Reading, writing or encoding a file failed.
    #[error("{path}")]
    File {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: Cause,
    },
    /// Shards to merge do not belong to one run.
    #[error("merge: {0}")]
    Merge(String),
}

/// A [`RunError::File`] for `path`, keeping `e` as its cause.
pub(crate) fn werr(path: &Path, e: impl Into<Cause>) -> RunError {
    RunError::File {
        path: path.to_path_buf(),
        source: e.into(),
    }
}

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct GenerateOptions {
    /// Skip cases whose journal entry matches their inputs and whose files verify.
    pub resume: bool,
    /// Generate only this shard's cases.
    pub shard: Option<Shard>,
    /// Write nothing: report which cases are current, stale or missing.
    pub check_only: bool,
    /// Stop at the first case that panics (after recording it) instead of
    /// finishing the other cases first.
    pub fail_fast: bool,
    /// Read built bones from, and write them to, this folder (by content
    /// hash: `bone::cache`), so shards and reruns do not build them again.
    pub cache: Option<PathBuf>,
}

/// What a run did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RunSummary {
    /// Dataset folder.
    pub output: PathBuf,
    /// The shard, when sharded.
    pub shard: Option<Shard>,
    /// Cases this run is responsible for.
    pub planned: u32,
    /// Cases present and ok.
    pub ok: u32,
    /// Cases present and failed (every attempt rejected).
    pub failed: u32,
    /// Cases present that panicked: bugs, not rejections (exit code 1).
    pub panicked: u32,
    /// Those cases' panics, in case order.
    pub panics: Vec<CasePanic>,
    /// Cases generated by this run.
    pub generated: u32,
    /// Cases found current and skipped (`--resume`, merge) or, with `--check`, current.
    pub current: u32,
    /// Cases missing (merge of incomplete shards) or, with `--check`, stale or missing.
    pub missing: u32,
    /// Rejected attempts over the cases present.
    pub rejections: u32,
    /// Fragments over the cases present.
    pub fragments: u32,
    /// Wall time, ms.
    pub total_ms: f64,
    /// Of which (`generate` only; 0 for `merge` and `--check`): building,
    /// hashing and preparing the bones, loading the rules, removing stale
    /// cases and reading the journal, ms.
    pub plan_ms: f64,
    /// Of which: generating, checking and writing the cases in parallel
    /// (and the intact bones beside them), ms.
    pub cases_ms: f64,
    /// Of which: the manifests, splits, assembly layout and journal, ms.
    pub finalize_ms: f64,
    /// The version published (`v000007`, the folder `DIR` now links to);
    /// none when nothing was published (`--check`, a refused merge).
    pub version: Option<String>,
    /// Merge: the shards whose cases are missing, by shard (the merge was
    /// refused unless `allow_missing`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub missing_shards: Vec<MissingShard>,
    /// Merge: shard folders given that do not exist (a task that never published).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub absent_shards: Vec<PathBuf>,
}

/// The cases of one shard that a merge did not find.
#[derive(Clone, Debug, Serialize)]
pub struct MissingShard {
    /// The shard they belong to, when the shards' run reports give their count.
    pub shard: Option<Shard>,
    /// The missing cases, in order.
    pub cases: Vec<u32>,
}

/// How to merge.
#[derive(Clone, Debug, Default)]
pub struct MergeOptions {
    /// Publish the merged dataset even when cases are missing (exit code 2
    /// all the same). Without it an incomplete merge publishes nothing.
    pub allow_missing: bool,
}

/// A case that panicked (a bug).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CasePanic {
    /// Case index.
    pub case_id: u32,
    /// The panic's message.
    pub message: String,
    /// Where it was raised (`file:line:column`).
    pub location: String,
}

impl RunSummary {
    /// The process exit code: 0 all good, 1 some case panicked (a bug), 2
    /// some cases failed or are missing.
    pub fn exit_code(&self) -> u8 {
        if self.panicked > 0 {
            1
        } else if self.failed > 0 || self.missing > 0 {
            2
        } else {
            0
        }
    }
}

/// One case finished (or was found current).
#[derive(Clone, Debug, Serialize)]
pub struct CaseEvent {
    /// Case index.
    pub case_id: u32,
    /// Whether the case has fragments.
    pub ok: bool,
    /// Rejected attempts.
    pub rejections: u32,
    /// Found current and not regenerated.
    pub skipped: bool,
    /// The last rejection reason, when failed.
    pub reason: String,
}

/// Progress reports during a run.
pub trait Progress: Sync {
    /// The run is about to process `planned` cases.
    fn start(&self, planned: u32) {
        let _ = planned;
    }
    /// A case finished.
    fn case_done(&self, event: &CaseEvent);
}

/// A [`Progress`] that reports nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn case_done(&self, _: &CaseEvent) {}
}
