//! The manual route of the paper: fracture one bone with one given pattern
//! (`bonefrac fracture --bone … --pattern FILE.json --out DIR`).

use crate::bone::{Bone, BoneMeta};
use crate::fracture::{FractureError, FractureOptions, Fractured, Placement, Quality, fracture};
use crate::fsutil::write_atomic;
use crate::mesh::io::ply_bytes;
use crate::pattern::{Pattern, pattern_svg};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The cause of a [`ManualError::Encode`] (a JSON encoding error).
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// What can go wrong on the manual route.
#[derive(Debug, thiserror::Error)]
pub enum ManualError {
    /// The pattern file could not be read.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The pattern file is not a valid pattern.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The pattern's structure is inconsistent.
    #[error("{path}: {message}")]
    Structure {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The pattern cannot be cut on this bone.
    #[error(transparent)]
    Fracture(#[from] FractureError),
    /// A result file could not be encoded.
    #[error("{path}: encoding")]
    Encode {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Cause,
    },
    /// A result file could not be written.
    #[error("{path}: writing")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Read a pattern JSON file (as written by `generate` or by hand).
pub fn read_pattern(path: &Path) -> Result<Pattern, ManualError> {
    let text = std::fs::read_to_string(path).map_err(|source| ManualError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let p: Pattern = serde_json::from_str(&text).map_err(|e| ManualError::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    p.check_structure().map_err(|e| ManualError::Structure {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(p)
}

/// Fracture `bone` with `pattern` centred at `share` of the diaphysis (0 =
/// proximal end, 1 = distal end), rotated by `rotation_deg` from anterior.
pub fn fracture_at(
    bone: &Bone,
    pattern: &Pattern,
    share: f64,
    rotation_deg: f64,
    opts: &FractureOptions,
    seed: u64,
) -> Result<(Placement, Fractured), FractureError> {
    let [d0, d1] = bone.diaphysis;
    let v = d0 + share * (d1 - d0);
    let placement = Placement {
        v_center: v,
        phi0: rotation_deg.to_radians(),
        radius: bone.profile_at(v).radius,
    };
    Ok((placement, fracture(bone, pattern, &placement, opts, seed)?))
}

/// `fracture.json`.
#[derive(Serialize)]
struct Summary<'a> {
    bone: &'a BoneMeta,
    ao_type: &'a str,
    placement: &'a Placement,
    intact_volume_mm3: f64,
    quality: &'a Quality,
    perturbation_mm: f64,
    fragments: Vec<FragmentSummary>,
    tool_version: &'a str,
}

/// One fragment of `fracture.json`.
#[derive(Serialize)]
struct FragmentSummary {
    fragment_id: u32,
    role: String,
    volume_mm3: f64,
    area_outer_mm2: f64,
    area_canal_mm2: f64,
    area_fracture_mm2: f64,
    file: String,
}

/// Write the fragments (binary PLY), the pattern drawing and a summary
/// `fracture.json` into `dir`; returns the files written.
pub fn write_result(
    dir: &Path,
    bone: &Bone,
    pattern: &Pattern,
    placement: &Placement,
    f: &Fractured,
) -> Result<Vec<PathBuf>, ManualError> {
    let write = |p: &Path, bytes: &[u8]| {
        write_atomic(p, bytes).map_err(|source| ManualError::Write {
            path: p.to_path_buf(),
            source,
        })
    };
    std::fs::create_dir_all(dir).map_err(|source| ManualError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    let version = env!("CARGO_PKG_VERSION");
    let mut frags = Vec::new();
    for g in &f.fragments {
        let name = format!("fragment_{:02}_{}.ply", g.region, g.role.name());
        let p = dir.join(&name);
        write(
            &p,
            &ply_bytes(
                &g.mesh,
                &[format!(
                    "bonefrac {version} fragment {} {}",
                    g.region,
                    g.role.name()
                )],
            ),
        )?;
        frags.push(FragmentSummary {
            fragment_id: g.region,
            role: g.role.name(),
            volume_mm3: g.volume,
            area_outer_mm2: g.areas[1],
            area_canal_mm2: g.areas[2],
            area_fracture_mm2: g.areas[3],
            file: name,
        });
        files.push(p);
    }
    let svg = dir.join("pattern.svg");
    write(&svg, pattern_svg(pattern, placement.radius).as_bytes())?;
    files.push(svg);
    let summary = Summary {
        bone: &bone.meta,
        ao_type: pattern.ao_type.code(),
        placement,
        intact_volume_mm3: f.intact_volume,
        quality: &f.quality,
        perturbation_mm: f.perturbation_amplitude_mm,
        fragments: frags,
        tool_version: version,
    };
    let sj = dir.join("fracture.json");
    let json = serde_json::to_vec_pretty(&summary).map_err(|e| ManualError::Encode {
        path: sj.clone(),
        source: e.into(),
    })?;
    write(&sj, &json)?;
    files.push(sj);
    Ok(files)
}
