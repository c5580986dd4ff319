//! Pattern statistics (`bonefrac patterns report`): per bone and type, the
//! acceptance rate, the rules that rejected attempts, every measured value
//! against the validation table's limits, and the zone and type mix against
//! the frequency table. A pure function of the tables, the bones and types,
//! the count and the seed; the command line writes it as CSV and SVG.

use super::rules::{MEASURES, Rules, ValidationRow};
use super::sample::{Engine, SampleError};
use super::validate::measure_values;
use super::{AoType, Zone};
use crate::seeds::case_seed;
use crate::svg::Bin;
use crate::vocab::BoneKind;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::Serialize;
use std::collections::BTreeMap;

/// Bars of each measure's histogram.
pub const HISTOGRAM_BINS: usize = 40;

/// What [`pattern_report`] measured.
#[derive(Clone, Debug, Serialize)]
pub struct PatternReport {
    /// Hash of the rule tables.
    pub rules_hash: String,
    /// Patterns asked for per bone and type.
    pub n: usize,
    /// Run seed.
    pub seed: u64,
    /// Attempts per pattern before giving up.
    pub max_attempts: u32,
    /// One entry per bone, in the order asked for.
    pub bones: Vec<BoneReport>,
}

/// The statistics of one bone.
#[derive(Clone, Debug, Serialize)]
pub struct BoneReport {
    /// The bone.
    pub bone: BoneKind,
    /// One entry per type, in the order asked for.
    pub types: Vec<TypeReport>,
    /// `n` types drawn by the frequency table's type shares, one row per type of the table.
    pub type_mix: Vec<Share>,
}

/// The statistics of one bone and type.
#[derive(Clone, Debug, Serialize)]
pub struct TypeReport {
    /// The type.
    pub ao: AoType,
    /// Patterns accepted within `max_attempts`.
    pub accepted: usize,
    /// Patterns that found no accepted sample within `max_attempts`.
    pub failed: usize,
    /// Samples drawn.
    pub attempts: usize,
    /// `accepted / attempts`.
    pub acceptance_rate: f64,
    /// Rules that rejected samples, most frequent first (ties by rule id).
    pub rejections: Vec<Rejection>,
    /// Measured values of the accepted patterns, in [`MEASURES`] order (measures with no finite value left out).
    pub measures: Vec<MeasureStats>,
    /// Zones of the accepted patterns against the frequency table, one row per zone of the table.
    pub zones: Vec<Share>,
}

/// One rule that rejected samples.
#[derive(Clone, Debug, Serialize)]
pub struct Rejection {
    /// Rule id (`classify` for a class other than the sampled type).
    pub rule_id: String,
    /// Samples it rejected.
    pub count: usize,
    /// `count / attempts`.
    pub share_of_attempts: f64,
}

/// One measure over the accepted patterns of a bone and type.
#[derive(Clone, Debug, Serialize)]
pub struct MeasureStats {
    /// Measure name (see [`MEASURES`]).
    pub measure: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Values (a per-line or per-fragment measure has several per pattern).
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Smallest value.
    pub min: f64,
    /// 5 % quantile (linear interpolation).
    pub p05: f64,
    /// Median.
    pub median: f64,
    /// 95 % quantile.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
    /// The validation rule's lower limit (−∞, serialised as null, when none).
    pub target_min: f64,
    /// The validation rule's upper limit (+∞, serialised as null, when none).
    pub target_max: f64,
    /// The validation rule applied to this measure, if any.
    pub rule_id: Option<String>,
    /// Share of values within the limits (1e-9 slack).
    pub share_within: f64,
    /// [`HISTOGRAM_BINS`] bars over the values and the finite limits, 3 % padding each side.
    pub histogram: Vec<Bin>,
}

/// A target share from the frequency table and the measured one.
#[derive(Clone, Debug, Serialize)]
pub struct Share {
    /// Zone name or type code.
    pub key: String,
    /// The table's share.
    pub target_share: f64,
    /// Measured share, `count / n`.
    pub measured_share: f64,
    /// Occurrences.
    pub count: usize,
    /// Occurrences of every key.
    pub n: usize,
}

/// Sample `n` patterns per bone and type (each at most `max_attempts`
/// times), counting every rejection, and compare what was accepted with the
/// tables. Pattern `i` of bone `bi` and type `ti` (their positions in the
/// slices) draws from `case_seed(seed ^ bi << 40 ^ ti << 48, i)`.
pub fn pattern_report(
    rules: &Rules,
    bones: &[BoneKind],
    types: &[AoType],
    n: usize,
    seed: u64,
    max_attempts: u32,
) -> Result<PatternReport, SampleError> {
    let mut out = Vec::with_capacity(bones.len());
    for (bi, &bone) in bones.iter().enumerate() {
        let mut reports = Vec::with_capacity(types.len());
        for (ti, &ao) in types.iter().enumerate() {
            let engine = Engine::new(rules, bone, ao)?;
            let stream = seed ^ ((bi as u64) << 40) ^ ((ti as u64) << 48);
            reports.push(type_report(rules, &engine, n, stream, max_attempts));
        }
        out.push(BoneReport {
            bone,
            types: reports,
            type_mix: type_mix(rules, bone, n, case_seed(seed, 0xF00D + bi as u64)),
        });
    }
    Ok(PatternReport {
        rules_hash: rules.hash.clone(),
        n,
        seed,
        max_attempts,
        bones: out,
    })
}

/// Sample `n` patterns of one engine and summarise them.
fn type_report(
    rules: &Rules,
    engine: &Engine,
    n: usize,
    stream: u64,
    max_attempts: u32,
) -> TypeReport {
    let (mut accepted, mut failed, mut attempts) = (0usize, 0usize, 0usize);
    let mut rejections: BTreeMap<String, usize> = BTreeMap::new();
    let mut values: BTreeMap<&'static str, Vec<f64>> = BTreeMap::new();
    let mut zones = [0usize; 3];
    for i in 0..n {
        let mut rng = Pcg64::seed_from_u64(case_seed(stream, i as u64));
        let mut ok = false;
        for _ in 0..max_attempts.max(1) {
            attempts += 1;
            let r = engine.evaluate(&engine.sample(&mut rng));
            if r.accepted() {
                for &(name, _, _) in MEASURES {
                    values.entry(name).or_default().extend(
                        measure_values(&r.measures, name)
                            .into_iter()
                            .map(|x| x.1)
                            .filter(|v| v.is_finite()),
                    );
                }
                if let Some(z) = r.classification.zone {
                    zones[zone_index(z)] += 1;
                }
                ok = true;
                break;
            }
            for v in &r.violations {
                *rejections.entry(v.rule_id.clone()).or_default() += 1;
            }
        }
        if ok {
            accepted += 1;
        } else {
            failed += 1;
        }
    }
    let per_attempt = |c: usize| c as f64 / attempts.max(1) as f64;
    let mut rejections: Vec<Rejection> = rejections
        .into_iter()
        .map(|(rule_id, count)| Rejection {
            rule_id,
            count,
            share_of_attempts: per_attempt(count),
        })
        .collect();
    rejections.sort_by(|a, b| b.count.cmp(&a.count).then(a.rule_id.cmp(&b.rule_id)));
    let checks = rules.checks(engine.bone, engine.ao);
    let measures = MEASURES
        .iter()
        .filter_map(|&(name, unit, _)| {
            let rule = checks.iter().find(|c| c.measure == name).copied();
            measure_stats(name, unit, values.remove(name).unwrap_or_default(), rule)
        })
        .collect();
    let zn: usize = zones.iter().sum();
    let zones = rules
        .zone_shares(engine.bone)
        .into_iter()
        .map(|(z, target)| share(z.name(), target, zones[zone_index(z)], zn))
        .collect();
    TypeReport {
        ao: engine.ao,
        accepted,
        failed,
        attempts,
        acceptance_rate: per_attempt(accepted),
        rejections,
        measures,
        zones,
    }
}

fn zone_index(z: Zone) -> usize {
    Zone::ALL.iter().position(|q| *q == z).unwrap_or(1)
}

fn share(key: &str, target_share: f64, count: usize, n: usize) -> Share {
    Share {
        key: key.into(),
        target_share,
        measured_share: count as f64 / n.max(1) as f64,
        count,
        n,
    }
}

/// Summarise one measure's values (`None` when there are none).
fn measure_stats(
    measure: &'static str,
    unit: &'static str,
    mut vals: Vec<f64>,
    rule: Option<&ValidationRow>,
) -> Option<MeasureStats> {
    if vals.is_empty() {
        return None;
    }
    vals.sort_by(f64::total_cmp);
    let (lo, hi) = rule
        .map(|r| (r.min, r.max))
        .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let within = vals
        .iter()
        .filter(|v| **v >= lo - 1e-9 && **v <= hi + 1e-9)
        .count() as f64
        / vals.len() as f64;
    Some(MeasureStats {
        measure,
        unit,
        n: vals.len(),
        mean: vals.iter().sum::<f64>() / vals.len() as f64,
        min: vals[0],
        p05: quantile(&vals, 0.05),
        median: quantile(&vals, 0.5),
        p95: quantile(&vals, 0.95),
        max: vals[vals.len() - 1],
        target_min: lo,
        target_max: hi,
        rule_id: rule.map(|r| r.rule_id.clone()),
        share_within: within,
        histogram: histogram(&vals, lo, hi),
    })
}

/// The `q` quantile of sorted values, linearly interpolated (NaN when empty).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let t = q * (sorted.len() - 1) as f64;
    let (i, j) = (t.floor() as usize, t.ceil() as usize);
    sorted[i] + (t - i as f64) * (sorted[j] - sorted[i])
}

/// [`HISTOGRAM_BINS`] equal bars over the sorted values and the finite
/// limits, padded by 3 % of the range each side (±0.5 when the range is empty).
fn histogram(sorted: &[f64], lo: f64, hi: f64) -> Vec<Bin> {
    let mut vmin = sorted.first().copied().unwrap_or(0.0);
    let mut vmax = sorted.last().copied().unwrap_or(1.0);
    for l in [lo, hi] {
        if l.is_finite() {
            vmin = vmin.min(l);
            vmax = vmax.max(l);
        }
    }
    if vmax - vmin < 1e-9 {
        vmin -= 0.5;
        vmax += 0.5;
    }
    let pad = 0.03 * (vmax - vmin);
    let (vmin, vmax) = (vmin - pad, vmax + pad);
    let bins = HISTOGRAM_BINS;
    let mut counts = vec![0u64; bins];
    for v in sorted {
        let k = (((v - vmin) / (vmax - vmin)) * bins as f64)
            .floor()
            .clamp(0.0, bins as f64 - 1.0) as usize;
        counts[k] += 1;
    }
    let edge = |k: usize| vmin + (vmax - vmin) * k as f64 / bins as f64;
    counts
        .into_iter()
        .enumerate()
        .map(|(k, c)| (edge(k), edge(k + 1), c))
        .collect()
}

/// Draw `n` types by the table's type shares and count them.
fn type_mix(rules: &Rules, bone: BoneKind, n: usize, seed: u64) -> Vec<Share> {
    let shares = rules.type_shares(bone);
    if shares.is_empty() {
        return Vec::new();
    }
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut counts = vec![0usize; shares.len()];
    let total: f64 = shares.iter().map(|s| s.1).sum();
    for _ in 0..n {
        let u: f64 = rand::RngExt::random::<f64>(&mut rng) * total;
        let mut acc = 0.0;
        let k = shares.iter().position(|s| {
            acc += s.1;
            u < acc
        });
        counts[k.unwrap_or(shares.len() - 1)] += 1;
    }
    shares
        .iter()
        .zip(counts)
        .map(|(&(t, s), c)| share(t.code(), s, c, n))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 2.0);
        assert!((quantile(&v, 0.05) - 0.2).abs() < 1e-12);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn histogram_spans_values_and_limits() {
        let h = histogram(&[1.0, 2.0, 2.0, 3.0], 0.0, f64::INFINITY);
        assert_eq!(h.len(), HISTOGRAM_BINS);
        assert_eq!(h.iter().map(|b| b.2).sum::<u64>(), 4);
        assert!(h[0].0 < 0.0 && h[HISTOGRAM_BINS - 1].1 > 3.0);
    }
}
