//! 2D fracture patterns on the unwrapped shaft.
//!
//! A pattern lives on the unwrapped cylinder: `x = φ/2π` (periodic with
//! period 1; polylines store it unwrapped, so an edge may run past 1 or below
//! 0 when it crosses the seam) and `y`, the height along the shaft in units of
//! the generalized radius R at the fracture centre, increasing distally.
//! It is a planar graph drawn twice with the same topology: once on the outer
//! (periosteal) layer and once on the inner (endosteal) layer. Its faces are
//! the fragments, each with a role; the region below every line (y → −∞) is
//! the proximal main fragment, the region above (y → +∞) the distal one.

pub(crate) mod a3;
pub mod classify;
mod geom;
pub mod report;
pub mod rules;
pub mod sample;
mod svg;
pub mod topology;
pub mod validate;

pub use classify::{Classification, classify};
pub use report::{PatternReport, pattern_report};
pub use rules::{Rules, RulesError};
pub use sample::{Engine, SampleError, sample_valid};
pub use svg::pattern_svg;
pub use topology::check_topology;
pub use validate::{Measures, Violation, measure, validate};

use serde::{Deserialize, Serialize};

/// A point on the unwrapped cylinder: `[x, y]`, x in turns, y in units of R.
pub type P2 = [f64; 2];

pub use crate::vocab::{AoType, Zone};

/// The role of a fragment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(tag = "role", content = "index", rename_all = "snake_case")]
pub enum Role {
    /// The main fragment attached to the proximal end.
    ProximalMain,
    /// The main fragment attached to the distal end.
    DistalMain,
    /// A wedge (butterfly) fragment, numbered from 0.
    Wedge(u16),
    /// An intermediate (segmental or comminuted) fragment, numbered from 0.
    Intermediate(u16),
}

impl Role {
    /// A short name: `proximal`, `distal`, `wedge_0`, `intermediate_1`.
    pub fn name(self) -> String {
        match self {
            Role::ProximalMain => "proximal".into(),
            Role::DistalMain => "distal".into(),
            Role::Wedge(k) => format!("wedge_{k}"),
            Role::Intermediate(k) => format!("intermediate_{k}"),
        }
    }
}

/// A junction of the graph: where three or more regions meet.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Node {
    /// Position on the outer layer.
    pub outer: P2,
    /// Position on the inner layer.
    pub inner: P2,
}

/// A fracture line between two nodes, or a closed loop.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Edge {
    /// Start node, or `None` for a closed loop.
    pub start: Option<u32>,
    /// End node, or `None` for a closed loop.
    pub end: Option<u32>,
    /// Outer-layer polyline. At least two points; for a closed loop the last
    /// point equals the first shifted by a whole number of turns in x.
    pub outer: Vec<P2>,
    /// Inner-layer polyline, same conventions.
    pub inner: Vec<P2>,
    /// Region on the left when walking the edge (for a step in +x, left is +y).
    pub left: u32,
    /// Region on the right.
    pub right: u32,
}

/// A fragment-to-be: a face of the graph.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Region {
    /// What the fragment is.
    pub role: Role,
}

/// Which drawing of the pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layer {
    /// Periosteal (outer cortical surface).
    Outer,
    /// Endosteal (canal surface).
    Inner,
}

/// A fracture pattern: a planar graph on the unwrapped cylinder, on two layers.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Pattern {
    /// The AO/OTA type it was sampled or drawn as.
    pub ao_type: AoType,
    /// Junctions.
    pub nodes: Vec<Node>,
    /// Fracture lines.
    pub edges: Vec<Edge>,
    /// Fragments; regions 0 and 1 are the proximal and distal main fragments.
    pub regions: Vec<Region>,
    /// Sampling parameters, for the record (name, value; units in the name).
    #[serde(default)]
    pub params: Vec<(String, f64)>,
    /// The bone it was sampled for, if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bone: Option<crate::vocab::BoneKind>,
    /// Position of the fracture centre along the diaphysis: 0 at its proximal
    /// end, 1 at its distal end (unitless), if known. The zone is read from it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre: Option<f64>,
}

/// The full AO/OTA code of a bone, type and optional zone: `32A3(b)`.
pub fn full_code(bone: crate::vocab::BoneKind, ao: AoType, zone: Option<Zone>) -> String {
    match zone {
        Some(z) => format!("{}{}({})", bone.ao_segment(), ao.code(), z.qualifier(ao)),
        None => format!("{}{}", bone.ao_segment(), ao.code()),
    }
}

impl Edge {
    /// The polyline of a layer.
    pub fn line(&self, layer: Layer) -> &[P2] {
        match layer {
            Layer::Outer => &self.outer,
            Layer::Inner => &self.inner,
        }
    }
}

/// A pattern's structure is inconsistent.
#[derive(Debug, thiserror::Error)]
#[error("pattern: {0}")]
pub struct PatternError(pub String);

impl Pattern {
    /// Lowest and highest y over both layers.
    pub fn y_range(&self) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for e in &self.edges {
            for p in e.outer.iter().chain(&e.inner) {
                lo = lo.min(p[1]);
                hi = hi.max(p[1]);
            }
        }
        (lo, hi)
    }

    /// Check the structure: indices in range, finite points, endpoints on their
    /// nodes, loops closed, distinct left and right regions, the main regions first.
    pub fn check_structure(&self) -> Result<(), PatternError> {
        let err = |s: String| Err(PatternError(s));
        if self.regions.len() < 2 {
            return err(format!(
                "{} regions; at least the two main fragments are needed",
                self.regions.len()
            ));
        }
        if self.regions[0].role != Role::ProximalMain || self.regions[1].role != Role::DistalMain {
            return err("regions 0 and 1 must be the proximal and distal main fragments".into());
        }
        if self.edges.is_empty() {
            return err("no fracture lines".into());
        }
        let close = |a: P2, b: P2| {
            let dx = a[0] - b[0];
            (dx - dx.round()).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9
        };
        for (i, e) in self.edges.iter().enumerate() {
            for (layer, line) in [(Layer::Outer, &e.outer), (Layer::Inner, &e.inner)] {
                if line.len() < 2 {
                    return err(format!(
                        "edge {i} has {} points on the {layer:?} layer",
                        line.len()
                    ));
                }
                if line.iter().any(|p| !p[0].is_finite() || !p[1].is_finite()) {
                    return err(format!(
                        "edge {i} has a non-finite point on the {layer:?} layer"
                    ));
                }
                if line.windows(2).any(|w| (w[1][0] - w[0][0]).abs() >= 0.5) {
                    return err(format!(
                        "edge {i} has a step of half a turn or more in x on the {layer:?} layer"
                    ));
                }
                match (e.start, e.end) {
                    (None, None) => {
                        if !close(line[0], *line.last().unwrap()) {
                            return err(format!(
                                "edge {i} is a loop but its ends differ on the {layer:?} layer"
                            ));
                        }
                    }
                    (Some(s), Some(t)) => {
                        for (n, p) in [(s, line[0]), (t, *line.last().unwrap())] {
                            let Some(node) = self.nodes.get(n as usize) else {
                                return err(format!(
                                    "edge {i} refers to node {n}, but there are {}",
                                    self.nodes.len()
                                ));
                            };
                            let np = if layer == Layer::Outer {
                                node.outer
                            } else {
                                node.inner
                            };
                            if !close(np, p) {
                                return err(format!(
                                    "edge {i} does not end on node {n} on the {layer:?} layer"
                                ));
                            }
                        }
                    }
                    _ => return err(format!("edge {i} has one node; an edge has two or none")),
                }
            }
            for r in [e.left, e.right] {
                if r as usize >= self.regions.len() {
                    return err(format!(
                        "edge {i} refers to region {r}, but there are {}",
                        self.regions.len()
                    ));
                }
            }
            if e.left == e.right {
                return err(format!("edge {i} has region {} on both sides", e.left));
            }
        }
        Ok(())
    }

    /// The region containing `(x, y)` on `layer`: the region below the first
    /// line crossed going up (+y) from the point, or the distal main region if
    /// no line lies above.
    pub fn region_at(&self, layer: Layer, x: f64, y: f64) -> u32 {
        let mut best = (f64::INFINITY, 1u32);
        for e in &self.edges {
            let line = e.line(layer);
            for w in line.windows(2) {
                let (p, q) = (w[0], w[1]);
                let Some((lo, hi)) = x_span(p, q) else {
                    continue;
                };
                // Shift x by whole turns into [lo, hi).
                let xs = x + (lo - x).ceil();
                if xs >= hi {
                    continue;
                }
                let t = (xs - p[0]) / (q[0] - p[0]);
                let yc = p[1] + t * (q[1] - p[1]);
                if yc > y && yc < best.0 {
                    // Walking +x, left is +y: the point below is on the right.
                    best = (yc, if q[0] > p[0] { e.right } else { e.left });
                }
            }
        }
        best.1
    }
}

/// The x-range [lo, hi] of the segment p→q; `None` for a vertical segment
/// (which no vertical ray through the pattern crosses).
pub(crate) fn x_span(p: P2, q: P2) -> Option<(f64, f64)> {
    match p[0].partial_cmp(&q[0]) {
        Some(std::cmp::Ordering::Less) => Some((p[0], q[0])),
        Some(std::cmp::Ordering::Greater) => Some((q[0], p[0])),
        _ => None,
    }
}

/// Wrap x into [0, 1).
pub(crate) fn wrap01(x: f64) -> f64 {
    let w = x - x.floor();
    if w >= 1.0 { 0.0 } else { w }
}
