//! Line shapes on the unwrapped cylinder: a periodic function y(x) made of a
//! planar-cut sinusoid (or a spiral sawtooth) plus harmonics, evaluated on
//! uniform grids with a rotation recurrence (no trigonometry per point).

use std::f64::consts::{PI, TAU};

/// Harmonics 2..=11: 2–5 are the waviness, 6–11 the irregularity.
pub(crate) const NH: usize = 10;

/// A spiral sawtooth: a helix rising by `rise` over `1 - w` turns from `x0`,
/// closed by a steep (axial) segment of width `w` back to the start.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Saw {
    pub rise: f64,
    pub x0: f64,
    pub w: f64,
}

impl Saw {
    #[inline]
    pub fn at(&self, x: f64) -> f64 {
        let u = x - self.x0;
        let u = u - u.floor();
        let a = 1.0 - self.w;
        if u <= a {
            self.rise * (u / a - 0.5)
        } else {
            self.rise * (0.5 - (u - a) / self.w)
        }
    }
}

/// One line: `base + tilt·sin(2π(x − phase)) + Σ a_k sin(2π(k x + φ_k)) [+ saw]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Wave {
    pub base: f64,
    pub tilt: f64,
    pub phase: f64,
    pub harm: [(f64, f64); NH],
    pub saw: Option<Saw>,
}

impl Wave {
    /// Direct evaluation (trigonometry per harmonic).
    pub fn at(&self, x: f64) -> f64 {
        let mut y = self.base + self.tilt * (TAU * (x - self.phase)).sin();
        for (i, &(a, ph)) in self.harm.iter().enumerate() {
            if a != 0.0 {
                y += a * (TAU * ((i + 2) as f64 * x + ph)).sin();
            }
        }
        if let Some(s) = &self.saw {
            y += s.at(x);
        }
        y
    }

    /// Evaluate at `x0 + j·dx` for `j in 0..n`, appending `[x, y]` to `out`.
    pub fn grid(&self, x0: f64, dx: f64, n: usize, out: &mut Vec<[f64; 2]>) {
        // (sin, cos) of each harmonic's angle, and of its step.
        let mut st = [(0.0f64, 0.0f64); NH + 1];
        let mut step = [(0.0f64, 0.0f64); NH + 1];
        let mut amp = [0.0f64; NH + 1];
        let mut m = 0;
        if self.tilt != 0.0 {
            st[0] = (TAU * (x0 - self.phase)).sin_cos();
            step[0] = (TAU * dx).sin_cos();
            amp[0] = self.tilt;
            m = 1;
        }
        for (i, &(a, ph)) in self.harm.iter().enumerate() {
            if a != 0.0 {
                let k = (i + 2) as f64;
                st[m] = (TAU * (k * x0 + ph)).sin_cos();
                step[m] = (TAU * k * dx).sin_cos();
                amp[m] = a;
                m += 1;
            }
        }
        out.reserve(n);
        for j in 0..n {
            let x = x0 + j as f64 * dx;
            let mut y = self.base;
            for h in 0..m {
                let (s, c) = st[h];
                y += amp[h] * s;
                let (ss, cs) = step[h];
                st[h] = (s * cs + c * ss, c * cs - s * ss);
            }
            if let Some(s) = &self.saw {
                y += s.at(x);
            }
            out.push([x, y]);
        }
    }
}

/// The wedge bump: 0 at the ends of [0, 1], 1 in the middle.
#[inline]
pub(crate) fn bump(u: f64) -> f64 {
    (PI * u.clamp(0.0, 1.0)).sin()
}

/// Smooth step from 0 to 1 on [0, 1].
#[inline]
pub(crate) fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The map from an outer-layer height to the inner layer: the line's shape
/// scaled by the canal/outer radius ratio `k`, plus the bevel. For two lines
/// (segmental types) at ±`half`, the scale applies about each line while the
/// gap between them is kept: `T(y) = k y + (1 − k)·half·g(y/half)/g(1)` with
/// the sigmoid `g(u) = u / (1 + |u|)`, so both lines' bases map to themselves.
/// Strictly increasing, so the order of lines at any x (the topology) is kept.
#[derive(Clone, Copy, Debug)]
pub(crate) struct InnerMap {
    pub k: f64,
    pub bevel: f64,
    pub half: Option<f64>,
}

impl InnerMap {
    #[inline]
    pub fn apply(&self, y: f64) -> f64 {
        match self.half {
            None => self.k * y + self.bevel,
            Some(h) => {
                let h = h.max(1e-6);
                let u = y / h;
                self.k * y + (1.0 - self.k) * h * 2.0 * u / (1.0 + u.abs()) + self.bevel
            }
        }
    }
}
