//! The Parquet manifests: one row per case, one row per fragment.

use polars::prelude::*;
use serde::Serialize;
use std::path::Path;

/// One row of `cases.parquet`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CaseRow {
    /// Case index within the run.
    pub case_id: u32,
    /// The case's seed (derived from the run seed and the case index).
    pub seed: u64,
    /// `ok` or `failed`.
    pub status: String,
    /// Full AO/OTA code with the bone segment (`32A3`), empty when failed.
    pub ao_code: String,
    /// Type without segment (`A3`).
    pub ao_type: String,
    /// Bone id.
    pub bone_id: String,
    /// Bone kind (`femur`, …).
    pub bone: String,
    /// `left` or `right`.
    pub side: String,
    /// Bone length, mm.
    pub bone_length_mm: f64,
    /// Fracture centre, mm of arc length from the proximal end.
    pub centre_v_mm: f64,
    /// Pattern rotation, degrees from anterior.
    pub rotation_deg: f64,
    /// Generalized radius at the centre, mm.
    pub radius_mm: f64,
    /// Roughness amplitude, mm.
    pub perturbation_mm: f64,
    /// Number of fragments.
    pub fragments: u32,
    /// Patterns tried.
    pub attempts: u32,
    /// Reason of the last rejection (empty when none).
    pub last_rejection: String,
    /// Intact volume, mm³.
    pub intact_volume_mm3: f64,
    /// Mean triangle quality of the crossed faces before cutting.
    pub quality_mean_before: f64,
    /// Mean triangle quality of the faces after cutting.
    pub quality_mean_after: f64,
    /// Worst triangle quality after cutting.
    pub quality_min_after: f64,
    /// Case folder relative to the dataset root.
    pub path: String,
    /// Hash of the config (hex).
    pub config_hash: String,
    /// Tool version.
    pub tool_version: String,
    /// Wall time of the case, ms (differs between runs).
    pub generate_ms: f64,
}

/// One row of `fragments.parquet`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FragmentRow {
    /// Case index.
    pub case_id: u32,
    /// Fragment index within the case (= `fragment` face property).
    pub fragment_id: u32,
    /// `proximal`, `distal`, `wedge_k`, `intermediate_k`.
    pub role: String,
    /// Outer cortical area, mm².
    pub area_outer_mm2: f64,
    /// Canal area, mm².
    pub area_canal_mm2: f64,
    /// Fracture-surface area, mm².
    pub area_fracture_mm2: f64,
    /// Volume, mm³.
    pub volume_mm3: f64,
    /// Triangle count.
    pub triangles: u32,
    /// Vertex count.
    pub vertices: u32,
    /// Bounding box minimum, mm.
    pub bbox_min: [f64; 3],
    /// Bounding box maximum, mm.
    pub bbox_max: [f64; 3],
    /// Mesh file relative to the dataset root.
    pub path: String,
}

fn write_df(df: &mut DataFrame, path: &Path) -> PolarsResult<()> {
    let tmp = crate::fsutil::temp_path(path);
    let res = (|| {
        let f = std::fs::File::create(&tmp)?;
        ParquetWriter::new(f)
            .with_compression(ParquetCompression::Zstd(None))
            .finish(df)?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Write `cases.parquet` atomically.
pub fn write_cases_parquet(rows: &[CaseRow], path: &Path) -> PolarsResult<()> {
    let s = |f: fn(&CaseRow) -> &str| rows.iter().map(f).collect::<Vec<&str>>();
    let f = |g: fn(&CaseRow) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let u = |g: fn(&CaseRow) -> u32| rows.iter().map(g).collect::<Vec<u32>>();
    let mut df = df!(
        "case_id" => u(|r| r.case_id),
        "seed" => rows.iter().map(|r| r.seed).collect::<Vec<u64>>(),
        "status" => s(|r| &r.status),
        "ao_code" => s(|r| &r.ao_code),
        "ao_type" => s(|r| &r.ao_type),
        "bone_id" => s(|r| &r.bone_id),
        "bone" => s(|r| &r.bone),
        "side" => s(|r| &r.side),
        "bone_length_mm" => f(|r| r.bone_length_mm),
        "centre_v_mm" => f(|r| r.centre_v_mm),
        "rotation_deg" => f(|r| r.rotation_deg),
        "radius_mm" => f(|r| r.radius_mm),
        "perturbation_mm" => f(|r| r.perturbation_mm),
        "fragments" => u(|r| r.fragments),
        "attempts" => u(|r| r.attempts),
        "last_rejection" => s(|r| &r.last_rejection),
        "intact_volume_mm3" => f(|r| r.intact_volume_mm3),
        "quality_mean_before" => f(|r| r.quality_mean_before),
        "quality_mean_after" => f(|r| r.quality_mean_after),
        "quality_min_after" => f(|r| r.quality_min_after),
        "path" => s(|r| &r.path),
        "config_hash" => s(|r| &r.config_hash),
        "tool_version" => s(|r| &r.tool_version),
        "generate_ms" => f(|r| r.generate_ms),
    )?;
    write_df(&mut df, path)
}

/// Write `fragments.parquet` atomically.
pub fn write_fragments_parquet(rows: &[FragmentRow], path: &Path) -> PolarsResult<()> {
    let f = |g: fn(&FragmentRow) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let u = |g: fn(&FragmentRow) -> u32| rows.iter().map(g).collect::<Vec<u32>>();
    let mut df = df!(
        "case_id" => u(|r| r.case_id),
        "fragment_id" => u(|r| r.fragment_id),
        "role" => rows.iter().map(|r| r.role.as_str()).collect::<Vec<&str>>(),
        "area_outer_mm2" => f(|r| r.area_outer_mm2),
        "area_canal_mm2" => f(|r| r.area_canal_mm2),
        "area_fracture_mm2" => f(|r| r.area_fracture_mm2),
        "volume_mm3" => f(|r| r.volume_mm3),
        "triangles" => u(|r| r.triangles),
        "vertices" => u(|r| r.vertices),
        "bbox_min_x" => f(|r| r.bbox_min[0]),
        "bbox_min_y" => f(|r| r.bbox_min[1]),
        "bbox_min_z" => f(|r| r.bbox_min[2]),
        "bbox_max_x" => f(|r| r.bbox_max[0]),
        "bbox_max_y" => f(|r| r.bbox_max[1]),
        "bbox_max_z" => f(|r| r.bbox_max[2]),
        "path" => rows.iter().map(|r| r.path.as_str()).collect::<Vec<&str>>(),
    )?;
    write_df(&mut df, path)
}

/// Read a Parquet file back as a DataFrame (for tests, `stats` and merging).
pub fn read_parquet_rows(path: &Path) -> PolarsResult<DataFrame> {
    let f = std::fs::File::open(path)?;
    ParquetReader::new(f).finish()
}
