//! A height map as a table: one row per cell (`phi_deg`, `depth`,
//! `depth_mm`, `height_mm`; empty / null where the cell holds no surface),
//! as CSV text and as a Parquet table.

use super::HeightMap;
use polars::prelude::*;

struct Rows {
    phi: Vec<f64>,
    depth: Vec<f64>,
    depth_mm: Vec<f64>,
    height: Vec<Option<f64>>,
}

fn rows(m: &HeightMap) -> Rows {
    let n = m.heights.len();
    let mut r = Rows {
        phi: Vec::with_capacity(n),
        depth: Vec::with_capacity(n),
        depth_mm: Vec::with_capacity(n),
        height: Vec::with_capacity(n),
    };
    for (row, d) in m.depth.iter().enumerate() {
        for (col, p) in m.phi_deg.iter().enumerate() {
            let h = m.at(row, col);
            r.phi.push(*p);
            r.depth.push(*d);
            r.depth_mm.push(d * m.thickness_mm);
            r.height.push(h.is_finite().then_some(h));
        }
    }
    r
}

/// The grid as CSV: `phi_deg,depth,depth_mm,height_mm`, one line per cell,
/// rows (depth) outer first, columns (φ) ascending; an empty height where
/// no surface falls in the cell.
pub fn heightmap_csv(m: &HeightMap) -> String {
    use std::fmt::Write;
    let r = rows(m);
    let mut s = String::with_capacity(r.phi.len() * 32);
    s.push_str("phi_deg,depth,depth_mm,height_mm\n");
    for i in 0..r.phi.len() {
        let _ = write!(s, "{},{},{:.4},", r.phi[i], r.depth[i], r.depth_mm[i]);
        if let Some(h) = r.height[i] {
            let _ = write!(s, "{h:.4}");
        }
        s.push('\n');
    }
    s
}

/// The grid as a Parquet table (zstd): the CSV's columns, `height_mm` null
/// where empty.
pub fn heightmap_parquet(m: &HeightMap) -> PolarsResult<Vec<u8>> {
    let r = rows(m);
    let mut df = df!(
        "phi_deg" => r.phi,
        "depth" => r.depth,
        "depth_mm" => r.depth_mm,
        "height_mm" => r.height,
    )?;
    let mut bytes = Vec::new();
    ParquetWriter::new(&mut bytes)
        .with_compression(ParquetCompression::Zstd(None))
        .finish(&mut df)?;
    Ok(bytes)
}
