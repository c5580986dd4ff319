//! The original ends of the bone: the mesh is cut by two planes normal to
//! the centerline, the parts beyond them kept, and their boundary loops
//! zipped to the swept shaft.

use super::{ImportError, shaft_error};
use crate::bone::Centerline;
use crate::mesh::Mesh;
use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use std::f64::consts::TAU;
use std::path::Path;

/// The centerline's frame at one arc length (mm): the point, the unit
/// tangent (the cut plane's normal) and the two unit normals (φ = 0 and
/// φ = 90°).
pub(super) struct Frame {
    /// Centerline point, mm.
    pub c: DVec3,
    /// Unit tangent, distal.
    pub t: DVec3,
    /// Unit normal at φ = 0.
    pub a: DVec3,
    /// Unit normal at φ = 90°.
    pub b: DVec3,
}

impl Frame {
    /// The frame of `cl` at arc length `v`, mm.
    pub fn at(cl: &Centerline, v: f64) -> Frame {
        let (c, t, a, b) = cl.frame_at(v);
        Frame { c, t, a, b }
    }
}

/// The result of cutting a mesh with a plane: the kept faces and the boundary loop.
pub(super) struct Cut {
    /// Kept triangles (indices into `positions`).
    pub tris: Vec<[u32; 3]>,
    /// Boundary loop vertex ids in increasing φ.
    pub lp: Vec<u32>,
}

/// Keep the part of `mesh` where `keep_sign * (p − f.c)·f.t > 0`; new
/// vertices (on the cut edges, mm) go to `extra`, whose first vertex has
/// id `base` (the mesh's own keep theirs). Fails with the reason when the
/// plane meets the surface in anything but one loop star-shaped around the
/// centerline.
fn cut_part(
    mesh: &Mesh,
    extra: &mut Vec<DVec3>,
    base: u32,
    f: &Frame,
    keep_sign: f64,
) -> Result<Cut, String> {
    let (c, n, a, b) = (f.c, f.t, f.a, f.b);
    let d: Vec<f64> = mesh
        .positions
        .par_iter()
        .map(|p| keep_sign * (*p - c).dot(n))
        .collect();
    let mut edge_vid: FxHashMap<(u32, u32), u32> = FxHashMap::default();
    let mut tris = Vec::new();
    let mut bedges: Vec<(u32, u32)> = Vec::new();
    let mut point_on = |i: u32, j: u32, extra: &mut Vec<DVec3>| -> u32 {
        let k = (i.min(j), i.max(j));
        *edge_vid.entry(k).or_insert_with(|| {
            let (pi, pj) = (mesh.positions[k.0 as usize], mesh.positions[k.1 as usize]);
            let (di, dj) = (d[k.0 as usize], d[k.1 as usize]);
            extra.push(pi + (pj - pi) * (di / (di - dj)));
            base + extra.len() as u32 - 1
        })
    };
    for t in &mesh.triangles {
        let inside = t.map(|v| d[v as usize] > 0.0);
        let cnt = inside.iter().filter(|x| **x).count();
        match cnt {
            3 => tris.push(*t),
            0 => {}
            1 => {
                let k = (0..3).find(|&k| inside[k]).unwrap();
                let (p0, p1, p2) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let x01 = point_on(p0, p1, extra);
                let x20 = point_on(p2, p0, extra);
                tris.push([p0, x01, x20]);
                bedges.push((x01, x20));
            }
            _ => {
                let k = (0..3).find(|&k| !inside[k]).unwrap();
                let (q, p1, p2) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let xq1 = point_on(q, p1, extra);
                let x2q = point_on(p2, q, extra);
                tris.push([xq1, p1, p2]);
                tris.push([xq1, p2, x2q]);
                bedges.push((x2q, xq1));
            }
        }
    }
    // The boundary loop: one cycle, star-shaped around the centerline.
    let next: FxHashMap<u32, u32> = bedges.iter().copied().collect();
    if next.len() != bedges.len() || bedges.is_empty() {
        return Err("the cut plane meets the surface in a non-simple curve".into());
    }
    let mut cyc = vec![bedges[0].0];
    let mut cur = bedges[0].1;
    while cur != bedges[0].0 {
        cyc.push(cur);
        cur = *next.get(&cur).ok_or("the cut curve is open")?;
        if cyc.len() > bedges.len() {
            return Err("the cut curve does not close".into());
        }
    }
    if cyc.len() != bedges.len() {
        return Err(format!(
            "the cut plane meets the surface in {} or more curves",
            2
        ));
    }
    // (the loop's vertices are all new ones)
    let ang = |v: u32| {
        let p = extra[(v - base) as usize] - c;
        p.dot(b).atan2(p.dot(a)).rem_euclid(TAU)
    };
    // The boundary edges run with decreasing φ on the proximal part (kept side below), increasing on the distal.
    let mut lp = cyc.clone();
    if keep_sign < 0.0 {
        lp.reverse();
    }
    // Rotate to start at the smallest angle and check monotonicity.
    let start = (0..lp.len())
        .min_by(|&i, &j| ang(lp[i]).total_cmp(&ang(lp[j])))
        .unwrap();
    lp.rotate_left(start);
    let backwards = lp.windows(2).filter(|w| ang(w[1]) <= ang(w[0])).count();
    if backwards > 0 {
        return Err(format!(
            "the cross-section is not star-shaped around the centerline ({backwards} of {} boundary points turn back)",
            lp.len()
        ));
    }
    Ok(Cut { tris, lp })
}

/// Zip two loops (`a` proximal, `b` distal), both in increasing φ starting
/// near φ = 0, with their angles `aa`, `ba` (radians) and the vertices'
/// `positions` (mm): the strip's triangles go to `out`. Each step adds the
/// next vertex of one loop: the one with the smaller angle, or, when the
/// two next angles are within `slack` radians, the one whose new edge
/// across the strip is the shorter (so the strip's edges follow a crest or
/// a near-radial wall that shifts in angle from one loop to the next).
pub(super) fn zip(
    a: &[u32],
    aa: &[f64],
    b: &[u32],
    ba: &[f64],
    positions: &[DVec3],
    slack: f64,
    out: &mut Vec<[u32; 3]>,
) {
    let (na, nb) = (a.len(), b.len());
    let (mut i, mut j) = (0usize, 0usize);
    let angle =
        |angles: &[f64], k: usize| angles[k % angles.len()] + TAU * (k / angles.len()) as f64;
    let d2 = |p: u32, q: u32| positions[p as usize].distance_squared(positions[q as usize]);
    // Start both at their first element; close the strip with the first ones again.
    while i < na || j < nb {
        let adv_a = if i >= na {
            false
        } else if j >= nb {
            true
        } else {
            let (ta, tb) = (angle(aa, i + 1), angle(ba, j + 1));
            if (ta - tb).abs() <= slack {
                d2(a[(i + 1) % na], b[j % nb]) < d2(a[i % na], b[(j + 1) % nb])
            } else {
                ta < tb
            }
        };
        if adv_a {
            out.push([a[i % na], a[(i + 1) % na], b[j % nb]]);
            i += 1;
        } else {
            out.push([a[i % na], b[(j + 1) % nb], b[j % nb]]);
            j += 1;
        }
    }
}

/// The plane offset nearest after `v` (mm, in steps of 0.0137 mm, at most 50)
/// whose plane passes no vertex of `mesh` closer than 1e-3 mm.
fn clear_plane(mesh: &Mesh, cl: &Centerline, v: f64) -> f64 {
    let mut v = v;
    for _ in 0..50 {
        let (c, t, _, _) = cl.frame_at(v);
        if mesh
            .positions
            .iter()
            .all(|p| ((*p - c).dot(t)).abs() > 1e-3)
        {
            break;
        }
        v += 0.0137;
    }
    v
}

/// The two cut ends of the bone.
pub(super) struct Ends {
    /// The mesh's vertices followed by the vertices the cuts created, mm.
    pub positions: Vec<DVec3>,
    /// The proximal part (below `va`) and its boundary loop.
    pub prox: Cut,
    /// The distal part (beyond `vb`) and its boundary loop.
    pub dist: Cut,
    /// Arc length of the proximal cut plane, mm.
    pub va: f64,
    /// Arc length of the distal cut plane, mm.
    pub vb: f64,
}

/// Cut planes: as far out as the `band` (mm of arc length) allows while the
/// section stays star-shaped, moving inwards by 1 % of the arc length until
/// a cut succeeds, at the latest 2.5 % of the arc length before the
/// `diaphysis` (mm).
pub(super) fn cut_ends(
    mesh: &Mesh,
    cl: &Centerline,
    band: [f64; 2],
    diaphysis: [f64; 2],
    path: &Path,
) -> Result<Ends, ImportError> {
    let arc = cl.length();
    let room = 0.025 * arc;
    let n0 = mesh.positions.len() as u32;
    // The two ends are cut independently, in parallel, each adding its new
    // vertices to a list of its own; the proximal cut's error comes first.
    // Then the mesh's vertices, the proximal cut's and the distal cut's
    // (as one list they would be added to in that order, the distal
    // part's failed attempts included).
    let (prox, dist) = rayon::join(
        || {
            let mut extra = Vec::new();
            let mut va = clear_plane(mesh, cl, band[0]);
            loop {
                match cut_part(mesh, &mut extra, n0, &Frame::at(cl, va), -1.0) {
                    Ok(cut) => break Ok((cut, va, extra)),
                    Err(d) if va + 0.01 * arc > diaphysis[0] - room => {
                        break Err(shaft_error(path, va, d));
                    }
                    Err(_) => {
                        extra.clear();
                        va = clear_plane(mesh, cl, va + 0.01 * arc);
                    }
                }
            }
        },
        || {
            let mut extra = Vec::new();
            let mut vb = clear_plane(mesh, cl, band[1]);
            loop {
                match cut_part(mesh, &mut extra, n0, &Frame::at(cl, vb), 1.0) {
                    Ok(cut) => break Ok((cut, vb, extra)),
                    Err(d) if vb - 0.01 * arc < diaphysis[1] + room => {
                        break Err(shaft_error(path, vb, d));
                    }
                    Err(_) => {
                        vb = clear_plane(mesh, cl, vb - 0.01 * arc);
                    }
                }
            }
        },
    );
    let (prox, va, extra_p) = prox?;
    let (mut dist, vb, extra_d) = dist?;
    let shift = extra_p.len() as u32;
    let moved = |v: &mut u32| {
        if *v >= n0 {
            *v += shift;
        }
    };
    dist.tris.iter_mut().flatten().for_each(moved);
    dist.lp.iter_mut().for_each(moved);
    let mut positions = Vec::with_capacity(mesh.positions.len() + extra_p.len() + extra_d.len());
    positions.extend_from_slice(&mesh.positions);
    positions.extend(extra_p);
    positions.extend(extra_d);
    Ok(Ends {
        positions,
        prox,
        dist,
        va,
        vb,
    })
}
