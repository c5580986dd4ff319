//! The long axis (PCA of the surface) and the centerline (a quadratic fit
//! of cross-section centroids) of the picked component.

use super::slicer::Slicer;
use super::{ImportError, shaft_error};
use crate::bone::Centerline;
use crate::mesh::Mesh;
use glam::DVec3;
use std::path::Path;

/// Largest eigenvector of a symmetric 3×3 matrix (power iteration).
fn principal_axis(m: [[f64; 3]; 3]) -> DVec3 {
    let mut v = DVec3::new(0.3, 0.9, 0.4).normalize();
    for _ in 0..200 {
        let w = DVec3::new(
            m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
            m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
        );
        v = w.normalize_or(v);
    }
    v
}

/// Least squares fit y = c0 + c1 x + c2 x²; returns [c0, c1, c2] (the mean
/// of `ys` when the system is singular).
fn polyfit2(xs: &[f64], ys: &[f64]) -> [f64; 3] {
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for (&x, &y) in xs.iter().zip(ys) {
        let p = [1.0, x, x * x];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += p[i] * p[j];
            }
            b[i] += p[i] * y;
        }
    }
    // Gaussian elimination.
    for i in 0..3 {
        let piv = a[i][i];
        if piv.abs() < 1e-12 {
            return [ys.iter().sum::<f64>() / ys.len().max(1) as f64, 0.0, 0.0];
        }
        for k in i + 1..3 {
            let f = a[k][i] / piv;
            for j in 0..3 {
                a[k][j] -= f * a[i][j];
            }
            b[k] -= f * b[i];
        }
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        let s: f64 = (i + 1..3).map(|j| a[i][j] * x[j]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    x
}

/// The long axis of a mesh, in its file's units.
pub(super) struct LongAxis {
    /// Area-weighted centroid of the faces.
    pub mean: DVec3,
    /// Unit axis, pointing distally.
    pub axis: DVec3,
    /// Smallest and largest vertex projection on the axis, from `mean`.
    pub s0: f64,
    /// See `s0`.
    pub s1: f64,
}

/// Long axis: PCA of the vertices about the area-weighted face centroid;
/// the proximal end is the positive end of the axis's largest world
/// component, so the axis points distally.
pub(super) fn long_axis(mesh: &Mesh) -> LongAxis {
    let mut area = 0.0;
    let mut mean = DVec3::ZERO;
    for f in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(f);
        let w = crate::mesh::triangle_area(a, b, c);
        area += w;
        mean += (a + b + c) / 3.0 * w;
    }
    mean /= area.max(1e-300);
    let mut cov = [[0.0; 3]; 3];
    for p in &mesh.positions {
        let d = *p - mean;
        let d = [d.x, d.y, d.z];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += d[i] * d[j];
            }
        }
    }
    let mut axis = principal_axis(cov);
    // Proximal end: the positive end of the axis's largest world component.
    let big = if axis.x.abs() >= axis.y.abs() && axis.x.abs() >= axis.z.abs() {
        axis.x
    } else if axis.y.abs() >= axis.z.abs() {
        axis.y
    } else {
        axis.z
    };
    if big > 0.0 {
        axis = -axis; // points distally
    }
    let proj: Vec<f64> = mesh
        .positions
        .iter()
        .map(|p| (*p - mean).dot(axis))
        .collect();
    let (s0, s1) = proj
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    LongAxis { mean, axis, s0, s1 }
}

/// Centerline: quadratic fit of the centroids of 25 cross-sections over the
/// middle 60 % of the bone, sampled at 65 points from `s[0]` to `s[1]`.
/// Input: the mesh (bucketed by `slicer`) in mm centred on the axis's mean, the unit `axis`, the
/// extent `s` (mm) along it and the `length` (mm).
pub(super) fn fit_centerline(
    slicer: &Slicer,
    axis: DVec3,
    s: [f64; 2],
    length: f64,
    path: &Path,
) -> Result<Centerline, ImportError> {
    let [s0, s1] = s;
    let (e1, e2) = normal_basis(axis);
    let (mut xs, mut c1s, mut c2s) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=24 {
        let s = s0 + length * (0.2 + 0.6 * k as f64 / 24.0);
        let segs = slicer.slice(axis * s, axis);
        let (mut w, mut acc) = (0.0, DVec3::ZERO);
        for sg in &segs {
            let l = sg[0].distance(sg[1]);
            w += l;
            acc += (sg[0] + sg[1]) * 0.5 * l;
        }
        if w > 0.0 {
            let c = acc / w;
            xs.push(s);
            c1s.push(c.dot(e1));
            c2s.push(c.dot(e2));
        }
    }
    if xs.len() < 5 {
        return Err(shaft_error(
            path,
            0.5 * length,
            "too few cross-sections to find the centerline".into(),
        ));
    }
    let (f1, f2) = (polyfit2(&xs, &c1s), polyfit2(&xs, &c2s));
    let ev = |f: [f64; 3], s: f64| f[0] + f[1] * s + f[2] * s * s;
    let pts: Vec<DVec3> = (0..=64)
        .map(|i| {
            let s = s0 + (s1 - s0) * i as f64 / 64.0;
            axis * s + e1 * ev(f1, s) + e2 * ev(f2, s)
        })
        .collect();
    Centerline::new(pts, e1).ok_or_else(|| shaft_error(path, 0.0, "degenerate centerline".into()))
}

/// Two unit vectors normal to the unit `axis` and to each other: e1 from
/// the world axis least aligned with `axis`, e2 = axis × e1 (the radial
/// plane of the slicer's octants, the centerline fit's offsets and the
/// shape's zone directions).
pub(super) fn normal_basis(axis: DVec3) -> (DVec3, DVec3) {
    let e1 = [DVec3::X, DVec3::Y, DVec3::Z]
        .into_iter()
        .min_by(|a, b| a.dot(axis).abs().total_cmp(&b.dot(axis).abs()))
        .unwrap();
    let e1 = (e1 - axis * e1.dot(axis)).normalize();
    (e1, axis.cross(e1))
}
