//! Procedural bones: femur, tibia, fibula, humerus, radius and ulna, drawn
//! from the population statistics and built as swept sections.
//!
//! Each bone is an implicit solid in straightened coordinates
//! `(u, x, y)` — `u` arc length from the proximal end, `x` anterior, `y`
//! lateral — made of a shaft (a bone-specific section scaled to the drawn
//! midshaft diameters) smoothly united with ellipsoids, spheres, capsules and
//! rounded cylinders for the ends. The outer shell has three parts. Between
//! two cut planes a little outside the diaphysis it is swept: in the normal
//! plane at each `u` a ray from the centerline is marched to the surface
//! (solved exactly where only the shaft reaches the plane), so every
//! section there is star-shaped and the fracture engine's (φ, v) chart
//! cannot fold. Beyond the planes each end is the model's iso-surface
//! (marching tetrahedra in a narrow band, `isosurface`), so the ends keep
//! what no ray from the centerline sees — the femur's greater trochanter
//! beside its neck, the ulna's olecranon over the trochlear notch — and
//! its border loop in the plane is zipped to the first ring (`ends`). The
//! shell is checked as a closed, outward solid. The canal is swept inside
//! the diaphysis ([`super::canal`]). Left bones are the mirror images of
//! right ones.
//!
//! The steps, each a function: the model (`shapes::build_model`, the
//! primitives in `model`), the centerline (`bowed_centerline`), the
//! layout (`shell_layout`: samples per ring, ring spacing and the ends,
//! `ends::cut_ends`, from the resolution; a triangle budget is spread over
//! the ends, the rings and the canal part by part), the outer shell
//! (`outer_shell`), the canal (`add_canal`) and the profile (`profile`);
//! `procedural_bone` runs them.

mod ends;
mod isosurface;
mod model;
mod shapes;

use super::anthropometry::{self, Dimensions};
use super::canal::{
    CanalOptions, OuterIndex, WALL_SEARCH_MM, build_canal_spaced, enforce_wall, points_box,
    wall_thickness,
};
use super::sweep::{Ring, ring_points, round_segments};
use super::{Bone, BoneKind, BoneMeta, Centerline, ProfileSample, Sex, Side};
use crate::mesh::{CheckOptions, Label, Mesh, check_mesh};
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
    /// angle `phi` (radians), mm ([`Model::axis_ray`]).
    #[inline]
    fn outer_r(&self, v: f64, phi: f64) -> Option<f64> {
        self.model.axis_ray(self.u_of(v), phi)
    }
}

/// The model of `spec` with dimensions `dims` (mm), its thickness
/// overridden if asked, mirrored for a left bone. The ends' parts reach a
/// little beyond [0, length] (the tibia's metaphysis above its plateau), so
/// the model is built once more with the length shortened by that
/// overshoot ([`ends::u_extent`]): the bone's maximum length is the drawn one.
fn spec_model(spec: &ProceduralSpec, dims: &Dimensions, thickness: Option<f64>) -> Model {
    let mut model = build_model(spec.kind, dims);
    let [u0, u1] = ends::u_extent(&model);
    let over = (u1 - u0) - dims.length;
    if over.abs() > 1e-3 * dims.length {
        let mut shorter = dims.clone();
        shorter.length -= over;
        model = build_model(spec.kind, &shorter);
    }
    if let Some(t) = thickness {
        model.thickness = t;
    }
    model.mirror = if spec.side == Side::Left { -1.0 } else { 1.0 };
    model
}

/// Build a procedural bone.
///
/// The dimensions ([`spec_dimensions`]) make the model; it is mirrored for a
/// left bone and placed on its centerline; then the outer shell (ends,
/// meridian, segment count, rings), the canal inside it, the profile, and a
/// check of the thinnest wall. Lengths in mm.
pub fn procedural_bone(spec: &ProceduralSpec) -> Result<Bone, ProceduralError> {
    let (dims, thickness_override) = spec_dimensions(spec)?;
    let model = spec_model(spec, &dims, thickness_override);
    let mirror = model.mirror;
    let cl = bowed_centerline(&model, mirror);
    // Arc length differs from the chord by the bow; map u (model, chord-like) to v (arc) linearly.
    let arc = cl.length();
    let placed = Placed {
        model: &model,
        cl: &cl,
        arc,
        scale: arc / model.length,
    };

    let r_mid = 0.25 * (dims.ap + dims.ml);
    let r_canal = (r_mid - model.thickness).max(1.0);
    let dia_len = model.diaphysis_share * arc;
    let diaphysis = [0.5 * arc - 0.5 * dia_len, 0.5 * arc + 0.5 * dia_len];
    let Layout {
        n_seg,
        aspect,
        cell: end_cell,
        prox,
        dist,
    } = shell_layout(&placed, spec.resolution, diaphysis, r_mid, r_canal)?;
    let mut mesh = outer_shell(&placed, r_mid, n_seg, aspect, prox, dist)?;
    let canal = add_canal(&placed, &mut mesh, n_seg, aspect, r_canal, diaphysis)?;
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
                ("end_cell".into(), end_cell),
            ],
            frame: super::identity_frame(),
        },
    })
}

/// Grid cell of the ends per ring edge length: marching tetrahedra give
/// about 3.5 triangles per cell² of surface where the rings give 2 per edge².
const CELL_PER_EDGE: f64 = 2.0;

/// The ends' cell of the first, coarse extraction that places the cut
/// planes and measures the ends' triangle count, per the final cell.
const COARSE_CELLS: f64 = 3.0;

/// The coarse cell's largest share of the midshaft radius: coarser, the
/// grid can miss a slender shaft's section at the cut plane.
const COARSE_SHAFT_SHARE: f64 = 0.25;

/// How the outer shell and the canal are laid out: the samples per ring,
/// the ring spacing, the ends and their cell.
struct Layout {
    /// Samples per ring (shaft and canal).
    n_seg: usize,
    /// Ring spacing per sample spacing at the midshaft radius (1 = square
    /// quads), unitless: what makes up for rounding `n_seg` to a multiple
    /// of 4 under a triangle budget.
    aspect: f64,
    /// The ends' grid cell, mm.
    cell: f64,
    /// The proximal end (beyond its cut plane).
    prox: ends::End,
    /// The distal end.
    dist: ends::End,
}

/// The shell's layout for `resolution` ([`Layout`]), mm. For an edge length
/// h: `2π r_mid / h` samples per ring (rounded to a multiple of 4, at least
/// [`MIN_SEGMENTS`]), square quads, ends of cell `CELL_PER_EDGE × h`. For a
/// triangle budget the count is what the budget comes to, part by part:
/// the ends are first extracted at [`COARSE_CELLS`] times a first guess of
/// their cell (which places their cut planes), their triangles scaled as
/// the inverse square of the cell; the rings run over the meridian between
/// the planes; the canal over its body and caps (`r_canal` its radius at
/// the caps, mm). Out-of-range requests are errors.
fn shell_layout(
    placed: &Placed,
    resolution: Resolution,
    diaphysis: [f64; 2],
    r_mid: f64,
    r_canal: f64,
) -> Result<Layout, ProceduralError> {
    let model = placed.model;
    let chk = |d: String| check_error(model.kind, d);
    let cell_of =
        |n_raw: f64, n_seg: usize| CELL_PER_EDGE * TAU * r_mid / n_raw.min(n_seg as f64).max(1.0);
    let fine = |cell: f64, n_seg: usize, aspect: f64| -> Result<Layout, ProceduralError> {
        let (prox, dist) = ends::cut_ends(placed, diaphysis, cell).map_err(chk)?;
        Ok(Layout {
            n_seg,
            aspect,
            cell,
            prox,
            dist,
        })
    };
    match resolution {
        Resolution::EdgeLength(h) => {
            if !(h.is_finite() && h >= 0.05 && h <= 20.0) {
                return Err(ProceduralError::BadParameter(format!(
                    "edge length must be in 0.05..=20 mm, got {h}"
                )));
            }
            let raw = TAU * r_mid / h;
            let n_seg = round_segments(raw).max(MIN_SEGMENTS);
            fine(cell_of(raw, n_seg), n_seg, 1.0)
        }
        Resolution::Triangles(t) => {
            if !(1_000..=50_000_000).contains(&t) {
                return Err(ProceduralError::BadParameter(format!(
                    "target triangles must be in 1,000..=50,000,000, got {t}"
                )));
            }
            let arc = placed.arc;
            // The canal's body and caps as `add_canal` makes them, and its
            // mean radius at midshaft as `build_canal` spaces its rings by.
            let canal = CanalShape::new(placed, diaphysis, r_canal);
            let u_mid = placed.u_of(0.5 * arc);
            let outer_mid = model
                .axis_rays(u_mid, 64)
                .map(|r| r.iter().sum::<f64>() / 64.0)
                .ok_or_else(|| {
                    chk(format!(
                        "a ray from the centerline at u = {u_mid:.1} mm misses the surface"
                    ))
                })?;
            let canal_mid = (outer_mid - model.thickness).max(1.0);
            // A first guess of the count (what the coarse cell is made
            // from): rings over the whole length and the canal.
            let canal_len = canal.body[1] - canal.body[0] + PI * canal.cap;
            let per_n2_canal = canal_len / (PI * canal_mid);
            let guess = (t as f64 / (arc / (PI * r_mid) + per_n2_canal)).sqrt();
            let n_guess = MIN_SEGMENTS.max(round_segments(guess));
            // (fine enough for the shaft's section at the cut planes)
            let cell_c = (COARSE_CELLS * cell_of(guess, n_guess)).min(COARSE_SHAFT_SHARE * r_mid);
            let Ok((cp, cd)) = ends::cut_ends(placed, diaphysis, cell_c) else {
                // No coarse ends: the guess, with the ends searched at its cell.
                return fine(cell_of(guess, n_guess), n_guess, 1.0);
            };
            // Triangles per n² (n samples per ring, unrounded): rings
            // 2n × meridian / edge, canal likewise at its radius, the ends
            // the coarse count × (coarse cell / cell)², cell ∝ 1 / n.
            let (_, s_acc) = ring_meridian(placed, cp.u, cd.u)?;
            let s_rings = *s_acc.last().unwrap();
            let t_coarse = (cp.tris.len() + cd.tris.len()) as f64;
            let per_n2_ends = t_coarse * (cell_c / (CELL_PER_EDGE * TAU * r_mid)).powi(2);
            let raw = (t as f64 / (s_rings / (PI * r_mid) + per_n2_canal + per_n2_ends)).sqrt();
            let n_seg = round_segments(raw).max(MIN_SEGMENTS);
            // Rings spaced so that 2 n_seg / spacing = 2 raw / edge(raw).
            let aspect = (n_seg as f64 / raw).powi(2).clamp(0.8, 1.25);
            let cell = cell_of(raw, n_seg);
            // The fine ends at the planes the coarse ones found (or, should a
            // fine border not close there, searched again).
            let at =
                |end: &ends::End, proximal: bool| ends::end_surface(placed, end.u, proximal, cell);
            match (at(&cp, true), at(&cd, false)) {
                (Ok(prox), Ok(dist)) => Ok(Layout {
                    n_seg,
                    aspect,
                    cell,
                    prox,
                    dist,
                }),
                _ => fine(cell, n_seg, aspect),
            }
        }
    }
}

/// Model u (mm) and the accumulated meridian length (mm) of the ring
/// centres' path at 129 planes evenly spaced between the cut planes `ua`
/// and `ub`: u stretched by the bow, the mean radius of 16 rays added.
fn ring_meridian(
    placed: &Placed,
    ua: f64,
    ub: f64,
) -> Result<(Vec<f64>, Vec<f64>), ProceduralError> {
    let (model, scale) = (placed.model, placed.scale);
    let coarse = 128;
    let mean_r = |u: f64| -> Result<f64, ProceduralError> {
        let r = model.axis_rays(u, 16).ok_or_else(|| {
            check_error(
                model.kind,
                format!("a ray from the centerline at u = {u:.1} mm misses the surface"),
            )
        })?;
        Ok(r.iter().sum::<f64>() / 16.0)
    };
    let mut us = Vec::with_capacity(coarse + 1);
    let mut s_acc = Vec::with_capacity(coarse + 1);
    let mut last = (ua, mean_r(ua)?);
    for i in 0..=coarse {
        let u = ua + (ub - ua) * i as f64 / coarse as f64;
        let r = mean_r(u)?;
        let ds = if i == 0 {
            0.0
        } else {
            ((u - last.0) * scale).hypot(r - last.1)
        };
        s_acc.push(s_acc.last().copied().unwrap_or(0.0) + ds);
        us.push(u);
        last = (u, r);
    }
    Ok((us, s_acc))
}

/// The outer shell, faces labelled `OuterCortex`: the two ends `prox`
/// and `dist` (iso-surfaces of the model beyond their cut planes,
/// [`shell_layout`]), and between them rings of `n_seg` rays from the
/// centerline (sample spacing about the midshaft circumference `2π r_mid`
/// over `n_seg`, rings `aspect` times that apart, uniformly in meridian
/// length), each ring zipped to the border of its end. Checked as a solid.
fn outer_shell(
    placed: &Placed,
    r_mid: f64,
    n_seg: usize,
    aspect: f64,
    prox: ends::End,
    dist: ends::End,
) -> Result<Mesh, ProceduralError> {
    let (model, cl, scale) = (placed.model, placed.cl, placed.scale);
    let chk = |d: String| check_error(model.kind, d);
    let h = aspect * TAU * r_mid / n_seg as f64;
    // Ring positions uniformly in meridian length between the cut planes.
    let (us, s_acc) = ring_meridian(placed, prox.u, dist.u)?;
    let s_total = *s_acc.last().unwrap();
    let n_rings = ((s_total / h).round() as usize).max(4);
    let mut ring_us = Vec::with_capacity(n_rings);
    let mut seg = 0;
    for k in 1..n_rings {
        let s = s_total * k as f64 / n_rings as f64;
        while seg + 1 < s_acc.len() - 1 && s_acc[seg + 1] < s {
            seg += 1;
        }
        let t = ((s - s_acc[seg]) / (s_acc[seg + 1] - s_acc[seg]).max(1e-12)).clamp(0.0, 1.0);
        ring_us.push(us[seg] + t * (us[seg + 1] - us[seg]));
    }
    // The rings' rays in parallel; the first ring with a ray that misses (in order) is the error.
    let rings: Vec<Ring> = ring_us
        .par_iter()
        .map(|&u| {
            let r = model.axis_rays(u, n_seg).ok_or(u)?;
            Ok(Ring {
                v: u * scale,
                center: [0.0, 0.0],
                r,
            })
        })
        .collect::<Vec<Result<Ring, f64>>>()
        .into_iter()
        .collect::<Result<Vec<Ring>, f64>>()
        .map_err(|u| {
            chk(format!(
                "a ray from the centerline at u = {u:.1} mm misses the surface"
            ))
        })?;
    // Proximal end, rings, distal end.
    let mut positions = prox.positions;
    let mut tris = prox.tris;
    let ring_base = positions.len() as u32;
    for r in &rings {
        positions.extend(ring_points(cl, r));
    }
    let dist_base = positions.len() as u32;
    positions.extend(dist.positions);
    tris.extend(dist.tris.iter().map(|t| t.map(|v| v + dist_base)));
    let nn = n_seg as u32;
    let rid = |i: usize, j: usize| ring_base + i as u32 * nn + (j as u32 % nn);
    for i in 0..rings.len() - 1 {
        for j in 0..n_seg {
            let (a, b, c, d) = (rid(i, j), rid(i, j + 1), rid(i + 1, j + 1), rid(i + 1, j));
            // Split each quad along its shorter diagonal.
            let ac = positions[a as usize].distance_squared(positions[c as usize]);
            let bd = positions[b as usize].distance_squared(positions[d as usize]);
            if ac <= bd {
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            } else {
                tris.push([a, b, d]);
                tris.push([b, c, d]);
            }
        }
    }
    let dist_lp: Vec<u32> = dist.lp.iter().map(|v| v + dist_base).collect();
    let last = rings.len() - 1;
    ends::stitch(
        &prox.lp,
        &prox.angles,
        n_seg,
        |k| rid(0, k),
        true,
        &mut tris,
    );
    ends::stitch(
        &dist_lp,
        &dist.angles,
        n_seg,
        |k| rid(last, k),
        false,
        &mut tris,
    );
    let mut outer = Mesh::new(positions, tris, Label::OuterCortex);
    outer.compact();
    let check = check_mesh(&outer, &CheckOptions::default());
    if !check.is_valid() {
        return Err(chk(format!(
            "the outer shell is not a valid solid: {}",
            check
                .problems
                .iter()
                .map(|p| p.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        )));
    }
    Ok(outer)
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

/// Where the canal lies: its body over the diaphysis (mm of arc length)
/// plus 2 % of the arc length at each end, and the length of its caps
/// beyond, about twice the canal radius `r_canal` (mm).
struct CanalShape {
    /// The body (without its caps), mm of arc length.
    body: [f64; 2],
    /// The length of each cap, mm.
    cap: f64,
}

impl CanalShape {
    fn new(placed: &Placed, diaphysis: [f64; 2], r_canal: f64) -> CanalShape {
        let margin = 0.02 * placed.arc;
        CanalShape {
            body: [diaphysis[0] - margin, diaphysis[1] + margin],
            cap: (2.0 * r_canal).min(0.05 * placed.arc),
        }
    }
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
    aspect: f64,
    r_canal: f64,
    diaphysis: [f64; 2],
) -> Result<CanalPart, ProceduralError> {
    let (model, cl, arc) = (placed.model, placed.cl, placed.arc);
    let mirror = model.mirror;
    let v_mid = 0.5 * arc;
    let CanalShape { body, cap } = CanalShape::new(placed, diaphysis, r_canal);
    let half_body = 0.5 * (body[1] - body[0]);
    let t_mid = model.thickness;
    let thick_dir = model.thick_dir;
    let thickness = |v: f64, phi: f64| {
        let s = ((v - v_mid) / half_body).clamp(-1.0, 1.0);
        let theta = if mirror < 0.0 { -phi } else { phi };
        t_mid * (1.0 - 0.3 * s * s) * (1.0 + 0.2 * (theta - thick_dir).cos())
    };
    let outer_ring = |v: f64| model.axis_rays(placed.u_of(v), n_seg);
    let copts = CanalOptions::default();
    let mut canal = build_canal_spaced(
        cl,
        n_seg,
        aspect,
        body,
        cap,
        &outer_ring,
        &thickness,
        &copts,
    )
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bone::canal::OuterIndex;

    /// The model a spec's bone was built from, on its centerline.
    fn model_of(spec: &ProceduralSpec) -> (Model, Centerline) {
        let (dims, t) = spec_dimensions(spec).unwrap();
        let model = spec_model(spec, &dims, t);
        let cl = bowed_centerline(&model, model.mirror);
        (model, cl)
    }

    /// Points of the model's surface in frame coordinates (u, a, b), mm: a
    /// 3 mm lattice over its box, each point within 3 mm of the surface
    /// moved onto it by Newton steps along the field's gradient (kept when
    /// |field| < 1e-6 mm after eight).
    fn surface_points(model: &Model) -> Vec<[f64; 3]> {
        let m = model.mirror;
        let f = |p: [f64; 3]| model.sdf([p[0], p[1], m * p[2]]);
        let (lo, hi) = ends::model_box(model);
        let (b0, b1) = if m < 0.0 {
            (-hi[2], -lo[2])
        } else {
            (lo[2], hi[2])
        };
        let step = 3.0;
        let mut out = Vec::new();
        let n = |a: f64, b: f64| ((b - a) / step).ceil() as usize;
        for i in 0..=n(lo[0], hi[0]) {
            for j in 0..=n(lo[1], hi[1]) {
                for k in 0..=n(b0, b1) {
                    // Off the lattice a little, so no point sits on a symmetry plane.
                    let mut p = [
                        lo[0] + step * i as f64 + 0.37,
                        lo[1] + step * j as f64 + 0.21,
                        b0 + step * k as f64 + 0.13,
                    ];
                    if f(p).abs() > 3.0 {
                        continue;
                    }
                    for _ in 0..8 {
                        let v = f(p);
                        let e = 1e-5;
                        let g: [f64; 3] = std::array::from_fn(|a| {
                            let (mut q0, mut q1) = (p, p);
                            q0[a] -= e;
                            q1[a] += e;
                            (f(q1) - f(q0)) / (2.0 * e)
                        });
                        let g2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
                        if !(g2 > 1e-6) {
                            break;
                        }
                        for a in 0..3 {
                            p[a] -= v * g[a] / g2;
                        }
                    }
                    if f(p).abs() < 1e-6 {
                        out.push(p);
                    }
                }
            }
        }
        out
    }

    /// The farthest points of the model's surface from the outer shell
    /// (and their model u): among the points beyond the cut planes (the
    /// iso-surface ends, mm), and among those between them (the rings, in
    /// units of the local ring sample spacing × the cell); the ends' grid
    /// cell (mm) and how many points were measured.
    fn farthest_surface_points(spec: &ProceduralSpec) -> ((f64, f64), (f64, f64), f64, usize) {
        let bone = procedural_bone(spec).unwrap();
        let (model, cl) = model_of(spec);
        let arc = cl.length();
        let placed = Placed {
            model: &model,
            cl: &cl,
            arc,
            scale: arc / model.length,
        };
        let param = |name: &str| bone.meta.params.iter().find(|p| p.0 == name).unwrap().1;
        let n_seg = param("segments");
        let cell = param("end_cell");
        let (prox, dist) = ends::cut_ends(&placed, bone.diaphysis, cell).unwrap();
        let pts = surface_points(&model);
        let world: Vec<DVec3> = pts.iter().map(|p| ends::to_world(&placed, *p)).collect();
        let idx = OuterIndex::new(&bone.mesh, 5.0, points_box(world.iter().copied()));
        let (mut in_ends, mut in_rings) = ((0.0, 0.0), (0.0, 0.0));
        for (p, w) in pts.iter().zip(&world) {
            let d = idx.distance(*w);
            // Ring samples are 2πr/n apart at radius r: measured against that (cells).
            let (worst, d) = if p[0] < prox.u || p[0] > dist.u {
                (&mut in_ends, d)
            } else {
                let spacing = (TAU * p[1].hypot(p[2]) / n_seg).max(cell / CELL_PER_EDGE);
                (&mut in_rings, d / spacing * cell)
            };
            if d > worst.0 {
                *worst = (d, p[0]);
            }
        }
        (in_ends, in_rings, cell, pts.len())
    }

    /// Every point of the model's surface lies near the outer shell: the
    /// ends keep what no ray from the centerline sees (the femur's greater
    /// trochanter beside the neck, the ulna's olecranon over its notch)
    /// within 0.6 of their grid cell; the rings within half their
    /// sample spacing (the chord error at the sharpest crest, the tibial
    /// tuberosity, at 60 samples per ring).
    #[test]
    fn the_outer_shell_keeps_the_whole_model_surface() {
        for (kind, side) in [
            (BoneKind::Femur, Side::Right),
            (BoneKind::Femur, Side::Left),
            (BoneKind::Tibia, Side::Right),
            (BoneKind::Humerus, Side::Left),
            (BoneKind::Ulna, Side::Right),
            (BoneKind::Radius, Side::Right),
            (BoneKind::Fibula, Side::Left),
        ] {
            let mut spec = ProceduralSpec::new(kind);
            spec.side = side;
            spec.mean = true;
            spec.resolution = Resolution::Triangles(80_000);
            let (ends, rings, cell, n) = farthest_surface_points(&spec);
            eprintln!(
                "{kind:?} {side:?}: ends {:.3} mm at u = {:.1}, rings {:.3} mm at u = {:.1}, cell {cell:.2} mm ({n} points)",
                ends.0, ends.1, rings.0, rings.1
            );
            assert!(n > 2000, "{kind:?}: {n} surface points");
            assert!(
                ends.0 < 0.6 * cell,
                "{kind:?} {side:?}: a point of the model's surface at u = {:.1} mm is {:.2} mm from the end",
                ends.1,
                ends.0
            );
            assert!(
                rings.0 < 0.5 * cell,
                "{kind:?} {side:?}: a point of the model's surface at u = {:.1} mm is {:.2} ring spacings from the rings",
                rings.1,
                rings.0
            );
        }
    }

    /// Skipping the parts that cannot change the field leaves it the same,
    /// bit for bit, everywhere in and around every bone (a 1.7 mm lattice
    /// over the model's box, widened by 10 mm).
    #[test]
    fn the_field_skips_only_parts_that_change_nothing() {
        for kind in BoneKind::ALL {
            let mut spec = ProceduralSpec::new(kind);
            spec.seed = 5;
            let (model, _) = model_of(&spec);
            let (lo, hi) = ends::model_box(&model);
            let step = 1.7;
            let n: [usize; 3] = std::array::from_fn(|a| ((hi[a] - lo[a] + 20.0) / step) as usize);
            let mut skipped_somewhere = false;
            for i in 0..n[0] {
                for j in 0..n[1] {
                    for k in 0..n[2] {
                        let p = [
                            lo[0] - 10.0 + step * i as f64 + 0.013,
                            lo[1] - 10.0 + step * j as f64 + 0.007,
                            lo[2] - 10.0 + step * k as f64 + 0.011,
                        ];
                        let (fast, all) = (model.sdf(p), model.sdf_every_part(p));
                        assert_eq!(
                            fast.to_bits(),
                            all.to_bits(),
                            "{kind:?} at {p:?}: {fast} vs {all}"
                        );
                        skipped_somewhere |= model
                            .parts
                            .iter()
                            .any(|q| q.plane_bound(p[0]) > all + model.k + 1.0);
                    }
                }
            }
            assert!(skipped_somewhere, "{kind:?}: no part was ever skipped");
        }
    }

    /// A triangle budget is what the bone gets: within 4 % for every kind
    /// from 20 k to 400 k triangles (both shells counted).
    #[test]
    fn the_triangle_count_honours_the_budget() {
        for (kind, tris) in [
            (BoneKind::Femur, 20_000),
            (BoneKind::Femur, 100_000),
            (BoneKind::Femur, 390_000),
            (BoneKind::Tibia, 60_000),
            (BoneKind::Humerus, 40_000),
            (BoneKind::Radius, 30_000),
            (BoneKind::Ulna, 100_000),
            (BoneKind::Fibula, 50_000),
        ] {
            let mut spec = ProceduralSpec::new(kind);
            spec.seed = 11;
            spec.side = Side::Left;
            spec.resolution = Resolution::Triangles(tris);
            let got = procedural_bone(&spec).unwrap().mesh.face_count();
            let off = got as f64 / tris as f64 - 1.0;
            eprintln!("{kind:?} {tris}: {got} triangles ({:+.1} %)", 100.0 * off);
            assert!(off.abs() < 0.04, "{kind:?}: asked {tris}, got {got}");
        }
    }

    /// The narrow band of the iso-surface finds every bone's whole
    /// surface: the same mesh, bit for bit, as evaluating the whole grid
    /// over the model's box.
    #[test]
    fn the_iso_surface_band_misses_nothing_of_a_bone() {
        for kind in BoneKind::ALL {
            let mut spec = ProceduralSpec::new(kind);
            spec.side = Side::Left;
            spec.seed = 3;
            let (model, _) = model_of(&spec);
            let (lo, hi) = ends::model_box(&model);
            let cell = 0.012 * model.length;
            let grid = isosurface::Grid {
                origin: [lo[0] - 2.0 * cell, lo[1] - 2.0 * cell, lo[2] - 2.0 * cell],
                cell,
                dims: std::array::from_fn(|a| ((hi[a] - lo[a]) / cell).ceil() as usize + 4),
            };
            let f = |p: [f64; 3]| model.sdf(p);
            let band = isosurface::extract(&grid, &f);
            let all = isosurface::extract_everywhere(&grid, &f);
            assert!(band.triangles.len() > 2000, "{kind:?}");
            assert_eq!(band.triangles, all.triangles, "{kind:?}");
            assert_eq!(band.positions, all.positions, "{kind:?}");
        }
    }

    #[test]
    fn the_shaft_section_is_the_marched_one_where_only_the_shaft_reaches() {
        for kind in BoneKind::ALL {
            for side in [Side::Right, Side::Left] {
                let mut spec = ProceduralSpec::new(kind);
                spec.side = side;
                spec.seed = 7;
                let (model, _) = model_of(&spec);
                let mut tested = 0;
                for i in 0..=200 {
                    let u = model.length * i as f64 / 200.0;
                    if !model.shaft_only(u) {
                        continue;
                    }
                    tested += 1;
                    for j in 0..37 {
                        let phi = j as f64 / 37.0 * TAU;
                        let exact = model.shaft_ray(u, phi);
                        let marched = model.ray(u, [0.0, 0.0], phi).unwrap();
                        assert!(
                            (exact - marched).abs() < 1e-6,
                            "{kind:?} {side:?} u = {u:.1} φ = {phi:.3}: {exact} vs {marched}"
                        );
                    }
                }
                // The middle half of every bone is shaft only.
                assert!(
                    tested > 100,
                    "{kind:?}: only {tested} of 201 planes shaft-only"
                );
            }
        }
    }
}
