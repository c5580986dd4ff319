//! The dataset run: cases in parallel (rayon), each with a seed derived from
//! the run seed and its index, written in case order into a staging folder
//! that is renamed into place when the run completes.

use crate::bone::{Bone, shaft_bone};
use crate::config::Config;
use crate::export::{CaseRow, FragmentRow, write_cases_parquet, write_fragments_parquet};
use crate::fracture::{FractureError, Fractured, Placement, fracture};
use crate::fsutil::write_atomic;
use crate::mesh::Label;
use crate::mesh::io::{Format, mesh_bytes, ply_bytes};
use crate::pattern::{Pattern, pattern_svg, sample_transverse};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The seed of case `index` in a run seeded `run_seed` (SplitMix64 of both).
pub fn case_seed(run_seed: u64, index: u64) -> u64 {
    let mut z = run_seed
        ^ index
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0x6A09_E667_F3BC_C909);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A run failed as a whole (as opposed to a case failing).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The bone could not be built.
    #[error("bone: {0}")]
    Bone(String),
    /// Writing the outputs failed.
    #[error("{path}: {message}")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

fn werr(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// What a run did.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Dataset folder.
    pub output: PathBuf,
    /// Cases asked for.
    pub cases: u32,
    /// Cases written.
    pub ok: u32,
    /// Cases that failed after every attempt.
    pub failed: u32,
    /// Rejected attempts over all cases.
    pub rejections: u32,
    /// Fragments written.
    pub fragments: u32,
    /// Wall time, ms.
    pub total_ms: f64,
}

/// The outcome of one case.
struct CaseOutcome {
    index: u32,
    seed: u64,
    attempts: u32,
    last_rejection: String,
    result: Option<(Pattern, Placement, Fractured)>,
    ms: f64,
}

fn run_case(cfg: &Config, bone: &Bone, index: u32) -> CaseOutcome {
    let t0 = Instant::now();
    let seed = case_seed(cfg.dataset.seed, index as u64);
    let mut last_rejection = String::new();
    let mut attempts = 0;
    let [d0, d1] = bone.diaphysis;
    for attempt in 0..cfg.dataset.max_attempts {
        attempts = attempt + 1;
        let aseed = case_seed(seed, attempt as u64);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(aseed);
        let pattern = sample_transverse(&cfg.patterns.transverse, &mut rng);
        let [a, b] = cfg.patterns.centre_range;
        let share = if b > a { rng.random_range(a..b) } else { a };
        let v = d0 + share * (d1 - d0);
        let placement = Placement {
            v_center: v,
            phi0: rng.random_range(0.0..std::f64::consts::TAU),
            radius: bone.profile_at(v).radius,
        };
        match fracture(bone, &pattern, &placement, &cfg.fracture, rng.random()) {
            Ok(f) => {
                return CaseOutcome {
                    index,
                    seed,
                    attempts,
                    last_rejection,
                    result: Some((pattern, placement, f)),
                    ms: t0.elapsed().as_secs_f64() * 1e3,
                };
            }
            Err(e @ FractureError::Rejected(_)) | Err(e @ FractureError::Invariant(_)) => {
                last_rejection = e.to_string()
            }
        }
    }
    CaseOutcome {
        index,
        seed,
        attempts,
        last_rejection,
        result: None,
        ms: t0.elapsed().as_secs_f64() * 1e3,
    }
}

/// Hex digest of bytes (FNV-1a 64), for config and table hashes.
pub fn hash_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Progress reports during a run.
pub trait Progress: Sync {
    /// A case finished (`ok` or failed) after `attempts` attempts.
    fn case_done(&self, index: u32, ok: bool, attempts: u32);
}

/// Run the dataset described by `cfg` into `out` (replaced atomically at the end).
pub fn generate(cfg: &Config, out: &Path, progress: &dyn Progress) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    let bone = shaft_bone(&cfg.bone).map_err(|e| RunError::Bone(e.to_string()))?;
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| werr(parent, e))?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "dataset".into());
    let stage = parent.join(format!(".{name}.staging-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&stage);
    std::fs::create_dir_all(stage.join("cases")).map_err(|e| werr(&stage, e))?;
    let res = generate_into(cfg, &bone, &stage, progress, t0);
    match res {
        Ok(mut summary) => {
            // Swap the finished staging folder into place.
            let old = parent.join(format!(".{name}.old-{}", std::process::id()));
            if out.exists() {
                std::fs::rename(out, &old).map_err(|e| werr(out, e))?;
            }
            std::fs::rename(&stage, out).map_err(|e| werr(out, e))?;
            let _ = std::fs::remove_dir_all(&old);
            summary.output = out.to_path_buf();
            Ok(summary)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&stage);
            Err(e)
        }
    }
}

fn generate_into(
    cfg: &Config,
    bone: &Bone,
    root: &Path,
    progress: &dyn Progress,
    t0: Instant,
) -> Result<RunSummary, RunError> {
    let config_text = toml::to_string(cfg).unwrap_or_default();
    let config_hash = hash_hex(config_text.as_bytes());
    let version = env!("CARGO_PKG_VERSION").to_string();
    let outcomes: Vec<CaseOutcome> = (0..cfg.dataset.cases)
        .into_par_iter()
        .map(|i| {
            let o = run_case(cfg, bone, i);
            progress.case_done(i, o.result.is_some(), o.attempts);
            o
        })
        .collect();
    let written: Vec<Result<(CaseRow, Vec<FragmentRow>), RunError>> = outcomes
        .par_iter()
        .map(|o| write_case(cfg, bone, root, o, &config_hash, &version))
        .collect();
    let mut cases = Vec::new();
    let mut frags = Vec::new();
    for w in written {
        let (c, f) = w?;
        cases.push(c);
        frags.extend(f);
    }
    if cfg.output.intact {
        let p = root.join("intact_bone.ply");
        write_atomic(
            &p,
            &ply_bytes(
                &bone.mesh,
                &[format!("bonefrac intact bone {}", bone.meta.id)],
            ),
        )
        .map_err(|e| werr(&p, e))?;
    }
    let cp = root.join("cases.parquet");
    write_cases_parquet(&cases, &cp).map_err(|e| werr(&cp, e))?;
    let fp = root.join("fragments.parquet");
    write_fragments_parquet(&frags, &fp).map_err(|e| werr(&fp, e))?;
    let summary = RunSummary {
        output: root.to_path_buf(),
        cases: cfg.dataset.cases,
        ok: cases.iter().filter(|c| c.status == "ok").count() as u32,
        failed: cases.iter().filter(|c| c.status != "ok").count() as u32,
        rejections: outcomes
            .iter()
            .map(|o| o.attempts - o.result.is_some() as u32)
            .sum(),
        fragments: frags.len() as u32,
        total_ms: t0.elapsed().as_secs_f64() * 1e3,
    };
    let rp = root.join("run.json");
    write_atomic(
        &rp,
        serde_json::to_string_pretty(&summary)
            .unwrap_or_default()
            .as_bytes(),
    )
    .map_err(|e| werr(&rp, e))?;
    Ok(summary)
}

#[derive(Serialize)]
struct CaseJson<'a> {
    case_id: u32,
    seed: u64,
    status: &'a str,
    attempts: u32,
    last_rejection: &'a str,
    ao_code: String,
    bone: &'a crate::bone::BoneMeta,
    placement: Option<&'a Placement>,
    quality: Option<&'a crate::fracture::Quality>,
    perturbation_mm: f64,
    intact_volume_mm3: f64,
    fragments: Vec<FragmentJson>,
    tool_version: &'a str,
}

#[derive(Serialize)]
struct FragmentJson {
    fragment_id: u32,
    role: String,
    volume_mm3: f64,
    area_outer_mm2: f64,
    area_canal_mm2: f64,
    area_fracture_mm2: f64,
    files: Vec<String>,
}

fn write_case(
    cfg: &Config,
    bone: &Bone,
    root: &Path,
    o: &CaseOutcome,
    config_hash: &str,
    version: &str,
) -> Result<(CaseRow, Vec<FragmentRow>), RunError> {
    let rel = format!("cases/case_{:06}", o.index);
    let dir = root.join(&rel);
    std::fs::create_dir_all(&dir).map_err(|e| werr(&dir, e))?;
    let mut frag_rows = Vec::new();
    let mut frag_json = Vec::new();
    let mut row = CaseRow {
        case_id: o.index,
        seed: o.seed,
        status: if o.result.is_some() {
            "ok".into()
        } else {
            "failed".into()
        },
        ao_code: String::new(),
        ao_type: String::new(),
        bone_id: bone.meta.id.clone(),
        bone: bone.meta.kind.name().into(),
        side: format!("{:?}", bone.meta.side).to_lowercase(),
        bone_length_mm: bone.centerline.length(),
        centre_v_mm: f64::NAN,
        rotation_deg: f64::NAN,
        radius_mm: f64::NAN,
        perturbation_mm: f64::NAN,
        fragments: 0,
        attempts: o.attempts,
        last_rejection: o.last_rejection.clone(),
        intact_volume_mm3: crate::mesh::signed_volume(&bone.mesh),
        quality_mean_before: f64::NAN,
        quality_mean_after: f64::NAN,
        quality_min_after: f64::NAN,
        path: rel.clone(),
        config_hash: config_hash.into(),
        tool_version: version.into(),
        generate_ms: o.ms,
    };
    if let Some((pattern, placement, fr)) = &o.result {
        row.ao_code = format!("{}{}", bone.meta.kind.ao_segment(), pattern.ao_type.code());
        row.ao_type = pattern.ao_type.code().into();
        row.centre_v_mm = placement.v_center;
        row.rotation_deg = placement.phi0.to_degrees();
        row.radius_mm = placement.radius;
        row.perturbation_mm = fr.perturbation_amplitude_mm;
        row.fragments = fr.fragments.len() as u32;
        row.quality_mean_before = fr.quality.mean_before;
        row.quality_mean_after = fr.quality.mean_after;
        row.quality_min_after = fr.quality.min_after;
        let pj = dir.join("pattern.json");
        write_atomic(
            &pj,
            serde_json::to_string_pretty(pattern)
                .unwrap_or_default()
                .as_bytes(),
        )
        .map_err(|e| werr(&pj, e))?;
        let ps = dir.join("pattern.svg");
        write_atomic(&ps, pattern_svg(pattern, placement.radius).as_bytes())
            .map_err(|e| werr(&ps, e))?;
        for frag in &fr.fragments {
            let stem = format!("fragment_{:02}_{}", frag.region, frag.role.name());
            let mut files = Vec::new();
            for &fmt in &cfg.output.formats {
                let file = format!("{stem}.{}", fmt.extension());
                let p = dir.join(&file);
                let bytes = match fmt {
                    Format::Ply => ply_bytes(
                        &frag.mesh,
                        &[
                            format!(
                                "bonefrac {version} case {} fragment {} {}",
                                o.index,
                                frag.region,
                                frag.role.name()
                            ),
                            "face label: 1 outer cortex, 2 canal, 3 fracture surface".into(),
                        ],
                    ),
                    other => mesh_bytes(&frag.mesh, other),
                };
                write_atomic(&p, &bytes).map_err(|e| werr(&p, e))?;
                files.push(format!("{rel}/{file}"));
            }
            let (lo, hi) = frag.mesh.bounding_box().unwrap_or_default();
            frag_rows.push(FragmentRow {
                case_id: o.index,
                fragment_id: frag.region,
                role: frag.role.name(),
                area_outer_mm2: frag.areas[Label::OuterCortex.code() as usize],
                area_canal_mm2: frag.areas[Label::Canal.code() as usize],
                area_fracture_mm2: frag.areas[Label::Fracture.code() as usize],
                volume_mm3: frag.volume,
                triangles: frag.mesh.face_count() as u32,
                vertices: frag.mesh.vertex_count() as u32,
                bbox_min: lo.to_array(),
                bbox_max: hi.to_array(),
                path: files.first().cloned().unwrap_or_default(),
            });
            frag_json.push(FragmentJson {
                fragment_id: frag.region,
                role: frag.role.name(),
                volume_mm3: frag.volume,
                area_outer_mm2: frag.areas[1],
                area_canal_mm2: frag.areas[2],
                area_fracture_mm2: frag.areas[3],
                files,
            });
        }
    }
    let cj = CaseJson {
        case_id: o.index,
        seed: o.seed,
        status: &row.status,
        attempts: o.attempts,
        last_rejection: &o.last_rejection,
        ao_code: row.ao_code.clone(),
        bone: &bone.meta,
        placement: o.result.as_ref().map(|r| &r.1),
        quality: o.result.as_ref().map(|r| &r.2.quality),
        perturbation_mm: row.perturbation_mm,
        intact_volume_mm3: row.intact_volume_mm3,
        fragments: frag_json,
        tool_version: version,
    };
    let p = dir.join("case.json");
    write_atomic(
        &p,
        serde_json::to_string_pretty(&cj)
            .unwrap_or_default()
            .as_bytes(),
    )
    .map_err(|e| werr(&p, e))?;
    Ok((row, frag_rows))
}
