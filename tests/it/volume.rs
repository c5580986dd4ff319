//! Voxel volumes: labels that add up to the fragments' volumes, NIfTI read
//! back with its affine (by the nifti crate's reader; CI also reads it with
//! nibabel), the synthetic CT's intensities, and CT-like meshes that are
//! closed, unlabelled and enclose about the fragment's volume.

use bonefrac::bone::{self, Library};
use bonefrac::extract::open_edges;
use bonefrac::fracture::{FractureOptions, PreparedBone};
use bonefrac::imaging::{Tissue, render_ct};
use bonefrac::mesh::{Label, signed_volume};
use bonefrac::pattern::{AoType, Rules};
use bonefrac::roundtrip::{Case, make_case};
use bonefrac::volume::{
    Grid, VolumeOptions, coverage, ct_like_meshes, grid_around, voxelize, write_labels_nifti,
};
use nifti::{IntoNdArray, NiftiObject, ReaderOptions};
use std::sync::OnceLock;

fn case() -> &'static (PreparedBone, Case) {
    static C: OnceLock<(PreparedBone, Case)> = OnceLock::new();
    C.get_or_init(|| {
        let b = bone::resolve("femur:mean:tris=30000", &Library::embedded()).unwrap();
        let pb = PreparedBone::new(b).unwrap();
        let rules = Rules::embedded().unwrap();
        let c = make_case(&pb, &rules, AoType::B2, 4, &FractureOptions::default()).unwrap();
        (pb, c)
    })
}

#[test]
fn labels_add_up_to_the_fragments_and_read_back_with_their_affine() {
    let (_, c) = case();
    let meshes: Vec<_> = c.fractured.fragments.iter().map(|f| &f.mesh).collect();
    let g = grid_around(&meshes, 0.8, 2.0).unwrap();
    let vol = voxelize(&meshes, g).unwrap();
    let v3 = g.voxel_volume();
    for (k, f) in c.fractured.fragments.iter().enumerate() {
        let n = vol.labels.iter().filter(|l| **l as usize == k + 1).count();
        let rel = (n as f64 * v3 - f.volume).abs() / f.volume;
        assert!(
            rel < 0.03,
            "fragment {k}: {} voxels = {:.0} mm³ vs {:.0}",
            n,
            n as f64 * v3,
            f.volume
        );
    }
    // The canal: inside the outer surface, in no fragment.
    let inside = vol.inside_outer.as_ref().unwrap();
    let marrow = (0..vol.labels.len())
        .filter(|&i| inside[i] && vol.labels[i] == 0)
        .count();
    assert!(marrow > 0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("labels.nii.gz");
    write_labels_nifti(&path, &g, &vol.labels, "test", Some(1)).unwrap();
    let obj = ReaderOptions::new().read_file(&path).unwrap();
    let h = obj.header().clone();
    assert_eq!(h.dim[0], 3);
    assert_eq!(
        [h.dim[1] as usize, h.dim[2] as usize, h.dim[3] as usize],
        g.dims
    );
    assert_eq!(h.sform_code, 1);
    let a = g.affine();
    for (row, s) in [h.srow_x, h.srow_y, h.srow_z].iter().enumerate() {
        for col in 0..4 {
            assert!(
                (s[col] as f64 - a[row][col]).abs() < 1e-3,
                "affine {row},{col}"
            );
        }
    }
    assert!((h.pixdim[1] as f64 - 0.8).abs() < 1e-6);
    let arr = obj.into_volume().into_ndarray::<u8>().unwrap();
    assert_eq!(arr.shape(), &g.dims);
    let [nx, ny, _] = g.dims;
    for idx in (0..vol.labels.len()).step_by(997) {
        let (i, j, k) = (idx % nx, (idx / nx) % ny, idx / (nx * ny));
        assert_eq!(arr[[i, j, k]], vol.labels[idx], "voxel {i},{j},{k}");
    }
    // Uncompressed (`.nii`) and at gzip level 6: the same voxels.
    for (name, level) in [("labels.nii", None), ("labels6.nii.gz", Some(6))] {
        let p = dir.path().join(name);
        write_labels_nifti(&p, &g, &vol.labels, "test", level).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(
            bytes[..2] == [0x1f, 0x8b],
            level.is_some(),
            "{name}: gzip magic"
        );
        let back = ReaderOptions::new().read_file(&p).unwrap();
        let arr = back.into_volume().into_ndarray::<u8>().unwrap();
        assert_eq!(arr.shape(), &g.dims);
        std::fs::remove_file(&p).unwrap();
    }
    // A file that already exists is replaced whole; no temporary file is left.
    write_labels_nifti(&path, &g, &vol.labels, "test", Some(1)).unwrap();
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

/// CT options at 1.5 mm without blur or noise: each tissue at its value.
fn quiet() -> VolumeOptions {
    VolumeOptions {
        voxel_mm: 1.5,
        blur_mm: 0.0,
        noise_hu: 0.0,
        ..Default::default()
    }
}

/// The share of each voxel inside a solid adds up to its volume: exactly for
/// a box whose y and z faces lie on voxel boundaries (x is exact), within
/// the sampling for one that does not.
#[test]
fn coverage_adds_up_to_the_volume() {
    let grid = Grid {
        dims: [40, 30, 30],
        origin: [0.0, 0.0, 0.0],
        spacing: [0.5, 0.5, 1.0],
    };
    let on = bonefrac::fixtures::cuboid(
        glam::DVec3::new(2.13, 2.75, 4.5),
        glam::DVec3::new(15.37, 10.25, 20.5),
        3,
    );
    let cov = coverage(&[&on], &grid, 2);
    let total: f64 = cov.solid.iter().map(|x| *x as f64).sum::<f64>() * grid.voxel_volume();
    let exact = (15.37 - 2.13) * (10.25 - 2.75) * (20.5 - 4.5);
    assert!((total - exact).abs() < 1e-3 * exact, "{total} vs {exact}");
    assert!(cov.solid.iter().all(|x| (0.0..=1.0 + 1e-6).contains(x)));
    let off = bonefrac::fixtures::cuboid(
        glam::DVec3::new(2.13, 2.61, 4.37),
        glam::DVec3::new(15.37, 10.33, 20.81),
        3,
    );
    let cov = coverage(&[&off], &grid, 4);
    let total: f64 = cov.solid.iter().map(|x| *x as f64).sum::<f64>() * grid.voxel_volume();
    let exact = (15.37 - 2.13) * (10.33 - 2.61) * (20.81 - 4.37);
    assert!((total - exact).abs() < 0.02 * exact, "{total} vs {exact}");
}

/// The synthetic CT of a real case: every tissue present, each at its
/// configured HU (noise and blur off), the cancellous bone at the stated
/// BV/TV and in the bone's ends, the labels those of the plain voxeliser on
/// the same grid, and the noise seeded.
#[test]
fn the_synthetic_ct_has_its_tissues_at_their_hu() {
    let (_, c) = case();
    let meshes: Vec<_> = c.fractured.fragments.iter().map(|f| &f.mesh).collect();
    let quiet = quiet();
    let ct = render_ct(&meshes, &[], bonefrac::vocab::BoneKind::Femur, &quiet, 1).unwrap();
    assert_eq!(ct.labels, voxelize(&meshes, ct.grid).unwrap().labels);
    let of = |t: Tissue| -> Vec<f64> {
        let mut v: Vec<f64> = ct
            .tissue
            .iter()
            .zip(&ct.hu)
            .filter(|(c, _)| **c == t as u8)
            .map(|(_, h)| *h as f64)
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let median = |v: &[f64]| v[v.len() / 2];
    for t in Tissue::ALL {
        assert!(!of(t).is_empty(), "no {}", t.name());
    }
    let o = &quiet;
    assert_eq!(median(&of(Tissue::Air)), o.air_hu);
    assert_eq!(median(&of(Tissue::Muscle)), o.muscle_hu);
    assert!((median(&of(Tissue::Fat)) - o.fat_hu).abs() < 30.0);
    assert!((median(&of(Tissue::Marrow)) - o.marrow_hu).abs() < 1.0);
    let cortical = of(Tissue::Cortical);
    let m = median(&cortical);
    assert!((m - o.cortex_hu).abs() < 150.0, "cortical median {m}");
    // Cancellous: trabeculae at the stated share, a mean near 300 HU.
    let canc = of(Tissue::Cancellous);
    let mean = canc.iter().sum::<f64>() / canc.len() as f64;
    let bv = canc.iter().filter(|h| **h > 500.0).count() as f64 / canc.len() as f64;
    assert!((bv - o.bvtv).abs() < 0.06, "BV/TV {bv}");
    assert!((200.0..450.0).contains(&mean), "cancellous mean {mean}");
    // The ends are cancellous, mid-shaft is not.
    let [nx, ny, nz] = ct.grid.dims;
    let slice_share = |k: usize| {
        let s = &ct.tissue[k * nx * ny..(k + 1) * nx * ny];
        let bone = s.iter().filter(|c| **c >= Tissue::Cancellous as u8).count();
        let canc = s.iter().filter(|c| **c == Tissue::Cancellous as u8).count();
        (canc as f64 / bone.max(1) as f64, bone)
    };
    let bone_slices: Vec<usize> = (0..nz).filter(|&k| slice_share(k).1 > 0).collect();
    let (first, last) = (bone_slices[0], *bone_slices.last().unwrap());
    let mid = (first + last) / 2;
    assert!(
        slice_share(mid).0 < 0.05,
        "mid-shaft {}",
        slice_share(mid).0
    );
    let near_end = first + (last - first) / 40;
    assert!(
        slice_share(near_end).0 > 0.3,
        "distal end {}",
        slice_share(near_end).0
    );
    // Displaced: each fragment keeps its voxels and its marrow, and the
    // gap between them is soft tissue.
    let mut poses = vec![glam::DAffine3::IDENTITY; meshes.len()];
    poses[1] = glam::DAffine3::from_translation(glam::DVec3::new(0.0, 0.0, -30.0));
    let moved = render_ct(&meshes, &poses, bonefrac::vocab::BoneKind::Femur, &quiet, 1).unwrap();
    let count = |ct: &bonefrac::imaging::Ct, t: Tissue| {
        ct.tissue.iter().filter(|c| **c == t as u8).count() as f64
    };
    let (m0, m1) = (count(&ct, Tissue::Marrow), count(&moved, Tissue::Marrow));
    assert!(
        (m1 - m0).abs() < 0.05 * m0,
        "marrow {m0} assembled, {m1} displaced"
    );
    for l in 1..=meshes.len() as u8 {
        let n = |c: &bonefrac::imaging::Ct| c.labels.iter().filter(|x| **x == l).count() as f64;
        assert!((n(&moved) - n(&ct)).abs() < 0.03 * n(&ct), "fragment {l}");
    }
    // Seeded noise.
    let noisy = VolumeOptions {
        voxel_mm: 2.0,
        ..Default::default()
    };
    let a = render_ct(&meshes, &[], bonefrac::vocab::BoneKind::Femur, &noisy, 7).unwrap();
    let b = render_ct(&meshes, &[], bonefrac::vocab::BoneKind::Femur, &noisy, 7).unwrap();
    let d = render_ct(&meshes, &[], bonefrac::vocab::BoneKind::Femur, &noisy, 8).unwrap();
    assert_eq!(a.hu, b.hu);
    assert_ne!(a.hu, d.hu);
}

#[test]
fn ct_like_meshes_are_closed_unlabelled_and_keep_the_volume() {
    let (_, c) = case();
    let meshes: Vec<_> = c.fractured.fragments.iter().map(|f| &f.mesh).collect();
    let g = grid_around(&meshes, 0.8, 2.0).unwrap();
    let vol = voxelize(&meshes, g).unwrap();
    let ct = ct_like_meshes(&vol, 4);
    assert_eq!(ct.len(), meshes.len());
    for (m, f) in ct.iter().zip(&c.fractured.fragments) {
        assert_eq!(open_edges(m), 0);
        assert!(m.labels.iter().all(|l| *l == Label::Unlabelled));
        let v = signed_volume(m);
        assert!(
            (v - f.volume).abs() / f.volume < 0.06,
            "{v} vs {}",
            f.volume
        );
    }
}

/// Identity poses take the displaced route (each canal carried by its
/// fragment) and give the assembled bone's tissues voxel for voxel.
#[test]
fn identity_poses_give_the_assembled_tissues() {
    let (_, c) = case();
    let meshes: Vec<_> = c.fractured.fragments.iter().map(|f| &f.mesh).collect();
    let quiet = quiet();
    let a = render_ct(&meshes, &[], bonefrac::vocab::BoneKind::Femur, &quiet, 1).unwrap();
    let poses = vec![glam::DAffine3::IDENTITY; meshes.len()];
    let b = render_ct(&meshes, &poses, bonefrac::vocab::BoneKind::Femur, &quiet, 1).unwrap();
    assert_eq!(a.grid, b.grid);
    assert_eq!(a.labels, b.labels);
    assert!(a.tissue == b.tissue, "tissues differ");
}
