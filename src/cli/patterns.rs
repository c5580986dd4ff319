//! Pattern-only runs for the command line: `bonefrac patterns sample|report|check`
//! and `bonefrac rules check`. The binary only parses and dispatches here.

use bonefrac::bone::BoneKind;
use bonefrac::pattern::rules::{MEASURES, Rules, RulesError};
use bonefrac::pattern::sample::{Engine, SampleError, check_pattern};
use bonefrac::pattern::validate::measure_values;
use bonefrac::pattern::{AoType, Pattern, Zone, full_code, pattern_svg};
use bonefrac::seeds::{attempt_rng, case_seed};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `bonefrac patterns …`
#[derive(clap::Subcommand, Debug)]
pub enum PatternsCommand {
    /// Sample valid patterns of one type: JSON + SVG per pattern and a `samples.csv`.
    Sample {
        /// AO/OTA type (A1 A2 A3 B2 B3 C2 C3; Müller B1 C1 accepted).
        #[arg(long = "type")]
        ao: String,
        /// Bone (femur, tibia, fibula, humerus, radius, ulna).
        #[arg(long, default_value = "femur")]
        bone: String,
        /// Number of patterns.
        #[arg(short = 'n', long, default_value_t = 100)]
        n: usize,
        /// Run seed (each pattern's seed is a hash of it and the index).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Rule tables folder (default: `forensic_rules/` if present, else the embedded tables).
        #[arg(long)]
        rules: Option<PathBuf>,
        /// Attempts per pattern before giving up.
        #[arg(long, default_value_t = 200)]
        max_attempts: u32,
        /// Generalized radius R for the drawings' mm scale (default: the table's `radius_mm`).
        #[arg(long)]
        radius_mm: Option<f64>,
        /// Write no SVG drawings.
        #[arg(long)]
        no_svg: bool,
    },
    /// Acceptance rate per type, rejection reasons, measured statistics against the tables' targets (CSV + SVG histograms).
    Report {
        /// Bones, comma-separated, or `all`.
        #[arg(long, default_value = "femur")]
        bone: String,
        /// Types, comma-separated, or `all`.
        #[arg(long = "type", default_value = "all")]
        ao: String,
        /// Accepted patterns per bone and type.
        #[arg(short = 'n', long, default_value_t = 1000)]
        n: usize,
        /// Run seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Rule tables folder.
        #[arg(long)]
        rules: Option<PathBuf>,
        /// Attempts per pattern before giving up.
        #[arg(long, default_value_t = 200)]
        max_attempts: u32,
    },
    /// Validate and classify a pattern file (JSON, e.g. drawn by hand or exported by another tool).
    Check {
        /// The pattern JSON.
        file: PathBuf,
        /// Bone whose rules apply (default: the file's `bone`, else femur).
        #[arg(long)]
        bone: Option<String>,
        /// Rule tables folder.
        #[arg(long)]
        rules: Option<PathBuf>,
    },
}

/// `bonefrac rules …`
#[derive(clap::Subcommand, Debug)]
pub enum RulesCommand {
    /// Lint the rule tables: every problem with its file, line and column.
    Check {
        /// Rule tables folder.
        #[arg(long, default_value = "forensic_rules")]
        rules: PathBuf,
    },
}

/// A pattern-run command failed.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The rule tables.
    #[error(transparent)]
    Rules(#[from] RulesError),
    /// Sampling.
    #[error(transparent)]
    Sample(#[from] SampleError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A pattern file is not valid pattern JSON.
    #[error("{path}: not a pattern: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// CSV writing.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: csv::Error,
    },
    /// A bad argument.
    #[error("{0}")]
    Arg(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CliError + '_ {
    move |source| CliError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn parse_bone(s: &str) -> Result<BoneKind, CliError> {
    BoneKind::parse(s).ok_or_else(|| {
        CliError::Arg(format!(
            "'{s}' is not a bone (femur, tibia, fibula, humerus, radius, ulna)"
        ))
    })
}

fn parse_type(s: &str) -> Result<AoType, CliError> {
    AoType::parse(s).ok_or_else(|| {
        CliError::Arg(format!(
            "'{s}' is not a diaphyseal AO/OTA type (A1 A2 A3 B2 B3 C2 C3, or Müller B1 C1)"
        ))
    })
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    std::fs::write(path, bytes).map_err(io(path))
}

fn csv_writer(path: &Path) -> Result<csv::Writer<std::fs::File>, CliError> {
    csv::Writer::from_path(path).map_err(|source| CliError::Csv {
        path: path.to_path_buf(),
        source,
    })
}

fn csv_row<I, S>(w: &mut csv::Writer<std::fs::File>, path: &Path, row: I) -> Result<(), CliError>
where
    I: IntoIterator<Item = S>,
    S: AsRef<[u8]>,
{
    w.write_record(row).map_err(|source| CliError::Csv {
        path: path.to_path_buf(),
        source,
    })
}

/// Run a `patterns` subcommand.
pub fn run_patterns(cmd: PatternsCommand) -> Result<ExitCode, CliError> {
    match cmd {
        PatternsCommand::Sample {
            ao,
            bone,
            n,
            seed,
            out,
            rules,
            max_attempts,
            radius_mm,
            no_svg,
        } => {
            let rules = Rules::resolve(rules.as_deref())?;
            let (ao, bone) = (parse_type(&ao)?, parse_bone(&bone)?);
            let engine = Engine::new(&rules, bone, ao)?;
            let radius = radius_mm.unwrap_or(engine.radius_mm);
            std::fs::create_dir_all(&out).map_err(io(&out))?;
            let csv_path = out.join("samples.csv");
            let mut w = csv_writer(&csv_path)?;
            csv_row(
                &mut w,
                &csv_path,
                [
                    "index",
                    "seed",
                    "code",
                    "classified",
                    "attempts",
                    "fragments",
                    "edges",
                    "line_angle_deg",
                    "axial_extent_r",
                    "contact_share",
                    "error",
                ],
            )?;
            let mut failed = 0usize;
            for i in 0..n {
                let s = case_seed(seed, i as u64);
                let mut rng = attempt_rng(s, 0);
                match engine.sample_valid(&mut rng, max_attempts) {
                    Ok((p, r)) => {
                        let stem = out.join(format!("pattern_{i:05}"));
                        let json =
                            serde_json::to_string_pretty(&p).map_err(|source| CliError::Json {
                                path: stem.clone(),
                                source,
                            })?;
                        write(&stem.with_extension("json"), json.as_bytes())?;
                        if !no_svg {
                            write(
                                &stem.with_extension("svg"),
                                pattern_svg(&p, radius).as_bytes(),
                            )?;
                        }
                        let m = &r.measures;
                        csv_row(
                            &mut w,
                            &csv_path,
                            [
                                i.to_string(),
                                s.to_string(),
                                full_code(bone, ao, r.classification.zone),
                                r.classification.code(bone).unwrap_or_default(),
                                r.attempts.to_string(),
                                m.fragments.to_string(),
                                m.edges.to_string(),
                                format!("{:.3}", m.line_angle_deg),
                                format!("{:.4}", m.axial_extent_r),
                                format!("{:.4}", m.contact_share),
                                String::new(),
                            ],
                        )?;
                    }
                    Err(e) => {
                        failed += 1;
                        eprintln!("pattern {i}: {e}");
                        let row = [
                            i.to_string(),
                            s.to_string(),
                            full_code(bone, ao, None),
                            String::new(),
                            max_attempts.to_string(),
                        ];
                        let mut row: Vec<String> = row.into();
                        row.extend(std::iter::repeat_n(String::new(), 5));
                        row.push(e.to_string());
                        csv_row(&mut w, &csv_path, row)?;
                    }
                }
            }
            w.flush().map_err(io(&csv_path))?;
            eprintln!(
                "{}: {} {} patterns, {failed} failed (rules {})",
                out.display(),
                n - failed,
                full_code(bone, ao, None),
                rules.hash
            );
            Ok(if failed > 0 {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            })
        }
        PatternsCommand::Report {
            bone,
            ao,
            n,
            seed,
            out,
            rules,
            max_attempts,
        } => {
            let rules = Rules::resolve(rules.as_deref())?;
            let bones: Vec<BoneKind> = if bone == "all" {
                BoneKind::ALL.to_vec()
            } else {
                bone.split(',')
                    .map(|b| parse_bone(b.trim()))
                    .collect::<Result<_, _>>()?
            };
            let types: Vec<AoType> = if ao == "all" {
                AoType::ALL.to_vec()
            } else {
                ao.split(',')
                    .map(|t| parse_type(t.trim()))
                    .collect::<Result<_, _>>()?
            };
            std::fs::create_dir_all(out.join("plots")).map_err(io(&out))?;
            report(&rules, &bones, &types, n, seed, max_attempts, &out)?;
            eprintln!("{}: report written (rules {})", out.display(), rules.hash);
            Ok(ExitCode::SUCCESS)
        }
        PatternsCommand::Check { file, bone, rules } => {
            let rules = Rules::resolve(rules.as_deref())?;
            let text = std::fs::read_to_string(&file).map_err(io(&file))?;
            let p: Pattern = serde_json::from_str(&text).map_err(|source| CliError::Json {
                path: file.clone(),
                source,
            })?;
            let bone = match bone {
                Some(b) => parse_bone(&b)?,
                None => p.bone.unwrap_or(BoneKind::Femur),
            };
            let r = check_pattern(&rules, bone, &p)?;
            let out = serde_json::json!({
                "file": file.display().to_string(),
                "bone": bone.name(),
                "drawn_as": p.ao_type.code(),
                "classified_as": r.classification.code(bone),
                "accepted": r.accepted(),
                "classification": r.classification,
                "violations": r.violations,
                "measures": r.measures,
            });
            println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
            for v in &r.violations {
                eprintln!("{}: {v}", file.display());
            }
            if r.accepted() {
                eprintln!(
                    "{}: ok, {}",
                    file.display(),
                    r.classification.code(bone).unwrap_or_default()
                );
                Ok(ExitCode::SUCCESS)
            } else {
                Ok(ExitCode::from(1))
            }
        }
    }
}

/// Run a `rules` subcommand.
pub fn run_rules(cmd: RulesCommand) -> Result<ExitCode, CliError> {
    match cmd {
        RulesCommand::Check { rules } => match Rules::load(&rules) {
            Ok(r) => {
                eprintln!(
                    "{}: ok — {} sampling rows, {} validation rules, {} frequencies (hash {})",
                    rules.display(),
                    r.sampling.len(),
                    r.validation.len(),
                    r.frequencies.len(),
                    r.hash
                );
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => {
                let issues = e.issues();
                for i in &issues {
                    let mut i = i.clone();
                    if !i.file.contains('/') {
                        i.file = rules.join(&i.file).display().to_string();
                    }
                    eprintln!("{i}");
                }
                eprintln!("{}: {} problem(s)", rules.display(), issues.len());
                Ok(ExitCode::from(1))
            }
        },
    }
}

struct TypeStats {
    accepted: usize,
    attempts: usize,
    failed: usize,
    rejections: BTreeMap<String, usize>,
    values: BTreeMap<&'static str, Vec<f64>>,
    zones: [usize; 3],
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let t = q * (sorted.len() - 1) as f64;
    let (i, j) = (t.floor() as usize, t.ceil() as usize);
    sorted[i] + (t - i as f64) * (sorted[j] - sorted[i])
}

fn report(
    rules: &Rules,
    bones: &[BoneKind],
    types: &[AoType],
    n: usize,
    seed: u64,
    max_attempts: u32,
    out: &Path,
) -> Result<(), CliError> {
    let acc_path = out.join("acceptance.csv");
    let rej_path = out.join("rejections.csv");
    let mea_path = out.join("measures.csv");
    let fre_path = out.join("frequencies.csv");
    let mut acc = csv_writer(&acc_path)?;
    let mut rej = csv_writer(&rej_path)?;
    let mut mea = csv_writer(&mea_path)?;
    let mut fre = csv_writer(&fre_path)?;
    csv_row(
        &mut acc,
        &acc_path,
        [
            "bone",
            "type",
            "accepted",
            "failed",
            "attempts",
            "acceptance_rate",
        ],
    )?;
    csv_row(
        &mut rej,
        &rej_path,
        ["bone", "type", "rule_id", "count", "share_of_attempts"],
    )?;
    csv_row(
        &mut mea,
        &mea_path,
        [
            "bone",
            "type",
            "measure",
            "unit",
            "n",
            "mean",
            "min",
            "p05",
            "median",
            "p95",
            "max",
            "target_min",
            "target_max",
            "rule_id",
            "share_within",
        ],
    )?;
    csv_row(
        &mut fre,
        &fre_path,
        ["bone", "kind", "key", "target_share", "measured_share", "n"],
    )?;
    for (bi, &bone) in bones.iter().enumerate() {
        for (ti, &ao) in types.iter().enumerate() {
            let engine = Engine::new(rules, bone, ao)?;
            let mut st = TypeStats {
                accepted: 0,
                attempts: 0,
                failed: 0,
                rejections: BTreeMap::new(),
                values: BTreeMap::new(),
                zones: [0; 3],
            };
            for i in 0..n {
                let mut rng = Pcg64::seed_from_u64(case_seed(
                    seed ^ ((bi as u64) << 40) ^ ((ti as u64) << 48),
                    i as u64,
                ));
                let mut ok = false;
                for _ in 0..max_attempts.max(1) {
                    st.attempts += 1;
                    let p = engine.sample(&mut rng);
                    let r = engine.evaluate(&p);
                    if r.accepted() {
                        for &(name, _, _) in MEASURES {
                            let vals = st.values.entry(name).or_default();
                            vals.extend(
                                measure_values(&r.measures, name)
                                    .into_iter()
                                    .map(|x| x.1)
                                    .filter(|v| v.is_finite()),
                            );
                        }
                        if let Some(z) = r.classification.zone {
                            st.zones[Zone::ALL.iter().position(|q| *q == z).unwrap_or(1)] += 1;
                        }
                        ok = true;
                        break;
                    }
                    for v in &r.violations {
                        *st.rejections.entry(v.rule_id.clone()).or_default() += 1;
                    }
                }
                if ok {
                    st.accepted += 1;
                } else {
                    st.failed += 1;
                }
            }
            let (b, t) = (bone.name(), ao.code());
            csv_row(
                &mut acc,
                &acc_path,
                [
                    b.into(),
                    t.into(),
                    st.accepted.to_string(),
                    st.failed.to_string(),
                    st.attempts.to_string(),
                    format!("{:.4}", st.accepted as f64 / st.attempts.max(1) as f64),
                ],
            )?;
            let mut rj: Vec<(&String, &usize)> = st.rejections.iter().collect();
            rj.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
            for (rule, c) in rj {
                csv_row(
                    &mut rej,
                    &rej_path,
                    [
                        b.into(),
                        t.into(),
                        rule.clone(),
                        c.to_string(),
                        format!("{:.4}", *c as f64 / st.attempts.max(1) as f64),
                    ],
                )?;
            }
            let checks = rules.checks(bone, ao);
            for &(name, unit, _) in MEASURES {
                let mut vals = st.values.remove(name).unwrap_or_default();
                if vals.is_empty() {
                    continue;
                }
                vals.sort_by(f64::total_cmp);
                let rule = checks.iter().find(|c| c.measure == name);
                let (lo, hi) = rule
                    .map(|r| (r.min, r.max))
                    .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
                let within = vals
                    .iter()
                    .filter(|v| **v >= lo - 1e-9 && **v <= hi + 1e-9)
                    .count() as f64
                    / vals.len() as f64;
                let mean = vals.iter().sum::<f64>() / vals.len() as f64;
                let f = |v: f64| {
                    if v.is_finite() {
                        format!("{v:.4}")
                    } else {
                        String::new()
                    }
                };
                csv_row(
                    &mut mea,
                    &mea_path,
                    [
                        b.into(),
                        t.into(),
                        name.into(),
                        unit.into(),
                        vals.len().to_string(),
                        f(mean),
                        f(vals[0]),
                        f(quantile(&vals, 0.05)),
                        f(quantile(&vals, 0.5)),
                        f(quantile(&vals, 0.95)),
                        f(vals[vals.len() - 1]),
                        f(lo),
                        f(hi),
                        rule.map(|r| r.rule_id.clone()).unwrap_or_default(),
                        format!("{within:.4}"),
                    ],
                )?;
                let svg = histogram_svg(
                    &format!("{} {}: {name} ({unit}), n = {}", b, t, vals.len()),
                    &vals,
                    lo,
                    hi,
                );
                write(
                    &out.join("plots").join(format!("{b}_{t}_{name}.svg")),
                    svg.as_bytes(),
                )?;
            }
            let zn: usize = st.zones.iter().sum();
            for (z, target) in rules.zone_shares(bone) {
                let k = Zone::ALL.iter().position(|q| *q == z).unwrap_or(1);
                csv_row(
                    &mut fre,
                    &fre_path,
                    [
                        b.into(),
                        format!("zone:{t}"),
                        z.name().into(),
                        format!("{target:.4}"),
                        format!("{:.4}", st.zones[k] as f64 / zn.max(1) as f64),
                        zn.to_string(),
                    ],
                )?;
            }
        }
        // Type mix: draw n types by the table's shares and compare.
        let shares = rules.type_shares(bone);
        let mut rng = Pcg64::seed_from_u64(case_seed(seed, 0xF00D + bi as u64));
        let mut counts = vec![0usize; shares.len()];
        let total: f64 = shares.iter().map(|s| s.1).sum();
        for _ in 0..n {
            let u: f64 = rand::RngExt::random::<f64>(&mut rng) * total;
            let mut acc_s = 0.0;
            let k = shares.iter().position(|s| {
                acc_s += s.1;
                u < acc_s
            });
            counts[k.unwrap_or(shares.len() - 1)] += 1;
        }
        for ((t, s), c) in shares.iter().zip(&counts) {
            csv_row(
                &mut fre,
                &fre_path,
                [
                    bone.name().into(),
                    "type".into(),
                    t.code().into(),
                    format!("{s:.4}"),
                    format!("{:.4}", *c as f64 / n.max(1) as f64),
                    n.to_string(),
                ],
            )?;
        }
    }
    for (w, p) in [
        (&mut acc, &acc_path),
        (&mut rej, &rej_path),
        (&mut mea, &mea_path),
        (&mut fre, &fre_path),
    ] {
        w.flush().map_err(io(p))?;
    }
    Ok(())
}

/// An SVG histogram of sorted `vals` with the target limits drawn in red.
pub fn histogram_svg(title: &str, vals: &[f64], lo: f64, hi: f64) -> String {
    let (w, h, ml, mb, mt) = (560.0, 300.0, 50.0, 40.0, 30.0);
    let mut vmin = vals.first().copied().unwrap_or(0.0);
    let mut vmax = vals.last().copied().unwrap_or(1.0);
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
    let bins = 40usize;
    let mut counts = vec![0usize; bins];
    for v in vals {
        let k = (((v - vmin) / (vmax - vmin)) * bins as f64)
            .floor()
            .clamp(0.0, bins as f64 - 1.0) as usize;
        counts[k] += 1;
    }
    let cmax = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let pw = w - ml - 20.0;
    let ph = h - mt - mb;
    let px = |v: f64| ml + (v - vmin) / (vmax - vmin) * pw;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="100%" height="100%" fill="white"/><text x="{ml}" y="18" font-weight="bold">{}</text>"#,
        xml(title)
    );
    for (k, c) in counts.iter().enumerate() {
        let bh = *c as f64 / cmax * ph;
        let x = ml + k as f64 / bins as f64 * pw;
        let _ = writeln!(
            s,
            r##"<rect x="{x:.1}" y="{:.1}" width="{:.1}" height="{bh:.1}" fill="#7aa6d6"/>"##,
            mt + ph - bh,
            pw / bins as f64 - 1.0
        );
    }
    for (l, name) in [(lo, "min"), (hi, "max")] {
        if l.is_finite() {
            let x = px(l);
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{mt}" x2="{x:.1}" y2="{:.1}" stroke="#c00" stroke-dasharray="4,3"/><text x="{x:.1}" y="{:.1}" fill="#c00" text-anchor="middle">{name} {l}</text>"##,
                mt + ph,
                mt - 2.0
            );
        }
    }
    let _ = writeln!(
        s,
        r##"<line x1="{ml}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#444"/>"##,
        mt + ph,
        ml + pw,
        mt + ph
    );
    for k in 0..=4 {
        let v = vmin + (vmax - vmin) * k as f64 / 4.0;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{v:.3}</text>"#,
            px(v),
            mt + ph + 15.0
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{ml}" y="{:.1}">count (max {cmax})</text>"#,
        h - 6.0
    );
    s.push_str("</svg>\n");
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
