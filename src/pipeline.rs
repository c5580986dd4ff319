//! The dataset run: cases in parallel (rayon), each with a seed derived from
//! the run seed and its index, each written into a temporary folder that is
//! renamed into place when complete and then recorded in the journal
//! (`journal.jsonl`, see [`crate::journal`]).
//!
//! The manifests, split lists and the assembly layout are derived data:
//! [`finalize`] rebuilds them at the end of every run (and of every merge)
//! from the `case.json` records of the case folders, leaving files whose
//! bytes are current untouched.
//!
//! Output layout (relative to the dataset root):
//!
//! ```text
//! .lock                      held while a run or merge writes here
//! config.toml                the resolved config (every default filled in)
//! dataset.json               config hash, rules hash, tool version
//! journal.jsonl              one line per completed case: input hash, files, sizes, hashes, _ms timings
//! cases/case_NNNNNN/         case.json, pattern.json, pattern.svg, fragment_KK_<role>.<ext>, points_KK_<role>.ply
//!                            fragment_KK_<role>.displaced.<ext> (output.displacement; poses in case.json)
//! bones/<bone_id>.ply        intact bones (output.intact)
//! cases.parquet  fragments.parquet  timings.parquet
//! splits/{train,val,test}.txt
//! assembly/case_NNNNNN/piece_K.<ext>, assembly/{train,val,test}.txt (output.assembly)
//! run.json                   the run report (counts and wall-clock times)
//! ```

use crate::bone::{Bone, BoneKind, ShaftParams, shaft_bone};
use crate::config::{Config, DisplacementConfig, OutputFormat, SplitConfig, ZoneWeights};
use crate::displace::{apply_pose, draw_poses};
use crate::export::{
    CaseRecord, CaseTimings, FragmentRecord, RunColumns, glb_bytes, point_cloud_ply, sample_points,
    write_cases_parquet, write_fragments_parquet, write_timings_parquet,
};
use crate::fracture::{FractureError, Fractured, Placement, PreparedBone};
use crate::fsutil::{lock_dir, sync_dir, write_atomic_sync, write_if_changed};
use crate::journal::{
    FileEntry, JournalEntry, JournalWriter, file_entry, read_journal, write_journal,
};
use crate::mesh::Label;
use crate::mesh::Mesh;
use crate::mesh::io::{Format, mesh_bytes, ply_bytes};
use crate::pattern::{AoType, Pattern, pattern_svg, sample_transverse};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use crate::seeds::case_seed;
use crate::seeds::{CHOICE_STREAM, DISPLACE_STREAM, POINTS_STREAM, SPLIT_STREAM, attempt_rng};

/// A run failed as a whole (as opposed to a case failing).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A bone could not be built.
    #[error("bone: {0}")]
    Bone(String),
    /// A bone of the library could not be resolved.
    #[error("bone '{spec}'")]
    Library {
        /// The spec as given.
        spec: String,
        /// Why.
        source: crate::bone::BoneError,
    },
    /// The rule tables could not be loaded, or make a configured type impossible.
    #[error("rule tables: {0}")]
    Rules(String),
    /// Another run holds the output folder.
    #[error(
        "{0}: another bonefrac run is writing to this folder (lock file .lock is held); wait for it or choose another --out"
    )]
    Locked(PathBuf),
    /// Reading or writing files failed.
    #[error("{path}: {message}")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// Shards to merge do not belong to one run.
    #[error("merge: {0}")]
    Merge(String),
}

fn werr(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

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

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct GenerateOptions {
    /// Skip cases whose journal entry matches their inputs and whose files verify.
    pub resume: bool,
    /// Generate only this shard's cases.
    pub shard: Option<Shard>,
    /// Write nothing: report which cases are current, stale or missing.
    pub check_only: bool,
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
}

impl RunSummary {
    /// The process exit code: 0 all good, 2 some cases failed or are missing.
    pub fn exit_code(&self) -> u8 {
        if self.failed > 0 || self.missing > 0 {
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

/// Build the bone a `[[bones]]` spec names.
///
/// `shaft` or `shaft:KIND` is the `[bone]` section's swept shaft (`base`);
/// every other spec goes to the bone library ([`crate::bone::resolve`]): a
/// procedural bone (`femur`, `tibia:female:left:seed=3`), a mesh file
/// (`../shared/bones/opensim_femur_r.stl`) or a name in `configs/bones.toml`.
pub fn resolve_bone(spec: &str, base: &ShaftParams) -> Result<Bone, RunError> {
    // `shaft` or `shaft:KIND`: the [bone] section's swept shaft.
    if spec == "shaft" || spec.starts_with("shaft:") {
        let kind = match spec.strip_prefix("shaft:") {
            Some(k) => BoneKind::parse(k).ok_or_else(|| {
                RunError::Bone(format!("spec '{spec}': '{k}' is not a bone kind"))
            })?,
            None => base.kind,
        };
        let params = ShaftParams {
            kind,
            ..base.clone()
        };
        return shaft_bone(&params).map_err(|e| RunError::Bone(format!("{spec}: {e}")));
    }
    // Anything else through the bone library: procedural specs, mesh files, library names.
    let library = crate::bone::Library::embedded();
    crate::bone::resolve(spec, &library).map_err(|source| RunError::Library {
        spec: spec.to_string(),
        source,
    })
}

/// A bone a run draws cases on.
struct PlanBone {
    spec: String,
    /// The bone, sorted along its centerline once for all its cases.
    prepared: std::sync::Arc<PreparedBone>,
    weight: f64,
    /// BLAKE3 of the spec, metadata and geometry: what a case depends on.
    hash: String,
}

impl PlanBone {
    fn bone(&self) -> &Bone {
        self.prepared.bone()
    }
}

/// Everything resolved once per run.
struct Plan {
    bones: Vec<PlanBone>,
    /// The type mix of each bone: the config's list, or the bone's rule-table frequencies.
    types: Vec<Vec<(AoType, f64)>>,
    /// Pattern engines by [bone][type] (with `sampler = "rules"`).
    engines: Vec<Vec<Option<crate::pattern::Engine>>>,
    run: RunColumns,
}

/// The inputs of one case.
struct CaseInputs {
    case_id: u32,
    seed: u64,
    bone: usize,
    ao_type: AoType,
    input_hash: String,
}

fn pick(weights: impl Iterator<Item = f64> + Clone, u: f64) -> usize {
    let total: f64 = weights.clone().sum();
    let mut acc = 0.0;
    let n = weights.clone().count();
    for (i, w) in weights.enumerate() {
        acc += w;
        if u * total < acc {
            return i;
        }
    }
    n.saturating_sub(1)
}

/// BLAKE3 of every file under `dir` (relative paths and contents, in path order).
fn hash_folder(dir: &Path) -> Result<String, RunError> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).map_err(|e| werr(&d, e))? {
            let p = e.map_err(|e| werr(&d, e))?.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                files.push(p);
            }
        }
    }
    files.sort();
    let mut h = blake3::Hasher::new();
    for f in files {
        let rel = f
            .strip_prefix(dir)
            .unwrap_or(&f)
            .to_string_lossy()
            .replace('\\', "/");
        h.update(rel.as_bytes());
        h.update(&[0]);
        let bytes = std::fs::read(&f).map_err(|e| werr(&f, e))?;
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Ok(h.finalize().to_hex().to_string())
}

/// The canonical text of a config (every default filled in): what `config.toml` holds and `config_hash` hashes.
pub fn canonical_config(cfg: &Config) -> String {
    toml::to_string(cfg).unwrap_or_default()
}

/// BLAKE3 of a bone's spec, metadata and geometry: what a case depends on.
fn bone_hash(spec: &str, bone: &Bone) -> String {
    let mut h = blake3::Hasher::new();
    h.update(spec.as_bytes());
    h.update(
        serde_json::to_string(&bone.meta)
            .unwrap_or_default()
            .as_bytes(),
    );
    // The geometry as one little-endian byte buffer (one hasher call, not one per number).
    let m = &bone.mesh;
    let mut bytes = Vec::with_capacity(m.positions.len() * 24 + m.triangles.len() * 13);
    for p in &m.positions {
        for c in p.to_array() {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &m.triangles {
        for c in t {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    bytes.extend(m.labels.iter().map(|l| l.code()));
    h.update(&bytes);
    h.finalize().to_hex().to_string()
}

impl Plan {
    fn new(cfg: &Config) -> Result<Plan, RunError> {
        let entries: Vec<(String, f64)> = if cfg.bones.is_empty() {
            vec![("shaft".to_string(), 1.0)]
        } else {
            cfg.bones
                .iter()
                .map(|b| (b.spec.clone(), b.weight))
                .collect()
        };
        // Each distinct spec is built, hashed and prepared once (in parallel);
        // a spec listed twice shares its prepared bone.
        let mut distinct: Vec<String> = Vec::new();
        for (spec, _) in &entries {
            if !distinct.contains(spec) {
                distinct.push(spec.clone());
            }
        }
        let built: Vec<(std::sync::Arc<PreparedBone>, String)> = distinct
            .par_iter()
            .map(|spec| -> Result<_, RunError> {
                let bone = resolve_bone(spec, &cfg.bone)?;
                let (prepared, hash) = PreparedBone::new_with(bone, |b| bone_hash(spec, b));
                let prepared = prepared.map_err(|e| RunError::Bone(format!("{spec}: {e}")))?;
                Ok((std::sync::Arc::new(prepared), hash))
            })
            .collect::<Vec<_>>()
            .into_iter()
            .collect::<Result<_, _>>()?; // the first failing spec in config order
        let bones: Vec<PlanBone> = entries
            .into_iter()
            .map(|(spec, weight)| {
                let k = distinct.iter().position(|d| *d == spec).unwrap_or(0);
                PlanBone {
                    prepared: built[k].0.clone(),
                    hash: built[k].1.clone(),
                    spec,
                    weight,
                }
            })
            .collect();
        let listed = cfg
            .patterns
            .types
            .iter()
            .filter_map(|t| AoType::parse(t.code()).map(|a| (a, t.weight())))
            .collect::<Vec<_>>();
        let mut types = vec![listed; bones.len()];
        let rules_hash = match &cfg.dataset.rules {
            Some(dir) => hash_folder(dir)?,
            None => {
                use crate::pattern::rules::{
                    EMBEDDED_FREQUENCIES, EMBEDDED_SAMPLING, EMBEDDED_VALIDATION,
                };
                let text = [EMBEDDED_SAMPLING, EMBEDDED_VALIDATION, EMBEDDED_FREQUENCIES].concat();
                blake3::hash(text.as_bytes()).to_hex()[..16].to_string()
            }
        };
        let mut engines = Vec::with_capacity(bones.len());
        if cfg.patterns.sampler == crate::config::SamplerKind::Rules {
            let rules = match &cfg.dataset.rules {
                Some(dir) => crate::pattern::Rules::load(dir),
                None => crate::pattern::Rules::embedded(),
            }
            .map_err(|e| RunError::Rules(e.to_string()))?;
            for (bi, b) in bones.iter().enumerate() {
                if types[bi].is_empty() {
                    types[bi] = rules
                        .type_shares(b.bone().meta.kind)
                        .into_iter()
                        .filter(|t| t.1 > 0.0)
                        .collect();
                    if types[bi].is_empty() {
                        return Err(RunError::Rules(format!(
                            "{}: the frequency table gives no type for {}",
                            b.spec,
                            b.bone().meta.kind.name()
                        )));
                    }
                }
                let mut row = Vec::with_capacity(types[bi].len());
                for &(ao, _) in &types[bi] {
                    let e = crate::pattern::Engine::new(&rules, b.bone().meta.kind, ao)
                        .map_err(|e| RunError::Rules(format!("{} {}: {e}", b.spec, ao.code())))?;
                    row.push(Some(e));
                }
                engines.push(row);
            }
        }
        let config_hash = blake3::hash(canonical_config(cfg).as_bytes()).to_hex()[..16].to_string();
        Ok(Plan {
            bones,
            types,
            engines,
            run: RunColumns {
                config_hash,
                rules_hash,
                intact: cfg.output.intact,
            },
        })
    }

    /// Draw the case's bone and type and hash everything the case depends on.
    fn case_inputs(&self, cfg: &Config, case_id: u32) -> CaseInputs {
        let seed = case_seed(cfg.dataset.seed, case_id as u64);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(case_seed(seed, CHOICE_STREAM));
        let bone = pick(self.bones.iter().map(|b| b.weight), rng.random());
        let mix = &self.types[bone];
        let ao_type = mix[pick(mix.iter().map(|t| t.1), rng.random())].0;
        #[derive(Serialize)]
        struct Key<'a> {
            tool_version: &'a str,
            case_id: u32,
            seed: u64,
            bone_spec: &'a str,
            bone_hash: &'a str,
            ao_type: &'a str,
            sampler: crate::config::SamplerKind,
            // The transverse sampler's parameters, only when it is the sampler.
            #[serde(skip_serializing_if = "Option::is_none")]
            transverse: Option<&'a crate::pattern::TransverseParams>,
            centre_range: [f64; 2],
            max_attempts: u32,
            fracture: &'a crate::fracture::FractureOptions,
            formats: &'a [OutputFormat],
            points_per_fragment: u32,
            rules_hash: &'a str,
            // Only when set, so the input hash of a config without them is unchanged.
            #[serde(skip_serializing_if = "Option::is_none")]
            zones: Option<ZoneWeights>,
            #[serde(skip_serializing_if = "Option::is_none")]
            displacement: Option<&'a DisplacementConfig>,
        }
        let key = Key {
            tool_version: env!("CARGO_PKG_VERSION"),
            case_id,
            seed,
            bone_spec: &self.bones[bone].spec,
            bone_hash: &self.bones[bone].hash,
            ao_type: ao_type.code(),
            sampler: cfg.patterns.sampler,
            transverse: (cfg.patterns.sampler == crate::config::SamplerKind::Transverse)
                .then_some(&cfg.patterns.transverse),
            centre_range: cfg.patterns.centre_range,
            max_attempts: cfg.dataset.max_attempts,
            fracture: &cfg.fracture,
            formats: &cfg.output.formats,
            points_per_fragment: cfg.output.points_per_fragment,
            rules_hash: &self.run.rules_hash,
            zones: cfg.patterns.zones,
            displacement: Some(&cfg.output.displacement).filter(|d| d.enabled),
        };
        let input_hash = blake3::hash(serde_json::to_string(&key).unwrap_or_default().as_bytes())
            .to_hex()
            .to_string();
        CaseInputs {
            case_id,
            seed,
            bone,
            ao_type,
            input_hash,
        }
    }
}

/// The outcome of one case.
struct CaseOutcome {
    attempts: u32,
    rejections: Vec<String>,
    result: Option<(Pattern, Placement, f64, Fractured)>,
}

/// Draw the attempt's pattern: from the rule-table engine (validated and
/// classified back to its type, with a zone drawn from the tables), or from
/// the legacy transverse sampler.
fn sample_pattern(
    engine: Option<&crate::pattern::Engine>,
    cfg: &Config,
    rng: &mut rand_pcg::Pcg64,
) -> Result<Pattern, String> {
    match engine {
        Some(e) => e
            .sample_valid(rng, PATTERN_ATTEMPTS)
            .map(|(p, _)| p)
            .map_err(|e| e.to_string()),
        None => Ok(sample_transverse(&cfg.patterns.transverse, rng)),
    }
}

/// Patterns drawn per attempt before the attempt counts as rejected by the rules.
const PATTERN_ATTEMPTS: u32 = 200;

/// The message of a caught panic.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Try patterns until one fractures. A panic in a stage (a bug, never the
/// input's fault) is caught and recorded as that attempt's rejection, so one
/// bad case never stops a run.
fn run_case(
    cfg: &Config,
    pb: &PlanBone,
    engine: Option<&crate::pattern::Engine>,
    inputs: &CaseInputs,
) -> CaseOutcome {
    let bone = pb.bone();
    let mut rejections = Vec::new();
    let [d0, d1] = bone.diaphysis;
    for attempt in 0..cfg.dataset.max_attempts {
        let tried = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut rng = attempt_rng(inputs.seed, attempt);
            let pattern = sample_pattern(engine, cfg, &mut rng).map_err(FractureError::Rejected)?;
            let share = match (&cfg.patterns.zones, pattern.centre) {
                (Some(z), _) => zone_share(
                    z,
                    bone,
                    &pattern,
                    &cfg.fracture,
                    pb.prepared.long_edge_mm(),
                    &mut rng,
                ),
                // The rule tables drew the zone and the centre within it.
                (None, Some(c)) => {
                    fit_share(c, bone, &pattern, &cfg.fracture, pb.prepared.long_edge_mm())
                }
                (None, None) => {
                    let [a, b] = cfg.patterns.centre_range;
                    if b > a { rng.random_range(a..b) } else { a }
                }
            };
            let v = d0 + share * (d1 - d0);
            let placement = Placement {
                v_center: v,
                phi0: rng.random_range(0.0..std::f64::consts::TAU),
                radius: bone.profile_at(v).radius,
            };
            pb.prepared
                .fracture(&pattern, &placement, &cfg.fracture, rng.random())
                .map(|f| (pattern, placement, share, f))
        }));
        match tried {
            Ok(Ok(result)) => {
                return CaseOutcome {
                    attempts: attempt + 1,
                    rejections,
                    result: Some(result),
                };
            }
            Ok(Err(e @ FractureError::Rejected(_))) | Ok(Err(e @ FractureError::Invariant(_))) => {
                rejections.push(e.to_string())
            }
            Err(payload) => rejections.push(format!(
                "internal error (panic): {}",
                panic_message(payload.as_ref())
            )),
        }
    }
    CaseOutcome {
        attempts: cfg.dataset.max_attempts,
        rejections,
        result: None,
    }
}

/// Draw the fracture centre (share of the diaphysis) by the zone mix: a third
/// by weight, then uniform within it, clamped so the pattern and its margin fit
/// in the diaphysis. When the pattern cannot fit in the third at all, the
/// centre of the third is returned (the fracture engine then rejects the attempt).
fn zone_share(
    z: &ZoneWeights,
    bone: &Bone,
    pattern: &Pattern,
    opts: &crate::fracture::FractureOptions,
    long_edge_mm: f64,
    rng: &mut rand_pcg::Pcg64,
) -> f64 {
    let w = z.weights();
    let k = pick(w.iter().copied(), rng.random()) as f64;
    let (t0, t1) = (k / 3.0, (k + 1.0) / 3.0);
    let [d0, d1] = bone.diaphysis;
    let len = d1 - d0;
    if !(len > 0.0) {
        return 0.5 * (t0 + t1);
    }
    let r = bone.profile_at(d0 + 0.5 * (t0 + t1) * len).radius;
    let (ylo, yhi) = pattern.y_range();
    let margin = crate::fracture::zone_margin_mm(opts, r, long_edge_mm);
    // 2 % of R slack for the change of R within the third.
    let lo = ((-ylo * r + margin) * 1.02 / len).max(t0);
    let hi = (1.0 - (yhi * r + margin) * 1.02 / len).min(t1);
    let u: f64 = rng.random();
    if lo.is_finite() && hi.is_finite() && lo <= hi {
        lo + u * (hi - lo)
    } else {
        0.5 * (t0 + t1)
    }
}

/// `share` moved just enough that the pattern and its margin fit in the diaphysis.
fn fit_share(
    share: f64,
    bone: &Bone,
    pattern: &Pattern,
    opts: &crate::fracture::FractureOptions,
    long_edge_mm: f64,
) -> f64 {
    let [d0, d1] = bone.diaphysis;
    let len = d1 - d0;
    if !(len > 0.0) {
        return share;
    }
    let r = bone.profile_at(d0 + share * len).radius;
    let (ylo, yhi) = pattern.y_range();
    let margin = crate::fracture::zone_margin_mm(opts, r, long_edge_mm);
    let lo = (-ylo * r + margin) * 1.02 / len;
    let hi = 1.0 - (yhi * r + margin) * 1.02 / len;
    if lo.is_finite() && hi.is_finite() && lo <= hi {
        share.clamp(lo, hi)
    } else {
        share
    }
}

fn zone_of(share: f64) -> &'static str {
    if share < 1.0 / 3.0 {
        "proximal"
    } else if share < 2.0 / 3.0 {
        "middle"
    } else {
        "distal"
    }
}

/// The files of a case (name within the case folder, bytes), `case.json` among them, and its record.
fn case_files(
    cfg: &Config,
    plan: &Plan,
    inputs: &CaseInputs,
    o: &CaseOutcome,
) -> (CaseRecord, Vec<(String, Vec<u8>)>) {
    let version = env!("CARGO_PKG_VERSION");
    let pb = &plan.bones[inputs.bone];
    let bone = pb.bone();
    let rel = format!("cases/case_{:06}", inputs.case_id);
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut rec = CaseRecord {
        case_id: inputs.case_id,
        seed: inputs.seed,
        status: if o.result.is_some() {
            "ok".into()
        } else {
            "failed".into()
        },
        attempts: o.attempts,
        rejections: o.rejections.clone(),
        ao_type: inputs.ao_type.code().into(),
        ao_code: String::new(),
        zone: String::new(),
        bone_spec: pb.spec.clone(),
        bone: bone.meta.clone(),
        bone_length_mm: bone.centerline.length(),
        placement: None,
        centre_share: None,
        quality: None,
        perturbation_mm: None,
        pattern_params: Vec::new(),
        intact_volume_mm3: pb.prepared.intact_volume(),
        pattern_path: String::new(),
        fragments: Vec::new(),
        displacement: None,
        input_hash: inputs.input_hash.clone(),
        tool_version: version.into(),
    };
    if let Some((pattern, placement, share, fr)) = &o.result {
        rec.ao_code = format!("{}{}", bone.meta.kind.ao_segment(), pattern.ao_type.code());
        rec.zone = zone_of(*share).into();
        rec.placement = Some(*placement);
        rec.centre_share = Some(*share);
        rec.quality = Some(fr.quality);
        rec.perturbation_mm = Some(fr.perturbation_amplitude_mm);
        rec.pattern_params = pattern.params.clone();
        rec.pattern_path = format!("{rel}/pattern.json");
        files.push((
            "pattern.json".into(),
            serde_json::to_vec_pretty(pattern).unwrap_or_default(),
        ));
        files.push((
            "pattern.svg".into(),
            pattern_svg(pattern, placement.radius).into_bytes(),
        ));
        let mut neighbours: BTreeMap<u32, BTreeSet<u32>> = BTreeMap::new();
        for e in &pattern.edges {
            if e.left != e.right {
                neighbours.entry(e.left).or_default().insert(e.right);
                neighbours.entry(e.right).or_default().insert(e.left);
            }
        }
        let disp = &cfg.output.displacement;
        let poses = if disp.enabled {
            let (c, t, a, b) = bone.centerline.frame_at(placement.v_center);
            let mut rng = rand_pcg::Pcg64::seed_from_u64(case_seed(inputs.seed, DISPLACE_STREAM));
            let roles: Vec<_> = fr.fragments.iter().map(|f| f.role).collect();
            let meshes: Vec<&Mesh> = fr.fragments.iter().map(|f| &f.mesh).collect();
            draw_poses(&roles, &meshes, c, (t, a, b), disp, &mut rng)
        } else {
            Vec::new()
        };
        let encode = |mesh: &Mesh, fmt: OutputFormat, what: String| -> Vec<u8> {
            match fmt.mesh_format() {
                Some(Format::Ply) => ply_bytes(
                    mesh,
                    &[
                        format!("bonefrac {version} case {} {what}", inputs.case_id),
                        "face label: 1 outer cortex, 2 canal, 3 fracture surface".into(),
                    ],
                ),
                Some(other) => mesh_bytes(mesh, other),
                None => glb_bytes(mesh, &format!("case_{:06} {what}", inputs.case_id)),
            }
        };
        for (k, frag) in fr.fragments.iter().enumerate() {
            let stem = format!("{:02}_{}", frag.region, frag.role.name());
            let what = format!("fragment {} {}", frag.region, frag.role.name());
            let mut names = Vec::new();
            for &fmt in &cfg.output.formats {
                let file = format!("fragment_{stem}.{}", fmt.extension());
                let bytes = encode(&frag.mesh, fmt, what.clone());
                names.push(format!("{rel}/{file}"));
                files.push((file, bytes));
            }
            let pose = poses.get(k);
            let mut displaced_files = Vec::new();
            if let Some(p) = pose {
                let moved = apply_pose(&frag.mesh, &p.pose);
                let formats = if disp.formats.is_empty() {
                    &cfg.output.formats[..cfg.output.formats.len().min(1)]
                } else {
                    &disp.formats[..]
                };
                for &fmt in formats {
                    let file = format!("fragment_{stem}.displaced.{}", fmt.extension());
                    let bytes = encode(&moved, fmt, format!("{what} displaced"));
                    displaced_files.push(format!("{rel}/{file}"));
                    files.push((file, bytes));
                }
                if frag.role == crate::pattern::Role::DistalMain {
                    rec.displacement = p.motion;
                }
            }
            let mut points_path = String::new();
            if cfg.output.points_per_fragment > 0 {
                let mut rng = rand_pcg::Pcg64::seed_from_u64(case_seed(
                    inputs.seed,
                    POINTS_STREAM - frag.region as u64,
                ));
                let cloud = sample_points(
                    &frag.mesh,
                    cfg.output.points_per_fragment as usize,
                    &mut rng,
                );
                let file = format!("points_{stem}.ply");
                files.push((
                    file.clone(),
                    point_cloud_ply(
                        &cloud,
                        &[
                            format!("bonefrac {version} case {} fragment {} {} points", inputs.case_id, frag.region, frag.role.name()),
                            "normal: outward face normal; label: 1 outer cortex, 2 canal, 3 fracture surface".into(),
                        ],
                    ),
                ));
                points_path = format!("{rel}/{file}");
            }
            let (lo, hi) = frag.mesh.bounding_box().unwrap_or_default();
            rec.fragments.push(FragmentRecord {
                fragment_id: frag.region,
                role: frag.role.name(),
                volume_mm3: frag.volume,
                area_outer_mm2: frag.areas[Label::OuterCortex.code() as usize],
                area_canal_mm2: frag.areas[Label::Canal.code() as usize],
                area_fracture_mm2: frag.areas[Label::Fracture.code() as usize],
                triangles: frag.mesh.face_count() as u32,
                vertices: frag.mesh.vertex_count() as u32,
                bbox_min: lo.to_array(),
                bbox_max: hi.to_array(),
                files: names,
                points_path,
                neighbours: neighbours
                    .get(&frag.region)
                    .map(|s| s.iter().copied().collect())
                    .unwrap_or_default(),
                pose: pose.map(|p| p.pose),
                motion: pose.and_then(|p| p.motion),
                displaced_files,
            });
        }
    }
    files.push((
        "case.json".into(),
        serde_json::to_vec_pretty(&rec).unwrap_or_default(),
    ));
    (rec, files)
}

fn case_name(case_id: u32) -> String {
    format!("case_{case_id:06}")
}

/// Write a case folder: every file into `cases/.case_NNNNNN.tmp-PID`,
/// then the folder renamed into place (replacing an older one); with `fsync`
/// every file and both folders are flushed to the disk first. Returns the
/// journal's file entries, sorted by path.
fn write_case_dir(
    root: &Path,
    case_id: u32,
    files: &[(String, Vec<u8>)],
    fsync: bool,
) -> Result<Vec<FileEntry>, RunError> {
    let cases = root.join("cases");
    let name = case_name(case_id);
    let pid = std::process::id();
    let tmp = cases.join(format!(".{name}.tmp-{pid}"));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir(&tmp).map_err(|e| werr(&tmp, e))?;
    for (file, bytes) in files {
        let p = tmp.join(file);
        (|| -> std::io::Result<()> {
            let mut f = std::fs::File::create(&p)?;
            f.write_all(bytes)?;
            if fsync { f.sync_all() } else { Ok(()) }
        })()
        .map_err(|e| werr(&p, e))?;
    }
    if fsync {
        sync_dir(&tmp).map_err(|e| werr(&tmp, e))?;
    }
    let fin = cases.join(&name);
    if fin.exists() {
        let old = cases.join(format!(".{name}.old-{pid}"));
        let _ = std::fs::remove_dir_all(&old);
        std::fs::rename(&fin, &old).map_err(|e| werr(&fin, e))?;
        std::fs::rename(&tmp, &fin).map_err(|e| werr(&fin, e))?;
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(&tmp, &fin).map_err(|e| werr(&fin, e))?;
    }
    if fsync {
        sync_dir(&cases).map_err(|e| werr(&cases, e))?;
    }
    let mut entries: Vec<FileEntry> = files
        .iter()
        .map(|(f, b)| file_entry(format!("cases/{name}/{f}"), b))
        .collect();
    entries.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(entries)
}

/// Remove the temporary files (`.NAME.tmp-PID`, `.NAME.old-PID`) a killed run
/// left in the derived-file folders of `root`. Only called under the lock.
fn clean_temporaries(root: &Path) {
    for dir in [
        root.to_path_buf(),
        root.join("splits"),
        root.join("bones"),
        root.join("assembly"),
        root.join("stats"),
    ] {
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') && (name.contains(".tmp-") || name.contains(".old-")) {
                let p = e.path();
                let _ = if p.is_dir() {
                    std::fs::remove_dir_all(&p)
                } else {
                    std::fs::remove_file(&p)
                };
            }
        }
    }
}

/// Remove what a killed run left in `cases/` (temporary and old folders) and
/// case folders outside `keep`, and the temporaries of the derived files.
fn clean_cases_dir(root: &Path, keep: &BTreeSet<u32>) -> Result<(), RunError> {
    clean_temporaries(root);
    let cases = root.join("cases");
    let rd = match std::fs::read_dir(&cases) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(werr(&cases, e)),
    };
    for e in rd {
        let e = e.map_err(|e| werr(&cases, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let stale = if name.starts_with(".case_") {
            true
        } else if let Some(n) = name.strip_prefix("case_") {
            n.parse::<u32>()
                .map(|i| !keep.contains(&i))
                .unwrap_or(false)
        } else {
            false
        };
        if stale {
            let p = e.path();
            let r = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            r.map_err(|e| werr(&p, e))?;
        }
    }
    Ok(())
}

/// Run-level facts stored beside the data (`dataset.json`), compared by merge.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
struct DatasetInfo {
    name: String,
    cases: u32,
    config_hash: String,
    rules_hash: String,
    tool_version: String,
}

/// Generate the dataset described by `cfg` into `out`.
///
/// Every case is completed atomically and journalled; with `opts.resume`
/// current cases are kept. The manifests are rebuilt at the end.
pub fn generate(
    cfg: &Config,
    out: &Path,
    opts: &GenerateOptions,
    progress: &dyn Progress,
) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    let ids: Vec<u32> = (0..cfg.dataset.cases)
        .filter(|&i| opts.shard.is_none_or(|s| s.owns(i)))
        .collect();
    let jpath = out.join("journal.jsonl");
    if opts.check_only {
        let plan = Plan::new(cfg)?;
        return check(cfg, &plan, out, &ids, opts, progress, t0);
    }
    std::fs::create_dir_all(out.join("cases")).map_err(|e| werr(out, e))?;
    let _lock = lock_dir(out).map_err(|e| {
        if e.kind() == std::io::ErrorKind::WouldBlock {
            RunError::Locked(out.to_path_buf())
        } else {
            werr(out, e)
        }
    })?;
    let plan = Plan::new(cfg)?;
    let keep: BTreeSet<u32> = ids.iter().copied().collect();
    clean_cases_dir(out, &keep)?;
    let mut journal = if opts.resume {
        read_journal(&jpath).map_err(|e| werr(&jpath, e))?
    } else {
        BTreeMap::new()
    };
    journal.retain(|id, _| keep.contains(id));
    write_journal(&jpath, &journal, cfg.output.fsync).map_err(|e| werr(&jpath, e))?;
    let writer = JournalWriter::open(&jpath, cfg.output.fsync).map_err(|e| werr(&jpath, e))?;
    progress.start(ids.len() as u32);
    let plan_ms = t0.elapsed().as_secs_f64() * 1e3;
    // The intact bones are written while the first cases run.
    let (bones_written, results) = rayon::join(
        || write_intact_bones(cfg, &plan, out),
        || run_cases(cfg, &plan, out, &ids, &journal, &writer, progress),
    );
    bones_written?;
    let results = results?;
    drop(writer);

    let current = results.iter().filter(|r| r.1).count() as u32;
    let entries: BTreeMap<u32, JournalEntry> =
        results.into_iter().map(|(e, _)| (e.case_id, e)).collect();
    let cases_ms = t0.elapsed().as_secs_f64() * 1e3 - plan_ms;
    let mut summary = finalize(out, cfg, &plan.run, &entries)?;
    let total_ms = t0.elapsed().as_secs_f64() * 1e3;
    summary.plan_ms = plan_ms;
    summary.cases_ms = cases_ms;
    summary.finalize_ms = total_ms - plan_ms - cases_ms;
    summary.shard = opts.shard;
    summary.planned = ids.len() as u32;
    summary.current = current;
    summary.generated = summary.planned - current;
    summary.total_ms = total_ms;
    write_run_report(out, &summary, cfg.output.fsync)?;
    Ok(summary)
}

/// Write the intact bones (`bones/ID.ply`, each once) when asked for, and
/// remove those of an earlier config (or all of them, when no longer asked for).
fn write_intact_bones(cfg: &Config, plan: &Plan, out: &Path) -> Result<(), RunError> {
    let dir = out.join("bones");
    let mut want: BTreeMap<String, &Bone> = BTreeMap::new();
    if cfg.output.intact {
        std::fs::create_dir_all(&dir).map_err(|e| werr(out, e))?;
        for b in &plan.bones {
            want.entry(format!("{}.ply", b.bone().meta.id))
                .or_insert(b.bone());
        }
    }
    want.par_iter().try_for_each(|(name, bone)| {
        let p = dir.join(name);
        let bytes = ply_bytes(
            &bone.mesh,
            &[format!(
                "bonefrac {} intact bone {}",
                env!("CARGO_PKG_VERSION"),
                bone.meta.id
            )],
        );
        write_if_changed(&p, &bytes, cfg.output.fsync)
            .map(|_| ())
            .map_err(|e| werr(&p, e))
    })?;
    if let Ok(rd) = std::fs::read_dir(&dir) {
        for e in rd.flatten() {
            if !want.contains_key(e.file_name().to_string_lossy().as_ref()) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    Ok(())
}

/// Generate, check and write the cases `ids` in parallel, skipping those the
/// journal shows current; each finished case is appended to the journal.
/// Returns each case's journal entry and whether it was already current.
fn run_cases(
    cfg: &Config,
    plan: &Plan,
    out: &Path,
    ids: &[u32],
    journal: &BTreeMap<u32, JournalEntry>,
    writer: &JournalWriter,
    progress: &dyn Progress,
) -> Result<Vec<(JournalEntry, bool)>, RunError> {
    let jpath = out.join("journal.jsonl");
    let mut todo: Vec<CaseInputs> = ids.par_iter().map(|&i| plan.case_inputs(cfg, i)).collect();
    // Longest first, handed out one at a time as workers come free (greedy
    // list scheduling): the run does not wait at its end for one long case
    // that started late. The order only decides when a case runs, never
    // what it produces.
    let cost = |c: &CaseInputs| -> u64 {
        let current = journal
            .get(&c.case_id)
            .is_some_and(|e| e.input_hash == c.input_hash);
        if current {
            return 0;
        }
        plan.bones[c.bone].bone().mesh.face_count() as u64 * u64::from(cost_hint(c.ao_type))
    };
    todo.sort_by_cached_key(|c| (std::cmp::Reverse(cost(c)), c.case_id));
    todo.into_iter()
        .par_bridge()
        .map(|inputs| -> Result<(JournalEntry, bool), RunError> {
            let i = inputs.case_id;
            if let Some(e) = journal.get(&i)
                && e.input_hash == inputs.input_hash
                && e.verify(out)
            {
                progress.case_done(&CaseEvent {
                    case_id: i,
                    ok: e.status == "ok",
                    rejections: e.rejections,
                    skipped: true,
                    reason: String::new(),
                });
                return Ok((e.clone(), true));
            }
            let t = Instant::now();
            let engine = plan.types[inputs.bone]
                .iter()
                .position(|t| t.0 == inputs.ao_type)
                .and_then(|ti| {
                    plan.engines
                        .get(inputs.bone)
                        .and_then(|row| row.get(ti))
                        .and_then(|e| e.as_ref())
                });
            let outcome = run_case(cfg, &plan.bones[inputs.bone], engine, &inputs);
            let generate_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let (rec, files) = case_files(cfg, &plan, &inputs, &outcome);
            let written = write_case_dir(out, i, &files, cfg.output.fsync)?;
            let entry = JournalEntry {
                case_id: i,
                input_hash: inputs.input_hash,
                status: rec.status.clone(),
                rejections: rec.rejections.len() as u32,
                files: written,
                generate_ms,
                write_ms: t.elapsed().as_secs_f64() * 1e3,
            };
            writer.append(&entry).map_err(|e| werr(&jpath, e))?;
            progress.case_done(&CaseEvent {
                case_id: i,
                ok: rec.status == "ok",
                rejections: entry.rejections,
                skipped: false,
                reason: rec.rejections.last().cloned().unwrap_or_default(),
            });
            Ok((entry, false))
        })
        .collect()
}

/// The relative time a case of each type takes (the factory bench's
/// 100 k-triangle shaft: spirals cross the most faces, then the
/// fragmentary types): a scheduling hint, nothing else depends on it.
fn cost_hint(ao: AoType) -> u32 {
    match ao {
        AoType::A1 => 30,
        AoType::A2 => 21,
        AoType::A3 => 17,
        AoType::B2 => 25,
        AoType::B3 => 26,
        AoType::C2 => 24,
        AoType::C3 => 29,
    }
}

fn write_run_report(out: &Path, summary: &RunSummary, fsync: bool) -> Result<(), RunError> {
    let rp = out.join("run.json");
    write_atomic_sync(
        &rp,
        serde_json::to_string_pretty(summary)
            .unwrap_or_default()
            .as_bytes(),
        fsync,
    )
    .map_err(|e| werr(&rp, e))
}

fn check(
    cfg: &Config,
    plan: &Plan,
    out: &Path,
    ids: &[u32],
    opts: &GenerateOptions,
    progress: &dyn Progress,
    t0: Instant,
) -> Result<RunSummary, RunError> {
    let jpath = out.join("journal.jsonl");
    let journal = read_journal(&jpath).map_err(|e| werr(&jpath, e))?;
    progress.start(ids.len() as u32);
    let states: Vec<Option<JournalEntry>> = ids
        .par_iter()
        .map(|&i| {
            let inputs = plan.case_inputs(cfg, i);
            let cur = journal
                .get(&i)
                .filter(|e| e.input_hash == inputs.input_hash && e.verify(out))
                .cloned();
            progress.case_done(&CaseEvent {
                case_id: i,
                ok: cur.as_ref().is_some_and(|e| e.status == "ok"),
                rejections: cur.as_ref().map(|e| e.rejections).unwrap_or(0),
                skipped: cur.is_some(),
                reason: if cur.is_some() {
                    String::new()
                } else {
                    "stale or missing".into()
                },
            });
            cur
        })
        .collect();
    let present: Vec<&JournalEntry> = states.iter().flatten().collect();
    Ok(RunSummary {
        output: out.to_path_buf(),
        shard: opts.shard,
        planned: ids.len() as u32,
        ok: present.iter().filter(|e| e.status == "ok").count() as u32,
        failed: present.iter().filter(|e| e.status != "ok").count() as u32,
        generated: 0,
        current: present.len() as u32,
        missing: (ids.len() - present.len()) as u32,
        rejections: present.iter().map(|e| e.rejections).sum(),
        fragments: 0,
        total_ms: t0.elapsed().as_secs_f64() * 1e3,
        ..RunSummary::default()
    })
}

/// Assign `train` / `val` / `test` to the ok cases among `records` (failed cases get `""`).
///
/// Cases are grouped by AO/OTA type (when `stratify`), ordered within a group
/// by a hash of their seed, and the first `round(n·train)` go to train, the
/// next up to `round(n·(train+val))` to val, the rest to test. With `by_bone`
/// the same is done over bone instances and each case takes its bone's split.
/// The assignment depends only on the set of cases, so a merged dataset
/// splits exactly like an unsharded one.
pub fn assign_splits(records: &[CaseRecord], cfg: &SplitConfig) -> Vec<String> {
    fn split_name(k: usize, n: usize, cfg: &SplitConfig) -> &'static str {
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
    // The three manifests, and the plain-file layout beside them, are independent: in parallel.
    let manifests = || -> Result<(), RunError> {
        let (cases, rest) = rayon::join(
            || {
                let cp = out.join("cases.parquet");
                write_cases_parquet(&records, &splits, run, &cp, fsync).map_err(|e| werr(&cp, e))
            },
            || {
                let fp = out.join("fragments.parquet");
                write_fragments_parquet(&records, &splits, &fp, fsync).map_err(|e| werr(&fp, e))?;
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
        if cfg.output.assembly {
            write_assembly(out, &records, &splits, fsync)?;
        }
        let cfgp = out.join("config.toml");
        write_if_changed(&cfgp, canonical_config(cfg).as_bytes(), fsync)
            .map_err(|e| werr(&cfgp, e))?;
        let info = DatasetInfo {
            name: cfg.dataset.name.clone(),
            cases: cfg.dataset.cases,
            config_hash: run.config_hash.clone(),
            rules_hash: run.rules_hash.clone(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
        };
        let ip = out.join("dataset.json");
        write_if_changed(
            &ip,
            serde_json::to_string_pretty(&info)
                .unwrap_or_default()
                .as_bytes(),
            fsync,
        )
        .map_err(|e| werr(&ip, e))?;
        let jp = out.join("journal.jsonl");
        write_journal(&jp, entries, fsync).map_err(|e| werr(&jp, e))
    };
    let (m, l) = rayon::join(manifests, layout);
    m.and(l)?;
    Ok(RunSummary {
        output: out.to_path_buf(),
        ok: records.iter().filter(|r| r.status == "ok").count() as u32,
        failed: records.iter().filter(|r| r.status != "ok").count() as u32,
        rejections: records.iter().map(|r| r.rejections.len() as u32).sum(),
        fragments: records.iter().map(|r| r.fragments.len() as u32).sum(),
        ..RunSummary::default()
    })
}

/// Same file (hard link) check.
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        false
    }
}

/// The fracture-assembly layout: `assembly/case_NNNNNN/piece_K.<ext>` (hard
/// links to the fragment meshes, already in assembled pose; copies where links
/// fail) and `assembly/{train,val,test}.txt` listing the folders.
fn write_assembly(
    out: &Path,
    records: &[CaseRecord],
    splits: &[String],
    fsync: bool,
) -> Result<(), RunError> {
    let ad = out.join("assembly");
    std::fs::create_dir_all(&ad).map_err(|e| werr(&ad, e))?;
    let mut want = BTreeSet::new();
    for r in records.iter().filter(|r| r.status == "ok") {
        let name = case_name(r.case_id);
        want.insert(name.clone());
        let pieces: Vec<(String, PathBuf)> = r
            .fragments
            .iter()
            .enumerate()
            .filter_map(|(k, f)| {
                // OBJ when written (what most assembly loaders read), else the first format.
                let obj = f.files.iter().find(|p| p.ends_with(".obj"));
                obj.or(f.files.first()).map(|src| (src, k))
            })
            .map(|(src, k)| {
                let ext = Path::new(src)
                    .extension()
                    .map(|e| e.to_string_lossy().into_owned())
                    .unwrap_or_default();
                (format!("piece_{k}.{ext}"), out.join(src))
            })
            .collect();
        let dir = ad.join(&name);
        let current = std::fs::read_dir(&dir)
            .map(|rd| rd.count() == pieces.len())
            .unwrap_or(false)
            && pieces.iter().all(|(p, src)| same_file(&dir.join(p), src));
        if current {
            continue;
        }
        let tmp = ad.join(format!(".{name}.tmp-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir(&tmp).map_err(|e| werr(&tmp, e))?;
        for (p, src) in &pieces {
            let dst = tmp.join(p);
            if std::fs::hard_link(src, &dst).is_err() {
                std::fs::copy(src, &dst).map_err(|e| werr(&dst, e))?;
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::rename(&tmp, &dir).map_err(|e| werr(&dir, e))?;
    }
    for e in std::fs::read_dir(&ad).map_err(|e| werr(&ad, e))?.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if e.path().is_dir() && !want.contains(&n) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    for name in ["train", "val", "test"] {
        let text: String = records
            .iter()
            .zip(splits)
            .filter(|(_, s)| *s == name)
            .map(|(r, _)| format!("{}\n", case_name(r.case_id)))
            .collect();
        let p = ad.join(format!("{name}.txt"));
        write_if_changed(&p, text.as_bytes(), fsync).map_err(|e| werr(&p, e))?;
    }
    Ok(())
}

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
        .map_err(|e| RunError::Merge(e.to_string()))?;
    let info: DatasetInfo =
        serde_json::from_str(&info_text).map_err(|e| werr(&first.join("dataset.json"), e))?;
    let run = RunColumns {
        config_hash: info.config_hash.clone(),
        rules_hash: info.rules_hash.clone(),
        intact: cfg.output.intact,
    };
    std::fs::create_dir_all(out.join("cases")).map_err(|e| werr(out, e))?;
    let _lock = lock_dir(out).map_err(|e| {
        if e.kind() == std::io::ErrorKind::WouldBlock {
            RunError::Locked(out.to_path_buf())
        } else {
            werr(out, e)
        }
    })?;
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
                    let bytes = std::fs::read(&p).map_err(|err| werr(&p, err))?;
                    files.push((
                        Path::new(&f.path)
                            .file_name()
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                        bytes,
                    ));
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
