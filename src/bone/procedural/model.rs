//! The implicit model of a procedural bone: primitives and their signed
//! distances, the shaft section of each bone, and the ray march from a ring
//! centre to the surface.

use crate::bone::BoneKind;
use std::f64::consts::{PI, TAU};

/// A point of the straightened bone: (u, x = anterior, y = lateral), mm.
pub(super) type P = [f64; 3];

/// A primitive of the implicit solid (mm).
#[derive(Clone, Debug)]
pub(super) enum Prim {
    /// Sphere: centre, radius.
    Sphere { c: P, r: f64 },
    /// Ellipsoid: centre, radii.
    Ellipsoid { c: P, r: P },
    /// Capsule: segment a–b, radius.
    Capsule { a: P, b: P, r: f64 },
    /// Elliptic cylinder along u with rounded rims: centre, half height, radii (x, y), rounding.
    RoundCyl {
        c: P,
        half: f64,
        rx: f64,
        ry: f64,
        round: f64,
    },
    /// Infinite cylinder along y (lateral), subtracted to carve a notch.
    CylY { u: f64, x: f64, r: f64 },
}

/// Euclidean length of `p`.
fn len3(p: P) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

impl Prim {
    /// Signed distance (or a bound of it) from `p` to the primitive, mm; negative inside.
    fn sdf(&self, p: P) -> f64 {
        match *self {
            Prim::Sphere { c, r } => len3([p[0] - c[0], p[1] - c[1], p[2] - c[2]]) - r,
            Prim::Ellipsoid { c, r } => {
                let q = [
                    (p[0] - c[0]) / r[0],
                    (p[1] - c[1]) / r[1],
                    (p[2] - c[2]) / r[2],
                ];
                let q2 = [q[0] / r[0], q[1] / r[1], q[2] / r[2]];
                let k0 = len3(q);
                let k1 = len3(q2);
                if k1 < 1e-12 {
                    -r[0].min(r[1]).min(r[2])
                } else {
                    k0 * (k0 - 1.0) / k1
                }
            }
            Prim::Capsule { a, b, r } => {
                let pa = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
                let ba = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let h = ((pa[0] * ba[0] + pa[1] * ba[1] + pa[2] * ba[2])
                    / (ba[0] * ba[0] + ba[1] * ba[1] + ba[2] * ba[2]))
                    .clamp(0.0, 1.0);
                len3([pa[0] - ba[0] * h, pa[1] - ba[1] * h, pa[2] - ba[2] * h]) - r
            }
            Prim::RoundCyl {
                c,
                half,
                rx,
                ry,
                round,
            } => {
                let (ix, iy) = ((rx - round).max(0.1), (ry - round).max(0.1));
                let qx = (p[1] - c[1]) / ix;
                let qy = (p[2] - c[2]) / iy;
                let d2 = ((qx * qx + qy * qy).sqrt() - 1.0) * ix.min(iy);
                let du = (p[0] - c[0]).abs() - (half - round).max(0.1);
                let inside = d2.max(du).min(0.0);
                let outside = (d2.max(0.0).powi(2) + du.max(0.0).powi(2)).sqrt();
                inside + outside - round
            }
            Prim::CylY { u, x, r } => ((p[0] - u).powi(2) + (p[1] - x).powi(2)).sqrt() - r,
        }
    }
}

impl Prim {
    /// A lower bound of [`Prim::sdf`] over the whole plane at `u` (mm; −∞
    /// when the plane meets the primitive): its distance along u, for the
    /// ellipsoid (|Δu|/r_u − 1) × its smallest radius (its bound grows at least so fast).
    pub(super) fn plane_bound(&self, u: f64) -> f64 {
        match *self {
            Prim::Sphere { c, r } => (u - c[0]).abs() - r,
            Prim::Ellipsoid { c, r } => {
                let q = (u - c[0]).abs() / r[0];
                if q >= 1.0 {
                    (q - 1.0) * r[0].min(r[1]).min(r[2])
                } else {
                    f64::NEG_INFINITY
                }
            }
            Prim::Capsule { a, b, r } => {
                let (lo, hi) = (a[0].min(b[0]), a[0].max(b[0]));
                (lo - u).max(u - hi).max(0.0) - r
            }
            Prim::RoundCyl { c, half, round, .. } => {
                (u - c[0]).abs() - (half - round).max(0.1) - round
            }
            Prim::CylY { u: cu, r, .. } => (u - cu).abs() - r,
        }
    }
}

/// Room left for rounding when a part is skipped because its lower bound
/// is farther than its blend width from the value so far, mm.
const SKIP_MARGIN: f64 = 1e-6;

/// Smooth minimum of `a` and `b` with blend width `k` (the plain minimum for k ≤ 0).
fn smin(a: f64, b: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// Smooth maximum of `a` and `b` with blend width `k`.
fn smax(a: f64, b: f64, k: f64) -> f64 {
    -smin(-a, -b, k)
}

/// Hermite step from 0 at `e0` to 1 at `e1`.
fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Piecewise smoothstep interpolation through keys `(u, value…)`, clamped at the ends.
fn keyed<const N: usize>(keys: &[(f64, [f64; N])], u: f64) -> [f64; N] {
    if u <= keys[0].0 {
        return keys[0].1;
    }
    for w in keys.windows(2) {
        if u <= w[1].0 {
            let s = smoothstep(w[0].0, w[1].0, u);
            return std::array::from_fn(|i| w[0].1[i] + s * (w[1].1[i] - w[0].1[i]));
        }
    }
    keys[keys.len() - 1].1
}

/// Gaussian bump of width `w` (radians) at angle difference `d`, wrapped to (−π, π].
fn gauss(d: f64, w: f64) -> f64 {
    let d = (d + PI).rem_euclid(TAU) - PI;
    (-(d / w).powi(2)).exp()
}

/// Raw (unnormalised) shaft section of each bone: polar radius at angle θ
/// from anterior towards lateral.
fn section_raw(kind: BoneKind, t: f64) -> f64 {
    match kind {
        // Nearly round, the linea aspera as a posterior ridge.
        BoneKind::Femur => 1.0 + 0.16 * gauss(t - PI, 0.3),
        // Triangular, the anterior crest sharp, the posterior surface flat.
        BoneKind::Tibia => 1.0 + 0.15 * (3.0 * t).cos() + 0.10 * gauss(t, 0.28),
        BoneKind::Humerus => 1.0 + 0.05 * (3.0 * t).cos(),
        // Interosseous crest medial (towards the ulna).
        BoneKind::Radius => {
            1.0 + 0.05 * (3.0 * (t + PI / 2.0)).cos() + 0.14 * gauss(t + PI / 2.0, 0.32)
        }
        // Interosseous crest lateral (towards the radius).
        BoneKind::Ulna => {
            1.0 + 0.05 * (3.0 * (t - PI / 2.0)).cos() + 0.14 * gauss(t - PI / 2.0, 0.32)
        }
        BoneKind::Fibula => 1.0 + 0.12 * (3.0 * t + 0.5).cos() + 0.06 * gauss(t - PI / 2.0, 0.3),
    }
}

/// Extents of the raw section in x (antero-posterior) and y (medio-lateral).
pub(super) fn section_extents(kind: BoneKind) -> (f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..4096 {
        let t = i as f64 / 4096.0 * TAU;
        let r = section_raw(kind, t);
        x0 = x0.min(r * t.cos());
        x1 = x1.max(r * t.cos());
        y0 = y0.min(r * t.sin());
        y1 = y1.max(r * t.sin());
    }
    (x1 - x0, y1 - y0)
}

/// The implicit model of one bone in straightened coordinates, mm.
pub(super) struct Model {
    /// Which bone.
    pub(super) kind: BoneKind,
    /// Shaft u range and (u, [ap, ml]) keys.
    pub(super) shaft_u: [f64; 2],
    /// Shaft diameter keys.
    pub(super) shaft_keys: Vec<(f64, [f64; 2])>,
    /// Extents of the raw section (x, y), unitless ([`section_extents`]).
    pub(super) ext: (f64, f64),
    /// The end primitives, united smoothly with the shaft.
    pub(super) parts: Vec<Prim>,
    /// Primitives carved out.
    pub(super) cuts: Vec<Prim>,
    /// Blend width of the union, mm.
    pub(super) k: f64,
    /// Bow amplitude (anterior, lateral), mm.
    pub(super) bow: [f64; 2],
    /// Length, mm.
    pub(super) length: f64,
    /// Diaphysis share of the length.
    pub(super) diaphysis_share: f64,
    /// Cortical thickness at midshaft, mm, and the direction where the wall is thickest (θ).
    pub(super) thickness: f64,
    /// See `thickness`.
    pub(super) thick_dir: f64,
    /// +1 for a right bone, −1 for a left one: lateral = mirror × binormal.
    pub(super) mirror: f64,
}

impl Model {
    /// Signed distance bound to the shaft alone (its section scaled to the keyed diameters, cut to `shaft_u`), mm.
    fn shaft_sdf(&self, p: P) -> f64 {
        let [ap, ml] = keyed(&self.shaft_keys, p[0]);
        let sx = self.ext.0 / ap;
        let sy = self.ext.1 / ml;
        let qx = p[1] * sx;
        let qy = p[2] * sy;
        let t = qy.atan2(qx);
        let d = ((qx * qx + qy * qy).sqrt() - section_raw(self.kind, t)) / sx.max(sy);
        let slab = (self.shaft_u[0] - p[0]).max(p[0] - self.shaft_u[1]);
        d.max(slab)
    }

    /// Signed distance bound to the whole solid, mm; negative inside.
    ///
    /// A part whose lower bound over the plane at `p[0]`
    /// ([`Prim::plane_bound`]) exceeds the value so far by its blend width
    /// (and [`SKIP_MARGIN`]) cannot change it (the smooth union is then the
    /// plain minimum, the value so far) and is not evaluated; likewise a
    /// carved part. The value is the same, bit for bit, as evaluating every
    /// part (`sdf_every_part`, tested).
    pub(super) fn sdf(&self, p: P) -> f64 {
        let u = p[0];
        let mut f = self.shaft_sdf(p);
        for prim in &self.parts {
            if prim.plane_bound(u) >= f + self.k + SKIP_MARGIN {
                continue;
            }
            f = smin(f, prim.sdf(p), self.k);
        }
        for c in &self.cuts {
            if c.plane_bound(u) >= 0.3 * self.k - f + SKIP_MARGIN {
                continue;
            }
            f = smax(f, -c.sdf(p), 0.3 * self.k);
        }
        f
    }

    /// [`Model::sdf`] with every part evaluated: its oracle.
    #[cfg(test)]
    pub(super) fn sdf_every_part(&self, p: P) -> f64 {
        let mut f = self.shaft_sdf(p);
        for prim in &self.parts {
            f = smin(f, prim.sdf(p), self.k);
        }
        for c in &self.cuts {
            f = smax(f, -c.sdf(p), 0.3 * self.k);
        }
        f
    }

    /// Whether the plane at `u` holds only the shaft, as far as the
    /// solid's surface goes: `u` inside the shaft's range, every end part at
    /// least the blend width away (so the smooth union leaves the shaft's
    /// value unchanged wherever the shaft is inside or on its surface), and
    /// every carved part farther than the shaft's section reaches plus its
    /// blend width. Then the section is the shaft's own ([`Model::shaft_ray`]).
    pub(super) fn shaft_only(&self, u: f64) -> bool {
        if !(u > self.shaft_u[0] && u < self.shaft_u[1]) {
            return false;
        }
        let [ap, ml] = keyed(&self.shaft_keys, u);
        // Where the shaft is inside, |q| ≤ the section's largest radius (< 1.5 for every kind).
        let reach = 1.5 / (self.ext.0 / ap).min(self.ext.1 / ml);
        self.parts.iter().all(|p| p.plane_bound(u) >= self.k)
            && self
                .cuts
                .iter()
                .all(|c| c.plane_bound(u) >= reach + 0.3 * self.k)
    }

    /// The shaft's surface along the ray from the centerline at `u` in frame
    /// direction φ, mm: the ray keeps one angle θ of the scaled section, so
    /// the radius is the section's at θ over the ray's scale. The solid's
    /// surface there when [`Model::shaft_only`] holds at `u`.
    pub(super) fn shaft_ray(&self, u: f64, phi: f64) -> f64 {
        let [ap, ml] = keyed(&self.shaft_keys, u);
        let sx = self.ext.0 / ap;
        let sy = self.ext.1 / ml;
        let (qx, qy) = (phi.cos() * sx, self.mirror * phi.sin() * sy);
        section_raw(self.kind, qy.atan2(qx)) / qx.hypot(qy)
    }

    /// The rays from the centerline at `u` at φ = j/n turns, mm: the
    /// shaft's section where only the shaft reaches the plane, else marched
    /// ([`Model::ray`]); `None` when one misses.
    pub(super) fn axis_rays(&self, u: f64, n: usize) -> Option<Vec<f64>> {
        let phi = |j: usize| j as f64 / n as f64 * TAU;
        if self.shaft_only(u) {
            Some((0..n).map(|j| self.shaft_ray(u, phi(j))).collect())
        } else {
            (0..n).map(|j| self.ray(u, [0.0, 0.0], phi(j))).collect()
        }
    }

    /// One ray from the centerline at `u` along φ ([`Model::axis_rays`]), mm.
    pub(super) fn axis_ray(&self, u: f64, phi: f64) -> Option<f64> {
        if self.shaft_only(u) {
            Some(self.shaft_ray(u, phi))
        } else {
            self.ray(u, [0.0, 0.0], phi)
        }
    }

    /// March from (u, centre) along frame direction φ (anterior = cos φ,
    /// binormal = sin φ; centre in frame coordinates) to the surface: the
    /// distance, mm, or `None` when the centre is outside or nothing is hit
    /// within 400 mm.
    pub(super) fn ray(&self, u: f64, c: [f64; 2], phi: f64) -> Option<f64> {
        let (dx, dy) = (phi.cos(), phi.sin());
        let m = self.mirror;
        let at = |r: f64| self.sdf([u, c[0] + r * dx, m * (c[1] + r * dy)]);
        let f0 = at(0.0);
        if !(f0 < 0.0) {
            return None;
        }
        let (mut lo, mut r) = (0.0, 0.0);
        let (mut f_lo, mut f) = (f0, f0);
        for _ in 0..400 {
            (lo, f_lo) = (r, f);
            r += (0.8 * -f).max(0.05);
            f = at(r);
            if f >= 0.0 {
                break;
            }
            if r > 400.0 {
                return None;
            }
        }
        if f < 0.0 {
            return None;
        }
        // Regula falsi, Illinois variant (the end kept twice in a row has its
        // value halved), on the bracket f(lo) < 0 ≤ f(hi), to 1e-7 mm.
        let (mut hi, mut f_hi) = (r, f);
        let mut side = 0i8;
        for _ in 0..60 {
            if hi - lo < 1e-7 {
                break;
            }
            let mut x = hi - f_hi * (hi - lo) / (f_hi - f_lo);
            if !(x > lo && x < hi) {
                x = 0.5 * (lo + hi);
            }
            let fx = at(x);
            if fx < 0.0 {
                (lo, f_lo) = (x, fx);
                if side == -1 {
                    f_hi *= 0.5;
                }
                side = -1;
            } else {
                (hi, f_hi) = (x, fx);
                if side == 1 {
                    f_lo *= 0.5;
                }
                side = 1;
            }
        }
        Some(0.5 * (lo + hi))
    }
}
