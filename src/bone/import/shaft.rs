//! The shaft remeshed as a swept tube: rays from the centerline to the
//! original surface in each normal plane, smoothed so coarse facets become
//! round, between the two cut planes, stitched to the original ends.

use super::ends::{Ends, cut_ends, zip};
use super::rays::RingDirs;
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
/// the crests of the section the rays' chords would cut
/// ([`crest_samples`]) and the corners still farther from the ring than the
/// tolerance ([`corner_samples`]).
fn ring_at(
    slicer: &Slicer,
    cl: &Centerline,
    v: f64,
    dirs: &RingDirs,
    path: &Path,
) -> Result<(Vec<f64>, Vec<Crest>, Vec<Corner>), ImportError> {
    let (c, t, a, b) = cl.frame_at(v);
    let segs: Vec<[DVec2; 2]> = slicer
        .slice(c, t)
        .into_iter()
        .map(|s| s.map(|p| DVec2::new((p - c).dot(a), (p - c).dot(b))))
        .collect();
    let angles = super::rays::segment_angles(&segs);
    let r = super::rays::ray_hits_given(&segs, &angles, &dirs.ray)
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
    let section = section_by_angle_given(&segs, &angles);
    let crests = crests_of(section.as_ref(), &r, &dirs.uniform, CREST_TOLERANCE_MM);
    let corners = corners_of(
        section.as_ref(),
        &r,
        &dirs.ray,
        &crests,
        CORNER_TOLERANCE_MM,
        CORNER_GAP_MM,
    );
    Ok((r, crests, corners))
}

/// How far a section's corner may lie from the chord between two ring
/// samples before a sample is moved onto it, mm.
const CREST_TOLERANCE_MM: f64 = 0.05;

/// How much more than one turn a section's segments may turn through
/// ([`crest_samples`]), in turns: the few overhangs of a coarse mesh (a
/// facet a degree past radial beside a crest) turn back by up to 1.5 %.
const OVERHANG_TURNS: f64 = 0.02;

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
#[cfg(test)]
pub(super) fn crest_samples(segs: &[[DVec2; 2]], r: &[f64], tol: f64) -> Vec<Crest> {
    crests_of(
        section_by_angle(segs).as_ref(),
        r,
        &RingDirs::new(r.len()).uniform,
        tol,
    )
}

/// [`crest_samples`] of a section by angle ([`section_by_angle`]), the
/// samples' directions `uniform` given ([`RingDirs::uniform`]).
fn crests_of(section: Option<&Section>, r: &[f64], uniform: &[DVec2], tol: f64) -> Vec<Crest> {
    let n = r.len();
    let step = TAU / n as f64;
    let Some((pts, all)) = section else {
        return Vec::new();
    };
    let (pts, all) = (pts.as_slice(), all.as_slice());
    let dev = |a: f64, b: f64, p: DVec2, q: DVec2| farthest(&all, a, b, p, q).map_or(0.0, |x| x.0);
    let uniform = |j: usize| (j as f64 * step, uniform[j] * r[j % n]);
    // The candidate of each sample: (gain, angle within half a spacing of its own, point).
    let mut cand: Vec<Option<(f64, f64, DVec2)>> = vec![None; n];
    for &(psi, p) in pts {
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

/// A section's vertices by angle, once and with copies ([`section_by_angle`]).
type Section = (Vec<(f64, DVec2)>, Vec<(f64, DVec2)>);

/// The vertices of a section `segs` (2D segments around the centerline at
/// the origin, mm) by angle in [0, 2π), and the same with copies a turn
/// before and after (3 × as many, sorted). None when the section is not one
/// curve around the centerline that is star-shaped but for small overhangs:
/// its segments' angles add up to one turn, up to [`OVERHANG_TURNS`] more
/// (a second curve, or a curve that turns back, adds more). Where it
/// overhangs, the vertices are those of what the rays see
/// ([`visible_envelope`]).
#[cfg(test)]
fn section_by_angle(segs: &[[DVec2; 2]]) -> Option<Section> {
    section_by_angle_given(segs, &super::rays::segment_angles(segs))
}

/// [`section_by_angle`] with the segments' [`super::rays::segment_angles`].
fn section_by_angle_given(
    segs: &[[DVec2; 2]],
    angles: &[super::rays::SegmentAngles],
) -> Option<Section> {
    let mut turn = 0.0;
    for a in angles {
        let d = a.turn.abs();
        if !(d > 1e-12) {
            return None; // a segment pointing at the centerline
        }
        turn += d;
    }
    if !(turn > TAU - 1e-6 && turn < TAU * (1.0 + OVERHANG_TURNS)) {
        return None;
    }
    let mut pts: Vec<(f64, DVec2)> = segs
        .iter()
        .zip(angles)
        .flat_map(|(s, a)| [(a.ends[0], s[0]), (a.ends[1], s[1])])
        .collect();
    pts.sort_unstable_by(|a, b| {
        (a.0.total_cmp(&b.0))
            .then(a.1.x.total_cmp(&b.1.x))
            .then(a.1.y.total_cmp(&b.1.y))
    });
    pts.dedup_by(|a, b| a.1 == b.1);
    if turn > TAU + 1e-9 {
        pts = visible_envelope(segs, pts);
    }
    let m = pts.len();
    let all = (0..3 * m)
        .map(|i| {
            let (psi, p) = pts[i % m];
            (psi + TAU * ((i / m) as f64 - 1.0), p)
        })
        .collect();
    Some((pts, all))
}

/// Half the angle between the two points an overhang's edge gives the
/// visible envelope ([`visible_envelope`]), radians.
const SHADOW_ANGLE: f64 = 1e-5;

/// The vertices `pts` (by angle, as in [`section_by_angle`]) of a section
/// `segs` that overhangs somewhere (a curve that turns back, so a ray from
/// the centerline crosses it three times), replaced where it does by the
/// corners of what the rays see first: where the segments' angular spans
/// overlap, a vertex becomes the first hits of the rays just before and
/// just after its angle ([`SHADOW_ANGLE`]), one point where they agree. A
/// vertex hidden behind the nearer part of the curve then lies on that
/// part, and the edge where the view jumps to the farther part has its
/// two ends on the ring, so a star-shaped ring through these corners keeps
/// to the curve but for the overhang's hidden pocket.
fn visible_envelope(segs: &[[DVec2; 2]], pts: Vec<(f64, DVec2)>) -> Vec<(f64, DVec2)> {
    // Each segment's angular span [lo, lo + width), split at 2π.
    let mut spans: Vec<(f64, f64, usize)> = Vec::with_capacity(segs.len() + 8);
    for (k, s) in segs.iter().enumerate() {
        let a0 = s[0].y.atan2(s[0].x).rem_euclid(TAU);
        let d = s[0].perp_dot(s[1]).atan2(s[0].dot(s[1]));
        let lo = if d > 0.0 {
            a0
        } else {
            (a0 + d).rem_euclid(TAU)
        };
        let hi = lo + d.abs();
        if hi > TAU {
            spans.push((lo, TAU, k));
            spans.push((0.0, hi - TAU, k));
        } else {
            spans.push((lo, hi, k));
        }
    }
    // Where two or more spans overlap: a sweep over their ends (an end
    // before a start at one angle, so spans that only touch do not count).
    let mut events: Vec<(f64, i32)> = spans
        .iter()
        .flat_map(|&(lo, hi, _)| [(lo, 1), (hi, -1)])
        .collect();
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut zones: Vec<[f64; 2]> = Vec::new();
    let mut count = 0;
    let mut open = 0.0;
    for (x, e) in events {
        let before = count;
        count += e;
        if before < 2 && count >= 2 {
            open = x;
        } else if before >= 2 && count < 2 && x - open > 1e-12 {
            zones.push([open - 2.0 * SHADOW_ANGLE, x + 2.0 * SHADOW_ANGLE]);
        }
    }
    if zones.is_empty() {
        return pts;
    }
    // The spans bucketed by angle, for the rays' first hits.
    let nb = 256;
    let w = TAU / nb as f64;
    let mut bins: Vec<Vec<usize>> = vec![Vec::new(); nb];
    for &(lo, hi, k) in &spans {
        let (b0, b1) = ((lo / w) as usize, ((hi / w) as usize).min(nb - 1));
        for bin in &mut bins[b0.min(nb - 1)..=b1] {
            bin.push(k);
        }
    }
    let hit = |psi: f64| -> Option<f64> {
        let psi = psi.rem_euclid(TAU);
        let d = DVec2::new(psi.cos(), psi.sin());
        let bin = &bins[((psi / w) as usize).min(nb - 1)];
        let near: Vec<[DVec2; 2]> = bin.iter().map(|&k| segs[k]).collect();
        ray_hit(&near, d)
    };
    let in_zone = |psi: f64| {
        let i = zones.partition_point(|z| z[1] < psi);
        i < zones.len() && zones[i][0] <= psi
            || psi < 4.0 * SHADOW_ANGLE && zones.last().is_some_and(|z| z[1] >= TAU + psi)
    };
    let at = |psi: f64, r: f64| (psi.rem_euclid(TAU), DVec2::new(psi.cos(), psi.sin()) * r);
    let mut out = Vec::with_capacity(pts.len() + 8);
    for (psi, p) in pts {
        if !in_zone(psi) {
            out.push((psi, p));
            continue;
        }
        match (hit(psi - SHADOW_ANGLE), hit(psi + SHADOW_ANGLE)) {
            (Some(rm), Some(rp)) if (rm - rp).abs() > 1e-4 => {
                out.push(at(psi - SHADOW_ANGLE, rm));
                out.push(at(psi + SHADOW_ANGLE, rp));
            }
            (Some(rm), Some(rp)) if p.length() <= rm.min(rp) + 1e-6 => out.push((psi, p)),
            (Some(rm), Some(rp)) => out.push(at(psi, 0.5 * (rm + rp))),
            _ => out.push((psi, p)),
        }
    }
    out.sort_unstable_by(|a, b| {
        (a.0.total_cmp(&b.0))
            .then(a.1.x.total_cmp(&b.1.x))
            .then(a.1.y.total_cmp(&b.1.y))
    });
    out
}

/// Distance from `x` to the segment `p`–`q`, mm.
fn to_segment(x: DVec2, p: DVec2, q: DVec2) -> f64 {
    let e = q - p;
    let t = ((x - p).dot(e) / e.length_squared().max(1e-300)).clamp(0.0, 1.0);
    x.distance(p + e * t)
}

/// The vertex of `all` (by angle, [`section_by_angle`]) strictly between
/// the angles `a` < `b` (radians) farthest from the segment `p`–`q`: its
/// distance (mm) and index, the first among equals; None when there is no
/// vertex between. (The segment, not its line: beside a near-radial wall
/// the line passes close to vertices the segment does not reach.)
fn farthest(all: &[(f64, DVec2)], a: f64, b: f64, p: DVec2, q: DVec2) -> Option<(f64, usize)> {
    let i0 = all.partition_point(|x| x.0 <= a);
    let i1 = all.partition_point(|x| x.0 < b).max(i0);
    (i0..i1)
        .map(|i| (to_segment(all[i].1, p, q), i))
        .fold(None, |best: Option<(f64, usize)>, x| match best {
            Some(b) if b.0 >= x.0 => Some(b),
            _ => Some(x),
        })
}

/// How far a section's corner may lie from the ring (its samples moved onto
/// the crests) before it is added to the ring as a sample of its own, mm.
const CORNER_TOLERANCE_MM: f64 = 0.1;

/// How near an added corner may come to a sample, mm.
const CORNER_GAP_MM: f64 = 0.05;

/// How near in angle an added corner may come to a sample, radians (the
/// ring's angles increase strictly; a near-radial wall puts corners at
/// nearly one angle, far apart).
const MIN_ANGLE: f64 = 1e-6;

/// A section's corner added to a ring between two of its samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Corner {
    /// Its angle, radians, strictly between the angles of the samples
    /// around it (the last ones beyond the last sample, below the first
    /// sample's angle + 2π).
    pub phi: f64,
    /// Its radius, mm.
    pub r: f64,
}

/// The corners of the section `segs` (as in [`crest_samples`]) to add to a
/// ring of rays `r` at φ = j/n turns, the samples `crests` moved onto
/// crests: between two samples, the vertex of the section farthest from
/// their chord, when farther than `tol` mm, at least `gap` mm from both and
/// not at their angles, becomes a sample, and the two halves are refined the
/// same way. A coarse section has corners closer together than the
/// samples (a narrow crest, a notch), which one sample per ray cannot
/// follow. Sorted by angle; none when the section is not one curve around
/// the centerline ([`section_by_angle`]).
#[cfg(test)]
pub(super) fn corner_samples(
    segs: &[[DVec2; 2]],
    r: &[f64],
    crests: &[Crest],
    tol: f64,
    gap: f64,
) -> Vec<Corner> {
    corners_of(
        section_by_angle(segs).as_ref(),
        r,
        &RingDirs::new(r.len()).ray,
        crests,
        tol,
        gap,
    )
}

/// [`corner_samples`] of a section by angle ([`section_by_angle`]), the
/// rays' directions `dirs` given ([`RingDirs::ray`]).
fn corners_of(
    section: Option<&Section>,
    r: &[f64],
    dirs: &[DVec2],
    crests: &[Crest],
    tol: f64,
    gap: f64,
) -> Vec<Corner> {
    let Some((_, all)) = section else {
        return Vec::new();
    };
    let all = all.as_slice();
    let n = r.len();
    // Per sample: angle, radius and direction (angle-radius-direction
    // triples below, each direction computed once).
    let dir = |phi: f64| DVec2::new(phi.cos(), phi.sin());
    let mut base: Vec<(f64, f64, DVec2)> = (0..n)
        .map(|j| (j as f64 / n as f64 * TAU, r[j], dirs[j]))
        .collect();
    for c in crests {
        base[c.j] = (c.phi, c.r, dir(c.phi));
    }
    let wrap = (base[0].0 + TAU, base[0].1, dir(base[0].0 + TAU));
    let at = |(_, r, d): (f64, f64, DVec2)| d * r;
    let mut out = Vec::new();
    // Chords still to refine; a stack, the left half on top.
    let mut todo = Vec::new();
    let mut found: Vec<(f64, f64)> = Vec::new();
    for k in 0..n {
        let a = base[k];
        let b = if k + 1 == n { wrap } else { base[k + 1] };
        todo.push((a, b));
        while let Some((a, b)) = todo.pop() {
            let (p, q) = (at(a), at(b));
            let Some((d, _)) = farthest(&all, a.0, b.0, p, q) else {
                continue;
            };
            if !(d > tol) {
                continue;
            }
            // The farthest of the vertices far enough from both ends.
            let i0 = all.partition_point(|x| x.0 <= a.0);
            let i1 = all.partition_point(|x| x.0 < b.0).max(i0);
            let pick = (i0..i1)
                .filter(|&i| {
                    let (psi, x) = all[i];
                    psi - a.0 > MIN_ANGLE
                        && b.0 - psi > MIN_ANGLE
                        && x.distance(p) >= gap
                        && x.distance(q) >= gap
                })
                .map(|i| (to_segment(all[i].1, p, q), i))
                .filter(|x| x.0 > tol)
                .fold(None, |best: Option<(f64, usize)>, x| match best {
                    Some(b) if b.0 >= x.0 => Some(b),
                    _ => Some(x),
                });
            let Some((_, i)) = pick else {
                continue;
            };
            let c = (all[i].0, all[i].1.length(), dir(all[i].0));
            found.push((c.0, c.1));
            todo.push((c, b));
            todo.push((a, c));
        }
        found.sort_by(|x, y| x.0.total_cmp(&y.0));
        out.extend(found.drain(..).map(|(phi, r)| Corner { phi, r }));
    }
    out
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
    /// Per ring, the section's corners the outer shell adds between its
    /// samples ([`corner_samples`]), by angle.
    pub corners: Vec<Vec<Corner>>,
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
    let probe = ring_at(slicer, cl, v_mid, &RingDirs::new(64), path)?.0;
    let r_mid = probe.iter().sum::<f64>() / 64.0;
    let n_seg = round_segments(TAU * r_mid / h).max(24);
    let hv = TAU * r_mid / n_seg as f64;
    // Sweep only where every section is star-shaped around the centerline
    // (a ray from it meets the surface once): beyond, the swept rings would
    // bridge concavities (a trochanter, the trochlear notch) and leave the
    // input's surface; the original ends are kept there instead.
    let room = 0.025 * arc;
    // (the two ends' searches and the input's mean edge are independent)
    let ((star0, star1), e0) = rayon::join(
        || {
            rayon::join(
                || star_shaped_from(slicer, cl, band[0], diaphysis[0] - room),
                || star_shaped_from(slicer, cl, band[1], diaphysis[1] + room),
            )
        },
        || mean_edge(mesh),
    );
    let star = [star0, star1];
    // (the cut planes' own check is on the cut curve: where it disagrees,
    // the band the bone kind gives)
    let ends = match cut_ends(mesh, cl, star, diaphysis, path) {
        Ok(ends) => ends,
        Err(_) => cut_ends(mesh, cl, band, diaphysis, path)?,
    };
    let n_rings = (((ends.vb - ends.va) / hv).round() as usize).max(4);
    let mut rings = ring_grid(
        slicer,
        cl,
        [ends.va, ends.vb],
        n_rings,
        n_seg,
        e0 > hv,
        path,
    )?;
    smooth_grid(&mut rings, e0, hv, max_smoothing);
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

/// One ring as [`ring_at`] gives it: the rays' radii, the crests, the corners.
type RingSamples = (Vec<f64>, Vec<Crest>, Vec<Corner>);

/// The samples of a ring as (angle, radius) pairs, by angle: the rays at
/// j/n turns or on their crests, and the corners.
fn ring_polygon((r, crests, corners): &RingSamples) -> Vec<(f64, f64)> {
    let n = r.len();
    let mut samples: Vec<(f64, f64)> = (0..n).map(|j| (j as f64 / n as f64 * TAU, r[j])).collect();
    for c in crests {
        samples[c.j] = (c.phi, c.r);
    }
    samples.extend(corners.iter().map(|c| (c.phi, c.r)));
    samples.sort_by(|x, y| x.0.total_cmp(&y.0));
    samples
}

/// The radius (mm) of the polygon of `samples` ([`ring_polygon`]) at angle `phi`.
fn polygon_radius(samples: &[(f64, f64)], phi: f64) -> f64 {
    let m = samples.len();
    let phi = (phi - samples[0].0).rem_euclid(TAU) + samples[0].0;
    let k = samples.partition_point(|s| s.0 <= phi).max(1) - 1;
    let (a, b) = (samples[k], samples[(k + 1) % m]);
    let at = |(f, r): (f64, f64)| DVec2::new(f.cos(), f.sin()) * r;
    ray_hit(&[[at(a), at(b)]], DVec2::new(phi.cos(), phi.sin())).unwrap_or(0.5 * (a.1 + b.1))
}

/// How far (mm, along the rays) the ring halfway between two rings may
/// lie from the surface interpolated between them before it is kept.
const MID_RING_TOLERANCE_MM: f64 = 0.15;

/// How many times the spacing between two rings may be halved.
const MID_RING_LEVELS: usize = 2;

/// Whether the ring `mid` halfway between rings `a` and `b` strays from the
/// surface interpolated between them: a sample of its polygon farther than
/// [`MID_RING_TOLERANCE_MM`] along its ray from the mean of theirs.
fn strays(a: &RingSamples, b: &RingSamples, mid: &RingSamples) -> bool {
    let (pa, pb) = (ring_polygon(a), ring_polygon(b));
    ring_polygon(mid).iter().any(|&(phi, r)| {
        (r - 0.5 * (polygon_radius(&pa, phi) + polygon_radius(&pb, phi))).abs()
            > MID_RING_TOLERANCE_MM
    })
}

/// The `n_rings − 1` rings strictly between the cut planes `v` (mm),
/// evenly spaced, each of `n_seg` rays ([`ring_at`]), and, for a `coarse`
/// mesh (edges longer than the rings' spacing: a finer one bends little
/// between two rings), rings halfway between two where the surface bends
/// between them: between two rings of
/// which one has corners ([`corner_samples`]: a coarse mesh, whose
/// vertices between the ring planes the interpolation between the rings
/// would cut across), the ring halfway is kept when it [`strays`] from the
/// interpolation, and the halves are checked again, [`MID_RING_LEVELS`]
/// times at most; the gaps beside the cut planes too, their sections taken
/// as rings.
fn ring_grid(
    slicer: &Slicer,
    cl: &Centerline,
    v: [f64; 2],
    n_rings: usize,
    n_seg: usize,
    coarse: bool,
    path: &Path,
) -> Result<Rings, ImportError> {
    let [va, vb] = v;
    let vs: Vec<f64> = (1..n_rings)
        .map(|k| va + (vb - va) * k as f64 / n_rings as f64)
        .collect();
    let dirs = RingDirs::new(n_seg);
    // Rings in parallel; the first failing ring (in order) is the error.
    let rings_at = |vs: &[f64]| -> Result<Vec<RingSamples>, ImportError> {
        vs.par_iter()
            .map(|&v| ring_at(slicer, cl, v, &dirs, path))
            .collect::<Vec<_>>()
            .into_iter()
            .collect()
    };
    let mut rings: Vec<(f64, RingSamples)> = vs.iter().copied().zip(rings_at(&vs)?).collect();
    if !coarse {
        return Ok(rings_of(rings, n_seg));
    }
    // The cut planes' sections as rings too, to check the gaps beside them
    // (the cut loops are the sections themselves; these are dropped after).
    let ends: Vec<(f64, RingSamples)> = [va, vb]
        .par_iter()
        .filter_map(|&v| ring_at(slicer, cl, v, &dirs, path).ok().map(|r| (v, r)))
        .collect();
    rings.extend(ends);
    rings.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The pairs (by the lower ring's arc length) still to check.
    let mut check: Vec<f64> = rings
        .windows(2)
        .filter(|w| !w[0].1.2.is_empty() || !w[1].1.2.is_empty())
        .map(|w| w[0].0)
        .collect();
    for _ in 0..MID_RING_LEVELS {
        if check.is_empty() {
            break;
        }
        let pairs: Vec<usize> = check
            .iter()
            .map(|v| rings.partition_point(|r| r.0 < *v))
            .collect();
        let mids: Vec<f64> = pairs
            .iter()
            .map(|&i| 0.5 * (rings[i].0 + rings[i + 1].0))
            .collect();
        let found = rings_at(&mids)?;
        let mut kept: Vec<(f64, RingSamples)> = Vec::new();
        check.clear();
        for ((&i, &v), mid) in pairs.iter().zip(&mids).zip(found) {
            if strays(&rings[i].1, &rings[i + 1].1, &mid) {
                check.push(rings[i].0);
                check.push(v);
                kept.push((v, mid));
            }
        }
        rings.extend(kept);
        rings.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    rings.retain(|r| r.0 != va && r.0 != vb);
    Ok(rings_of(rings, n_seg))
}

/// The rings of (arc length, samples) pairs, by arc length.
fn rings_of(rings: Vec<(f64, RingSamples)>, n_seg: usize) -> Rings {
    let (mut vs, mut grid, mut crests, mut corners) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (v, (r, c, k)) in rings {
        vs.push(v);
        grid.push(r);
        crests.push(c);
        corners.push(k);
    }
    Rings {
        vs,
        grid,
        n_seg,
        crests,
        corners,
    }
}

/// The mean edge length of `mesh`, mm.
fn mean_edge(mesh: &Mesh) -> f64 {
    let mut elen = 0.0;
    for t in &mesh.triangles {
        for k in 0..3 {
            elen += mesh.positions[t[k] as usize].distance(mesh.positions[t[(k + 1) % 3] as usize]);
        }
    }
    elen / (3 * mesh.triangles.len()).max(1) as f64
}

/// Smooth the facets away: the mean edge length `e0` of the original mesh
/// over the ring spacing `hv` (mm) sets the number of passes, around each
/// ring and then along the shaft; then every radius is brought back to
/// within `max_move` mm of the surface it was sampled on, so the shaft
/// keeps the input's surface (facets of a coarse mesh are rounded by at
/// most that much).
fn smooth_grid(rings: &mut Rings, e0: f64, hv: f64, max_move: f64) {
    let (grid, n_seg) = (&mut rings.grid, rings.n_seg);
    let sampled = grid.clone();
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
/// turns, or on its crest, and the corners added between them): the outer
/// shell, faces labelled `OuterCortex`, compacted; an error when it is not
/// a valid solid. Consecutive rings are zipped by angle ([`zip`]), as the
/// cut loops are to the first and last ring: a crest that moves to the next
/// sample between two rings stays an edge, and rings of different sample
/// counts join.
fn stitch(cl: &Centerline, ends: Ends, rings: &Rings, path: &Path) -> Result<Mesh, ImportError> {
    let Ends {
        mut positions,
        prox,
        dist,
        va,
        vb,
    } = ends;
    let n_seg = rings.n_seg;
    let step = TAU / n_seg as f64;
    let (ca, _, aa, ba) = cl.frame_at(va);
    let (cb, _, ab, bb) = cl.frame_at(vb);
    // Each ring's sample angles and points (in parallel), numbered on from
    // the ends' vertices ring by ring.
    let ring_points: Vec<(Vec<f64>, Vec<DVec3>)> = rings
        .vs
        .par_iter()
        .zip(&rings.grid)
        .enumerate()
        .map(|(i, (&v, r))| {
            let mut samples: Vec<(f64, f64)> = (0..n_seg)
                .map(|j| (j as f64 / n_seg as f64 * TAU, r[j]))
                .collect();
            for c in &rings.crests[i] {
                samples[c.j] = (c.phi, c.r);
            }
            samples.extend(rings.corners[i].iter().map(|c| (c.phi, c.r)));
            samples.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (c, _, a, b) = cl.frame_at(v);
            let points = samples
                .iter()
                .map(|(f, x)| c + a * (x * f.cos()) + b * (x * f.sin()))
                .collect();
            (samples.into_iter().map(|s| s.0).collect(), points)
        })
        .collect();
    let mut ring_angles: Vec<Vec<f64>> = Vec::with_capacity(rings.vs.len());
    let mut ring_ids: Vec<Vec<u32>> = Vec::with_capacity(rings.vs.len());
    for (angles, points) in ring_points {
        let base = positions.len() as u32;
        ring_ids.push((base..base + points.len() as u32).collect());
        positions.extend(points);
        ring_angles.push(angles);
    }
    let mut tris: Vec<[u32; 3]> = Vec::new();
    tris.extend_from_slice(&prox.tris);
    tris.extend_from_slice(&dist.tris);
    // (each pair of rings zipped on its own, joined in ring order)
    let zipped: Vec<Vec<[u32; 3]>> = (0..rings.vs.len() - 1)
        .into_par_iter()
        .map(|i| {
            let mut t = Vec::new();
            zip(
                &ring_ids[i],
                &ring_angles[i],
                &ring_ids[i + 1],
                &ring_angles[i + 1],
                &positions,
                step,
                &mut t,
            );
            t
        })
        .collect();
    for t in zipped {
        tris.extend(t);
    }
    let ang_of = |ids: &[u32], c: DVec3, a: DVec3, b: DVec3| -> Vec<f64> {
        ids.iter()
            .map(|&v| {
                let p = positions[v as usize] - c;
                p.dot(b).atan2(p.dot(a)).rem_euclid(TAU)
            })
            .collect()
    };
    let pa = ang_of(&prox.lp, ca, aa, ba);
    let pd = ang_of(&dist.lp, cb, ab, bb);
    let last = rings.vs.len() - 1;
    zip(
        &prox.lp,
        &pa,
        &ring_ids[0],
        &ring_angles[0],
        &positions,
        step,
        &mut tris,
    );
    zip(
        &ring_ids[last],
        &ring_angles[last],
        &dist.lp,
        &pd,
        &positions,
        step,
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

    /// A section with corners closer together than the ring's samples: a
    /// circle of 5 mm (60 facets) with a crest 1.5 mm high and 4° wide, and
    /// a notch 1.5 mm deep whose walls are nearly radial. One sample per
    /// ray, even moved onto the crests, cuts across them by more than a
    /// millimetre; with the corners added, every vertex of the section is
    /// within the tolerance of the ring, and the ring's angles increase.
    /// The closed polygon `section`'s segments, the radii of `n` evenly
    /// spaced rays from the origin, the ring of (φ, r) samples with the
    /// crests moved onto ([`crest_samples`]) and the crests.
    #[allow(clippy::type_complexity)]
    fn crest_ring(
        section: &[DVec2],
        n: usize,
    ) -> (Vec<[DVec2; 2]>, Vec<f64>, Vec<(f64, f64)>, Vec<Crest>) {
        let m = section.len();
        let segs: Vec<[DVec2; 2]> = (0..m).map(|k| [section[k], section[(k + 1) % m]]).collect();
        let r: Vec<f64> = (0..n)
            .map(|j| {
                let phi = j as f64 / n as f64 * TAU;
                ray_hit(&segs, DVec2::new(phi.cos(), phi.sin())).unwrap()
            })
            .collect();
        let mut ring: Vec<(f64, f64)> = (0..n).map(|j| (j as f64 / n as f64 * TAU, r[j])).collect();
        let crests = crest_samples(&segs, &r, CREST_TOLERANCE_MM);
        for c in &crests {
            ring[c.j] = (c.phi, c.r);
        }
        (segs, r, ring, crests)
    }

    #[test]
    fn rings_add_the_corners_their_samples_cannot_reach() {
        let mut section: Vec<DVec2> = Vec::new();
        let at = |deg: f64, r: f64| DVec2::new(deg.to_radians().cos(), deg.to_radians().sin()) * r;
        for k in 0..60 {
            let deg = k as f64 * 6.0;
            section.push(at(deg, 5.0));
            if k == 10 {
                // the crest, between 60° and 66°
                section.extend([at(62.0, 5.0), at(63.0, 6.5), at(64.0, 5.0)]);
            }
            if k == 40 {
                // the notch, between 240° and 246°
                section.extend([
                    at(242.0, 5.0),
                    at(242.2, 3.5),
                    at(243.8, 3.5),
                    at(244.0, 5.0),
                ]);
            }
        }
        let (segs, r, mut ring, crests) = crest_ring(&section, 24);
        let before = worst(&section, &ring);
        let corners = corner_samples(&segs, &r, &crests, CORNER_TOLERANCE_MM, CORNER_GAP_MM);
        ring.extend(corners.iter().map(|c| (c.phi, c.r)));
        ring.sort_by(|a, b| a.0.total_cmp(&b.0));
        let after = worst(&section, &ring);
        assert!(before > 1.0, "{before}");
        assert!(after <= CORNER_TOLERANCE_MM, "{before} → {after}");
        assert!(corners.len() <= 7, "{corners:?}");
        for w in ring.windows(2) {
            assert!(w[1].0 > w[0].0, "{ring:?}");
        }
        assert!(ring[ring.len() - 1].0 < ring[0].0 + TAU);
    }

    /// Distance from `p` to the closed polygon of `ring` ((angle, radius) pairs).
    fn to_ring(p: DVec2, ring: &[(f64, f64)]) -> f64 {
        let at = |(f, r): (f64, f64)| DVec2::new(f.cos(), f.sin()) * r;
        (0..ring.len())
            .map(|k| to_segment(p, at(ring[k]), at(ring[(k + 1) % ring.len()])))
            .fold(f64::MAX, f64::min)
    }

    /// A section that overhangs beside a near-radial wall (a coarse mesh's
    /// facet a degree past radial): the valley at 241° is followed by a
    /// corner at 240.3°, 2 mm farther out. Rays see the valley and then the
    /// far wall; the ring through the envelope's corners keeps to every
    /// part of the section they see (points along its segments, the
    /// overhang's hidden facet aside), where a ring through the vertices in
    /// angle order would cut from the valley across the far wall.
    #[test]
    fn a_ring_follows_what_the_rays_see_of_an_overhang() {
        let at = |deg: f64, r: f64| DVec2::new(deg.to_radians().cos(), deg.to_radians().sin()) * r;
        let mut section: Vec<DVec2> = (0..40).map(|k| at(k as f64 * 6.0, 5.0)).collect();
        section.extend([
            at(241.0, 4.0),
            at(240.3, 6.0),
            at(250.0, 6.0),
            at(252.0, 5.0),
        ]);
        section.extend((43..60).map(|k| at(k as f64 * 6.0, 5.0)));
        let (segs, r, mut ring, crests) = crest_ring(&section, 24);
        let corners = corner_samples(&segs, &r, &crests, CORNER_TOLERANCE_MM, CORNER_GAP_MM);
        ring.extend(corners.iter().map(|c| (c.phi, c.r)));
        ring.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in ring.windows(2) {
            assert!(w[1].0 > w[0].0, "{ring:?}");
        }
        let hidden = [at(241.0, 4.0), at(240.3, 6.0)];
        let mut worst: f64 = 0.0;
        for s in &segs {
            if s[0] == hidden[0] && s[1] == hidden[1] {
                continue;
            }
            for k in 0..=20 {
                let p = s[0] + (s[1] - s[0]) * (k as f64 / 20.0);
                worst = worst.max(to_ring(p, &ring));
            }
        }
        assert!(worst <= CORNER_TOLERANCE_MM + 0.01, "{worst}: {ring:?}");
    }
}
