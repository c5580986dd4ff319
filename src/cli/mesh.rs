//! `bonefrac mesh check`: a mesh file checked as a solid.

use anyhow::{Context, Result};
use bonefrac::mesh::{CheckOptions, check_mesh, io::read_mesh};
use std::path::PathBuf;
use std::process::ExitCode;

/// `bonefrac mesh check FILE`.
#[derive(clap::Args)]
pub struct MeshCheckArgs {
    /// The mesh file.
    pub file: PathBuf,
}

/// `bonefrac mesh_check`.
pub fn run_mesh_check(args: MeshCheckArgs) -> Result<ExitCode> {
    let MeshCheckArgs { file } = args;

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
