//! Rays from the centerline in a normal plane to the section's segments:
//! the radius of the first crossing along each of `n` evenly spaced
//! directions, each segment tried only against the rays its angle can
//! reach (what `shaft::ray_hit` gives per ray, at a few rays per segment).

use crate::bone::canal::floor_i64;
use glam::DVec2;
use std::f64::consts::{FRAC_PI_2, TAU};

/// The direction of ray `j` of `n`: φ = j/n turns.
#[inline]
pub(super) fn ray_dir(j: usize, n: usize) -> DVec2 {
    let phi = j as f64 / n as f64 * TAU;
    DVec2::new(phi.cos(), phi.sin())
}

/// The directions of a ring's `n` samples, computed once per ring size
/// and shared by every ring (a ring asked a sine and a cosine of the same
/// few hundred angles four times, 2 % of an import's time): bit for bit
/// the vectors each use computed itself.
pub(super) struct RingDirs {
    /// [`ray_dir`]`(j, n)`, j in 0..n: the rays, and the samples'
    /// directions where [`super::shaft`]'s corners are looked for.
    pub ray: Vec<DVec2>,
    /// (cos, sin) of j · (2π / n), j in 0..=n: the samples' directions
    /// where its crests are looked for (the last one a turn on).
    pub uniform: Vec<DVec2>,
}

impl RingDirs {
    /// The directions of rings of `n` samples.
    pub(super) fn new(n: usize) -> RingDirs {
        let step = TAU / n as f64;
        RingDirs {
            ray: (0..n).map(|j| ray_dir(j, n)).collect(),
            uniform: (0..=n)
                .map(|j| {
                    let phi = j as f64 * step;
                    DVec2::new(phi.cos(), phi.sin())
                })
                .collect(),
        }
    }
}

/// The radius of the crossing of the ray from the origin along `d` with the
/// segment `s`, if they cross: the test `shaft::ray_hit` makes of each
/// segment, with its tolerances (the tests hold the two equal).
#[inline]
fn segment_hit(s: &[DVec2; 2], d: DVec2) -> Option<f64> {
    let (p, q) = (s[0], s[1]);
    let e = q - p;
    let den = d.perp_dot(e);
    if den.abs() < 1e-15 {
        return None;
    }
    let t = p.perp_dot(e) / den; // along the ray from the origin
    let u = p.perp_dot(d) / den; // along the segment
    (t > 1e-9 && (-1e-12..=1.0 + 1e-12).contains(&u)).then_some(t)
}

/// A segment of a section seen from the origin: the angle it turns
/// through (signed, radians: `atan2(p × q, p · q)`) and the polar angles of
/// its two ends in [0, 2π). Computed once per segment for the rays
/// ([`ray_hits_given`]) and the section's vertices (`shaft::section_by_angle`).
#[derive(Clone, Copy, Debug)]
pub(super) struct SegmentAngles {
    pub turn: f64,
    pub ends: [f64; 2],
}

/// The [`SegmentAngles`] of each of `segs`.
pub(super) fn segment_angles(segs: &[[DVec2; 2]]) -> Vec<SegmentAngles> {
    segs.iter()
        .map(|&[p, q]| SegmentAngles {
            turn: p.perp_dot(q).atan2(p.dot(q)),
            ends: [p, q].map(|e| e.y.atan2(e.x).rem_euclid(TAU)),
        })
        .collect()
}

/// [`ray_hits_given`] computing the segments' angles itself.
#[cfg(test)]
pub(super) fn ray_hits(segs: &[[DVec2; 2]], n: usize) -> Vec<Option<f64>> {
    ray_hits_given(segs, &segment_angles(segs), &RingDirs::new(n).ray)
}

/// For each of the `n` rays from the origin along [`ray_dir`]`(j, n)`, the
/// radius of its first crossing with the 2D segments `segs` (mm), `None`
/// where it meets none: bit for bit what `ray_hit(segs, ray_dir(j, n))`
/// gives (the least of the same crossings). A segment is tried only
/// against the rays within one ray spacing of its angular extent around
/// the origin, unless it spans more than a quarter turn or an end lies
/// within 1/1000 of its length of the origin (then against every ray):
/// the rays it leaves out miss it by far more than the crossing test's
/// tolerance. `angles` are the segments' [`segment_angles`], `dirs` the
/// rays' directions ([`RingDirs::ray`], n of them).
pub(super) fn ray_hits_given(
    segs: &[[DVec2; 2]],
    angles: &[SegmentAngles],
    dirs: &[DVec2],
) -> Vec<Option<f64>> {
    let n = dirs.len();
    let mut best: Vec<Option<f64>> = vec![None; n];
    let step = TAU / n.max(1) as f64;
    let mut try_ray = |s: &[DVec2; 2], j: usize| {
        if let Some(t) = segment_hit(s, dirs[j])
            && best[j].is_none_or(|b| t < b)
        {
            best[j] = Some(t);
        }
    };
    for (s, angle) in segs.iter().zip(angles) {
        let (p, q) = (s[0], s[1]);
        let len = (q - p).length();
        let turn = angle.turn;
        if !(p.length() > 1e-3 * len && q.length() > 1e-3 * len && turn.abs() <= FRAC_PI_2) {
            for j in 0..n {
                try_ray(s, j);
            }
            continue;
        }
        // The extent from the end the segment starts at counter-clockwise.
        // (the angle of the end it turns from)
        let a0 = angle.ends[usize::from(turn < 0.0)];
        let lo = floor_i64((a0 - step) / step);
        let hi = floor_i64((a0 + turn.abs() + step) / step) + 1;
        for k in lo..=hi.min(lo + n as i64 - 1) {
            try_ray(s, k.rem_euclid(n as i64) as usize);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::super::shaft::ray_hit;
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn ray_hits_are_ray_hit_per_ray() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(6);
        for case in 0..300 {
            let n = rng.random_range(3..200usize);
            let m = rng.random_range(0..120usize);
            let segs: Vec<[DVec2; 2]> = match case % 3 {
                // A closed star-shaped section with a bumpy radius.
                0 => (0..m.max(3))
                    .map(|i| {
                        let at = |i: usize| {
                            let a = i as f64 / m.max(3) as f64 * TAU;
                            let r = 10.0 + 2.0 * (3.0 * a).sin() + rng_r(i);
                            DVec2::new(r * a.cos(), r * a.sin())
                        };
                        [at(i), at(i + 1)]
                    })
                    .collect(),
                // Random segments, some through or near the origin, some on a ray's line.
                _ => (0..m)
                    .map(|_| {
                        let p = DVec2::new(
                            rng.random_range(-20.0..20.0),
                            rng.random_range(-20.0..20.0),
                        );
                        let q = match rng.random_range(0..4) {
                            0 => -p * rng.random_range(0.0..2.0),
                            1 => ray_dir(rng.random_range(0..n), n) * rng.random_range(0.0..30.0),
                            _ => DVec2::new(
                                rng.random_range(-20.0..20.0),
                                rng.random_range(-20.0..20.0),
                            ),
                        };
                        [p, q]
                    })
                    .collect(),
            };
            let want: Vec<Option<f64>> = (0..n).map(|j| ray_hit(&segs, ray_dir(j, n))).collect();
            let got = ray_hits(&segs, n);
            assert_eq!(
                got.iter().map(|h| h.map(f64::to_bits)).collect::<Vec<_>>(),
                want.iter().map(|h| h.map(f64::to_bits)).collect::<Vec<_>>(),
                "case {case}"
            );
        }
    }

    /// A deterministic wobble of the test section's radius.
    fn rng_r(i: usize) -> f64 {
        ((i * 7919) % 13) as f64 * 0.01
    }
}
