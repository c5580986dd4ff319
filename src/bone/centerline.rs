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
        let n = self.arc.len();
        // f(v) = (p − C(v))·T(v) decreases through zero where the normal plane holds p.
        // At the points it is a dot product; inside a segment C and T are interpolated.
        let i0 = self.arc.partition_point(|&a| a < v_lo).saturating_sub(1);
        let mut best: Option<(f64, f64)> = None; // (distance², v)
        let mut fa = (p - self.points[i0]).dot(self.tangents[i0]);
        for i in i0..n - 1 {
            if self.arc[i] > v_hi {
                break;
            }
            let fb = (p - self.points[i + 1]).dot(self.tangents[i + 1]);
            let f_here = fa;
            fa = fb;
            if !(f_here >= 0.0 && fb <= 0.0) {
                continue;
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
            if best.is_none_or(|(bd, _)| d2 < bd) {
                best = Some((d2, v));
            }
        }
        let (_, v) = best?;
        let (c, _, a, b) = self.frame_at(v);
        let d = p - c;
        Some(AxialCoord {
            v,
            phi: d.dot(b).atan2(d.dot(a)),
            radius: (d.dot(a).powi(2) + d.dot(b).powi(2)).sqrt(),
        })
    }
}
