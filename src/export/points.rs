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
/// nz and uchar `label` per vertex.
pub fn point_cloud_ply(cloud: &PointCloud, comments: &[String]) -> Vec<u8> {
    let n = cloud.positions.len();
    let mut buf = Vec::with_capacity(256 + n * 25);
    let _ = write!(buf, "ply\nformat binary_little_endian 1.0\n");
    for c in comments {
        let _ = writeln!(buf, "comment {}", c.replace('\n', " "));
    }
    let _ = write!(
        buf,
        "element vertex {n}\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar label\nend_header\n"
    );
    for i in 0..n {
        for v in cloud.positions[i].iter().chain(&cloud.normals[i]) {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        buf.push(cloud.labels[i]);
    }
    buf
}
