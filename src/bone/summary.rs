//! What `bonefrac bones inspect` reports about a bone: its identity, sizes at
//! midshaft, triangle counts and the checks, as one serialisable value.

use super::fidelity::{FIDELITY_SPACING_MM, SurfaceFidelity, surface_fidelity};
use super::picture::plane_section;
use super::{Bone, BoneKind, Sex, Side, canal, thinnest_wall};
use crate::mesh::Mesh;
use crate::mesh::{Label, check_solid};
use serde::Serialize;

/// A summary of one bone (`bones inspect`, `--json` prints it as is).
#[derive(Clone, Debug, Serialize)]
pub struct BoneSummary {
    /// The bone's identifier.
    pub id: String,
    /// Which bone (`femur`, …).
    pub kind: BoneKind,
    /// AO/OTA bone segment of the diaphysis (`32` for the femur).
    pub ao_segment: &'static str,
    /// Body side.
    pub side: Side,
    /// Sex, when known.
    pub sex: Option<Sex>,
    /// `procedural` or the file it came from.
    pub source: String,
    /// Licence of the geometry.
    pub licence: String,
    /// Named parameters of the bone (mm unless the name says otherwise).
    pub params: std::collections::BTreeMap<String, f64>,
    /// Length of the centerline, mm.
    pub centerline_length_mm: f64,
    /// Extents of the axis-aligned bounding box, mm.
    pub bounding_box_mm: [f64; 3],
    /// Sizes at the middle of the diaphysis.
    pub midshaft: Midshaft,
    /// The diaphysis as an arc-length interval of the centerline, mm.
    pub diaphysis_mm: [f64; 2],
    /// Face and vertex counts.
    pub triangles: Triangles,
    /// The checks of the mesh as a solid.
    pub checks: Checks,
    /// For an imported bone, its outer surface against the input file's
    /// (null for procedural bones).
    pub surface: Option<SurfaceFidelity>,
}

/// Sizes at the middle of the diaphysis.
#[derive(Clone, Debug, Serialize)]
pub struct Midshaft {
    /// Arc length of the middle of the diaphysis, mm.
    pub v_mm: f64,
    /// Generalized radius R, mm.
    #[serde(rename = "R_mm")]
    pub r_mm: f64,
    /// Cortical thickness t, mm.
    pub t_mm: f64,
    /// Extent of the outer section along the frame's first axis, mm.
    pub ap_diameter_mm: f64,
    /// Extent of the outer section along the frame's second axis, mm.
    pub ml_diameter_mm: f64,
}

/// Face and vertex counts.
#[derive(Clone, Debug, Serialize)]
pub struct Triangles {
    /// Every face.
    pub total: usize,
    /// Faces of the outer shell.
    pub outer: usize,
    /// Faces of the canal shell.
    pub canal: usize,
    /// Vertices.
    pub vertices: usize,
}

/// The checks of the mesh as a solid.
#[derive(Clone, Debug, Serialize)]
pub struct Checks {
    /// `ok`, or the problems found.
    pub solid: String,
    /// Enclosed volume, mm³ (NaN when the mesh is not a valid solid).
    pub volume_mm3: f64,
    /// Connected components (0 when the mesh is not a valid solid).
    pub components: usize,
    /// Thinnest cortical wall between the shells, mm.
    pub thinnest_wall_mm: f64,
}

impl BoneSummary {
    /// Does the bone pass the solid checks?
    pub fn is_solid(&self) -> bool {
        self.checks.solid == "ok"
    }
}

/// Midshaft extents of the outer shell in the normal plane along the frame's
/// two axes, mm.
pub fn midshaft_diameters(bone: &Bone) -> (f64, f64) {
    let v = 0.5 * (bone.diaphysis[0] + bone.diaphysis[1]);
    let (c, t, a, b) = bone.centerline.frame_at(v);
    let segs = plane_section(bone, Label::OuterCortex, c, t);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in segs.iter().flatten() {
        let (x, y) = ((*p - c).dot(a), (*p - c).dot(b));
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    (x1 - x0, y1 - y0)
}

/// Summarise a bone: sizes, counts and checks.
pub fn summarize(bone: &Bone) -> BoneSummary {
    summarize_against(bone, None)
}

/// Summarise a bone, and with `input` (the surface it was imported from, mm,
/// in the bone's coordinates: [`super::input_surface`]) how closely its outer
/// surface follows it ([`surface_fidelity`], points 1 mm apart).
pub fn summarize_against(bone: &Bone, input: Option<&Mesh>) -> BoneSummary {
    let v = 0.5 * (bone.diaphysis[0] + bone.diaphysis[1]);
    let p = bone.profile_at(v);
    let (ap, ml) = midshaft_diameters(bone);
    let count = |label| bone.mesh.labels.iter().filter(|l| **l == label).count();
    let check = check_solid(&bone.mesh);
    let (wall, _) = thinnest_wall(&bone.mesh, 2.0 * canal::WALL_SEARCH_MM);
    let (lo, hi) = bone.mesh.bounding_box().unwrap_or_default();
    BoneSummary {
        id: bone.meta.id.clone(),
        kind: bone.meta.kind,
        ao_segment: bone.meta.kind.ao_segment(),
        side: bone.meta.side,
        sex: bone.meta.sex,
        source: bone.meta.source.clone(),
        licence: bone.meta.licence.clone(),
        params: bone.meta.params.iter().cloned().collect(),
        centerline_length_mm: bone.centerline.length(),
        bounding_box_mm: (hi - lo).to_array(),
        midshaft: Midshaft {
            v_mm: v,
            r_mm: p.radius,
            t_mm: p.thickness,
            ap_diameter_mm: ap,
            ml_diameter_mm: ml,
        },
        diaphysis_mm: bone.diaphysis,
        triangles: Triangles {
            total: bone.mesh.face_count(),
            outer: count(Label::OuterCortex),
            canal: count(Label::Canal),
            vertices: bone.mesh.vertex_count(),
        },
        checks: Checks {
            solid: match &check {
                Ok(_) => "ok".into(),
                Err(e) => e.to_string(),
            },
            volume_mm3: check.as_ref().map(|r| r.volume).unwrap_or(f64::NAN),
            components: check.as_ref().map(|r| r.components).unwrap_or(0),
            thinnest_wall_mm: wall,
        },
        surface: input.and_then(|m| surface_fidelity(bone, m, FIDELITY_SPACING_MM)),
    }
}
