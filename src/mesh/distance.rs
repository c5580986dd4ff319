//! Exact distances from points to a triangle surface: the point–triangle
//! distance (Ericson) and a uniform grid over the faces that answers the
//! nearest face to a point without a cap on the distance, plus a
//! deterministic dense sampling of a surface.

use super::Mesh;
use glam::DVec3;

/// Euclidean distance from `p` to the triangle `a b c` (closed, degenerate
/// triangles included): Ericson, *Real-Time Collision Detection*, 5.1.5.
pub fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length();
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).length();
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length();
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (p - (a + ab * v + ac * w)).length()
}

/// Most cells a [`FaceGrid`] allocates (the cell size grows to stay under).
const MAX_CELLS: usize = 1 << 21;

/// A uniform grid over some faces of a mesh for exact nearest-face queries.
///
/// Each face is listed in every cell its bounding box meets. A query visits
/// the cells in shells of growing Chebyshev distance around the cell of the
/// point (clamped into the grid) and stops when no unvisited cell can hold a
/// nearer face, so the answer is exact at any distance; points near the
/// surface visit a few cells.
pub struct FaceGrid<'a> {
    mesh: &'a Mesh,
    /// Smallest corner of the grid, mm.
    lo: DVec3,
    /// Cell edge, mm.
    cell: f64,
    /// Cells along each axis.
    dims: [usize; 3],
    /// Cell i holds `faces[start[i]..start[i + 1]]`, in increasing face order.
    start: Vec<u32>,
    faces: Vec<u32>,
}

impl<'a> FaceGrid<'a> {
    /// Index the faces `f` of `mesh` for which `keep(f)` holds. `None` when
    /// no face is kept.
    pub fn new(mesh: &'a Mesh, keep: impl Fn(usize) -> bool) -> Option<FaceGrid<'a>> {
        let kept: Vec<u32> = (0..mesh.triangles.len())
            .filter(|&f| keep(f))
            .map(|f| f as u32)
            .collect();
        if kept.is_empty() {
            return None;
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
        let mut extent = 0.0;
        for &f in &kept {
            let [a, b, c] = mesh.corners(f as usize);
            let (fl, fh) = (a.min(b).min(c), a.max(b).max(c));
            lo = lo.min(fl);
            hi = hi.max(fh);
            extent += (fh - fl).max_element();
        }
        extent /= kept.len() as f64;
        let size = (hi - lo).max(DVec3::splat(1e-9));
        // Cells about the size of a face, at most MAX_CELLS of them.
        let mut cell = extent.max(size.max_element() * 1e-6);
        let count = |cell: f64| size.to_array().map(|s| (s / cell).floor() as usize + 1);
        while count(cell).iter().product::<usize>() > MAX_CELLS {
            cell *= 1.25;
        }
        let dims = count(cell);
        let key = |p: DVec3| -> [usize; 3] {
            let q = (p - lo) / cell;
            [
                (q.x.floor().max(0.0) as usize).min(dims[0] - 1),
                (q.y.floor().max(0.0) as usize).min(dims[1] - 1),
                (q.z.floor().max(0.0) as usize).min(dims[2] - 1),
            ]
        };
        let at = |k: [usize; 3]| (k[0] * dims[1] + k[1]) * dims[2] + k[2];
        let ncell = dims.iter().product::<usize>();
        let ranges: Vec<([usize; 3], [usize; 3])> = kept
            .iter()
            .map(|&f| {
                let [a, b, c] = mesh.corners(f as usize);
                (key(a.min(b).min(c)), key(a.max(b).max(c)))
            })
            .collect();
        let mut start = vec![0u32; ncell + 1];
        for (l, h) in &ranges {
            for x in l[0]..=h[0] {
                for y in l[1]..=h[1] {
                    for z in l[2]..=h[2] {
                        start[at([x, y, z]) + 1] += 1;
                    }
                }
            }
        }
        for i in 0..ncell {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut faces = vec![0u32; start[ncell] as usize];
        for (&f, (l, h)) in kept.iter().zip(&ranges) {
            for x in l[0]..=h[0] {
                for y in l[1]..=h[1] {
                    for z in l[2]..=h[2] {
                        let i = at([x, y, z]);
                        faces[fill[i] as usize] = f;
                        fill[i] += 1;
                    }
                }
            }
        }
        Some(FaceGrid {
            mesh,
            lo,
            cell,
            dims,
            start,
            faces,
        })
    }

    /// The nearest indexed face to `p` and its distance, mm (the lowest face
    /// index among equally near ones).
    pub fn nearest(&self, p: DVec3) -> (f64, u32) {
        // (∞, u32::MAX) only when no distance is below ∞ (NaN coordinates).
        self.nearest_within(p, f64::INFINITY)
            .unwrap_or((f64::INFINITY, u32::MAX))
    }

    /// The nearest indexed face to `p` if one lies closer than `max_mm`
    /// (the lowest face index among equally near ones): like
    /// [`FaceGrid::nearest`], but the search stops at that distance, so a
    /// point far from every face costs no more than one near them.
    pub fn nearest_within(&self, p: DVec3, max_mm: f64) -> Option<(f64, u32)> {
        let hi = self.lo
            + DVec3::new(
                self.dims[0] as f64,
                self.dims[1] as f64,
                self.dims[2] as f64,
            ) * self.cell;
        // A point outside the grid: every cell is at least as far from p as
        // from its projection q onto the grid's box (projection onto a convex
        // set does not increase distances to points of the set).
        let q = p.clamp(self.lo, hi);
        if p.distance(q) >= max_mm {
            return None;
        }
        let rel = (q - self.lo) / self.cell;
        let k0 = [0, 1, 2].map(|i| (rel[i].floor().max(0.0) as usize).min(self.dims[i] - 1));
        let mut best = (f64::INFINITY, u32::MAX);
        let max_r = *self.dims.iter().max().unwrap();
        for r in 0..=max_r {
            self.visit_shell(p, k0, r, &mut best);
            // Cells at Chebyshev distance ≥ r + 1 from k0 are at least r
            // cells from q.
            if best.0 <= r as f64 * self.cell || r as f64 * self.cell >= max_mm {
                break;
            }
        }
        (best.0 < max_mm).then_some(best)
    }

    /// Test the faces of the cells at Chebyshev distance exactly `r` from `k0`.
    fn visit_shell(&self, p: DVec3, k0: [usize; 3], r: usize, best: &mut (f64, u32)) {
        let r = r as i64;
        let d = self.dims.map(|x| x as i64);
        let k = k0.map(|x| x as i64);
        for x in (k[0] - r).max(0)..=(k[0] + r).min(d[0] - 1) {
            let on_x = (x - k[0]).abs() == r;
            for y in (k[1] - r).max(0)..=(k[1] + r).min(d[1] - 1) {
                let on_y = on_x || (y - k[1]).abs() == r;
                if on_y {
                    for z in (k[2] - r).max(0)..=(k[2] + r).min(d[2] - 1) {
                        self.visit_cell(p, [x, y, z], best);
                    }
                } else {
                    // Inside the shell's x and y range (so r > 0): its two z faces.
                    for z in [k[2] - r, k[2] + r] {
                        if (0..d[2]).contains(&z) {
                            self.visit_cell(p, [x, y, z], best);
                        }
                    }
                }
            }
        }
    }

    fn visit_cell(&self, p: DVec3, c: [i64; 3], best: &mut (f64, u32)) {
        let i = ((c[0] as usize * self.dims[1]) + c[1] as usize) * self.dims[2] + c[2] as usize;
        for &f in &self.faces[self.start[i] as usize..self.start[i + 1] as usize] {
            let [a, b, cc] = self.mesh.corners(f as usize);
            let d = point_triangle_distance(p, a, b, cc);
            if d < best.0 || (d == best.0 && f < best.1) {
                *best = (d, f);
            }
        }
    }
}

/// Points spread over the faces `f` of `mesh` with `keep(f)`, about
/// `spacing` mm apart: each face is split into k × k similar triangles
/// (k = ⌈longest edge / spacing⌉) and each small triangle gives its
/// centroid. Deterministic; every face gives at least one point. Returns
/// the points and the face each came from.
pub fn sample_faces(
    mesh: &Mesh,
    keep: impl Fn(usize) -> bool,
    spacing: f64,
) -> (Vec<DVec3>, Vec<u32>) {
    let (mut pts, mut from) = (Vec::new(), Vec::new());
    for f in 0..mesh.triangles.len() {
        if !keep(f) {
            continue;
        }
        sample_face(mesh, f, spacing, |p| {
            pts.push(p);
            from.push(f as u32);
        });
    }
    (pts, from)
}

/// The points [`sample_faces`] gives on face `f` of `mesh` at `spacing`
/// (mm), in its order, handed to `emit` one by one.
#[inline]
pub(crate) fn sample_face(mesh: &Mesh, f: usize, spacing: f64, mut emit: impl FnMut(DVec3)) {
    let [a, b, c] = mesh.corners(f);
    let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
    let k = ((longest / spacing).ceil() as usize).clamp(1, 64);
    let kf = k as f64;
    // Sub-triangle (i, j): corners at lattice points; upward and downward ones.
    let lattice = |i: usize, j: usize| a + (b - a) * (i as f64 / kf) + (c - a) * (j as f64 / kf);
    for i in 0..k {
        for j in 0..k - i {
            emit((lattice(i, j) + lattice(i + 1, j) + lattice(i, j + 1)) / 3.0);
            if i + j + 1 < k {
                emit((lattice(i + 1, j) + lattice(i, j + 1) + lattice(i + 1, j + 1)) / 3.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::octahedron;

    fn brute(mesh: &Mesh, p: DVec3) -> (f64, u32) {
        let mut best = (f64::INFINITY, u32::MAX);
        for f in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(f);
            let d = point_triangle_distance(p, a, b, c);
            if d < best.0 {
                best = (d, f as u32);
            }
        }
        best
    }

    #[test]
    fn grid_nearest_is_the_brute_force_answer_near_and_far() {
        let mesh = octahedron(6);
        let grid = FaceGrid::new(&mesh, |_| true).unwrap();
        // Points on a lattice through, around and far outside the solid.
        for i in 0..9 {
            for j in 0..9 {
                for k in 0..9 {
                    let p = DVec3::new(
                        -60.0 + 15.0 * i as f64,
                        -45.0 + 11.3 * j as f64,
                        -90.0 + 22.7 * k as f64,
                    );
                    let (d, f) = grid.nearest(p);
                    let (bd, bf) = brute(&mesh, p);
                    assert_eq!(d, bd, "{p}");
                    assert_eq!(f, bf, "{p}");
                }
            }
        }
    }

    #[test]
    fn grid_nearest_within_is_the_brute_force_answer_or_none_beyond() {
        let mesh = octahedron(6);
        let grid = FaceGrid::new(&mesh, |_| true).unwrap();
        let mut found = [0usize; 2];
        for i in 0..13 {
            for j in 0..13 {
                for k in 0..13 {
                    let p = DVec3::new(
                        -30.0 + 5.1 * i as f64,
                        -20.0 + 3.7 * j as f64,
                        -40.0 + 7.3 * k as f64,
                    );
                    let (bd, bf) = brute(&mesh, p);
                    for max in [0.5, 2.0, 7.5] {
                        let got = grid.nearest_within(p, max);
                        if bd < max {
                            assert_eq!(got, Some((bd, bf)), "{p} within {max}");
                            found[0] += 1;
                        } else {
                            assert_eq!(got, None, "{p} within {max}: nearest {bd}");
                            found[1] += 1;
                        }
                    }
                }
            }
        }
        // Both answers were exercised.
        assert!(found[0] > 50 && found[1] > 50, "{found:?}");
    }

    #[test]
    fn point_triangle_distance_analytic_cases() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X * 2.0, DVec3::Y * 2.0);
        // Above the interior, beyond a vertex, beside an edge, in the plane.
        assert_eq!(
            point_triangle_distance(DVec3::new(0.5, 0.5, 3.0), a, b, c),
            3.0
        );
        assert_eq!(
            point_triangle_distance(DVec3::new(-3.0, -4.0, 0.0), a, b, c),
            5.0
        );
        assert_eq!(
            point_triangle_distance(DVec3::new(1.0, -2.0, 0.0), a, b, c),
            2.0
        );
        let d = point_triangle_distance(DVec3::new(2.0, 2.0, 0.0), a, b, c);
        assert!((d - 2f64.sqrt()).abs() < 1e-12, "{d}");
    }

    #[test]
    fn samples_cover_every_face_evenly() {
        let mesh = octahedron(2);
        let (pts, from) = sample_faces(&mesh, |_| true, 1.0);
        assert_eq!(pts.len(), from.len());
        for f in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(f);
            let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
            let k = (longest / 1.0).ceil() as usize;
            let mine: Vec<DVec3> = pts
                .iter()
                .zip(&from)
                .filter(|(_, g)| **g as usize == f)
                .map(|(p, _)| *p)
                .collect();
            assert_eq!(mine.len(), k * k, "face {f}");
            // Every sample lies on its face.
            for p in &mine {
                assert!(point_triangle_distance(*p, a, b, c) < 1e-9);
            }
            // Their centroid is the face's centroid (equal-area sub-triangles).
            let centroid = mine.iter().copied().sum::<DVec3>() / mine.len() as f64;
            assert!(centroid.distance((a + b + c) / 3.0) < 1e-9);
        }
    }
}
