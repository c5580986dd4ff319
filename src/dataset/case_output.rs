//! The files of one case: fragments in every format, pattern, points, displaced fragments, `case.json` (the volumes and radiographs in `case_imaging`).

use crate::config::{Config, OutputFormat};
use crate::displace::apply_pose;
use crate::export::{
    CaseRecord, FragmentRecord, PointCloud, fragment_bytes, fragment_file_name, pair_points,
    pair_points_ply, point_cloud_ply, points_by_area, sample_points,
};
use crate::mesh::Label;
use crate::mesh::Mesh;
use crate::pattern::pattern_svg;
use rand::SeedableRng;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use super::{RunError, case::*, plan::*, werr};
use crate::seeds::case_seed;
use crate::seeds::{CORRESPONDENCE_STREAM, OBJECT_POINTS_STREAM, POINTS_STREAM};

/// The files of a case (name within the case folder, bytes), `case.json`
/// among them, and its record. An encoding failure is an error naming the
/// file (under the dataset folder `root`), never an empty file.
pub(crate) fn case_files(
    root: &Path,
    cfg: &Config,
    plan: &Plan,
    inputs: &CaseInputs,
    o: &CaseOutcome,
) -> Result<(CaseRecord, Vec<(String, Vec<u8>)>), RunError> {
    let version = env!("CARGO_PKG_VERSION");
    let pb = &plan.bones[inputs.bone];
    let bone = pb.bone();
    let rel = format!("cases/case_{:06}", inputs.case_id);
    let path_of = |file: &str| root.join(&rel).join(file);
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut rec = CaseRecord {
        case_id: inputs.case_id,
        seed: inputs.seed,
        status: if o.result.is_some() {
            "ok".into()
        } else if o.panic.is_some() {
            "panicked".into()
        } else {
            "failed".into()
        },
        attempts: o.attempts,
        rejections: o.rejections.clone(),
        rejection_codes: o.rejection_codes.iter().map(|c| c.to_string()).collect(),
        panic: o.panic.clone(),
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
        roughness_seed: None,
        pattern_params: Vec::new(),
        intact_volume_mm3: pb.prepared.intact_volume(),
        pattern_path: String::new(),
        fragments: Vec::new(),
        points_path: String::new(),
        correspondences_path: String::new(),
        pengwin_path: String::new(),
        displacement: None,
        contact: None,
        volume: None,
        input_hash: inputs.input_hash.clone(),
        tool_version: version.into(),
    };
    if let Some(CaseResult {
        pattern,
        placement,
        share,
        roughness_seed,
        fractured: fr,
        separated,
    }) = &o.result
    {
        rec.ao_code = format!("{}{}", bone.meta.kind.ao_segment(), pattern.ao_type.code());
        rec.zone = crate::pattern::Zone::of_position(*share)
            .map_or("", |z| z.name())
            .into();
        rec.placement = Some(*placement);
        rec.centre_share = Some(*share);
        rec.quality = Some(fr.quality);
        rec.perturbation_mm = Some(fr.perturbation_amplitude_mm);
        rec.roughness_seed = Some(*roughness_seed);
        rec.pattern_params = pattern.params.clone();
        rec.pattern_path = format!("{rel}/pattern.json");
        let json =
            serde_json::to_vec_pretty(pattern).map_err(|e| werr(&path_of("pattern.json"), e))?;
        files.push(("pattern.json".into(), json));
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
        let poses: &[crate::displace::FragmentPose] =
            separated.as_ref().map_or(&[], |s| &s.poses[..]);
        if let Some(s) = separated {
            rec.contact = Some(crate::export::ContactRecord {
                max_overlap_mm3: s.max_overlap_mm3,
                min_gap_mm: s.min_gap_mm,
            });
        }
        // The encoding `bonefrac fracture --case-id N` shares (crate::export::fragment_bytes).
        let encode = |mesh: &Mesh, fmt: OutputFormat, what: &str, file: &str| {
            fragment_bytes(
                mesh,
                fmt,
                Some(inputs.case_id),
                what,
                cfg.fracture.coordinates,
            )
            .map_err(|e| werr(&path_of(file), e))
        };
        let mut displaced_meshes: Vec<Mesh> = Vec::new();
        for (k, frag) in fr.fragments.iter().enumerate() {
            let stem = format!("{:02}_{}", frag.region, frag.role.name());
            let what = format!("fragment {} {}", frag.region, frag.role.name());
            let mut names = Vec::new();
            for &fmt in &cfg.output.formats {
                let file = fragment_file_name(frag.region, &frag.role.name(), fmt);
                let bytes = encode(&frag.mesh, fmt, &what, &file)?;
                names.push(format!("{rel}/{file}"));
                files.push((file, bytes));
            }
            let pose = poses.get(k);
            let mut displaced_files = Vec::new();
            if let Some(p) = pose {
                // At the output's precision, and checked as written (a rigid
                // motion keeps vertices a merge tolerance apart distinct).
                let mut moved = apply_pose(&frag.mesh, &p.pose);
                let precision = cfg.fracture.coordinates;
                moved
                    .positions
                    .iter_mut()
                    .for_each(|q| *q = precision.round(*q));
                crate::mesh::check_solid(&moved).map_err(|e| {
                    werr(
                        &path_of(&format!("fragment_{stem}.displaced")),
                        format!("the displaced fragment is not a valid solid as written: {e}"),
                    )
                })?;
                let formats = if disp.formats.is_empty() {
                    &cfg.output.formats[..cfg.output.formats.len().min(1)]
                } else {
                    &disp.formats[..]
                };
                for &fmt in formats {
                    let file = format!("fragment_{stem}.displaced.{}", fmt.extension());
                    let bytes = encode(&moved, fmt, &format!("{what} displaced"), &file)?;
                    displaced_files.push(format!("{rel}/{file}"));
                    files.push((file, bytes));
                }
                if frag.role == crate::pattern::Role::DistalMain {
                    rec.displacement = p.motion;
                }
                if disp.pengwin {
                    displaced_meshes.push(moved);
                }
            }
            let mut points_path = String::new();
            if cfg.output.points_per_fragment > 0 {
                let (file, bytes) = points_file(cfg, inputs, frag, &stem);
                points_path = format!("{rel}/{file}");
                files.push((file, bytes));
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
        if disp.enabled && disp.pengwin && !displaced_meshes.is_empty() {
            use crate::export::reduction::{OBJ_FILE, PLAN_FILE, obj_bytes, plan_bytes};
            let meshes: Vec<&Mesh> = displaced_meshes.iter().collect();
            let poses: Vec<[f64; 16]> = poses.iter().map(|p| p.pose).collect();
            rec.pengwin_path = format!("{rel}/{OBJ_FILE}");
            files.push((OBJ_FILE.into(), obj_bytes(inputs.case_id, &meshes)));
            files.push((PLAN_FILE.into(), plan_bytes(&poses)));
        }
        if cfg.output.correspondences > 0 {
            let mut rng =
                rand_pcg::Pcg64::seed_from_u64(case_seed(inputs.seed, CORRESPONDENCE_STREAM));
            let frags: Vec<(u16, &Mesh)> = fr
                .fragments
                .iter()
                .map(|f| (f.region as u16, &f.mesh))
                .collect();
            let pairs: Vec<(u16, u16)> = neighbours
                .iter()
                .flat_map(|(&a, bs)| {
                    bs.iter()
                        .filter(move |&&b| a < b)
                        .map(move |&b| (a as u16, b as u16))
                })
                .collect();
            let points = pair_points(
                &frags,
                &pairs,
                cfg.output.correspondences as usize,
                &mut rng,
            );
            let comments = [format!(
                "bonefrac {version} case {}: points on the fracture surface each pair of neighbouring fragments shares (on both, in the assembled pose)",
                inputs.case_id
            )];
            rec.correspondences_path = format!("{rel}/{CORRESPONDENCES_FILE}");
            files.push((
                CORRESPONDENCES_FILE.into(),
                pair_points_ply(&points, &comments),
            ));
        }
        if cfg.output.points_per_object > 0 {
            let bytes = object_points(cfg, inputs, &fr.fragments);
            rec.points_path = format!("{rel}/{OBJECT_POINTS_FILE}");
            files.push((OBJECT_POINTS_FILE.into(), bytes));
        }
        if cfg.output.volume.enabled {
            rec.volume = Some(super::case_imaging::volume_files(
                cfg,
                (inputs, bone),
                fr,
                poses,
                &rel,
                &mut files,
                &path_of,
            )?);
        }
    }
    let json = serde_json::to_vec_pretty(&rec).map_err(|e| werr(&path_of("case.json"), e))?;
    files.push(("case.json".into(), json));
    Ok((rec, files))
}

pub(crate) fn case_name(case_id: u32) -> String {
    format!("case_{case_id:06}")
}

/// The correspondences' file name in a case folder (`output.correspondences`).
pub(crate) const CORRESPONDENCES_FILE: &str = "correspondences.ply";

/// The object point cloud's file name in a case folder.
pub(crate) const OBJECT_POINTS_FILE: &str = "points_object.ply";

/// Parts with fewer points Jigsaw raises to this many (`min_part_point`).
const MIN_POINTS_PER_PART: usize = 30;

/// The case's object point cloud (`output.points_per_object`): the points
/// split between the fragments by area as Jigsaw does ([`points_by_area`],
/// at least 30 each), each fragment's share area-weighted on it, drawn in
/// fragment order from the case's own stream; `fragment` per point.
fn object_points(
    cfg: &Config,
    inputs: &CaseInputs,
    fragments: &[crate::fracture::Fragment],
) -> Vec<u8> {
    let version = env!("CARGO_PKG_VERSION");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(case_seed(inputs.seed, OBJECT_POINTS_STREAM));
    let areas: Vec<f64> = fragments.iter().map(|f| f.areas.iter().sum()).collect();
    let counts = points_by_area(
        &areas,
        cfg.output.points_per_object as usize,
        MIN_POINTS_PER_PART,
    );
    let mut cloud = PointCloud::default();
    for (frag, &n) in fragments.iter().zip(&counts) {
        let part = sample_points(&frag.mesh, n, &mut rng);
        cloud.fragments.extend(std::iter::repeat_n(
            frag.region as u16,
            part.positions.len(),
        ));
        cloud.positions.extend(part.positions);
        cloud.normals.extend(part.normals);
        cloud.labels.extend(part.labels);
    }
    point_cloud_ply(
        &cloud,
        &[
            format!(
                "bonefrac {version} case {} object points: {} over {} fragments by area, at least {MIN_POINTS_PER_PART} each",
                inputs.case_id,
                cloud.positions.len(),
                fragments.len()
            ),
            "normal: outward face normal; label: 1 outer cortex, 2 canal, 3 fracture surface; fragment: fragment id"
                .into(),
        ],
    )
}

/// The point cloud of one fragment (`output.points_per_fragment`): its file
/// name and bytes, drawn from the fragment's own stream of the case seed.
fn points_file(
    cfg: &Config,
    inputs: &CaseInputs,
    frag: &crate::fracture::Fragment,
    stem: &str,
) -> (String, Vec<u8>) {
    let version = env!("CARGO_PKG_VERSION");
    let mut rng =
        rand_pcg::Pcg64::seed_from_u64(case_seed(inputs.seed, POINTS_STREAM - frag.region as u64));
    let cloud = sample_points(
        &frag.mesh,
        cfg.output.points_per_fragment as usize,
        &mut rng,
    );
    let bytes = point_cloud_ply(
        &cloud,
        &[
            format!(
                "bonefrac {version} case {} fragment {} {} points",
                inputs.case_id,
                frag.region,
                frag.role.name()
            ),
            "normal: outward face normal; label: 1 outer cortex, 2 canal, 3 fracture surface"
                .into(),
        ],
    );
    (format!("points_{stem}.ply"), bytes)
}
