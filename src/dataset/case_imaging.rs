//! The images of one case (`output.volume`, `output.radiographs`): the
//! label, CT and tissue volumes in the bone's canonical (RAS) frame, the
//! CT's slice previews, the CT-like meshes and the radiographs with their
//! masks.

use crate::config::Config;
use crate::mesh::Mesh;
use crate::seeds::case_seed;

use super::{RunError, plan::CaseInputs, werr};

/// The voxel volumes of a case (`output.volume`) on one grid in the bone's
/// canonical (RAS) frame, of the fragments as displaced when the case is
/// (else assembled): `labels.nii.gz`, and when asked `ct.nii.gz` (the
/// synthetic CT, `imaging::ct`), `tissue.nii.gz`, the CT-like meshes (in
/// the meshes' frame) and the radiographs (`output.radiographs`).
pub(super) fn volume_files(
    cfg: &Config,
    (inputs, bone): (&CaseInputs, &crate::bone::Bone),
    fr: &crate::fracture::Fractured,
    poses: &[crate::displace::FragmentPose],
    rel: &str,
    files: &mut Vec<(String, Vec<u8>)>,
    path_of: &dyn Fn(&str) -> std::path::PathBuf,
) -> Result<crate::export::VolumeRecord, RunError> {
    use crate::volume::{ct_like_meshes, ct_nifti_bytes, labels_nifti_bytes};
    let o = &cfg.output.volume;
    let level = o.gzip_level();
    let ext = o.extension();
    let labels_file = format!("labels{ext}");
    // Mesh coordinates → RAS: the inverse of the bone's frame.
    let mesh_from_ras = bone.meta.frame;
    let m = glam::DMat4::from_cols_array_2d(&mesh_from_ras).transpose();
    let ras_from_mesh = m.inverse();
    let to_ras: [f64; 16] = ras_from_mesh.transpose().to_cols_array();
    let displaced = poses.len() == fr.fragments.len();
    let ras = glam::DAffine3::from_mat4(ras_from_mesh);
    let assembled: Vec<Mesh> = fr
        .fragments
        .iter()
        .map(|f| crate::displace::apply_pose(&f.mesh, &to_ras))
        .collect();
    // Each pose carried into RAS: R · T · R⁻¹.
    let ras_poses: Vec<glam::DAffine3> = if displaced {
        poses
            .iter()
            .map(|p| {
                let t = glam::DMat4::from_cols_array(&p.pose).transpose();
                ras * glam::DAffine3::from_mat4(t) * ras.inverse()
            })
            .collect()
    } else {
        Vec::new()
    };
    let refs: Vec<&Mesh> = assembled.iter().collect();
    let seed = case_seed(inputs.seed, crate::seeds::VOLUME_STREAM);
    let ct = crate::imaging::render_ct(&refs, &ras_poses, bone.meta.kind, o, seed)
        .map_err(|e| werr(&path_of(&labels_file), e))?;
    let posed: Vec<Mesh> = if displaced {
        assembled
            .iter()
            .zip(&ras_poses)
            .map(|(m, t)| Mesh {
                positions: m.positions.iter().map(|p| t.transform_point3(*p)).collect(),
                ..m.clone()
            })
            .collect()
    } else {
        assembled.clone()
    };
    let meshes: Vec<&Mesh> = posed.iter().collect();
    let desc = format!("bonefrac case {} labels", inputs.case_id);
    let bytes = labels_nifti_bytes(&ct.grid, &ct.labels, &desc, level)
        .map_err(|e| werr(&path_of(&labels_file), e))?;
    files.push((labels_file.clone(), bytes));
    let mut ct_path = String::new();
    let mut previews = Vec::new();
    if o.ct {
        let file = format!("ct{ext}");
        let desc = format!("bonefrac case {} synthetic CT (HU)", inputs.case_id);
        let bytes =
            ct_nifti_bytes(&ct.grid, &ct.hu, &desc, level).map_err(|e| werr(&path_of(&file), e))?;
        ct_path = format!("{rel}/{file}");
        files.push((file, bytes));
        for ((axis, index), name) in crate::imaging::fracture_slices(&ct)
            .into_iter()
            .zip(["axial", "coronal", "sagittal"])
        {
            let file = format!("ct_{name}.png");
            previews.push(format!("{rel}/{file}"));
            files.push((
                file,
                crate::imaging::slice_png(&ct, axis, index, PREVIEW_WINDOW_HU),
            ));
        }
    }
    let mut tissue_path = String::new();
    if o.tissue {
        let file = format!("tissue{ext}");
        let desc = format!("bonefrac case {} tissue classes", inputs.case_id);
        let bytes = labels_nifti_bytes(&ct.grid, &ct.tissue, &desc, level)
            .map_err(|e| werr(&path_of(&file), e))?;
        tissue_path = format!("{rel}/{file}");
        files.push((file, bytes));
    }
    // The radiographs first (they read the CT), their files after the
    // CT-like meshes'; then the labels move into the meshes' volume.
    let mut xray_files = Vec::new();
    let radiographs = if cfg.output.radiographs.enabled {
        radiograph_files(cfg, inputs, fr, (&ct, &meshes), rel, &mut xray_files)
    } else {
        Vec::new()
    };
    let grid = ct.grid;
    let mut ct_meshes = Vec::new();
    if o.ct_meshes {
        let vol = crate::volume::LabelVolume {
            grid,
            labels: ct.labels,
            inside_outer: None,
        };
        let frame: [f64; 16] = m.transpose().to_cols_array();
        for (frag, mesh) in fr.fragments.iter().zip(ct_like_meshes(&vol, o.smoothing)) {
            let mesh = crate::displace::apply_pose(&mesh, &frame);
            let file = format!("ctlike_{:02}_{}.ply", frag.region, frag.role.name());
            let bytes = crate::mesh::io::ply_bytes(
                &mesh,
                &[format!(
                    "bonefrac case {} CT-like fragment {} (iso-surface at {:?} mm, unlabelled)",
                    inputs.case_id, frag.region, grid.spacing
                )],
            );
            ct_meshes.push(format!("{rel}/{file}"));
            files.push((file, bytes));
        }
    }
    files.extend(xray_files);
    Ok(crate::export::VolumeRecord {
        voxel_mm: grid.spacing[0],
        spacing_mm: grid.spacing,
        dims: grid.dims,
        affine: grid.affine(),
        mesh_from_ras,
        displaced,
        labels_path: format!("{rel}/{labels_file}"),
        ct_path,
        tissue_path,
        ct_meshes,
        previews,
        radiographs,
    })
}

/// The window of the CT slice previews (`ct_<plane>.png`), HU: bone and
/// soft tissue both readable.
const PREVIEW_WINDOW_HU: [f64; 2] = [-200.0, 1600.0];

/// The radiographs of a case's CT (`output.radiographs`): per view the
/// 16-bit image, one mask per fragment, the fracture-surface mask, and the
/// record with its projection matrix and the masks' COCO encodings.
fn radiograph_files(
    cfg: &Config,
    inputs: &CaseInputs,
    fr: &crate::fracture::Fractured,
    (ct, meshes): (&crate::imaging::Ct, &[&Mesh]),
    rel: &str,
    files: &mut Vec<(String, Vec<u8>)>,
) -> Vec<crate::export::RadiographRecord> {
    use crate::imaging::radiograph::{coco_rle, mask_png, png16, render_view};
    let r = &cfg.output.radiographs;
    let mut out = Vec::new();
    for (vi, view) in r.views.iter().enumerate() {
        let seed = crate::seeds::case_seed(
            case_seed(inputs.seed, crate::seeds::VOLUME_STREAM),
            100 + vi as u64,
        );
        let img = render_view(&ct.grid, &ct.hu, meshes, view, r, seed);
        let g = img.geometry;
        let file = format!("xray_{}.png", view.name);
        files.push((file.clone(), png16(&img, r.png_scale)));
        let mut masks = Vec::new();
        for (frag, mask) in fr.fragments.iter().zip(&img.masks) {
            let name = format!(
                "xray_{}_mask_{:02}_{}.png",
                view.name,
                frag.region,
                frag.role.name()
            );
            files.push((name.clone(), mask_png(mask, g.pixels)));
            let (counts, bbox, area) = coco_rle(mask, g.pixels);
            masks.push(crate::export::MaskRecord {
                fragment_id: frag.region,
                role: frag.role.name().to_string(),
                path: format!("{rel}/{name}"),
                rle_counts: counts,
                bbox,
                area,
            });
        }
        let fracture = format!("xray_{}_fracture.png", view.name);
        files.push((fracture.clone(), mask_png(&img.fracture, g.pixels)));
        out.push(crate::export::RadiographRecord {
            view: view.name.clone(),
            path: format!("{rel}/{file}"),
            pixels: g.pixels,
            pixel_mm: g.pitch,
            sdd_mm: view.sdd_mm,
            sod_mm: view.sod_mm,
            azimuth_deg: view.azimuth_deg,
            energy_kev: r.energy_kev,
            png_scale: r.png_scale,
            projection: g.projection(),
            source_mm: g.source.to_array(),
            fracture_mask: format!("{rel}/{fracture}"),
            masks,
        });
    }
    out
}
