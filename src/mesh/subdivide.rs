//! Uniform subdivision: every triangle split into `k²` by a barycentric grid
//! of step `1/k`, vertices on shared edges shared. The surface is the same
//! (flat facets), only finer: how benches and tests make CT-sized meshes
//! (hundreds of thousands to millions of faces) from the small ones in
//! `bones/`.

use super::Mesh;
use glam::DVec3;
use rustc_hash::FxHashMap;

/// `mesh` with every face split into `k × k` (k ≥ 1) faces of the same
/// orientation, label and fragment; the original vertices keep their ids,
/// the points on each edge are computed from its smaller vertex id so both
/// faces of an edge share them.
pub fn subdivide(mesh: &Mesh, k: u32) -> Mesh {
    let k = k.max(1);
    if k == 1 {
        return mesh.clone();
    }
    let nf = mesh.triangles.len();
    let kk = k as usize;
    let mut positions = mesh.positions.clone();
    positions.reserve(nf * kk * kk / 2 + nf * kk);
    let mut triangles = Vec::with_capacity(nf * kk * kk);
    let mut labels = Vec::with_capacity(nf * kk * kk);
    let mut fragments = Vec::with_capacity(nf * kk * kk);
    // First id of the k − 1 points of each edge (smaller id, larger id).
    let mut edge_base: FxHashMap<(u32, u32), u32> = FxHashMap::default();
    let step = 1.0 / k as f64;
    let mut edge = |u: u32, v: u32, positions: &mut Vec<DVec3>| -> (u32, bool) {
        let key = (u.min(v), u.max(v));
        let base = *edge_base.entry(key).or_insert_with(|| {
            let (a, b) = (positions[key.0 as usize], positions[key.1 as usize]);
            let base = positions.len() as u32;
            for s in 1..k {
                positions.push(a + (b - a) * (s as f64 * step));
            }
            base
        });
        (base, u < v)
    };
    let mut ids = vec![0u32; (kk + 1) * (kk + 2) / 2];
    for f in 0..nf {
        let [a, b, c] = mesh.triangles[f];
        let (pa, pb, pc) = (
            mesh.positions[a as usize],
            mesh.positions[b as usize],
            mesh.positions[c as usize],
        );
        let ab = edge(a, b, &mut positions);
        let ac = edge(a, c, &mut positions);
        let bc = edge(b, c, &mut positions);
        // The point s steps from the first vertex along an edge.
        let along = |(base, forward): (u32, bool), s: u32| {
            if forward {
                base + s - 1
            } else {
                base + k - s - 1
            }
        };
        // ids[row(i) + j] for i + j ≤ k: i steps towards b, j towards c.
        let row = |i: usize| i * (kk + 1) - i * (i.saturating_sub(1)) / 2;
        for i in 0..=k {
            for j in 0..=k - i {
                let id = match (i, j) {
                    (0, 0) => a,
                    (_, 0) if i == k => b,
                    (0, _) if j == k => c,
                    (_, 0) => along(ab, i),
                    (0, _) => along(ac, j),
                    _ if i + j == k => along(bc, j),
                    _ => {
                        let p = pa + (pb - pa) * (i as f64 * step) + (pc - pa) * (j as f64 * step);
                        positions.push(p);
                        positions.len() as u32 - 1
                    }
                };
                ids[row(i as usize) + j as usize] = id;
            }
        }
        let at = |i: u32, j: u32| ids[row(i as usize) + j as usize];
        for i in 0..k {
            for j in 0..k - i {
                triangles.push([at(i, j), at(i + 1, j), at(i, j + 1)]);
                if i + j + 1 < k {
                    triangles.push([at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
                }
            }
        }
        let n = triangles.len() - labels.len();
        labels.extend(std::iter::repeat_n(mesh.labels[f], n));
        fragments.extend(std::iter::repeat_n(mesh.fragments[f], n));
    }
    Mesh {
        positions,
        triangles,
        labels,
        fragments,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{CheckOptions, Label, check_mesh, signed_volume, triangle_area};

    fn tetra() -> Mesh {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        Mesh::new(p, t, Label::OuterCortex)
    }

    #[test]
    fn subdivided_tetra_is_the_same_solid() {
        let m = tetra();
        for k in [2, 3, 7] {
            let s = subdivide(&m, k);
            assert_eq!(s.face_count(), 4 * (k * k) as usize);
            // V = 4 + 6 (k − 1) + 4 (k − 1)(k − 2)/2 (Euler: V − E + F = 2).
            let k = k as usize;
            assert_eq!(s.vertex_count(), 4 + 6 * (k - 1) + 2 * (k - 1) * (k - 2));
            assert!(check_mesh(&s, &CheckOptions::default()).is_valid());
            assert!((signed_volume(&s) - signed_volume(&m)).abs() < 1e-12);
            let area = |m: &Mesh| {
                (0..m.face_count())
                    .map(|f| {
                        let [a, b, c] = m.corners(f);
                        triangle_area(a, b, c)
                    })
                    .sum::<f64>()
            };
            assert!((area(&s) - area(&m)).abs() < 1e-12);
        }
    }
}
