//! Point clouds sampled on fragment surfaces: area-weighted, with the face
//! normal and label of each point, written as binary PLY.

use crate::mesh::Mesh;
use rand::{Rng, RngExt};
use std::io::Write;

/// Points on a surface. All buffers have the same length (the point count).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// Positions, mm.
    pub positions: Vec<[f32; 3]>,
    /// Unit outward normals of the faces the points lie on.
    pub normals: Vec<[f32; 3]>,
    /// Face label codes (`Label::code`).
    pub labels: Vec<u8>,
    /// The part (fragment) each point lies on, for a cloud over several
    /// fragments; empty for one fragment's cloud (no `fragment` property).
    pub fragments: Vec<u16>,
}

/// Points per part of an object of parts with surface `areas`, `n` in all,
/// as Jigsaw samples an object (`sample_reweighted_points_by_areas` in its
/// `all_piece_matching_dataset.py`): `ceil(area · n / total)` each, the
/// excess taken from the largest, then every part raised to `min_part` and
/// the difference taken from the largest parts. When `n < min_part · parts`
/// every part gets `min_part` (Jigsaw's loop would not end there).
pub fn points_by_area(areas: &[f64], n: usize, min_part: usize) -> Vec<usize> {
    let p = areas.len();
    if p == 0 {
        return Vec::new();
    }
    if n <= min_part * p {
        return vec![min_part.max(n / p); p];
    }
    let total: f64 = areas.iter().sum();
    let mut nps: Vec<i64> = areas
        .iter()
        .map(|a| {
            if total > 0.0 {
                (a * n as f64 / total).ceil() as i64
            } else {
                0
            }
        })
        .collect();
    // numpy's argmax: the first maximum.
    let argmax = |v: &[i64]| (0..v.len()).fold(0, |b, i| if v[i] > v[b] { i } else { b });
    let excess: i64 = nps.iter().sum::<i64>() - n as i64;
    let k = argmax(&nps);
    nps[k] -= excess;
    let min = min_part as i64;
    let mut delta = 0;
    for x in nps.iter_mut() {
        if *x < min {
            delta += min - *x;
            *x = min;
        }
    }
    while delta > 0 {
        let k = argmax(&nps);
        if nps[k] - delta >= min {
            nps[k] -= delta;
            delta = 0;
        } else {
            delta -= nps[k] - min;
            nps[k] = min;
        }
    }
    nps.into_iter().map(|x| x as usize).collect()
}

/// Sample `n` points on `mesh`, each face chosen with probability
/// proportional to its area, the point uniform on the face. Deterministic for
/// a given `rng` state. An empty or zero-area mesh gives an empty cloud.
pub fn sample_points<R: Rng + ?Sized>(mesh: &Mesh, n: usize, rng: &mut R) -> PointCloud {
    let mut cdf = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0;
    for f in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(f);
        total += 0.5 * (b - a).cross(c - a).length();
        cdf.push(total);
    }
    let mut out = PointCloud::default();
    if !total.is_finite() || total <= 0.0 {
        return out;
    }
    for _ in 0..n {
        let t = rng.random_range(0.0..total);
        let f = cdf.partition_point(|&c| c <= t).min(cdf.len() - 1);
        let [a, b, c] = mesh.corners(f);
        let (mut u, mut v): (f64, f64) = (rng.random(), rng.random());
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        let p = a + (b - a) * u + (c - a) * v;
        let nrm = (b - a).cross(c - a).normalize_or_zero();
        out.positions.push(p.as_vec3().to_array());
        out.normals.push(nrm.as_vec3().to_array());
        out.labels.push(mesh.labels[f].code());
    }
    out
}

/// Encode a point cloud as binary little-endian PLY: float x, y, z, nx, ny,
/// nz and uchar `label` per vertex, and ushort `fragment` when the cloud has them.
pub fn point_cloud_ply(cloud: &PointCloud, comments: &[String]) -> Vec<u8> {
    let n = cloud.positions.len();
    let mut buf = Vec::with_capacity(256 + n * 25);
    let _ = write!(buf, "ply\nformat binary_little_endian 1.0\n");
    for c in comments {
        let _ = writeln!(buf, "comment {}", c.replace('\n', " "));
    }
    let _ = write!(
        buf,
        "element vertex {n}\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar label\n{}end_header\n",
        if cloud.fragments.is_empty() {
            ""
        } else {
            "property ushort fragment\n"
        }
    );
    for i in 0..n {
        for v in cloud.positions[i].iter().chain(&cloud.normals[i]) {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        buf.push(cloud.labels[i]);
        if let Some(f) = cloud.fragments.get(i) {
            buf.extend_from_slice(&f.to_le_bytes());
        }
    }
    buf
}

#[cfg(test)]
mod tests {
    use super::points_by_area;

    /// Hand-worked through Jigsaw's `sample_reweighted_points_by_areas`.
    #[test]
    fn points_by_area_as_jigsaw() {
        // ceil(1, 2, 97) = 100 points; the two small parts are raised to 30
        // and the 57 points come off the largest.
        assert_eq!(points_by_area(&[1.0, 2.0, 97.0], 100, 30), vec![30, 30, 40]);
        // ceil gives 34 + 34 + 34 = 102: the excess comes off the first largest.
        assert_eq!(points_by_area(&[1.0, 1.0, 1.0], 100, 0), vec![32, 34, 34]);
        // Proportional when every part is above the minimum.
        assert_eq!(points_by_area(&[3.0, 1.0], 5000, 30), vec![3750, 1250]);
        // Too few points for the minimum: the minimum each.
        assert_eq!(points_by_area(&[1.0, 1.0], 40, 30), vec![30, 30]);
        assert!(points_by_area(&[], 10, 30).is_empty());
    }
}
