//! How closely an imported bone's outer surface follows the input's: exact
//! point-to-triangle distances from points spread densely over one surface
//! to the other, both ways, through a grid over the faces
//! ([`crate::mesh::FaceGrid`]). `bones inspect` reports it.

use super::Bone;
use crate::mesh::{FaceGrid, Label, Mesh, sample_faces};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// Default spacing of the sample points, mm (the remeshed shaft's edges are 1.5 mm by default).
pub const FIDELITY_SPACING_MM: f64 = 1.0;

/// Distances from the points of one surface to the other, mm.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct DistanceStats {
    /// Sample points.
    pub samples: usize,
    /// Median distance (per unit of area), mm.
    pub median_mm: f64,
    /// Mean distance, mm.
    pub mean_mm: f64,
    /// 95th percentile, mm.
    pub p95_mm: f64,
    /// Largest distance, mm.
    pub max_mm: f64,
    /// Where the largest distance was found (a sample point, in the bone's coordinates, mm).
    pub max_at_mm: [f64; 3],
    /// Arc length along the centerline of that point, mm (NaN beyond the centerline's ends).
    pub max_at_v_mm: f64,
}

/// The outer surface of an imported bone against its input surface.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SurfaceFidelity {
    /// Spacing of the sample points, mm.
    pub spacing_mm: f64,
    /// From points on the bone's outer surface to the input's surface.
    pub built_to_input: DistanceStats,
    /// From points on the input's surface to the bone's outer surface.
    pub input_to_built: DistanceStats,
}

/// Distances from points spread `spacing` mm apart over the faces `from_keep`
/// of `from` to the nearest of the faces `to_keep` of `to` (exact
/// point-to-triangle distances); median, mean and p95 per unit of area (each
/// point weighted by the area it stands for), the maximum over the points.
/// `None` when either has no such face.
/// `max_at_v_mm` is NaN (it needs a centerline: [`surface_fidelity`]).
pub fn surface_distances(
    from: &Mesh,
    from_keep: impl Fn(usize) -> bool,
    to: &Mesh,
    to_keep: impl Fn(usize) -> bool,
    spacing: f64,
) -> Option<DistanceStats> {
    let grid = FaceGrid::new(to, to_keep)?;
    let (pts, from_face) = sample_faces(from, from_keep, spacing);
    if pts.is_empty() {
        return None;
    }
    let d: Vec<f64> = pts.par_iter().map(|p| grid.nearest(*p).0).collect();
    // Each point stands for its share of its face's area (a face's points
    // split it into equal parts), so the statistics are per unit of area.
    let mut count = vec![0u32; from.triangles.len()];
    for &f in &from_face {
        count[f as usize] += 1;
    }
    let weight: Vec<f64> = from_face
        .iter()
        .map(|&f| {
            let [a, b, c] = from.corners(f as usize);
            crate::mesh::triangle_area(a, b, c) / count[f as usize] as f64
        })
        .collect();
    let total: f64 = weight.iter().sum();
    let (imax, &max) = d
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
        .unwrap();
    let mut order: Vec<usize> = (0..d.len()).collect();
    order.sort_unstable_by(|&i, &j| d[i].total_cmp(&d[j]).then(i.cmp(&j)));
    // The weighted quantile: the first distance whose cumulative area reaches the share.
    let q = |share: f64| {
        let mut acc = 0.0;
        for &i in &order {
            acc += weight[i];
            if acc >= share * total {
                return d[i];
            }
        }
        d[order[order.len() - 1]]
    };
    Some(DistanceStats {
        samples: d.len(),
        median_mm: q(0.5),
        mean_mm: d.iter().zip(&weight).map(|(x, w)| x * w).sum::<f64>() / total.max(1e-300),
        p95_mm: q(0.95),
        max_mm: max,
        max_at_mm: pts[imax].to_array(),
        max_at_v_mm: f64::NAN,
    })
}

/// The bone's outer surface (`OuterCortex` faces) against `input` (every
/// face; mm, in the bone's coordinates), with sample points `spacing` mm
/// apart on each. `None` when the bone has no outer face or the input no face.
pub fn surface_fidelity(bone: &Bone, input: &Mesh, spacing: f64) -> Option<SurfaceFidelity> {
    let outer = |f: usize| bone.mesh.labels[f] == Label::OuterCortex;
    let at_v = |mut d: DistanceStats| {
        let at = DVec3::from_array(d.max_at_mm);
        d.max_at_v_mm = bone
            .centerline
            .locate(at, f64::NEG_INFINITY, f64::INFINITY)
            .map_or(f64::NAN, |c| c.v);
        d
    };
    Some(SurfaceFidelity {
        spacing_mm: spacing,
        built_to_input: at_v(surface_distances(
            &bone.mesh,
            outer,
            input,
            |_| true,
            spacing,
        )?),
        input_to_built: at_v(surface_distances(
            input,
            |_| true,
            &bone.mesh,
            outer,
            spacing,
        )?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::subdivide;

    /// An octahedron subdivided k × k per face and projected onto the sphere of radius `r`.
    fn sphere(r: f64, k: u32) -> Mesh {
        let p = vec![
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::Z,
            DVec3::NEG_Z,
        ];
        let t = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        let mut m = subdivide(&Mesh::new(p, t, Label::OuterCortex), k);
        for q in &mut m.positions {
            *q = q.normalize() * r;
        }
        m
    }

    #[test]
    fn concentric_spheres_are_their_radii_apart() {
        // Analytic: two spheres δ = 0.3 mm apart; the meshes' faces are
        // within e²/(6r) ≈ 0.04 mm of their spheres (edges up to 2.2 mm on
        // r = 20 mm), so every distance is δ ± 0.04 and the median δ ± 0.01.
        let (inner, outer) = (sphere(20.0, 24), sphere(20.3, 25));
        for (a, b) in [(&outer, &inner), (&inner, &outer)] {
            let d = surface_distances(a, |_| true, b, |_| true, 0.5).unwrap();
            assert!(d.samples > 5000, "{d:?}");
            assert!((d.median_mm - 0.3).abs() < 0.01, "{d:?}");
            assert!((d.mean_mm - 0.3).abs() < 0.01, "{d:?}");
            assert!((d.max_mm - 0.3).abs() < 0.04, "{d:?}");
        }
        // A surface against itself: zero everywhere.
        let d = surface_distances(&inner, |_| true, &inner, |_| true, 0.5).unwrap();
        assert!(d.max_mm < 1e-9, "{d:?}");
    }
}
