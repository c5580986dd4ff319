//! Height maps of the fracture zone (the validation protocol of
//! Parra-Cabrera et al. 2025, Table 4).
//!
//! A reference plane perpendicular to the shaft axis sits beyond the
//! fracture zone, on the fragment's own side (through the fracture
//! surface's point nearest the fragment's body, moved `plane_offset_mm`
//! further). The height of a fracture-surface point is its distance to that
//! plane. The map is a regular grid over φ (around the shaft, degrees in the
//! pattern's sense from φ = 0) and depth through the cortex (row 0 the
//! periosteal layer, the last row the endosteal layer, the rows between the
//! fracture surface between them); a cell holds the mean height of the
//! surface samples that fall in it. Its mean is the paper's MMAR (real
//! fragment) or MMAS (simulated one).

mod picture;
mod table;

pub use picture::{heightmap_png, heightmaps_png};
pub use table::{heightmap_csv, heightmap_parquet};

use crate::extract::{FragmentSurfaces, ShaftFrame};
use crate::mesh::Label;
use serde::{Deserialize, Serialize};

/// Which side of the fracture zone the reference plane is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaneSide {
    /// The side of the fragment's body (more of its cortex lies there).
    Auto,
    /// Below the fracture zone (towards the proximal end).
    Proximal,
    /// Above it (towards the distal end).
    Distal,
}

/// Options of a height map.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HeightMapOptions {
    /// Width of a column around the shaft, degrees. Default value: 2.
    pub phi_step_deg: f64,
    /// Rows through the cortex, from the periosteal to the endosteal layer. Default value: 11.
    pub layers: usize,
    /// Where the reference plane is. Default value: `auto`.
    pub plane: PlaneSide,
    /// Distance of the plane beyond the fracture zone, mm. Default value: 0.
    pub plane_offset_mm: f64,
    /// Spacing of the surface samples, mm. Default value: 0.25.
    pub sample_mm: f64,
}

impl Default for HeightMapOptions {
    fn default() -> Self {
        HeightMapOptions {
            phi_step_deg: 2.0,
            layers: 11,
            plane: PlaneSide::Auto,
            plane_offset_mm: 0.0,
            sample_mm: 0.25,
        }
    }
}

/// A height map of one fragment's fracture surface.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct HeightMap {
    /// The fragment.
    pub name: String,
    /// Column centres, degrees in [0, 360).
    pub phi_deg: Vec<f64>,
    /// Row depths through the cortex, 0 (periosteal) … 1 (endosteal).
    pub depth: Vec<f64>,
    /// Heights, mm, row-major (`depth.len()` rows of `phi_deg.len()`); NaN where no surface.
    #[serde(skip)]
    pub heights: Vec<f64>,
    /// The plane's side.
    pub plane: PlaneSide,
    /// The plane's arc length along the centerline, mm.
    pub plane_v_mm: f64,
    /// Mean cortical thickness over the surface (outer minus inner radius per column), mm.
    pub thickness_mm: f64,
    /// Lowest height, mm.
    pub min_mm: f64,
    /// Highest height, mm.
    pub max_mm: f64,
    /// Highest minus lowest height, mm (the paper's range).
    pub range_mm: f64,
    /// Mean height over the filled cells, mm (the paper's MMAR / MMAS).
    pub mean_mm: f64,
    /// Mean height of the periosteal row, mm.
    pub outer_mean_mm: f64,
    /// Mean height of the endosteal row, mm.
    pub inner_mean_mm: f64,
    /// Share of the cells that hold a height.
    pub filled: f64,
    /// Fracture-surface samples used.
    pub samples: usize,
}

impl HeightMap {
    /// Height at (row, column), NaN when empty.
    pub fn at(&self, row: usize, col: usize) -> f64 {
        self.heights[row * self.phi_deg.len() + col]
    }
}

/// Why a height map cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum HeightMapError {
    /// The fragment has no fracture surface along the shaft.
    #[error("{0}: no fracture surface along the shaft")]
    NoSurface(String),
    /// Bad options.
    #[error("height map options: {0}")]
    Options(String),
}

/// The height map of `f`'s fracture surface in `frame`.
pub fn height_map(
    f: &FragmentSurfaces,
    frame: &ShaftFrame,
    opts: &HeightMapOptions,
) -> Result<HeightMap, HeightMapError> {
    if !(opts.phi_step_deg > 0.0 && opts.phi_step_deg <= 90.0) || opts.layers < 2 {
        return Err(HeightMapError::Options(format!(
            "phi_step_deg {} must be in (0, 90] and layers {} at least 2",
            opts.phi_step_deg, opts.layers
        )));
    }
    if !(opts.sample_mm > 0.0) {
        return Err(HeightMapError::Options("sample_mm must be positive".into()));
    }
    let m = &f.mesh;
    // Samples of the fracture surface: a barycentric grid on each face.
    let mut pts = Vec::new();
    for (k, t) in m.triangles.iter().enumerate() {
        if f.labels[k] != Label::Fracture {
            continue;
        }
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
        let n = (longest / opts.sample_mm).ceil().clamp(1.0, 200.0) as usize;
        for i in 0..=n {
            for j in 0..=n - i {
                let (u, w) = (i as f64 / n as f64, j as f64 / n as f64);
                pts.push(a + (b - a) * u + (c - a) * w);
            }
        }
    }
    let located: Vec<(glam::DVec3, crate::bone::AxialCoord)> = pts
        .iter()
        .zip(frame.locate_all(&pts))
        .filter_map(|(p, c)| c.map(|c| (*p, c)))
        .collect();
    let coords: Vec<crate::bone::AxialCoord> = located.iter().map(|l| l.1).collect();
    if coords.is_empty() {
        return Err(HeightMapError::NoSurface(f.name.clone()));
    }
    let v_lo = coords.iter().map(|a| a.v).fold(f64::INFINITY, f64::min);
    let v_hi = coords.iter().map(|a| a.v).fold(f64::NEG_INFINITY, f64::max);
    let side = match opts.plane {
        PlaneSide::Auto => {
            // The body: where the fragment's cortex lies, below or above the zone's middle.
            let mid = 0.5 * (v_lo + v_hi);
            let (mut below, mut above) = (0usize, 0usize);
            for (k, t) in m.triangles.iter().enumerate() {
                if f.labels[k] != Label::OuterCortex {
                    continue;
                }
                if let Some(a) = f.coords[t[0] as usize] {
                    if a.v < mid { below += 1 } else { above += 1 }
                }
            }
            if below >= above {
                PlaneSide::Proximal
            } else {
                PlaneSide::Distal
            }
        }
        s => s,
    };
    let plane_v = match side {
        PlaneSide::Distal => v_hi + opts.plane_offset_mm,
        _ => v_lo - opts.plane_offset_mm,
    };
    let (c0, t0, _, _) = frame.centerline.frame_at(plane_v);
    let sign = if side == PlaneSide::Distal { -1.0 } else { 1.0 };
    let ncol = (360.0 / opts.phi_step_deg).round().max(1.0) as usize;
    let nrow = opts.layers;
    // Per column: the radial extent of the surface there (outer and inner layer).
    let col_of = |phi: f64| ((frame.turns(phi, 0.0) * ncol as f64) as usize).min(ncol - 1);
    let mut r_out = vec![f64::NEG_INFINITY; ncol];
    let mut r_in = vec![f64::INFINITY; ncol];
    for a in &coords {
        let c = col_of(a.phi);
        r_out[c] = r_out[c].max(a.radius);
        r_in[c] = r_in[c].min(a.radius);
    }
    let mut sum = vec![0.0; nrow * ncol];
    let mut cnt = vec![0u32; nrow * ncol];
    for (p, a) in &located {
        let c = col_of(a.phi);
        let span = r_out[c] - r_in[c];
        let w = if span > 1e-9 {
            (r_out[c] - a.radius) / span
        } else {
            0.0
        };
        let row = ((w * (nrow - 1) as f64).round() as usize).min(nrow - 1);
        let h = sign * (*p - c0).dot(t0);
        sum[row * ncol + c] += h;
        cnt[row * ncol + c] += 1;
    }
    let heights: Vec<f64> = sum
        .iter()
        .zip(&cnt)
        .map(|(s, n)| if *n > 0 { s / *n as f64 } else { f64::NAN })
        .collect();
    let filled: Vec<f64> = heights.iter().copied().filter(|h| h.is_finite()).collect();
    let row_mean = |r: usize| {
        let v: Vec<f64> = heights[r * ncol..(r + 1) * ncol]
            .iter()
            .copied()
            .filter(|h| h.is_finite())
            .collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let min = filled.iter().copied().fold(f64::INFINITY, f64::min);
    let max = filled.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let spans: Vec<f64> = (0..ncol)
        .filter(|&c| r_out[c] > r_in[c])
        .map(|c| r_out[c] - r_in[c])
        .collect();
    Ok(HeightMap {
        name: f.name.clone(),
        phi_deg: (0..ncol)
            .map(|c| (c as f64 + 0.5) * 360.0 / ncol as f64)
            .collect(),
        depth: (0..nrow).map(|r| r as f64 / (nrow - 1) as f64).collect(),
        plane: side,
        plane_v_mm: plane_v,
        thickness_mm: if spans.is_empty() {
            0.0
        } else {
            spans.iter().sum::<f64>() / spans.len() as f64
        },
        min_mm: min,
        max_mm: max,
        range_mm: max - min,
        mean_mm: filled.iter().sum::<f64>() / filled.len() as f64,
        outer_mean_mm: row_mean(0),
        inner_mean_mm: row_mean(nrow - 1),
        filled: filled.len() as f64 / heights.len() as f64,
        samples: coords.len(),
        heights,
    })
}
