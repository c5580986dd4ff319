//! The `bonefrac` command line.

use anyhow::{Context, Result, bail};
use bonefrac::config::{Config, EMBEDDED_DEFAULT};
use bonefrac::mesh::{CheckOptions, check_mesh, io::read_mesh};
use bonefrac::pipeline::{Progress, generate};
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
    /// Bone library: list, inspect, import and export bones.
    Bones {
        #[command(subcommand)]
        command: bonefrac::bone::cli::BonesCommand,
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

struct CliProgress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress for CliProgress {
    fn case_done(&self, index: u32, ok: bool, attempts: u32) {
        match &self.bar {
            Some(bar) => {
                bar.inc(1);
                if !ok {
                    bar.println(format!("case {index} failed after {attempts} attempts"));
                }
            }
            None => eprintln!("{}", serde_json::json!({"event": "case", "case": index, "ok": ok, "attempts": attempts})),
        }
    }
}

fn load_config(path: Option<&Path>) -> Result<Config> {
    Ok(match path {
        Some(p) => Config::load(p)?,
        None => Config::parse(EMBEDDED_DEFAULT, Path::new("<embedded configs/quickstart.toml>"))?,
    })
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Generate { config, out, threads } => {
            let cfg = load_config(config.as_deref())?;
            let out = out.unwrap_or_else(|| cfg.output_dir());
            if let Some(n) = threads {
                if n == 0 {
                    bail!("--threads must be at least 1");
                }
                rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("setting up the thread pool")?;
            }
            let tty = std::io::stderr().is_terminal();
            let bar = tty.then(|| {
                let b = indicatif::ProgressBar::new(cfg.dataset.cases as u64);
                b.set_style(
                    indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} cases ({per_sec}, ETA {eta})")
                        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                b
            });
            let progress = CliProgress { bar };
            let summary = generate(&cfg, &out, &progress).with_context(|| format!("generating dataset '{}'", cfg.dataset.name))?;
            if let Some(b) = &progress.bar {
                b.finish_and_clear();
            }
            if tty {
                eprintln!(
                    "{}: {} of {} cases ok, {} failed, {} rejected attempts, {} fragments in {:.1} s",
                    summary.output.display(),
                    summary.ok,
                    summary.cases,
                    summary.failed,
                    summary.rejections,
                    summary.fragments,
                    summary.total_ms / 1e3
                );
            } else {
                eprintln!("{}", serde_json::json!({"event": "summary", "summary": summary}));
            }
            Ok(if summary.failed > 0 { ExitCode::from(2) } else { ExitCode::SUCCESS })
        }
        Command::Config { command: ConfigCommand::Check { file } } => {
            let cfg = Config::load(&file)?;
            println!("{}", toml::to_string_pretty(&cfg).context("printing the config")?);
            eprintln!("{}: ok", file.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Bones { command } => bonefrac::bone::cli::run(command),
        Command::Mesh { command: MeshCommand::Check { file } } => {
            let mesh = read_mesh(&file)?;
            let report = check_mesh(&mesh, &CheckOptions::default());
            println!("{}", serde_json::to_string_pretty(&report).context("printing the report")?);
            if report.is_valid() {
                eprintln!("{}: a valid solid ({} faces, volume {:.3} mm³)", file.display(), report.faces, report.volume);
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
