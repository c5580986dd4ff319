//! The zero set of a field on a grid, as a triangle mesh: marching
//! tetrahedra over the Kuhn (Freudenthal) split of every cell into six
//! tetrahedra, evaluated only in a narrow band around the surface.
//!
//! Why tetrahedra: each tetrahedron has one way to cut its four corners'
//! signs, and neighbouring cells split their shared faces along the same
//! diagonal, so the output is closed and edge-manifold by construction
//! (marching cubes and surface nets need a rule for ambiguous faces, and
//! surface nets can join two sheets in one vertex). A crossing is placed on
//! its grid edge by linear interpolation refined by [`REFINE_STEPS`] of
//! regula falsi, clamped to 1 %..99 % of the edge, so no triangle has zero area.
//!
//! The band: the grid is split into blocks of [`BLOCK`]³ cells; a block is
//! evaluated when the field at its centre is within the block's
//! half-diagonal (the field a distance bound with a slope of at most about
//! 1, so no block the surface passes through is left out), and every block that
//! shares a face with a sign change of an evaluated block is evaluated too,
//! until none is left, so a surface that enters a block is always followed.
//! Blocks are independent (rayon) and the output is in block order: the
//! same bytes whatever the thread count.

use rayon::prelude::*;

/// Cells per block edge.
const BLOCK: usize = 4;

/// Regula falsi steps (Illinois) that refine each crossing after the
/// linear interpolation between its edge's ends.
const REFINE_STEPS: usize = 1;

/// A regular grid: `origin` + `cell` × (i, j, k) for i in 0..=dims[0] and so on, mm.
#[derive(Clone, Copy, Debug)]
pub(super) struct Grid {
    /// The corner of vertex (0, 0, 0).
    pub origin: [f64; 3],
    /// Cell edge, mm.
    pub cell: f64,
    /// Cells along each axis.
    pub dims: [usize; 3],
}

impl Grid {
    /// The position of grid vertex (i, j, k) plus `t` of the way along `dir`
    /// (a 0/1 offset per axis). Every caller computes a shared point the same way.
    #[inline]
    fn point(&self, v: [usize; 3], dir: [usize; 3], t: f64) -> [f64; 3] {
        std::array::from_fn(|a| self.origin[a] + self.cell * (v[a] as f64 + t * dir[a] as f64))
    }

    /// The grid vertex (i, j, k) as a number.
    #[inline]
    fn linear(&self, v: [usize; 3]) -> u64 {
        let n = [
            self.dims[0] as u64 + 1,
            self.dims[1] as u64 + 1,
            self.dims[2] as u64 + 1,
        ];
        (v[0] as u64 * n[1] + v[1] as u64) * n[2] + v[2] as u64
    }
}

/// An extracted surface: `positions` (grid coordinates, mm) and
/// `triangles`, oriented with the field's negative side inside.
#[derive(Clone, Debug, Default)]
pub(super) struct Surface {
    /// Vertex positions (on grid edges), in the grid's coordinates.
    pub positions: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise seen from the positive side.
    pub triangles: Vec<[u32; 3]>,
    /// Evaluations of the field (what the narrow band saves), for tests.
    #[cfg_attr(not(test), allow(dead_code))]
    pub evaluations: usize,
}

/// Corner bit masks: bit 0 = +i, bit 1 = +j, bit 2 = +k.
fn offset(mask: u8) -> [usize; 3] {
    [
        (mask & 1) as usize,
        ((mask >> 1) & 1) as usize,
        ((mask >> 2) & 1) as usize,
    ]
}

/// The six tetrahedra of a cell, corner masks, each positively oriented:
/// 000 → e_a → e_a + e_b → 111 for the six axis orders (a, b, c), with
/// the middle two corners swapped for the odd orders.
const TETS: [[u8; 4]; 6] = [
    [0, 1, 3, 7], // u, a, b (even)
    [0, 4, 5, 7], // b, u, a (even)
    [0, 2, 6, 7], // a, b, u (even)
    [0, 5, 1, 7], // u, b, a (odd: 1 and 5 swapped)
    [0, 3, 2, 7], // a, u, b (odd)
    [0, 6, 4, 7], // b, a, u (odd)
];

/// For a positively oriented tetrahedron, the other three corners of each
/// corner `l` in the order that makes (l, a, b, c) an even permutation: the
/// triangle through the edges l–a, l–b, l–c then faces away from `l`.
const LONE: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [3, 0, 1], [2, 1, 0]];

/// For each pair of corners (p, q) of a positively oriented tetrahedron, an
/// even permutation (p, q, r, s): with p and q on the negative side the quad
/// p–r, p–s, q–s, q–r faces from {p, q} towards {r, s}.
const PAIRS: [[usize; 4]; 6] = [
    [0, 1, 2, 3],
    [0, 2, 3, 1],
    [0, 3, 1, 2],
    [1, 2, 0, 3],
    [1, 3, 2, 0],
    [2, 3, 0, 1],
];

/// What one block produced: crossing points keyed by grid edge, triangles
/// by those keys, and which of its six faces carry a sign change.
struct BlockOut {
    points: Vec<(u64, [f64; 3])>,
    tris: Vec<[u64; 3]>,
    /// −i, +i, −j, +j, −k, +k.
    faces: [bool; 6],
    evaluations: usize,
}

/// The field's values at the block's vertices, its triangles and crossings.
fn block(grid: &Grid, b: [usize; 3], f: &(dyn Fn([f64; 3]) -> f64 + Sync)) -> BlockOut {
    let lo = [b[0] * BLOCK, b[1] * BLOCK, b[2] * BLOCK];
    let hi: [usize; 3] = std::array::from_fn(|a| (lo[a] + BLOCK).min(grid.dims[a]));
    let n: [usize; 3] = std::array::from_fn(|a| hi[a] - lo[a] + 1);
    let at = |i: usize, j: usize, k: usize| (i * n[1] + j) * n[2] + k;
    let mut val = vec![0.0f64; n[0] * n[1] * n[2]];
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let p = grid.point([lo[0] + i, lo[1] + j, lo[2] + k], [0; 3], 0.0);
                val[at(i, j, k)] = f(p);
            }
        }
    }
    let inside = |x: f64| x < 0.0;
    let mut faces = [false; 6];
    for (a, side) in [(0usize, 0usize), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)] {
        let fixed = if side == 0 { 0 } else { n[a] - 1 };
        let (mut neg, mut pos) = (false, false);
        for x in 0..n[(a + 1) % 3] {
            for y in 0..n[(a + 2) % 3] {
                let mut ijk = [0; 3];
                ijk[a] = fixed;
                ijk[(a + 1) % 3] = x;
                ijk[(a + 2) % 3] = y;
                if inside(val[at(ijk[0], ijk[1], ijk[2])]) {
                    neg = true
                } else {
                    pos = true
                }
            }
        }
        faces[2 * a + side] = neg && pos;
    }
    // Crossed edges: (key, lower vertex, direction mask, values at both ends).
    let mut crossed: Vec<(u64, [usize; 3], u8, f64, f64)> = Vec::new();
    let mut tris = Vec::new();
    // The crossing on the edge from corner mask `m0` to `m1` (m0 ⊂ m1) of cell `c` (local).
    let mut cross = |c: [usize; 3], m0: u8, m1: u8, v0: f64, v1: f64| -> u64 {
        let o = offset(m0);
        let gv = [
            lo[0] + c[0] + o[0],
            lo[1] + c[1] + o[1],
            lo[2] + c[2] + o[2],
        ];
        let key = grid.linear(gv) * 8 + (m0 ^ m1) as u64;
        crossed.push((key, gv, m0 ^ m1, v0, v1));
        key
    };
    for i in 0..n[0] - 1 {
        for j in 0..n[1] - 1 {
            for k in 0..n[2] - 1 {
                let corner: [f64; 8] = std::array::from_fn(|m| {
                    let o = offset(m as u8);
                    val[at(i + o[0], j + o[1], k + o[2])]
                });
                let negs = corner.iter().filter(|x| inside(**x)).count();
                if negs == 0 || negs == 8 {
                    continue;
                }
                let c = [i, j, k];
                for tet in &TETS {
                    let v: [f64; 4] = std::array::from_fn(|q| corner[tet[q] as usize]);
                    let neg: [bool; 4] = std::array::from_fn(|q| inside(v[q]));
                    let count = neg.iter().filter(|x| **x).count();
                    // The edge between tetrahedron corners q and r (ordered by mask inclusion).
                    let mut e = |q: usize, r: usize| {
                        let (q, r) = if tet[q] & tet[r] == tet[q] {
                            (q, r)
                        } else {
                            (r, q)
                        };
                        cross(c, tet[q], tet[r], v[q], v[r])
                    };
                    match count {
                        1 | 3 => {
                            let lone_neg = count == 1;
                            let l = (0..4).find(|&q| neg[q] == lone_neg).unwrap();
                            let [a, b, d] = LONE[l];
                            let (ka, kb, kd) = (e(l, a), e(l, b), e(l, d));
                            // Faces away from l: right when l is inside.
                            tris.push(if lone_neg { [ka, kb, kd] } else { [ka, kd, kb] });
                        }
                        2 => {
                            // The pair of corners inside, (p, q, r, s) an even permutation.
                            let [p, q, r, s] =
                                *PAIRS.iter().find(|x| neg[x[0]] && neg[x[1]]).unwrap();
                            let quad = [e(p, r), e(p, s), e(q, s), e(q, r)];
                            tris.push([quad[0], quad[1], quad[2]]);
                            tris.push([quad[0], quad[2], quad[3]]);
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    // Each crossing once, placed on its edge by linear interpolation and
    // REFINE_STEPS of regula falsi (Illinois), kept 1 %..99 % along the edge.
    crossed.sort_unstable_by_key(|c| c.0);
    crossed.dedup_by_key(|c| c.0);
    let mut evaluations = val.len();
    let points = crossed
        .iter()
        .map(|&(key, gv, mask, v0, v1)| {
            let dir = offset(mask);
            let (mut a, mut fa, mut b, mut fb) = (0.0, v0, 1.0, v1);
            let mut side = 0i8;
            for _ in 0..REFINE_STEPS {
                let t = a - fa * (b - a) / (fb - fa);
                if !(t > a && t < b) {
                    break;
                }
                let ft = f(grid.point(gv, dir, t));
                evaluations += 1;
                if (ft < 0.0) == (fa < 0.0) {
                    (a, fa) = (t, ft);
                    if side == -1 {
                        fb *= 0.5;
                    }
                    side = -1;
                } else {
                    (b, fb) = (t, ft);
                    if side == 1 {
                        fa *= 0.5;
                    }
                    side = 1;
                }
            }
            let t = (a - fa * (b - a) / (fb - fa)).clamp(0.01, 0.99);
            let t = if t.is_finite() { t } else { 0.5 };
            (key, grid.point(gv, dir, t))
        })
        .collect();
    BlockOut {
        points,
        tris,
        faces,
        evaluations,
    }
}

/// The zero set of `f` over `grid` (negative inside), evaluated near it only.
///
/// The grid's boundary should be outside (positive) except where an open
/// surface is wanted: its border then lies on the grid's boundary.
pub(super) fn extract(grid: &Grid, f: &(dyn Fn([f64; 3]) -> f64 + Sync)) -> Surface {
    extract_in(grid, f, true)
}

/// [`extract`] on every block of the grid: the oracle of the narrow band
/// (the same surface, bit for bit, when the band finds all of it).
#[cfg(test)]
pub(super) fn extract_everywhere(grid: &Grid, f: &(dyn Fn([f64; 3]) -> f64 + Sync)) -> Surface {
    extract_in(grid, f, false)
}

/// [`extract`], in the narrow band (`band`) or on every block.
fn extract_in(grid: &Grid, f: &(dyn Fn([f64; 3]) -> f64 + Sync), band: bool) -> Surface {
    let nb: [usize; 3] = std::array::from_fn(|a| grid.dims[a].div_ceil(BLOCK).max(1));
    let bid = |b: [usize; 3]| (b[0] * nb[1] + b[1]) * nb[2] + b[2];
    let nblocks = nb[0] * nb[1] * nb[2];
    let block_of = |id: usize| [id / (nb[1] * nb[2]), (id / nb[2]) % nb[1], id % nb[2]];
    // A block can hold the surface only if its centre is within its
    // half-diagonal of it (a field of slope at most 1; the flood fill
    // follows the surface into any block this misses).
    let near: Vec<bool> = (0..nblocks)
        .into_par_iter()
        .map(|id| {
            if !band {
                return true;
            }
            let b = block_of(id);
            let lo: [usize; 3] = std::array::from_fn(|a| b[a] * BLOCK);
            let hi: [usize; 3] = std::array::from_fn(|a| (lo[a] + BLOCK).min(grid.dims[a]));
            let centre: [f64; 3] =
                std::array::from_fn(|a| grid.origin[a] + grid.cell * 0.5 * (lo[a] + hi[a]) as f64);
            let half = 0.5
                * grid.cell
                * (0..3)
                    .map(|a| ((hi[a] - lo[a]) as f64).powi(2))
                    .sum::<f64>()
                    .sqrt();
            f(centre).abs() <= half
        })
        .collect();
    let mut queued = near.clone();
    let mut todo: Vec<usize> = (0..nblocks).filter(|&id| near[id]).collect();
    let mut out: Vec<Option<BlockOut>> = (0..nblocks).map(|_| None).collect();
    let mut evaluations = if band { nblocks } else { 0 };
    while !todo.is_empty() {
        let done: Vec<(usize, BlockOut)> = todo
            .par_iter()
            .map(|&id| (id, block(grid, block_of(id), f)))
            .collect();
        let mut next = Vec::new();
        for (id, o) in done {
            let b = block_of(id);
            for (fi, &has) in o.faces.iter().enumerate() {
                let (a, up) = (fi / 2, fi % 2 == 1);
                if !has || (!up && b[a] == 0) || (up && b[a] + 1 >= nb[a]) {
                    continue;
                }
                let mut nbk = b;
                nbk[a] = if up { b[a] + 1 } else { b[a] - 1 };
                let nid = bid(nbk);
                if !queued[nid] {
                    queued[nid] = true;
                    next.push(nid);
                }
            }
            evaluations += o.evaluations;
            out[id] = Some(o);
        }
        next.sort_unstable();
        todo = next;
    }
    // Vertices: one per crossed grid edge, in key order; triangles in block order.
    let mut points: Vec<(u64, [f64; 3])> = out
        .iter()
        .flatten()
        .flat_map(|o| o.points.iter().copied())
        .collect();
    points.par_sort_unstable_by_key(|p| p.0);
    points.dedup_by_key(|p| p.0);
    let index = |k: u64| points.binary_search_by_key(&k, |p| p.0).unwrap() as u32;
    let triangles: Vec<[u32; 3]> = out
        .iter()
        .flatten()
        .flat_map(|o| o.tris.iter())
        .map(|t| t.map(index))
        .collect();
    Surface {
        positions: points.iter().map(|p| p.1).collect(),
        triangles,
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Label, Mesh, check_solid, signed_volume};
    use glam::DVec3;

    fn mesh(s: &Surface) -> Mesh {
        Mesh::new(
            s.positions.iter().map(|p| DVec3::from_array(*p)).collect(),
            s.triangles.clone(),
            Label::OuterCortex,
        )
    }

    #[test]
    fn a_sphere_is_a_closed_outward_solid_of_its_volume() {
        let g = Grid {
            origin: [-20.3, -19.9, -20.1],
            cell: 0.35,
            dims: [116, 115, 116],
        };
        let r = 9.0;
        let s = extract(&g, &|p: [f64; 3]| {
            (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - r
        });
        let m = mesh(&s);
        let report = check_solid(&m).unwrap();
        assert_eq!(report.components, 1);
        let v = signed_volume(&m);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        assert!((v / exact - 1.0).abs() < 0.01, "{v} vs {exact}");
        for p in &m.positions {
            assert!((p.length() - r).abs() < 0.05, "{p}");
        }
        // The band: far fewer evaluations than grid vertices.
        assert!(
            s.evaluations < 117 * 116 * 117 / 2,
            "{} evaluations",
            s.evaluations
        );
    }

    #[test]
    fn two_touching_spheres_and_a_torus_stay_manifold() {
        // A saddle between two spheres whose gap is about a cell, and a torus (genus 1).
        let g = Grid {
            origin: [-20.05, -10.02, -10.03],
            cell: 0.5,
            dims: [81, 41, 41],
        };
        let f = |p: [f64; 3]| {
            let a = ((p[0] + 8.0).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt() - 7.8;
            let b = ((p[0] - 8.0).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt() - 7.8;
            let q = ((p[0] * p[0] + p[1] * p[1]).sqrt() - 5.0).hypot(p[2]) - 1.2;
            a.min(b).min(q)
        };
        let m = mesh(&extract(&g, &f));
        check_solid(&m).unwrap();
    }

    /// The narrow band finds the whole surface: the same vertices and
    /// triangles, bit for bit, as evaluating every block of the grid.
    #[test]
    fn the_band_gives_what_the_whole_grid_gives() {
        let g = Grid {
            origin: [-20.05, -10.02, -10.03],
            cell: 0.5,
            dims: [81, 41, 43],
        };
        let f = |p: [f64; 3]| {
            let a = ((p[0] + 8.0).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt() - 7.8;
            let b = ((p[0] - 8.0).powi(2) + 0.3 * p[1] * p[1] + p[2] * p[2]).sqrt() - 6.1;
            let q = ((p[0] * p[0] + p[1] * p[1]).sqrt() - 5.0).hypot(p[2]) - 1.2;
            a.min(b).min(q)
        };
        let band = extract(&g, &f);
        let all = extract_everywhere(&g, &f);
        assert!(band.triangles.len() > 1000);
        assert_eq!(band.triangles, all.triangles);
        assert_eq!(band.positions, all.positions);
        assert!(
            band.evaluations * 2 < all.evaluations,
            "{} vs {}",
            band.evaluations,
            all.evaluations
        );
    }
}
