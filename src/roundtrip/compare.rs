//! The paper's Table 4 protocol (`bonefrac compare`): extract the pattern
//! of bone A's fragments, apply it to bone B (y scaled by R, as the model
//! does), fracture B, and compare the height maps of the same fragment on
//! both: MMAR (A, "real"), MMAS (B, simulated), MMAS scaled by R_A / R_B,
//! their distance MMAR − scaled MMAS and the variation (distance / MMAR).

use crate::extract::{
    ExtractError, ExtractOptions, Extracted, FragmentSurfaces, ShaftFrame, extract, find_surfaces,
};
use crate::fracture::{FractureError, FractureOptions, Placement, PreparedBone, fit_share};
use crate::heightmap::{HeightMap, HeightMapError, HeightMapOptions, height_map};
use crate::pattern::Role;
use serde::Serialize;

/// One row of Table 4.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Table4Row {
    /// Source bone (the fragments').
    pub source_bone: String,
    /// Its generalized radius at the fracture centre, mm.
    pub source_r_mm: f64,
    /// Range of the source fragment's height map, mm.
    pub source_range_mm: f64,
    /// Mean height of the source fragment's map (MMAR), mm.
    pub mmar_mm: f64,
    /// Target bone.
    pub target_bone: String,
    /// Its generalized radius at the fracture centre, mm.
    pub target_r_mm: f64,
    /// Range of the simulated fragment's map, mm.
    pub target_range_mm: f64,
    /// Mean height of the simulated fragment's map (MMAS), mm.
    pub mmas_mm: f64,
    /// MMAS · R_source / R_target, mm.
    pub mmas_scaled_mm: f64,
    /// MMAR − scaled MMAS, mm.
    pub distance_mm: f64,
    /// distance / MMAR, %.
    pub variation_pct: f64,
    /// The fragment compared (its role).
    pub fragment: String,
    /// The AO/OTA type of the extracted pattern.
    pub ao_type: String,
}

/// A transfer's results.
#[derive(Clone, Debug)]
pub struct Transfer {
    /// The table row.
    pub row: Table4Row,
    /// The extracted pattern and its placement on the source.
    pub extracted: Extracted,
    /// The source fragment's height map.
    pub source_map: HeightMap,
    /// The simulated fragment's height map.
    pub target_map: HeightMap,
    /// The placement on the target.
    pub target_placement: Placement,
}

/// Why a transfer failed.
#[derive(Debug, thiserror::Error)]
pub enum Table4Error {
    /// The pattern could not be extracted.
    #[error("extracting the source pattern")]
    Extract(#[from] ExtractError),
    /// A height map could not be made.
    #[error("height map")]
    HeightMap(#[from] HeightMapError),
    /// The target bone rejected the pattern.
    #[error("fracturing the target bone")]
    Fracture(#[from] FractureError),
    /// The compared fragment is missing.
    #[error("{0}")]
    Missing(String),
}

/// Transfer the pattern of `source` (the fragments of bone A, charted in
/// `source_frame`) to `target` and compare the `role` fragment's height maps.
#[allow(clippy::too_many_arguments)]
pub fn transfer(
    source: &[FragmentSurfaces],
    source_frame: &ShaftFrame,
    source_name: &str,
    target: &PreparedBone,
    target_name: &str,
    role: Role,
    extract_opts: &ExtractOptions,
    hm: &HeightMapOptions,
    fracture_opts: &FractureOptions,
) -> Result<Transfer, Table4Error> {
    let extracted = extract(source, source_frame, None, extract_opts)?;
    let src_index = extracted
        .fragments
        .iter()
        .position(|f| f.1 == role)
        .ok_or_else(|| {
            Table4Error::Missing(format!("the source has no {} fragment", role.name()))
        })?;
    let source_map = height_map(&source[src_index], source_frame, hm)?;
    let b = target.bone();
    let share = fit_share(
        extracted.pattern.centre.unwrap_or(0.5),
        b,
        &extracted.pattern,
        fracture_opts,
        target.long_edge_mm(),
    );
    let [d0, d1] = b.diaphysis;
    let v = d0 + share * (d1 - d0);
    // At the source's rotation; where the target's mesh rejects the cut
    // there (two cut vertices closer than the output's precision, say),
    // turned by a few thousandths of a radian, as the factory redraws.
    let mut attempt = 0usize;
    let (target_placement, fractured) = loop {
        let turn = [0.0, 1e-3, -1e-3, 2e-3, -2e-3, 4e-3, -4e-3][attempt];
        let placement = Placement {
            v_center: v,
            phi0: extracted.placement.phi0 + turn,
            radius: b.profile_at(v).radius,
        };
        match target.fracture(&extracted.pattern, &placement, fracture_opts, 0) {
            Ok(f) => break (placement, f),
            Err(FractureError::Rejected(_)) if attempt < 6 => attempt += 1,
            Err(e) => return Err(e.into()),
        }
    };
    let frag = fractured
        .fragments
        .iter()
        .find(|f| f.role == role)
        .ok_or_else(|| {
            Table4Error::Missing(format!("the target has no {} fragment", role.name()))
        })?;
    let frame = ShaftFrame::of_bone(b);
    let surf = find_surfaces(
        frag.mesh.clone(),
        &frame,
        &format!("{target_name} {}", role.name()),
    )?;
    let target_map = height_map(&surf, &frame, hm)?;
    let (ra, rb) = (extracted.placement.radius, target_placement.radius);
    let scaled = target_map.mean_mm * ra / rb;
    let distance = source_map.mean_mm - scaled;
    let row = Table4Row {
        source_bone: source_name.to_string(),
        source_r_mm: ra,
        source_range_mm: source_map.range_mm,
        mmar_mm: source_map.mean_mm,
        target_bone: target_name.to_string(),
        target_r_mm: rb,
        target_range_mm: target_map.range_mm,
        mmas_mm: target_map.mean_mm,
        mmas_scaled_mm: scaled,
        distance_mm: distance,
        variation_pct: 100.0 * distance / source_map.mean_mm,
        fragment: role.name(),
        ao_type: extracted.pattern.ao_type.code().to_string(),
    };
    Ok(Transfer {
        row,
        extracted,
        source_map,
        target_map,
        target_placement,
    })
}

/// The table as Markdown, with the paper's column names.
pub fn table4_markdown(rows: &[Table4Row]) -> String {
    use std::fmt::Write;
    let mut s = String::from(
        "| source | R (mm) | range (mm) | MMAR (mm) | target | R (mm) | range (mm) | MMAS (mm) | scaled MMAS (mm) | MMAR − scaled (mm) | variation (%) |\n\
         |---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2} | {:.2} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            r.source_bone,
            r.source_r_mm,
            r.source_range_mm,
            r.mmar_mm,
            r.target_bone,
            r.target_r_mm,
            r.target_range_mm,
            r.mmas_mm,
            r.mmas_scaled_mm,
            r.distance_mm,
            r.variation_pct
        );
    }
    s
}

/// The table as CSV (the struct's field names as the header).
pub fn table4_csv(rows: &[Table4Row]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).expect("CSV to memory");
    }
    String::from_utf8(w.into_inner().expect("CSV to memory")).expect("UTF-8")
}
