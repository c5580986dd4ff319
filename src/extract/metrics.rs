//! How far an extracted pattern's lines lie from the true ones, in mm on
//! the unwrapped layer: x scaled by the layer's circumference 2πρ (ρ = R on
//! the outer layer, the canal radius on the inner one), y by R.

use crate::pattern::{Layer, P2, Pattern};
use serde::Serialize;

/// Distances between two patterns' lines on one layer, mm.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct LineErrors {
    /// Mean distance from a point of either pattern's lines to the other's.
    pub mean_mm: f64,
    /// Median of the same distances.
    pub median_mm: f64,
    /// 95th percentile of the same distances.
    pub p95_mm: f64,
    /// Symmetric Hausdorff distance.
    pub hausdorff_mm: f64,
}

/// Sample spacing along the lines, mm.
const STEP_MM: f64 = 0.1;

fn to_mm(p: P2, circ: f64, r: f64) -> [f64; 2] {
    [p[0] * circ, p[1] * r]
}

/// Points every [`STEP_MM`] along every line of `p` on `layer`, in mm.
fn samples(p: &Pattern, layer: Layer, circ: f64, r: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for e in &p.edges {
        for w in e.line(layer).windows(2) {
            let (a, b) = (to_mm(w[0], circ, r), to_mm(w[1], circ, r));
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let k = (len / STEP_MM).ceil().max(1.0) as usize;
            for i in 0..k {
                let t = i as f64 / k as f64;
                out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
            }
        }
        if let Some(l) = e.line(layer).last() {
            out.push(to_mm(*l, circ, r));
        }
    }
    out
}

fn segments(p: &Pattern, layer: Layer, circ: f64, r: f64) -> Vec<([f64; 2], [f64; 2])> {
    p.edges
        .iter()
        .flat_map(|e| {
            e.line(layer)
                .windows(2)
                .map(|w| (to_mm(w[0], circ, r), to_mm(w[1], circ, r)))
        })
        .collect()
}

fn seg_dist(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (q[0] - a[0] - t * d[0]).hypot(q[1] - a[1] - t * d[1])
}

/// Distance from each point to the nearest segment, x periodic with period `circ`.
fn distances(pts: &[[f64; 2]], segs: &[([f64; 2], [f64; 2])], circ: f64, out: &mut Vec<f64>) {
    use rayon::prelude::*;
    let d: Vec<f64> = pts
        .par_iter()
        .map(|q| {
            let mut best = f64::INFINITY;
            for (a, b) in segs {
                // Bring the segment within half a turn of the point.
                let mid = 0.5 * (a[0] + b[0]);
                let s = ((q[0] - mid) / circ).round() * circ;
                for k in [-1.0, 0.0, 1.0] {
                    let sh = s + k * circ;
                    let dd = seg_dist(*q, [a[0] + sh, a[1]], [b[0] + sh, b[1]]);
                    best = best.min(dd);
                }
            }
            best
        })
        .collect();
    out.extend(d);
}

/// Line distances between `extracted` and `truth` on `layer`; both charted
/// with the same placement, `radius_mm` the y unit R and `layer_radius_mm`
/// the layer's radius ρ.
pub fn line_errors(
    extracted: &Pattern,
    truth: &Pattern,
    layer: Layer,
    radius_mm: f64,
    layer_radius_mm: f64,
) -> LineErrors {
    let circ = std::f64::consts::TAU * layer_radius_mm;
    let (pe, pt) = (
        samples(extracted, layer, circ, radius_mm),
        samples(truth, layer, circ, radius_mm),
    );
    let (se, st) = (
        segments(extracted, layer, circ, radius_mm),
        segments(truth, layer, circ, radius_mm),
    );
    let mut d = Vec::with_capacity(pe.len() + pt.len());
    distances(&pe, &st, circ, &mut d);
    distances(&pt, &se, circ, &mut d);
    if d.is_empty() {
        return LineErrors {
            mean_mm: f64::NAN,
            median_mm: f64::NAN,
            p95_mm: f64::NAN,
            hausdorff_mm: f64::NAN,
        };
    }
    d.sort_by(f64::total_cmp);
    let q = |p: f64| d[((d.len() - 1) as f64 * p).round() as usize];
    LineErrors {
        mean_mm: d.iter().sum::<f64>() / d.len() as f64,
        median_mm: q(0.5),
        p95_mm: q(0.95),
        hausdorff_mm: *d.last().unwrap(),
    }
}
