//! The `bonefrac` command line: argument parsing (clap), printing, progress
//! (indicatif) and exit codes. One file per command group; each calls the
//! library for data and prints it.

pub mod alloc;
mod bones;
mod patterns;

use anyhow::{Context, Result, bail};
use bonefrac::config::{Config, EMBEDDED_DEFAULT};
use bonefrac::dataset::{CaseEvent, GenerateOptions, Progress, RunSummary, Shard, generate, merge};
use bonefrac::mesh::{CheckOptions, check_mesh, io::read_mesh};
use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// bonefrac: synthetic long-bone fractures — AO/OTA patterns, watertight labelled fragments, Parquet manifests.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a dataset from a config (the embedded quickstart config when none is given).
    Generate {
        /// Run config (TOML). Default: the embedded `configs/quickstart.toml`.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output folder (overrides `dataset.output`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores). Never changes the output.
        #[arg(long)]
        threads: Option<usize>,
        /// Generate only shard I of N (0-based): the cases i with i % N = I.
        #[arg(long, value_name = "I/N", conflicts_with = "shard_count")]
        shard: Option<String>,
        /// Number of shards, the index read from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID.
        #[arg(long, value_name = "N")]
        shard_count: Option<u32>,
        /// Keep cases already complete and current (journal inputs match, files verify); generate the rest.
        #[arg(long)]
        resume: bool,
        /// Write nothing: report which cases are current (exit 0) or stale / missing (exit 2).
        #[arg(long)]
        check: bool,
    },
    /// Merge the output folders of the shards of one run into one dataset.
    Merge {
        /// Shard output folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// The merged dataset folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Statistics of a dataset from its manifests: counts by type, bone and split, rejection reasons, fragment sizes (CSV + SVG in DIR/stats/).
    Stats {
        /// The dataset folder.
        dir: PathBuf,
    },
    /// Fracture one bone with one pattern file (the manual route).
    Fracture {
        /// The bone: a procedural spec (`femur`, `tibia:female:left:seed=3`,
        /// `femur:tris=200000`), a mesh file (STL, OBJ, PLY) or a name in
        /// configs/bones.toml (`bonefrac bones list`).
        #[arg(long, default_value = "femur")]
        bone: String,
        /// Pattern JSON (as `generate` writes it, or drawn by hand).
        #[arg(long)]
        pattern: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Fracture centre as a share of the diaphysis, 0 = proximal end, 1 = distal end.
        #[arg(long, default_value_t = 0.5)]
        at: f64,
        /// Rotation of the pattern about the axis, degrees from anterior.
        #[arg(long, default_value_t = 0.0)]
        rotation_deg: f64,
        /// Seed of the roughness field.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Configuration tools.
    Config {
        #[command(subcommand)]
        command: ConfigCommand,
    },
    /// Mesh tools.
    Mesh {
        #[command(subcommand)]
        command: MeshCommand,
    },
    /// Pattern-only runs: sample, report, check a pattern file.
    Patterns {
        #[command(subcommand)]
        command: patterns::PatternsCommand,
    },
    /// Rule tables (forensic_rules/).
    Rules {
        #[command(subcommand)]
        command: patterns::RulesCommand,
    },
    /// Bone library: list, inspect, import and export bones.
    Bones {
        #[command(subcommand)]
        command: bones::BonesCommand,
    },
}

#[derive(Subcommand)]
enum ConfigCommand {
    /// Check a config file and print it with every default filled in.
    Check {
        /// The config (TOML).
        file: PathBuf,
    },
}

#[derive(Subcommand)]
enum MeshCommand {
    /// Read a mesh (STL, OBJ, PLY) and check it as a solid: closed, manifold, oriented, no degenerate or duplicate faces.
    Check {
        /// The mesh file.
        file: PathBuf,
    },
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

    fn finish(&self, summary: &RunSummary) {
        match &self.bar {
            Some(b) => {
                b.finish_and_clear();
                eprintln!(
                    "{}: {} cases planned: {} ok, {} failed, {} missing; {} generated, {} current; {} rejected attempts, {} fragments in {:.1} s",
                    summary.output.display(),
                    summary.planned,
                    summary.ok,
                    summary.failed,
                    summary.missing,
                    summary.generated,
                    summary.current,
                    summary.rejections,
                    summary.fragments,
                    summary.total_ms / 1e3
                );
            }
            None => eprintln!(
                "{}",
                serde_json::json!({"event": "summary", "summary": summary})
            ),
        }
    }
}

impl Progress for CliProgress {
    fn start(&self, planned: u32) {
        match &self.bar {
            Some(b) => b.set_length(planned as u64),
            None => eprintln!(
                "{}",
                serde_json::json!({"event": "start", "planned": planned})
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
            None => {
                let mut v = serde_json::json!({"event": "case", "case": e.case_id, "ok": e.ok, "rejections": e.rejections, "skipped": e.skipped});
                if !e.reason.is_empty() {
                    v["reason"] = e.reason.clone().into();
                }
                eprintln!("{v}")
            }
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

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Generate {
            config,
            out,
            threads,
            shard,
            shard_count,
            resume,
            check,
        } => {
            let cfg = load_config(config.as_deref())?;
            let out = out.unwrap_or_else(|| cfg.output_dir());
            set_threads(threads)?;
            let shard = match (shard, shard_count) {
                (Some(s), _) => Some(Shard::parse(&s).map_err(anyhow::Error::msg)?),
                (None, Some(n)) => Some(
                    Shard::from_env(n, |v| std::env::var(v).ok()).map_err(anyhow::Error::msg)?,
                ),
                (None, None) => None,
            };
            let progress = CliProgress::new();
            let opts = GenerateOptions {
                resume,
                shard,
                check_only: check,
            };
            let summary = generate(&cfg, &out, &opts, &progress)
                .with_context(|| format!("generating dataset '{}'", cfg.dataset.name))?;
            progress.finish(&summary);
            Ok(ExitCode::from(summary.exit_code()))
        }
        Command::Merge { shards, out } => {
            let progress = CliProgress::new();
            let summary = merge(&shards, &out, &progress)
                .with_context(|| format!("merging into {}", out.display()))?;
            progress.finish(&summary);
            Ok(ExitCode::from(summary.exit_code()))
        }
        Command::Stats { dir } => {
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
        Command::Fracture {
            bone,
            pattern,
            out,
            at,
            rotation_deg,
            seed,
        } => {
            if !(0.0..=1.0).contains(&at) {
                bail!("--at {at}: expected a share of the diaphysis in [0, 1]");
            }
            let bone = bonefrac::dataset::resolve_bone(&bone).context("--bone")?;
            let pattern = bonefrac::manual::read_pattern(&pattern)?;
            match bonefrac::manual::fracture_at(
                &bone,
                &pattern,
                at,
                rotation_deg,
                &Default::default(),
                seed,
            ) {
                Ok((placement, fractured)) => {
                    let files = bonefrac::manual::write_result(
                        &out, &bone, &pattern, &placement, &fractured,
                    )
                    .with_context(|| format!("writing {}", out.display()))?;
                    eprintln!(
                        "{}: {} fragments, {} files",
                        out.display(),
                        fractured.fragments.len(),
                        files.len()
                    );
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("{e}");
                    Ok(ExitCode::from(2))
                }
            }
        }
        Command::Config {
            command: ConfigCommand::Check { file },
        } => {
            let cfg = Config::load(&file)?;
            println!(
                "{}",
                toml::to_string_pretty(&cfg).context("printing the config")?
            );
            eprintln!("{}: ok", file.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Patterns { command } => Ok(patterns::run_patterns(command)?),
        Command::Rules { command } => Ok(patterns::run_rules(command)?),
        Command::Bones { command } => bones::run(command),
        Command::Mesh {
            command: MeshCommand::Check { file },
        } => {
            let mesh = read_mesh(&file)?;
            let report = check_mesh(&mesh, &CheckOptions::default());
            println!(
                "{}",
                serde_json::to_string_pretty(&report).context("printing the report")?
            );
            if report.is_valid() {
                eprintln!(
                    "{}: a valid solid ({} faces, volume {:.3} mm³)",
                    file.display(),
                    report.faces,
                    report.volume
                );
                Ok(ExitCode::SUCCESS)
            } else {
                for p in &report.problems {
                    eprintln!("{}: {p}", file.display());
                }
                Ok(ExitCode::from(1))
            }
        }
    }
}

/// Parse the arguments, run the command, print the error chain on failure.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
