//! The manual route of the paper: fracture one bone with one given pattern
//! (`bonefrac fracture --bone … --pattern FILE.json --out DIR`).

use crate::bone::Bone;
use crate::fracture::{FractureError, FractureOptions, Fractured, Placement, fracture};
use crate::fsutil::write_atomic;
use crate::mesh::io::ply_bytes;
use crate::pattern::{Pattern, pattern_svg};
use std::path::{Path, PathBuf};

/// What can go wrong on the manual route.
#[derive(Debug, thiserror::Error)]
pub enum ManualError {
    /// The pattern file could not be read.
    #[error("{path}: {source}")]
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
    #[error("{0}")]
    Fracture(#[from] FractureError),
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

/// Write the fragments (binary PLY), the pattern drawing and a summary
/// `fracture.json` into `dir`; returns the files written.
pub fn write_result(
    dir: &Path,
    bone: &Bone,
    pattern: &Pattern,
    placement: &Placement,
    f: &Fractured,
) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut files = Vec::new();
    let version = env!("CARGO_PKG_VERSION");
    let mut frags = Vec::new();
    for g in &f.fragments {
        let p = dir.join(format!("fragment_{:02}_{}.ply", g.region, g.role.name()));
        write_atomic(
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
        frags.push(serde_json::json!({
            "fragment_id": g.region, "role": g.role.name(), "volume_mm3": g.volume,
            "area_outer_mm2": g.areas[1], "area_canal_mm2": g.areas[2], "area_fracture_mm2": g.areas[3],
            "file": p.file_name().map(|n| n.to_string_lossy().into_owned()),
        }));
        files.push(p);
    }
    let svg = dir.join("pattern.svg");
    write_atomic(&svg, pattern_svg(pattern, placement.radius).as_bytes())?;
    files.push(svg);
    let summary = serde_json::json!({
        "bone": bone.meta, "ao_type": pattern.ao_type.code(), "placement": placement,
        "intact_volume_mm3": f.intact_volume, "quality": f.quality,
        "perturbation_mm": f.perturbation_amplitude_mm, "fragments": frags, "tool_version": version,
    });
    let sj = dir.join("fracture.json");
    write_atomic(
        &sj,
        serde_json::to_string_pretty(&summary)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    files.push(sj);
    Ok(files)
}
