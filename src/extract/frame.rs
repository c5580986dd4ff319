//! The shaft frame of a set of fragments: the centerline that charts their
//! points to (v, φ, r), from the intact bone when it is known, or fitted to
//! the fragments (a straight principal axis) when it is not.

use super::ExtractError;
use crate::bone::{AxialCoord, Bone, Centerline, ProfileSample};
use crate::mesh::{Label, Mesh};
use crate::pattern::wrap01;
use crate::vocab::{BoneKind, Side};
use glam::DVec3;

/// Where fragment points are charted from.
#[derive(Clone, Debug)]
pub struct ShaftFrame {
    /// The shaft's centerline (φ = 0 along its anterior direction).
    pub centerline: Centerline,
    /// Arc-length range in which points are located, mm.
    pub v_window: [f64; 2],
    /// −1 for a left bone (the pattern's x runs the other way round), else 1.
    pub mirror: f64,
    /// The bone kind, when the intact bone is known.
    pub kind: Option<BoneKind>,
    /// The diaphysis [v0, v1], mm, when the intact bone is known.
    pub diaphysis: Option<[f64; 2]>,
    /// R(v) and t(v) of the intact bone, when known.
    profile: Vec<ProfileSample>,
    /// Outer and canal radius per (v, φ) cell of the intact bone, when known.
    radial: Option<RadialMap>,
    /// The intact bone's mesh (its outer-cortex and canal faces tell a
    /// fragment's cortex from its fracture surface), when known.
    pub(super) intact: Option<std::sync::Arc<Mesh>>,
}

/// The intact bone's outer and canal radius on a (v, φ) grid: how deep in
/// the cortex a point lies, the cue that tells a fracture face whose normal
/// happens to point radially from a cortical face.
#[derive(Clone, Debug)]
struct RadialMap {
    v0: f64,
    dv: f64,
    nv: usize,
    nphi: usize,
    /// Per cell, the smallest radius of the outer surface's samples, mm.
    outer: Vec<f32>,
    /// Per cell, the largest radius of the canal's samples, mm.
    inner: Vec<f32>,
}

const RADIAL_DV_MM: f64 = 1.0;
const RADIAL_NPHI: usize = 120;
/// Largest spacing of the radial map's samples over the intact bone's
/// faces, mm (a cell is 1 mm by 3°: 0.6 mm at a 12 mm radius).
const RADIAL_SAMPLE_MM: f64 = 0.4;

impl RadialMap {
    fn new(bone: &Bone) -> Option<RadialMap> {
        let [d0, d1] = bone.diaphysis;
        if !(d1 > d0) {
            return None;
        }
        let nv = ((d1 - d0) / RADIAL_DV_MM).ceil() as usize + 1;
        let mut outer = vec![f32::NAN; nv * RADIAL_NPHI];
        let mut inner = vec![f32::NAN; nv * RADIAL_NPHI];
        let m = &bone.mesh;
        // Samples: every vertex (with the label of a face using it), and
        // points over every face near the diaphysis at most
        // RADIAL_SAMPLE_MM apart, so that each cell holds samples of the
        // surface across it however long the mesh's faces are (a cell
        // filled from its neighbour around the ring takes a radius from
        // elsewhere: beside a crest, the crest's, and the cortex there
        // reads as deep inside it).
        let mut vlabel = vec![Label::Unlabelled; m.positions.len()];
        for (f, t) in m.triangles.iter().enumerate() {
            for &i in t {
                vlabel[i as usize] = m.labels[f];
            }
        }
        let (c0, t0, _, _) = bone.centerline.frame_at(d0);
        let (c1, t1, _, _) = bone.centerline.frame_at(d1);
        let beyond =
            |p: glam::DVec3| (p - c0).dot(t0) < -RADIAL_DV_MM || (p - c1).dot(t1) > RADIAL_DV_MM;
        let (face_pts, from) = crate::mesh::sample_faces(
            m,
            |f| !m.corners(f).into_iter().all(beyond),
            RADIAL_SAMPLE_MM,
        );
        let mut pts: Vec<(glam::DVec3, Label)> =
            Vec::with_capacity(m.positions.len() + face_pts.len());
        pts.extend(
            face_pts
                .into_iter()
                .zip(from.iter().map(|&f| m.labels[f as usize])),
        );
        pts.extend(m.positions.iter().copied().zip(vlabel));
        let located: Vec<Option<AxialCoord>> = {
            use rayon::prelude::*;
            let loc = bone.centerline.locator();
            pts.par_iter()
                .map(|(p, _)| loc.locate(*p, d0, d1))
                .collect()
        };
        for ((_, label), a) in pts.iter().zip(located) {
            let Some(a) = a else {
                continue;
            };
            let iv = ((a.v - d0) / RADIAL_DV_MM).round();
            if !(0.0..nv as f64).contains(&iv) {
                continue;
            }
            let ip =
                (wrap01(a.phi / std::f64::consts::TAU) * RADIAL_NPHI as f64) as usize % RADIAL_NPHI;
            let k = iv as usize * RADIAL_NPHI + ip;
            let r = a.radius as f32;
            // The innermost outer-cortex sample and the outermost canal
            // sample of the cell (`f32::min` keeps the number over NaN).
            match label {
                Label::OuterCortex => outer[k] = outer[k].min(r),
                Label::Canal => inner[k] = inner[k].max(r),
                _ => {}
            }
        }
        // Holes: the nearest filled cell around the ring.
        for grid in [&mut outer, &mut inner] {
            for iv in 0..nv {
                let row = &mut grid[iv * RADIAL_NPHI..(iv + 1) * RADIAL_NPHI];
                if row.iter().all(|r| r.is_nan()) {
                    continue;
                }
                let copy = row.to_vec();
                for ip in 0..RADIAL_NPHI {
                    if !copy[ip].is_nan() {
                        continue;
                    }
                    for d in 1..RADIAL_NPHI / 2 {
                        let a = copy[(ip + d) % RADIAL_NPHI];
                        let b = copy[(ip + RADIAL_NPHI - d) % RADIAL_NPHI];
                        if !a.is_nan() || !b.is_nan() {
                            row[ip] = if a.is_nan() { b } else { a };
                            break;
                        }
                    }
                }
            }
        }
        Some(RadialMap {
            v0: d0,
            dv: RADIAL_DV_MM,
            nv,
            nphi: RADIAL_NPHI,
            outer,
            inner,
        })
    }

    /// (outer, canal) radius at (v, φ), mm.
    fn at(&self, v: f64, phi: f64) -> Option<(f64, f64)> {
        let iv = ((v - self.v0) / self.dv).round();
        if !(0.0..self.nv as f64).contains(&iv) {
            return None;
        }
        let ip = (wrap01(phi / std::f64::consts::TAU) * self.nphi as f64) as usize % self.nphi;
        let k = iv as usize * self.nphi + ip;
        let (o, i) = (self.outer[k], self.inner[k]);
        (o.is_finite() && i.is_finite() && o > i).then_some((o as f64, i as f64))
    }
}

impl ShaftFrame {
    /// The frame of the intact bone the fragments come from.
    pub fn of_bone(bone: &Bone) -> ShaftFrame {
        let [d0, d1] = bone.diaphysis;
        ShaftFrame {
            centerline: bone.centerline.clone(),
            v_window: [d0, d1],
            mirror: if bone.meta.side == Side::Left {
                -1.0
            } else {
                1.0
            },
            kind: Some(bone.meta.kind),
            diaphysis: Some(bone.diaphysis),
            profile: bone.profile.clone(),
            radial: RadialMap::new(bone),
            intact: Some(std::sync::Arc::new(bone.mesh.clone())),
        }
    }

    /// A straight frame along `axis` through `origin` (tests, analytic cases):
    /// v = 0 at `origin`, φ = 0 along `anterior`.
    pub fn straight(
        origin: DVec3,
        axis: DVec3,
        anterior: DVec3,
        length: f64,
    ) -> Option<ShaftFrame> {
        let axis = axis.try_normalize()?;
        let cl = Centerline::new(vec![origin, origin + axis * length], anterior)?;
        Some(ShaftFrame {
            centerline: cl,
            v_window: [0.0, length],
            mirror: 1.0,
            kind: None,
            diaphysis: None,
            profile: Vec::new(),
            radial: None,
            intact: None,
        })
    }

    /// A straight frame fitted to the fragments: the principal axis of their
    /// vertices, from the lowest to the highest projection (plus 5 %). φ = 0
    /// is the second principal direction (arbitrary: no anatomy is known).
    /// Fails when the fragments are not elongated (no shaft axis).
    pub fn fit(meshes: &[&Mesh]) -> Result<ShaftFrame, ExtractError> {
        let n: usize = meshes.iter().map(|m| m.positions.len()).sum();
        if n < 4 {
            return Err(ExtractError::NoAxis("fewer than four vertices".into()));
        }
        let mean = meshes
            .iter()
            .flat_map(|m| m.positions.iter())
            .fold(DVec3::ZERO, |a, p| a + *p)
            / n as f64;
        let mut c = [[0.0f64; 3]; 3];
        for p in meshes.iter().flat_map(|m| m.positions.iter()) {
            let d = (*p - mean).to_array();
            for i in 0..3 {
                for j in 0..3 {
                    c[i][j] += d[i] * d[j] / n as f64;
                }
            }
        }
        let mul = |c: &[[f64; 3]; 3], v: DVec3| {
            DVec3::new(
                c[0][0] * v.x + c[0][1] * v.y + c[0][2] * v.z,
                c[1][0] * v.x + c[1][1] * v.y + c[1][2] * v.z,
                c[2][0] * v.x + c[2][1] * v.y + c[2][2] * v.z,
            )
        };
        let power = |c: &[[f64; 3]; 3], start: DVec3| {
            let mut v = start.normalize();
            let mut l = 0.0;
            for _ in 0..200 {
                let w = mul(c, v);
                l = w.length();
                match w.try_normalize() {
                    Some(u) => v = u,
                    None => break,
                }
            }
            (v, l)
        };
        let (e1, l1) = power(&c, DVec3::new(0.577, 0.578, 0.579));
        let mut c2 = c;
        for i in 0..3 {
            for j in 0..3 {
                c2[i][j] -= l1 * e1[i] * e1[j];
            }
        }
        let (e2, l2) = power(&c2, e1.any_orthonormal_vector() + e1.cross(DVec3::X) * 0.1);
        if !(l1 > 0.0) || l2 * 4.0 > l1 {
            return Err(ExtractError::NoAxis(format!(
                "the fragments are not elongated (principal variances {l1:.1} and {l2:.1} mm²; \
                 a shaft needs the first four times the second): give the intact bone with --bone"
            )));
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in meshes.iter().flat_map(|m| m.positions.iter()) {
            let s = (*p - mean).dot(e1);
            lo = lo.min(s);
            hi = hi.max(s);
        }
        let pad = 0.05 * (hi - lo);
        let origin = mean + e1 * (lo - pad);
        let len = hi - lo + 2.0 * pad;
        let e2 = (e2 - e1 * e2.dot(e1)).normalize();
        ShaftFrame::straight(origin, e1, e2, len)
            .ok_or_else(|| ExtractError::NoAxis("degenerate principal axis".into()))
    }

    /// (v, φ, r) of a point, `None` outside the window.
    pub fn locate(&self, p: DVec3) -> Option<AxialCoord> {
        self.centerline
            .locate(p, self.v_window[0], self.v_window[1])
    }

    /// (v, φ, r) of many points, in parallel.
    pub fn locate_all(&self, pts: &[DVec3]) -> Vec<Option<AxialCoord>> {
        use rayon::prelude::*;
        let loc = self.centerline.locator();
        let [a, b] = self.v_window;
        pts.par_iter().map(|p| loc.locate(*p, a, b)).collect()
    }

    /// The pattern's x (turns) of an angle φ, with the pattern's x = 0 at `phi0`.
    pub fn turns(&self, phi: f64, phi0: f64) -> f64 {
        wrap01((self.mirror * phi - phi0) / std::f64::consts::TAU)
    }

    /// R and t of the intact bone at `v`, when known.
    pub fn profile_at(&self, v: f64) -> Option<ProfileSample> {
        if self.profile.is_empty() {
            return None;
        }
        let i = self.profile.partition_point(|s| s.v < v);
        let s = if i == 0 {
            self.profile[0]
        } else if i >= self.profile.len() {
            *self.profile.last().unwrap()
        } else {
            let (a, b) = (self.profile[i - 1], self.profile[i]);
            let t = ((v - a.v) / (b.v - a.v)).clamp(0.0, 1.0);
            ProfileSample {
                v,
                radius: a.radius + (b.radius - a.radius) * t,
                thickness: a.thickness + (b.thickness - a.thickness) * t,
            }
        };
        Some(s)
    }

    /// Depth of a point in the intact cortex, when the intact bone is known:
    /// 0 at the innermost sample of the outer surface in the point's (v, φ)
    /// cell, 1 at the outermost sample of the canal there, so a point on
    /// either surface is at most 0 or at least 1 even where the radius
    /// changes across a cell (a crest, a flaring metaphysis).
    pub fn depth(&self, a: &AxialCoord) -> Option<f64> {
        let (o, i) = self.radial.as_ref()?.at(a.v, a.phi)?;
        Some((o - a.radius) / (o - i))
    }
}
