//! Measures of a mesh: volume, area, connected components.

use super::Mesh;
use glam::DVec3;

/// Area of a triangle in mm².
pub fn triangle_area(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    0.5 * (b - a).cross(c - a).length()
}

/// 6 × the signed volume of the tetrahedron (origin, p0, p1, p2), mm³: the
/// term every signed-volume sum in the crate adds up, relative to a
/// reference point near the mesh for accuracy far from the origin.
#[inline]
pub(crate) fn volume6_term(p: [DVec3; 3], origin: DVec3) -> f64 {
    let [a, b, c] = p.map(|q| q - origin);
    a.dot(b.cross(c))
}

/// Signed volume enclosed by the mesh in mm³ (divergence theorem).
/// Positive for a closed, outward-oriented solid; a cavity's faces subtract.
pub fn signed_volume(mesh: &Mesh) -> f64 {
    signed_volume_of(mesh, 0..mesh.triangles.len())
}

/// Signed volume contributed by the faces in `faces`, in mm³.
pub(crate) fn signed_volume_of(mesh: &Mesh, faces: impl Iterator<Item = usize>) -> f64 {
    // Sum relative to a reference point near the mesh, for accuracy far from the origin.
    let origin = mesh.positions.first().copied().unwrap_or(DVec3::ZERO);
    let mut sum = 0.0;
    for f in faces {
        sum += volume6_term(mesh.corners(f), origin);
    }
    sum / 6.0
}

/// Total area per label, in mm², indexed by `Label::code()`.
pub fn area_by_label(mesh: &Mesh) -> [f64; 4] {
    let mut out = [0.0; 4];
    for f in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(f);
        out[mesh.labels[f].code() as usize] += triangle_area(a, b, c);
    }
    out
}

/// Signed volume (mm³) and area per label (mm², by `Label::code()`) in one pass.
pub fn volume_and_areas(mesh: &Mesh) -> (f64, [f64; 4]) {
    let origin = mesh.positions.first().copied().unwrap_or(DVec3::ZERO);
    let mut vol = 0.0;
    let mut areas = [0.0; 4];
    for f in 0..mesh.triangles.len() {
        let p = mesh.corners(f);
        vol += volume6_term(p, origin);
        let [a, b, c] = p.map(|q| q - origin);
        areas[mesh.labels[f].code() as usize] += 0.5 * (b - a).cross(c - a).length();
    }
    (vol / 6.0, areas)
}

/// Connected components of faces (faces sharing a vertex are connected).
/// Returns the component index of each face and the number of components.
/// Components are numbered in order of their lowest face index.
pub fn connected_components(mesh: &Mesh) -> (Vec<u32>, usize) {
    let nv = mesh.positions.len();
    let mut parent: Vec<u32> = (0..nv as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[parent[x as usize] as usize];
            parent[x as usize] = p;
            x = p;
        }
        x
    }
    for t in &mesh.triangles {
        let mut a = find(&mut parent, t[0]);
        for &v in &t[1..] {
            let b = find(&mut parent, v);
            if a != b {
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                parent[hi as usize] = lo;
                // The union's root: `a` may no longer be one, and linking it
                // again would cut it from what it was just joined to.
                a = lo;
            }
        }
    }
    let mut comp_of_root = vec![u32::MAX; nv];
    let mut count = 0usize;
    let mut out = Vec::with_capacity(mesh.triangles.len());
    for t in &mesh.triangles {
        let r = find(&mut parent, t[0]) as usize;
        if comp_of_root[r] == u32::MAX {
            comp_of_root[r] = count as u32;
            count += 1;
        }
        out.push(comp_of_root[r]);
    }
    (out, count)
}

/// Whether `p` lies inside the closed surface formed by `faces` of `mesh`
/// (ray parity along a fixed, slightly skewed direction).
pub(crate) fn point_inside(mesh: &Mesh, faces: &[usize], p: DVec3) -> bool {
    let dir = DVec3::new(0.5773, 0.5774, 0.5775).normalize();
    let mut crossings = 0u32;
    for &f in faces {
        let [a, b, c] = mesh.corners(f);
        // Möller–Trumbore.
        let e1 = b - a;
        let e2 = c - a;
        let h = dir.cross(e2);
        let det = e1.dot(h);
        if det.abs() < 1e-18 {
            continue;
        }
        let inv = 1.0 / det;
        let s = p - a;
        let u = s.dot(h) * inv;
        if !(0.0..=1.0).contains(&u) {
            continue;
        }
        let q = s.cross(e1);
        let v = dir.dot(q) * inv;
        if v < 0.0 || u + v > 1.0 {
            continue;
        }
        if e2.dot(q) * inv > 0.0 {
            crossings += 1;
        }
    }
    crossings % 2 == 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Label;

    fn mesh(nv: usize, triangles: Vec<[u32; 3]>) -> Mesh {
        let positions = (0..nv).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
        Mesh::new(positions, triangles, Label::OuterCortex)
    }

    /// Components by breadth-first search over faces that share a vertex:
    /// an oracle independent of the union–find.
    fn by_search(m: &Mesh) -> usize {
        let nf = m.triangles.len();
        let mut seen = vec![false; nf];
        let mut count = 0;
        for s in 0..nf {
            if seen[s] {
                continue;
            }
            count += 1;
            seen[s] = true;
            let mut stack = vec![s];
            while let Some(f) = stack.pop() {
                for g in 0..nf {
                    if !seen[g] && m.triangles[g].iter().any(|v| m.triangles[f].contains(v)) {
                        seen[g] = true;
                        stack.push(g);
                    }
                }
            }
        }
        count
    }

    #[test]
    fn a_triangle_whose_first_corner_has_the_largest_root_stays_whole() {
        // [5, 3, 1]: 5 is linked under 3, then (before the fix) again under 1,
        // which cut 3 off; [3, 6, 7] then made a second component.
        let m = mesh(8, vec![[5, 3, 1], [3, 6, 7]]);
        assert_eq!(connected_components(&m), (vec![0, 0], 1));
    }

    #[test]
    fn components_match_a_search_on_random_meshes() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..300 {
            let nv = rng.random_range(3..40usize);
            let nf = rng.random_range(1..30usize);
            let tris: Vec<[u32; 3]> = (0..nf)
                .map(|_| [0; 3].map(|_| rng.random_range(0..nv as u32)))
                .collect();
            let m = mesh(nv, tris);
            let (comp, n) = connected_components(&m);
            assert_eq!(n, by_search(&m), "{:?}", m.triangles);
            // Faces sharing a vertex share a component.
            for f in 0..nf {
                for g in 0..nf {
                    if m.triangles[g].iter().any(|v| m.triangles[f].contains(v)) {
                        assert_eq!(comp[f], comp[g], "{:?}", m.triangles);
                    }
                }
            }
        }
    }
}
