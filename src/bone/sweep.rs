//! Swept surfaces: rings of star-shaped sections in the normal planes of a
//! centerline, joined into a closed, outward-oriented mesh with a pole
//! vertex at each end. Every procedural and imported shaft is built this
//! way, so each section is star-shaped around its ring centre by
//! construction and the (φ, v) chart cannot fold.

use super::Centerline;
use crate::mesh::{Label, Mesh};
use glam::DVec3;
use std::f64::consts::TAU;

/// One ring: arc length `v`, the ring centre's offset `(a, b)` from the
/// centerline in the frame (anterior, binormal), and one radius per angle
/// φ_j = 2πj/n measured from that centre.
#[derive(Clone, Debug)]
pub(crate) struct Ring {
    pub v: f64,
    pub center: [f64; 2],
    pub r: Vec<f64>,
}

/// The position of ring sample j, given the ring's frame `(c, a, b)`
/// (centre, anterior, binormal at `ring.v`).
fn ring_point_in(ring: &Ring, j: usize, (c, a, b): (DVec3, DVec3, DVec3)) -> DVec3 {
    let n = ring.r.len();
    let phi = j as f64 / n as f64 * TAU;
    c + a * (ring.center[0] + ring.r[j] * phi.cos()) + b * (ring.center[1] + ring.r[j] * phi.sin())
}

/// Positions of the ring vertices (the frame found once per ring).
pub(crate) fn ring_points(cl: &Centerline, ring: &Ring) -> Vec<DVec3> {
    let (c, _, a, b) = cl.frame_at(ring.v);
    (0..ring.r.len())
        .map(|j| ring_point_in(ring, j, (c, a, b)))
        .collect()
}

/// Sweep `rings` (proximal first, every ring with the same number of
/// samples) into a closed mesh with poles `pole0` (before the first ring)
/// and `pole1` (after the last). Outward for a solid.
pub(crate) fn sweep(
    cl: &Centerline,
    rings: &[Ring],
    pole0: DVec3,
    pole1: DVec3,
    label: Label,
) -> Mesh {
    let n = rings[0].r.len();
    let mut pos = Vec::with_capacity(rings.len() * n + 2);
    pos.push(pole0);
    for r in rings {
        pos.extend(ring_points(cl, r));
    }
    pos.push(pole1);
    let nn = n as u32;
    let ring = |i: usize, j: usize| 1 + (i as u32) * nn + (j as u32 % nn);
    let mut tri = Vec::with_capacity(2 * n * rings.len());
    for j in 0..n {
        tri.push([0, ring(0, j + 1), ring(0, j)]);
    }
    for i in 0..rings.len() - 1 {
        for j in 0..n {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j + 1),
                ring(i + 1, j),
            );
            // Split each quad along its shorter diagonal.
            let ac = pos[a as usize].distance_squared(pos[c as usize]);
            let bd = pos[b as usize].distance_squared(pos[d as usize]);
            if ac <= bd {
                tri.push([a, b, c]);
                tri.push([a, c, d]);
            } else {
                tri.push([a, b, d]);
                tri.push([b, c, d]);
            }
        }
    }
    let last = pos.len() as u32 - 1;
    let i = rings.len() - 1;
    for j in 0..n {
        tri.push([ring(i, j), ring(i, j + 1), last]);
    }
    Mesh::new(pos, tri, label)
}

/// Circular moving average of a ring's radii, `passes` times (3-tap).
pub(crate) fn smooth_circular(r: &mut [f64], passes: usize) {
    let n = r.len();
    for _ in 0..passes {
        let old = r.to_vec();
        for j in 0..n {
            r[j] = 0.25 * old[(j + n - 1) % n] + 0.5 * old[j] + 0.25 * old[(j + 1) % n];
        }
    }
}

/// Round a segment count up to a multiple of 4 (so φ = 0, π/2, π, 3π/2 are sampled), at least 12.
pub(crate) fn round_segments(n: f64) -> usize {
    let n = if n.is_finite() {
        n.clamp(12.0, 8192.0)
    } else {
        12.0
    };
    (n / 4.0).round().max(3.0) as usize * 4
}
