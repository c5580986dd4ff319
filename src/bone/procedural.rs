//! Procedural bones: femur, tibia, fibula, humerus, radius and ulna, drawn
//! from the population statistics and built as swept sections.
//!
//! Each bone is an implicit solid in straightened coordinates
//! `(u, x, y)` — `u` arc length from the proximal end, `x` anterior, `y`
//! lateral — made of a shaft (a bone-specific section scaled to the drawn
//! midshaft diameters) smoothly united with ellipsoids, spheres, capsules and
//! rounded cylinders for the ends. The outer shell is swept: in the normal
//! plane at each `u` a ray from a ring centre (on the centerline in the
//! shaft, moving into the head or the condyle at the ends) is marched to the
//! surface, so every section is star-shaped and the mesh is closed and
//! manifold by construction. The canal is swept from the same solid
//! ([`super::canal`]). Left bones are the mirror images of right ones.

use super::anthropometry::{self, Dimensions};
use super::canal::{
    CanalOptions, OuterIndex, WALL_SEARCH_MM, build_canal, enforce_wall, thinnest_wall,
};
use super::sweep::{Ring, round_segments, sweep};
use super::{Bone, BoneKind, BoneMeta, Centerline, ProfileSample, Sex, Side};
use crate::mesh::Label;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// How fine to mesh a bone.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Resolution {
    /// Approximate total triangle count (both shells).
    Triangles(usize),
    /// Target edge length in the diaphysis, mm.
    EdgeLength(f64),
}

impl Default for Resolution {
    fn default() -> Self {
        Resolution::Triangles(40_000)
    }
}

/// What to build: a bone kind, sex, side and seed, with optional fixed dimensions.
#[derive(Clone, Debug, PartialEq)]
pub struct ProceduralSpec {
    /// Which bone.
    pub kind: BoneKind,
    /// Sex of the population the sizes are drawn from. Default value: male.
    pub sex: Sex,
    /// Body side. Default value: right.
    pub side: Side,
    /// Seed of the size draw. Default value: 0.
    pub seed: u64,
    /// Mesh resolution. Default value: 40,000 triangles.
    pub resolution: Resolution,
    /// Use the population mean instead of a draw. Default value: false.
    pub mean: bool,
    /// Override drawn dimensions (mm): `length`, `ml`, `ap`, `breadth`, `head`, `thickness`.
    pub overrides: Vec<(String, f64)>,
}

impl ProceduralSpec {
    /// A spec with every default for `kind`.
    pub fn new(kind: BoneKind) -> ProceduralSpec {
        ProceduralSpec {
            kind,
            sex: Sex::Male,
            side: Side::Right,
            seed: 0,
            resolution: Resolution::default(),
            mean: false,
            overrides: Vec::new(),
        }
    }
}

/// Why a procedural bone could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ProceduralError {
    /// A parameter is out of range.
    #[error("{0}")]
    BadParameter(String),
    /// The generated geometry failed a check (a bug, reported).
    #[error("generated {kind} failed a check: {detail}")]
    Check {
        /// The bone.
        kind: &'static str,
        /// What failed.
        detail: String,
    },
}

// ---------------------------------------------------------------- implicit model

type P = [f64; 3]; // (u, x = anterior, y = lateral)

#[derive(Clone, Debug)]
enum Prim {
    Sphere {
        c: P,
        r: f64,
    },
    Ellipsoid {
        c: P,
        r: P,
    },
    Capsule {
        a: P,
        b: P,
        r: f64,
    },
    /// Elliptic cylinder along u with rounded rims: centre, half height, radii (x, y), rounding.
    RoundCyl {
        c: P,
        half: f64,
        rx: f64,
        ry: f64,
        round: f64,
    },
    /// Infinite cylinder along y (lateral), subtracted to carve a notch.
    CylY {
        u: f64,
        x: f64,
        r: f64,
    },
}

fn len3(p: P) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

impl Prim {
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

fn smin(a: f64, b: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

fn smax(a: f64, b: f64, k: f64) -> f64 {
    -smin(-a, -b, k)
}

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
fn section_extents(kind: BoneKind) -> (f64, f64) {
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

struct Model {
    kind: BoneKind,
    /// Shaft u range and (u, [ap, ml]) keys.
    shaft_u: [f64; 2],
    shaft_keys: Vec<(f64, [f64; 2])>,
    ext: (f64, f64),
    parts: Vec<Prim>,
    cuts: Vec<Prim>,
    k: f64,
    /// Ring centre keys (u, [x, y]).
    center_keys: Vec<(f64, [f64; 2])>,
    /// Bow amplitude (anterior, lateral), mm.
    bow: [f64; 2],
    length: f64,
    diaphysis_share: f64,
    /// Cortical thickness at midshaft, mm, and the direction where the wall is thickest (θ).
    thickness: f64,
    thick_dir: f64,
    /// +1 for a right bone, −1 for a left one: lateral = mirror × binormal.
    mirror: f64,
}

impl Model {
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

    fn sdf(&self, p: P) -> f64 {
        let mut f = self.shaft_sdf(p);
        for prim in &self.parts {
            f = smin(f, prim.sdf(p), self.k);
        }
        for c in &self.cuts {
            f = smax(f, -c.sdf(p), 0.3 * self.k);
        }
        f
    }

    fn center(&self, u: f64) -> [f64; 2] {
        keyed(&self.center_keys, u)
    }

    /// March from (u, centre) along frame direction φ (anterior = cos φ,
    /// binormal = sin φ; centre in frame coordinates) to the surface.
    fn ray(&self, u: f64, c: [f64; 2], phi: f64) -> Option<f64> {
        let (dx, dy) = (phi.cos(), phi.sin());
        let m = self.mirror;
        let at = |r: f64| self.sdf([u, c[0] + r * dx, m * (c[1] + r * dy)]);
        let f0 = at(0.0);
        if !(f0 < 0.0) {
            return None;
        }
        let (mut lo, mut r) = (0.0, 0.0);
        let mut f = f0;
        for _ in 0..400 {
            lo = r;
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
        let mut hi = r;
        for _ in 0..40 {
            let m = 0.5 * (lo + hi);
            if at(m) < 0.0 {
                lo = m;
            } else {
                hi = m;
            }
            if hi - lo < 1e-7 {
                break;
            }
        }
        Some(0.5 * (lo + hi))
    }
}

fn build_model(kind: BoneKind, d: &Dimensions) -> Model {
    let (l, ap, ml, b, h) = (d.length, d.ap, d.ml, d.breadth, d.head);
    let ext = section_extents(kind);
    let sph = |c: P, r: f64| Prim::Sphere { c, r };
    let ell = |c: P, r: P| Prim::Ellipsoid { c, r };
    let cap = |a: P, b: P, r: f64| Prim::Capsule { a, b, r };
    let rcyl = |c: P, half: f64, rx: f64, ry: f64, round: f64| Prim::RoundCyl {
        c,
        half,
        rx,
        ry,
        round,
    };
    let mid = |t0: f64, t1: f64| {
        vec![
            (0.2 * l, [ap * t0, ml * t0]),
            (0.5 * l, [ap, ml]),
            (0.8 * l, [ap * t1, ml * t1]),
        ]
    };
    match kind {
        BoneKind::Femur => {
            let rh = 0.5 * h;
            let off = 0.95 * h;
            let head_c = [rh, 0.05 * h, -off];
            let mut keys = vec![
                (0.0, [ap * 1.1, ml * 1.2]),
                (0.12 * l, [ap * 1.05, ml * 1.12]),
            ];
            keys.extend(mid(1.02, 1.03));
            keys.push((l - 0.3 * b, [ap * 1.5, 0.75 * b]));
            Model {
                kind,
                shaft_u: [rh + 0.6 * h, l - 0.3 * b],
                shaft_keys: keys,
                ext,
                parts: vec![
                    sph(head_c, rh),
                    cap(head_c, [rh + 0.8 * h, 0.0, 0.1 * ml], 0.33 * h),
                    ell(
                        [rh + 0.62 * h, -0.1 * h, 0.6 * ml],
                        [0.6 * h, 0.42 * h, 0.42 * h],
                    ),
                    sph([rh + 1.5 * h, -0.35 * ap, -0.42 * ml], 0.2 * h),
                    ell(
                        [rh + 1.15 * h, -0.05 * h, 0.12 * ml],
                        [0.9 * h, 0.55 * ap, 0.8 * ml],
                    ),
                    ell(
                        [l - 0.3 * b, -0.12 * b, -0.24 * b],
                        [0.3 * b, 0.36 * b, 0.2 * b],
                    ),
                    ell(
                        [l - 0.33 * b, -0.12 * b, 0.24 * b],
                        [0.3 * b, 0.36 * b, 0.2 * b],
                    ),
                    sph([l - 0.36 * b, -0.06 * b, -0.37 * b], 0.11 * b),
                    sph([l - 0.38 * b, -0.06 * b, 0.37 * b], 0.1 * b),
                    ell([l - 0.38 * b, 0.14 * b, 0.0], [0.26 * b, 0.19 * b, 0.3 * b]),
                    ell([l - 0.24 * b, -0.1 * b, 0.0], [0.2 * b, 0.3 * b, 0.3 * b]),
                ],
                cuts: vec![],
                k: 0.16 * h,
                center_keys: vec![
                    (0.0, [head_c[1], head_c[2]]),
                    (rh + 0.05 * h, [head_c[1], head_c[2]]),
                    (rh + 1.0 * h, [0.0, 0.0]),
                    (l - 0.55 * b, [0.0, 0.0]),
                    (l - 0.2 * b, [-0.12 * b, -0.24 * b]),
                ],
                bow: [0.025 * l, 0.0],
                length: l,
                diaphysis_share: 0.65,
                thickness: 0.45 * 0.25 * (ap + ml),
                thick_dir: PI,
                mirror: 1.0,
            }
        }
        BoneKind::Tibia => {
            let mut keys = vec![(0.0, [ap * 1.3, ml * 1.6])];
            keys.extend(mid(1.05, 1.0));
            keys.push((l - 0.2 * b, [ap * 1.35, ml * 1.7]));
            Model {
                kind,
                shaft_u: [0.25 * b, l - 0.2 * b],
                shaft_keys: keys,
                ext,
                parts: vec![
                    rcyl(
                        [0.19 * b, -0.06 * b, 0.0],
                        0.19 * b,
                        0.34 * b,
                        0.5 * b,
                        0.08 * b,
                    ),
                    ell([0.45 * b, -0.03 * b, 0.0], [0.5 * b, 0.3 * b, 0.4 * b]),
                    ell(
                        [0.62 * b, 0.3 * b, 0.02 * b],
                        [0.28 * b, 0.09 * b, 0.12 * b],
                    ),
                    rcyl(
                        [l - 0.2 * b, 0.0, 0.0],
                        0.12 * b,
                        0.25 * b,
                        0.34 * b,
                        0.05 * b,
                    ),
                    cap(
                        [l - 0.24 * b, 0.02 * b, -0.27 * b],
                        [l - 0.06 * b, 0.02 * b, -0.27 * b],
                        0.06 * b,
                    ),
                ],
                cuts: vec![],
                k: 0.1 * b,
                center_keys: vec![
                    (0.0, [0.0, 0.0]),
                    (l - 0.32 * b, [0.0, 0.0]),
                    (l - 0.1 * b, [0.02 * b, -0.27 * b]),
                ],
                bow: [0.0, 0.004 * l],
                length: l,
                diaphysis_share: 0.67,
                thickness: 0.4 * 0.25 * (ap + ml),
                thick_dir: 0.0,
                mirror: 1.0,
            }
        }
        BoneKind::Fibula => {
            let mut keys = vec![(0.0, [ap * 1.1, ml * 1.1])];
            keys.extend(mid(1.0, 1.05));
            keys.push((l - 0.5 * b, [ap * 1.3, ml * 1.3]));
            Model {
                kind,
                shaft_u: [0.6 * b, l - 0.5 * b],
                shaft_keys: keys,
                ext,
                parts: vec![
                    ell(
                        [0.5 * b, -0.05 * b, 0.05 * b],
                        [0.5 * b, 0.42 * b, 0.48 * b],
                    ),
                    ell(
                        [l - 0.75 * b, -0.05 * b, 0.12 * b],
                        [0.75 * b, 0.42 * b, 0.36 * b],
                    ),
                ],
                cuts: vec![],
                k: 0.25 * b,
                center_keys: vec![
                    (0.0, [-0.05 * b, 0.05 * b]),
                    (0.5 * b, [-0.05 * b, 0.05 * b]),
                    (1.2 * b, [0.0, 0.0]),
                    (l - 1.5 * b, [0.0, 0.0]),
                    (l - 0.6 * b, [-0.05 * b, 0.12 * b]),
                ],
                bow: [0.0, 0.0],
                length: l,
                diaphysis_share: 0.70,
                thickness: 0.36 * 0.25 * (ap + ml),
                thick_dir: 0.0,
                mirror: 1.0,
            }
        }
        BoneKind::Humerus => {
            let head_c = [0.5 * h, -0.12 * h, -0.22 * h];
            let mut keys = vec![(0.0, [ap * 1.3, ml * 1.3])];
            keys.extend(mid(1.05, 1.0));
            keys.push((l - 0.22 * b, [ap * 0.95, 0.8 * b]));
            Model {
                kind,
                shaft_u: [0.9 * h, l - 0.22 * b],
                shaft_keys: keys,
                ext,
                parts: vec![
                    sph(head_c, 0.5 * h),
                    ell([0.58 * h, 0.05 * h, 0.3 * h], [0.48 * h, 0.3 * h, 0.26 * h]),
                    sph([0.72 * h, 0.32 * h, 0.0], 0.15 * h),
                    ell([0.95 * h, 0.0, 0.0], [0.7 * h, 0.4 * h, 0.42 * h]),
                    sph([l - 0.2 * b, 0.1 * b, 0.2 * b], 0.17 * b),
                    ell(
                        [l - 0.2 * b, 0.04 * b, -0.1 * b],
                        [0.2 * b, 0.2 * b, 0.18 * b],
                    ),
                    sph([l - 0.3 * b, -0.02 * b, -0.4 * b], 0.1 * b),
                    sph([l - 0.3 * b, 0.0, 0.39 * b], 0.08 * b),
                ],
                cuts: vec![],
                k: 0.12 * h,
                center_keys: vec![
                    (0.0, [head_c[1], head_c[2]]),
                    (0.5 * h, [head_c[1], head_c[2]]),
                    (1.3 * h, [0.0, 0.0]),
                    (l - 0.5 * b, [0.0, 0.0]),
                    (l - 0.25 * b, [0.04 * b, -0.1 * b]),
                ],
                bow: [0.0, 0.0],
                length: l,
                diaphysis_share: 0.65,
                thickness: 0.37 * 0.25 * (ap + ml),
                thick_dir: 0.0,
                mirror: 1.0,
            }
        }
        BoneKind::Radius => {
            let mut keys = vec![
                (0.0, [ap * 0.75, ml * 0.7]),
                (0.12 * l, [ap * 0.85, ml * 0.85]),
            ];
            keys.extend(mid(0.95, 1.1));
            keys.push((l - 0.3 * b, [ap * 1.8, 0.8 * b]));
            Model {
                kind,
                shaft_u: [0.25 * h, l - 0.3 * b],
                shaft_keys: keys,
                ext,
                parts: vec![
                    rcyl([0.25 * h, 0.0, 0.0], 0.25 * h, 0.5 * h, 0.5 * h, 0.1 * h),
                    ell(
                        [0.13 * l, 0.1 * ap, -0.35 * ml],
                        [0.05 * l, 0.3 * ap, 0.32 * ml],
                    ),
                    rcyl(
                        [l - 0.25 * b, 0.0, 0.0],
                        0.2 * b,
                        0.34 * b,
                        0.46 * b,
                        0.08 * b,
                    ),
                    cap(
                        [l - 0.4 * b, 0.0, 0.36 * b],
                        [l - 0.07 * b, 0.0, 0.4 * b],
                        0.07 * b,
                    ),
                ],
                cuts: vec![],
                k: 0.15 * h,
                center_keys: vec![
                    (0.0, [0.0, 0.0]),
                    (l - 0.35 * b, [0.0, 0.0]),
                    (l - 0.12 * b, [0.0, 0.39 * b]),
                ],
                bow: [0.0, 0.02 * l],
                length: l,
                diaphysis_share: 0.70,
                thickness: 0.45 * 0.25 * (ap + ml),
                thick_dir: 0.0,
                mirror: 1.0,
            }
        }
        BoneKind::Ulna => {
            let mut keys = vec![
                (0.0, [ap * 1.6, ml * 1.5]),
                (0.15 * l, [ap * 1.35, ml * 1.3]),
            ];
            keys.extend(mid(1.05, 0.9));
            keys.push((l - 0.6 * b, [ap * 0.85, ml * 0.9]));
            Model {
                kind,
                shaft_u: [0.1 * l, l - 0.6 * b],
                shaft_keys: keys,
                ext,
                parts: vec![
                    ell([0.09 * l, -0.15 * b, 0.0], [0.09 * l, 0.95 * b, 0.55 * b]),
                    ell([0.16 * l, 0.2 * b, 0.0], [0.05 * l, 0.45 * b, 0.4 * b]),
                    sph([l - 0.7 * b, 0.0, 0.0], 0.4 * b),
                    cap(
                        [l - 0.65 * b, -0.15 * b, -0.28 * b],
                        [l - 0.12 * b, -0.15 * b, -0.28 * b],
                        0.12 * b,
                    ),
                ],
                cuts: vec![Prim::CylY {
                    u: 0.075 * l,
                    x: 0.6 * b,
                    r: 0.45 * b,
                }],
                k: 0.2 * b,
                center_keys: vec![
                    (0.0, [-0.45 * b, 0.0]),
                    (0.12 * l, [-0.45 * b, 0.0]),
                    (0.22 * l, [0.0, 0.0]),
                    (l - 0.9 * b, [0.0, 0.0]),
                    (l - 0.35 * b, [-0.15 * b, -0.28 * b]),
                ],
                bow: [0.0, 0.01 * l],
                length: l,
                diaphysis_share: 0.70,
                thickness: 0.46 * 0.25 * (ap + ml),
                thick_dir: 0.0,
                mirror: 1.0,
            }
        }
    }
}

// ---------------------------------------------------------------- generation

/// The dimensions a spec stands for: the population mean or a correlated draw, then the overrides.
pub fn spec_dimensions(
    spec: &ProceduralSpec,
) -> Result<(Dimensions, Option<f64>), ProceduralError> {
    let mut d = if spec.mean {
        anthropometry::mean(spec.kind, spec.sex)
    } else {
        anthropometry::draw(spec.kind, spec.sex, spec.seed)
    };
    let mut thickness = None;
    for (k, v) in &spec.overrides {
        if !(v.is_finite() && *v > 0.0) {
            return Err(ProceduralError::BadParameter(format!(
                "{k} must be a positive number of mm, got {v}"
            )));
        }
        match k.as_str() {
            "length" => d.length = *v,
            "ml" => d.ml = *v,
            "ap" => d.ap = *v,
            "breadth" => d.breadth = *v,
            "head" => d.head = *v,
            "thickness" => thickness = Some(*v),
            _ => {
                return Err(ProceduralError::BadParameter(format!(
                    "unknown dimension '{k}' (expected length, ml, ap, breadth, head or thickness)"
                )));
            }
        }
    }
    let r = 0.25 * (d.ap + d.ml);
    if !(50.0..=1000.0).contains(&d.length) {
        return Err(ProceduralError::BadParameter(format!(
            "length {:.1} mm is outside 50..1000 mm",
            d.length
        )));
    }
    if !(r >= 2.5 && r <= 0.12 * d.length) {
        return Err(ProceduralError::BadParameter(format!(
            "midshaft diameters {:.1} × {:.1} mm do not fit a bone of length {:.1} mm",
            d.ap, d.ml, d.length
        )));
    }
    if d.ap / d.ml > 2.0 || d.ml / d.ap > 2.0 {
        return Err(ProceduralError::BadParameter(format!(
            "midshaft diameters {:.1} × {:.1} mm are too unequal",
            d.ap, d.ml
        )));
    }
    if d.breadth < 1.2 * d.ml.max(d.ap) || d.breadth > 0.4 * d.length {
        return Err(ProceduralError::BadParameter(format!(
            "breadth {:.1} mm does not fit the shaft and length",
            d.breadth
        )));
    }
    if d.head < 0.8 * d.ml.max(d.ap) || d.head > 0.25 * d.length {
        return Err(ProceduralError::BadParameter(format!(
            "head diameter {:.1} mm does not fit the shaft and length",
            d.head
        )));
    }
    if let Some(t) = thickness {
        if t < 1.5 || t > 0.8 * 0.5 * d.ml.min(d.ap) {
            return Err(ProceduralError::BadParameter(format!(
                "thickness {t:.2} mm leaves no canal (or no wall) in the shaft"
            )));
        }
    }
    Ok((d, thickness))
}

/// The arc length of the bowed centerline from the chord, and the curve.
fn bowed_centerline(model: &Model, mirror: f64) -> Centerline {
    // World: proximal end up (+z), anterior +y, the right bone's lateral +x.
    let l = model.length;
    let n = 129;
    let curve = |s: f64| {
        DVec3::new(
            mirror * model.bow[1] * (PI * s).sin(),
            model.bow[0] * (PI * s).sin(),
            0.5 * l - l * s,
        )
    };
    // Stretch so that the arc length equals the length measured along the chord
    // plus the bow's excess (the max length is measured along the chord).
    let pts: Vec<DVec3> = (0..n).map(|i| curve(i as f64 / (n - 1) as f64)).collect();
    Centerline::new(pts, DVec3::Y).expect("bowed centerline")
}

/// Fewest samples per ring: coarser shafts chart poorly in the fracture engine.
const MIN_SEGMENTS: usize = 24;

/// Build a procedural bone.
pub fn procedural_bone(spec: &ProceduralSpec) -> Result<Bone, ProceduralError> {
    let (dims, thickness_override) = spec_dimensions(spec)?;
    let mut model = build_model(spec.kind, &dims);
    if let Some(t) = thickness_override {
        model.thickness = t;
    }
    let mirror = if spec.side == Side::Left { -1.0 } else { 1.0 };
    model.mirror = mirror;
    let model = model;
    let cl = bowed_centerline(&model, mirror);
    // Arc length differs from the chord by the bow; map u (model, chord-like) to v (arc) linearly.
    let arc = cl.length();
    let scale = arc / model.length;
    let u_of = |v: f64| v / scale;
    let kind = spec.kind.name();
    let chk = |detail: String| ProceduralError::Check { kind, detail };

    // Ends of the outer shell along the ring-centre path.
    let inside = |u: f64| {
        let c = model.center(u);
        model.sdf([u, c[0], c[1]]) < 0.0
    };
    let find_end = |from: f64, to: f64| -> Option<f64> {
        // from: outside, to: inside.
        let (mut a, mut b) = (from, to);
        if inside(a) || !inside(b) {
            return None;
        }
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if inside(m) { b = m } else { a = m }
        }
        Some(b)
    };
    let l = model.length;
    let u_top =
        find_end(-0.2 * l, 0.5 * l).ok_or_else(|| chk("the proximal end was not found".into()))?;
    let u_bot =
        find_end(1.2 * l, 0.5 * l).ok_or_else(|| chk("the distal end was not found".into()))?;

    // Mean-radius profile for ring spacing.
    let r_mid = 0.25 * (dims.ap + dims.ml);
    let coarse = 256;
    let probe = |u: f64, n: usize| -> Option<(f64, [f64; 2])> {
        let c = model.center(u);
        let mut s = 0.0;
        for j in 0..n {
            s += model.ray(u, [c[0], mirror * c[1]], j as f64 / n as f64 * TAU)?;
        }
        Some((s / n as f64, c))
    };
    let mut prof: Vec<(f64, f64, [f64; 2])> = Vec::with_capacity(coarse + 1);
    for i in 0..=coarse {
        let u = u_top + (u_bot - u_top) * i as f64 / coarse as f64;
        let (r, c) = if i == 0 || i == coarse {
            (0.0, model.center(u))
        } else {
            probe(u, 16).unwrap_or((0.0, model.center(u)))
        };
        prof.push((u, r, c));
    }
    let mut s_acc = vec![0.0];
    for w in prof.windows(2) {
        let du = (w[1].0 - w[0].0) * scale;
        let dr = w[1].1 - w[0].1;
        let dc = ((w[1].2[0] - w[0].2[0]).powi(2) + (w[1].2[1] - w[0].2[1]).powi(2)).sqrt();
        s_acc.push(s_acc.last().unwrap() + (du * du + dr * dr).sqrt() + dc);
    }
    let s_total = *s_acc.last().unwrap();

    // Segment count from the resolution.
    let canal_len =
        model.diaphysis_share * arc + 0.04 * arc + 2.0 * (r_mid - model.thickness).max(1.0);
    let r_canal = (r_mid - model.thickness).max(1.0);
    let n_seg = match spec.resolution {
        Resolution::Triangles(t) => {
            if !(1_000..=50_000_000).contains(&t) {
                return Err(ProceduralError::BadParameter(format!(
                    "target triangles must be in 1,000..=50,000,000, got {t}"
                )));
            }
            round_segments(
                (t as f64 * PI * r_mid / (s_total + canal_len * r_mid / r_canal.max(1.0))).sqrt(),
            )
            .max(MIN_SEGMENTS)
        }
        Resolution::EdgeLength(h) => {
            if !(h.is_finite() && h >= 0.05 && h <= 20.0) {
                return Err(ProceduralError::BadParameter(format!(
                    "edge length must be in 0.05..=20 mm, got {h}"
                )));
            }
            round_segments(TAU * r_mid / h).max(MIN_SEGMENTS)
        }
    };
    let h = TAU * r_mid / n_seg as f64;
    let n_rings = ((s_total / h).round() as usize).max(8);

    // Outer rings, uniformly in meridian length.
    let mut rings = Vec::with_capacity(n_rings);
    let mut seg = 0;
    for k in 1..n_rings {
        let s = s_total * k as f64 / n_rings as f64;
        while seg + 1 < s_acc.len() - 1 && s_acc[seg + 1] < s {
            seg += 1;
        }
        let t = ((s - s_acc[seg]) / (s_acc[seg + 1] - s_acc[seg]).max(1e-12)).clamp(0.0, 1.0);
        let u = prof[seg].0 + t * (prof[seg + 1].0 - prof[seg].0);
        let c = model.center(u);
        let cc = [c[0], mirror * c[1]];
        let mut r = Vec::with_capacity(n_seg);
        for j in 0..n_seg {
            let phi = j as f64 / n_seg as f64 * TAU;
            match model.ray(u, cc, phi) {
                Some(x) => r.push(x.max(1e-3)),
                None => break,
            }
        }
        if r.len() == n_seg {
            rings.push(Ring {
                v: u * scale,
                center: cc,
                r,
            });
        }
    }
    let pole = |u: f64| {
        let c = model.center(u);
        let (p, _, a, b) = cl.frame_at(u * scale);
        p + a * c[0] + b * (mirror * c[1])
    };
    let mut mesh = sweep(&cl, &rings, pole(u_top), pole(u_bot), Label::OuterCortex);

    // Diaphysis and canal.
    let dia_len = model.diaphysis_share * arc;
    let v_mid = 0.5 * arc;
    let diaphysis = [v_mid - 0.5 * dia_len, v_mid + 0.5 * dia_len];
    let margin = 0.02 * arc;
    let body = [diaphysis[0] - margin, diaphysis[1] + margin];
    let cap = (2.0 * r_canal).min(0.05 * arc);
    let half_body = 0.5 * (body[1] - body[0]);
    let t_mid = model.thickness;
    let thick_dir = model.thick_dir;
    let thickness = |v: f64, phi: f64| {
        let s = ((v - v_mid) / half_body).clamp(-1.0, 1.0);
        let theta = if mirror < 0.0 { -phi } else { phi };
        t_mid * (1.0 - 0.3 * s * s) * (1.0 + 0.2 * (theta - thick_dir).cos())
    };
    let outer_r = |v: f64, phi: f64| model.ray(u_of(v), [0.0, 0.0], phi);
    let copts = CanalOptions::default();
    let mut canal = build_canal(&cl, n_seg, body, cap, &outer_r, &thickness, &copts)
        .map_err(|e| chk(e.to_string()))?;
    {
        let idx = OuterIndex::new(&mesh, WALL_SEARCH_MM);
        enforce_wall(&cl, &mut canal.mesh, &idx, 1.25 * copts.min_wall_mm);
    }
    mesh.append(&canal.mesh);

    // Profile: R(v) from rays about the centerline, t(v) = R − mean canal radius.
    let mut profile = Vec::with_capacity(257);
    for i in 0..=256 {
        let v = arc * i as f64 / 256.0;
        let rays: Vec<f64> = (0..32)
            .filter_map(|j| outer_r(v, j as f64 / 32.0 * TAU))
            .collect();
        let radius = if rays.len() == 32 {
            rays.iter().sum::<f64>() / 32.0
        } else {
            0.0
        };
        let thickness = if v >= body[0] && v <= body[1] {
            let k = canal
                .radius
                .partition_point(|x| x.0 < v)
                .min(canal.radius.len() - 1);
            (radius - canal.radius[k].1).max(0.0)
        } else {
            0.0
        };
        profile.push(ProfileSample {
            v,
            radius,
            thickness,
        });
    }
    let (wall, at) = thinnest_wall(&mesh, WALL_SEARCH_MM);
    if wall < copts.min_wall_mm {
        let v = cl.locate(at, 0.0, arc).map(|a| a.v).unwrap_or(f64::NAN);
        return Err(chk(format!(
            "the canal comes within {wall:.2} mm of the outer shell at v = {v:.1} mm (body {:.1}..{:.1})",
            body[0], body[1]
        )));
    }
    let sex = match spec.sex {
        Sex::Male => "m",
        Sex::Female => "f",
    };
    let side = match spec.side {
        Side::Left => "l",
        Side::Right => "r",
    };
    let id = if spec.mean {
        format!("{kind}_{sex}_{side}_mean")
    } else {
        format!("{kind}_{sex}_{side}_s{}", spec.seed)
    };
    Ok(Bone {
        mesh,
        centerline: cl,
        profile,
        diaphysis,
        meta: BoneMeta {
            id,
            kind: spec.kind,
            side: spec.side,
            sex: Some(spec.sex),
            source: "procedural".into(),
            licence: "CC0-1.0 (generated)".into(),
            params: vec![
                ("length".into(), dims.length),
                ("midshaft_ml_diameter".into(), dims.ml),
                ("midshaft_ap_diameter".into(), dims.ap),
                ("breadth".into(), dims.breadth),
                ("head_diameter".into(), dims.head),
                ("midshaft_thickness".into(), t_mid),
                ("thinnest_wall".into(), wall),
                ("seed".into(), spec.seed as f64),
                ("segments".into(), n_seg as f64),
            ],
        },
    })
}
