//! The per-case record (`case.json`) and the Parquet manifests built from
//! those records: `cases.parquet` (one row per case), `fragments.parquet`
//! (one row per fragment) and `timings.parquet` (wall-clock times, the only
//! values that differ between two runs of the same config).
//!
//! Every case folder holds a [`CaseRecord`] with everything its manifest rows
//! need, so resuming, merging shards and rebuilding the manifests only re-read
//! those records.

use crate::bone::BoneMeta;
use crate::fracture::{Placement, Quality};
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Everything known about one case, written as its `case.json`. No
/// wall-clock times: the record is byte-identical between runs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CaseRecord {
    /// Case index within the run.
    pub case_id: u32,
    /// The case's seed (derived from the run seed and the case index).
    pub seed: u64,
    /// `ok`, `failed` (every attempt rejected) or `panicked` (a bug stopped
    /// the case: see `panic`).
    pub status: String,
    /// Patterns tried.
    pub attempts: u32,
    /// Reason of every rejected attempt, in order.
    pub rejections: Vec<String>,
    /// The stable code of every rejected attempt, in order (`cut.retriangulation`, …).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rejection_codes: Vec<String>,
    /// The panic that stopped a `panicked` case: message and source location.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub panic: Option<crate::panics::CaughtPanic>,
    /// AO/OTA type drawn for the case (`A3`).
    pub ao_type: String,
    /// Full AO/OTA code with the bone segment (`32A3`), empty when failed.
    pub ao_code: String,
    /// Zone of the fracture centre within the diaphysis: `proximal`, `middle`, `distal` third; empty when failed.
    pub zone: String,
    /// The bone spec the case was drawn on (`femur`).
    pub bone_spec: String,
    /// The bone's metadata.
    pub bone: BoneMeta,
    /// Bone length along the centerline, mm.
    pub bone_length_mm: f64,
    /// Where the pattern sits, when the case succeeded.
    pub placement: Option<Placement>,
    /// Fracture centre as a share of the diaphysis from its proximal end.
    pub centre_share: Option<f64>,
    /// Cut quality, when the case succeeded.
    pub quality: Option<Quality>,
    /// Roughness amplitude drawn, mm.
    pub perturbation_mm: Option<f64>,
    /// Seed of the fracture-surface roughness field (the fracture engine's
    /// `seed`, `bonefrac fracture --seed`), when the case succeeded: with the
    /// pattern, the bone, `centre_share`, `placement.phi0` and the config's
    /// `[fracture]` options it gives the case's fragments again, bit for bit.
    #[serde(default)]
    pub roughness_seed: Option<u64>,
    /// Pattern sampling parameters (name, value; units in the name).
    pub pattern_params: Vec<(String, f64)>,
    /// Intact bone volume, mm³.
    pub intact_volume_mm3: f64,
    /// `pattern.json` relative to the dataset root, when written.
    pub pattern_path: String,
    /// The fragments.
    pub fragments: Vec<FragmentRecord>,
    /// The case's object point cloud (`output.points_per_object`), relative to
    /// the dataset root; empty when not written.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub points_path: String,
    /// The correspondences between neighbouring fragments
    /// (`output.correspondences`), relative to the dataset root; empty when
    /// not written.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub correspondences_path: String,
    /// The case's PENGWIN reduction OBJ, relative (`output.displacement.pengwin`), or empty.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub pengwin_path: String,
    /// The distal main fragment's displacement (`output.displacement`), when enabled and ok.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement: Option<crate::displace::Motion>,
    /// How the displaced fragments meet (`output.displacement`), when enabled and ok.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactRecord>,
    /// The voxel volume (`output.volume`), when written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume: Option<VolumeRecord>,
    /// Hash of every input of the case (config sections that affect it, rule tables, tool version).
    pub input_hash: String,
    /// Tool version.
    pub tool_version: String,
}

/// Where a case sits in the assembly layout (`output.assembly`).
#[derive(Clone, Debug, PartialEq)]
pub struct AssemblyPlace {
    /// The sample folder under `assembly/`: `<subset>/<bone>/<bone_id>/fractured_<case_id>`.
    pub sample: String,
    /// The split of the case's object (bone instance) in the layout's lists.
    pub split: String,
    /// `x_layout = scale · x_mm + offset`: 1 and 0 in millimetres.
    pub scale: f64,
    /// See `scale`, in layout units.
    pub offset: [f64; 3],
    /// The piece file names, in fragment order (`piece_00.obj`, …).
    pub pieces: Vec<String>,
}

/// How a case's displaced fragments meet: no two share space, and the
/// closest two are this far apart.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct ContactRecord {
    /// The largest volume two displaced fragments share, mm³ (zero: every
    /// pair's surfaces are apart and neither holds the other).
    pub max_overlap_mm3: f64,
    /// The smallest distance between two displaced fragments, mm (within
    /// `displace::CONTACT_MM` where a fragment was moved into contact).
    pub min_gap_mm: f64,
}

/// The voxel volume of a case (`output.volume`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct VolumeRecord {
    /// Voxel side along x, mm (`spacing_mm` has all three).
    pub voxel_mm: f64,
    /// Voxel spacing along x, y, z, mm.
    #[serde(default)]
    pub spacing_mm: [f64; 3],
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Voxel index → RAS mm (the bone's canonical frame: +x the patient's
    /// right, +y anterior, +z proximal), row-major 4×4 (NIfTI sform).
    pub affine: [[f64; 4]; 4],
    /// RAS mm → the meshes' coordinates (the bone's frame, `bone.frame`),
    /// row-major 4×4: a voxel's position in a fragment file's frame is
    /// `mesh_from_ras · affine · (i, j, k, 1)`.
    #[serde(default)]
    pub mesh_from_ras: [[f64; 4]; 4],
    /// Whether the volume shows the displaced fragments (else assembled).
    #[serde(default)]
    pub displaced: bool,
    /// The tissue classes (0 air, 1 skin, 2 fat, 3 muscle, 4 marrow,
    /// 5 cancellous, 6 cortical), relative; empty when not written.
    #[serde(default)]
    pub tissue_path: String,
    /// The label volume (0 background, fragment k → k + 1), relative to the dataset root.
    pub labels_path: String,
    /// The synthetic CT volume (HU), relative; empty when not written.
    pub ct_path: String,
    /// The CT-like fragment meshes (unlabelled iso-surfaces, in the meshes'
    /// frame), relative; empty when not written.
    pub ct_meshes: Vec<String>,
    /// 8-bit PNG previews of the CT through the fracture (axial, coronal,
    /// sagittal; window −200…1600 HU, as read: the patient's right on the
    /// left, anterior and proximal up), relative; empty without a CT.
    #[serde(default)]
    pub previews: Vec<String>,
    /// The radiographs of the CT (`output.radiographs`), one per view.
    #[serde(default)]
    pub radiographs: Vec<RadiographRecord>,
}

/// One radiograph of a case's CT.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RadiographRecord {
    /// The view's name.
    pub view: String,
    /// The 16-bit PNG (value = ∫μ dl · `png_scale`), relative.
    pub path: String,
    /// Columns, rows.
    pub pixels: [usize; 2],
    /// Detector pixel pitch, mm.
    pub pixel_mm: f64,
    /// Source to detector, mm.
    pub sdd_mm: f64,
    /// Source to isocentre, mm.
    pub sod_mm: f64,
    /// The source's angle about the long axis from anterior, degrees.
    pub azimuth_deg: f64,
    /// Effective energy, keV.
    pub energy_kev: f64,
    /// Image value per unit of ∫μ dl.
    pub png_scale: f64,
    /// RAS mm (homogeneous) → (column, row, 1) up to scale, row-major 3×4;
    /// pixel centres at integers.
    pub projection: [[f64; 4]; 3],
    /// The source, RAS mm.
    pub source_mm: [f64; 3],
    /// The fracture surfaces' projected mask (8-bit PNG), relative.
    pub fracture_mask: String,
    /// One projected mask per fragment.
    pub masks: Vec<MaskRecord>,
}

/// One fragment's projected mask in a radiograph.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MaskRecord {
    /// The fragment's id.
    pub fragment_id: u32,
    /// Its role.
    pub role: String,
    /// The 8-bit PNG (255 inside), relative.
    pub path: String,
    /// COCO's uncompressed RLE counts (column-major, starting with 0s).
    pub rle_counts: Vec<u32>,
    /// Box `[x, y, width, height]`, pixels.
    pub bbox: [u32; 4],
    /// Pixels inside.
    pub area: u64,
}

/// One fragment of a [`CaseRecord`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FragmentRecord {
    /// Fragment index within the case (= the `fragment` face property).
    pub fragment_id: u32,
    /// `proximal`, `distal`, `wedge_k`, `intermediate_k`.
    pub role: String,
    /// Volume, mm³.
    pub volume_mm3: f64,
    /// Outer cortical area, mm².
    pub area_outer_mm2: f64,
    /// Canal area, mm².
    pub area_canal_mm2: f64,
    /// Fracture-surface area, mm².
    pub area_fracture_mm2: f64,
    /// Triangle count.
    pub triangles: u32,
    /// Vertex count.
    pub vertices: u32,
    /// Bounding box minimum, mm.
    pub bbox_min: [f64; 3],
    /// Bounding box maximum, mm.
    pub bbox_max: [f64; 3],
    /// Mesh files (one per output format), relative to the dataset root.
    pub files: Vec<String>,
    /// Point-cloud file relative to the dataset root, empty when none.
    pub points_path: String,
    /// Fragments sharing a fracture surface with this one, ascending.
    pub neighbours: Vec<u32>,
    /// Ground-truth pose, `displaced = pose · assembled`, row-major 4×4;
    /// present when `output.displacement` is enabled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<[f64; 16]>,
    /// The drawn motion (none for the fixed proximal main fragment).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<crate::displace::Motion>,
    /// Displaced meshes (one per output format), relative to the dataset root.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub displaced_files: Vec<String>,
}

/// Run-level values added to every row when the manifests are built.
#[derive(Clone, Debug, Default)]
pub struct RunColumns {
    /// Hash of the whole config (hex).
    pub config_hash: String,
    /// Hash of the rule tables (hex), empty when none.
    pub rules_hash: String,
    /// Whether intact bones are written (`bones/<bone_id>.ply`, the `bone_path` column).
    pub intact: bool,
}

/// A manifest could not be built or written.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// Building the table or writing the Parquet file.
    #[error(transparent)]
    Polars(#[from] PolarsError),
    /// A case's `pattern_params` could not be encoded as JSON.
    #[error("case {case_id}: encoding pattern_params as JSON")]
    PatternParams {
        /// The case.
        case_id: u32,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
}

/// Wall-clock times of one case (`timings.parquet`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CaseTimings {
    /// Case index.
    pub case_id: u32,
    /// Sampling, cutting and closing, ms.
    pub generate_ms: f64,
    /// Encoding and writing the files, ms.
    pub write_ms: f64,
}

/// A bone's 4×4 frame as JSON rows (`[[…],[…],[…],[…]]`, shortest round-trip numbers).
fn frame_json(frame: &[[f64; 4]; 4]) -> String {
    let rows: Vec<String> = frame
        .iter()
        .map(|r| {
            let v: Vec<String> = r
                .iter()
                .map(|x| ryu::Buffer::new().format(*x).to_string())
                .collect();
            format!("[{}]", v.join(","))
        })
        .collect();
    format!("[{}]", rows.join(","))
}

/// The radiographs of a case for the manifest: per view its name, image and
/// projection matrix, as JSON.
fn radiographs_json(r: &[RadiographRecord]) -> String {
    let v: Vec<serde_json::Value> = r
        .iter()
        .map(|x| {
            serde_json::json!({
                "view": x.view,
                "path": x.path,
                "projection": x.projection,
                "masks": x.masks.iter().map(|m| &m.path).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::to_string(&v).unwrap_or_default()
}

fn nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

fn param(meta: &BoneMeta, name: &str) -> f64 {
    meta.params
        .iter()
        .find(|(n, _)| n == name)
        .map(|p| p.1)
        .unwrap_or(f64::NAN)
}

fn write_df(df: &mut DataFrame, path: &Path, fsync: bool) -> PolarsResult<()> {
    let mut bytes = Vec::new();
    ParquetWriter::new(&mut bytes)
        .with_compression(ParquetCompression::Zstd(None))
        .finish(df)?;
    crate::fsutil::write_if_changed(path, &bytes, fsync)?;
    Ok(())
}

/// The `cases.parquet` table for `records` (in the given order) with their `splits`.
pub(crate) fn cases_frame(
    records: &[CaseRecord],
    splits: &[String],
    run: &RunColumns,
    assembly: &[Option<AssemblyPlace>],
) -> Result<DataFrame, ManifestError> {
    let place = |i: usize| assembly.get(i).and_then(|p| p.as_ref());
    let a_s = |g: &dyn Fn(&AssemblyPlace) -> String| {
        (0..records.len())
            .map(|i| place(i).map(g).unwrap_or_default())
            .collect::<Vec<String>>()
    };
    let a_f = |g: &dyn Fn(&AssemblyPlace) -> f64| {
        (0..records.len())
            .map(|i| place(i).map_or(f64::NAN, g))
            .collect::<Vec<f64>>()
    };
    let pattern_params = records
        .iter()
        .map(|r| {
            serde_json::to_string(&r.pattern_params).map_err(|source| {
                ManifestError::PatternParams {
                    case_id: r.case_id,
                    source,
                }
            })
        })
        .collect::<Result<Vec<String>, _>>()?;
    let s = |f: &dyn Fn(&CaseRecord) -> String| records.iter().map(f).collect::<Vec<String>>();
    let f = |g: &dyn Fn(&CaseRecord) -> f64| records.iter().map(g).collect::<Vec<f64>>();
    let u = |g: &dyn Fn(&CaseRecord) -> u32| records.iter().map(g).collect::<Vec<u32>>();
    let q = |g: &dyn Fn(&Quality) -> f64| {
        records
            .iter()
            .map(|r| nan(r.quality.as_ref().map(g)))
            .collect::<Vec<f64>>()
    };
    let n = records.len();
    // The distal main fragment's pose in anatomical terms, once per case.
    let anatomy: Vec<Option<crate::displace::Anatomy>> = records
        .iter()
        .map(|r| r.displacement.map(|m| m.anatomy()))
        .collect();
    let an = |g: &dyn Fn(&crate::displace::Anatomy) -> f64| {
        anatomy
            .iter()
            .map(|a| nan(a.as_ref().map(g)))
            .collect::<Vec<f64>>()
    };
    let mut df = df!(
        "case_id" => u(&|r| r.case_id),
        "seed" => records.iter().map(|r| r.seed).collect::<Vec<u64>>(),
        "status" => s(&|r| r.status.clone()),
        "split" => splits.to_vec(),
        "ao_code" => s(&|r| r.ao_code.clone()),
        "ao_type" => s(&|r| r.ao_type.clone()),
        "zone" => s(&|r| r.zone.clone()),
        "bone_id" => s(&|r| r.bone.id.clone()),
        "bone_spec" => s(&|r| r.bone_spec.clone()),
        "bone" => s(&|r| r.bone.kind.name().to_string()),
        "side" => s(&|r| format!("{:?}", r.bone.side).to_lowercase()),
        "sex" => s(&|r| r.bone.sex.map(|x| format!("{x:?}").to_lowercase()).unwrap_or_default()),
        "bone_source" => s(&|r| r.bone.source.clone()),
        "bone_frame" => s(&|r| frame_json(&r.bone.frame)),
        "bone_path" => s(&|r| if run.intact { format!("bones/{}.ply", r.bone.id) } else { String::new() }),
        "bone_length_mm" => f(&|r| r.bone_length_mm),
        "ap_diameter_mm" => f(&|r| param(&r.bone, "ap_diameter")),
        "ml_diameter_mm" => f(&|r| param(&r.bone, "ml_diameter")),
        "cortical_thickness_mm" => f(&|r| param(&r.bone, "thickness")),
        "centre_v_mm" => f(&|r| nan(r.placement.map(|p| p.v_center))),
        "centre_share" => f(&|r| nan(r.centre_share)),
        "rotation_deg" => f(&|r| nan(r.placement.map(|p| p.phi0.to_degrees()))),
        "rotation_rad" => f(&|r| nan(r.placement.map(|p| p.phi0))),
        "radius_mm" => f(&|r| nan(r.placement.map(|p| p.radius))),
        "perturbation_mm" => f(&|r| nan(r.perturbation_mm)),
        "roughness_seed" => records.iter().map(|r| r.roughness_seed).collect::<Vec<Option<u64>>>(),
        "pattern_params" => pattern_params,
        "fragments" => u(&|r| r.fragments.len() as u32),
        "attempts" => u(&|r| r.attempts),
        "rejections" => u(&|r| r.rejections.len() as u32),
        "last_rejection" => s(&|r| r.rejections.last().cloned().unwrap_or_default()),
        "last_rejection_code" => s(&|r| r.rejection_codes.last().cloned().unwrap_or_default()),
        "intact_volume_mm3" => f(&|r| r.intact_volume_mm3),
        "fragments_volume_mm3" => f(&|r| if r.fragments.is_empty() { f64::NAN } else { r.fragments.iter().map(|g| g.volume_mm3).sum() }),
        "crossed_faces" => u(&|r| r.quality.map(|q| q.crossed_faces as u32).unwrap_or(0)),
        "quality_mean_before" => q(&|q| q.mean_before),
        "quality_min_before" => q(&|q| q.min_before),
        "quality_mean_after" => q(&|q| q.mean_after),
        "quality_min_after" => q(&|q| q.min_after),
        "path" => s(&|r| format!("cases/case_{:06}", r.case_id)),
        "pattern_path" => s(&|r| r.pattern_path.clone()),
        "input_hash" => s(&|r| r.input_hash.clone()),
        "config_hash" => vec![run.config_hash.clone(); n],
        "rules_hash" => vec![run.rules_hash.clone(); n],
        "tool_version" => s(&|r| r.tool_version.clone()),
        "displaced" => records.iter().map(|r| r.displacement.is_some()).collect::<Vec<bool>>(),
        "shortening_mm" => f(&|r| nan(r.displacement.map(|m| m.shortening_mm))),
        "angulation_deg" => f(&|r| nan(r.displacement.map(|m| m.angulation_deg))),
        "axial_rotation_deg" => f(&|r| nan(r.displacement.map(|m| m.rotation_deg))),
        "translation_mm" => f(&|r| nan(r.displacement.map(|m| m.translation_mm))),
        "angulation_anterior_deg" => an(&|a| a.angulation_anterior_deg),
        "angulation_lateral_deg" => an(&|a| a.angulation_lateral_deg),
        "rotation_external_deg" => an(&|a| a.rotation_external_deg),
        "translation_anterior_mm" => an(&|a| a.translation_anterior_mm),
        "translation_lateral_mm" => an(&|a| a.translation_lateral_mm),
        "max_overlap_mm3" => f(&|r| nan(r.contact.map(|c| c.max_overlap_mm3))),
        "min_gap_mm" => f(&|r| nan(r.contact.map(|c| c.min_gap_mm))),
        "points_path" => s(&|r| r.points_path.clone()),
        "correspondences_path" => s(&|r| r.correspondences_path.clone()),
        "pengwin_path" => s(&|r| r.pengwin_path.clone()),
        "assembly_path" => a_s(&|p| format!("assembly/{}", p.sample)),
        "assembly_split" => a_s(&|p| p.split.clone()),
        "assembly_scale" => a_f(&|p| p.scale),
        "assembly_offset_x" => a_f(&|p| p.offset[0]),
        "assembly_offset_y" => a_f(&|p| p.offset[1]),
        "assembly_offset_z" => a_f(&|p| p.offset[2]),
        "voxel_mm" => f(&|r| nan(r.volume.as_ref().map(|v| v.voxel_mm))),
        "volume_path" => s(&|r| r.volume.as_ref().map(|v| v.labels_path.clone()).unwrap_or_default()),
        "ct_path" => s(&|r| r.volume.as_ref().map(|v| v.ct_path.clone()).unwrap_or_default()),
        "tissue_path" => s(&|r| r.volume.as_ref().map(|v| v.tissue_path.clone()).unwrap_or_default()),
        "radiographs" => s(&|r| r.volume.as_ref().map(|v| radiographs_json(&v.radiographs)).unwrap_or_default()),
        "volume_affine" => s(&|r| r.volume.as_ref().map(|v| serde_json::to_string(&v.affine).unwrap_or_default()).unwrap_or_default()),
    )?;
    let reasons: Vec<Series> = records
        .iter()
        .map(|r| Series::new("".into(), r.rejections.as_slice()))
        .collect();
    let list = if reasons.is_empty() {
        Series::new_empty(
            "rejection_reasons".into(),
            &DataType::List(Box::new(DataType::String)),
        )
    } else {
        Series::new("rejection_reasons".into(), reasons)
    };
    df.with_column(list.into())?;
    let codes: Vec<Series> = records
        .iter()
        .map(|r| Series::new("".into(), r.rejection_codes.as_slice()))
        .collect();
    let list = if codes.is_empty() {
        Series::new_empty(
            "rejection_codes".into(),
            &DataType::List(Box::new(DataType::String)),
        )
    } else {
        Series::new("rejection_codes".into(), codes)
    };
    df.with_column(list.into())?;
    Ok(df)
}

/// The `fragments.parquet` table for `records` with their `splits`.
pub(crate) fn fragments_frame(
    records: &[CaseRecord],
    splits: &[String],
    assembly: &[Option<AssemblyPlace>],
) -> PolarsResult<DataFrame> {
    let rows: Vec<(&CaseRecord, &FragmentRecord, &str)> = records
        .iter()
        .zip(splits)
        .flat_map(|(r, s)| r.fragments.iter().map(move |g| (r, g, s.as_str())))
        .collect();
    let pieces: Vec<String> = records
        .iter()
        .enumerate()
        .flat_map(|(i, r)| {
            let p = assembly.get(i).and_then(|p| p.as_ref());
            (0..r.fragments.len()).map(move |k| {
                p.and_then(|p| {
                    p.pieces
                        .get(k)
                        .map(|n| format!("assembly/{}/{n}", p.sample))
                })
                .unwrap_or_default()
            })
        })
        .collect();
    let f = |g: &dyn Fn(&FragmentRecord) -> f64| rows.iter().map(|r| g(r.1)).collect::<Vec<f64>>();
    let u = |g: &dyn Fn(&FragmentRecord) -> u32| rows.iter().map(|r| g(r.1)).collect::<Vec<u32>>();
    let s = |g: &dyn Fn(&FragmentRecord) -> String| {
        rows.iter().map(|r| g(r.1)).collect::<Vec<String>>()
    };
    let neighbours: Vec<Series> = rows
        .iter()
        .map(|r| Series::new("".into(), r.1.neighbours.as_slice()))
        .collect();
    let mut df = df!(
        "case_id" => rows.iter().map(|r| r.0.case_id).collect::<Vec<u32>>(),
        "fragment_id" => u(&|g| g.fragment_id),
        "role" => s(&|g| g.role.clone()),
        "split" => rows.iter().map(|r| r.2.to_string()).collect::<Vec<String>>(),
        "ao_type" => rows.iter().map(|r| r.0.ao_type.clone()).collect::<Vec<String>>(),
        "bone_id" => rows.iter().map(|r| r.0.bone.id.clone()).collect::<Vec<String>>(),
        "area_outer_mm2" => f(&|g| g.area_outer_mm2),
        "area_canal_mm2" => f(&|g| g.area_canal_mm2),
        "area_fracture_mm2" => f(&|g| g.area_fracture_mm2),
        "volume_mm3" => f(&|g| g.volume_mm3),
        "triangles" => u(&|g| g.triangles),
        "vertices" => u(&|g| g.vertices),
        "bbox_min_x" => f(&|g| g.bbox_min[0]),
        "bbox_min_y" => f(&|g| g.bbox_min[1]),
        "bbox_min_z" => f(&|g| g.bbox_min[2]),
        "bbox_max_x" => f(&|g| g.bbox_max[0]),
        "bbox_max_y" => f(&|g| g.bbox_max[1]),
        "bbox_max_z" => f(&|g| g.bbox_max[2]),
        "path" => s(&|g| g.files.first().cloned().unwrap_or_default()),
        "points_path" => s(&|g| g.points_path.clone()),
        "displaced_path" => s(&|g| g.displaced_files.first().cloned().unwrap_or_default()),
        "assembly_path" => pieces,
    )?;
    let list = if neighbours.is_empty() {
        Series::new_empty(
            "neighbours".into(),
            &DataType::List(Box::new(DataType::UInt32)),
        )
    } else {
        Series::new("neighbours".into(), neighbours)
    };
    df.with_column(list.into())?;
    // Row-major 4×4 pose per fragment: the identity when not displaced.
    let poses: Vec<Series> = rows
        .iter()
        .map(|r| {
            Series::new(
                "".into(),
                r.1.pose
                    .unwrap_or(crate::displace::IDENTITY_POSE)
                    .as_slice(),
            )
        })
        .collect();
    let pose = if poses.is_empty() {
        Series::new_empty("pose".into(), &DataType::List(Box::new(DataType::Float64)))
    } else {
        Series::new("pose".into(), poses)
    };
    df.with_column(pose.into())?;
    Ok(df)
}

/// Write `cases.parquet` atomically (left alone when its bytes are current;
/// flushed to the disk before the rename with `fsync`).
pub fn write_cases_parquet(
    records: &[CaseRecord],
    splits: &[String],
    run: &RunColumns,
    assembly: &[Option<AssemblyPlace>],
    path: &Path,
    fsync: bool,
) -> Result<(), ManifestError> {
    Ok(write_df(
        &mut cases_frame(records, splits, run, assembly)?,
        path,
        fsync,
    )?)
}

/// Write `fragments.parquet` atomically (as [`write_cases_parquet`]).
pub fn write_fragments_parquet(
    records: &[CaseRecord],
    splits: &[String],
    assembly: &[Option<AssemblyPlace>],
    path: &Path,
    fsync: bool,
) -> PolarsResult<()> {
    write_df(
        &mut fragments_frame(records, splits, assembly)?,
        path,
        fsync,
    )
}

/// Write `timings.parquet` atomically: case id and the `_ms` columns.
pub fn write_timings_parquet(rows: &[CaseTimings], path: &Path, fsync: bool) -> PolarsResult<()> {
    let mut df = df!(
        "case_id" => rows.iter().map(|r| r.case_id).collect::<Vec<u32>>(),
        "generate_ms" => rows.iter().map(|r| r.generate_ms).collect::<Vec<f64>>(),
        "write_ms" => rows.iter().map(|r| r.write_ms).collect::<Vec<f64>>(),
    )?;
    write_df(&mut df, path, fsync)
}

/// Read a Parquet file back as a DataFrame (for tests, `stats` and merging).
pub fn read_parquet_rows(path: &Path) -> PolarsResult<DataFrame> {
    let f = std::fs::File::open(path)?;
    ParquetReader::new(f).finish()
}
