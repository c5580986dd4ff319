//! The bone's centerline: a polyline from the proximal to the distal end,
//! with rotation-minimising frames, and the map from a point in space to
//! (v, φ) — arc length along the centerline and angle around it.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A centerline polyline with arc lengths, tangents and rotation-minimising frames.
///
/// All arrays have one entry per point. `v` (arc length, mm) is 0 at the
/// proximal end and increases distally. At each point the frame
/// (`anterior`, `binormal`, `tangent`) is right-handed and orthonormal;
/// φ = 0 along `anterior` and increases towards `binormal`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Centerline {
    /// Points, mm, proximal first. At least two.
    pub points: Vec<DVec3>,
    /// Arc length at each point, mm; `arc[0] == 0`, strictly increasing.
    pub arc: Vec<f64>,
    /// Unit tangent at each point (mean of the adjacent segment directions), pointing distally.
    pub tangents: Vec<DVec3>,
    /// Unit anterior direction at each point, orthogonal to the tangent (φ = 0).
    pub anterior: Vec<DVec3>,
}

/// Where a point sits relative to the centerline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxialCoord {
    /// Arc length, mm.
    pub v: f64,
    /// Angle around the centerline, radians in (−π, π].
    pub phi: f64,
    /// Distance from the centerline in the normal plane, mm.
    pub radius: f64,
}

impl Centerline {
    /// A centerline through `points` (proximal first), with the first frame's
    /// anterior direction taken from `anterior0` (made orthogonal to the first
    /// tangent) and propagated by the double-reflection method (Wang et al. 2008).
    /// Returns `None` for fewer than two points, repeated points, or an
    /// anterior direction parallel to the first tangent.
    pub fn new(points: Vec<DVec3>, anterior0: DVec3) -> Option<Centerline> {
        if points.len() < 2 {
            return None;
        }
        let mut arc = vec![0.0];
        for w in points.windows(2) {
            let d = w[1].distance(w[0]);
            if !(d > 1e-9) {
                return None;
            }
            arc.push(arc.last().unwrap() + d);
        }
        let n = points.len();
        let seg: Vec<DVec3> = points
            .windows(2)
            .map(|w| (w[1] - w[0]).normalize())
            .collect();
        let tangents: Vec<DVec3> = (0..n)
            .map(|i| {
                let a = seg[i.saturating_sub(1).min(n - 2)];
                let b = seg[i.min(n - 2)];
                (a + b).try_normalize().unwrap_or(b)
            })
            .collect();
        let a0 = (anterior0 - tangents[0] * anterior0.dot(tangents[0])).try_normalize()?;
        let mut anterior = vec![a0];
        for i in 0..n - 1 {
            let r = anterior[i];
            let v1 = points[i + 1] - points[i];
            let c1 = v1.dot(v1);
            let r_l = r - v1 * (2.0 / c1 * v1.dot(r));
            let t_l = tangents[i] - v1 * (2.0 / c1 * v1.dot(tangents[i]));
            let v2 = tangents[i + 1] - t_l;
            let c2 = v2.dot(v2);
            let next = if c2 > 1e-30 {
                r_l - v2 * (2.0 / c2 * v2.dot(r_l))
            } else {
                r_l
            };
            let next = (next - tangents[i + 1] * next.dot(tangents[i + 1])).normalize();
            anterior.push(next);
        }
        Some(Centerline {
            points,
            arc,
            tangents,
            anterior,
        })
    }

    /// Total arc length, mm.
    pub fn length(&self) -> f64 {
        *self.arc.last().unwrap()
    }

    fn segment_at(&self, v: f64) -> (usize, f64) {
        let n = self.arc.len();
        let i = match self.arc.binary_search_by(|a| a.total_cmp(&v)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let s = ((v - self.arc[i]) / (self.arc[i + 1] - self.arc[i])).clamp(0.0, 1.0);
        (i, s)
    }

    /// Point, tangent, anterior and binormal at arc length `v` (clamped to the ends).
    pub fn frame_at(&self, v: f64) -> (DVec3, DVec3, DVec3, DVec3) {
        let (i, s) = self.segment_at(v);
        let p = self.points[i].lerp(self.points[i + 1], s);
        let t = self.tangents[i].lerp(self.tangents[i + 1], s).normalize();
        let a = self.anterior[i].lerp(self.anterior[i + 1], s);
        let a = (a - t * a.dot(t)).normalize();
        (p, t, a, t.cross(a))
    }

    /// The point at (v, φ, radius): inverse of [`Centerline::locate`].
    pub fn point(&self, v: f64, phi: f64, radius: f64) -> DVec3 {
        let (c, _, a, b) = self.frame_at(v);
        c + (a * phi.cos() + b * phi.sin()) * radius
    }

    /// (v, φ, radius) of `p`: `v` is where the normal plane of the smoothly
    /// interpolated centerline passes through `p`, searched over the segments
    /// that overlap `[v_lo, v_hi]`. `None` when no normal plane in that range
    /// contains the point.
    pub fn locate(&self, p: DVec3, v_lo: f64, v_hi: f64) -> Option<AxialCoord> {
        let (i0, i_end) = self.segment_range(v_lo, v_hi);
        // f(v) = (p − C(v))·T(v) decreases through zero where the normal plane holds p.
        // At the points it is a dot product; inside a segment C and T are interpolated.
        let mut best: Option<(f64, f64)> = None; // (distance², v)
        let mut fa = self.f_at(p, i0);
        for i in i0..i_end {
            let fb = self.f_at(p, i + 1);
            if let Some((d2, v)) = self.crossing(p, i, fa, fb)
                && best.is_none_or(|(bd, _)| d2 < bd)
            {
                best = Some((d2, v));
            }
            fa = fb;
        }
        Some(self.coord(p, best?.1))
    }

    /// The segments `[i0, i_end)` that `locate` searches for `[v_lo, v_hi]`.
    fn segment_range(&self, v_lo: f64, v_hi: f64) -> (usize, usize) {
        let n = self.arc.len();
        let i0 = self.arc.partition_point(|&a| a < v_lo).saturating_sub(1);
        // Segments i with i + 1 a point and not arc[i] > v_hi (a NaN bound is no bound).
        let i_end = self
            .arc
            .partition_point(|&a| !(a > v_hi))
            .min(n - 1)
            .max(i0);
        (i0, i_end)
    }

    /// (p − C_i)·T_i at point i.
    #[inline]
    fn f_at(&self, p: DVec3, i: usize) -> f64 {
        (p - self.points[i]).dot(self.tangents[i])
    }

    /// Where segment i's normal planes pass through `p`, given f at its ends:
    /// (distance² from the centerline point, v), or `None` when f does not
    /// go from ≥ 0 to ≤ 0 along it.
    fn crossing(&self, p: DVec3, i: usize, f_here: f64, fb: f64) -> Option<(f64, f64)> {
        if !(f_here >= 0.0 && fb <= 0.0) {
            return None;
        }
        let (pa, pb) = (self.points[i], self.points[i + 1]);
        let (ta, tb) = (self.tangents[i], self.tangents[i + 1]);
        let f = |s: f64| (p - pa.lerp(pb, s)).dot(ta.lerp(tb, s).normalize());
        // Illinois regula falsi on s in [0, 1]; exact in one step when the tangents agree.
        let (mut a, mut b, mut ya, mut yb) = (0.0f64, 1.0f64, f_here, fb);
        let mut s = 0.0;
        let mut side = 0i8;
        for _ in 0..40 {
            if ya == yb {
                s = a;
                break;
            }
            s = (a * yb - b * ya) / (yb - ya);
            let ys = f(s);
            if ys.abs() < 1e-10 || (b - a) < 1e-12 {
                break;
            }
            if (ys > 0.0) == (ya > 0.0) {
                a = s;
                ya = ys;
                if side == 1 {
                    yb *= 0.5;
                }
                side = 1;
            } else {
                b = s;
                yb = ys;
                if side == -1 {
                    ya *= 0.5;
                }
                side = -1;
            }
        }
        let c = pa.lerp(pb, s);
        let d2 = (p - c).length_squared();
        let v = self.arc[i] + s * (self.arc[i + 1] - self.arc[i]);
        Some((d2, v))
    }

    /// (v, φ, radius) of `p` at arc length `v`.
    fn coord(&self, p: DVec3, v: f64) -> AxialCoord {
        let (c, _, a, b) = self.frame_at(v);
        let d = p - c;
        AxialCoord {
            v,
            phi: d.dot(b).atan2(d.dot(a)),
            radius: (d.dot(a).powi(2) + d.dot(b).powi(2)).sqrt(),
        }
    }

    /// A [`Locator`]: the same answers as [`Centerline::locate`], faster for
    /// many points (it skips the parts of the centerline that cannot hold
    /// the nearest crossing).
    pub fn locator(&self) -> Locator<'_> {
        let n = self.points.len();
        let blocks = (0..(n - 1).div_ceil(LOCATOR_BLOCK))
            .map(|k| {
                let pts = &self.points[k * LOCATOR_BLOCK..=((k + 1) * LOCATOR_BLOCK).min(n - 1)];
                let center = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
                let r = pts.iter().map(|q| q.distance(center)).fold(0.0, f64::max);
                // Padded for the rounding of lerp and of the distances.
                (center, r * (1.0 + 1e-12) + 1e-9)
            })
            .collect();
        Locator { cl: self, blocks }
    }
}

/// Segments per bounding sphere of a [`Locator`].
const LOCATOR_BLOCK: usize = 8;

/// [`Centerline::locate`] for many points: the centerline's segments in
/// blocks of eight, each with a bounding sphere of its points. The block
/// nearest the point is searched first; a block whose sphere is farther
/// than the best crossing so far cannot hold a nearer one and is skipped.
/// Ties go to the lower segment, as in the plain scan, so the answers are
/// the same bit for bit.
#[derive(Clone, Debug)]
pub struct Locator<'a> {
    cl: &'a Centerline,
    /// (centre, radius) per block of `LOCATOR_BLOCK` segments.
    blocks: Vec<(DVec3, f64)>,
}

impl Locator<'_> {
    /// The same as [`Centerline::locate`].
    pub fn locate(&self, p: DVec3, v_lo: f64, v_hi: f64) -> Option<AxialCoord> {
        let cl = self.cl;
        let (i0, i_end) = cl.segment_range(v_lo, v_hi);
        if i0 >= i_end {
            return None;
        }
        let (k0, k1) = (i0 / LOCATOR_BLOCK, (i_end - 1) / LOCATOR_BLOCK);
        let lower = |k: usize| {
            let (c, r) = self.blocks[k];
            (p.distance(c) - r).max(0.0)
        };
        // (distance², segment, v), the lowest segment among equal distances.
        let mut best: Option<(f64, usize, f64)> = None;
        let scan = |k: usize, best: &mut Option<(f64, usize, f64)>| {
            let lo = (k * LOCATOR_BLOCK).max(i0);
            let hi = ((k + 1) * LOCATOR_BLOCK).min(i_end);
            let mut fa = cl.f_at(p, lo);
            for i in lo..hi {
                let fb = cl.f_at(p, i + 1);
                if let Some((d2, v)) = cl.crossing(p, i, fa, fb)
                    && best.is_none_or(|(bd, bi, _)| d2 < bd || (d2 == bd && i < bi))
                {
                    *best = Some((d2, i, v));
                }
                fa = fb;
            }
        };
        // Each block's lower bound once; the nearest block first (the first
        // of equal ones).
        // (on the stack for up to 64 blocks: no allocation per query)
        let mut stack = [0.0f64; 64];
        let mut heap = Vec::new();
        let lowers: &[f64] = if k1 - k0 < stack.len() {
            for (l, k) in stack.iter_mut().zip(k0..=k1) {
                *l = lower(k);
            }
            &stack[..=k1 - k0]
        } else {
            heap.extend((k0..=k1).map(lower));
            &heap
        };
        let first = (0..lowers.len())
            .min_by(|&a, &b| lowers[a].total_cmp(&lowers[b]))
            .unwrap_or(0);
        scan(k0 + first, &mut best);
        for (i, &l) in lowers.iter().enumerate().filter(|&(i, _)| i != first) {
            if let Some((bd, _, _)) = best
                && l * l > bd
            {
                continue;
            }
            scan(k0 + i, &mut best);
        }
        Some(cl.coord(p, best?.2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bowed centerlines like the procedural bones', a sharply bowed one and
    /// an unevenly sampled 320° arc, where a point has many crossings.
    fn centerlines() -> Vec<Centerline> {
        let bowed = |n: usize, bow: f64| {
            let pts: Vec<DVec3> = (0..n)
                .map(|i| {
                    let s = i as f64 / (n - 1) as f64;
                    DVec3::new(
                        3.0 * (std::f64::consts::PI * s).sin(),
                        bow * (std::f64::consts::PI * s).sin(),
                        200.0 - 400.0 * s,
                    )
                })
                .collect();
            Centerline::new(pts, DVec3::Y).unwrap()
        };
        // A 320° arc of radius 50 mm with uneven spacing: a point near its
        // centre lies in the normal planes of many segments, far apart.
        let arc: Vec<DVec3> = (0..90)
            .map(|i| {
                let s = (i as f64 / 89.0).powi(2);
                let a = s * 320f64.to_radians();
                DVec3::new(50.0 * a.cos(), 50.0 * a.sin(), 5.0 * s)
            })
            .collect();
        let arc = Centerline::new(arc, DVec3::Z).unwrap();
        vec![
            bowed(129, 12.0),
            bowed(65, 0.0),
            bowed(40, 150.0),
            bowed(2, 0.0),
            arc,
        ]
    }

    #[test]
    fn locator_answers_as_locate_bit_for_bit() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for cl in centerlines() {
            let loc = cl.locator();
            let len = cl.length();
            for _ in 0..4000 {
                let t = rnd();
                let (c, _, a, b) = cl.frame_at(t * len);
                let r = 60.0 * rnd();
                let phi = std::f64::consts::TAU * rnd();
                let p = c
                    + (a * phi.cos() + b * phi.sin()) * r
                    + DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 20.0;
                let (lo, hi) = match (rnd() * 4.0) as u32 {
                    0 => (0.0, len),
                    1 => (len * rnd(), len),
                    2 => {
                        let x = len * rnd();
                        (x, x + len * 0.3 * rnd())
                    }
                    _ => (-10.0, f64::INFINITY),
                };
                assert_eq!(
                    loc.locate(p, lo, hi),
                    cl.locate(p, lo, hi),
                    "{p} in [{lo}, {hi}]"
                );
            }
        }
    }
}
