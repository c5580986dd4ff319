//! The A3 transverse sampler: one closed, irregular line around the shaft,
//! drawn on both layers with a small bevel between them.

use super::{AoType, Edge, P2, Pattern, Region, Role};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal, Uniform};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Parameters of the transverse sampler. Lengths in units of R.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TransverseParams {
    /// Largest angle of the mean plane to the transverse plane, degrees
    /// (A3 means < 30). Default value: 20.
    pub max_angle_deg: f64,
    /// Standard deviation of the low-frequency waviness (harmonics 2–6), R. Default value: 0.06.
    pub waviness_sd: f64,
    /// Standard deviation of the point-to-point jaggedness, R. Default value: 0.02.
    pub jag_sd: f64,
    /// Points per layer around the shaft. Default value: 96.
    pub points: usize,
    /// Canal radius over outer radius: the inner line's amplitude scale. Unitless. Default value: 0.55.
    pub inner_radius_ratio: f64,
    /// Largest axial offset of the inner line from the outer one (bevel), R. Default value: 0.25.
    pub max_bevel: f64,
}

impl Default for TransverseParams {
    fn default() -> Self {
        TransverseParams {
            max_angle_deg: 20.0,
            waviness_sd: 0.06,
            jag_sd: 0.02,
            points: 96,
            inner_radius_ratio: 0.55,
            max_bevel: 0.25,
        }
    }
}

/// Sample an A3 transverse pattern. Deterministic for a given `rng` state.
pub fn sample_transverse<R: Rng + ?Sized>(p: &TransverseParams, rng: &mut R) -> Pattern {
    let angle = rng
        .random_range(0.0..p.max_angle_deg.max(1e-6))
        .to_radians();
    let tilt = angle.tan();
    let phase = rng.random_range(0.0..1.0);
    let x0 = rng.random_range(0.0..1.0);
    let bevel = rng.random_range(-p.max_bevel..=p.max_bevel);
    let n = p.points.max(8);
    let wave = Normal::new(0.0, p.waviness_sd.max(0.0)).expect("finite sd");
    let harmonics: Vec<(f64, f64, f64)> = (2..=6)
        .map(|k| {
            (
                k as f64,
                wave.sample(rng) / k as f64,
                rng.random_range(0.0..1.0),
            )
        })
        .collect();
    let jag = Normal::new(0.0, p.jag_sd.max(0.0)).expect("finite sd");
    let inner_wobble = Uniform::new(0.7, 1.0).expect("range");
    let inner_scale = inner_wobble.sample(rng);
    let shape = |x: f64, scale: f64| {
        let mut y = scale * tilt * (TAU * (x - phase)).sin();
        for &(k, a, ph) in &harmonics {
            y += scale * a * (TAU * (k * x + ph)).sin();
        }
        y
    };
    let line = |scale: f64, offset: f64, rng: &mut R| -> Vec<P2> {
        let mut pts: Vec<P2> = (0..n)
            .map(|j| {
                let x = x0 + j as f64 / n as f64;
                [x, offset + shape(x, scale) + jag.sample(rng)]
            })
            .collect();
        let first = pts[0];
        pts.push([first[0] + 1.0, first[1]]);
        pts
    };
    let outer = line(1.0, 0.0, rng);
    let inner = line(p.inner_radius_ratio * inner_scale, bevel, rng);
    Pattern {
        ao_type: AoType::A3,
        nodes: Vec::new(),
        edges: vec![Edge {
            start: None,
            end: None,
            outer,
            inner,
            left: 1,
            right: 0,
        }],
        regions: vec![
            Region {
                role: Role::ProximalMain,
            },
            Region {
                role: Role::DistalMain,
            },
        ],
        params: vec![
            ("angle_deg".into(), angle.to_degrees()),
            ("bevel_r".into(), bevel),
            ("phase_turns".into(), phase),
        ],
        bone: None,
        centre: None,
    }
}
