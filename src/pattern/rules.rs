//! The forensic rule tables (`forensic_rules/`): sampling distributions,
//! validation limits and type/zone frequencies, as CSV files a researcher can
//! read and edit.
//!
//! * `sampling.csv`: `bone,type,parameter,distribution,p1,p2,min,max,unit,source`
//!   — one distribution per parameter; `*` in `bone` or `type` is a default
//!   that a more specific row overrides (bone and type > bone > type > both `*`).
//! * `validation.csv`: `rule_id,bone,type,measure,min,max,unit,source` — the
//!   limits a sample must meet; an empty `min` or `max` is no limit; a more
//!   specific row with the same `rule_id` overrides a general one.
//! * `frequencies.csv`: `bone,kind,key,share,source` — `kind` is `type` (key
//!   an AO/OTA type) or `zone` (key `proximal`, `middle`, `distal`); shares are
//!   normalised per bone and kind.
//!
//! Loading collects every problem, each naming the file, line, column and what
//! was expected ([`RuleIssue`]).

use super::{AoType, Zone};
use crate::vocab::BoneKind;
use rand::Rng;
use rand_distr::{Bernoulli, Distribution, LogNormal, Normal, Uniform};
use std::fmt;
use std::path::Path;

/// The embedded default tables (the repository's `forensic_rules/`).
pub const EMBEDDED_SAMPLING: &str = include_str!("../../forensic_rules/sampling.csv");
/// The embedded default validation table.
pub const EMBEDDED_VALIDATION: &str = include_str!("../../forensic_rules/validation.csv");
/// The embedded default frequency table.
pub const EMBEDDED_FREQUENCIES: &str = include_str!("../../forensic_rules/frequencies.csv");

/// The file names in a rules folder.
pub const FILES: [&str; 3] = ["sampling.csv", "validation.csv", "frequencies.csv"];

/// One problem in a rule table.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct RuleIssue {
    /// File name (`sampling.csv`).
    pub file: String,
    /// 1-based line, or 0 for a problem of the whole table.
    pub line: u64,
    /// 1-based column, or 0 when no single column is at fault.
    pub column: usize,
    /// Column name, empty when no single column is at fault.
    pub column_name: String,
    /// What was expected.
    pub expected: String,
    /// What was found.
    pub found: String,
}

impl fmt::Display for RuleIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
            if self.column > 0 {
                write!(f, ":{} ({})", self.column, self.column_name)?;
            }
        }
        write!(f, ": expected {}, found {}", self.expected, self.found)
    }
}

/// Loading or checking the rule tables failed.
#[derive(Debug, thiserror::Error)]
pub enum RulesError {
    /// A table could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// One or more problems in the tables' contents.
    #[error("{} problem(s) in the rule tables:\n{}", .0.len(), .0.iter().map(|i| format!("  {i}")).collect::<Vec<_>>().join("\n"))]
    Table(Vec<RuleIssue>),
}

impl RulesError {
    /// Every issue (an I/O error is one issue without a line).
    pub fn issues(&self) -> Vec<RuleIssue> {
        match self {
            RulesError::Io { file, source } => vec![RuleIssue {
                file: file.clone(),
                line: 0,
                column: 0,
                column_name: String::new(),
                expected: "a readable file".into(),
                found: source.to_string(),
            }],
            RulesError::Table(v) => v.clone(),
        }
    }
}

/// A sampling distribution, as written in the table.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum DistKind {
    /// Always `p1`.
    Const,
    /// Uniform on `[p1, p2)`.
    Uniform,
    /// Normal with mean `p1` and standard deviation `p2`.
    Normal,
    /// Log-normal: `ln X` is normal with mean `p1`, sd `p2`.
    LogNormal,
    /// 1 with probability `p1`, else 0.
    Bernoulli,
    /// Integer uniform on `p1..=p2`.
    IntUniform,
}

impl DistKind {
    fn parse(s: &str) -> Option<DistKind> {
        Some(match s {
            "const" => DistKind::Const,
            "uniform" => DistKind::Uniform,
            "normal" => DistKind::Normal,
            "lognormal" => DistKind::LogNormal,
            "bernoulli" => DistKind::Bernoulli,
            "int_uniform" => DistKind::IntUniform,
            _ => return None,
        })
    }
}

/// A ready-to-sample distribution, clamped to `[min, max]`.
#[derive(Clone, Copy, Debug)]
pub struct Dist {
    inner: DistInner,
    lo: f64,
    hi: f64,
}

#[derive(Clone, Copy, Debug)]
enum DistInner {
    Const(f64),
    Uniform(Uniform<f64>),
    Normal(Normal<f64>),
    LogNormal(LogNormal<f64>),
    Bernoulli(Bernoulli),
    Int(i64, i64),
}

impl Dist {
    /// A constant.
    pub fn constant(v: f64) -> Dist {
        Dist {
            inner: DistInner::Const(v),
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
        }
    }

    /// Draw one value.
    #[inline]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let v = match &self.inner {
            DistInner::Const(v) => *v,
            DistInner::Uniform(d) => d.sample(rng),
            DistInner::Normal(d) => d.sample(rng),
            DistInner::LogNormal(d) => d.sample(rng),
            DistInner::Bernoulli(d) => f64::from(u8::from(d.sample(rng))),
            DistInner::Int(a, b) => rand::RngExt::random_range(rng, *a..=*b) as f64,
        };
        v.clamp(self.lo, self.hi)
    }

    /// The largest value it can return (for a bounded distribution or clamp).
    pub fn upper(&self) -> f64 {
        let raw = match &self.inner {
            DistInner::Const(v) => *v,
            DistInner::Int(_, b) => *b as f64,
            DistInner::Bernoulli(_) => 1.0,
            _ => f64::INFINITY,
        };
        raw.min(self.hi)
    }
}

/// One row of `sampling.csv`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SamplingRow {
    /// Bone, or `None` for every bone (`*`).
    pub bone: Option<BoneKind>,
    /// Type, or `None` for every type (`*`).
    pub ao_type: Option<AoType>,
    /// Parameter name.
    pub parameter: String,
    /// Distribution.
    pub kind: DistKind,
    /// First parameter.
    pub p1: f64,
    /// Second parameter (NaN when unused).
    pub p2: f64,
    /// Lower clamp (−∞ when empty).
    pub min: f64,
    /// Upper clamp (+∞ when empty).
    pub max: f64,
    /// Unit.
    pub unit: String,
    /// Source of the number.
    pub source: String,
    /// Line in the file.
    pub line: u64,
    #[serde(skip)]
    dist: Option<Dist>,
}

impl SamplingRow {
    /// The distribution, ready to sample.
    pub fn dist(&self) -> Dist {
        self.dist.unwrap_or(Dist::constant(self.p1))
    }
}

/// One row of `validation.csv`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ValidationRow {
    /// Rule id.
    pub rule_id: String,
    /// Bone, or `None` for every bone.
    pub bone: Option<BoneKind>,
    /// Type, or `None` for every type.
    pub ao_type: Option<AoType>,
    /// What is measured (see [`MEASURES`]).
    pub measure: String,
    /// Lower limit (−∞ when empty).
    pub min: f64,
    /// Upper limit (+∞ when empty).
    pub max: f64,
    /// Unit.
    pub unit: String,
    /// Source.
    pub source: String,
    /// Line in the file.
    pub line: u64,
}

/// One row of `frequencies.csv`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FrequencyRow {
    /// Bone, or `None` for every bone.
    pub bone: Option<BoneKind>,
    /// `type` or `zone`.
    pub kind: String,
    /// The type code or zone name.
    pub key: String,
    /// Relative share (normalised per bone and kind).
    pub share: f64,
    /// Source.
    pub source: String,
    /// Line in the file.
    pub line: u64,
}

/// Every sampling parameter the samplers read, with its unit and meaning.
pub const PARAMETERS: &[(&str, &str, &str)] = &[
    ("points", "count", "points per turn of a line"),
    ("waviness_r", "R", "sd of the low harmonics (2-5) of a line"),
    (
        "irregularity_r",
        "R",
        "sd of the high harmonics (6-11) of a line",
    ),
    (
        "bevel_r",
        "R",
        "axial offset of the inner line from the outer one",
    ),
    (
        "inner_radius_ratio",
        "ratio",
        "canal radius over outer radius: inner amplitude scale",
    ),
    (
        "radius_mm",
        "mm",
        "typical generalized radius R of the bone",
    ),
    (
        "angle_deg",
        "deg",
        "angle of the main line's plane to the transverse plane",
    ),
    (
        "helix_angle_deg",
        "deg",
        "angle of a spiral line to the transverse plane",
    ),
    (
        "axial_segment_turns",
        "turns",
        "width around the shaft of the spiral's axial segment",
    ),
    (
        "p_right_handed",
        "probability",
        "share of spirals rising with x",
    ),
    (
        "wedge_width_turns",
        "turns",
        "width of the wedge around the shaft",
    ),
    (
        "wedge_height_r",
        "R",
        "axial height of the wedge at its middle",
    ),
    (
        "wedge_upper_share",
        "ratio",
        "share of the wedge height on the distal side of the main line",
    ),
    (
        "p_spiral_wedge",
        "probability",
        "share of B2 wedges on a spiral (torsion) line",
    ),
    ("wedge_fragments", "count", "pieces of a fragmentary wedge"),
    (
        "segment_length_r",
        "R",
        "axial length of the intermediate segment",
    ),
    (
        "intermediate_fragments",
        "count",
        "pieces of a fragmentary segment",
    ),
    (
        "split_width_turns",
        "turns",
        "width around the shaft of a line splitting a wedge or segment",
    ),
];

/// The parameters a type's sampler needs.
pub fn required_params(ao: AoType) -> &'static [&'static str] {
    const COMMON: [&str; 6] = [
        "points",
        "waviness_r",
        "irregularity_r",
        "bevel_r",
        "inner_radius_ratio",
        "radius_mm",
    ];
    macro_rules! with_common {
        ($($p:literal),*) => { &[COMMON[0], COMMON[1], COMMON[2], COMMON[3], COMMON[4], COMMON[5], $($p),*] };
    }
    match ao {
        AoType::A1 => with_common!("helix_angle_deg", "axial_segment_turns", "p_right_handed"),
        AoType::A2 | AoType::A3 => with_common!("angle_deg"),
        AoType::B2 => with_common!(
            "angle_deg",
            "helix_angle_deg",
            "axial_segment_turns",
            "p_right_handed",
            "wedge_width_turns",
            "wedge_height_r",
            "wedge_upper_share",
            "p_spiral_wedge"
        ),
        AoType::B3 => with_common!(
            "angle_deg",
            "wedge_width_turns",
            "wedge_height_r",
            "wedge_upper_share",
            "wedge_fragments",
            "split_width_turns"
        ),
        AoType::C2 => with_common!("angle_deg", "segment_length_r"),
        AoType::C3 => with_common!(
            "angle_deg",
            "segment_length_r",
            "intermediate_fragments",
            "split_width_turns"
        ),
    }
}

/// Every measure a validation rule can limit, with its unit and meaning.
/// Measures marked "each" are checked for every line or fragment.
pub const MEASURES: &[(&str, &str, &str)] = &[
    ("fragments", "count", "number of fragments (regions)"),
    ("edges", "count", "number of fracture lines (graph edges)"),
    (
        "complete_lines",
        "count",
        "fewest lines met going along the shaft anywhere around it",
    ),
    (
        "line_length_r",
        "R",
        "length of each line on the outer layer",
    ),
    (
        "line_length_mm",
        "mm",
        "length of each line on the outer layer at the bone's radius_mm",
    ),
    (
        "total_line_length_r",
        "R",
        "sum of the line lengths on the outer layer",
    ),
    (
        "fragment_area_r2",
        "R^2",
        "outer area of each non-main fragment",
    ),
    (
        "fragment_centroid_r",
        "R",
        "|axial position| of each non-main fragment's centroid",
    ),
    (
        "axial_extent_r",
        "R",
        "axial extent of the pattern over both layers",
    ),
    (
        "contact_share",
        "ratio",
        "share of the circumference where the main fragments touch",
    ),
    (
        "bevel_r",
        "R",
        "largest mean axial offset between a line's inner and outer drawing",
    ),
    (
        "line_angle_deg",
        "deg",
        "angle of the main line's best-fit plane to the transverse plane",
    ),
    (
        "spiral_rise_r",
        "R",
        "net axial rise of the main line's steep (axial) segments (up and down cancel)",
    ),
    (
        "min_gap_r",
        "R",
        "smallest axial gap between two lines away from their shared nodes",
    ),
];

/// The loaded rule tables.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Rules {
    /// Where they came from (a folder, or `<embedded>`).
    pub origin: String,
    /// `sampling.csv` rows.
    pub sampling: Vec<SamplingRow>,
    /// `validation.csv` rows.
    pub validation: Vec<ValidationRow>,
    /// `frequencies.csv` rows.
    pub frequencies: Vec<FrequencyRow>,
    /// BLAKE3 of the three tables' texts, 16 hex digits (the manifests' `rules_hash`).
    pub hash: String,
}

struct Reader<'a> {
    file: &'a str,
    headers: Vec<String>,
    issues: &'a mut Vec<RuleIssue>,
}

impl Reader<'_> {
    /// An issue at wanted column `i` (its name from the wanted list, its
    /// number the file's column).
    fn field(
        &mut self,
        line: u64,
        cols: &[usize],
        i: usize,
        expected: impl Into<String>,
        found: impl Into<String>,
    ) {
        let column_name = self.headers.get(i).cloned().unwrap_or_default();
        self.issues.push(RuleIssue {
            file: self.file.into(),
            line,
            column: cols.get(i).copied().unwrap_or(0),
            column_name,
            expected: expected.into(),
            found: found.into(),
        });
    }
}

/// Parse a CSV table into (line, fields by the wanted columns). Missing
/// columns and unreadable rows become issues.
fn read_table(
    file: &str,
    text: &str,
    wanted: &[&str],
    issues: &mut Vec<RuleIssue>,
) -> Vec<(u64, Vec<String>, Vec<usize>)> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let headers: Vec<String> = match rdr.headers() {
        Ok(h) => h.iter().map(|s| s.to_string()).collect(),
        Err(e) => {
            issues.push(RuleIssue {
                file: file.into(),
                line: 1,
                column: 0,
                column_name: String::new(),
                expected: format!("a header row: {}", wanted.join(",")),
                found: e.to_string(),
            });
            return Vec::new();
        }
    };
    let mut cols = Vec::with_capacity(wanted.len());
    for w in wanted {
        match headers.iter().position(|h| h == w) {
            Some(i) => cols.push(i),
            None => issues.push(RuleIssue {
                file: file.into(),
                line: 1,
                column: 0,
                column_name: (*w).into(),
                expected: format!("a column named '{w}' (header: {})", wanted.join(",")),
                found: format!("header '{}'", headers.join(",")),
            }),
        }
    }
    if cols.len() != wanted.len() {
        return Vec::new();
    }
    let mut out = Vec::new();
    for rec in rdr.records() {
        match rec {
            Ok(r) => {
                let line = r.position().map(|p| p.line()).unwrap_or(0);
                if r.iter().all(|f| f.is_empty()) {
                    continue;
                }
                let max_col = *cols.iter().max().unwrap_or(&0);
                if r.len() <= max_col {
                    issues.push(RuleIssue {
                        file: file.into(),
                        line,
                        column: r.len() + 1,
                        column_name: headers.get(r.len()).cloned().unwrap_or_default(),
                        expected: format!("{} fields", headers.len()),
                        found: format!("{} fields", r.len()),
                    });
                    continue;
                }
                let fields: Vec<String> = cols
                    .iter()
                    .map(|&c| r.get(c).unwrap_or("").to_string())
                    .collect();
                out.push((line, fields, cols.iter().map(|c| c + 1).collect()));
            }
            Err(e) => {
                let line = e.position().map(|p| p.line()).unwrap_or(0);
                issues.push(RuleIssue {
                    file: file.into(),
                    line,
                    column: 0,
                    column_name: String::new(),
                    expected: "a well-formed CSV row".into(),
                    found: e.to_string(),
                });
            }
        }
    }
    let _ = headers;
    out
}

fn parse_bone(s: &str) -> Result<Option<BoneKind>, ()> {
    if s == "*" {
        return Ok(None);
    }
    BoneKind::parse(s).map(Some).ok_or(())
}

fn parse_type(s: &str) -> Result<Option<AoType>, ()> {
    if s == "*" {
        return Ok(None);
    }
    AoType::parse(s).map(Some).ok_or(())
}

fn parse_num(s: &str, empty: f64) -> Result<f64, ()> {
    if s.is_empty() {
        return Ok(empty);
    }
    s.parse::<f64>().ok().filter(|v| !v.is_nan()).ok_or(())
}

const BONES: &str = "a bone (femur, tibia, fibula, humerus, radius, ulna) or *";
const TYPES: &str = "an AO/OTA type (A1 A2 A3 B2 B3 C2 C3, or Müller B1 C1) or *";

impl Rules {
    /// The embedded default tables.
    pub fn embedded() -> Result<Rules, RulesError> {
        Rules::parse(
            EMBEDDED_SAMPLING,
            EMBEDDED_VALIDATION,
            EMBEDDED_FREQUENCIES,
            "<embedded forensic_rules>",
        )
    }

    /// The one rule-table resolution of every command and config: the tables
    /// in `dir` when one is given (`--rules DIR`, `dataset.rules`), else the
    /// embedded tables — never a `forensic_rules/` that happens to be in the
    /// working directory.
    pub fn resolve(dir: Option<&Path>) -> Result<Rules, RulesError> {
        match dir {
            Some(d) => Rules::load(d),
            None => Rules::embedded(),
        }
    }

    /// Load `sampling.csv`, `validation.csv` and `frequencies.csv` from a folder.
    pub fn load(dir: &Path) -> Result<Rules, RulesError> {
        let mut texts = Vec::with_capacity(3);
        for f in FILES {
            let p = dir.join(f);
            texts.push(
                std::fs::read_to_string(&p).map_err(|source| RulesError::Io {
                    file: p.display().to_string(),
                    source,
                })?,
            );
        }
        Rules::parse(&texts[0], &texts[1], &texts[2], &dir.display().to_string())
    }

    /// Parse the three tables from text, collecting every problem.
    pub fn parse(
        sampling_text: &str,
        validation_text: &str,
        frequencies_text: &str,
        origin: &str,
    ) -> Result<Rules, RulesError> {
        let mut issues = Vec::new();
        let sampling = parse_sampling(sampling_text, &mut issues);
        let validation = parse_validation(validation_text, &mut issues);
        let frequencies = parse_frequencies(frequencies_text, &mut issues);
        // The content hash of the tables (the run's `rules_hash`): BLAKE3 of
        // the three texts, each closed by a zero byte.
        let mut h = blake3::Hasher::new();
        for t in [sampling_text, validation_text, frequencies_text] {
            h.update(t.as_bytes());
            h.update(&[0]);
        }
        let mut rules = Rules {
            origin: origin.into(),
            sampling,
            validation,
            frequencies,
            hash: String::new(),
        };
        rules.check_complete(&mut issues);
        if !issues.is_empty() {
            return Err(RulesError::Table(issues));
        }
        rules.hash = h.finalize().to_hex()[..16].to_string();
        Ok(rules)
    }

    /// The sampling row for a parameter of a bone and type (most specific first).
    pub fn param(&self, bone: BoneKind, ao: AoType, name: &str) -> Option<&SamplingRow> {
        let mut best: Option<(u8, &SamplingRow)> = None;
        for r in self.sampling.iter().filter(|r| r.parameter == name) {
            let rank = match (r.bone, r.ao_type) {
                (Some(b), Some(t)) if b == bone && t == ao => 3,
                (Some(b), None) if b == bone => 2,
                (None, Some(t)) if t == ao => 1,
                (None, None) => 0,
                _ => continue,
            };
            if best.is_none_or(|(k, _)| rank > k) {
                best = Some((rank, r));
            }
        }
        best.map(|b| b.1)
    }

    /// The validation rules that apply to a bone and type: per rule id, the most specific row.
    pub fn checks(&self, bone: BoneKind, ao: AoType) -> Vec<&ValidationRow> {
        let mut out: Vec<(u8, &ValidationRow)> = Vec::new();
        for r in &self.validation {
            let rank = match (r.bone, r.ao_type) {
                (Some(b), Some(t)) if b == bone && t == ao => 3,
                (Some(b), None) if b == bone => 2,
                (None, Some(t)) if t == ao => 1,
                (None, None) => 0,
                _ => continue,
            };
            match out.iter_mut().find(|(_, o)| o.rule_id == r.rule_id) {
                Some(slot) if rank > slot.0 => *slot = (rank, r),
                Some(_) => {}
                None => out.push((rank, r)),
            }
        }
        out.into_iter().map(|x| x.1).collect()
    }

    fn shares(&self, bone: BoneKind, kind: &str) -> Vec<(String, f64)> {
        let specific: Vec<&FrequencyRow> = self
            .frequencies
            .iter()
            .filter(|r| r.kind == kind && r.bone == Some(bone))
            .collect();
        let rows: Vec<&FrequencyRow> = if specific.is_empty() {
            self.frequencies
                .iter()
                .filter(|r| r.kind == kind && r.bone.is_none())
                .collect()
        } else {
            specific
        };
        let total: f64 = rows.iter().map(|r| r.share).sum();
        rows.iter()
            .map(|r| {
                (
                    r.key.clone(),
                    if total > 0.0 { r.share / total } else { 0.0 },
                )
            })
            .collect()
    }

    /// The type mix of a bone, normalised to 1 (Müller aliases merged).
    pub fn type_shares(&self, bone: BoneKind) -> Vec<(AoType, f64)> {
        let mut out: Vec<(AoType, f64)> = Vec::new();
        for (k, s) in self.shares(bone, "type") {
            if let Some(t) = AoType::parse(&k) {
                match out.iter_mut().find(|o| o.0 == t) {
                    Some(o) => o.1 += s,
                    None => out.push((t, s)),
                }
            }
        }
        out.sort_by_key(|o| o.0);
        out
    }

    /// The zone mix of a bone, normalised to 1.
    pub fn zone_shares(&self, bone: BoneKind) -> Vec<(Zone, f64)> {
        let mut out: Vec<(Zone, f64)> = self
            .shares(bone, "zone")
            .into_iter()
            .filter_map(|(k, s)| Zone::parse(&k).map(|z| (z, s)))
            .collect();
        out.sort_by_key(|o| o.0);
        out
    }

    fn check_complete(&self, issues: &mut Vec<RuleIssue>) {
        for bone in BoneKind::ALL {
            for ao in AoType::ALL {
                for p in required_params(ao) {
                    if self.param(bone, ao, p).is_none() {
                        issues.push(RuleIssue {
                            file: "sampling.csv".into(),
                            line: 0,
                            column: 0,
                            column_name: String::new(),
                            expected: format!(
                                "a row for parameter '{p}' that applies to {} {}",
                                bone.name(),
                                ao.code()
                            ),
                            found: "none".into(),
                        });
                    }
                }
            }
            for kind in ["type", "zone"] {
                let s = self.shares(bone, kind);
                if s.iter().map(|x| x.1).sum::<f64>() <= 0.0 {
                    issues.push(RuleIssue {
                        file: "frequencies.csv".into(),
                        line: 0,
                        column: 0,
                        column_name: String::new(),
                        expected: format!(
                            "{kind} shares for {} (or for *) with a positive sum",
                            bone.name()
                        ),
                        found: if s.is_empty() {
                            "none".into()
                        } else {
                            "a sum of 0".into()
                        },
                    });
                }
            }
        }
    }
}

fn parse_sampling(text: &str, issues: &mut Vec<RuleIssue>) -> Vec<SamplingRow> {
    const COLS: [&str; 10] = [
        "bone",
        "type",
        "parameter",
        "distribution",
        "p1",
        "p2",
        "min",
        "max",
        "unit",
        "source",
    ];
    let rows = read_table("sampling.csv", text, &COLS, issues);
    let mut rd = Reader {
        file: "sampling.csv",
        headers: Vec::new(),
        issues,
    };
    rd.headers = COLS.iter().map(|s| s.to_string()).collect();
    let mut out: Vec<SamplingRow> = Vec::new();
    for (line, f, cols) in rows {
        let n0 = rd.issues.len();
        let bone = parse_bone(&f[0]).unwrap_or_else(|_| {
            rd.field(line, &cols, 0, BONES, format!("'{}'", f[0]));
            None
        });
        let ao = parse_type(&f[1]).unwrap_or_else(|_| {
            rd.field(line, &cols, 1, TYPES, format!("'{}'", f[1]));
            None
        });
        let unit = PARAMETERS.iter().find(|p| p.0 == f[2]).map(|p| p.1);
        if unit.is_none() {
            rd.field(
                line,
                &cols,
                2,
                format!(
                    "a known parameter ({})",
                    PARAMETERS
                        .iter()
                        .map(|p| p.0)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                format!("'{}'", f[2]),
            );
        }
        let kind = DistKind::parse(&f[3]);
        if kind.is_none() {
            rd.field(
                line,
                &cols,
                3,
                "a distribution (const, uniform, normal, lognormal, bernoulli, int_uniform)",
                format!("'{}'", f[3]),
            );
        }
        let mut num = |i: usize, empty: f64, what: &str| {
            parse_num(&f[i], empty).unwrap_or_else(|_| {
                rd.field(line, &cols, i, what.to_string(), format!("'{}'", f[i]));
                f64::NAN
            })
        };
        let p1 = num(4, f64::NAN, "a number");
        let p2 = num(5, f64::NAN, "a number or empty");
        let min = num(6, f64::NEG_INFINITY, "a number or empty");
        let max = num(7, f64::INFINITY, "a number or empty");
        if f[4].is_empty() {
            rd.field(line, &cols, 4, "a number", "an empty field");
        }
        if let Some(u) = unit
            && f[8] != u
        {
            rd.field(
                line,
                &cols,
                8,
                format!("unit '{u}' for {}", f[2]),
                format!("'{}'", f[8]),
            );
        }
        if f[9].is_empty() {
            rd.field(
                line,
                &cols,
                9,
                "a source (a reference, or 'suggested')",
                "an empty field",
            );
        }
        if min > max {
            rd.field(
                line,
                &cols,
                7,
                format!("max ≥ min ({min})"),
                format!("{max}"),
            );
        }
        let mut dist = None;
        if let Some(k) = kind
            && rd.issues.len() == n0
        {
            let bad = |rd: &mut Reader, col: usize, e: &str, v: f64| {
                rd.field(line, &cols, col, e.to_string(), format!("{v}"))
            };
            let inner = match k {
                DistKind::Const => Some(DistInner::Const(p1)),
                DistKind::Uniform => match Uniform::new(p1, p2) {
                    Ok(u) if p2.is_finite() && p1.is_finite() => Some(DistInner::Uniform(u)),
                    _ => {
                        bad(&mut rd, 5, &format!("p2 > p1 ({p1}) for a uniform"), p2);
                        None
                    }
                },
                DistKind::Normal => match Normal::new(p1, p2) {
                    Ok(d) if p2.is_finite() && p2 >= 0.0 => Some(DistInner::Normal(d)),
                    _ => {
                        bad(&mut rd, 5, "a standard deviation ≥ 0", p2);
                        None
                    }
                },
                DistKind::LogNormal => match LogNormal::new(p1, p2) {
                    Ok(d) if p2.is_finite() && p2 >= 0.0 => Some(DistInner::LogNormal(d)),
                    _ => {
                        bad(&mut rd, 5, "a log standard deviation ≥ 0", p2);
                        None
                    }
                },
                DistKind::Bernoulli => match Bernoulli::new(p1) {
                    Ok(d) => Some(DistInner::Bernoulli(d)),
                    Err(_) => {
                        bad(&mut rd, 4, "a probability in [0, 1]", p1);
                        None
                    }
                },
                DistKind::IntUniform => {
                    if p1.fract() != 0.0
                        || p2.fract() != 0.0
                        || p2.is_nan()
                        || p1 > p2
                        || p1.abs() > 1e9
                        || p2.abs() > 1e9
                    {
                        bad(&mut rd, 5, &format!("integers p1 ≤ p2 (p1 = {p1})"), p2);
                        None
                    } else {
                        Some(DistInner::Int(p1 as i64, p2 as i64))
                    }
                }
            };
            dist = inner.map(|inner| Dist {
                inner,
                lo: min,
                hi: max,
            });
        }
        if rd.issues.len() != n0 {
            continue;
        }
        if let Some(prev) = out
            .iter()
            .find(|r| r.bone == bone && r.ao_type == ao && r.parameter == f[2])
        {
            rd.field(
                line,
                &cols,
                2,
                format!(
                    "one row per (bone, type, parameter); line {} has it already",
                    prev.line
                ),
                format!("'{}' again", f[2]),
            );
            continue;
        }
        out.push(SamplingRow {
            bone,
            ao_type: ao,
            parameter: f[2].clone(),
            kind: kind.unwrap_or(DistKind::Const),
            p1,
            p2,
            min,
            max,
            unit: f[8].clone(),
            source: f[9].clone(),
            line,
            dist,
        });
    }
    out
}

fn parse_validation(text: &str, issues: &mut Vec<RuleIssue>) -> Vec<ValidationRow> {
    const COLS: [&str; 8] = [
        "rule_id", "bone", "type", "measure", "min", "max", "unit", "source",
    ];
    let rows = read_table("validation.csv", text, &COLS, issues);
    let mut rd = Reader {
        file: "validation.csv",
        headers: COLS.iter().map(|s| s.to_string()).collect(),
        issues,
    };
    let mut out: Vec<ValidationRow> = Vec::new();
    for (line, f, cols) in rows {
        let n0 = rd.issues.len();
        if f[0].is_empty()
            || !f[0]
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '.' || ch == '-')
        {
            rd.field(
                line,
                &cols,
                0,
                "a rule id (letters, digits, _ . -)",
                format!("'{}'", f[0]),
            );
        }
        let bone = parse_bone(&f[1]).unwrap_or_else(|_| {
            rd.field(line, &cols, 1, BONES, format!("'{}'", f[1]));
            None
        });
        let ao = parse_type(&f[2]).unwrap_or_else(|_| {
            rd.field(line, &cols, 2, TYPES, format!("'{}'", f[2]));
            None
        });
        let unit = MEASURES.iter().find(|m| m.0 == f[3]).map(|m| m.1);
        if unit.is_none() {
            rd.field(
                line,
                &cols,
                3,
                format!(
                    "a known measure ({})",
                    MEASURES.iter().map(|m| m.0).collect::<Vec<_>>().join(", ")
                ),
                format!("'{}'", f[3]),
            );
        }
        let min = parse_num(&f[4], f64::NEG_INFINITY).unwrap_or_else(|_| {
            rd.field(line, &cols, 4, "a number or empty", format!("'{}'", f[4]));
            f64::NAN
        });
        let max = parse_num(&f[5], f64::INFINITY).unwrap_or_else(|_| {
            rd.field(line, &cols, 5, "a number or empty", format!("'{}'", f[5]));
            f64::NAN
        });
        if f[4].is_empty() && f[5].is_empty() {
            rd.field(line, &cols, 4, "a min or a max", "both empty");
        }
        if min > max {
            rd.field(
                line,
                &cols,
                5,
                format!("max ≥ min ({min})"),
                format!("{max}"),
            );
        }
        if let Some(u) = unit
            && f[6] != u
        {
            rd.field(
                line,
                &cols,
                6,
                format!("unit '{u}' for {}", f[3]),
                format!("'{}'", f[6]),
            );
        }
        if f[7].is_empty() {
            rd.field(
                line,
                &cols,
                7,
                "a source (a reference, or 'suggested')",
                "an empty field",
            );
        }
        if rd.issues.len() != n0 {
            continue;
        }
        if let Some(prev) = out
            .iter()
            .find(|r| r.bone == bone && r.ao_type == ao && r.rule_id == f[0])
        {
            rd.field(
                line,
                &cols,
                0,
                format!(
                    "one row per (rule_id, bone, type); line {} has it already",
                    prev.line
                ),
                format!("'{}' again", f[0]),
            );
            continue;
        }
        out.push(ValidationRow {
            rule_id: f[0].clone(),
            bone,
            ao_type: ao,
            measure: f[3].clone(),
            min,
            max,
            unit: f[6].clone(),
            source: f[7].clone(),
            line,
        });
    }
    out
}

fn parse_frequencies(text: &str, issues: &mut Vec<RuleIssue>) -> Vec<FrequencyRow> {
    const COLS: [&str; 5] = ["bone", "kind", "key", "share", "source"];
    let rows = read_table("frequencies.csv", text, &COLS, issues);
    let mut rd = Reader {
        file: "frequencies.csv",
        headers: COLS.iter().map(|s| s.to_string()).collect(),
        issues,
    };
    let mut out: Vec<FrequencyRow> = Vec::new();
    for (line, f, cols) in rows {
        let n0 = rd.issues.len();
        let bone = parse_bone(&f[0]).unwrap_or_else(|_| {
            rd.field(line, &cols, 0, BONES, format!("'{}'", f[0]));
            None
        });
        match f[1].as_str() {
            "type" => {
                if AoType::parse(&f[2]).is_none() {
                    rd.field(
                        line,
                        &cols,
                        2,
                        "an AO/OTA type (A1 A2 A3 B2 B3 C2 C3, or Müller B1 C1)",
                        format!("'{}'", f[2]),
                    );
                }
            }
            "zone" => {
                if Zone::parse(&f[2]).is_none() {
                    rd.field(
                        line,
                        &cols,
                        2,
                        "a zone (proximal, middle, distal)",
                        format!("'{}'", f[2]),
                    );
                }
            }
            other => rd.field(line, &cols, 1, "'type' or 'zone'", format!("'{other}'")),
        }
        let share = match parse_num(&f[3], f64::NAN) {
            Ok(v) if v.is_finite() && v >= 0.0 => v,
            _ => {
                rd.field(line, &cols, 3, "a share ≥ 0", format!("'{}'", f[3]));
                0.0
            }
        };
        if f[4].is_empty() {
            rd.field(
                line,
                &cols,
                4,
                "a source (a reference, or 'suggested')",
                "an empty field",
            );
        }
        if rd.issues.len() != n0 {
            continue;
        }
        if let Some(prev) = out
            .iter()
            .find(|r| r.bone == bone && r.kind == f[1] && r.key == f[2])
        {
            rd.field(
                line,
                &cols,
                2,
                format!(
                    "one row per (bone, kind, key); line {} has it already",
                    prev.line
                ),
                format!("'{}' again", f[2]),
            );
            continue;
        }
        out.push(FrequencyRow {
            bone,
            kind: f[1].clone(),
            key: f[2].clone(),
            share,
            source: f[4].clone(),
            line,
        });
    }
    out
}
