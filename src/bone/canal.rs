//! Canal synthesis: a swept medullary canal inside an outer shell, from a
//! cortical thickness profile, with tapered closed caps; and the check that
//! it stays strictly inside with a minimum wall.

use super::Centerline;
use super::sweep::{Ring, smooth_circular, sweep};
use crate::mesh::{Label, Mesh, point_triangle_distance};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};

/// Options of canal synthesis. Lengths in mm.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct CanalOptions {
    /// Thinnest wall allowed anywhere between the canal and the outer shell, mm. Default value: 1.0.
    pub min_wall_mm: f64,
    /// Circular smoothing passes of the canal section. Default value: 3.
    pub smoothing_passes: usize,
}

impl Default for CanalOptions {
    fn default() -> Self {
        CanalOptions {
            min_wall_mm: 1.0,
            smoothing_passes: 3,
        }
    }
}

/// Cortical thickness t = R − the canal radius at `v` (mm), from a canal's
/// `(v, radius)` rings (sorted by v, the body only): inside the canal's body
/// `[v0, v1]` the ring at or after `v`, 0 outside it (and never below 0). The
/// one thickness profile of procedural and imported bones.
pub(crate) fn wall_thickness(
    canal_radius: &[(f64, f64)],
    body: [f64; 2],
    v: f64,
    radius: f64,
) -> f64 {
    if v >= body[0] && v <= body[1] {
        let k = canal_radius
            .partition_point(|x| x.0 < v)
            .min(canal_radius.len() - 1);
        (radius - canal_radius[k].1).max(0.0)
    } else {
        0.0
    }
}

/// A synthesised canal.
#[derive(Clone, Debug)]
pub struct Canal {
    /// The canal shell, faces labelled `Canal`, oriented into the canal.
    pub mesh: Mesh,
    /// (v, mean canal radius) per ring, mm, sorted by v; the body only (caps excluded).
    pub radius: Vec<(f64, f64)>,
    /// Arc-length extent of the whole canal including its caps, mm.
    pub extent: [f64; 2],
}

/// Why a canal could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CanalError {
    /// The outer surface cannot be reached from the centerline at some v.
    #[error("the centerline leaves the bone at v = {v:.1} mm, so no canal fits there")]
    OutsideBone {
        /// Arc length, mm.
        v: f64,
    },
    /// The canal would come closer to the outer shell than allowed.
    #[error(
        "the canal comes within {wall:.2} mm of the outer shell at v = {v:.1} mm (minimum {min:.2} mm)"
    )]
    WallTooThin {
        /// Thinnest wall found, mm.
        wall: f64,
        /// Where, mm of arc length.
        v: f64,
        /// The minimum asked for, mm.
        min: f64,
    },
}

/// Build a canal around `cl` over the body `[c0, c1]` with a tapered cap of
/// length `cap` beyond each end. `outer_r(v, φ)` is the outer shell's radius
/// from the centerline, `thickness(v, φ)` the wanted cortical thickness.
/// Rings are spaced to give near-square quads with `n_seg` samples per ring.
pub(crate) fn build_canal(
    cl: &Centerline,
    n_seg: usize,
    body: [f64; 2],
    cap: f64,
    outer_r: &(dyn Fn(f64, f64) -> Option<f64> + Sync),
    thickness: &(dyn Fn(f64, f64) -> f64 + Sync),
    opts: &CanalOptions,
) -> Result<Canal, CanalError> {
    let outer_ring = |v: f64| -> Option<Vec<f64>> {
        (0..n_seg)
            .map(|j| outer_r(v, j as f64 / n_seg as f64 * TAU))
            .collect()
    };
    build_canal_spaced(cl, n_seg, 1.0, body, cap, &outer_ring, thickness, opts)
}

/// [`build_canal`] with the rings `aspect` times the midshaft sample
/// spacing apart (1: near-square quads; unitless), what a triangle budget
/// needs when the samples per ring are rounded, and the outer shell's
/// radii a ring at a time: `outer_ring(v)` the radius at φ = j/n_seg turns
/// for every j (`None` where a ray leaves the bone).
#[allow(clippy::too_many_arguments)]
pub(crate) fn build_canal_spaced(
    cl: &Centerline,
    n_seg: usize,
    aspect: f64,
    body: [f64; 2],
    cap: f64,
    outer_ring: &(dyn Fn(f64) -> Option<Vec<f64>> + Sync),
    thickness: &(dyn Fn(f64, f64) -> f64 + Sync),
    opts: &CanalOptions,
) -> Result<Canal, CanalError> {
    let section = |v: f64| -> Result<Vec<f64>, CanalError> {
        let ro = outer_ring(v).ok_or(CanalError::OutsideBone { v })?;
        let mut r: Vec<f64> = Vec::with_capacity(n_seg);
        for (j, &o) in ro.iter().enumerate() {
            let phi = j as f64 / n_seg as f64 * TAU;
            r.push((o - thickness(v, phi)).min(o - 2.0 * opts.min_wall_mm));
        }
        smooth_circular(&mut r, opts.smoothing_passes);
        for j in 0..n_seg {
            r[j] = r[j].min(ro[j] - 2.0 * opts.min_wall_mm);
            if !(r[j] > 0.3) {
                return Err(CanalError::WallTooThin {
                    wall: ro[j] - r[j].max(0.3),
                    v,
                    min: opts.min_wall_mm,
                });
            }
        }
        Ok(r)
    };
    let r0 = section(body[0])?;
    let rmid = section(0.5 * (body[0] + body[1]))?;
    let mean_mid = rmid.iter().sum::<f64>() / n_seg as f64;
    let h = (aspect * TAU * mean_mid / n_seg as f64).max(0.05);
    let mut rings = Vec::new();
    let n_cap = ((FRAC_PI_2 * cap / h).ceil() as usize).max(3);
    let r1 = section(body[1])?;
    // A cap ring: the body end's section scaled down, and kept inside the outer shell there.
    let cap_ring = |v: f64, end: &[f64], scale: f64| -> Result<Ring, CanalError> {
        let mut r: Vec<f64> = end.iter().map(|x| x * scale).collect();
        let ro = outer_ring(v).ok_or(CanalError::OutsideBone { v })?;
        for (x, &o) in r.iter_mut().zip(&ro) {
            *x = x
                .min(o - 2.5 * opts.min_wall_mm)
                .max(0.02 * scale.max(0.05));
        }
        Ok(Ring {
            v,
            center: [0.0, 0.0],
            r,
        })
    };
    for k in 1..n_cap {
        let al = k as f64 / n_cap as f64 * FRAC_PI_2;
        rings.push(cap_ring(body[0] - cap * al.cos(), &r0, al.sin())?);
    }
    let n_body = (((body[1] - body[0]) / h).ceil() as usize).max(1);
    let v_of = |k: usize| body[0] + (body[1] - body[0]) * k as f64 / n_body as f64;
    // The inner sections in parallel; the first failing one (in order) is the error.
    let inner = (1..n_body)
        .into_par_iter()
        .map(|k| section(v_of(k)))
        .collect::<Vec<_>>()
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let mut radius = Vec::with_capacity(n_body + 1);
    for k in 0..=n_body {
        let v = v_of(k);
        let r = if k == 0 {
            r0.clone()
        } else if k == n_body {
            r1.clone()
        } else {
            inner[k - 1].clone()
        };
        radius.push((v, r.iter().sum::<f64>() / n_seg as f64));
        rings.push(Ring {
            v,
            center: [0.0, 0.0],
            r,
        });
    }
    for k in (1..n_cap).rev() {
        let al = k as f64 / n_cap as f64 * FRAC_PI_2;
        rings.push(cap_ring(body[1] + cap * al.cos(), &r1, al.sin())?);
    }
    let extent = [body[0] - cap, body[1] + cap];
    let mut mesh = sweep(
        cl,
        &rings,
        cl.point(extent[0], 0.0, 0.0),
        cl.point(extent[1], 0.0, 0.0),
        Label::Canal,
    );
    mesh.flip();
    Ok(Canal {
        mesh,
        radius,
        extent,
    })
}

/// How far the wall check looks, mm: walls thicker than this are reported as this.
pub(crate) const WALL_SEARCH_MM: f64 = 3.0;

/// A grid over the `OuterCortex` faces of a mesh for distance queries from
/// points in a box (the canal's): flat cell lists, and only the faces that
/// can be within reach of the box.
pub(crate) struct OuterIndex<'a> {
    mesh: &'a Mesh,
    /// The search radius, mm: distances are capped at it.
    search: f64,
    /// How far a query can look, mm: the search radius plus
    /// [`GROUP_REACH_MM`], so that a group of points is ruled out from its
    /// centre ([`PointGroups`]).
    reach: f64,
    /// Cell size, mm: half the reach, so a query visits the cells of a
    /// 5×5×5 block that come within `reach` (and the current best).
    cell: f64,
    /// Smallest cell key of the grid.
    lo: [i64; 3],
    /// Cells along each axis.
    dims: [i64; 3],
    /// Cell i holds `faces[start[i]..start[i + 1]]`, in increasing face order.
    start: Vec<u32>,
    faces: Vec<u32>,
    /// Per face of the mesh: the centre of its corners' box and a radius
    /// that holds the face (0 for faces out of reach): a face whose sphere
    /// is farther than the best distance so far is skipped.
    spheres: Vec<(DVec3, f64)>,
}

impl<'a> OuterIndex<'a> {
    /// Index the outer faces of `mesh` for queries from points in the box
    /// `near` (min, max corners, mm); distances are exact up to `search_mm`.
    pub(crate) fn new(mesh: &'a Mesh, search_mm: f64, near: (DVec3, DVec3)) -> OuterIndex<'a> {
        let search = search_mm.max(0.5);
        let reach = search + GROUP_REACH_MM;
        let cell = 0.5 * reach;
        let key = |p: DVec3| {
            [
                floor_i64(p.x / cell),
                floor_i64(p.y / cell),
                floor_i64(p.z / cell),
            ]
        };
        // The query cells and the two rings of cells a query reaches, with
        // two more of room for points a little outside the box (the wall
        // enforcement moves canal points towards the centerline).
        let (klo, khi) = (key(near.0), key(near.1));
        let lo = [klo[0] - 4, klo[1] - 4, klo[2] - 4];
        let hi = [khi[0] + 4, khi[1] + 4, khi[2] + 4];
        let dims = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1];
        let ncell = (dims[0] * dims[1] * dims[2]).max(0) as usize;
        // Each outer face's clamped cell range, relative to `lo`:
        // [x0, x1, y0, y1, z0, z1], empty (x0 > x1) when out of reach.
        // (24 bytes a face: the ranges of a 150 k-face shell were 8 MB as
        // options of key pairs)
        const OUT: [i32; 6] = [1, 0, 0, 0, 0, 0];
        let range = |f: usize| -> [i32; 6] {
            if mesh.labels[f] != Label::OuterCortex {
                return OUT;
            }
            let [a, b, c] = mesh.corners(f);
            let (fl, fh) = (key(a.min(b).min(c)), key(a.max(b).max(c)));
            let mut r = [0i32; 6];
            for k in 0..3 {
                let (l, h) = (fl[k].max(lo[k]), fh[k].min(hi[k]));
                if l > h {
                    return OUT;
                }
                // (within the grid's dims, which index its cells)
                r[2 * k] = (l - lo[k]) as i32;
                r[2 * k + 1] = (h - lo[k]) as i32;
            }
            r
        };
        let at = |x: i32, y: i32, z: i32| {
            ((x as i64 * dims[1] + y as i64) * dims[2] + z as i64) as usize
        };
        let ranges: Vec<[i32; 6]> = (0..mesh.triangles.len())
            .into_par_iter()
            .map(range)
            .collect();
        let cells = |r: [i32; 6]| {
            (r[0]..=r[1]).flat_map(move |x| {
                (r[2]..=r[3]).flat_map(move |y| (r[4]..=r[5]).map(move |z| (x, y, z)))
            })
        };
        // The faces of each cell (a counting sort, in face order) beside
        // the faces' spheres.
        let ((start, faces), spheres) = rayon::join(
            || {
                let mut start = vec![0u32; ncell + 1];
                for r in &ranges {
                    for (x, y, z) in cells(*r) {
                        start[at(x, y, z) + 1] += 1;
                    }
                }
                for i in 0..ncell {
                    start[i + 1] += start[i];
                }
                let mut fill = start.clone();
                let mut faces = vec![0u32; start[ncell] as usize];
                for (f, r) in ranges.iter().enumerate() {
                    for (x, y, z) in cells(*r) {
                        let i = at(x, y, z);
                        faces[fill[i] as usize] = f as u32;
                        fill[i] += 1;
                    }
                }
                (start, faces)
            },
            || {
                ranges
                    .par_iter()
                    .enumerate()
                    .map(|(f, r)| {
                        if r[0] > r[1] {
                            return (DVec3::ZERO, 0.0);
                        }
                        let [a, b, c] = mesh.corners(f);
                        let m = 0.5 * (a.min(b).min(c) + a.max(b).max(c));
                        (m, a.distance(m).max(b.distance(m)).max(c.distance(m)))
                    })
                    .collect()
            },
        );
        OuterIndex {
            mesh,
            search,
            reach,
            cell,
            lo,
            dims,
            start,
            faces,
            spheres,
        }
    }

    /// Distance from `p` (in the box the index was made for) to the nearest
    /// outer face, capped at the search radius: min(search, exact distance),
    /// whatever the cell size (a cell farther than the best so far is skipped).
    pub(crate) fn distance(&self, p: DVec3) -> f64 {
        self.distance_capped(p, self.search)
    }

    /// min(`cap`, the distance from `p` to the nearest outer face), for a
    /// `cap` at most the reach: only the cells and faces nearer than `cap`
    /// are looked at.
    pub(crate) fn distance_capped(&self, p: DVec3, cap: f64) -> f64 {
        let q = [p.x / self.cell, p.y / self.cell, p.z / self.cell];
        let k = q.map(floor_i64);
        // Distance (in cells) from p to the slab of cell index i along an axis.
        let gap = |x: f64, i: i64| {
            let (a, b) = (i as f64, (i + 1) as f64);
            if x < a {
                a - x
            } else if x > b {
                x - b
            } else {
                0.0
            }
        };
        let mut best = cap.min(self.reach);
        // Only the cells within `best` of p along each axis can hold a
        // nearer face (at most the 5 × 5 × 5 block around p's cell).
        let span = |a: usize| {
            let r = (best + 1e-9) / self.cell;
            (
                floor_i64(q[a] - r).max(k[a] - 2),
                floor_i64(q[a] + r).min(k[a] + 2),
            )
        };
        let (sx, sy, sz) = (span(0), span(1), span(2));
        for x in sx.0..=sx.1 {
            let gx = gap(q[0], x);
            for y in sy.0..=sy.1 {
                let gy = gap(q[1], y);
                for z in sz.0..=sz.1 {
                    let gz = gap(q[2], z);
                    let box_d = (gx * gx + gy * gy + gz * gz).sqrt() * self.cell;
                    // (1e-9 mm of slack for the rounding of box_d)
                    if box_d - 1e-9 >= best {
                        continue;
                    }
                    let c = [x - self.lo[0], y - self.lo[1], z - self.lo[2]];
                    if (0..3).any(|i| c[i] < 0 || c[i] >= self.dims[i]) {
                        continue;
                    }
                    let i = ((c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]) as usize;
                    for &f in &self.faces[self.start[i] as usize..self.start[i + 1] as usize] {
                        // The face lies in its sphere: skipped only when surely
                        // farther than `best` (1e-9 mm of slack for rounding).
                        // (compared squared: the same faces pass up to the
                        // rounding, and none nearer than `best` is skipped)
                        let (m, r) = self.spheres[f as usize];
                        let reach = best + r + 1e-9;
                        if p.distance_squared(m) >= reach * reach {
                            continue;
                        }
                        let [a, b, c] = self.mesh.corners(f as usize);
                        best = best.min(point_triangle_distance(p, a, b, c));
                    }
                }
            }
        }
        best
    }
}

/// `x.floor() as i64` without the call to libm's `floor` (the target has no
/// rounding instruction): the same value for every `f64`, NaN and the
/// saturated ends included.
#[inline]
pub(crate) fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t.saturating_sub(((t as f64) > x) as i64)
}

/// The bounding box of `points`, (min, max) mm; a point box at the origin for none.
pub(crate) fn points_box(points: impl IntoIterator<Item = DVec3>) -> (DVec3, DVec3) {
    let mut it = points.into_iter();
    let Some(first) = it.next() else {
        return (DVec3::ZERO, DVec3::ZERO);
    };
    it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)))
}

/// Pull canal vertices (in `canal`, rings around `cl`) towards the
/// centerline wherever they come within `target` mm of the outer shell, a
/// few rounds; returns the thinnest wall left and the first canal vertex
/// where it occurs (what [`thinnest_wall`] of the joined mesh gives, capped
/// at the index's search radius).
pub(crate) fn enforce_wall(
    cl: &Centerline,
    canal: &mut Mesh,
    outer: &OuterIndex,
    target: f64,
) -> (f64, DVec3) {
    let (lo, hi) = (0.0, cl.length());
    // Each vertex moves on its own distance only, so the vertices run in
    // parallel with the serial loop's results; a distance is only needed
    // when it is below `target` (queries capped there).
    let cap = target.min(outer.search);
    // (in groups that can hold such a vertex; every vertex when the cap is
    // below the target)
    let (mut active, groups): (Vec<usize>, Option<PointGroups>) = if cap < target {
        ((0..canal.positions.len()).collect(), None)
    } else {
        let groups = PointGroups::new(&canal.positions);
        // The thinnest wall first: where it is at least `target` no vertex
        // is pulled, and it is what the rounds below would end with.
        let thinnest = nearest_point(outer, &canal.positions, &[], &groups);
        if thinnest.0 >= target {
            return thinnest;
        }
        let mut a: Vec<usize> = groups
            .near(outer, target)
            .filter(|&i| outer.distance_capped(canal.positions[i], cap) < target)
            .collect();
        a.sort_unstable();
        (a, Some(groups))
    };
    // The vertices that start thin are where the thinnest wall will be: the
    // final search starts from their distances.
    let thin = active.clone();
    let locator = cl.locator();
    for _round in 0..40 {
        if active.is_empty() {
            break;
        }
        let moved: Vec<(usize, DVec3)> = active
            .par_iter()
            .filter_map(|&i| {
                let p = canal.positions[i];
                let d = outer.distance_capped(p, cap);
                if d >= target {
                    return None;
                }
                let ax = locator.locate(p, lo, hi)?;
                let (c, _, _, _) = cl.frame_at(ax.v);
                let r = (p - c).length();
                if r > 1e-9 {
                    let nr = (r - 2.0 * (target - d) - 0.05).max(0.05 * r);
                    Some((i, c + (p - c) * (nr / r)))
                } else {
                    None
                }
            })
            .collect();
        for &(i, q) in &moved {
            canal.positions[i] = q;
        }
        active = moved.into_iter().map(|(i, _)| i).collect();
    }
    // (no vertex moved: the groups still hold)
    let groups = groups
        .filter(|_| thin.is_empty())
        .unwrap_or_else(|| PointGroups::new(&canal.positions));
    nearest_point(outer, &canal.positions, &thin, &groups)
}

/// Points grouped by the cube of [`GROUP_MM`] they lie in, so that a query
/// from the cube's centre can rule out all of them at once: a point lies
/// within the cube's half-diagonal of the centre, so its distance to the
/// outer faces is at least the centre's less that.
struct PointGroups {
    /// Point indices, grouped (each group in increasing index order).
    order: Vec<u32>,
    /// Per group: its cube's centre and `order[start..end]`.
    groups: Vec<(DVec3, u32, u32)>,
}

/// Edge of a [`PointGroups`] cube, mm.
const GROUP_MM: f64 = 1.0;

/// How much farther than the search radius an [`OuterIndex`] can look,
/// mm: more than a [`PointGroups`] cube's half-diagonal.
const GROUP_REACH_MM: f64 = 1.0;

impl PointGroups {
    fn new(points: &[DVec3]) -> PointGroups {
        let key = |p: DVec3| {
            let q = p / GROUP_MM;
            [floor_i64(q.x), floor_i64(q.y), floor_i64(q.z)]
        };
        let mut keyed: Vec<([i64; 3], u32)> = points
            .par_iter()
            .enumerate()
            .map(|(i, p)| (key(*p), i as u32))
            .collect();
        keyed.par_sort_unstable();
        let mut groups = Vec::new();
        let mut start = 0;
        for i in 1..=keyed.len() {
            if i == keyed.len() || keyed[i].0 != keyed[start].0 {
                let k = keyed[start].0;
                let centre = (DVec3::new(k[0] as f64, k[1] as f64, k[2] as f64) + 0.5) * GROUP_MM;
                groups.push((centre, start as u32, i as u32));
                start = i;
            }
        }
        PointGroups {
            order: keyed.into_iter().map(|k| k.1).collect(),
            groups,
        }
    }

    /// Half the cube's diagonal (with room for rounding), mm.
    fn rho() -> f64 {
        0.5 * 3f64.sqrt() * GROUP_MM + 1e-9
    }

    /// Whether some point of group `g` may lie nearer than `cap` (mm, at
    /// most the search radius) to the outer faces.
    fn may_be_near(&self, outer: &OuterIndex, g: usize, cap: f64) -> bool {
        let rho = Self::rho();
        let reach = (cap + rho).min(outer.reach);
        // d = min(reach, the centre's distance): every point of the group
        // is at least d − rho away.
        let d = outer.distance_capped(self.groups[g].0, reach);
        d - rho < cap
    }

    /// The indices of the points of the groups that may lie nearer than
    /// `cap` to the outer faces, in parallel (any order).
    fn near<'s>(
        &'s self,
        outer: &'s OuterIndex,
        cap: f64,
    ) -> impl ParallelIterator<Item = usize> + 's {
        (0..self.groups.len())
            .into_par_iter()
            .filter(move |&g| self.may_be_near(outer, g, cap))
            .flat_map_iter(move |g| {
                let (_, a, b) = self.groups[g];
                self.order[a as usize..b as usize]
                    .iter()
                    .map(|&i| i as usize)
            })
    }
}

/// The smallest of min(search radius, distance to the outer faces) over
/// `points` and the first point where it occurs ((search, origin) when
/// none is nearer than the search radius). In parallel, each query capped
/// just above the smallest distance found so far (the exact minimum and
/// every point at it are still found, so the result does not depend on the
/// order the queries ran in). The points `hint` (indices) and every 61st
/// give the first bound. `groups` are the points' [`PointGroups`].
fn nearest_point(
    outer: &OuterIndex,
    points: &[DVec3],
    hint: &[usize],
    groups: &PointGroups,
) -> (f64, DVec3) {
    use std::sync::atomic::{AtomicU64, Ordering};
    let seed = points
        .par_iter()
        .step_by(61)
        .map(|p| outer.distance(*p))
        .chain(hint.par_iter().map(|&i| outer.distance(points[i])))
        .reduce(|| outer.search, f64::min);
    // Non-negative f64s order as their bits.
    let best = AtomicU64::new(seed.to_bits());
    let cap_now = || (f64::from_bits(best.load(Ordering::Relaxed)) + 1e-9).min(outer.search);
    // A group whose every point is at least the cap away is passed over
    // whole (its points would all return the cap).
    (0..groups.groups.len())
        .into_par_iter()
        .filter(|&g| groups.may_be_near(outer, g, cap_now()))
        .flat_map_iter(|g| {
            let (_, a, b) = groups.groups[g];
            groups.order[a as usize..b as usize]
                .iter()
                .map(|&i| i as usize)
        })
        .filter_map(|i| {
            let cap = cap_now();
            let d = outer.distance_capped(points[i], cap);
            if d < cap {
                best.fetch_min(d.to_bits(), Ordering::Relaxed);
                Some((d, i))
            } else {
                None
            }
        })
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .filter(|(d, _)| *d < outer.search)
        .map(|(d, i)| (d, points[i]))
        .unwrap_or((outer.search, DVec3::ZERO))
}

/// The thinnest wall: the smallest distance from a vertex of the `Canal`
/// faces of `mesh` to the `OuterCortex` faces, and the canal vertex where it
/// occurs. Distances beyond `search_mm` are reported as `search_mm`.
pub fn thinnest_wall(mesh: &Mesh, search_mm: f64) -> (f64, DVec3) {
    let mut canal_vertex = vec![false; mesh.positions.len()];
    for f in 0..mesh.triangles.len() {
        if mesh.labels[f] == Label::Canal {
            for &v in &mesh.triangles[f] {
                canal_vertex[v as usize] = true;
            }
        }
    }
    let canal_points = || {
        mesh.positions
            .iter()
            .zip(&canal_vertex)
            .filter(|(_, c)| **c)
            .map(|(p, _)| *p)
    };
    let idx = OuterIndex::new(mesh, search_mm, points_box(canal_points()));
    let points: Vec<DVec3> = canal_points().collect();
    nearest_point(&idx, &points, &[], &PointGroups::new(&points))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `enforce_wall` returns what a fresh search of the canal it leaves
    /// finds, whether it stops at its first measure (the wall already thick
    /// enough) or pulls vertices in first (a canal widened towards the
    /// outer shell).
    #[test]
    fn the_wall_left_is_what_a_fresh_search_finds() {
        use crate::bone::{BoneKind, ProceduralSpec, Resolution, procedural_bone};
        let mut spec = ProceduralSpec::new(BoneKind::Femur);
        spec.resolution = Resolution::Triangles(20_000);
        let bone = procedural_bone(&spec).unwrap();
        let outer = bone
            .mesh
            .select_faces(|f| bone.mesh.labels[f] == Label::OuterCortex);
        let canal = bone
            .mesh
            .select_faces(|f| bone.mesh.labels[f] == Label::Canal);
        let cl = &bone.centerline;
        let locator = cl.locator();
        for (widen, target, pulled) in [(1.0, 0.2, false), (1.6, 1.25, true)] {
            let mut c = canal.clone();
            for p in &mut c.positions {
                if let Some(a) = locator.locate(*p, 0.0, cl.length()) {
                    let (m, _, _, _) = cl.frame_at(a.v);
                    *p = m + (*p - m) * widen;
                }
            }
            let before = c.positions.clone();
            let idx = OuterIndex::new(
                &outer,
                WALL_SEARCH_MM,
                points_box(c.positions.iter().copied()),
            );
            let (wall, at) = enforce_wall(cl, &mut c, &idx, target);
            assert_eq!(c.positions != before, pulled, "widened {widen}");
            let fresh = nearest_point(&idx, &c.positions, &[], &PointGroups::new(&c.positions));
            assert_eq!((wall, at), fresh, "widened {widen}");
            if pulled {
                assert!(
                    wall >= target,
                    "widened {widen}: wall {wall} mm after the pull"
                );
            }
        }
    }

    #[test]
    fn floor_i64_is_floor_as_i64() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut xs = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            -0.5,
            -1e-300,
            1e-300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -1e300,
            9.2e18,
            -9.3e18,
            -4503599627370497.0,
            4503599627370495.5,
        ];
        xs.extend((0..10_000).map(|_| rng.random_range(-1e6..1e6)));
        xs.extend((0..1_000).map(|_| rng.random_range(-3i64..3) as f64));
        for x in xs {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
    }
}
