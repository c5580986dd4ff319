//! The ends of a procedural bone as iso-surfaces of its model, so they keep
//! what no ring from the centerline can see (the femur's greater trochanter
//! beside its neck, the fossae between condyles): only the shaft between
//! the two cut planes is swept as rings.
//!
//! Each end is the zero set of the model beyond its cut plane
//! ([`super::isosurface`], in the straightened frame (u, a, b), a grid
//! layer on the plane), an open surface whose one border loop lies in the
//! plane; pieces that do not reach the plane (islands smaller than a cell
//! apart from the bone) are dropped. The loop must be star-shaped around
//! the centerline, so it can be zipped to the first ring of the shaft.

use super::Placed;
use super::isosurface::{Grid, extract};
use super::model::{Model, P, Prim};
use glam::DVec3;
use rustc_hash::FxHashMap;
use std::f64::consts::TAU;

/// One end of the outer shell, in the bone's coordinates (mm).
pub(super) struct End {
    /// Vertex positions, mm.
    pub positions: Vec<DVec3>,
    /// Triangles, outward.
    pub tris: Vec<[u32; 3]>,
    /// The border loop in increasing φ (indices into `positions`).
    pub lp: Vec<u32>,
    /// φ of each loop vertex, radians in [0, 2π).
    pub angles: Vec<f64>,
    /// The cut plane, model u (mm).
    pub u: f64,
}

/// A box (min, max) of the model's solid in its own coordinates (u, x, y),
/// mm: the primitives' boxes and the shaft's, widened by the blend width
/// (a smooth union reaches at most that far beyond its parts).
pub(super) fn model_box(model: &Model) -> (P, P) {
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    let mut add = |a: P, b: P| {
        for k in 0..3 {
            lo[k] = lo[k].min(a[k]);
            hi[k] = hi[k].max(b[k]);
        }
    };
    let (ap, ml) = model
        .shaft_keys
        .iter()
        .fold((0.0f64, 0.0f64), |(a, m), k| (a.max(k.1[0]), m.max(k.1[1])));
    add([model.shaft_u[0], -ap, -ml], [model.shaft_u[1], ap, ml]);
    for p in &model.parts {
        match *p {
            Prim::Sphere { c, r } => add(
                [c[0] - r, c[1] - r, c[2] - r],
                [c[0] + r, c[1] + r, c[2] + r],
            ),
            Prim::Ellipsoid { c, r } => add(
                [c[0] - r[0], c[1] - r[1], c[2] - r[2]],
                [c[0] + r[0], c[1] + r[1], c[2] + r[2]],
            ),
            Prim::Capsule { a, b, r } => add(
                std::array::from_fn(|k| a[k].min(b[k]) - r),
                std::array::from_fn(|k| a[k].max(b[k]) + r),
            ),
            Prim::RoundCyl {
                c, half, rx, ry, ..
            } => add(
                [c[0] - half, c[1] - rx, c[2] - ry],
                [c[0] + half, c[1] + rx, c[2] + ry],
            ),
            Prim::CylY { .. } => {}
        }
    }
    let pad = model.k;
    (lo.map(|x| x - pad), hi.map(|x| x + pad))
}

/// The bone point of model u and frame offsets (a, b) (mm): on the
/// centerline's normal plane at arc length v = u × scale, continued
/// straight along the end tangents beyond the centerline's ends.
pub(super) fn to_world(placed: &Placed, p: [f64; 3]) -> DVec3 {
    let v = p[0] * placed.scale;
    let vc = v.clamp(0.0, placed.arc);
    let (c, t, a, b) = placed.cl.frame_at(vc);
    c + t * (v - vc) + a * p[1] + b * p[2]
}

/// The end beyond the cut plane at model u `cut` (the proximal end when
/// `proximal`, u < cut; else u > cut), meshed with grid cells of `cell` mm.
/// The plane actually used is the grid layer nearest `cut` (`End::u`).
/// Errors say why the end cannot be zipped to the shaft there.
pub(super) fn end_surface(
    placed: &Placed,
    cut: f64,
    proximal: bool,
    cell: f64,
) -> Result<End, String> {
    let model = placed.model;
    let m = model.mirror;
    // Extracted in the model's own coordinates (u, x, y) and mirrored after,
    // so a left end is exactly the mirror image of the right one.
    let (lo, hi) = model_box(model);
    let pad = 2.0 * cell;
    let (ua, ub) = if proximal {
        (lo[0] - pad, cut)
    } else {
        (cut, hi[0] + pad)
    };
    if !(ub - ua > 2.0 * cell) {
        return Err(format!("the cut plane at u = {cut:.1} mm leaves no end"));
    }
    let nu = ((ub - ua) / cell).ceil() as usize;
    let na = ((hi[1] - lo[1] + 2.0 * pad) / cell).ceil() as usize;
    let nb = ((hi[2] - lo[2] + 2.0 * pad) / cell).ceil() as usize;
    // The cut plane is a grid layer: the last one (proximal) or the first.
    let origin_u = if proximal {
        cut - nu as f64 * cell
    } else {
        cut
    };
    let grid = Grid {
        origin: [origin_u, lo[1] - pad, lo[2] - pad],
        cell,
        dims: [nu, na, nb],
    };
    let plane_u = if proximal {
        grid.origin[0] + cell * nu as f64
    } else {
        grid.origin[0]
    };
    let mut surface = extract(&grid, &|p: [f64; 3]| model.sdf(p));
    // Into frame coordinates (u, a, b = mirror × y); a mirror turns the faces over.
    if m < 0.0 {
        for p in surface.positions.iter_mut() {
            p[2] = -p[2];
        }
        for t in surface.triangles.iter_mut() {
            t.swap(1, 2);
        }
    }
    let tris = std::mem::take(&mut surface.triangles);
    let nv = surface.positions.len();
    // Border edges: directed edges whose reverse is in no triangle.
    let mut directed: FxHashMap<(u32, u32), u32> = FxHashMap::default();
    for t in &tris {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    let mut next: FxHashMap<u32, u32> = FxHashMap::default();
    for (&(a, b), _) in directed.iter() {
        if !directed.contains_key(&(b, a)) && next.insert(a, b).is_some() {
            return Err(format!(
                "the cut plane at u = {plane_u:.1} mm meets the end in a non-simple curve"
            ));
        }
    }
    if next.is_empty() {
        return Err(format!(
            "the cut plane at u = {plane_u:.1} mm does not meet the bone"
        ));
    }
    let start = *next.keys().min().unwrap();
    let mut cyc = vec![start];
    let mut cur = next[&start];
    while cur != start {
        cyc.push(cur);
        cur = *next
            .get(&cur)
            .ok_or_else(|| format!("the end's border at u = {plane_u:.1} mm is open"))?;
        if cyc.len() > next.len() {
            break;
        }
    }
    if cyc.len() != next.len() {
        return Err(format!(
            "the cut plane at u = {plane_u:.1} mm meets the bone in more than one curve"
        ));
    }
    for &v in &cyc {
        if surface.positions[v as usize][0] != plane_u {
            return Err(format!(
                "the end beyond u = {plane_u:.1} mm is not closed (the model leaves its box)"
            ));
        }
    }
    // Keep the triangles connected to the loop (islands dropped).
    let mut parent: Vec<u32> = (0..nv as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    for t in &tris {
        let r0 = find(&mut parent, t[0]);
        for &v in &t[1..] {
            let r = find(&mut parent, v);
            if r != r0 {
                parent[r as usize] = r0;
            }
        }
    }
    let root = find(&mut parent, cyc[0]);
    let kept: Vec<[u32; 3]> = tris
        .iter()
        .copied()
        .filter(|t| find(&mut parent, t[0]) == root)
        .collect();
    // The border runs with decreasing φ on the proximal end (kept below the plane), increasing on the distal.
    let angle = |v: u32| {
        let p = surface.positions[v as usize];
        p[2].atan2(p[1]).rem_euclid(TAU)
    };
    let mut lp = cyc;
    if proximal {
        lp.reverse();
    }
    let first = (0..lp.len())
        .min_by(|&i, &j| angle(lp[i]).total_cmp(&angle(lp[j])))
        .unwrap();
    lp.rotate_left(first);
    let angles: Vec<f64> = lp.iter().map(|&v| angle(v)).collect();
    let back = angles.windows(2).filter(|w| w[1] <= w[0]).count();
    if back > 0 {
        return Err(format!(
            "the section at u = {plane_u:.1} mm is not star-shaped around the centerline ({back} of {} border points turn back)",
            lp.len()
        ));
    }
    let positions = surface
        .positions
        .iter()
        .map(|p| to_world(placed, *p))
        .collect();
    Ok(End {
        positions,
        tris: kept,
        lp,
        angles,
        u: plane_u,
    })
}

/// Whether the section at model u is star-shaped around the centerline, as
/// far as `n` rays show: each meets the surface once (after its first exit
/// it stays outside up to `r_max` mm, marched in steps of half the field's
/// value and at least 0.05 mm).
fn star_shaped(model: &Model, u: f64, r_max: f64, n: usize) -> bool {
    if model.shaft_only(u) {
        return true; // the shaft's section is a polar curve around the centerline
    }
    let m = model.mirror;
    (0..n).all(|j| {
        let phi = j as f64 / n as f64 * TAU;
        let Some(r1) = model.ray(u, [0.0, 0.0], phi) else {
            return false;
        };
        let (dx, dy) = (phi.cos(), phi.sin());
        let mut r = r1 + 0.02;
        while r < r_max {
            let f = model.sdf([u, r * dx, m * r * dy]);
            if f < 0.0 {
                return false;
            }
            r += (0.5 * f).max(0.05);
        }
        true
    })
}

/// The two ends and their cut planes: each plane 3 % of the arc length
/// outside the `diaphysis` (mm of arc length; the iso-surface keeps the
/// metaphysis better than rings would), moving towards it by 0.5 % while
/// the sections between the plane and the diaphysis are not star-shaped
/// (every 2 mm, 64 rays) or the end's border is not, at the nearest 0.5 %;
/// when no plane has star-shaped sections up to the diaphysis, the first
/// whose border is. `cell` is the ends' grid cell, mm.
pub(super) fn cut_ends(
    placed: &Placed,
    diaphysis: [f64; 2],
    cell: f64,
) -> Result<(End, End), String> {
    let model = placed.model;
    let (lo, hi) = model_box(model);
    let r_max = [lo[1], hi[1]]
        .iter()
        .flat_map(|x| [lo[2], hi[2]].map(|y| x.hypot(y)))
        .fold(0.0, f64::max)
        + 1.0;
    let (arc, scale) = (placed.arc, placed.scale);
    // First where the sections up to the diaphysis are star-shaped; else
    // the first plane whose own section is (the rings flatten what lies
    // between, as rings always do).
    let margins = [0.03, 0.025, 0.02, 0.015, 0.01, 0.005];
    let find = |proximal: bool| -> Result<End, String> {
        let mut last = String::new();
        for need_star in [true, false] {
            for margin in margins {
                let (u_cut, u_dia) = if proximal {
                    ((diaphysis[0] - margin * arc) / scale, diaphysis[0] / scale)
                } else {
                    ((diaphysis[1] + margin * arc) / scale, diaphysis[1] / scale)
                };
                if need_star {
                    let steps = ((u_dia - u_cut).abs() / 2.0).ceil().max(1.0) as usize;
                    let star = (0..=steps).all(|i| {
                        let u = u_cut + (u_dia - u_cut) * i as f64 / steps as f64;
                        star_shaped(model, u, r_max, 64)
                    });
                    if !star {
                        continue;
                    }
                }
                match end_surface(placed, u_cut, proximal, cell) {
                    Ok(end) => return Ok(end),
                    Err(e) => last = e,
                }
            }
        }
        Err(last)
    };
    Ok((find(true)?, find(false)?))
}

/// The model's extent along u, mm: the smallest and largest u of its
/// surface, from a coarse iso-surface (cells of 4 mm or 1/100 of the
/// length; the extreme vertices are refined onto the surface, a sphere of
/// radius ρ is then short by about cell²/8ρ) of the 20 % of its box at
/// each end.
pub(super) fn u_extent(model: &Model) -> [f64; 2] {
    let (lo, hi) = model_box(model);
    let cell = (model.length / 100.0).max(4.0);
    let pad = 2.0 * cell;
    let slab = 0.2 * (hi[0] - lo[0]);
    let span = |u0: f64, u1: f64| -> [f64; 2] {
        let dims = [
            ((u1 - u0) / cell).ceil() as usize,
            ((hi[1] - lo[1] + 2.0 * pad) / cell).ceil() as usize,
            ((hi[2] - lo[2] + 2.0 * pad) / cell).ceil() as usize,
        ];
        let grid = Grid {
            origin: [u0, lo[1] - pad, lo[2] - pad],
            cell,
            dims,
        };
        let s = extract(&grid, &|p: [f64; 3]| model.sdf(p));
        s.positions.iter().fold([f64::MAX, f64::MIN], |e, p| {
            [e[0].min(p[0]), e[1].max(p[0])]
        })
    };
    let top = span(lo[0] - pad, lo[0] + slab);
    let bottom = span(hi[0] - slab, hi[0] + pad);
    [top[0], bottom[1]]
}

/// Triangles between an end's border `lp` (angles `angles`, increasing,
/// radians) and a ring whose vertex k is `ring(k mod n)` at angle 2πk/n,
/// appended to `out`. Each border vertex joins its nearest ring vertex by
/// angle; the ring edges between the two of a border edge go to the nearer
/// border vertex, the border edge to the ring vertex where they switch. The
/// rule looks at each border edge alone, so a mirrored border gets the
/// mirrored strip (a left bone stays the mirror image of the right one).
/// Oriented outward for a proximal end (border before the ring); turned
/// over for a distal one.
pub(super) fn stitch(
    lp: &[u32],
    angles: &[f64],
    n: usize,
    ring: impl Fn(usize) -> u32,
    proximal: bool,
    out: &mut Vec<[u32; 3]>,
) {
    let step = TAU / n as f64;
    let len = lp.len();
    // Unwrapped angle and nearest ring index of border vertex i (i ≤ len).
    let ang = |i: usize| angles[i % len] + if i >= len { TAU } else { 0.0 };
    let near = |i: usize| (ang(i) / step).round() as i64;
    let ring_at = |k: i64| ring(k.rem_euclid(n as i64) as usize);
    let mut push = |t: [u32; 3]| out.push(if proximal { t } else { [t[0], t[2], t[1]] });
    for i in 0..len {
        let (a0, a1) = (lp[i], lp[(i + 1) % len]);
        let (p0, p1) = (ang(i), ang(i + 1));
        let (j0, j1) = (near(i), near(i + 1));
        // Ring edges k..k+1 with mid-angle nearer to a0 go to a0.
        let mut m = j0;
        while m < j1 && (m as f64 + 0.5) * step - p0 < p1 - (m as f64 + 0.5) * step {
            m += 1;
        }
        for k in j0..m {
            push([a0, ring_at(k + 1), ring_at(k)]);
        }
        push([a0, a1, ring_at(m)]);
        for k in m..j1 {
            push([a1, ring_at(k + 1), ring_at(k)]);
        }
    }
}
