//! `bonefrac fracture`: one bone, one pattern file (the manual route).

use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::process::ExitCode;

/// Fracture one bone with one pattern file (the manual route).
#[derive(clap::Args)]
pub struct FractureArgs {
    /// The bone: a procedural spec (`femur`, `tibia:female:left:seed=3`,
    /// `femur:tris=200000`), a mesh file (STL, OBJ, PLY) or a name in
    /// configs/bones.toml (`bonefrac bones list`).
    #[arg(long, default_value = "femur")]
    pub bone: String,
    /// Pattern JSON (as `generate` writes it, or drawn by hand).
    #[arg(long)]
    pub pattern: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Fracture centre as a share of the diaphysis, 0 = proximal end, 1 = distal end.
    #[arg(long, default_value_t = 0.5)]
    pub at: f64,
    /// Rotation of the pattern about the axis, degrees from anterior.
    #[arg(long, default_value_t = 0.0)]
    pub rotation_deg: f64,
    /// Seed of the roughness field.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `bonefrac fracture`.
pub fn run_fracture(args: FractureArgs) -> Result<ExitCode> {
    let FractureArgs {
        bone,
        pattern,
        out,
        at,
        rotation_deg,
        seed,
    } = args;

    if !(0.0..=1.0).contains(&at) {
        bail!("--at {at}: expected a share of the diaphysis in [0, 1]");
    }
    let bone = bonefrac::bone::resolve_embedded(&bone).context("--bone")?;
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
            let files =
                bonefrac::manual::write_result(&out, &bone, &pattern, &placement, &fractured)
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
