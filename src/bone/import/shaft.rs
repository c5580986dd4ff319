//! The shaft remeshed as a swept tube: rays from the centerline to the
//! original surface in each normal plane, smoothed so coarse facets become
//! round, between the two cut planes, stitched to the original ends.

use super::ends::{Ends, cut_ends, zip};
use super::slicer::Slicer;
use super::{ImportError, shaft_error};
use crate::bone::sweep::{round_segments, smooth_circular};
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
/// at φ = j/n turns, to the first crossing with `mesh` in the normal plane,
/// and the crests of the section the rays' chords would cut
/// ([`crest_samples`]).
fn ring_at(
    slicer: &Slicer,
    cl: &Centerline,
    v: f64,
    n: usize,
    path: &Path,
) -> Result<(Vec<f64>, Vec<Crest>), ImportError> {
    let (c, t, a, b) = cl.frame_at(v);
    let segs: Vec<[DVec2; 2]> = slicer
        .slice(c, t)
        .into_iter()
        .map(|s| s.map(|p| DVec2::new((p - c).dot(a), (p - c).dot(b))))
        .collect();
    let r = super::rays::ray_hits(&segs, n)
        .into_iter()
        .map(|hit| {
            hit.ok_or_else(|| {
                shaft_error(
                    path,
                    v,
                    "a ray from the centerline does not meet the surface".into(),
                )
            })
        })
        .collect::<Result<Vec<f64>, ImportError>>()?;
    let crests = crest_samples(&segs, &r, CREST_TOLERANCE_MM);
    Ok((r, crests))
}

/// How far a section's corner may lie from the chord between two ring
/// samples before a sample is moved onto it, mm.
const CREST_TOLERANCE_MM: f64 = 0.05;

/// A ring sample moved onto a corner of the section (a crest or a valley
/// of a coarse mesh, which the chords between evenly spaced samples would
/// cut across).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Crest {
    /// The sample, 0..n.
    pub j: usize,
    /// Its angle, radians, within half a sample spacing of j/n turns (so
    /// the ring's angles stay strictly increasing; below 0 for j = 0).
    pub phi: f64,
    /// Its radius, mm.
    pub r: f64,
}

/// The samples of a ring to move onto corners of its section `segs` (2D
/// segments around the centerline at the origin, mm), given the radii `r`
/// of the rays at φ = j/n turns. The section's vertices (segment ends)
/// farther than `tol` mm from the chord between the two rays around them
/// are candidates for the sample nearest them in angle (the farthest
/// one per sample); going round the ring, a sample moves onto its
/// candidate when that brings the section's vertices between its two
/// neighbours (as moved so far) nearer to the chords through it, and stays
/// at least a quarter of the spacing from its neighbours. None when the
/// section is not one curve star-shaped around the centerline (a vertex
/// might then not be what the ray sees).
pub(super) fn crest_samples(segs: &[[DVec2; 2]], r: &[f64], tol: f64) -> Vec<Crest> {
    let n = r.len();
    let step = TAU / n as f64;
    // One curve, star-shaped: its segments' angles add up to one turn.
    let mut turn = 0.0;
    for s in segs {
        let d = s[0].perp_dot(s[1]).atan2(s[0].dot(s[1])).abs();
        if !(d > 1e-12) {
            return Vec::new();
        }
        turn += d;
    }
    if (turn - TAU).abs() > 1e-6 {
        return Vec::new();
    }
    // The section's vertices by angle, with copies a turn before and after.
    let mut pts: Vec<(f64, DVec2)> = segs
        .iter()
        .flat_map(|s| s.iter())
        .map(|p| (p.y.atan2(p.x).rem_euclid(TAU), *p))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.x.total_cmp(&b.1.x)));
    pts.dedup_by(|a, b| a.1 == b.1);
    let m = pts.len();
    let all: Vec<(f64, DVec2)> = (0..3 * m)
        .map(|i| {
            let (psi, p) = pts[i % m];
            (psi + TAU * ((i / m) as f64 - 1.0), p)
        })
        .collect();
    // Farthest from the chord p→q among the vertices strictly between angles a and b.
    let dev = |a: f64, b: f64, p: DVec2, q: DVec2| -> f64 {
        let e = q - p;
        let len = e.length().max(1e-12);
        let i0 = all.partition_point(|x| x.0 <= a);
        let i1 = all.partition_point(|x| x.0 < b);
        all[i0..i1.max(i0)]
            .iter()
            .map(|x| e.perp_dot(x.1 - p).abs() / len)
            .fold(0.0, f64::max)
    };
    let uniform = |j: usize| {
        let phi = j as f64 * step;
        (phi, DVec2::new(phi.cos(), phi.sin()) * r[j % n])
    };
    // The candidate of each sample: (gain, angle within half a spacing of its own, point).
    let mut cand: Vec<Option<(f64, f64, DVec2)>> = vec![None; n];
    for &(psi, p) in &pts {
        let k = ((psi / step).floor() as usize).min(n - 1);
        let (h0, h1) = (uniform(k).1, uniform(k + 1).1);
        let e = h1 - h0;
        let gain = e.perp_dot(p - h0).abs() / e.length().max(1e-12);
        if !(gain > tol) {
            continue;
        }
        let j = (psi / step).round() as usize;
        let phi = if j == n { psi - TAU } else { psi };
        let j = j % n;
        if (phi - j as f64 * step).abs() >= 0.5 * step {
            continue;
        }
        if cand[j].is_none_or(|(g, f, _)| gain > g || (gain == g && phi < f)) {
            cand[j] = Some((gain, phi, p));
        }
    }
    // Round the ring: each sample against its neighbours as they stand.
    let mut at: Vec<(f64, DVec2)> = (0..n).map(uniform).collect();
    let mut moved = vec![false; n];
    for j in 0..n {
        let Some((_, phi, p)) = cand[j] else {
            continue;
        };
        let (pa, a) = if j == 0 {
            (at[n - 1].0 - TAU, at[n - 1].1)
        } else {
            at[j - 1]
        };
        let (pb, b) = if j + 1 == n {
            (at[0].0 + TAU, at[0].1)
        } else {
            at[j + 1]
        };
        if phi - pa < 0.25 * step || pb - phi < 0.25 * step {
            continue;
        }
        let (pc, c) = at[j];
        let before = dev(pa, pc, a, c).max(dev(pc, pb, c, b));
        let after = dev(pa, phi, a, p).max(dev(phi, pb, p, b));
        if after < before {
            at[j] = (phi, p);
            moved[j] = true;
        }
    }
    (0..n)
        .filter(|&j| moved[j])
        .map(|j| Crest {
            j,
            phi: at[j].0,
            r: at[j].1.length(),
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
    /// Per ring, the samples the outer shell moves onto the section's
    /// crests ([`crest_samples`]; `grid` keeps the rays at j/n turns).
    pub crests: Vec<Vec<Crest>>,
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
    let probe = ring_at(slicer, cl, v_mid, 64, path)?.0;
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
    let (grid, crests) = vs
        .par_iter()
        .map(|&v| ring_at(slicer, cl, v, n_seg, path))
        .collect::<Vec<_>>()
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .unzip();
    Ok(Rings {
        vs,
        grid,
        n_seg,
        crests,
    })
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

/// Stitch the cut ends to the swept band of `rings` (each sample at j/n
/// turns, or on its crest): the outer shell, faces labelled `OuterCortex`,
/// compacted; an error when it is not a valid solid. A quad is split along
/// the diagonal that joins its two crest samples when only one diagonal
/// does (so a crest that moves to the next sample between two rings stays
/// an edge), else along (i, j)–(i + 1, j + 1).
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
    // Each ring's sample angles and whether the sample sits on a crest.
    let mut ring_angles: Vec<Vec<f64>> = Vec::with_capacity(rings.vs.len());
    let mut on_crest = vec![false; rings.vs.len() * n_seg];
    let ring_base = positions.len() as u32;
    for (i, (&v, r)) in rings.vs.iter().zip(&rings.grid).enumerate() {
        let mut phi: Vec<f64> = (0..n_seg).map(|j| j as f64 / n_seg as f64 * TAU).collect();
        let mut rad = r.clone();
        for c in &rings.crests[i] {
            phi[c.j] = c.phi;
            rad[c.j] = c.r;
            on_crest[i * n_seg + c.j] = true;
        }
        let (c, _, a, b) = cl.frame_at(v);
        positions.extend(
            phi.iter()
                .zip(&rad)
                .map(|(f, x)| c + a * (x * f.cos()) + b * (x * f.sin())),
        );
        ring_angles.push(phi);
    }
    let nn = n_seg as u32;
    let rid = |i: usize, j: usize| ring_base + i as u32 * nn + (j as u32 % nn);
    let crest = |i: usize, j: usize| on_crest[i * n_seg + j % n_seg];
    let mut tris: Vec<[u32; 3]> = Vec::new();
    tris.extend_from_slice(&prox.tris);
    tris.extend_from_slice(&dist.tris);
    for i in 0..rings.vs.len() - 1 {
        for j in 0..n_seg {
            let (a, b, c, d) = (rid(i, j), rid(i, j + 1), rid(i + 1, j + 1), rid(i + 1, j));
            let ac = crest(i, j) && crest(i + 1, j + 1);
            let bd = crest(i, j + 1) && crest(i + 1, j);
            if bd && !ac {
                tris.push([a, b, d]);
                tris.push([b, c, d]);
            } else {
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            }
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
    let pa = ang_of(&prox.lp, ca, aa, ba);
    let pd = ang_of(&dist.lp, cb, ab, bb);
    let last = rings.vs.len() - 1;
    zip(&prox.lp, &pa, &ring_ids(0), &ring_angles[0], &mut tris);
    zip(
        &ring_ids(last),
        &ring_angles[last],
        &dist.lp,
        &pd,
        &mut tris,
    );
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The chord between two points `p`, `q` and the farthest of `pts` strictly between their angles.
    fn worst(section: &[DVec2], samples: &[(f64, f64)]) -> f64 {
        let n = samples.len();
        let mut w: f64 = 0.0;
        for k in 0..n {
            let (fa, ra) = samples[k];
            let (fb, rb) = samples[(k + 1) % n];
            let fb = if k + 1 == n { fb + TAU } else { fb };
            let (a, b) = (
                DVec2::new(fa.cos(), fa.sin()) * ra,
                DVec2::new(fb.cos(), fb.sin()) * rb,
            );
            for p in section {
                let mut psi = p.y.atan2(p.x).rem_euclid(TAU);
                if psi < fa {
                    psi += TAU;
                }
                if psi > fa && psi < fb {
                    let e = b - a;
                    w = w.max(e.perp_dot(*p - a).abs() / e.length());
                }
            }
        }
        w
    }

    /// A coarse section (a square turned off the sample angles, 10 mm
    /// across, and a pentagon): evenly spaced rays cut its corners by far
    /// more than the tolerance; with the samples moved onto the crests,
    /// no corner is farther than the tolerance from the ring's polygon.
    #[test]
    fn ring_samples_move_onto_the_section_s_crests() {
        for (corners, turn, n) in [(4usize, 0.37f64, 24usize), (5, 0.11, 30), (7, 1.3, 40)] {
            let section: Vec<DVec2> = (0..corners)
                .map(|k| {
                    let a = turn + k as f64 / corners as f64 * TAU;
                    DVec2::new(a.cos(), a.sin()) * 5.0
                })
                .collect();
            let segs: Vec<[DVec2; 2]> = (0..corners)
                .map(|k| [section[k], section[(k + 1) % corners]])
                .collect();
            let r: Vec<f64> = (0..n)
                .map(|j| {
                    let phi = j as f64 / n as f64 * TAU;
                    ray_hit(&segs, DVec2::new(phi.cos(), phi.sin())).unwrap()
                })
                .collect();
            let even: Vec<(f64, f64)> = (0..n).map(|j| (j as f64 / n as f64 * TAU, r[j])).collect();
            let before = worst(&section, &even);
            let mut moved = even.clone();
            let crests = crest_samples(&segs, &r, 0.05);
            for c in &crests {
                moved[c.j] = (c.phi, c.r);
            }
            let after = worst(&section, &moved);
            assert!(before > 0.1, "{corners} corners: {before}");
            assert!(after <= 0.05, "{corners} corners: {before} → {after}");
            assert!(crests.len() <= corners, "{crests:?}");
            // The angles still increase round the ring.
            for w in moved.windows(2) {
                assert!(w[1].0 > w[0].0);
            }
        }
    }
}
