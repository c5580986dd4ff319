//! Two-layer inputs: a CT segmentation (or a bone `bonefrac bones export`
//! wrote) gives the periosteal surface and, inside it, the endosteal one —
//! the canal — as two closed shells. The inner shell is kept as the bone's
//! canal, as it is: only its orientation is fixed (into the cavity), and it
//! must stay inside the outer shell with a wall.

use super::hollow::{Hollow, check_wall};
use super::shaft::{Shaft, ray_hit};
use super::slicer::Slicer;
use super::{ImportError, shaft_error};
use crate::bone::Centerline;
use crate::bone::canal::{CanalOptions, WALL_SEARCH_MM, thinnest_wall};
use crate::mesh::{Mesh, connected_components};
use glam::{DVec2, DVec3};
use std::f64::consts::TAU;
use std::path::Path;

/// Whether component `inner` of `mesh` lies inside component `outer`
/// (components as `connected_components` numbers them): its box inside the
/// outer's, and its first vertex inside the outer shell (ray parity).
pub(super) fn nested(mesh: &Mesh, comp: &[u32], outer: u32, inner: u32) -> bool {
    let faces = |c: u32| -> Vec<usize> { (0..comp.len()).filter(|&f| comp[f] == c).collect() };
    let (fo, fi) = (faces(outer), faces(inner));
    let bbox = |fs: &[usize]| {
        let mut lo = DVec3::splat(f64::MAX);
        let mut hi = DVec3::splat(f64::MIN);
        for &f in fs {
            for p in mesh.corners(f) {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        (lo, hi)
    };
    let ((olo, ohi), (ilo, ihi)) = (bbox(&fo), bbox(&fi));
    if !(ilo.cmpgt(olo).all() && ihi.cmplt(ohi).all()) {
        return false;
    }
    let p = mesh.positions[mesh.triangles[fi[0]][0] as usize];
    crate::mesh::point_inside(mesh, &fo, p)
}

/// The outer shell and the canal of a two-layer mesh: two components, one
/// inside the other (see [`nested`]); `None` otherwise.
pub(super) fn split_layers(mesh: &Mesh) -> Option<(Mesh, Mesh)> {
    split_layers_given(mesh, &connected_components(mesh))
}

/// [`split_layers`] of `mesh` with its `connected_components` `comps`.
pub(super) fn split_layers_given(mesh: &Mesh, comps: &(Vec<u32>, usize)) -> Option<(Mesh, Mesh)> {
    let (comp, n) = (&comps.0, comps.1);
    if n != 2 {
        return None;
    }
    // The outer shell is the one the other lies in (a canal may have more faces).
    let (outer, inner) = if nested(mesh, comp, 0, 1) {
        (0, 1)
    } else if nested(mesh, comp, 1, 0) {
        (1, 0)
    } else {
        return None;
    };
    Some((
        mesh.select_faces(|f| comp[f] == outer),
        mesh.select_faces(|f| comp[f] == inner),
    ))
}

/// The mean radius of the canal's section at arc length `v` (mm), from 32
/// rays in the normal plane; `None` where the plane misses the canal or a
/// ray does not meet it (the centerline is outside the canal there).
fn canal_radius_at(slicer: &Slicer, cl: &Centerline, v: f64) -> Option<f64> {
    let (c, t, a, b) = cl.frame_at(v);
    let segs: Vec<[DVec2; 2]> = slicer
        .slice(c, t)
        .into_iter()
        .map(|s| s.map(|p| DVec2::new((p - c).dot(a), (p - c).dot(b))))
        .collect();
    if segs.is_empty() {
        return None;
    }
    let mut sum = 0.0;
    for j in 0..32 {
        let phi = j as f64 / 32.0 * TAU;
        sum += ray_hit(&segs, DVec2::new(phi.cos(), phi.sin()))?;
    }
    Some(sum / 32.0)
}

/// Join the remeshed `shaft` and the file's `canal` (mm, in the import's
/// frame, oriented into the cavity and labelled `Canal`): the canal's sections
/// along the shaft's rings give its radius and extent, the diaphysis is kept
/// inside that extent (1 % of the arc length in from each end), and the canal
/// must lie inside the outer shell with the minimum wall.
pub(super) fn keep_canal(
    shaft: Shaft,
    canal: Mesh,
    cl: &Centerline,
    axis: DVec3,
    copts: &CanalOptions,
    path: &Path,
) -> Result<Hollow, ImportError> {
    let arc = cl.length();
    let canal_error = |source| ImportError::Canal {
        path: path.to_path_buf(),
        source,
    };
    let (vs, grid, n_seg) = (&shaft.rings.vs, &shaft.rings.grid, shaft.rings.n_seg);
    let slicer = Slicer::new(&canal, axis);
    let radii: Vec<Option<f64>> = vs
        .iter()
        .map(|&v| canal_radius_at(&slicer, cl, v))
        .collect();
    // The run of rings with a canal section that holds mid-length.
    let mid = vs.partition_point(|&v| v < shaft.v_mid).min(vs.len() - 1);
    if radii[mid].is_none() {
        return Err(shaft_error(
            path,
            shaft.v_mid,
            "the file's inner shell (the canal) does not reach the middle of the shaft, or the centerline is outside it there"
                .into(),
        ));
    }
    let (mut i0, mut i1) = (mid, mid);
    while i0 > 0 && radii[i0 - 1].is_some() {
        i0 -= 1;
    }
    while i1 + 1 < vs.len() && radii[i1 + 1].is_some() {
        i1 += 1;
    }
    let body = [vs[i0], vs[i1]];
    let canal_radius: Vec<(f64, f64)> = (i0..=i1).map(|i| (vs[i], radii[i].unwrap())).collect();
    let diaphysis = [
        shaft.diaphysis[0].max(body[0] + 0.01 * arc),
        shaft.diaphysis[1].min(body[1] - 0.01 * arc),
    ];
    if diaphysis[1] - diaphysis[0] < 0.2 * arc {
        return Err(shaft_error(
            path,
            shaft.v_mid,
            format!(
                "the file's canal is a ring around the centerline only over {:.1}..{:.1} mm of {arc:.1} mm: too short for a diaphysis",
                body[0], body[1]
            ),
        ));
    }
    let mean_r = |i: usize| grid[i].iter().sum::<f64>() / n_seg as f64;
    let t_mid = mean_r(mid) - radii[mid].unwrap();
    let outer_faces = shaft.outer.face_count();
    let mut mesh = shaft.outer;
    let outer_ids: Vec<usize> = (0..outer_faces).collect();
    // Inside: a canal vertex inside the outer shell, and no canal vertex
    // within the minimum wall of it (so no canal face crosses it either,
    // for faces smaller than the wall).
    let probe = canal.positions[canal.triangles[0][0] as usize];
    if !crate::mesh::point_inside(&mesh, &outer_ids, probe) {
        let v = cl.locate(probe, 0.0, arc).map(|a| a.v).unwrap_or(f64::NAN);
        return Err(shaft_error(
            path,
            v,
            "the inner shell (the canal) is not inside the outer shell there".into(),
        ));
    }
    mesh.append(&canal);
    let (wall, at) = thinnest_wall(&mesh, WALL_SEARCH_MM);
    check_wall(cl, wall, at, arc, copts.min_wall_mm).map_err(canal_error)?;
    Ok(Hollow {
        mesh,
        outer_faces,
        wall,
        t_mid,
        diaphysis,
        body,
        canal_radius,
        rings: shaft.rings,
        r_mid: shaft.r_mid,
    })
}
