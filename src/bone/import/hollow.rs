//! The canal, synthesised inside the diaphysis from a thickness profile
//! and checked against the outer shell, and the bone's R(v), t(v) profile.

use super::shaft::{Rings, Shaft};
use super::{ImportError, shaft_error};
use crate::bone::canal::{
    CanalError, CanalOptions, OuterIndex, WALL_SEARCH_MM, build_canal, enforce_wall, points_box,
    wall_thickness,
};
use crate::bone::{BoneKind, Centerline, ProfileSample};
use crate::mesh::Mesh;
use std::f64::consts::TAU;
use std::path::Path;

/// Cortical thickness at midshaft, mm (reference.md), limited to a share of the radius `r` (mm).
fn reference_thickness(kind: BoneKind, r: f64) -> f64 {
    let (t, share): (f64, f64) = match kind {
        BoneKind::Femur => (6.2, 0.45),
        BoneKind::Tibia => (5.0, 0.4),
        BoneKind::Humerus => (3.6, 0.37),
        BoneKind::Radius | BoneKind::Ulna => (3.0, 0.45),
        BoneKind::Fibula => (2.5, 0.36),
    };
    t.min(share * r)
}

/// The hollow bone: both shells and what the profile and metadata need.
pub(super) struct Hollow {
    /// The outer shell followed by the canal.
    pub mesh: Mesh,
    /// Faces of the outer shell (the first ones of `mesh`).
    pub outer_faces: usize,
    /// Thinnest wall between the shells, mm.
    pub wall: f64,
    /// Cortical thickness aimed at at midshaft, mm.
    pub t_mid: f64,
    /// The diaphysis, mm of arc length, trimmed where the shaft is too thin.
    pub diaphysis: [f64; 2],
    /// The canal's body (without its caps), mm of arc length.
    pub body: [f64; 2],
    /// (v, mean canal radius) per canal ring, mm, sorted by v.
    pub canal_radius: Vec<(f64, f64)>,
    /// The shaft's rings.
    pub rings: Rings,
    /// Mean radius at mid-length, mm.
    pub r_mid: f64,
}

/// Trim the `diaphysis` (mm) where the shaft is too thin for a canal and a
/// wall (a ring closer than `r_min` mm to the centerline), by 2 % of the
/// arc length `arc` (mm) beyond such a ring; an error when less than 20 % of
/// `arc` remains.
fn trim_diaphysis(
    shaft: &Shaft,
    r_min: f64,
    arc: f64,
    path: &Path,
) -> Result<[f64; 2], ImportError> {
    let (vs, grid, v_mid) = (&shaft.rings.vs, &shaft.rings.grid, shaft.v_mid);
    let mut diaphysis = shaft.diaphysis;
    for (v, ring) in vs.iter().zip(grid) {
        let r = ring.iter().copied().fold(f64::MAX, f64::min);
        if r < r_min {
            if *v < v_mid {
                diaphysis[0] = diaphysis[0].max(*v + 0.02 * arc);
            } else {
                diaphysis[1] = diaphysis[1].min(*v - 0.02 * arc);
            }
        }
    }
    if diaphysis[1] - diaphysis[0] < 0.2 * arc {
        return Err(shaft_error(
            path,
            v_mid,
            format!(
                "the shaft is too thin for a canal (the centerline comes within {r_min:.1} mm of the surface over most of it)"
            ),
        ));
    }
    Ok(diaphysis)
}

/// Canal over the diaphysis, from the ring grid: the thickness tapers from
/// the reference midshaft thickness of `kind`, the canal is pushed to keep
/// the wall (`copts`, mm) and the thinnest wall of the result is checked.
pub(super) fn hollow_out(
    shaft: Shaft,
    cl: &Centerline,
    kind: BoneKind,
    copts: &CanalOptions,
    path: &Path,
) -> Result<Hollow, ImportError> {
    let arc = cl.length();
    let (vs, grid, n_seg) = (&shaft.rings.vs, &shaft.rings.grid, shaft.rings.n_seg);
    let (r_mid, v_mid) = (shaft.r_mid, shaft.v_mid);
    let outer_r = |v: f64, phi: f64| -> Option<f64> {
        if v < vs[0] || v > vs[vs.len() - 1] {
            return None;
        }
        let k = vs.partition_point(|x| *x < v).clamp(1, vs.len() - 1);
        let s = (v - vs[k - 1]) / (vs[k] - vs[k - 1]);
        let j = ((phi / TAU * n_seg as f64).round() as usize) % n_seg;
        Some(grid[k - 1][j] * (1.0 - s) + grid[k][j] * s)
    };
    let t_mid = reference_thickness(kind, r_mid).max(2.0 * copts.min_wall_mm);
    let mean_r: Vec<f64> = grid
        .iter()
        .map(|r| r.iter().sum::<f64>() / n_seg as f64)
        .collect();
    let diaphysis = trim_diaphysis(&shaft, 3.0 * copts.min_wall_mm, arc, path)?;
    let ring_r = |v: f64| mean_r[vs.partition_point(|x| *x < v).min(vs.len() - 1)];
    let half = 0.5 * (diaphysis[1] - diaphysis[0]);
    let thickness = |v: f64, _phi: f64| {
        let s = ((v - v_mid) / half).clamp(-1.2, 1.2);
        (t_mid * (1.0 - 0.25 * s * s).max(0.5))
            .min(0.45 * ring_r(v))
            .max(2.0 * copts.min_wall_mm)
    };
    let body = [diaphysis[0] - 0.01 * arc, diaphysis[1] + 0.01 * arc];
    let r_c = (r_mid - t_mid).max(1.0);
    let cap = (2.0 * r_c)
        .min(0.8 * (body[0] - vs[0]))
        .min(0.8 * (vs[vs.len() - 1] - body[1]))
        .max(1.0);
    let canal_error = |source| ImportError::Canal {
        path: path.to_path_buf(),
        source,
    };
    let mut canal =
        build_canal(cl, n_seg, body, cap, &outer_r, &thickness, copts).map_err(canal_error)?;
    // The thinnest wall left is what `thinnest_wall` of the joined mesh gives.
    let (wall, at) = {
        let near = points_box(canal.mesh.positions.iter().copied());
        let idx = OuterIndex::new(&shaft.outer, WALL_SEARCH_MM, near);
        enforce_wall(cl, &mut canal.mesh, &idx, 1.25 * copts.min_wall_mm)
    };
    let outer_faces = shaft.outer.face_count();
    let mut mesh = shaft.outer;
    mesh.append(&canal.mesh);
    check_wall(cl, wall, at, arc, copts.min_wall_mm).map_err(canal_error)?;
    Ok(Hollow {
        mesh,
        outer_faces,
        wall,
        t_mid,
        diaphysis,
        body,
        canal_radius: canal.radius,
        rings: shaft.rings,
        r_mid,
    })
}

/// The profile over the ring band (clamped beyond it): per ring its mean
/// radius R (mm) and, inside the canal's body, t = R − the canal radius (mm).
pub(super) fn profile(h: &Hollow) -> Vec<ProfileSample> {
    let (vs, grid, n_seg) = (&h.rings.vs, &h.rings.grid, h.rings.n_seg);
    let (body, radius_of_canal) = (h.body, &h.canal_radius);
    let mut profile = Vec::with_capacity(vs.len());
    for (i, &v) in vs.iter().enumerate() {
        let radius = grid[i].iter().sum::<f64>() / n_seg as f64;
        let thickness = wall_thickness(radius_of_canal, body, v, radius);
        profile.push(ProfileSample {
            v,
            radius,
            thickness,
        });
    }
    profile
}

/// The wall left between canal and outer shell: at least `min_mm`, or the error
/// naming where along the shaft (`at` is the thinnest point, `arc` the length).
pub(super) fn check_wall(
    cl: &Centerline,
    wall: f64,
    at: glam::DVec3,
    arc: f64,
    min_mm: f64,
) -> Result<(), CanalError> {
    if wall < min_mm {
        let v = cl.locate(at, 0.0, arc).map(|a| a.v).unwrap_or(f64::NAN);
        return Err(CanalError::WallTooThin {
            wall,
            v,
            min: min_mm,
        });
    }
    Ok(())
}
