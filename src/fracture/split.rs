//! Re-triangulate one crossed mesh triangle with spade's constrained
//! Delaunay triangulation in the triangle's own plane.

use glam::{DVec2, DVec3};
use spade::handles::FixedFaceHandle;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

/// A point of the split: its global vertex id and its 2D position in the
/// triangle's plane.
pub(crate) struct SplitPoint {
    pub id: u32,
    pub pos: DVec2,
}

/// Embed triangle (a, b, c) in 2D with a at the origin and b on +x, keeping
/// its orientation (counter-clockwise in 2D).
pub(crate) fn embed(a: DVec3, b: DVec3, c: DVec3) -> [DVec2; 3] {
    let ab = b - a;
    let ac = c - a;
    let ex = ab.normalize();
    let n = ab.cross(ac);
    let ey = n.cross(ab).normalize();
    [
        DVec2::ZERO,
        DVec2::new(ab.length(), 0.0),
        DVec2::new(ac.dot(ex), ac.dot(ey)),
    ]
}

/// Triangulate the polygon bounded by `boundary` (indices into `points`,
/// counter-clockwise, a closed loop) with the `constraints` (index pairs)
/// inside it. Returns triangles of global ids, counter-clockwise, covering
/// exactly the inside of the boundary. `None` if points coincide or
/// constraints cross.
pub(crate) fn triangulate_polygon(
    points: &[SplitPoint],
    boundary: &[usize],
    constraints: &[[usize; 2]],
) -> Option<Vec<[u32; 3]>> {
    let local = triangulate_polygon_local(points, boundary, constraints)?;
    Some(local.into_iter().map(|t| t.map(|k| points[k].id)).collect())
}

/// As [`triangulate_polygon`], with triangles as indices into `points`.
pub(crate) fn triangulate_polygon_local(
    points: &[SplitPoint],
    boundary: &[usize],
    constraints: &[[usize; 2]],
) -> Option<Vec<[usize; 3]>> {
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::new();
    let mut handles = Vec::with_capacity(points.len());
    for p in points {
        let h = cdt.insert(Point2::new(p.pos.x, p.pos.y)).ok()?;
        handles.push(h);
    }
    if cdt.num_vertices() != points.len() || handles.iter().enumerate().any(|(k, h)| h.index() != k)
    {
        return None; // two points coincide
    }
    let mut add = |a: usize, b: usize| -> Option<()> {
        if a == b {
            return None;
        }
        if !cdt.can_add_constraint(handles[a], handles[b]) {
            return None;
        }
        cdt.add_constraint(handles[a], handles[b]);
        Some(())
    };
    for k in 0..boundary.len() {
        add(boundary[k], boundary[(k + 1) % boundary.len()])?;
    }
    for c in constraints {
        add(c[0], c[1])?;
    }
    // Flood from the outer face across non-constraint edges: what it reaches is outside.
    let n_faces = cdt.num_all_faces();
    let mut outside = vec![false; n_faces];
    let mut stack: Vec<FixedFaceHandle<spade::handles::InnerTag>> = Vec::new();
    for e in cdt.convex_hull() {
        if cdt.is_constraint_edge(e.as_undirected().fix()) {
            continue;
        }
        for f in [e.face(), e.rev().face()] {
            if let Some(inner) = f.as_inner() {
                if !outside[inner.fix().index()] {
                    outside[inner.fix().index()] = true;
                    stack.push(inner.fix());
                }
            }
        }
    }
    while let Some(f) = stack.pop() {
        for e in cdt.face(f).adjacent_edges() {
            if cdt.is_constraint_edge(e.as_undirected().fix()) {
                continue;
            }
            if let Some(nb) = e.rev().face().as_inner() {
                let i = nb.fix().index();
                if !outside[i] {
                    outside[i] = true;
                    stack.push(nb.fix());
                }
            }
        }
    }
    let index_of = |h: spade::handles::FixedVertexHandle| h.index();
    // handles[k].index() == k because points were inserted in order without duplicates.
    let mut out = Vec::new();
    for face in cdt.inner_faces() {
        if outside[face.fix().index()] {
            continue;
        }
        let v = face.vertices();
        out.push([
            index_of(v[0].fix()),
            index_of(v[1].fix()),
            index_of(v[2].fix()),
        ]);
    }
    Some(out)
}

/// The common case without a CDT: a convex polygon (a triangle with cut
/// points on its edges) split by one chord between two of its boundary
/// points, each side fan- or diagonal-triangulated. `None` when the case is
/// not that simple (then use [`triangulate_polygon`]).
pub(crate) fn split_by_chord(
    points: &[SplitPoint],
    boundary: &[usize],
    chord: [usize; 2],
) -> Option<Vec<[u32; 3]>> {
    let n = boundary.len();
    if n > 6 {
        return None;
    }
    let ia = boundary.iter().position(|&b| b == chord[0])?;
    let ib = boundary.iter().position(|&b| b == chord[1])?;
    let (lo, hi) = (ia.min(ib), ia.max(ib));
    if hi - lo < 2 || n - (hi - lo) < 2 {
        return None; // the chord runs along the boundary
    }
    let side_a: Vec<usize> = (lo..=hi).map(|i| boundary[i]).collect();
    let side_b: Vec<usize> = (hi..lo + n + 1).map(|i| boundary[i % n]).collect();
    let mut out = Vec::with_capacity(n);
    for poly in [side_a, side_b] {
        let tris: Vec<[usize; 3]> = match poly.len() {
            3 => vec![[poly[0], poly[1], poly[2]]],
            4 => {
                let q = |t: [usize; 3]| {
                    let [a, b, c] = t.map(|k| points[k].pos);
                    let (la, lb, lc) = ((b - c).length(), (c - a).length(), (a - b).length());
                    let area2 = (b - a).perp_dot(c - a);
                    if area2 <= 0.0 {
                        return -1.0;
                    }
                    // inradius / circumradius up to a constant
                    area2 * area2 / ((la + lb + lc) * la * lb * lc)
                };
                let d1 = [[poly[0], poly[1], poly[2]], [poly[0], poly[2], poly[3]]];
                let d2 = [[poly[1], poly[2], poly[3]], [poly[1], poly[3], poly[0]]];
                let m1 = q(d1[0]).min(q(d1[1]));
                let m2 = q(d2[0]).min(q(d2[1]));
                if m1 >= m2 { d1.to_vec() } else { d2.to_vec() }
            }
            _ => return None,
        };
        for t in tris {
            let [a, b, c] = t.map(|k| points[k].pos);
            if (b - a).perp_dot(c - a) <= 0.0 {
                return None; // collinear or folded: let the CDT decide
            }
            out.push(t.map(|k| points[k].id));
        }
    }
    Some(out)
}
