//! `bonefrac validate`: the round trip at scale. Cases of every type on
//! several bones are fractured from sampled patterns, voxelised, turned into
//! CT-like meshes (labels gone), extracted back and compared with the truth:
//! line distances on both layers, the type, and the height-map distance of
//! the proximal main fragment. The labelled fragments are extracted too
//! (the near-exact round trip).

use super::{Case, make_case, roundtrip_case};
use crate::bone::{self, Library};
use crate::extract::{ExtractOptions, ShaftFrame, find_surfaces};
use crate::fracture::{FractureOptions, PreparedBone};
use crate::heightmap::{HeightMapOptions, height_map};
use crate::pattern::{AoType, Role, Rules};
use crate::seeds::case_seed;
use crate::volume::{ct_like_meshes, grid_around, voxelize};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What `bonefrac validate` runs (a TOML file, every key optional).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ValidateConfig {
    /// BONE specs or library names. Default value: opensim_femur_r, opensim_humerus_r, opensim_tibia_r.
    pub bones: Vec<String>,
    /// Types. Default value: all seven.
    pub types: Vec<AoType>,
    /// Cases per bone and type. Default value: 10.
    pub cases_per_type: usize,
    /// Run seed. Default value: 1.
    pub seed: u64,
    /// Voxel side of the CT-like meshes, mm. Default value: 0.5.
    pub voxel_mm: f64,
    /// Taubin smoothing iterations of the CT-like meshes. Default value: 4.
    pub smoothing: usize,
    /// Extraction options.
    pub extract: ExtractOptions,
}

impl Default for ValidateConfig {
    fn default() -> Self {
        ValidateConfig {
            bones: vec![
                "opensim_femur_r".into(),
                "opensim_humerus_r".into(),
                "opensim_tibia_r".into(),
            ],
            types: AoType::ALL.to_vec(),
            cases_per_type: 10,
            seed: 1,
            voxel_mm: 0.5,
            smoothing: 4,
            extract: ExtractOptions::default(),
        }
    }
}

/// One case's figures.
#[derive(Clone, Debug, Serialize)]
pub struct CaseFigures {
    /// Case index.
    pub case: usize,
    /// Bone spec.
    pub bone: String,
    /// Sampled type.
    pub ao_type: String,
    /// Case seed.
    pub seed: u64,
    /// Labelled round trip: outer median, mm.
    pub labelled_outer_median_mm: f64,
    /// Labelled round trip: inner median, mm.
    pub labelled_inner_median_mm: f64,
    /// CT-like: outer mean, mm.
    pub outer_mean_mm: f64,
    /// CT-like: outer median, mm.
    pub outer_median_mm: f64,
    /// CT-like: outer 95th percentile, mm.
    pub outer_p95_mm: f64,
    /// CT-like: outer Hausdorff, mm.
    pub outer_hausdorff_mm: f64,
    /// CT-like: inner mean, mm.
    pub inner_mean_mm: f64,
    /// CT-like: inner median, mm.
    pub inner_median_mm: f64,
    /// CT-like: inner 95th percentile, mm.
    pub inner_p95_mm: f64,
    /// CT-like: inner Hausdorff, mm.
    pub inner_hausdorff_mm: f64,
    /// Type of the pattern extracted from the CT-like meshes (empty when extraction failed).
    pub extracted_type: String,
    /// Whether it equals the sampled type.
    pub type_ok: bool,
    /// Mean height of the true proximal fragment's map, mm.
    pub heightmap_true_mm: f64,
    /// Mean height of the CT-like proximal fragment's map, mm.
    pub heightmap_ct_mm: f64,
    /// Why the case failed, empty when it did not.
    pub error: String,
}

/// Run one case: make it, extract it labelled and CT-like, measure.
fn run_case(
    i: usize,
    spec: &str,
    pb: &PreparedBone,
    frame: &ShaftFrame,
    rules: &Rules,
    ao: AoType,
    seed: u64,
    cfg: &ValidateConfig,
    keep: Option<&Path>,
) -> CaseFigures {
    let mut fig = CaseFigures {
        case: i,
        bone: spec.to_string(),
        ao_type: ao.code().to_string(),
        seed,
        labelled_outer_median_mm: f64::NAN,
        labelled_inner_median_mm: f64::NAN,
        outer_mean_mm: f64::NAN,
        outer_median_mm: f64::NAN,
        outer_p95_mm: f64::NAN,
        outer_hausdorff_mm: f64::NAN,
        inner_mean_mm: f64::NAN,
        inner_median_mm: f64::NAN,
        inner_p95_mm: f64::NAN,
        inner_hausdorff_mm: f64::NAN,
        extracted_type: String::new(),
        type_ok: false,
        heightmap_true_mm: f64::NAN,
        heightmap_ct_mm: f64::NAN,
        error: String::new(),
    };
    let case: Case = match make_case(pb, rules, ao, seed, &FractureOptions::default()) {
        Ok(c) => c,
        Err(e) => {
            fig.error = format!("case: {}", crate::errors::chain(&e));
            return fig;
        }
    };
    let labelled: Vec<(String, crate::mesh::Mesh)> = case
        .fractured
        .fragments
        .iter()
        .map(|f| (f.role.name(), f.mesh.clone()))
        .collect();
    match roundtrip_case(&case, frame, labelled, &cfg.extract) {
        Ok((_, rt)) => {
            fig.labelled_outer_median_mm = rt.outer.median_mm;
            fig.labelled_inner_median_mm = rt.inner.median_mm;
        }
        Err(e) => fig.error = format!("labelled: {}", crate::errors::chain(&e)),
    }
    let meshes: Vec<&crate::mesh::Mesh> =
        case.fractured.fragments.iter().map(|f| &f.mesh).collect();
    let ct = grid_around(&meshes, cfg.voxel_mm, 2.0)
        .and_then(|g| voxelize(&meshes, g))
        .map(|v| ct_like_meshes(&v, cfg.smoothing));
    let ct = match ct {
        Ok(c) => c,
        Err(e) => {
            fig.error = format!("volume: {e}");
            return fig;
        }
    };
    let named: Vec<(String, crate::mesh::Mesh)> = ct
        .into_iter()
        .enumerate()
        .map(|(k, m)| (format!("ct_{k}"), m))
        .collect();
    let prox = case
        .fractured
        .fragments
        .iter()
        .position(|f| f.role == Role::ProximalMain);
    // Height maps: the true proximal fragment and its CT-like twin.
    if let Some(p) = prox {
        let hm = HeightMapOptions::default();
        let truth = find_surfaces(case.fractured.fragments[p].mesh.clone(), frame, "true")
            .ok()
            .and_then(|s| height_map(&s, frame, &hm).ok());
        let ctm = find_surfaces(named[p].1.clone(), frame, "ct")
            .ok()
            .and_then(|s| height_map(&s, frame, &hm).ok());
        fig.heightmap_true_mm = truth.map_or(f64::NAN, |m| m.mean_mm);
        fig.heightmap_ct_mm = ctm.map_or(f64::NAN, |m| m.mean_mm);
    }
    let ct_meshes: Vec<crate::mesh::Mesh> = match keep {
        Some(_) => named.iter().map(|(_, m)| m.clone()).collect(),
        None => Vec::new(),
    };
    let (ex, rt) = match roundtrip_case(&case, frame, named, &cfg.extract) {
        Ok(r) => r,
        Err(e) => {
            if fig.error.is_empty() {
                fig.error = format!("ct-like: {}", crate::errors::chain(&e));
            }
            if let Some(dir) = keep {
                keep_case(dir, &fig, &case, None, &ct_meshes, frame);
            }
            return fig;
        }
    };
    fig.outer_mean_mm = rt.outer.mean_mm;
    fig.outer_median_mm = rt.outer.median_mm;
    fig.outer_p95_mm = rt.outer.p95_mm;
    fig.outer_hausdorff_mm = rt.outer.hausdorff_mm;
    fig.inner_mean_mm = rt.inner.mean_mm;
    fig.inner_median_mm = rt.inner.median_mm;
    fig.inner_p95_mm = rt.inner.p95_mm;
    fig.inner_hausdorff_mm = rt.inner.hausdorff_mm;
    fig.extracted_type = rt.extracted_type.code().to_string();
    fig.type_ok = rt.extracted_type == ao;
    if let Some(dir) = keep
        && misses_target(&fig)
    {
        keep_case(dir, &fig, &case, Some(&ex.pattern), &ct_meshes, frame);
    }
    fig
}

/// The case misses a figure the round trip should reach: its CT-like
/// extraction failed, gave another type, or a layer's 95th percentile is
/// 1.5 mm or more.
fn misses_target(f: &CaseFigures) -> bool {
    !f.error.is_empty() || !f.type_ok || !(f.outer_p95_mm < 1.5 && f.inner_p95_mm < 1.5)
}

/// Write what a reader needs to see why a case missed: `case.json` (its
/// figures and placement), the true and extracted patterns, an overlay
/// picture of their lines on both layers, and the CT-like meshes. A
/// failure to write is reported and does not stop the run.
fn keep_case(
    dir: &Path,
    fig: &CaseFigures,
    case: &Case,
    extracted: Option<&crate::pattern::Pattern>,
    ct: &[crate::mesh::Mesh],
    frame: &ShaftFrame,
) {
    let d = dir.join(format!("case_{:04}_{}_{}", fig.case, fig.bone, fig.ao_type));
    let r = case.placement.radius;
    let t = frame
        .profile_at(case.placement.v_center)
        .map(|s| s.thickness)
        .unwrap_or(0.0);
    let title = format!(
        "case {} {} {} seed {}: extracted {} — outer p95 {:.2} mm, inner p95 {:.2} mm{}",
        fig.case,
        fig.bone,
        fig.ao_type,
        fig.seed,
        if fig.extracted_type.is_empty() {
            "nothing"
        } else {
            &fig.extracted_type
        },
        fig.outer_p95_mm,
        fig.inner_p95_mm,
        if fig.error.is_empty() {
            String::new()
        } else {
            format!(" — {}", fig.error)
        }
    );
    let result = (|| -> std::io::Result<()> {
        std::fs::create_dir_all(&d)?;
        crate::fsutil::write_atomic(
            &d.join("case.json"),
            pretty(&serde_json::json!({
                "figures": fig,
                "placement": case.placement,
            }))
            .as_bytes(),
        )?;
        crate::fsutil::write_atomic(&d.join("truth.json"), pretty(&case.pattern).as_bytes())?;
        if let Some(e) = extracted {
            crate::fsutil::write_atomic(&d.join("extracted.json"), pretty(e).as_bytes())?;
        }
        let svg =
            super::overlay::overlay_svg(&case.pattern, extracted, r, (r - t).max(0.1 * r), &title);
        crate::fsutil::write_atomic(&d.join("overlay.svg"), svg.as_bytes())?;
        for (k, m) in ct.iter().enumerate() {
            crate::fsutil::write_atomic(
                &d.join(format!("ct_{k}.ply")),
                &crate::mesh::io::ply_bytes(m, &[]),
            )?;
        }
        Ok(())
    })();
    if let Err(e) = result {
        eprintln!(
            "warning: could not keep case {} in {}: {e}",
            fig.case,
            d.display()
        );
    }
}

/// Pretty JSON and a final newline.
fn pretty<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_default() + "\n"
}

/// Why a validation run could not start.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// A bone could not be built.
    #[error("bone {spec}")]
    Bone {
        /// The spec.
        spec: String,
        /// Why.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The rules did not load.
    #[error("rules")]
    Rules(#[from] crate::pattern::RulesError),
}

/// Run the validation: every bone × type × `cases_per_type`, in parallel;
/// `progress` is called after each case.
pub fn run_validation(
    cfg: &ValidateConfig,
    keep: Option<&Path>,
    progress: &(dyn Fn(&CaseFigures) + Sync),
) -> Result<Vec<CaseFigures>, ValidateError> {
    use rayon::prelude::*;
    let rules = Rules::embedded()?;
    let lib = Library::embedded();
    let mut bones = Vec::new();
    for spec in &cfg.bones {
        let b = bone::resolve(spec, &lib).map_err(|e| ValidateError::Bone {
            spec: spec.clone(),
            source: Box::new(e),
        })?;
        let frame = ShaftFrame::of_bone(&b);
        let pb = PreparedBone::new(b).map_err(|e| ValidateError::Bone {
            spec: spec.clone(),
            source: Box::new(e),
        })?;
        bones.push((spec.clone(), pb, frame));
    }
    let mut jobs = Vec::new();
    for (bi, _) in bones.iter().enumerate() {
        for ao in &cfg.types {
            for _ in 0..cfg.cases_per_type {
                jobs.push((bi, *ao));
            }
        }
    }
    let out: Vec<CaseFigures> = jobs
        .par_iter()
        .enumerate()
        .map(|(i, (bi, ao))| {
            let (spec, pb, frame) = &bones[*bi];
            let f = run_case(
                i,
                spec,
                pb,
                frame,
                &rules,
                *ao,
                case_seed(cfg.seed, i as u64),
                cfg,
                keep,
            );
            progress(&f);
            f
        })
        .collect();
    Ok(out)
}

/// Summary figures over a set of cases.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Which cases (`all`, a type, a bone).
    pub group: String,
    /// Cases.
    pub cases: usize,
    /// Cases whose CT-like extraction failed.
    pub failed: usize,
    /// Median over cases of the labelled round trip's median (both layers), mm.
    pub labelled_median_mm: f64,
    /// Median over cases of the outer-layer median distance, mm.
    pub outer_median_mm: f64,
    /// 95th percentile over cases of the outer-layer 95th percentile, mm.
    pub outer_p95_mm: f64,
    /// Median over cases of the inner-layer median distance, mm.
    pub inner_median_mm: f64,
    /// 95th percentile over cases of the inner-layer 95th percentile, mm.
    pub inner_p95_mm: f64,
    /// Median Hausdorff distance (larger of the two layers), mm.
    pub hausdorff_median_mm: f64,
    /// Share of cases whose extracted type equals the sampled one, %.
    pub type_agreement_pct: f64,
    /// Median |true − CT-like| mean height of the proximal fragment, mm.
    pub heightmap_distance_mm: f64,
}

fn quantile(v: &mut Vec<f64>, q: f64) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The summary of `cases` under the name `group`.
pub fn summarize(group: &str, cases: &[&CaseFigures]) -> Summary {
    let col =
        |f: &dyn Fn(&CaseFigures) -> f64| -> Vec<f64> { cases.iter().map(|c| f(c)).collect() };
    let failed = cases
        .iter()
        .filter(|c| !c.outer_median_mm.is_finite())
        .count();
    Summary {
        group: group.to_string(),
        cases: cases.len(),
        failed,
        labelled_median_mm: quantile(
            &mut col(&|c| c.labelled_outer_median_mm.max(c.labelled_inner_median_mm)),
            0.5,
        ),
        outer_median_mm: quantile(&mut col(&|c| c.outer_median_mm), 0.5),
        outer_p95_mm: quantile(&mut col(&|c| c.outer_p95_mm), 0.95),
        inner_median_mm: quantile(&mut col(&|c| c.inner_median_mm), 0.5),
        inner_p95_mm: quantile(&mut col(&|c| c.inner_p95_mm), 0.95),
        hausdorff_median_mm: quantile(
            &mut col(&|c| c.outer_hausdorff_mm.max(c.inner_hausdorff_mm)),
            0.5,
        ),
        type_agreement_pct: 100.0 * cases.iter().filter(|c| c.type_ok).count() as f64
            / cases.len().max(1) as f64,
        heightmap_distance_mm: quantile(
            &mut col(&|c| (c.heightmap_true_mm - c.heightmap_ct_mm).abs()),
            0.5,
        ),
    }
}

/// Summaries: all cases, then per type, then per bone.
pub fn summaries(cases: &[CaseFigures]) -> Vec<Summary> {
    let mut out = vec![summarize("all", &cases.iter().collect::<Vec<_>>())];
    let mut types: Vec<&str> = cases.iter().map(|c| c.ao_type.as_str()).collect();
    types.sort();
    types.dedup();
    for t in types {
        let sel: Vec<&CaseFigures> = cases.iter().filter(|c| c.ao_type == t).collect();
        out.push(summarize(t, &sel));
    }
    let mut bones: Vec<&str> = cases.iter().map(|c| c.bone.as_str()).collect();
    bones.sort();
    bones.dedup();
    for b in bones {
        let sel: Vec<&CaseFigures> = cases.iter().filter(|c| c.bone == b).collect();
        out.push(summarize(b, &sel));
    }
    out
}

/// The summaries as a Markdown table.
pub fn summary_markdown(s: &[Summary]) -> String {
    use std::fmt::Write;
    let mut o = String::from(
        "| group | cases | failed | labelled median (mm) | outer median (mm) | outer p95 (mm) | inner median (mm) | inner p95 (mm) | Hausdorff median (mm) | type agreement (%) | height-map distance (mm) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in s {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} | {:.3} |",
            r.group,
            r.cases,
            r.failed,
            r.labelled_median_mm,
            r.outer_median_mm,
            r.outer_p95_mm,
            r.inner_median_mm,
            r.inner_p95_mm,
            r.hausdorff_median_mm,
            r.type_agreement_pct,
            r.heightmap_distance_mm
        );
    }
    o
}

/// Rows as CSV (the struct's field names as the header).
pub fn csv_of<T: Serialize>(rows: &[T]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).expect("CSV to memory");
    }
    String::from_utf8(w.into_inner().expect("CSV to memory")).expect("UTF-8")
}
