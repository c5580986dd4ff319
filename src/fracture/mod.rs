//! The fracture engine: place a pattern on a bone, cut both cortical
//! shells, close the fracture surfaces between them, and assemble one
//! closed, labelled mesh per fragment.
//!
//! Pipeline: [`Placement`] → chart the fracture zone (v, φ) → `cut::cut_layer`
//! for the outer and the canal shell → `close::build_band` per pattern edge
//! (shared by the two fragments it separates, reversed for one) → fragments.

mod close;
mod cut;
mod index;
mod placement;
mod split;

pub use close::{PerturbMethod, Perturbation};
pub use placement::{fit_share, zone_share};

use crate::bone::Bone;
use crate::mesh::{self, Label, Mesh};
use crate::pattern::{Layer, Pattern, Role, wrap01};
use index::AxisIndex;
use rand::SeedableRng;
use rustc_hash::FxHashMap as HashMap;
use serde::{Deserialize, Serialize};

/// Where and how a pattern sits on a bone.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Placement {
    /// Fracture centre, mm of arc length along the centerline.
    pub v_center: f64,
    /// Rotation of the pattern's x = 0 about the axis, radians from anterior.
    pub phi0: f64,
    /// Generalized radius R at the centre, mm: the pattern's y unit.
    pub radius: f64,
}

/// How cut points are inserted into the mesh (the paper's three strategies).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CutStrategy {
    /// Snap every cut point to the nearer end of its mesh edge where the chain stays valid.
    Approximation,
    /// Keep every exact cut point (new vertices on the crossed edges).
    Subdivision,
    /// Snap cut points within the approximation threshold of a vertex; subdivide the rest.
    Hybrid,
}

impl CutStrategy {
    /// The snapping threshold as a fraction of the edge length.
    pub fn threshold(self, hybrid_threshold: f64) -> f64 {
        match self {
            CutStrategy::Approximation => 0.5,
            CutStrategy::Subdivision => 0.0,
            CutStrategy::Hybrid => hybrid_threshold.clamp(0.0, 0.5),
        }
    }
}

/// Options of the fracture engine.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct FractureOptions {
    /// Cut strategy. Default value: `hybrid`.
    pub strategy: CutStrategy,
    /// Hybrid snapping threshold, a fraction of the crossed edge's length. Default value: 0.1.
    pub approximation_threshold: f64,
    /// Extra height charted above and below the pattern, in units of R (at
    /// least three long mesh edges are always added). Default value: 0.15.
    pub zone_margin_r: f64,
    /// Spacing of interior points of the fracture surface, mm; 0 = the median
    /// length of the cut segments, clamped to [0.4, 3] mm. Default value: 0.
    pub surface_spacing_mm: f64,
    /// Roughness of the fracture surface.
    pub perturbation: Perturbation,
    /// Smallest allowed quality (2·inradius/circumradius) of a fracture-surface
    /// triangle; a worse band rejects the case. 0 disables. Default value: 0.
    pub min_surface_quality: f64,
    /// Check every fragment (closed, manifold, oriented, no degenerate faces) and the volume sum. Default value: true.
    pub check: bool,
    /// Largest allowed relative difference between the fragments' total volume and the intact volume. Default value: 1e-6.
    pub volume_tolerance: f64,
}

impl Default for FractureOptions {
    fn default() -> Self {
        FractureOptions {
            strategy: CutStrategy::Hybrid,
            approximation_threshold: 0.1,
            zone_margin_r: 0.15,
            surface_spacing_mm: 0.0,
            min_surface_quality: 0.0,
            perturbation: Perturbation::default(),
            check: true,
            volume_tolerance: 1e-6,
        }
    }
}

/// Why a case could not be fractured.
#[derive(Debug, thiserror::Error)]
pub enum FractureError {
    /// The pattern cannot be cut on this bone; the case is rejected with this reason.
    #[error("rejected: {0}")]
    Rejected(String),
    /// The result broke an invariant (a bug, reported rather than written).
    #[error("invariant violated: {0}")]
    Invariant(String),
}

/// One fragment: a closed, labelled mesh.
#[derive(Clone, Debug)]
pub struct Fragment {
    /// Index of the pattern region (and the fragment id in the mesh).
    pub region: u32,
    /// What the fragment is.
    pub role: Role,
    /// The closed mesh, faces labelled outer cortex / canal / fracture.
    pub mesh: Mesh,
    /// Volume, mm³.
    pub volume: f64,
    /// Area per label, mm², indexed by `Label::code()`.
    pub areas: [f64; 4],
}

/// Triangle-quality statistics (2·inradius/circumradius; 1 = equilateral).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Quality {
    /// Faces crossed by the cut, before cutting.
    pub crossed_faces: usize,
    /// Mean quality of those faces.
    pub mean_before: f64,
    /// Worst quality of those faces.
    pub min_before: f64,
    /// Faces that replaced them.
    pub split_faces: usize,
    /// Mean quality of the split faces.
    pub mean_after: f64,
    /// Worst quality of the split faces.
    pub min_after: f64,
    /// Fracture-surface triangles.
    pub surface_faces: usize,
    /// Worst quality of a fracture-surface triangle.
    pub min_surface: f64,
    /// Shells where snapping had to fall back to subdivision.
    pub subdivision_fallbacks: u32,
}

/// The fractured bone.
#[derive(Clone, Debug)]
pub struct Fractured {
    /// One fragment per pattern region, in region order.
    pub fragments: Vec<Fragment>,
    /// Volume of the intact bone, mm³ (measured on its mesh once per bone).
    pub intact_volume: f64,
    /// Cut quality over both shells.
    pub quality: Quality,
    /// The roughness amplitude drawn for this case, mm.
    pub perturbation_amplitude_mm: f64,
}

/// A bone made ready for many fractures: its mesh sorted along the
/// centerline once (an axis index), so that each case costs one bulk copy of
/// the untouched parts plus work that grows with the fracture zone.
#[derive(Clone, Debug)]
pub struct PreparedBone {
    bone: Bone,
    index: AxisIndex,
}

impl PreparedBone {
    /// Sort `bone` along its centerline. Fails (rejected) when a face of the
    /// bone is not on one of the two cortical shells.
    pub fn new(bone: Bone) -> Result<PreparedBone, FractureError> {
        let index = AxisIndex::new(&bone)?;
        Ok(PreparedBone { bone, index })
    }

    /// [`PreparedBone::new`], running `alongside(&bone)` on another rayon
    /// worker while the bone is sorted (the factory hashes it meanwhile).
    pub fn new_with<T: Send>(
        bone: Bone,
        alongside: impl FnOnce(&Bone) -> T + Send,
    ) -> (Result<PreparedBone, FractureError>, T) {
        let (index, side) = rayon::join(|| AxisIndex::new(&bone), || alongside(&bone));
        (index.map(|index| PreparedBone { bone, index }), side)
    }

    /// The bone.
    pub fn bone(&self) -> &Bone {
        &self.bone
    }

    /// Volume of the intact bone, mm³.
    pub fn intact_volume(&self) -> f64 {
        self.index.intact_volume
    }

    /// The bone's long mesh edge, mm ([`long_edge`]): the fracture zone's
    /// margin is at least three of them ([`zone_margin_mm`]).
    pub fn long_edge_mm(&self) -> f64 {
        self.index.long_edge
    }

    /// Fracture the bone: see [`fracture`].
    pub fn fracture(
        &self,
        pattern: &Pattern,
        placement: &Placement,
        opts: &FractureOptions,
        seed: u64,
    ) -> Result<Fractured, FractureError> {
        fracture_indexed(&self.bone, &self.index, pattern, placement, opts, seed)
    }
}

/// Fracture `bone` along `pattern` placed at `placement`. Pure: the same
/// inputs and `seed` give the same fragments, bit for bit. Sorts the bone
/// first; for many cases on one bone use [`PreparedBone`].
pub fn fracture(
    bone: &Bone,
    pattern: &Pattern,
    placement: &Placement,
    opts: &FractureOptions,
    seed: u64,
) -> Result<Fractured, FractureError> {
    fracture_indexed(bone, &AxisIndex::new(bone)?, pattern, placement, opts, seed)
}

fn fracture_indexed(
    bone: &Bone,
    idx: &AxisIndex,
    pattern: &Pattern,
    placement: &Placement,
    opts: &FractureOptions,
    seed: u64,
) -> Result<Fractured, FractureError> {
    pattern
        .check_structure()
        .map_err(|e| FractureError::Rejected(e.to_string()))?;
    let r = placement.radius;
    if !(r.is_finite() && r > 0.0) {
        return Err(FractureError::Rejected(format!(
            "generalized radius {r} mm is not positive"
        )));
    }
    let (ylo, yhi) = pattern.y_range();
    // Margin: the configured share of R, but at least three long mesh edges.
    let margin_mm = zone_margin_mm(opts, r, idx.long_edge);
    let v_lo = placement.v_center + ylo * r - margin_mm;
    let v_hi = placement.v_center + yhi * r + margin_mm;
    let [d0, d1] = bone.diaphysis;
    if v_lo < d0 || v_hi > d1 {
        return Err(FractureError::Rejected(format!(
            "the pattern spans v = {v_lo:.1}..{v_hi:.1} mm, outside the diaphysis {d0:.1}..{d1:.1} mm"
        )));
    }
    for k in 0..=8 {
        let v = v_lo + (v_hi - v_lo) * k as f64 / 8.0;
        if bone.profile_at(v).thickness <= 0.0 {
            return Err(FractureError::Rejected(format!(
                "no medullary canal at v = {v:.1} mm"
            )));
        }
    }

    // The zone's vertices and the faces between the untouched prefix and suffix.
    let zlo = idx.key.partition_point(|&k| k < v_lo);
    let zhi = idx.key.partition_point(|&k| k <= v_hi);
    let fp = idx.face_min.partition_point(|&k| k < v_lo);
    let fq = idx.face_min.partition_point(|&k| k <= v_hi);
    if idx.reach[fp] > v_hi {
        return Err(FractureError::Rejected(
            "the fracture zone is thinner than a mesh edge: mesh too coarse".into(),
        ));
    }
    let cl = &bone.centerline;
    if !idx.unlocated.is_empty() {
        let (c_lo, t_lo, _, _) = cl.frame_at(v_lo);
        let (c_hi, t_hi, _, _) = cl.frame_at(v_hi);
        for &u in &idx.unlocated {
            let p = idx.mesh.positions[u as usize];
            if (p - c_lo).dot(t_lo) >= 0.0 && (p - c_hi).dot(t_hi) <= 0.0 {
                return Err(FractureError::Rejected(format!(
                    "a vertex at {p:.1?} in the fracture zone cannot be placed on the centerline"
                )));
            }
        }
    }
    let mirror = if bone.meta.side == crate::bone::Side::Left {
        -1.0
    } else {
        1.0
    };
    // Chart of the zone's vertices; zone-local id = sorted id − zlo.
    let nz = zhi - zlo;
    let mut chart = cut::Chart {
        x: Vec::with_capacity(nz),
        y: Vec::with_capacity(nz),
    };
    for g in zlo..zhi {
        chart.x.push(wrap01(
            (mirror * idx.phi[g] - placement.phi0) / std::f64::consts::TAU,
        ));
        chart.y.push((idx.key[g] - placement.v_center) / r);
    }
    // Zone faces per shell (zone-local ids); faces reaching past v_hi go to the distal fragment.
    let mut zone = Mesh {
        positions: idx.mesh.positions[zlo..zhi].to_vec(),
        ..Mesh::default()
    };
    let mut zone_faces: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
    let mut distal_straddlers: Vec<usize> = Vec::new();
    for f in fp..fq {
        if idx.face_max[f] > v_hi {
            distal_straddlers.push(f);
            continue;
        }
        let label = idx.mesh.labels[f];
        zone_faces[(label == Label::Canal) as usize].push(zone.triangles.len());
        zone.triangles
            .push(idx.mesh.triangles[f].map(|g| g - zlo as u32));
        zone.labels.push(label);
        zone.fragments.push(0);
    }
    let mut positions = zone.positions.clone();
    let mut cuts = Vec::with_capacity(2);
    let mut fallbacks = 0u32;
    for (li, layer) in [Layer::Outer, Layer::Inner].into_iter().enumerate() {
        let threshold = opts.strategy.threshold(opts.approximation_threshold);
        let n0 = positions.len();
        let zf = &zone_faces[li];
        let cut = match cut::cut_layer(&zone, zf, &chart, pattern, layer, &mut positions, threshold)
        {
            Err(_) if threshold > 0.0 => {
                // Snapping made the cut invalid here: fall back to exact subdivision.
                positions.truncate(n0);
                fallbacks += 1;
                cut::cut_layer(&zone, zf, &chart, pattern, layer, &mut positions, 0.0)?
            }
            other => other?,
        };
        cuts.push(cut);
    }
    let (outer, inner) = (&cuts[0], &cuts[1]);

    // Surface spacing: the median cut segment length unless given.
    let h = if opts.surface_spacing_mm > 0.0 {
        opts.surface_spacing_mm
    } else {
        let mut lens: Vec<f64> = outer
            .lines
            .iter()
            .flat_map(|l| {
                l.windows(2)
                    .map(|w| positions[w[0] as usize].distance(positions[w[1] as usize]))
            })
            .collect();
        lens.sort_by(f64::total_cmp);
        lens.get(lens.len() / 2)
            .copied()
            .unwrap_or(1.0)
            .clamp(0.4, 3.0)
    };

    // Node segments, shared by every band meeting at the node.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let field = close::Field::new(&opts.perturbation, &mut rng);
    let mut node_seg: HashMap<u32, Vec<u32>> = HashMap::default();
    for (ei, e) in pattern.edges.iter().enumerate() {
        for (node, k) in [(e.start, 0usize), (e.end, usize::MAX)] {
            if let Some(n) = node {
                if !node_seg.contains_key(&n) {
                    let (o, i) = if k == 0 {
                        (outer.lines[ei][0], inner.lines[ei][0])
                    } else {
                        (
                            *outer.lines[ei].last().unwrap(),
                            *inner.lines[ei].last().unwrap(),
                        )
                    };
                    let seg = close::node_segment(&mut positions, o, i, h);
                    node_seg.insert(n, seg);
                }
            }
        }
    }
    // Bands, each built once and given to both of its fragments.
    let mut bands: Vec<(u32, u32, Vec<[u32; 3]>)> = Vec::new(); // (region of forward winding, other, tris)
    let mut surface_faces = 0usize;
    let mut min_surface = 1.0f64;
    for (ei, e) in pattern.edges.iter().enumerate() {
        let (o, i) = (&outer.lines[ei], &inner.lines[ei]);
        let (start, end) = match (e.start, e.end) {
            (Some(s), Some(t)) => (node_seg[&s].clone(), node_seg[&t].clone()),
            _ => {
                let seg = close::node_segment(&mut positions, o[0], i[0], h);
                (seg.clone(), seg)
            }
        };
        let (tris, worst) =
            close::build_band(&mut positions, o, i, &start, &end, h, &field, &mut rng)?;
        if worst < opts.min_surface_quality {
            return Err(FractureError::Rejected(format!(
                "edge {ei}: a fracture-surface triangle has quality {worst:.4}, below the bound {}",
                opts.min_surface_quality
            )));
        }
        surface_faces += tris.len();
        min_surface = min_surface.min(worst);
        let fwd = outer.forward_region[ei];
        let other = if fwd == e.left {
            e.right
        } else if fwd == e.right {
            e.left
        } else {
            return Err(FractureError::Invariant(format!(
                "edge {ei}: region {fwd} along the cut is neither side"
            )));
        };
        bands.push((fwd, other, tris));
    }

    // Assemble fragments: the untouched prefix and suffix in bulk, the zone face by face.
    let np = positions.len();
    let mut builders: Vec<FragmentBuilder> = Vec::with_capacity(pattern.regions.len());
    builders.push(FragmentBuilder::proximal(idx, fp, zlo, np, &positions));
    builders.push(FragmentBuilder::distal(
        idx,
        fq,
        zlo,
        zhi,
        &distal_straddlers,
        np,
        &positions,
    ));
    for ri in 2..pattern.regions.len() {
        builders.push(FragmentBuilder::new(ri as u16, np, 1024, idx.origin));
    }
    for (cut, label) in [(outer, Label::OuterCortex), (inner, Label::Canal)] {
        for &(t, reg) in &cut.faces {
            builders[reg as usize].add(t, label, &positions);
        }
    }
    for (fwd, other, tris) in &bands {
        for t in tris {
            builders[*fwd as usize].add([t[0], t[2], t[1]], Label::Fracture, &positions);
            builders[*other as usize].add(*t, Label::Fracture, &positions);
        }
    }
    let mut fragments = Vec::with_capacity(pattern.regions.len());
    for (b, region) in builders.into_iter().zip(&pattern.regions) {
        let (region_id, volume, areas, mesh) = b.finish();
        fragments.push(Fragment {
            region: region_id,
            role: region.role,
            mesh,
            volume,
            areas,
        });
    }

    let q = |v: &[f64]| {
        if v.is_empty() {
            (0.0, 0.0)
        } else {
            (
                v.iter().sum::<f64>() / v.len() as f64,
                v.iter().copied().fold(f64::INFINITY, f64::min),
            )
        }
    };
    let before: Vec<f64> = outer
        .quality_before
        .iter()
        .chain(&inner.quality_before)
        .copied()
        .collect();
    let after: Vec<f64> = outer
        .quality_after
        .iter()
        .chain(&inner.quality_after)
        .copied()
        .collect();
    let (mb, nb) = q(&before);
    let (ma, na) = q(&after);
    let result = Fractured {
        fragments,
        intact_volume: idx.intact_volume,
        quality: Quality {
            crossed_faces: before.len(),
            mean_before: mb,
            min_before: nb,
            split_faces: after.len(),
            mean_after: ma,
            min_after: na,
            surface_faces,
            min_surface,
            subdivision_fallbacks: fallbacks,
        },
        perturbation_amplitude_mm: field.amplitude(),
    };
    if opts.check {
        check_fractured(&result, opts.volume_tolerance)?;
    }
    Ok(result)
}

/// Height charted beyond the pattern on each side, mm: `zone_margin_r` of
/// `radius`, but at least three long mesh edges (`long_edge_mm`).
pub fn zone_margin_mm(opts: &FractureOptions, radius: f64, long_edge_mm: f64) -> f64 {
    (opts.zone_margin_r.max(0.0) * radius).max(3.0 * long_edge_mm)
}

/// One fragment's mesh as it is assembled from zone-local vertex ids, with
/// its volume (about the index's origin) and areas accumulated on the way.
struct FragmentBuilder {
    id: u16,
    mesh: Mesh,
    /// Zone-local vertex id → fragment-local id (`u32::MAX` when not yet used).
    remap: Vec<u32>,
    origin: glam::DVec3,
    volume6: f64,
    areas: [f64; 4],
}

impl FragmentBuilder {
    fn new(id: u16, n_local: usize, faces_hint: usize, origin: glam::DVec3) -> FragmentBuilder {
        FragmentBuilder {
            id,
            mesh: Mesh {
                positions: Vec::with_capacity(faces_hint / 2 + 16),
                triangles: Vec::with_capacity(faces_hint),
                labels: Vec::with_capacity(faces_hint),
                fragments: Vec::with_capacity(faces_hint),
            },
            remap: vec![u32::MAX; n_local],
            origin,
            volume6: 0.0,
            areas: [0.0; 4],
        }
    }

    /// The proximal fragment's untouched part: sorted faces `..fp`, whose
    /// vertices are the sorted vertices `..zlo` and some zone vertices.
    fn proximal(
        idx: &AxisIndex,
        fp: usize,
        zlo: usize,
        n_local: usize,
        local: &[glam::DVec3],
    ) -> FragmentBuilder {
        let mut b = FragmentBuilder::new(0, n_local, 0, idx.origin);
        let extra = 1024 + n_local / 4;
        b.mesh.positions.reserve_exact(zlo + extra);
        b.mesh
            .positions
            .extend_from_slice(&idx.mesh.positions[..zlo]);
        b.mesh.triangles.reserve_exact(fp + 2 * extra);
        let z = zlo as u32;
        for t in &idx.mesh.triangles[..fp] {
            let lt = t.map(|g| if g < z { g } else { b.vertex(g - z, local) });
            b.mesh.triangles.push(lt);
        }
        b.bulk_labels(&idx.mesh.labels[..fp], extra);
        b.volume6 = idx.volume6[fp];
        b.areas[Label::OuterCortex.code() as usize] = idx.area[0][fp];
        b.areas[Label::Canal.code() as usize] = idx.area[1][fp];
        b
    }

    /// The distal fragment's untouched part: sorted faces `fq..`, whose
    /// vertices are the sorted vertices `zhi..`, and the faces `straddlers`
    /// between the prefix and the suffix that reach past the zone.
    fn distal(
        idx: &AxisIndex,
        fq: usize,
        zlo: usize,
        zhi: usize,
        straddlers: &[usize],
        n_local: usize,
        local: &[glam::DVec3],
    ) -> FragmentBuilder {
        let mut b = FragmentBuilder::new(1, n_local, 0, idx.origin);
        let nf = idx.mesh.triangles.len();
        let extra = 1024 + n_local / 4 + straddlers.len();
        b.mesh
            .positions
            .reserve_exact(idx.mesh.positions.len() - zhi + extra);
        b.mesh
            .positions
            .extend_from_slice(&idx.mesh.positions[zhi..]);
        b.mesh.triangles.reserve_exact(nf - fq + 2 * extra);
        let h = zhi as u32;
        b.mesh
            .triangles
            .extend(idx.mesh.triangles[fq..].iter().map(|t| t.map(|g| g - h)));
        b.bulk_labels(&idx.mesh.labels[fq..], extra);
        b.volume6 = idx.volume6[nf] - idx.volume6[fq];
        b.areas[Label::OuterCortex.code() as usize] = idx.area[0][nf] - idx.area[0][fq];
        b.areas[Label::Canal.code() as usize] = idx.area[1][nf] - idx.area[1][fq];
        let z = zlo as u32;
        for &f in straddlers {
            let t = idx.mesh.triangles[f];
            let lt = t.map(|g| {
                if g >= h {
                    g - h
                } else {
                    b.vertex(g - z, local)
                }
            });
            let p = t.map(|g| idx.mesh.positions[g as usize]);
            b.face(lt, idx.mesh.labels[f], p);
        }
        b
    }

    fn bulk_labels(&mut self, labels: &[Label], extra: usize) {
        self.mesh.labels.reserve_exact(labels.len() + 2 * extra);
        self.mesh.labels.extend_from_slice(labels);
        self.mesh.fragments.reserve_exact(labels.len() + 2 * extra);
        self.mesh.fragments.resize(labels.len(), self.id);
    }

    /// The fragment-local id of zone-local vertex `z`, added on first use.
    #[inline]
    fn vertex(&mut self, z: u32, local: &[glam::DVec3]) -> u32 {
        let slot = &mut self.remap[z as usize];
        if *slot == u32::MAX {
            *slot = self.mesh.positions.len() as u32;
            self.mesh.positions.push(local[z as usize]);
        }
        *slot
    }

    /// Add the face `t` of zone-local ids.
    fn add(&mut self, t: [u32; 3], label: Label, local: &[glam::DVec3]) {
        let lt = t.map(|z| self.vertex(z, local));
        self.face(lt, label, t.map(|z| local[z as usize]));
    }

    /// Push the face `lt` (fragment-local ids) with corner positions `p`.
    fn face(&mut self, lt: [u32; 3], label: Label, p: [glam::DVec3; 3]) {
        self.volume6 += crate::mesh::volume6_term(p, self.origin);
        self.areas[label.code() as usize] += 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
        self.mesh.triangles.push(lt);
        self.mesh.labels.push(label);
        self.mesh.fragments.push(self.id);
    }

    fn finish(self) -> (u32, f64, [f64; 4], Mesh) {
        (self.id as u32, self.volume6 / 6.0, self.areas, self.mesh)
    }
}

/// A long edge of the mesh, mm: the largest per-shell 95th percentile of the
/// longest edge of up to 2,000 faces sampled evenly.
pub fn long_edge(mesh: &Mesh) -> f64 {
    let n = mesh.triangles.len();
    let stride = (n / 2000).max(1);
    let mut per_label: [Vec<f64>; 4] = Default::default();
    for f in (0..n).step_by(stride) {
        let [a, b, c] = mesh.corners(f);
        let e = a.distance(b).max(b.distance(c)).max(c.distance(a));
        per_label[mesh.labels[f].code() as usize].push(e);
    }
    per_label
        .iter_mut()
        .filter(|v| !v.is_empty())
        .map(|v| {
            v.sort_by(f64::total_cmp);
            v[(v.len() * 95 / 100).min(v.len() - 1)]
        })
        .fold(0.0, f64::max)
}

/// Check the invariants of a fractured bone: every fragment a valid solid,
/// volumes adding up to the intact volume within `tolerance` (relative).
pub fn check_fractured(f: &Fractured, tolerance: f64) -> Result<(), FractureError> {
    for frag in &f.fragments {
        let report = mesh::check_solid(&frag.mesh).map_err(|e| {
            FractureError::Invariant(format!(
                "fragment {} ({}): {e}",
                frag.region,
                frag.role.name()
            ))
        })?;
        // The volume assembled on the way (prefix sums for the untouched
        // parts) must be the volume of the mesh itself.
        let rel = (report.volume - frag.volume).abs() / frag.volume.abs().max(1e-300);
        if rel > tolerance {
            return Err(FractureError::Invariant(format!(
                "fragment {} ({}): assembled volume {:.6} mm³, its mesh encloses {:.6} mm³",
                frag.region,
                frag.role.name(),
                frag.volume,
                report.volume
            )));
        }
    }
    let total: f64 = f.fragments.iter().map(|g| g.volume).sum();
    let rel = (total - f.intact_volume).abs() / f.intact_volume.abs().max(1e-300);
    if rel > tolerance {
        return Err(FractureError::Invariant(format!(
            "fragment volumes sum to {total:.6} mm³, intact {:.6} mm³ (relative difference {rel:.2e})",
            f.intact_volume
        )));
    }
    Ok(())
}
