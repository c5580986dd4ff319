//! Pattern extraction: from fragment meshes in the assembled pose (labelled,
//! as the fracture engine writes them, or unlabelled, as a CT segmentation
//! gives them) back to a 2D fracture pattern on both cortical layers — the
//! paper's third pattern source.
//!
//! Pipeline: [`ShaftFrame`] (the intact bone's centerline, or a principal
//! axis fitted to the fragments) → [`find_surfaces`] per fragment (outer
//! cortex, canal, fracture surface) → the fragments' roles (the proximal and
//! distal main fragments reach the ends) → both layers cut into columns and
//! their region changes joined into lines and junctions (`lines.rs`) →
//! a [`Pattern`] that `bonefrac patterns check` validates and classifies.

mod frame;
mod lines;
pub mod metrics;
mod surfaces;

pub use frame::ShaftFrame;
pub use metrics::{LineErrors, line_errors};
pub use surfaces::{FragmentSurfaces, SurfaceSource, find_surfaces, open_edges};

use crate::fracture::Placement;
use crate::mesh::Label;
use crate::pattern::{Classification, Pattern, Region, Role, classify, measure};
use lines::{Columns, FractureCut, Side, Span, inner_along_outer, layer_graph, pair_layers};
use serde::{Deserialize, Serialize};

/// Why a pattern could not be extracted.
#[derive(Debug, thiserror::Error)]
pub enum ExtractError {
    /// No shaft axis could be found.
    #[error("no shaft axis: {0}")]
    NoAxis(String),
    /// One fragment is not usable.
    #[error("{name}: {what}")]
    Fragment {
        /// The fragment (its file).
        name: String,
        /// What is wrong.
        what: String,
    },
    /// The fragments as a whole do not give a pattern.
    #[error("fragments: {0}")]
    Fragments(String),
    /// The fracture lines could not be joined into a pattern graph.
    #[error("fracture lines: {0}")]
    Lines(String),
    /// The extracted pattern fits no AO/OTA type.
    #[error("the extracted pattern fits no AO/OTA type: {0}")]
    Unclassified(String),
}

/// Options of the extraction.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ExtractOptions {
    /// Columns around the shaft (the x resolution of the lines). Default value: 1024.
    pub columns: usize,
    /// Extra height searched above and below the fracture surfaces, in units of R. Default value: 0.3.
    pub window_margin_r: f64,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            columns: 1024,
            window_margin_r: 0.3,
        }
    }
}

/// An extracted pattern and how it was placed.
#[derive(Clone, Debug, Serialize)]
pub struct Extracted {
    /// The pattern (x in turns from `placement.phi0`, y in units of `placement.radius`).
    pub pattern: Pattern,
    /// Where it sits on the frame (the given placement, or the middle of the fracture zone with φ0 = 0).
    pub placement: Placement,
    /// What the geometry classifies as.
    pub classification: Classification,
    /// Each input fragment's name, role and how its surfaces were found.
    pub fragments: Vec<(String, Role, SurfaceSource)>,
}

/// Extract the pattern of `frags` (all fragments of one bone, or one main
/// fragment alone) charted in `frame`. `placement` fixes the chart (the
/// case's own placement, to compare with its pattern); without it the
/// centre is the middle of the fracture zone, φ0 = 0 and R the bone's (or
/// the fragments' mean outer radius there).
pub fn extract(
    frags: &[FragmentSurfaces],
    frame: &ShaftFrame,
    placement: Option<Placement>,
    opts: &ExtractOptions,
) -> Result<Extracted, ExtractError> {
    if frags.is_empty() {
        return Err(ExtractError::Fragments("no fragment given".into()));
    }
    // The fracture zone along the axis.
    let (mut v_lo, mut v_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in frags {
        for (k, t) in f.mesh.triangles.iter().enumerate() {
            if f.labels[k] != Label::Fracture {
                continue;
            }
            for &i in t {
                if let Some(a) = f.coords[i as usize] {
                    v_lo = v_lo.min(a.v);
                    v_hi = v_hi.max(a.v);
                }
            }
        }
    }
    if !(v_lo <= v_hi) {
        return Err(ExtractError::Fragments(
            "no fracture surface lies along the shaft".into(),
        ));
    }
    let placement = match placement {
        Some(p) => p,
        None => {
            let vc = 0.5 * (v_lo + v_hi);
            let radius = match frame.profile_at(vc) {
                Some(s) => s.radius,
                None => mean_outer_radius(frags, vc).ok_or_else(|| {
                    ExtractError::Fragments("no outer surface near the fracture centre".into())
                })?,
            };
            Placement {
                v_center: vc,
                phi0: 0.0,
                radius,
            }
        }
    };
    let r = placement.radius;
    // Roles: the main fragments reach furthest towards the ends.
    let extent = |f: &FragmentSurfaces| {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut sum = 0.0;
        let mut n = 0usize;
        for a in f.coords.iter().flatten() {
            lo = lo.min(a.v);
            hi = hi.max(a.v);
            sum += a.v;
            n += 1;
        }
        (lo, hi, sum / n.max(1) as f64)
    };
    let ext: Vec<(f64, f64, f64)> = frags.iter().map(extent).collect();
    let prox = (0..frags.len())
        .min_by(|&a, &b| ext[a].0.total_cmp(&ext[b].0))
        .unwrap();
    let dist = (0..frags.len())
        .max_by(|&a, &b| ext[a].1.total_cmp(&ext[b].1))
        .unwrap();
    // region per fragment; a missing main fragment is a virtual region.
    let mut region = vec![u32::MAX; frags.len()];
    let mut virtual_region = None;
    if prox == dist {
        if frags.len() > 1 {
            return Err(ExtractError::Fragments(format!(
                "{} reaches both ends of the fracture zone: the other fragments cannot be placed",
                frags[prox].name
            )));
        }
        let below = ext[prox].2 < placement.v_center;
        region[prox] = if below { 0 } else { 1 };
        virtual_region = Some(if below { 1 } else { 0 });
    } else {
        region[prox] = 0;
        region[dist] = 1;
        let mut next = 2;
        for r in region.iter_mut() {
            if *r == u32::MAX {
                *r = next;
                next += 1;
            }
        }
    }
    let n_regions = (frags.len() + virtual_region.is_some() as usize).max(2);
    // The chart window.
    let y_lo = (v_lo - placement.v_center) / r - opts.window_margin_r;
    let y_hi = (v_hi - placement.v_center) / r + opts.window_margin_r;
    let columns = opts.columns.max(16);
    // The fracture surfaces' cuts per column (segmented fragments only:
    // labelled ones mate exactly and need no extrapolation).
    let mut cuts: Vec<Vec<FractureCut>> = vec![Vec::new(); columns];
    for (fi, f) in frags.iter().enumerate() {
        if f.source != SurfaceSource::Geometry {
            continue;
        }
        let region = region[fi];
        column_cuts(
            f,
            Label::Fracture,
            frame,
            &placement,
            [y_lo, y_hi],
            columns,
            |c, a, b| cuts[c].push(FractureCut { region, a, b }),
        );
    }
    let mut layers = Vec::with_capacity(2);
    for (label, side) in [
        (Label::OuterCortex, Side::Outer),
        (Label::Canal, Side::Inner),
    ] {
        let mut spans: Vec<Vec<Span>> = vec![Vec::new(); columns];
        for (fi, f) in frags.iter().enumerate() {
            column_spans(
                f,
                label,
                region[fi],
                frame,
                &placement,
                [y_lo, y_hi],
                &mut spans,
            );
        }
        if let Some(v) = virtual_region {
            // The absent main fragment fills the window beyond the given one.
            let y = if v == 1 { y_hi } else { y_lo };
            for col in spans.iter_mut() {
                col.push(Span {
                    region: v,
                    lo: y,
                    hi: y,
                    r_lo: 0.0,
                    r_hi: 0.0,
                });
            }
        }
        layers.push(Columns::from_spans(
            spans,
            0.02,
            virtual_region,
            Some((&cuts, side, r)),
        ));
    }
    let outer = layer_graph(&layers[0]).map_err(|e| match e {
        ExtractError::Lines(s) => ExtractError::Lines(format!("outer layer: {s}")),
        e => e,
    })?;
    // The inner layer's own graph when it matches the outer one; else the
    // inner layer read along the outer graph.
    let (nodes, edges) = match layer_graph(&layers[1]).and_then(|inner| pair_layers(&outer, &inner))
    {
        Ok(ne) => ne,
        Err(_) => inner_along_outer(&outer, &layers[1])?,
    };
    // Wedges when the main fragments touch somewhere, else intermediates.
    let touching = edges
        .iter()
        .any(|e| (e.left == 1 && e.right == 0) || (e.left == 0 && e.right == 1));
    let mut regions = vec![
        Region {
            role: Role::ProximalMain
        };
        n_regions
    ];
    regions[1].role = Role::DistalMain;
    for k in 2..n_regions {
        regions[k].role = if touching {
            Role::Wedge(k as u16 - 2)
        } else {
            Role::Intermediate(k as u16 - 2)
        };
    }
    let centre = frame
        .diaphysis
        .filter(|[a, b]| b > a)
        .map(|[a, b]| (placement.v_center - a) / (b - a));
    let mut pattern = Pattern {
        ao_type: crate::vocab::AoType::A3,
        nodes,
        edges,
        regions,
        params: vec![
            ("extracted_columns".into(), columns as f64),
            ("extracted_radius_mm".into(), r),
        ],
        bone: frame.kind,
        centre,
    };
    pattern
        .check_structure()
        .map_err(|e| ExtractError::Lines(e.0))?;
    let m = measure(&pattern, r);
    let classification = classify(&pattern, &m);
    match classification.ao_type {
        Some(t) => pattern.ao_type = t,
        None => return Err(ExtractError::Unclassified(classification.reason.clone())),
    }
    let fragments = frags
        .iter()
        .enumerate()
        .map(|(i, f)| {
            (
                f.name.clone(),
                pattern.regions[region[i] as usize].role,
                f.source,
            )
        })
        .collect();
    Ok(Extracted {
        pattern,
        placement,
        classification,
        fragments,
    })
}

/// Mean distance from the axis of the outer-surface vertices within 3 mm of `v`.
fn mean_outer_radius(frags: &[FragmentSurfaces], v: f64) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for f in frags {
        for (k, t) in f.mesh.triangles.iter().enumerate() {
            if f.labels[k] != Label::OuterCortex {
                continue;
            }
            for &i in t {
                if let Some(a) = f.coords[i as usize]
                    && (a.v - v).abs() < 3.0
                {
                    s += a.radius;
                    n += 1;
                }
            }
        }
    }
    (n > 0).then(|| s / n as f64)
}

/// Where the faces labelled `label` of one fragment cross each column: for
/// each face and each column centre x within it, the segment of the face
/// along x = const as (y, r) at its two ends, r the distance from the axis
/// in mm. `push(column, lo, hi)` gets the ends lowest y first.
fn column_cuts(
    f: &FragmentSurfaces,
    label: Label,
    frame: &ShaftFrame,
    pl: &Placement,
    window: [f64; 2],
    n: usize,
    mut push: impl FnMut(usize, [f64; 2], [f64; 2]),
) {
    let nf = n as f64;
    for (k, t) in f.mesh.triangles.iter().enumerate() {
        if f.labels[k] != label {
            continue;
        }
        let mut p = [[0.0f64; 3]; 3];
        let mut ok = true;
        for (j, &i) in t.iter().enumerate() {
            match f.coords[i as usize] {
                Some(a) => {
                    p[j] = [
                        frame.turns(a.phi, pl.phi0),
                        (a.v - pl.v_center) / pl.radius,
                        a.radius,
                    ]
                }
                None => ok = false,
            }
        }
        if !ok {
            continue;
        }
        let ymin = p.iter().map(|q| q[1]).fold(f64::INFINITY, f64::min);
        let ymax = p.iter().map(|q| q[1]).fold(f64::NEG_INFINITY, f64::max);
        if ymax < window[0] || ymin > window[1] {
            continue;
        }
        for j in 1..3 {
            let d = p[j][0] - p[0][0];
            p[j][0] -= d.round();
        }
        let xmin = p.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min);
        let xmax = p.iter().map(|q| q[0]).fold(f64::NEG_INFINITY, f64::max);
        let c0 = (xmin * nf - 0.5).ceil() as i64;
        let c1 = (xmax * nf - 0.5).floor() as i64;
        for c in c0..=c1 {
            let xc = (c as f64 + 0.5) / nf;
            let (mut lo, mut hi) = ([f64::INFINITY, 0.0], [f64::NEG_INFINITY, 0.0]);
            for e in 0..3 {
                let (a, b) = (p[e], p[(e + 1) % 3]);
                if (a[0] - xc) * (b[0] - xc) > 0.0 || a[0] == b[0] {
                    continue;
                }
                let s = (xc - a[0]) / (b[0] - a[0]);
                let y = a[1] + (b[1] - a[1]) * s;
                let r = a[2] + (b[2] - a[2]) * s;
                if y < lo[0] {
                    lo = [y, r];
                }
                if y > hi[0] {
                    hi = [y, r];
                }
            }
            if lo[0] > hi[0] {
                continue;
            }
            push(c.rem_euclid(n as i64) as usize, lo, hi);
        }
    }
}

/// Add the y-spans of the faces labelled `label` of one fragment to the columns.
fn column_spans(
    f: &FragmentSurfaces,
    label: Label,
    region: u32,
    frame: &ShaftFrame,
    pl: &Placement,
    window: [f64; 2],
    spans: &mut [Vec<Span>],
) {
    let n = spans.len();
    column_cuts(f, label, frame, pl, window, n, |c, lo, hi| {
        let (lo, hi) = (
            if lo[0] < window[0] {
                [window[0], lo[1]]
            } else {
                lo
            },
            if hi[0] > window[1] {
                [window[1], hi[1]]
            } else {
                hi
            },
        );
        if lo[0] <= hi[0] {
            spans[c].push(Span {
                region,
                lo: lo[0],
                hi: hi[0],
                r_lo: lo[1],
                r_hi: hi[1],
            });
        }
    });
}
