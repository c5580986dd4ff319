//! Where a pattern goes on the diaphysis: the fracture centre as a share of
//! the diaphysis (0 proximal … 1 distal), drawn by zone weights or fitted so
//! the pattern and its chart margin stay inside the diaphysis.

use super::{FractureOptions, zone_margin_mm};
use crate::bone::Bone;
use crate::pattern::Pattern;
use crate::seeds::weighted_index;
use rand::{Rng, RngExt};

/// Draw the fracture centre (share of the diaphysis) by the zone mix: a third
/// by weight, then uniform within it, clamped so the pattern and its margin fit
/// in the diaphysis. When the pattern cannot fit in the third at all, the
/// centre of the third is returned (the fracture engine then rejects the attempt).
pub fn zone_share(
    weights: [f64; 3],
    bone: &Bone,
    pattern: &Pattern,
    opts: &FractureOptions,
    long_edge_mm: f64,
    rng: &mut impl Rng,
) -> f64 {
    let k = weighted_index(weights.iter().copied(), rng.random()) as f64;
    let (t0, t1) = (k / 3.0, (k + 1.0) / 3.0);
    let [d0, d1] = bone.diaphysis;
    let len = d1 - d0;
    if !(len > 0.0) {
        return 0.5 * (t0 + t1);
    }
    let r = bone.profile_at(d0 + 0.5 * (t0 + t1) * len).radius;
    let (ylo, yhi) = pattern.y_range();
    let margin = zone_margin_mm(opts, r, long_edge_mm);
    // 2 % of R slack for the change of R within the third.
    let lo = ((-ylo * r + margin) * 1.02 / len).max(t0);
    let hi = (1.0 - (yhi * r + margin) * 1.02 / len).min(t1);
    let u: f64 = rng.random();
    if lo.is_finite() && hi.is_finite() && lo <= hi {
        lo + u * (hi - lo)
    } else {
        0.5 * (t0 + t1)
    }
}

/// `share` moved just enough that the pattern and its margin fit in the diaphysis.
pub fn fit_share(
    share: f64,
    bone: &Bone,
    pattern: &Pattern,
    opts: &FractureOptions,
    long_edge_mm: f64,
) -> f64 {
    let [d0, d1] = bone.diaphysis;
    let len = d1 - d0;
    if !(len > 0.0) {
        return share;
    }
    let r = bone.profile_at(d0 + share * len).radius;
    let (ylo, yhi) = pattern.y_range();
    let margin = zone_margin_mm(opts, r, long_edge_mm);
    let lo = (-ylo * r + margin) * 1.02 / len;
    let hi = 1.0 - (yhi * r + margin) * 1.02 / len;
    if lo.is_finite() && hi.is_finite() && lo <= hi {
        share.clamp(lo, hi)
    } else {
        share
    }
}
