//! `bonefrac generate`, `merge`, `stats` and `config check`: the dataset run
//! and its progress on stderr.

use anyhow::{Context, Result, bail};
use bonefrac::config::{Config, EMBEDDED_DEFAULT};
use bonefrac::dataset::{
    CaseEvent, GenerateOptions, MergeOptions, Progress, RunSummary, Shard, generate, merge_with,
    prune,
};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Generate a dataset from a config (the embedded quickstart config when none is given).
#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Run config (TOML). Default: the embedded `configs/quickstart.toml`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder (overrides `dataset.output`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores). Never changes the output.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Generate only shard I of N (0-based): the cases i with i % N = I.
    #[arg(long, value_name = "I/N", conflicts_with = "shard_count")]
    pub shard: Option<String>,
    /// Number of shards, the index read from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID.
    #[arg(long, value_name = "N")]
    pub shard_count: Option<u32>,
    /// Keep cases already complete and current (journal inputs match, files verify); generate the rest.
    #[arg(long)]
    pub resume: bool,
    /// Write nothing: report which cases are current (exit 0) or stale / missing (exit 2).
    #[arg(long)]
    pub check: bool,
    /// Stop at the first case that panics (a bug; exit 1) instead of finishing the other cases first.
    #[arg(long)]
    pub fail_fast: bool,
    /// Cache built bones in this folder by content hash (spec, mesh bytes, version): every shard and rerun pointed at it reads them instead of importing or building them again.
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
}

/// Merge the output folders of the shards of one run into one dataset.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard output folders.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// The merged dataset folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Publish the merged dataset even when cases are missing (exit code 2
    /// all the same). Without it, an incomplete merge names the missing
    /// shards, publishes nothing and exits with 2.
    #[arg(long)]
    pub allow_missing: bool,
}

/// Remove old published versions of a dataset, keeping the current one and the newest others.
#[derive(clap::Args)]
pub struct PruneArgs {
    /// The dataset folder (the path given to generate or merge as --out).
    pub dir: PathBuf,
    /// How many versions to keep, the current one included (at least 1).
    #[arg(long)]
    pub keep: u32,
    /// List what would be removed; remove nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// Statistics of a dataset from its manifests: counts by type, bone and split, rejection reasons, fragment sizes (CSV + SVG in DIR/stats/).
#[derive(clap::Args)]
pub struct StatsArgs {
    /// The dataset folder.
    pub dir: PathBuf,
}

/// `bonefrac config check FILE`.
#[derive(clap::Args)]
pub struct ConfigCheckArgs {
    /// The config (TOML).
    pub file: PathBuf,
}

/// Progress on stderr: an indicatif bar on a terminal, JSON lines otherwise.
struct CliProgress {
    bar: Option<indicatif::ProgressBar>,
    rejections: std::sync::atomic::AtomicU64,
}

impl CliProgress {
    fn new() -> CliProgress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} cases ({per_sec}, ETA {eta}) {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        CliProgress {
            bar,
            rejections: std::sync::atomic::AtomicU64::new(0),
        }
    }

    fn finish(&self, summary: &RunSummary) -> Result<()> {
        match &self.bar {
            Some(b) => {
                b.finish_and_clear();
                eprintln!(
                    "{}: {} cases planned: {} ok, {} failed, {} panicked, {} missing; {} generated, {} current; {} rejected attempts, {} fragments in {:.1} s",
                    summary.output.display(),
                    summary.planned,
                    summary.ok,
                    summary.failed,
                    summary.panicked,
                    summary.missing,
                    summary.generated,
                    summary.current,
                    summary.rejections,
                    summary.fragments,
                    summary.total_ms / 1e3
                );
            }
            None => {
                // The summary's keys in name order, as the lines have always had them.
                let summary = serde_json::to_value(summary).context("encoding the run summary")?;
                let line = SummaryLine {
                    event: "summary",
                    summary,
                };
                eprintln!(
                    "{}",
                    serde_json::to_string(&line).context("encoding the summary line")?
                );
            }
        }
        for p in &summary.panics {
            eprintln!(
                "error: case {} panicked at {}: {} (a bug: see cases/case_{:06}/case.json; please report it)",
                p.case_id, p.location, p.message, p.case_id
            );
        }
        Ok(())
    }
}

/// A JSON progress line on stderr; a line that cannot be encoded is reported as an error line.
fn print_line(line: &impl Serialize, what: &str) {
    match serde_json::to_string(line) {
        Ok(text) => eprintln!("{text}"),
        Err(e) => eprintln!("error: encoding the {what} progress line: {e}"),
    }
}

/// `{"event":"start","planned":N}`. The fields of the line structs are in
/// name order: the keys' order of these lines since they were first written.
#[derive(Serialize)]
struct StartLine {
    event: &'static str,
    planned: u32,
}

/// `{"case":ID,"event":"case","ok":…,"reason":…,"rejections":…,"skipped":…}`, `reason` only when there is one.
#[derive(Serialize)]
struct CaseLine<'a> {
    case: u32,
    event: &'static str,
    ok: bool,
    #[serde(skip_serializing_if = "str::is_empty")]
    reason: &'a str,
    rejections: u32,
    skipped: bool,
}

/// `{"event":"summary","summary":{…}}`.
#[derive(Serialize)]
struct SummaryLine {
    event: &'static str,
    summary: serde_json::Value,
}

impl Progress for CliProgress {
    fn start(&self, planned: u32) {
        match &self.bar {
            Some(b) => b.set_length(planned as u64),
            None => print_line(
                &StartLine {
                    event: "start",
                    planned,
                },
                "start",
            ),
        }
    }

    fn case_done(&self, e: &CaseEvent) {
        let total = self
            .rejections
            .fetch_add(e.rejections as u64, std::sync::atomic::Ordering::Relaxed)
            + e.rejections as u64;
        match &self.bar {
            Some(bar) => {
                bar.inc(1);
                bar.set_message(format!("{total} rejections"));
                if !e.ok && !e.skipped {
                    bar.println(format!("case {} failed: {}", e.case_id, e.reason));
                }
            }
            None => print_line(
                &CaseLine {
                    case: e.case_id,
                    event: "case",
                    ok: e.ok,
                    reason: &e.reason,
                    rejections: e.rejections,
                    skipped: e.skipped,
                },
                "case",
            ),
        }
    }
}

fn load_config(path: Option<&Path>) -> Result<Config> {
    Ok(match path {
        Some(p) => Config::load(p)?,
        None => Config::parse(
            EMBEDDED_DEFAULT,
            Path::new("<embedded configs/quickstart.toml>"),
        )?,
    })
}

fn set_threads(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the thread pool")?;
    }
    Ok(())
}

/// `bonefrac generate`.
pub fn run_generate(args: GenerateArgs) -> Result<ExitCode> {
    let GenerateArgs {
        config,
        out,
        threads,
        shard,
        shard_count,
        resume,
        check,
        fail_fast,
        cache,
    } = args;

    let cfg = load_config(config.as_deref())?;
    let out = out.unwrap_or_else(|| cfg.output_dir());
    set_threads(threads)?;
    let shard = match (shard, shard_count) {
        (Some(s), _) => Some(Shard::parse(&s).map_err(anyhow::Error::msg)?),
        (None, Some(n)) => {
            Some(Shard::from_env(n, |v| std::env::var(v).ok()).map_err(anyhow::Error::msg)?)
        }
        (None, None) => None,
    };
    let progress = CliProgress::new();
    let opts = GenerateOptions {
        resume,
        shard,
        check_only: check,
        fail_fast,
        cache,
    };
    let summary = generate(&cfg, &out, &opts, &progress)
        .with_context(|| format!("generating dataset '{}'", cfg.dataset.name))?;
    progress.finish(&summary)?;
    Ok(ExitCode::from(summary.exit_code()))
}

/// `bonefrac merge`.
pub fn run_merge(args: MergeArgs) -> Result<ExitCode> {
    let MergeArgs {
        shards,
        out,
        allow_missing,
    } = args;

    let progress = CliProgress::new();
    let opts = MergeOptions { allow_missing };
    let summary = merge_with(&shards, &out, &opts, &progress)
        .with_context(|| format!("merging into {}", out.display()))?;
    progress.finish(&summary)?;
    for p in &summary.absent_shards {
        eprintln!(
            "merge: shard folder {} does not exist (its task never published)",
            p.display()
        );
    }
    for m in &summary.missing_shards {
        let shard = match m.shard {
            Some(s) => format!("shard {}/{}", s.index, s.count),
            None => "the shards".to_string(),
        };
        let mut list: Vec<String> = m.cases.iter().take(8).map(|c| c.to_string()).collect();
        if m.cases.len() > 8 {
            list.push("…".into());
        }
        eprintln!(
            "merge: {shard} is missing {} case(s) ({})",
            m.cases.len(),
            list.join(", ")
        );
    }
    if summary.missing > 0 {
        match &summary.version {
            None => eprintln!(
                "error: merge refused: {} of {} cases missing; {} was not changed (give --allow-missing to publish an incomplete dataset)",
                summary.missing,
                summary.planned,
                out.display()
            ),
            Some(v) => eprintln!(
                "merge: published {v} with {} of {} cases missing (--allow-missing)",
                summary.missing, summary.planned
            ),
        }
    }
    Ok(ExitCode::from(summary.exit_code()))
}

/// `bonefrac prune`.
pub fn run_prune(args: PruneArgs) -> Result<ExitCode> {
    let PruneArgs { dir, keep, dry_run } = args;

    let states =
        prune(&dir, keep, dry_run).with_context(|| format!("pruning {}", dir.display()))?;
    for s in &states {
        let what = match (s.current, s.removed, dry_run) {
            (true, _, _) => "current",
            (false, false, _) => "kept",
            (false, true, false) => "removed",
            (false, true, true) => "would be removed",
        };
        println!("{}\t{what}\t{}", s.version, s.path.display());
    }
    let removed = states.iter().filter(|s| s.removed).count();
    eprintln!(
        "{}: {} version(s), {} {}",
        dir.display(),
        states.len(),
        removed,
        if dry_run {
            "would be removed"
        } else {
            "removed"
        }
    );
    Ok(ExitCode::SUCCESS)
}

/// `bonefrac stats`.
pub fn run_stats(args: StatsArgs) -> Result<ExitCode> {
    let StatsArgs { dir } = args;

    let report = bonefrac::stats::dataset_stats(&dir)
        .with_context(|| format!("statistics of {}", dir.display()))?;
    // A closed pipe (`| head`) is not an error.
    let _ = std::io::Write::write_all(&mut std::io::stdout(), report.text.as_bytes());
    eprintln!(
        "{}: tables and histogram in {}",
        dir.display(),
        report.folder.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `bonefrac config_check`.
pub fn run_config_check(args: ConfigCheckArgs) -> Result<ExitCode> {
    let ConfigCheckArgs { file } = args;

    let cfg = Config::load(&file)?;
    println!(
        "{}",
        toml::to_string_pretty(&cfg).context("printing the config")?
    );
    eprintln!("{}: ok", file.display());
    Ok(ExitCode::SUCCESS)
}
