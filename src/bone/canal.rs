//! Canal synthesis: a swept medullary canal inside an outer shell, from a
//! cortical thickness profile, with tapered closed caps; and the check that
//! it stays strictly inside with a minimum wall.

use super::Centerline;
use super::sweep::{Ring, smooth_circular, sweep};
use crate::mesh::{Label, Mesh};
use glam::DVec3;
use std::collections::HashMap;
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
    outer_r: &dyn Fn(f64, f64) -> Option<f64>,
    thickness: &dyn Fn(f64, f64) -> f64,
    opts: &CanalOptions,
) -> Result<Canal, CanalError> {
    let section = |v: f64| -> Result<Vec<f64>, CanalError> {
        let mut r: Vec<f64> = Vec::with_capacity(n_seg);
        let mut ro = Vec::with_capacity(n_seg);
        for j in 0..n_seg {
            let phi = j as f64 / n_seg as f64 * TAU;
            let o = outer_r(v, phi).ok_or(CanalError::OutsideBone { v })?;
            ro.push(o);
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
    let h = (TAU * mean_mid / n_seg as f64).max(0.05);
    let mut rings = Vec::new();
    let n_cap = ((FRAC_PI_2 * cap / h).ceil() as usize).max(3);
    let r1 = section(body[1])?;
    // A cap ring: the body end's section scaled down, and kept inside the outer shell there.
    let cap_ring = |v: f64, end: &[f64], scale: f64| -> Result<Ring, CanalError> {
        let mut r: Vec<f64> = end.iter().map(|x| x * scale).collect();
        for (j, x) in r.iter_mut().enumerate() {
            let phi = j as f64 / n_seg as f64 * TAU;
            let o = outer_r(v, phi).ok_or(CanalError::OutsideBone { v })?;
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
    let mut radius = Vec::with_capacity(n_body + 1);
    for k in 0..=n_body {
        let v = body[0] + (body[1] - body[0]) * k as f64 / n_body as f64;
        let r = if k == 0 {
            r0.clone()
        } else if k == n_body {
            r1.clone()
        } else {
            section(v)?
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

fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    // Ericson, Real-Time Collision Detection, 5.1.5.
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

/// How far the wall check looks, mm: walls thicker than this are reported as this.
pub(crate) const WALL_SEARCH_MM: f64 = 3.0;

/// A grid over the `OuterCortex` faces of a mesh for distance queries.
pub(crate) struct OuterIndex<'a> {
    mesh: &'a Mesh,
    cell: f64,
    grid: HashMap<[i64; 3], Vec<u32>>,
}

impl<'a> OuterIndex<'a> {
    /// Index the outer faces of `mesh`; distances are exact up to `search_mm`.
    pub(crate) fn new(mesh: &'a Mesh, search_mm: f64) -> OuterIndex<'a> {
        let cell = search_mm.max(0.5);
        let mut idx = OuterIndex {
            mesh,
            cell,
            grid: HashMap::new(),
        };
        for f in 0..mesh.triangles.len() {
            if mesh.labels[f] != Label::OuterCortex {
                continue;
            }
            let [a, b, c] = mesh.corners(f);
            let (lo, hi) = (idx.key(a.min(b).min(c)), idx.key(a.max(b).max(c)));
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        idx.grid.entry([x, y, z]).or_default().push(f as u32);
                    }
                }
            }
        }
        idx
    }

    fn key(&self, p: DVec3) -> [i64; 3] {
        [
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
            (p.z / self.cell).floor() as i64,
        ]
    }

    /// Distance from `p` to the nearest outer face, capped at the search radius.
    pub(crate) fn distance(&self, p: DVec3) -> f64 {
        let k = self.key(p);
        let mut best = self.cell;
        for x in -1..=1 {
            for y in -1..=1 {
                for z in -1..=1 {
                    if let Some(fs) = self.grid.get(&[k[0] + x, k[1] + y, k[2] + z]) {
                        for &f in fs {
                            let [a, b, c] = self.mesh.corners(f as usize);
                            best = best.min(point_triangle_distance(p, a, b, c));
                        }
                    }
                }
            }
        }
        best
    }
}

/// Pull canal vertices (in `canal`, rings around `cl`) towards the
/// centerline wherever they come within `target` mm of the outer shell, a
/// few rounds; returns the thinnest wall left.
pub(crate) fn enforce_wall(
    cl: &Centerline,
    canal: &mut Mesh,
    outer: &OuterIndex,
    target: f64,
) -> f64 {
    let (lo, hi) = (0.0, cl.length());
    let mut thinnest = f64::MAX;
    let mut active: Vec<usize> = Vec::new();
    for (i, p) in canal.positions.iter().enumerate() {
        let d = outer.distance(*p);
        thinnest = thinnest.min(d);
        if d < target {
            active.push(i);
        }
    }
    let locator = cl.locator();
    for _round in 0..40 {
        if active.is_empty() {
            break;
        }
        let mut still = Vec::new();
        for &i in &active {
            let p = canal.positions[i];
            let d = outer.distance(p);
            if d >= target {
                continue;
            }
            if let Some(ax) = locator.locate(p, lo, hi) {
                let (c, _, _, _) = cl.frame_at(ax.v);
                let r = (p - c).length();
                if r > 1e-9 {
                    let nr = (r - 2.0 * (target - d) - 0.05).max(0.05 * r);
                    canal.positions[i] = c + (p - c) * (nr / r);
                    still.push(i);
                }
            }
        }
        active = still;
    }
    thinnest = f64::MAX;
    for p in &canal.positions {
        thinnest = thinnest.min(outer.distance(*p));
    }
    thinnest
}

/// The thinnest wall: the smallest distance from a vertex of the `Canal`
/// faces of `mesh` to the `OuterCortex` faces, and the canal vertex where it
/// occurs. Distances beyond `search_mm` are reported as `search_mm`.
pub fn thinnest_wall(mesh: &Mesh, search_mm: f64) -> (f64, DVec3) {
    let idx = OuterIndex::new(mesh, search_mm);
    let mut canal_vertex = vec![false; mesh.positions.len()];
    for f in 0..mesh.triangles.len() {
        if mesh.labels[f] == Label::Canal {
            for &v in &mesh.triangles[f] {
                canal_vertex[v as usize] = true;
            }
        }
    }
    let mut best = (search_mm.max(0.5), DVec3::ZERO);
    for (i, p) in mesh.positions.iter().enumerate() {
        if canal_vertex[i] {
            let d = idx.distance(*p);
            if d < best.0 {
                best = (d, *p);
            }
        }
    }
    best
}
