//! Cut insertion into one shell: the pattern's polylines of one layer are
//! inserted into the shell's triangles (subdivision: exact cut points on
//! triangle edges, each computed once per mesh edge), crossed triangles are
//! re-triangulated, and every face of the shell is labelled with its pattern
//! region by a flood fill that must agree with the pattern on both sides of
//! every cut.

use super::FractureError;
use super::split::{SplitPoint, embed, split_by_chord, triangulate_polygon};
use crate::mesh::Mesh;
use crate::pattern::{Layer, Pattern};
use glam::{DVec2, DVec3};
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

/// Chart coordinates (pattern units) of the vertices in the fracture zone.
pub(crate) struct Chart {
    /// x in turns, [0, 1), per vertex of the intact mesh; NaN outside the zone.
    pub x: Vec<f64>,
    /// y in units of R, per vertex of the intact mesh; NaN outside the zone.
    pub y: Vec<f64>,
}

/// The result of cutting one shell.
pub(crate) struct LayerCut {
    /// Faces of this shell's zone after cutting (global vertex ids) and their region.
    pub faces: Vec<([u32; 3], u32)>,
    /// For each pattern edge, the cut vertices along it in pattern order
    /// (for a closed loop the first vertex is repeated at the end).
    pub lines: Vec<Vec<u32>>,
    /// For each pattern edge, the region of the face that traverses the first
    /// cut segment `lines[e][0] → lines[e][1]` in its winding.
    pub forward_region: Vec<u32>,
    /// Quality (inradius/circumradius, 1 = equilateral) of the crossed faces before cutting.
    pub quality_before: Vec<f64>,
    /// Quality of the faces that replaced them.
    pub quality_after: Vec<f64>,
}

/// Normalised triangle quality: 2·inradius/circumradius (1 for equilateral, 0 for degenerate).
pub(crate) fn quality(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (la, lb, lc) = ((b - c).length(), (c - a).length(), (a - b).length());
    let s = 0.5 * (la + lb + lc);
    let area = (b - a).cross(c - a).length() * 0.5;
    if area <= 0.0 || s <= 0.0 {
        return 0.0;
    }
    let r_in = area / s;
    let r_circ = la * lb * lc / (4.0 * area);
    (2.0 * r_in / r_circ).clamp(0.0, 1.0)
}

fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    robust::orient2d(
        robust::Coord { x: a.x, y: a.y },
        robust::Coord { x: b.x, y: b.y },
        robust::Coord { x: c.x, y: c.y },
    )
}

/// Side of `p` relative to the directed mesh edge i→j, with ties broken the
/// same way for both faces of the edge: +1 left, −1 right.
fn side(ids: (u32, u32), pi: DVec2, pj: DVec2, p: DVec2) -> i32 {
    let (lo, hi, flip) = if ids.0 < ids.1 {
        (pi, pj, 1)
    } else {
        (pj, pi, -1)
    };
    let o = orient(lo, hi, p);
    flip * if o < 0.0 { -1 } else { 1 }
}

/// Zone faces bucketed by the cells of a grid over the chart (x wraps).
struct Grid {
    nx: usize,
    ny: usize,
    y0: f64,
    dy: f64,
    /// Cell c holds `faces[start[c]..start[c + 1]]` (zone-face indices).
    start: Vec<u32>,
    faces: Vec<u32>,
}

impl Grid {
    fn new(nx: usize, ny: usize, y0: f64, dy: f64, charts: &[[DVec2; 3]]) -> Grid {
        let mut g = Grid {
            nx,
            ny,
            y0,
            dy,
            start: Vec::new(),
            faces: Vec::new(),
        };
        let boxes: Vec<[f64; 4]> = charts
            .iter()
            .map(|c| {
                let (mut b0, mut b1) = (c[0], c[0]);
                for p in &c[1..] {
                    b0 = b0.min(*p);
                    b1 = b1.max(*p);
                }
                [b0.x, b1.x, b0.y, b1.y]
            })
            .collect();
        let mut start = vec![0u32; nx * ny + 1];
        for b in &boxes {
            for cell in g.cells_of(b[0], b[1], b[2], b[3]) {
                start[cell + 1] += 1;
            }
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut faces = vec![0; start[nx * ny] as usize];
        for (k, b) in boxes.iter().enumerate() {
            for cell in g.cells_of(b[0], b[1], b[2], b[3]) {
                faces[fill[cell] as usize] = k as u32;
                fill[cell] += 1;
            }
        }
        g.start = start;
        g.faces = faces;
        g
    }

    /// The zone faces whose box touches cell `c`.
    fn cell(&self, c: usize) -> &[u32] {
        &self.faces[self.start[c] as usize..self.start[c + 1] as usize]
    }

    fn cells_of(&self, xlo: f64, xhi: f64, ylo: f64, yhi: f64) -> impl Iterator<Item = usize> + '_ {
        let ix0 = (xlo * self.nx as f64).floor() as i64;
        let ix1 = (xhi * self.nx as f64).floor() as i64;
        let iy0 = (((ylo - self.y0) / self.dy).floor() as i64).clamp(0, self.ny as i64 - 1);
        let iy1 = (((yhi - self.y0) / self.dy).floor() as i64).clamp(0, self.ny as i64 - 1);
        let nx = self.nx as i64;
        let ix1 = ix1.min(ix0 + nx - 1);
        (iy0..=iy1).flat_map(move |iy| {
            (ix0..=ix1).map(move |ix| (iy as usize) * self.nx + ix.rem_euclid(nx) as usize)
        })
    }
}

/// Cut the faces `zf` (indices into `mesh.triangles`) of one shell's charted
/// fracture zone. Faces beyond the zone are the caller's: they belong to the
/// main fragment on their side.
#[allow(clippy::too_many_arguments)]
pub(crate) fn cut_layer(
    mesh: &Mesh,
    zf: &[usize],
    chart: &Chart,
    pattern: &Pattern,
    layer: Layer,
    positions: &mut Vec<DVec3>,
    threshold: f64,
) -> Result<LayerCut, FractureError> {
    let lname = match layer {
        Layer::Outer => "outer",
        Layer::Inner => "canal",
    };
    let reject = |m: String| FractureError::Rejected(format!("{lname} shell: {m}"));
    if zf.is_empty() {
        return Err(reject("no faces in the fracture zone".into()));
    }
    // Chart corners of each zone face, unwrapped relative to its first corner.
    let corner_chart = |f: usize| -> [DVec2; 3] {
        let t = mesh.triangles[f];
        let x0 = chart.x[t[0] as usize];
        t.map(|v| {
            let x = chart.x[v as usize];
            DVec2::new(x + (x0 - x).round(), chart.y[v as usize])
        })
    };
    let charts: Vec<[DVec2; 3]> = zf.iter().map(|&f| corner_chart(f)).collect();
    // Orientation of the chart relative to the mesh winding; must be uniform.
    let mut pos_n = 0usize;
    let mut neg_n = 0usize;
    for c in &charts {
        let o = orient(c[0], c[1], c[2]);
        if o > 0.0 {
            pos_n += 1;
        } else if o < 0.0 {
            neg_n += 1;
        }
    }
    let sigma: i32 = if pos_n >= neg_n { 1 } else { -1 };
    if pos_n.min(neg_n) > 0 {
        return Err(reject(format!(
            "the mesh folds in the (φ, v) chart of the fracture zone ({} of {} faces inverted)",
            pos_n.min(neg_n),
            charts.len()
        )));
    }

    // Bucket zone faces in a grid over the chart.
    let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in &charts {
        for p in c {
            ylo = ylo.min(p.y);
            yhi = yhi.max(p.y);
        }
    }
    let n = charts.len();
    let aspect = (yhi - ylo).max(1e-9);
    let nx = ((n as f64 / aspect).sqrt().ceil() as usize).clamp(1, 4096);
    let ny = ((n as f64 * aspect).sqrt().ceil() as usize).clamp(1, 4096);
    let ztris: Vec<[u32; 3]> = zf.iter().map(|&f| mesh.triangles[f]).collect();
    let grid = Grid::new(nx, ny, ylo, aspect / ny as f64 * (1.0 + 1e-12), &charts);
    let vertex_faces = VertexFaces::new(&ztris, mesh.positions.len());
    let locate = |p: DVec2| -> Option<u32> {
        let x = crate::pattern::wrap01(p.x);
        for cell in grid.cells_of(x, x, p.y, p.y) {
            for &k in grid.cell(cell) {
                let t = ztris[k as usize];
                let c = charts[k as usize];
                let shift = (x - c[0].x).round();
                let q = DVec2::new(x - shift, p.y);
                let inside = (0..3).all(|i| {
                    let j = (i + 1) % 3;
                    sigma * side((t[i], t[j]), c[i], c[j], q) > 0
                });
                if inside {
                    return Some(k);
                }
            }
        }
        None
    };

    // Per zone face: crossing points on its edges (by edge key) and interior points.
    let mut crossings: HashMap<(u32, u32), Vec<(f64, u32)>> = HashMap::default(); // t along lo→hi, vid
    let mut interior: HashMap<u32, Vec<(u32, [f64; 3])>> = HashMap::default(); // zone face → (vid, bary)
    let mut constraints: HashMap<u32, Vec<[u32; 2]>> = HashMap::default(); // zone face → segments
    let mut lines = Vec::with_capacity(pattern.edges.len());
    let mut forward_region = Vec::with_capacity(pattern.edges.len());
    let mut node_vid: HashMap<u32, u32> = HashMap::default();
    let mut sides: Vec<(u32, u32, u32, u32)> = Vec::new(); // (a, b, left, right) per cut segment
    let mut used_vertices: HashSet<u32> = HashSet::default();

    let mut candidates: Vec<(u32, u32)> = Vec::new();
    for (ei, e) in pattern.edges.iter().enumerate() {
        let line = e.line(layer);
        let closed = e.start.is_none();
        // 1. The cut line as located events, before any vertex is created.
        let mut protos: Vec<Proto> = Vec::new();
        let last = if closed { line.len() - 1 } else { line.len() };
        for i in 0..last {
            let p = DVec2::new(line[i][0], line[i][1]);
            let k = locate(p).ok_or_else(|| {
                reject(format!(
                    "pattern edge {ei} point {i} lies outside the charted fracture zone"
                ))
            })?;
            let node = if i == 0 {
                e.start
            } else if i == line.len() - 1 {
                e.end
            } else {
                None
            };
            let c = charts[k as usize];
            let shift = (crate::pattern::wrap01(p.x) - c[0].x).round();
            let q = DVec2::new(crate::pattern::wrap01(p.x) - shift, p.y);
            let area = orient(c[0], c[1], c[2]);
            let bary = [
                orient(c[1], c[2], q) / area,
                orient(c[2], c[0], q) / area,
                orient(c[0], c[1], q) / area,
            ];
            protos.push(Proto::Point { zf: k, bary, node });
            let Some(q) = line.get(i + 1).map(|q| DVec2::new(q[0], q[1])) else {
                break;
            };
            // Crossings of segment p→q with mesh edges of the faces its box touches.
            let (xl, xh) = (p.x.min(q.x), p.x.max(q.x));
            let base = xl.floor();
            let mut hits: Vec<(f64, (u32, u32), f64)> = Vec::new(); // (τ along p→q, edge, t along lo→hi)
            // The mesh edges of the faces in the segment's box, each once.
            let (sy0, sy1) = (p.y.min(q.y), p.y.max(q.y));
            candidates.clear();
            for cell in grid.cells_of(xl - base, xh - base, sy0, sy1) {
                for &k in grid.cell(cell) {
                    let t = ztris[k as usize];
                    for j in 0..3 {
                        let (a, b) = (t[j], t[(j + 1) % 3]);
                        candidates.push((a.min(b), a.max(b)));
                    }
                }
            }
            candidates.sort_unstable();
            candidates.dedup();
            for &key in candidates.iter() {
                let (ya, yb) = (chart.y[key.0 as usize], chart.y[key.1 as usize]);
                if ya.max(yb) < sy0 || ya.min(yb) > sy1 {
                    continue; // strictly above or below the segment: no crossing
                }
                let pa = DVec2::new(chart.x[key.0 as usize], ya);
                let xb = chart.x[key.1 as usize];
                let pb = DVec2::new(xb + (pa.x - xb).round(), yb);
                let s0 = (pa.x - p.x).round();
                for s in [s0 - 1.0, s0, s0 + 1.0] {
                    let (pp, qq) = (DVec2::new(p.x + s, p.y), DVec2::new(q.x + s, q.y));
                    let o1 = orient(pp, qq, pa);
                    let o2 = orient(pp, qq, pb);
                    if (o1 >= 0.0) == (o2 >= 0.0) {
                        continue;
                    }
                    let o3 = orient(pa, pb, pp);
                    let o4 = orient(pa, pb, qq);
                    if (o3 >= 0.0) == (o4 >= 0.0) {
                        continue;
                    }
                    hits.push((o3 / (o3 - o4), key, o1 / (o1 - o2)));
                }
            }
            hits.sort_by(|a, b| a.0.total_cmp(&b.0));
            protos.extend(
                hits.into_iter()
                    .map(|(_, edge, te)| Proto::Cross { edge, te }),
            );
        }
        if closed {
            let first = protos[0];
            protos.push(first);
        }
        // 2. Snap (approximation / hybrid) where it keeps a valid chain; pin
        //    the points around an invalid link and retry; else subdivide.
        let mut chain = protos.clone();
        if threshold > 0.0 {
            let mut pinned = HashSet::default();
            for _ in 0..64 {
                let snapped = snap(
                    &protos,
                    threshold,
                    &mesh.triangles,
                    &zf,
                    &used_vertices,
                    &pinned,
                );
                let items: Vec<Proto> = snapped.iter().map(|x| x.0).collect();
                match first_bad_link(&items, &vertex_faces) {
                    None => {
                        chain = items;
                        break;
                    }
                    Some(k) => {
                        let (a, b) = (snapped[k].1, snapped[k + 1].1);
                        for i in a.saturating_sub(1)..=(b + 1).min(protos.len() - 1) {
                            pinned.insert(i);
                        }
                    }
                }
            }
        }
        let Some(links) = chain_faces(&chain, &vertex_faces) else {
            return Err(reject(format!(
                "pattern edge {ei}: consecutive cut points do not share a face: degenerate geometry or the line leaves the zone"
            )));
        };
        // 3. Create the cut vertices.
        let mut vids: Vec<u32> = Vec::with_capacity(chain.len());
        for (n, pr) in chain.iter().enumerate() {
            if closed && n == chain.len() - 1 {
                vids.push(vids[0]);
                continue;
            }
            let vid = match *pr {
                Proto::Vertex { w } => w,
                Proto::Cross { edge, te } => {
                    let vid = positions.len() as u32;
                    positions.push(positions[edge.0 as usize].lerp(positions[edge.1 as usize], te));
                    crossings.entry(edge).or_default().push((te, vid));
                    vid
                }
                Proto::Point { zf: k, bary, node } => {
                    if let Some(&vid) = node.and_then(|nd| node_vid.get(&nd)) {
                        vid
                    } else {
                        let [a, b, c] = mesh.corners(zf[k as usize]);
                        let vid = positions.len() as u32;
                        positions.push(a * bary[0] + b * bary[1] + c * bary[2]);
                        interior.entry(k).or_default().push((vid, bary));
                        if let Some(nd) = node {
                            node_vid.insert(nd, vid);
                        }
                        vid
                    }
                }
            };
            if let Proto::Vertex { w } = *pr {
                used_vertices.insert(w);
            }
            vids.push(vid);
        }
        for (n, link) in links.iter().enumerate() {
            let (a, b) = (vids[n], vids[n + 1]);
            if a == b {
                return Err(reject(format!("pattern edge {ei}: repeated cut point")));
            }
            if let Some(face) = link {
                constraints.entry(*face).or_default().push([a, b]);
            }
            sides.push((a, b, e.left, e.right));
        }
        lines.push(vids);
        forward_region.push(u32::MAX);
    }

    // Split every zone face that the cut touches.
    let mut touched = vec![false; zf.len()];
    for &k in constraints.keys().chain(interior.keys()) {
        touched[k as usize] = true;
    }
    for edge in crossings.keys() {
        for k in vertex_faces.of_edge(edge.0, edge.1) {
            touched[k as usize] = true;
        }
    }
    let mut out_faces: Vec<[u32; 3]> = Vec::with_capacity(zf.len() + 4 * constraints.len());
    let mut quality_before = Vec::new();
    let mut quality_after = Vec::new();
    for (k, &f) in zf.iter().enumerate() {
        let t = ztris[k];
        let k = k as u32;
        if !touched[k as usize] {
            out_faces.push(t);
            continue;
        }
        let [a, b, c] = mesh.corners(f);
        quality_before.push(quality(a, b, c));
        let e2 = embed(a, b, c);
        let mut pts: Vec<SplitPoint> = Vec::new();
        let mut boundary = Vec::new();
        let mut local: HashMap<u32, usize> = HashMap::default();
        for i in 0..3 {
            let j = (i + 1) % 3;
            local.insert(t[i], pts.len());
            boundary.push(pts.len());
            pts.push(SplitPoint {
                id: t[i],
                pos: e2[i],
            });
            let key = (t[i].min(t[j]), t[i].max(t[j]));
            if let Some(list) = crossings.get(&key) {
                let mut along: Vec<(f64, u32)> = list
                    .iter()
                    .map(|&(te, vid)| (if t[i] == key.0 { te } else { 1.0 - te }, vid))
                    .collect();
                along.sort_by(|x, y| x.0.total_cmp(&y.0));
                for (s, vid) in along {
                    local.insert(vid, pts.len());
                    boundary.push(pts.len());
                    pts.push(SplitPoint {
                        id: vid,
                        pos: e2[i].lerp(e2[j], s),
                    });
                }
            }
        }
        if let Some(list) = interior.get(&k) {
            for &(vid, bary) in list {
                local.insert(vid, pts.len());
                pts.push(SplitPoint {
                    id: vid,
                    pos: e2[0] * bary[0] + e2[1] * bary[1] + e2[2] * bary[2],
                });
            }
        }
        let cons: Vec<[usize; 2]> = constraints
            .get(&k)
            .map(|v| v.iter().map(|s| [local[&s[0]], local[&s[1]]]).collect())
            .unwrap_or_default();
        let simple = if cons.len() == 1 && pts.len() == boundary.len() {
            split_by_chord(&pts, &boundary, cons[0])
        } else {
            None
        };
        let tris = simple
            .or_else(|| triangulate_polygon(&pts, &boundary, &cons))
            .ok_or_else(|| {
                reject(format!(
                    "cannot re-triangulate face {f}: cut points coincide or cross"
                ))
            })?;
        let area0 = (b - a).cross(c - a).length();
        let area1: f64 = tris
            .iter()
            .map(|t| {
                (positions[t[1] as usize] - positions[t[0] as usize])
                    .cross(positions[t[2] as usize] - positions[t[0] as usize])
                    .length()
            })
            .sum();
        if (area1 - area0).abs() > 1e-6 * area0.max(1e-12) {
            return Err(reject(format!(
                "re-triangulation of face {f} does not cover it (area {area1} vs {area0})"
            )));
        }
        for st in tris {
            quality_after.push(quality(
                positions[st[0] as usize],
                positions[st[1] as usize],
                positions[st[2] as usize],
            ));
            out_faces.push(st);
        }
    }

    // Flood fill the zone faces across uncut edges.
    let mut is_cut: HashMap<(u32, u32), (u32, u32)> =
        HashMap::with_capacity_and_hasher(sides.len(), Default::default());
    let mut on_cut = vec![false; positions.len()];
    for &(a, b, l, r) in &sides {
        is_cut.insert((a, b), (l, r));
        on_cut[a as usize] = true;
        on_cut[b as usize] = true;
    }
    let mut parent: Vec<usize> = (0..out_faces.len()).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let edges = EdgeUses::new(&out_faces, positions.len());
    // Region requirements per face: (face index, region).
    let mut wants: Vec<(usize, u32)> = Vec::new();
    let mut result = Ok(());
    edges.for_each(|key, uses| {
        let cut = if on_cut[key.0 as usize] && on_cut[key.1 as usize] {
            is_cut
                .get(&key)
                .map(|&(l, r)| (key.0, l, r))
                .or_else(|| is_cut.get(&(key.1, key.0)).map(|&(l, r)| (key.1, l, r)))
        } else {
            None
        };
        match (cut, uses.len()) {
            (Some((from, l, r)), 2) => {
                for &(zi, lo_to_hi) in uses {
                    // Does this face traverse the cut in the pattern direction (from → other)?
                    let forward = (from == key.0) == lo_to_hi;
                    let left_side = (sigma > 0) == forward;
                    wants.push((zi as usize, if left_side { l } else { r }));
                }
            }
            (None, 2) => {
                let (a, b) = (
                    find(&mut parent, uses[0].0 as usize),
                    find(&mut parent, uses[1].0 as usize),
                );
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
            (None, 1) => {
                // Zone border: the face beyond is outside the pattern's y range.
                let y = 0.5 * (chart.y[key.0 as usize] + chart.y[key.1 as usize]);
                wants.push((uses[0].0 as usize, if y < 0.0 { 0 } else { 1 }));
            }
            (Some(_), m) => {
                result = result
                    .clone()
                    .and(Err(format!("a cut edge is used by {m} faces")));
            }
            (None, m) => {
                result = result.clone().and(Err(format!(
                    "a mesh edge {key:?} in the fracture zone is used by {m} faces: not manifold"
                )));
            }
        }
    });
    result.map_err(reject)?;
    let mut comp_region = vec![u32::MAX; out_faces.len()];
    for &(zi, r) in &wants {
        let root = find(&mut parent, zi);
        let r0 = comp_region[root];
        if r0 != u32::MAX && r0 != r {
            return Err(reject(format!(
                "a flood-fill component meets pattern regions {r0} and {r}: the cut does not separate them"
            )));
        }
        comp_region[root] = r;
    }
    let mut region_of_out = vec![u32::MAX; out_faces.len()];
    for (oi, t) in out_faces.iter().enumerate() {
        let root = find(&mut parent, oi);
        if comp_region[root] == u32::MAX {
            // An island touching no cut and no border: place it by its first vertex's chart.
            let v = t[0] as usize;
            let (x, y) = if v < chart.x.len() {
                (chart.x[v], chart.y[v])
            } else {
                (f64::NAN, f64::NAN)
            };
            if !x.is_finite() {
                return Err(reject(
                    "an isolated island of faces in the zone cannot be placed".into(),
                ));
            }
            comp_region[root] = pattern.region_at(layer, x, y);
        }
        region_of_out[oi] = comp_region[root];
    }
    let mut out = Vec::with_capacity(out_faces.len());
    // The main fragments also own every face beyond the zone.
    let mut present = vec![false; pattern.regions.len()];
    present[0] = true;
    present[1] = true;
    for (oi, t) in out_faces.iter().enumerate() {
        let r = region_of_out[oi];
        out.push((*t, r));
        present[r as usize] = true;
    }
    if let Some(r) = present.iter().position(|p| !p) {
        return Err(reject(format!(
            "pattern region {r} ({}) has no triangles after cutting",
            pattern.regions[r].role.name()
        )));
    }
    // Band orientation reference: which region's face runs along the first cut segment forwards.
    for (ei, vids) in lines.iter().enumerate() {
        let (a, b) = (vids[0], vids[1]);
        let mut found = None;
        for (zi, lo_to_hi) in edges.uses(a, b) {
            if (a < b) == lo_to_hi {
                found = Some(region_of_out[zi as usize]);
            }
        }
        forward_region[ei] = found.ok_or_else(|| {
            reject(format!(
                "pattern edge {ei}: no face runs along its first cut segment"
            ))
        })?;
    }
    Ok(LayerCut {
        faces: out,
        lines,
        forward_region,
        quality_before,
        quality_after,
    })
}

/// A cut point before its vertex exists.
#[derive(Clone, Copy, Debug)]
enum Proto {
    /// A pattern vertex inside zone face `zf`, with barycentric coordinates; `node` when it is a junction.
    Point {
        zf: u32,
        bary: [f64; 3],
        node: Option<u32>,
    },
    /// A crossing of mesh edge `edge` (lo, hi) at `te` along lo→hi.
    Cross { edge: (u32, u32), te: f64 },
    /// An existing mesh vertex the cut was snapped to.
    Vertex { w: u32 },
}

/// Snap crossings within `threshold` (a fraction of the edge length) of an
/// edge end, and pattern points as close to a corner, onto that mesh vertex;
/// junctions and vertices already on a cut are never snapped. Crossings of
/// edges at a snapped vertex next to it are absorbed.
fn snap(
    protos: &[Proto],
    threshold: f64,
    tris: &[[u32; 3]],
    zf: &[usize],
    used: &HashSet<u32>,
    pinned: &HashSet<usize>,
) -> Vec<(Proto, usize)> {
    let mut out: Vec<(Proto, usize)> = Vec::with_capacity(protos.len());
    let mut mine: HashSet<u32> = HashSet::default();
    let incident = |p: &Proto, w: u32| match *p {
        Proto::Cross { edge, .. } => edge.0 == w || edge.1 == w,
        _ => false,
    };
    for (n, p) in protos.iter().enumerate() {
        let last = n == protos.len() - 1;
        if pinned.contains(&n) {
            out.push((*p, n));
            continue;
        }
        let cand = match *p {
            Proto::Cross { edge, te } if te < threshold => Some(edge.0),
            Proto::Cross { edge, te } if te > 1.0 - threshold => Some(edge.1),
            Proto::Point {
                zf: k,
                bary,
                node: None,
            } if !last && n > 0 => {
                let (i, b) = bary.iter().enumerate().fold((0, f64::MIN), |acc, (i, &b)| {
                    if b > acc.1 { (i, b) } else { acc }
                });
                if b <= 1.0 - threshold && bary.iter().any(|&x| x < threshold) {
                    // Close to an edge but not a corner: drop the point, the
                    // cut runs straight between its neighbours in this face.
                    continue;
                }
                (b > 1.0 - threshold).then(|| tris[zf[k as usize]][i])
            }
            _ => None,
        };
        let prev_is = |w: u32, out: &[(Proto, usize)]| matches!(out.last(), Some((Proto::Vertex { w: v }, _)) if *v == w);
        match cand {
            Some(w) if !used.contains(&w) && (!mine.contains(&w) || prev_is(w, &out)) => {
                if prev_is(w, &out) {
                    continue; // the same vertex again
                }
                // Absorb crossings of edges at w just before it.
                while out
                    .last()
                    .is_some_and(|q| incident(&q.0, w) && !pinned.contains(&q.1))
                {
                    out.pop();
                }
                mine.insert(w);
                out.push((Proto::Vertex { w }, n));
            }
            _ => {
                if let Some((Proto::Vertex { w }, _)) = out.last() {
                    if incident(p, *w) {
                        continue; // absorbed by the vertex before it
                    }
                }
                out.push((*p, n));
            }
        }
    }
    out
}

/// The faces on each undirected edge, grouped by the edge's smaller vertex id
/// (dense ids: the zone's vertices, then the ones the cut created).
struct EdgeUses {
    /// Edges at lower vertex v: `uses[start[v]..start[v + 1]]`, sorted by the other vertex.
    start: Vec<u32>,
    /// (other vertex, face index, whether the face runs lo → hi along it).
    uses: Vec<(u32, u32, bool)>,
}

impl EdgeUses {
    fn new(tris: &[[u32; 3]], n_vertices: usize) -> EdgeUses {
        let mut start = vec![0u32; n_vertices + 1];
        for t in tris {
            for i in 0..3 {
                start[t[i].min(t[(i + 1) % 3]) as usize + 1] += 1;
            }
        }
        for v in 0..n_vertices {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut uses = vec![(0u32, 0u32, false); tris.len() * 3];
        for (k, t) in tris.iter().enumerate() {
            for i in 0..3 {
                let (a, b) = (t[i], t[(i + 1) % 3]);
                let lo = a.min(b) as usize;
                uses[fill[lo] as usize] = (a.max(b), k as u32, a < b);
                fill[lo] += 1;
            }
        }
        for v in 0..n_vertices {
            uses[start[v] as usize..start[v + 1] as usize].sort_unstable();
        }
        EdgeUses { start, uses }
    }

    /// Call `f((lo, hi), uses)` for every edge, with its (face, lo → hi) uses.
    fn for_each(&self, mut f: impl FnMut((u32, u32), &[(u32, bool)])) {
        let mut group: Vec<(u32, bool)> = Vec::with_capacity(4);
        for lo in 0..self.start.len() - 1 {
            let list = &self.uses[self.start[lo] as usize..self.start[lo + 1] as usize];
            let mut i = 0;
            while i < list.len() {
                let hi = list[i].0;
                group.clear();
                while i < list.len() && list[i].0 == hi {
                    group.push((list[i].1, list[i].2));
                    i += 1;
                }
                f((lo as u32, hi), &group);
            }
        }
    }

    /// The (face, lo → hi) uses of the edge (a, b).
    fn uses(&self, a: u32, b: u32) -> impl Iterator<Item = (u32, bool)> + '_ {
        let (lo, hi) = (a.min(b) as usize, a.max(b));
        self.uses[self.start[lo] as usize..self.start[lo + 1] as usize]
            .iter()
            .filter(move |u| u.0 == hi)
            .map(|u| (u.1, u.2))
    }
}

/// The zone faces around each vertex, over the dense zone-local vertex ids.
struct VertexFaces<'a> {
    tris: &'a [[u32; 3]],
    /// Vertex v's faces are `faces[start[v]..start[v + 1]]` (zone-face indices).
    start: Vec<u32>,
    faces: Vec<u32>,
}

impl<'a> VertexFaces<'a> {
    fn new(tris: &'a [[u32; 3]], n_vertices: usize) -> VertexFaces<'a> {
        let mut start = vec![0u32; n_vertices + 1];
        for t in tris {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for v in 0..n_vertices {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut faces = vec![0u32; tris.len() * 3];
        for (k, t) in tris.iter().enumerate() {
            for &v in t {
                faces[fill[v as usize] as usize] = k as u32;
                fill[v as usize] += 1;
            }
        }
        VertexFaces { tris, start, faces }
    }

    /// The zone faces at vertex `v` (none for a vertex created by the cut).
    fn of(&self, v: u32) -> &[u32] {
        let v = v as usize;
        if v + 1 >= self.start.len() {
            return &[];
        }
        &self.faces[self.start[v] as usize..self.start[v + 1] as usize]
    }

    /// The zone faces on the mesh edge (a, b).
    fn of_edge(&self, a: u32, b: u32) -> Vec<u32> {
        self.of(a)
            .iter()
            .copied()
            .filter(|&k| self.tris[k as usize].contains(&b))
            .collect()
    }
}

/// Index of the first consecutive pair that shares no face, if any.
fn first_bad_link(chain: &[Proto], faces: &VertexFaces) -> Option<usize> {
    (0..chain.len().saturating_sub(1)).find(|&k| chain_faces(&chain[k..k + 2], faces).is_none())
}

/// For each consecutive pair of cut points, the zone face holding the
/// segment between them, or `None` when the segment is an existing mesh edge.
/// `None` overall when some pair shares no face (an invalid chain).
fn chain_faces(chain: &[Proto], faces: &VertexFaces) -> Option<Vec<Option<u32>>> {
    let faces_of = |p: &Proto| -> Vec<u32> {
        match *p {
            Proto::Point { zf, .. } => vec![zf],
            Proto::Cross { edge, .. } => faces.of_edge(edge.0, edge.1),
            Proto::Vertex { w } => faces.of(w).to_vec(),
        }
    };
    let mut out = Vec::with_capacity(chain.len());
    for w in chain.windows(2) {
        if let (Proto::Vertex { w: a }, Proto::Vertex { w: b }) = (w[0], w[1]) {
            if a == b || faces.of_edge(a, b).len() != 2 {
                return None;
            }
            out.push(None);
            continue;
        }
        // A segment from a snapped vertex along one of its own edges is degenerate.
        for (v, o) in [(w[0], w[1]), (w[1], w[0])] {
            if let (Proto::Vertex { w: a }, Proto::Cross { edge, .. }) = (v, o) {
                if edge.0 == a || edge.1 == a {
                    return None;
                }
            }
        }
        let fa = faces_of(&w[0]);
        let fb = faces_of(&w[1]);
        let common: Vec<u32> = fa.iter().copied().filter(|f| fb.contains(f)).collect();
        if common.len() != 1 {
            return None;
        }
        out.push(Some(common[0]));
    }
    Some(out)
}
