//! The shaft remeshed as a swept tube: rays from the centerline to the
//! original surface in each normal plane, smoothed so coarse facets become
//! round, between the two cut planes, stitched to the original ends.

use super::ends::{Ends, cut_ends, zip};
use super::slicer::Slicer;
use super::{ImportError, shaft_error};
use crate::bone::sweep::{Ring, ring_points, round_segments, smooth_circular};
use crate::bone::{BoneKind, Centerline};
use crate::mesh::{CheckOptions, Label, Mesh, check_mesh};
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::f64::consts::TAU;
use std::path::Path;

/// Diaphysis share of the length (reference.md).
fn diaphysis_share(kind: BoneKind) -> f64 {
    match kind {
        BoneKind::Femur | BoneKind::Humerus => 0.65,
        BoneKind::Tibia => 0.67,
        _ => 0.70,
    }
}

/// Radius of the first crossing of the ray from the origin along `d` with the 2D segments.
pub(super) fn ray_hit(segs: &[[DVec2; 2]], d: DVec2) -> Option<f64> {
    let mut best: Option<f64> = None;
    for s in segs {
        let (p, q) = (s[0], s[1]);
        let e = q - p;
        let den = d.perp_dot(e);
        if den.abs() < 1e-15 {
            continue;
        }
        let t = p.perp_dot(e) / den; // along the ray from the origin
        let u = p.perp_dot(d) / den; // along the segment
        if t > 1e-9 && (-1e-12..=1.0 + 1e-12).contains(&u) && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    }
    best
}

/// The radii (mm) of `n` rays from the centerline at arc length `v` (mm),
/// at φ = j/n turns, to the first crossing with `mesh` in the normal plane.
fn ring_at(
    slicer: &Slicer,
    cl: &Centerline,
    v: f64,
    n: usize,
    path: &Path,
) -> Result<Vec<f64>, ImportError> {
    let (c, t, a, b) = cl.frame_at(v);
    let segs: Vec<[DVec2; 2]> = slicer
        .slice(c, t)
        .into_iter()
        .map(|s| s.map(|p| DVec2::new((p - c).dot(a), (p - c).dot(b))))
        .collect();
    (0..n)
        .map(|j| {
            let phi = j as f64 / n as f64 * TAU;
            ray_hit(&segs, DVec2::new(phi.cos(), phi.sin())).ok_or_else(|| {
                shaft_error(
                    path,
                    v,
                    "a ray from the centerline does not meet the surface".into(),
                )
            })
        })
        .collect()
}

/// The swept rings of the shaft.
pub(super) struct Rings {
    /// Arc length of each ring, mm, increasing, strictly between the cut planes.
    pub vs: Vec<f64>,
    /// Radius per ring and sample (sample j at φ = j/n_seg turns), mm.
    pub grid: Vec<Vec<f64>>,
    /// Samples per ring.
    pub n_seg: usize,
}

/// The remeshed outer shell and what the canal is built from.
pub(super) struct Shaft {
    /// The outer shell, faces labelled `OuterCortex`, compacted and checked.
    pub outer: Mesh,
    /// The (smoothed) rings it was swept from.
    pub rings: Rings,
    /// Mean radius at mid-length, mm.
    pub r_mid: f64,
    /// The diaphysis, mm of arc length, from the bone kind's share.
    pub diaphysis: [f64; 2],
    /// Mid-length, mm of arc length.
    pub v_mid: f64,
}

/// Remesh the shaft of `mesh` (mm) around `cl` with rings of edge length
/// about `h` (mm): diaphysis and band from the `kind`, ring count from the
/// mid-length radius, the ends cut ([`cut_ends`]), the rings sampled
/// ([`ring_grid`]) and smoothed ([`smooth_grid`], no sample moved more than
/// `max_smoothing` mm), and stitched ([`stitch`]).
pub(super) fn remesh_shaft(
    slicer: &Slicer,
    cl: &Centerline,
    kind: BoneKind,
    h: f64,
    max_smoothing: f64,
    path: &Path,
) -> Result<Shaft, ImportError> {
    let arc = cl.length();
    // Diaphysis, band and its ring count.
    let share = diaphysis_share(kind);
    let v_mid = 0.5 * arc;
    let diaphysis = [v_mid - 0.5 * share * arc, v_mid + 0.5 * share * arc];
    let margin = 0.06 * arc;
    let band = [
        (diaphysis[0] - margin).max(0.08 * arc),
        (diaphysis[1] + margin).min(0.92 * arc),
    ];
    if !(h.is_finite() && (0.1..=10.0).contains(&h)) {
        return Err(shaft_error(
            path,
            v_mid,
            format!("edge length {h} mm is outside 0.1..=10 mm"),
        ));
    }
    if !(max_smoothing.is_finite() && max_smoothing >= 0.0) {
        return Err(shaft_error(
            path,
            v_mid,
            format!("the largest smoothing move {max_smoothing} mm is not a length ≥ 0"),
        ));
    }
    let mesh = slicer.mesh();
    let probe = ring_at(slicer, cl, v_mid, 64, path)?;
    let r_mid = probe.iter().sum::<f64>() / 64.0;
    let n_seg = round_segments(TAU * r_mid / h).max(24);
    let hv = TAU * r_mid / n_seg as f64;
    // Sweep only where every section is star-shaped around the centerline
    // (a ray from it meets the surface once): beyond, the swept rings would
    // bridge concavities (a trochanter, the trochlear notch) and leave the
    // input's surface; the original ends are kept there instead.
    let room = 0.025 * arc;
    let star = [
        star_shaped_from(slicer, cl, band[0], diaphysis[0] - room),
        star_shaped_from(slicer, cl, band[1], diaphysis[1] + room),
    ];
    // (the cut planes' own check is on the cut curve: where it disagrees,
    // the band the bone kind gives)
    let ends = match cut_ends(mesh, cl, star, diaphysis, path) {
        Ok(ends) => ends,
        Err(_) => cut_ends(mesh, cl, band, diaphysis, path)?,
    };
    let n_rings = (((ends.vb - ends.va) / hv).round() as usize).max(4);
    let mut rings = ring_grid(slicer, cl, [ends.va, ends.vb], n_rings, n_seg, path)?;
    smooth_grid(mesh, &mut rings, hv, max_smoothing);
    let outer = stitch(cl, ends, &rings, path)?;
    Ok(Shaft {
        outer,
        rings,
        r_mid,
        diaphysis,
        v_mid,
    })
}

/// Whether the section at arc length `v` (mm) is one curve star-shaped
/// around the centerline: its segments' angles around the centerline add up
/// to one turn (a curve that turns back, or a second curve, adds more).
fn star_shaped_at(slicer: &Slicer, cl: &Centerline, v: f64) -> bool {
    let (c, t, a, b) = cl.frame_at(v);
    let mut turn = 0.0;
    for s in slicer.slice(c, t) {
        let [p, q] = s.map(|p| DVec2::new((p - c).dot(a), (p - c).dot(b)));
        let step = p.perp_dot(q).atan2(p.dot(q)).abs();
        if !(step > 1e-9) {
            return false; // a segment pointing at the centerline
        }
        turn += step;
    }
    (turn - TAU).abs() < 1e-6
}

/// Where the sections are star-shaped from on, searched from `from`
/// towards `limit` (mm of arc length) in steps of 0.5 % of the arc length:
/// one step past the last section that is not ([`star_shaped_at`]), `from`
/// when all are, `limit` at the latest.
fn star_shaped_from(slicer: &Slicer, cl: &Centerline, from: f64, limit: f64) -> f64 {
    let step = 0.005 * cl.length() * (limit - from).signum();
    let steps = ((limit - from) / step).floor().max(0.0) as usize;
    // The last section between `from` and `limit` that is not star-shaped.
    let bad = (0..=steps)
        .rev()
        .map(|k| from + step * k as f64)
        .find(|&v| !star_shaped_at(slicer, cl, v));
    match bad {
        Some(v) => {
            let next = v + step;
            if (limit - next) * step.signum() >= 0.0 {
                next
            } else {
                limit
            }
        }
        None => from,
    }
}

/// The `n_rings − 1` rings strictly between the cut planes `v` (mm),
/// evenly spaced, each of `n_seg` rays ([`ring_at`]).
fn ring_grid(
    slicer: &Slicer,
    cl: &Centerline,
    v: [f64; 2],
    n_rings: usize,
    n_seg: usize,
    path: &Path,
) -> Result<Rings, ImportError> {
    let [va, vb] = v;
    let vs: Vec<f64> = (1..n_rings)
        .map(|k| va + (vb - va) * k as f64 / n_rings as f64)
        .collect();
    // Rings in parallel; the first failing ring (in order) is the error.
    let grid = vs
        .par_iter()
        .map(|&v| ring_at(slicer, cl, v, n_seg, path))
        .collect::<Vec<_>>()
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Rings { vs, grid, n_seg })
}

/// Smooth the facets away: the mean edge length of the original `mesh`
/// over the ring spacing `hv` (mm) sets the number of passes, around each
/// ring and then along the shaft; then every radius is brought back to
/// within `max_move` mm of the surface it was sampled on, so the shaft
/// keeps the input's surface (facets of a coarse mesh are rounded by at
/// most that much).
fn smooth_grid(mesh: &Mesh, rings: &mut Rings, hv: f64, max_move: f64) {
    let (grid, n_seg) = (&mut rings.grid, rings.n_seg);
    let sampled = grid.clone();
    let mut elen = 0.0;
    let mut ecount = 0;
    for t in &mesh.triangles {
        for k in 0..3 {
            elen += mesh.positions[t[k] as usize].distance(mesh.positions[t[(k + 1) % 3] as usize]);
            ecount += 1;
        }
    }
    let e0 = elen / ecount.max(1) as f64;
    let passes = (((e0 / hv).powi(2) * 0.5).round() as usize).min(400);
    for r in grid.iter_mut() {
        smooth_circular(r, passes);
    }
    let vpasses = passes.min(grid.len() / 4);
    for _ in 0..vpasses {
        let old = grid.clone();
        for i in 1..grid.len().saturating_sub(1) {
            for j in 0..n_seg {
                grid[i][j] = 0.25 * old[i - 1][j] + 0.5 * old[i][j] + 0.25 * old[i + 1][j];
            }
        }
    }
    for (r, r0) in grid.iter_mut().zip(&sampled) {
        for (x, x0) in r.iter_mut().zip(r0) {
            *x = x.clamp(x0 - max_move, x0 + max_move);
        }
    }
}

/// Stitch the cut ends to the swept band of `rings`: the outer shell, faces
/// labelled `OuterCortex`, compacted; an error when it is not a valid solid.
fn stitch(cl: &Centerline, ends: Ends, rings: &Rings, path: &Path) -> Result<Mesh, ImportError> {
    let Ends {
        mut positions,
        prox,
        dist,
        va,
        vb,
    } = ends;
    let n_seg = rings.n_seg;
    let (ca, _, aa, ba) = cl.frame_at(va);
    let (cb, _, ab, bb) = cl.frame_at(vb);
    let rings: Vec<Ring> = rings
        .vs
        .iter()
        .zip(&rings.grid)
        .map(|(&v, r)| Ring {
            v,
            center: [0.0, 0.0],
            r: r.clone(),
        })
        .collect();
    let ring_base = positions.len() as u32;
    for r in &rings {
        positions.extend(ring_points(cl, r));
    }
    let nn = n_seg as u32;
    let rid = |i: usize, j: usize| ring_base + i as u32 * nn + (j as u32 % nn);
    let mut tris: Vec<[u32; 3]> = Vec::new();
    tris.extend_from_slice(&prox.tris);
    tris.extend_from_slice(&dist.tris);
    for i in 0..rings.len() - 1 {
        for j in 0..n_seg {
            let (a, b, c, d) = (rid(i, j), rid(i, j + 1), rid(i + 1, j + 1), rid(i + 1, j));
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    let ang_of = |ids: &[u32], c: DVec3, a: DVec3, b: DVec3| -> Vec<f64> {
        ids.iter()
            .map(|&v| {
                let p = positions[v as usize] - c;
                p.dot(b).atan2(p.dot(a)).rem_euclid(TAU)
            })
            .collect()
    };
    let ring_ids = |i: usize| -> Vec<u32> { (0..n_seg).map(|j| rid(i, j)).collect() };
    let ring_angles: Vec<f64> = (0..n_seg).map(|j| j as f64 / n_seg as f64 * TAU).collect();
    let pa = ang_of(&prox.lp, ca, aa, ba);
    let pd = ang_of(&dist.lp, cb, ab, bb);
    let first = ring_ids(0);
    let last = ring_ids(rings.len() - 1);
    zip(&prox.lp, &pa, &first, &ring_angles, &mut tris);
    zip(&last, &ring_angles, &dist.lp, &pd, &mut tris);
    let mut outer = Mesh::new(positions, tris, Label::OuterCortex);
    outer.compact();
    let check = check_mesh(&outer, &CheckOptions::default());
    if !check.is_valid() {
        return Err(shaft_error(
            path,
            va,
            format!(
                "the remeshed outer shell is not a valid solid: {}",
                check
                    .problems
                    .iter()
                    .map(|p| p.to_string())
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        ));
    }
    Ok(outer)
}
