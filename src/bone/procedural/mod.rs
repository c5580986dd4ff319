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
//!
//! The steps, each a function: the model (`shapes::build_model`, the
//! primitives in `model`), the centerline (`bowed_centerline`), the shell's
//! ends (`shell_ends`), the meridian for the ring spacing (`meridian`),
//! the segment count (`segment_count`), the outer shell (`outer_shell`),
//! the canal (`add_canal`) and the profile (`profile`);
//! `procedural_bone` runs them.

mod model;
mod shapes;

use super::anthropometry::{self, Dimensions};
use super::canal::{
    CanalOptions, OuterIndex, WALL_SEARCH_MM, build_canal, enforce_wall, points_box, wall_thickness,
};
use super::sweep::{Ring, round_segments, sweep};
use super::{Bone, BoneKind, BoneMeta, Centerline, ProfileSample, Sex, Side};
use crate::mesh::{Label, Mesh};
use glam::DVec3;
use model::Model;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use shapes::build_model;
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

/// The bowed centerline of `model` (mirrored by `mirror` = ±1): a sine bow
/// of the model's amplitudes over the chord, 129 points, proximal end up
/// (+z), anterior +y.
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

/// The failed check `detail` of a bone of `kind`.
fn check_error(kind: BoneKind, detail: String) -> ProceduralError {
    ProceduralError::Check {
        kind: kind.name(),
        detail,
    }
}

/// A model on its centerline: what the steps after the centerline share.
struct Placed<'a> {
    /// The implicit model (mirror set).
    model: &'a Model,
    /// Its bowed centerline.
    cl: &'a Centerline,
    /// Arc length of the centerline, mm.
    arc: f64,
    /// Arc length per model u (the bow makes the arc longer than the chord).
    scale: f64,
}

impl Placed<'_> {
    /// The model's u (chord-like, mm) at arc length `v` (mm): u and v differ
    /// by the bow, mapped linearly.
    #[inline]
    fn u_of(&self, v: f64) -> f64 {
        v / self.scale
    }

    /// The outer surface's radius about the centerline at arc length `v` and
    /// angle `phi` (radians), mm ([`Model::ray`] from the centerline).
    #[inline]
    fn outer_r(&self, v: f64, phi: f64) -> Option<f64> {
        self.model.ray(self.u_of(v), [0.0, 0.0], phi)
    }
}

/// Build a procedural bone.
///
/// The dimensions ([`spec_dimensions`]) make the model; it is mirrored for a
/// left bone and placed on its centerline; then the outer shell (ends,
/// meridian, segment count, rings), the canal inside it, the profile, and a
/// check of the thinnest wall. Lengths in mm.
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
    let placed = Placed {
        model: &model,
        cl: &cl,
        arc,
        scale: arc / model.length,
    };

    let ends = shell_ends(&model)?;
    // Mean-radius profile for ring spacing.
    let r_mid = 0.25 * (dims.ap + dims.ml);
    let meridian = meridian(&model, ends, placed.scale);
    // Segment count from the resolution.
    let canal_len =
        model.diaphysis_share * arc + 0.04 * arc + 2.0 * (r_mid - model.thickness).max(1.0);
    let r_canal = (r_mid - model.thickness).max(1.0);
    let n_seg = segment_count(spec.resolution, r_mid, meridian.s_total, canal_len, r_canal)?;
    let mut mesh = outer_shell(&placed, &meridian, ends, r_mid, n_seg);
    let canal = add_canal(&placed, &mut mesh, n_seg, r_canal)?;
    let profile = profile(&placed, &canal);
    let (wall, at) = (canal.wall, canal.at);
    if wall < canal.min_wall_mm {
        let v = cl.locate(at, 0.0, arc).map(|a| a.v).unwrap_or(f64::NAN);
        let body = canal.body;
        return Err(check_error(
            spec.kind,
            format!(
                "the canal comes within {wall:.2} mm of the outer shell at v = {v:.1} mm (body {:.1}..{:.1})",
                body[0], body[1]
            ),
        ));
    }
    let t_mid = model.thickness;
    Ok(Bone {
        mesh,
        centerline: cl,
        profile,
        diaphysis: canal.diaphysis,
        meta: BoneMeta {
            id: bone_id(spec),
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
            frame: super::identity_frame(),
        },
    })
}

/// Ends of the outer shell along the ring-centre path: the model u (mm) of
/// the proximal and the distal end, each found by bisection between a point
/// outside the solid (20 % of the length beyond the end) and mid-length.
fn shell_ends(model: &Model) -> Result<[f64; 2], ProceduralError> {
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
    let chk = |detail: &str| check_error(model.kind, detail.into());
    let l = model.length;
    let u_top = find_end(-0.2 * l, 0.5 * l).ok_or_else(|| chk("the proximal end was not found"))?;
    let u_bot = find_end(1.2 * l, 0.5 * l).ok_or_else(|| chk("the distal end was not found"))?;
    Ok([u_top, u_bot])
}

/// The outer shell's meridian, sampled for the ring spacing.
struct Meridian {
    /// 257 samples from end to end: (u, mean radius, ring centre), mm.
    prof: Vec<(f64, f64, [f64; 2])>,
    /// Meridian length from the proximal end at each sample, mm.
    s_acc: Vec<f64>,
    /// Total meridian length, mm.
    s_total: f64,
}

/// Mean-radius profile for ring spacing: between the shell's `ends` (model
/// u, mm) the mean of 16 rays at 255 inner samples (0 at the ends), and the
/// meridian length over them (u stretched by `scale`, the radius and the
/// ring centre's moves added).
fn meridian(model: &Model, ends: [f64; 2], scale: f64) -> Meridian {
    let [u_top, u_bot] = ends;
    let mirror = model.mirror;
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
    Meridian {
        prof,
        s_acc,
        s_total,
    }
}

/// Samples per ring from the `resolution`: for a triangle budget, the count
/// that spreads it over the outer meridian `s_total` and the canal
/// (`canal_len` long, radius `r_canal`) with near-square quads at the
/// midshaft radius `r_mid`; for an edge length, the midshaft circumference
/// over it. At least [`MIN_SEGMENTS`]; out-of-range requests are errors. mm.
fn segment_count(
    resolution: Resolution,
    r_mid: f64,
    s_total: f64,
    canal_len: f64,
    r_canal: f64,
) -> Result<usize, ProceduralError> {
    Ok(match resolution {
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
    })
}

/// Outer rings, uniformly in meridian length (edge about the midshaft
/// circumference over `n_seg`), each of `n_seg` rays from its ring centre
/// (a ring with a ray that misses is skipped), swept between the poles at
/// the shell's `ends`: the outer shell, faces labelled `OuterCortex`.
fn outer_shell(
    placed: &Placed,
    meridian: &Meridian,
    ends: [f64; 2],
    r_mid: f64,
    n_seg: usize,
) -> Mesh {
    let (model, cl, scale) = (placed.model, placed.cl, placed.scale);
    let mirror = model.mirror;
    let Meridian {
        prof,
        s_acc,
        s_total,
    } = meridian;
    let s_total = *s_total;
    let h = TAU * r_mid / n_seg as f64;
    let n_rings = ((s_total / h).round() as usize).max(8);
    // Each ring's u, then the rings' rays in parallel (a ring with a ray that misses is skipped).
    let mut us = Vec::with_capacity(n_rings);
    let mut seg = 0;
    for k in 1..n_rings {
        let s = s_total * k as f64 / n_rings as f64;
        while seg + 1 < s_acc.len() - 1 && s_acc[seg + 1] < s {
            seg += 1;
        }
        let t = ((s - s_acc[seg]) / (s_acc[seg + 1] - s_acc[seg]).max(1e-12)).clamp(0.0, 1.0);
        us.push(prof[seg].0 + t * (prof[seg + 1].0 - prof[seg].0));
    }
    let rings: Vec<Ring> = us
        .par_iter()
        .filter_map(|&u| {
            let c = model.center(u);
            let cc = [c[0], mirror * c[1]];
            let mut r = Vec::with_capacity(n_seg);
            for j in 0..n_seg {
                let phi = j as f64 / n_seg as f64 * TAU;
                r.push(model.ray(u, cc, phi)?.max(1e-3));
            }
            Some(Ring {
                v: u * scale,
                center: cc,
                r,
            })
        })
        .collect();
    let pole = |u: f64| {
        let c = model.center(u);
        let (p, _, a, b) = cl.frame_at(u * scale);
        p + a * c[0] + b * (mirror * c[1])
    };
    sweep(cl, &rings, pole(ends[0]), pole(ends[1]), Label::OuterCortex)
}

/// The canal of a procedural bone and where it lies.
struct CanalPart {
    /// The diaphysis, mm of arc length, centred.
    diaphysis: [f64; 2],
    /// The canal's body (without its caps), mm of arc length.
    body: [f64; 2],
    /// (v, mean canal radius) per canal ring, mm, sorted by v.
    radius: Vec<(f64, f64)>,
    /// The minimum wall it was built for, mm.
    min_wall_mm: f64,
    /// The thinnest wall between the shells, mm (capped at the search radius).
    wall: f64,
    /// The canal vertex where it occurs.
    at: DVec3,
}

/// Diaphysis and canal: the canal over the diaphysis (the model's share of
/// the arc length, centred) plus 2 % of the arc length at each end, with
/// caps of about twice the canal radius `r_canal` (mm), its wall the
/// model's thickness tapered towards the ends and thicker towards
/// `thick_dir`; pushed to keep the wall from the outer shell `mesh` and
/// appended to it.
fn add_canal(
    placed: &Placed,
    mesh: &mut Mesh,
    n_seg: usize,
    r_canal: f64,
) -> Result<CanalPart, ProceduralError> {
    let (model, cl, arc) = (placed.model, placed.cl, placed.arc);
    let mirror = model.mirror;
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
    let outer_r = |v: f64, phi: f64| placed.outer_r(v, phi);
    let copts = CanalOptions::default();
    let mut canal = build_canal(cl, n_seg, body, cap, &outer_r, &thickness, &copts)
        .map_err(|e| check_error(model.kind, e.to_string()))?;
    // The thinnest wall left is what `thinnest_wall` of the joined mesh gives.
    let near = points_box(canal.mesh.positions.iter().copied());
    let idx = OuterIndex::new(mesh, WALL_SEARCH_MM, near);
    let (wall, at) = enforce_wall(cl, &mut canal.mesh, &idx, 1.25 * copts.min_wall_mm);
    mesh.append(&canal.mesh);
    Ok(CanalPart {
        wall,
        at,
        diaphysis,
        body,
        radius: canal.radius,
        min_wall_mm: copts.min_wall_mm,
    })
}

/// Profile: at 257 arc lengths from end to end, R(v) the mean of 32 rays
/// about the centerline (0 where one misses) and, inside the canal's body,
/// t(v) = R − the canal radius (mm).
fn profile(placed: &Placed, canal: &CanalPart) -> Vec<ProfileSample> {
    let (arc, body) = (placed.arc, canal.body);
    let mut profile = Vec::with_capacity(257);
    for i in 0..=256 {
        let v = arc * i as f64 / 256.0;
        let rays: Vec<f64> = (0..32)
            .filter_map(|j| placed.outer_r(v, j as f64 / 32.0 * TAU))
            .collect();
        let radius = if rays.len() == 32 {
            rays.iter().sum::<f64>() / 32.0
        } else {
            0.0
        };
        let thickness = wall_thickness(&canal.radius, body, v, radius);
        profile.push(ProfileSample {
            v,
            radius,
            thickness,
        });
    }
    profile
}

/// The bone id: `{kind}_{sex}_{side}_mean` or `…_s{seed}`.
fn bone_id(spec: &ProceduralSpec) -> String {
    let kind = spec.kind.name();
    let sex = match spec.sex {
        Sex::Male => "m",
        Sex::Female => "f",
    };
    let side = match spec.side {
        Side::Left => "l",
        Side::Right => "r",
    };
    if spec.mean {
        format!("{kind}_{sex}_{side}_mean")
    } else {
        format!("{kind}_{sex}_{side}_s{}", spec.seed)
    }
}
