//! A first procedural bone: a femur-sized hollow shaft with flared, rounded
//! ends and a closed medullary canal, built as swept elliptical sections.

use super::{Bone, BoneKind, BoneMeta, Centerline, ProfileSample, Side};
use crate::mesh::{Label, Mesh};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Parameters of the swept hollow shaft. Lengths in mm.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ShaftParams {
    /// Which bone the shaft stands for (metadata and AO segment). Default value: femur.
    pub kind: BoneKind,
    /// Body side (metadata). Default value: right.
    pub side: Side,
    /// Maximum length, mm. Default value: 440.
    pub length: f64,
    /// Midshaft antero-posterior diameter, mm. Default value: 28.4.
    pub ap_diameter: f64,
    /// Midshaft medio-lateral diameter, mm. Default value: 26.8.
    pub ml_diameter: f64,
    /// Cortical thickness at midshaft, mm. Default value: 6.0.
    pub thickness: f64,
    /// Radius of the ends relative to the midshaft radius. Unitless. Default value: 1.8.
    pub end_flare: f64,
    /// Diaphysis as a share of the length, centred. Unitless. Default value: 0.65.
    pub diaphysis_fraction: f64,
    /// Approximate total triangle count (both shells). Default value: 40,000.
    pub target_triangles: usize,
}

impl Default for ShaftParams {
    fn default() -> Self {
        ShaftParams {
            kind: BoneKind::Femur,
            side: Side::Right,
            length: 440.0,
            ap_diameter: 28.4,
            ml_diameter: 26.8,
            thickness: 6.0,
            end_flare: 1.8,
            diaphysis_fraction: 0.65,
            target_triangles: 40_000,
        }
    }
}

/// Why shaft parameters cannot make a bone.
#[derive(Debug, thiserror::Error)]
#[error("shaft parameters: {0}")]
pub struct ShaftError(pub String);

impl ShaftParams {
    /// Check the parameters without building the bone.
    pub fn validate(&self) -> Result<(), ShaftError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ShaftError(format!(
                    "{name} must be a positive number of mm, got {v}"
                )))
            }
        };
        pos("length", self.length)?;
        pos("ap_diameter", self.ap_diameter)?;
        pos("ml_diameter", self.ml_diameter)?;
        pos("thickness", self.thickness)?;
        let r_min = 0.5 * self.ap_diameter.min(self.ml_diameter);
        if self.thickness >= 0.9 * r_min {
            return Err(ShaftError(format!(
                "thickness {} mm leaves no canal in a shaft of radius {r_min} mm",
                self.thickness
            )));
        }
        if !(self.end_flare >= 1.0 && self.end_flare <= 4.0) {
            return Err(ShaftError(format!(
                "end_flare must be in [1, 4], got {}",
                self.end_flare
            )));
        }
        if !(self.diaphysis_fraction > 0.1 && self.diaphysis_fraction < 0.9) {
            return Err(ShaftError(format!(
                "diaphysis_fraction must be in (0.1, 0.9), got {}",
                self.diaphysis_fraction
            )));
        }
        let r_end = 0.5 * self.ap_diameter.max(self.ml_diameter) * self.end_flare;
        if self.length < 6.0 * r_end {
            return Err(ShaftError(format!(
                "length {} mm is too short for ends of radius {r_end:.1} mm",
                self.length
            )));
        }
        if !(1_000..=20_000_000).contains(&self.target_triangles) {
            return Err(ShaftError(format!(
                "target_triangles must be in 1,000..=20,000,000, got {}",
                self.target_triangles
            )));
        }
        Ok(())
    }
}

/// One ring of a swept surface: arc length, the two semi-axes (anterior, binormal).
struct Ring {
    v: f64,
    a: f64,
    b: f64,
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Rings of a capped swept surface: a hemispheroid cap of depth `cap` at
/// each end of the body [v0, v1], semi-axes from `axes(v)`.
fn capped_rings(v0: f64, v1: f64, cap: f64, h: f64, axes: &dyn Fn(f64) -> (f64, f64)) -> Vec<Ring> {
    let mut rings = Vec::new();
    let n_cap = ((std::f64::consts::FRAC_PI_2 * cap / h).ceil() as usize).max(3);
    let (a0, b0) = axes(v0);
    for k in 1..=n_cap {
        let al = k as f64 / n_cap as f64 * std::f64::consts::FRAC_PI_2;
        rings.push(Ring {
            v: v0 - cap * al.cos(),
            a: a0 * al.sin(),
            b: b0 * al.sin(),
        });
    }
    let n_body = (((v1 - v0) / h).ceil() as usize).max(1);
    for k in 1..n_body {
        let v = v0 + (v1 - v0) * k as f64 / n_body as f64;
        let (a, b) = axes(v);
        rings.push(Ring { v, a, b });
    }
    let (a1, b1) = axes(v1);
    for k in (1..=n_cap).rev() {
        let al = k as f64 / n_cap as f64 * std::f64::consts::FRAC_PI_2;
        rings.push(Ring {
            v: v1 + cap * al.cos(),
            a: a1 * al.sin(),
            b: b1 * al.sin(),
        });
    }
    rings
}

/// Sweep elliptical rings around the centerline with the bone library's
/// sweep (poles at arc lengths `first_pole` and `last_pole`).
fn sweep(
    cl: &Centerline,
    rings: &[Ring],
    first_pole: f64,
    last_pole: f64,
    n_seg: usize,
    label: Label,
) -> Mesh {
    // Polar radius of the ellipse with semi-axes (a, b) at angle φ.
    let polar =
        |a: f64, b: f64, phi: f64| 1.0 / ((phi.cos() / a).powi(2) + (phi.sin() / b).powi(2)).sqrt();
    let rings: Vec<super::sweep::Ring> = rings
        .iter()
        .map(|r| super::sweep::Ring {
            v: r.v,
            center: [0.0, 0.0],
            r: (0..n_seg)
                .map(|j| polar(r.a, r.b, j as f64 / n_seg as f64 * std::f64::consts::TAU))
                .collect(),
        })
        .collect();
    super::sweep::sweep(
        cl,
        &rings,
        cl.point(first_pole, 0.0, 0.0),
        cl.point(last_pole, 0.0, 0.0),
        label,
    )
}

/// Build the hollow shaft. The long axis runs along −z from the proximal end
/// at z = +length/2; anterior is +y.
pub fn shaft_bone(p: &ShaftParams) -> Result<Bone, ShaftError> {
    p.validate()?;
    let l = p.length;
    let (a0, b0) = (0.5 * p.ap_diameter, 0.5 * p.ml_diameter);
    let r0 = 0.5 * (a0 + b0);
    let cap = r0 * p.end_flare;
    let dia = [
        0.5 * l * (1.0 - p.diaphysis_fraction),
        0.5 * l * (1.0 + p.diaphysis_fraction),
    ];
    let n_pts = 65;
    let points: Vec<DVec3> = (0..n_pts)
        .map(|i| DVec3::new(0.0, 0.0, 0.5 * l - l * i as f64 / (n_pts - 1) as f64))
        .collect();
    let cl = Centerline::new(points, DVec3::Y).expect("straight centerline");
    let flare = |v: f64| {
        let d = (v - 0.5 * l).abs();
        1.0 + (p.end_flare - 1.0) * smoothstep(0.5 * l * p.diaphysis_fraction, 0.5 * l - cap, d)
    };
    let outer_axes = |v: f64| (a0 * flare(v), b0 * flare(v));
    let (ca, cb) = (a0 - p.thickness, b0 - p.thickness);
    let rc = 0.5 * (ca + cb);
    let margin = 0.1 * l;
    let canal = [dia[0] - margin, dia[1] + margin];
    let canal_axes = |_: f64| (ca, cb);

    let len_o = (l - 2.0 * cap) + std::f64::consts::PI * cap;
    let len_c = (canal[1] - canal[0]) + std::f64::consts::PI * rc;
    // faces ≈ 2·n_seg·(rings_outer + rings_canal), rings = length / (2π·radius / n_seg).
    let n_seg = ((p.target_triangles as f64 * std::f64::consts::PI / (len_o / r0 + len_c / rc))
        .sqrt()
        .round() as usize)
        .max(12);
    let h = std::f64::consts::TAU * r0 / n_seg as f64;

    let outer_rings = capped_rings(cap, l - cap, cap, h, &outer_axes);
    let mut mesh = sweep(&cl, &outer_rings, 0.0, l, n_seg, Label::OuterCortex);
    let hc = std::f64::consts::TAU * rc / n_seg as f64;
    let canal_rings = capped_rings(canal[0], canal[1], rc, hc, &canal_axes);
    let mut canal_mesh = sweep(
        &cl,
        &canal_rings,
        canal[0] - rc,
        canal[1] + rc,
        n_seg,
        Label::Canal,
    );
    canal_mesh.flip();
    mesh.append(&canal_mesh);

    let profile = (0..=200)
        .map(|i| {
            let v = l * i as f64 / 200.0;
            let (a, b) = outer_axes(v);
            let radius = 0.5 * (a + b);
            let inside = v >= canal[0] && v <= canal[1];
            ProfileSample {
                v,
                radius,
                thickness: if inside { radius - rc } else { 0.0 },
            }
        })
        .collect();
    Ok(Bone {
        mesh,
        centerline: cl,
        profile,
        diaphysis: dia,
        meta: BoneMeta {
            id: format!("{}_shaft", p.kind.name()),
            kind: p.kind,
            side: p.side,
            sex: None,
            source: "procedural:shaft".into(),
            licence: "CC0-1.0 (generated)".into(),
            params: vec![
                ("length".into(), p.length),
                ("ap_diameter".into(), p.ap_diameter),
                ("ml_diameter".into(), p.ml_diameter),
                ("thickness".into(), p.thickness),
            ],
            frame: super::identity_frame(),
        },
    })
}
