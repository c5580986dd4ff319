//! Import of real bone meshes (STL, OBJ, PLY; m, cm or mm) as hollow bones.
//!
//! Steps: read → weld → pick a component → check (or `repair`) → units →
//! long axis (PCA) and centerline (smoothed centroids of cross-sections) →
//! the shaft is remeshed as a swept tube (rays from the centerline to the
//! original surface in each normal plane, smoothed so coarse facets become
//! round) between two cut planes, and stitched to the original ends → the
//! canal is synthesised inside the diaphysis from a thickness profile and
//! checked against the outer shell.

use super::canal::{
    CanalError, CanalOptions, OuterIndex, WALL_SEARCH_MM, build_canal, enforce_wall, thinnest_wall,
};
use super::sweep::{Ring, ring_points, round_segments, smooth_circular};
use super::{Bone, BoneKind, BoneMeta, Centerline, ProfileSample, Side};
use crate::mesh::io::{MeshIoError, parse_mesh, read_mesh};
use crate::mesh::{
    CheckOptions, Label, Mesh, Problem, check_mesh, connected_components, signed_volume,
};
use glam::{DVec2, DVec3};
use serde::Serialize;
use std::collections::HashMap;
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

/// Length unit of a mesh file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
}

impl Unit {
    /// Millimetres per unit.
    pub fn to_mm(self) -> f64 {
        match self {
            Unit::M => 1000.0,
            Unit::Cm => 10.0,
            Unit::Mm => 1.0,
        }
    }

    /// Parse `m`, `cm` or `mm`.
    pub fn parse(s: &str) -> Option<Unit> {
        match s.trim().to_ascii_lowercase().as_str() {
            "m" => Some(Unit::M),
            "cm" => Some(Unit::Cm),
            "mm" => Some(Unit::Mm),
            _ => None,
        }
    }
}

/// Options of the import. Lengths in mm.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct ImportOptions {
    /// Unit of the file; `None` infers it from the length. Default value: None.
    pub unit: Option<Unit>,
    /// Which bone; `None` detects it from the file name. Default value: None.
    pub kind: Option<BoneKind>,
    /// Body side; `None` detects it from the file name (`_l`, `_r`, `left`, `right`), else right. Default value: None.
    pub side: Option<Side>,
    /// Which component of a file with several (0 = the largest). `None`: a file with several is an error. Default value: None.
    pub component: Option<usize>,
    /// Fix what can be fixed (weld, drop degenerate and duplicate faces, reorient) instead of failing. Default value: false.
    pub repair: bool,
    /// Target edge length of the remeshed shaft, mm. Default value: 1.5.
    pub edge_length_mm: f64,
    /// Vertices closer than this fraction of the bounding-box diagonal are welded. Unitless. Default value: 1e-7.
    pub weld_fraction: f64,
    /// Canal options (minimum wall). Default value: `CanalOptions::default()`.
    pub canal: CanalOptions,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            unit: None,
            kind: None,
            side: None,
            component: None,
            repair: false,
            edge_length_mm: 1.5,
            weld_fraction: 1e-7,
            canal: CanalOptions::default(),
        }
    }
}

/// What the import did and found.
#[derive(Clone, Debug, Serialize)]
pub struct ImportReport {
    /// The file.
    pub path: PathBuf,
    /// Faces and vertices as read.
    pub faces_read: usize,
    /// Vertices as read.
    pub vertices_read: usize,
    /// Connected components in the file.
    pub components: usize,
    /// The component used (0 = the largest).
    pub component: usize,
    /// The unit and whether it was declared or inferred.
    pub unit: Unit,
    /// `declared` or `inferred from the length …`.
    pub unit_source: String,
    /// Where the bone kind came from.
    pub kind_source: String,
    /// Where the side came from.
    pub side_source: String,
    /// Repairs done (empty without `repair`).
    pub repairs: Vec<String>,
    /// Length along the long axis, mm.
    pub length_mm: f64,
    /// Faces of the remeshed bone (both shells).
    pub faces: usize,
    /// Faces of the outer shell.
    pub outer_faces: usize,
    /// Thinnest wall between the canal and the outer shell, mm.
    pub thinnest_wall_mm: f64,
    /// Samples per ring of the remeshed shaft.
    pub segments: usize,
}

/// Why a mesh file could not be imported. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// Unreadable, unknown format, bad syntax, NaN or infinite coordinates, no faces.
    #[error(transparent)]
    Read(#[from] MeshIoError),
    /// Several components and none chosen.
    #[error(
        "{path}: {count} separate components (faces: {sizes:?}); choose one with --component N (0 = largest) or import them all with --split"
    )]
    SeveralComponents {
        /// The file.
        path: PathBuf,
        /// How many.
        count: usize,
        /// Faces per component, largest first.
        sizes: Vec<usize>,
    },
    /// The chosen component does not exist.
    #[error("{path}: component {index} asked for, but the file has {count}")]
    NoSuchComponent {
        /// The file.
        path: PathBuf,
        /// Asked for.
        index: usize,
        /// Available.
        count: usize,
    },
    /// The mesh is not a valid solid (and `repair` was off or could not fix it).
    #[error("{path}: not a valid closed solid: {}{}", .problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("; "), if *.repaired { " (after --repair)" } else { " (try --repair)" })]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Every problem found.
        problems: Vec<Problem>,
        /// Whether a repair was attempted.
        repaired: bool,
    },
    /// The size makes no sense in any unit, or in the declared one.
    #[error(
        "{path}: absurd size: the long axis is {length} {unit} long ({mm:.1} mm); a long bone is 50–1000 mm"
    )]
    AbsurdSize {
        /// The file.
        path: PathBuf,
        /// Length in file units.
        length: f64,
        /// The unit name.
        unit: String,
        /// Length in mm.
        mm: f64,
    },
    /// The bone kind could not be detected.
    #[error(
        "{path}: cannot tell which bone this is from the file name; declare it (kind = femur, tibia, fibula, humerus, radius or ulna)"
    )]
    UnknownKind {
        /// The file.
        path: PathBuf,
    },
    /// The shaft is not a tube around the centerline.
    #[error("{path}: the shaft is not a tube around the centerline at v = {v:.1} mm: {detail}")]
    Shaft {
        /// The file.
        path: PathBuf,
        /// Arc length, mm.
        v: f64,
        /// What is wrong.
        detail: String,
    },
    /// The canal could not be synthesised.
    #[error("{path}: canal: {source}")]
    Canal {
        /// The file.
        path: PathBuf,
        /// Why.
        source: CanalError,
    },
}

/// Weld vertices within `tol` (grid hashing), drop faces that collapse. Returns the mesh and how many vertices merged.
fn weld(mesh: &Mesh, tol: f64) -> (Mesh, usize, usize) {
    let key = |p: DVec3| {
        [
            (p.x / tol).round() as i64,
            (p.y / tol).round() as i64,
            (p.z / tol).round() as i64,
        ]
    };
    let mut map: HashMap<[i64; 3], u32> = HashMap::with_capacity(mesh.positions.len());
    let mut positions = Vec::new();
    let remap: Vec<u32> = mesh
        .positions
        .iter()
        .map(|p| {
            *map.entry(key(*p)).or_insert_with(|| {
                positions.push(*p);
                positions.len() as u32 - 1
            })
        })
        .collect();
    let merged = mesh.positions.len() - positions.len();
    let mut out = Mesh {
        positions,
        ..Mesh::default()
    };
    let mut collapsed = 0;
    for (f, t) in mesh.triangles.iter().enumerate() {
        let t = t.map(|i| remap[i as usize]);
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            collapsed += 1;
            continue;
        }
        out.triangles.push(t);
        out.labels.push(mesh.labels[f]);
        out.fragments.push(mesh.fragments[f]);
    }
    (out, merged, collapsed)
}

/// Make the winding consistent by flood fill over edges; false if impossible (non-orientable or non-manifold).
fn orient_consistently(mesh: &mut Mesh) -> usize {
    let n = mesh.triangles.len();
    let mut edge_faces: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (f, t) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edge_faces.entry((a.min(b), a.max(b))).or_default().push(f);
        }
    }
    let mut done = vec![false; n];
    let mut flipped = 0;
    for s in 0..n {
        if done[s] {
            continue;
        }
        done[s] = true;
        let mut stack = vec![s];
        while let Some(f) = stack.pop() {
            let t = mesh.triangles[f];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if let Some(fs) = edge_faces.get(&(a.min(b), a.max(b))) {
                    if fs.len() != 2 {
                        continue;
                    }
                    let g = if fs[0] == f { fs[1] } else { fs[0] };
                    if done[g] {
                        continue;
                    }
                    let u = mesh.triangles[g];
                    let same = (0..3).any(|i| u[i] == a && u[(i + 1) % 3] == b);
                    if same {
                        mesh.triangles[g].swap(1, 2);
                        flipped += 1;
                    }
                    done[g] = true;
                    stack.push(g);
                }
            }
        }
    }
    flipped
}

fn drop_bad_faces(mesh: &mut Mesh, repairs: &mut Vec<String>) {
    let diag2 = mesh
        .bounding_box()
        .map(|(lo, hi)| (hi - lo).length_squared())
        .unwrap_or(0.0);
    let min_area = CheckOptions::default().degenerate_area_fraction * diag2 * 10.0;
    let mut seen = std::collections::HashSet::new();
    let (mut degen, mut dup) = (0, 0);
    let keep: Vec<bool> = (0..mesh.triangles.len())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            if crate::mesh::triangle_area(a, b, c) <= min_area {
                degen += 1;
                return false;
            }
            let mut k = mesh.triangles[f];
            k.sort_unstable();
            if !seen.insert(k) {
                dup += 1;
                return false;
            }
            true
        })
        .collect();
    if degen + dup > 0 {
        *mesh = mesh.select_faces(|f| keep[f]);
    }
    if degen > 0 {
        repairs.push(format!("dropped {degen} degenerate face(s)"));
    }
    if dup > 0 {
        repairs.push(format!("dropped {dup} duplicate face(s)"));
    }
}

/// Words of a file stem, lower case, split at non-alphanumerics.
fn name_tokens(path: &Path) -> Vec<String> {
    path.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect()
}

/// Largest eigenvector of a symmetric 3×3 matrix (power iteration).
fn principal_axis(m: [[f64; 3]; 3]) -> DVec3 {
    let mut v = DVec3::new(0.3, 0.9, 0.4).normalize();
    for _ in 0..200 {
        let w = DVec3::new(
            m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
            m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
        );
        v = w.normalize_or(v);
    }
    v
}

/// Segments where the plane (c, n) cuts the mesh.
fn slice(mesh: &Mesh, c: DVec3, n: DVec3) -> Vec<[DVec3; 2]> {
    let mut out = Vec::new();
    for f in 0..mesh.triangles.len() {
        let p = mesh.corners(f);
        let d = p.map(|q| (q - c).dot(n));
        let mut pts = Vec::with_capacity(2);
        for k in 0..3 {
            let (a, b) = (k, (k + 1) % 3);
            if (d[a] < 0.0) != (d[b] < 0.0) {
                pts.push(p[a] + (p[b] - p[a]) * (d[a] / (d[a] - d[b])));
            }
        }
        if pts.len() == 2 {
            out.push([pts[0], pts[1]]);
        }
    }
    out
}

fn polyfit2(xs: &[f64], ys: &[f64]) -> [f64; 3] {
    // Least squares y = c0 + c1 x + c2 x².
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for (&x, &y) in xs.iter().zip(ys) {
        let p = [1.0, x, x * x];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += p[i] * p[j];
            }
            b[i] += p[i] * y;
        }
    }
    // Gaussian elimination.
    for i in 0..3 {
        let piv = a[i][i];
        if piv.abs() < 1e-12 {
            return [ys.iter().sum::<f64>() / ys.len().max(1) as f64, 0.0, 0.0];
        }
        for k in i + 1..3 {
            let f = a[k][i] / piv;
            for j in 0..3 {
                a[k][j] -= f * a[i][j];
            }
            b[k] -= f * b[i];
        }
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        let s: f64 = (i + 1..3).map(|j| a[i][j] * x[j]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    x
}

/// Diaphysis share of the length (reference.md).
fn diaphysis_share(kind: BoneKind) -> f64 {
    match kind {
        BoneKind::Femur | BoneKind::Humerus => 0.65,
        BoneKind::Tibia => 0.67,
        _ => 0.70,
    }
}

/// Cortical thickness at midshaft, mm (reference.md), limited to a share of the radius.
fn reference_thickness(kind: BoneKind, r: f64) -> f64 {
    let (t, share): (f64, f64) = match kind {
        BoneKind::Femur => (6.2, 0.45),
        BoneKind::Tibia => (5.0, 0.4),
        BoneKind::Humerus => (3.6, 0.37),
        BoneKind::Radius | BoneKind::Ulna => (3.0, 0.45),
        BoneKind::Fibula => (2.5, 0.36),
    };
    t.min(share * r)
}

/// Radius of the first crossing of the ray from `o` along `d` with the 2D segments.
fn ray_hit(segs: &[[DVec2; 2]], d: DVec2) -> Option<f64> {
    let mut best: Option<f64> = None;
    for s in segs {
        let (p, q) = (s[0], s[1]);
        let e = q - p;
        let den = d.perp_dot(e);
        if den.abs() < 1e-15 {
            continue;
        }
        let t = p.perp_dot(e) / den; // along the ray from the origin
        let u = p.perp_dot(d) / den; // along the segment
        if t > 1e-9 && (-1e-12..=1.0 + 1e-12).contains(&u) && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    }
    best
}

/// The result of cutting a mesh with a plane: the kept faces and the boundary loop.
struct Cut {
    /// Kept triangles (indices into `positions`).
    tris: Vec<[u32; 3]>,
    /// Boundary loop vertex ids in increasing φ.
    lp: Vec<u32>,
}

/// Keep the part of `mesh` where `keep_sign * (p − c)·n > 0`; new vertices go to `positions`.
fn cut_part(
    mesh: &Mesh,
    positions: &mut Vec<DVec3>,
    base: u32,
    c: DVec3,
    n: DVec3,
    keep_sign: f64,
    a: DVec3,
    b: DVec3,
) -> Result<Cut, String> {
    let d: Vec<f64> = mesh
        .positions
        .iter()
        .map(|p| keep_sign * (*p - c).dot(n))
        .collect();
    let mut edge_vid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut tris = Vec::new();
    let mut bedges: Vec<(u32, u32)> = Vec::new();
    let mut point_on = |i: u32, j: u32, positions: &mut Vec<DVec3>| -> u32 {
        let k = (i.min(j), i.max(j));
        *edge_vid.entry(k).or_insert_with(|| {
            let (pi, pj) = (mesh.positions[k.0 as usize], mesh.positions[k.1 as usize]);
            let (di, dj) = (d[k.0 as usize], d[k.1 as usize]);
            positions.push(pi + (pj - pi) * (di / (di - dj)));
            positions.len() as u32 - 1
        })
    };
    for t in &mesh.triangles {
        let inside: Vec<bool> = t.iter().map(|&v| d[v as usize] > 0.0).collect();
        let cnt = inside.iter().filter(|x| **x).count();
        let g = |v: u32| v + base;
        match cnt {
            3 => tris.push(t.map(g)),
            0 => {}
            1 => {
                let k = (0..3).find(|&k| inside[k]).unwrap();
                let (p0, p1, p2) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let x01 = point_on(p0, p1, positions);
                let x20 = point_on(p2, p0, positions);
                tris.push([g(p0), x01, x20]);
                bedges.push((x01, x20));
            }
            _ => {
                let k = (0..3).find(|&k| !inside[k]).unwrap();
                let (q, p1, p2) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let xq1 = point_on(q, p1, positions);
                let x2q = point_on(p2, q, positions);
                tris.push([xq1, g(p1), g(p2)]);
                tris.push([xq1, g(p2), x2q]);
                bedges.push((x2q, xq1));
            }
        }
    }
    // The boundary loop: one cycle, star-shaped around the centerline.
    let next: HashMap<u32, u32> = bedges.iter().copied().collect();
    if next.len() != bedges.len() || bedges.is_empty() {
        return Err("the cut plane meets the surface in a non-simple curve".into());
    }
    let mut cyc = vec![bedges[0].0];
    let mut cur = bedges[0].1;
    while cur != bedges[0].0 {
        cyc.push(cur);
        cur = *next.get(&cur).ok_or("the cut curve is open")?;
        if cyc.len() > bedges.len() {
            return Err("the cut curve does not close".into());
        }
    }
    if cyc.len() != bedges.len() {
        return Err(format!(
            "the cut plane meets the surface in {} or more curves",
            2
        ));
    }
    let ang = |v: u32| {
        let p = positions[v as usize] - c;
        p.dot(b).atan2(p.dot(a)).rem_euclid(TAU)
    };
    // The boundary edges run with decreasing φ on the proximal part (kept side below), increasing on the distal.
    let mut lp = cyc.clone();
    if keep_sign < 0.0 {
        lp.reverse();
    }
    // Rotate to start at the smallest angle and check monotonicity.
    let start = (0..lp.len())
        .min_by(|&i, &j| ang(lp[i]).total_cmp(&ang(lp[j])))
        .unwrap();
    lp.rotate_left(start);
    let backwards = lp.windows(2).filter(|w| ang(w[1]) <= ang(w[0])).count();
    if backwards > 0 {
        return Err(format!(
            "the cross-section is not star-shaped around the centerline ({backwards} of {} boundary points turn back)",
            lp.len()
        ));
    }
    Ok(Cut { tris, lp })
}

/// Zip two loops (`a` proximal, `b` distal), both in increasing φ starting near φ = 0.
fn zip(a: &[u32], aa: &[f64], b: &[u32], ba: &[f64], out: &mut Vec<[u32; 3]>) {
    let (na, nb) = (a.len(), b.len());
    let (mut i, mut j) = (0usize, 0usize);
    let angle =
        |angles: &[f64], k: usize| angles[k % angles.len()] + TAU * (k / angles.len()) as f64;
    // Start both at their first element; close the strip with the first ones again.
    while i < na || j < nb {
        let adv_a = if i >= na {
            false
        } else if j >= nb {
            true
        } else {
            angle(aa, i + 1) < angle(ba, j + 1)
        };
        if adv_a {
            out.push([a[i % na], a[(i + 1) % na], b[j % nb]]);
            i += 1;
        } else {
            out.push([a[i % na], b[(j + 1) % nb], b[j % nb]]);
            j += 1;
        }
    }
}

fn detect_kind(
    path: &Path,
    tokens: &[String],
    component: usize,
    ncomp: usize,
) -> Result<(BoneKind, String), ImportError> {
    let named: Vec<BoneKind> = tokens.iter().filter_map(|t| BoneKind::parse(t)).collect();
    match named.len() {
        0 => Err(ImportError::UnknownKind {
            path: path.to_path_buf(),
        }),
        1 => Ok((named[0], "file name".into())),
        _ if ncomp == named.len() && component < named.len() => Ok((
            named[component],
            format!(
                "file name, component {component} of {:?} by size",
                named.iter().map(|k| k.name()).collect::<Vec<_>>()
            ),
        )),
        _ => Ok((named[0], "file name (first bone named)".into())),
    }
}

/// Import one component of a mesh file as a hollow bone.
pub fn import_bone(path: &Path, opts: &ImportOptions) -> Result<(Bone, ImportReport), ImportError> {
    let raw = read_mesh(path)?;
    import_mesh(&raw, path, opts)
}

/// Import one component of a mesh file held in memory (format from `path`'s
/// extension; `path` names it in messages and metadata).
pub fn import_bone_bytes(
    bytes: &[u8],
    path: &Path,
    opts: &ImportOptions,
) -> Result<(Bone, ImportReport), ImportError> {
    let raw = parse_mesh(bytes, path)?;
    import_mesh(&raw, path, opts)
}

/// Import every component of a mesh file (largest first) as hollow bones.
pub fn import_all(
    path: &Path,
    opts: &ImportOptions,
) -> Result<Vec<(Bone, ImportReport)>, ImportError> {
    let raw = read_mesh(path)?;
    let diag = raw
        .bounding_box()
        .map(|(lo, hi)| (hi - lo).length())
        .unwrap_or(1.0);
    let (welded, _, _) = weld(&raw, (opts.weld_fraction * diag).max(1e-12));
    let (_, n) = connected_components(&welded);
    (0..n)
        .map(|i| {
            let mut o = opts.clone();
            o.component = Some(i);
            import_mesh(&raw, path, &o)
        })
        .collect()
}

/// Import from a mesh already in memory; `path` names it in messages and metadata.
pub fn import_mesh(
    raw: &Mesh,
    path: &Path,
    opts: &ImportOptions,
) -> Result<(Bone, ImportReport), ImportError> {
    let pb = || path.to_path_buf();
    let shaft_err = |v: f64, detail: String| ImportError::Shaft {
        path: pb(),
        v,
        detail,
    };
    let mut repairs = Vec::new();
    let diag = raw
        .bounding_box()
        .map(|(lo, hi)| (hi - lo).length())
        .unwrap_or(1.0);
    let (mut mesh, merged, collapsed) = weld(raw, (opts.weld_fraction * diag).max(1e-12));
    if merged > 0 {
        repairs.push(format!("welded {merged} duplicate vertices"));
    }
    if collapsed > 0 {
        if !opts.repair {
            return Err(ImportError::Invalid {
                path: pb(),
                problems: vec![Problem::DegenerateFaces {
                    count: collapsed,
                    example: 0,
                }],
                repaired: false,
            });
        }
        repairs.push(format!("dropped {collapsed} face(s) collapsed by welding"));
    }
    // Components, largest first.
    let (comp, ncomp) = connected_components(&mesh);
    let mut sizes: Vec<(usize, u32)> = (0..ncomp as u32)
        .map(|c| (comp.iter().filter(|&&x| x == c).count(), c))
        .collect();
    sizes.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let index = match opts.component {
        None if ncomp > 1 => {
            return Err(ImportError::SeveralComponents {
                path: pb(),
                count: ncomp,
                sizes: sizes.iter().map(|s| s.0).collect(),
            });
        }
        None => 0,
        Some(i) if i >= ncomp => {
            return Err(ImportError::NoSuchComponent {
                path: pb(),
                index: i,
                count: ncomp,
            });
        }
        Some(i) => i,
    };
    if ncomp > 1 {
        let c = sizes[index].1;
        mesh = mesh.select_faces(|f| comp[f] == c);
    }
    // Check, or repair.
    let report = check_mesh(&mesh, &CheckOptions::default());
    if !report.is_valid() {
        if !opts.repair {
            return Err(ImportError::Invalid {
                path: pb(),
                problems: report.problems,
                repaired: false,
            });
        }
        drop_bad_faces(&mut mesh, &mut repairs);
        let flipped = orient_consistently(&mut mesh);
        if flipped > 0 {
            repairs.push(format!("flipped {flipped} face(s) to a consistent winding"));
        }
        if signed_volume(&mesh) < 0.0 {
            mesh.flip();
            repairs.push("reversed every face (the surface pointed inwards)".into());
        }
        let again = check_mesh(&mesh, &CheckOptions::default());
        if !again.is_valid() {
            return Err(ImportError::Invalid {
                path: pb(),
                problems: again.problems,
                repaired: true,
            });
        }
    }

    // Long axis: PCA of the area-weighted face centroids.
    let mut area = 0.0;
    let mut mean = DVec3::ZERO;
    for f in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(f);
        let w = crate::mesh::triangle_area(a, b, c);
        area += w;
        mean += (a + b + c) / 3.0 * w;
    }
    mean /= area.max(1e-300);
    let mut cov = [[0.0; 3]; 3];
    for p in &mesh.positions {
        let d = *p - mean;
        let d = [d.x, d.y, d.z];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += d[i] * d[j];
            }
        }
    }
    let mut axis = principal_axis(cov);
    // Proximal end: the positive end of the axis's largest world component.
    let big = if axis.x.abs() >= axis.y.abs() && axis.x.abs() >= axis.z.abs() {
        axis.x
    } else if axis.y.abs() >= axis.z.abs() {
        axis.y
    } else {
        axis.z
    };
    if big > 0.0 {
        axis = -axis; // points distally
    }
    let proj: Vec<f64> = mesh
        .positions
        .iter()
        .map(|p| (*p - mean).dot(axis))
        .collect();
    let (s0, s1) = proj
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    let len_file = s1 - s0;

    // Units.
    let (unit, unit_source) = match opts.unit {
        Some(u) => (u, "declared".to_string()),
        None => {
            let u = if (50.0..=1000.0).contains(&len_file) {
                Unit::Mm
            } else if (5.0..50.0).contains(&len_file) {
                Unit::Cm
            } else if (0.05..=1.0).contains(&len_file) {
                Unit::M
            } else {
                return Err(ImportError::AbsurdSize {
                    path: pb(),
                    length: len_file,
                    unit: "file units".into(),
                    mm: len_file,
                });
            };
            (
                u,
                format!("inferred from the length ({len_file:.4} file units)"),
            )
        }
    };
    let scale = unit.to_mm();
    let length = len_file * scale;
    if !(50.0..=1000.0).contains(&length) {
        return Err(ImportError::AbsurdSize {
            path: pb(),
            length: len_file,
            unit: format!("{unit:?}").to_lowercase(),
            mm: length,
        });
    }
    for p in &mut mesh.positions {
        *p = (*p - mean) * scale;
    }
    let (s0, s1) = (s0 * scale, s1 * scale);

    // Kind and side.
    let tokens = name_tokens(path);
    let (kind, kind_source) = match opts.kind {
        Some(k) => (k, "declared".to_string()),
        None => detect_kind(path, &tokens, index, ncomp)?,
    };
    let (side, side_source) = match opts.side {
        Some(s) => (s, "declared".to_string()),
        None => {
            if tokens.iter().any(|t| t == "l" || t == "left") {
                (Side::Left, "file name".to_string())
            } else if tokens.iter().any(|t| t == "r" || t == "right") {
                (Side::Right, "file name".to_string())
            } else {
                (Side::Right, "assumed (not in the file name)".to_string())
            }
        }
    };

    // Centerline: quadratic fit of cross-section centroids over the middle of the bone.
    let perp0 = [DVec3::X, DVec3::Y, DVec3::Z]
        .into_iter()
        .min_by(|a, b| a.dot(axis).abs().total_cmp(&b.dot(axis).abs()))
        .unwrap();
    let e1 = (perp0 - axis * perp0.dot(axis)).normalize();
    let e2 = axis.cross(e1);
    let (mut xs, mut c1s, mut c2s) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=24 {
        let s = s0 + length * (0.2 + 0.6 * k as f64 / 24.0);
        let segs = slice(&mesh, axis * s, axis);
        let (mut w, mut acc) = (0.0, DVec3::ZERO);
        for sg in &segs {
            let l = sg[0].distance(sg[1]);
            w += l;
            acc += (sg[0] + sg[1]) * 0.5 * l;
        }
        if w > 0.0 {
            let c = acc / w;
            xs.push(s);
            c1s.push(c.dot(e1));
            c2s.push(c.dot(e2));
        }
    }
    if xs.len() < 5 {
        return Err(shaft_err(
            0.5 * length,
            "too few cross-sections to find the centerline".into(),
        ));
    }
    let (f1, f2) = (polyfit2(&xs, &c1s), polyfit2(&xs, &c2s));
    let ev = |f: [f64; 3], s: f64| f[0] + f[1] * s + f[2] * s * s;
    let pts: Vec<DVec3> = (0..=64)
        .map(|i| {
            let s = s0 + (s1 - s0) * i as f64 / 64.0;
            axis * s + e1 * ev(f1, s) + e2 * ev(f2, s)
        })
        .collect();
    let cl =
        Centerline::new(pts, e1).ok_or_else(|| shaft_err(0.0, "degenerate centerline".into()))?;
    let arc = cl.length();

    // Diaphysis, band and its ring count.
    let share = diaphysis_share(kind);
    let v_mid = 0.5 * arc;
    let diaphysis = [v_mid - 0.5 * share * arc, v_mid + 0.5 * share * arc];
    let margin = 0.06 * arc;
    let band = [
        (diaphysis[0] - margin).max(0.08 * arc),
        (diaphysis[1] + margin).min(0.92 * arc),
    ];
    let h = opts.edge_length_mm;
    if !(h.is_finite() && (0.1..=10.0).contains(&h)) {
        return Err(shaft_err(
            v_mid,
            format!("edge length {h} mm is outside 0.1..=10 mm"),
        ));
    }
    let ring_at = |v: f64, n: usize| -> Result<Vec<f64>, ImportError> {
        let (c, t, a, b) = cl.frame_at(v);
        let segs: Vec<[DVec2; 2]> = slice(&mesh, c, t)
            .into_iter()
            .map(|s| s.map(|p| DVec2::new((p - c).dot(a), (p - c).dot(b))))
            .collect();
        (0..n)
            .map(|j| {
                let phi = j as f64 / n as f64 * TAU;
                ray_hit(&segs, DVec2::new(phi.cos(), phi.sin())).ok_or_else(|| {
                    shaft_err(
                        v,
                        "a ray from the centerline does not meet the surface".into(),
                    )
                })
            })
            .collect()
    };
    let probe = ring_at(v_mid, 64)?;
    let r_mid = probe.iter().sum::<f64>() / 64.0;
    let n_seg = round_segments(TAU * r_mid / h).max(24);
    let hv = TAU * r_mid / n_seg as f64;
    // Plane offsets that avoid passing through a vertex.
    let clear_plane = |v: f64| {
        let mut v = v;
        for _ in 0..50 {
            let (c, t, _, _) = cl.frame_at(v);
            if mesh
                .positions
                .iter()
                .all(|p| ((*p - c).dot(t)).abs() > 1e-3)
            {
                break;
            }
            v += 0.0137;
        }
        v
    };
    // Cut planes: as far out as the band allows while the section stays star-shaped.
    let room = 0.025 * arc;
    let mut positions: Vec<DVec3> = mesh.positions.clone();
    let mut va = clear_plane(band[0]);
    let prox = loop {
        let (c, t, a, b) = cl.frame_at(va);
        match cut_part(&mesh, &mut positions, 0, c, t, -1.0, a, b) {
            Ok(cut) => break cut,
            Err(d) if va + 0.01 * arc > diaphysis[0] - room => return Err(shaft_err(va, d)),
            Err(_) => {
                positions.truncate(mesh.positions.len());
                va = clear_plane(va + 0.01 * arc);
            }
        }
    };
    let mut vb = clear_plane(band[1]);
    let dist = loop {
        let (c, t, a, b) = cl.frame_at(vb);
        match cut_part(&mesh, &mut positions, 0, c, t, 1.0, a, b) {
            Ok(cut) => break cut,
            Err(d) if vb - 0.01 * arc < diaphysis[1] + room => return Err(shaft_err(vb, d)),
            Err(_) => {
                vb = clear_plane(vb - 0.01 * arc);
            }
        }
    };
    let n_rings = (((vb - va) / hv).round() as usize).max(4);
    // Rings strictly between the cut planes.
    let mut grid: Vec<Vec<f64>> = Vec::with_capacity(n_rings - 1);
    let mut vs = Vec::with_capacity(n_rings - 1);
    for k in 1..n_rings {
        let v = va + (vb - va) * k as f64 / n_rings as f64;
        vs.push(v);
        grid.push(ring_at(v, n_seg)?);
    }
    // Smooth the facets away: the original edge length sets the kernel.
    let mut elen = 0.0;
    let mut ecount = 0;
    for t in &mesh.triangles {
        for k in 0..3 {
            elen += mesh.positions[t[k] as usize].distance(mesh.positions[t[(k + 1) % 3] as usize]);
            ecount += 1;
        }
    }
    let e0 = elen / ecount.max(1) as f64;
    let passes = (((e0 / hv).powi(2) * 0.5).round() as usize).min(400);
    for r in &mut grid {
        smooth_circular(r, passes);
    }
    let vpasses = passes.min(grid.len() / 4);
    for _ in 0..vpasses {
        let old = grid.clone();
        for i in 1..grid.len().saturating_sub(1) {
            for j in 0..n_seg {
                grid[i][j] = 0.25 * old[i - 1][j] + 0.5 * old[i][j] + 0.25 * old[i + 1][j];
            }
        }
    }

    // Stitch the cut ends to the swept band.
    let (ca, _, aa, ba) = cl.frame_at(va);
    let (cb, _, ab, bb) = cl.frame_at(vb);
    let rings: Vec<Ring> = vs
        .iter()
        .zip(&grid)
        .map(|(&v, r)| Ring {
            v,
            center: [0.0, 0.0],
            r: r.clone(),
        })
        .collect();
    let ring_base = positions.len() as u32;
    for r in &rings {
        positions.extend(ring_points(&cl, r));
    }
    let nn = n_seg as u32;
    let rid = |i: usize, j: usize| ring_base + i as u32 * nn + (j as u32 % nn);
    let mut tris: Vec<[u32; 3]> = Vec::new();
    tris.extend_from_slice(&prox.tris);
    tris.extend_from_slice(&dist.tris);
    for i in 0..rings.len() - 1 {
        for j in 0..n_seg {
            let (a, b, c, d) = (rid(i, j), rid(i, j + 1), rid(i + 1, j + 1), rid(i + 1, j));
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    let ang_of = |ids: &[u32], c: DVec3, a: DVec3, b: DVec3| -> Vec<f64> {
        ids.iter()
            .map(|&v| {
                let p = positions[v as usize] - c;
                p.dot(b).atan2(p.dot(a)).rem_euclid(TAU)
            })
            .collect()
    };
    let ring_ids = |i: usize| -> Vec<u32> { (0..n_seg).map(|j| rid(i, j)).collect() };
    let ring_angles: Vec<f64> = (0..n_seg).map(|j| j as f64 / n_seg as f64 * TAU).collect();
    let pa = ang_of(&prox.lp, ca, aa, ba);
    let pd = ang_of(&dist.lp, cb, ab, bb);
    let first = ring_ids(0);
    let last = ring_ids(rings.len() - 1);
    zip(&prox.lp, &pa, &first, &ring_angles, &mut tris);
    zip(&last, &ring_angles, &dist.lp, &pd, &mut tris);
    let mut outer = Mesh::new(positions, tris, Label::OuterCortex);
    outer.compact();
    let check = check_mesh(&outer, &CheckOptions::default());
    if !check.is_valid() {
        return Err(shaft_err(
            va,
            format!(
                "the remeshed outer shell is not a valid solid: {}",
                check
                    .problems
                    .iter()
                    .map(|p| p.to_string())
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        ));
    }

    // Canal over the diaphysis, from the ring grid.
    let outer_r = |v: f64, phi: f64| -> Option<f64> {
        if v < vs[0] || v > vs[vs.len() - 1] {
            return None;
        }
        let k = vs.partition_point(|x| *x < v).clamp(1, vs.len() - 1);
        let s = (v - vs[k - 1]) / (vs[k] - vs[k - 1]);
        let j = ((phi / TAU * n_seg as f64).round() as usize) % n_seg;
        Some(grid[k - 1][j] * (1.0 - s) + grid[k][j] * s)
    };
    let t_mid = reference_thickness(kind, r_mid).max(2.0 * opts.canal.min_wall_mm);
    // Trim the diaphysis where the shaft is too thin for a canal and a wall.
    let mean_r: Vec<f64> = grid
        .iter()
        .map(|r| r.iter().sum::<f64>() / n_seg as f64)
        .collect();
    let r_min = 3.0 * opts.canal.min_wall_mm;
    let mut diaphysis = diaphysis;
    for (v, ring) in vs.iter().zip(&grid) {
        let r = ring.iter().copied().fold(f64::MAX, f64::min);
        if r < r_min {
            if *v < v_mid {
                diaphysis[0] = diaphysis[0].max(*v + 0.02 * arc);
            } else {
                diaphysis[1] = diaphysis[1].min(*v - 0.02 * arc);
            }
        }
    }
    if diaphysis[1] - diaphysis[0] < 0.2 * arc {
        return Err(shaft_err(
            v_mid,
            format!(
                "the shaft is too thin for a canal (the centerline comes within {r_min:.1} mm of the surface over most of it)"
            ),
        ));
    }
    let ring_r = |v: f64| mean_r[vs.partition_point(|x| *x < v).min(vs.len() - 1)];
    let half = 0.5 * (diaphysis[1] - diaphysis[0]);
    let thickness = |v: f64, _phi: f64| {
        let s = ((v - v_mid) / half).clamp(-1.2, 1.2);
        (t_mid * (1.0 - 0.25 * s * s).max(0.5))
            .min(0.45 * ring_r(v))
            .max(2.0 * opts.canal.min_wall_mm)
    };
    let body = [diaphysis[0] - 0.01 * arc, diaphysis[1] + 0.01 * arc];
    let r_c = (r_mid - t_mid).max(1.0);
    let cap = (2.0 * r_c)
        .min(0.8 * (body[0] - vs[0]))
        .min(0.8 * (vs[vs.len() - 1] - body[1]))
        .max(1.0);
    let mut canal = build_canal(&cl, n_seg, body, cap, &outer_r, &thickness, &opts.canal)
        .map_err(|source| ImportError::Canal { path: pb(), source })?;
    {
        let idx = OuterIndex::new(&outer, WALL_SEARCH_MM);
        enforce_wall(&cl, &mut canal.mesh, &idx, 1.25 * opts.canal.min_wall_mm);
    }
    let outer_faces = outer.face_count();
    let mut bone_mesh = outer;
    bone_mesh.append(&canal.mesh);
    let (wall, at) = thinnest_wall(&bone_mesh, WALL_SEARCH_MM);
    if wall < opts.canal.min_wall_mm {
        let v = cl.locate(at, 0.0, arc).map(|a| a.v).unwrap_or(f64::NAN);
        return Err(ImportError::Canal {
            path: pb(),
            source: CanalError::WallTooThin {
                wall,
                v,
                min: opts.canal.min_wall_mm,
            },
        });
    }

    // Profile over the band (clamped beyond it).
    let mut profile = Vec::with_capacity(vs.len());
    for (i, &v) in vs.iter().enumerate() {
        let radius = grid[i].iter().sum::<f64>() / n_seg as f64;
        let thickness = if v >= body[0] && v <= body[1] {
            let k = canal
                .radius
                .partition_point(|x| x.0 < v)
                .min(canal.radius.len() - 1);
            (radius - canal.radius[k].1).max(0.0)
        } else {
            0.0
        };
        profile.push(ProfileSample {
            v,
            radius,
            thickness,
        });
    }
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("bone")
        .to_string();
    let id = if ncomp > 1 {
        format!("{stem}_c{index}")
    } else {
        stem
    };
    let source = path.display().to_string();
    let licence = licence_for(path);
    let report = ImportReport {
        path: pb(),
        faces_read: raw.face_count(),
        vertices_read: raw.vertex_count(),
        components: ncomp,
        component: index,
        unit,
        unit_source,
        kind_source,
        side_source,
        repairs,
        length_mm: length,
        faces: bone_mesh.face_count(),
        outer_faces,
        thinnest_wall_mm: wall,
        segments: n_seg,
    };
    let bone = Bone {
        mesh: bone_mesh,
        centerline: cl,
        profile,
        diaphysis,
        meta: BoneMeta {
            id,
            kind,
            side,
            sex: None,
            source,
            licence,
            params: vec![
                ("length".into(), length),
                ("midshaft_radius".into(), r_mid),
                ("midshaft_thickness".into(), t_mid),
                ("thinnest_wall".into(), wall),
                ("unit_scale".into(), scale),
                ("segments".into(), n_seg as f64),
            ],
        },
    };
    Ok((bone, report))
}

/// The licence of a shared mesh, from its file name (see `bones/README.md`); `unknown` otherwise.
fn licence_for(path: &Path) -> String {
    let name = path.file_name().and_then(|s| s.to_str()).unwrap_or("");
    if name.starts_with("opensim_") {
        "CC BY 3.0 (OpenSim model geometry; Delp et al. 2007, Rajagopal et al. 2016, Holzbaur et al. 2005)".into()
    } else if name.starts_with("llp26_") {
        "MPL-2.0 (LLP26 shape model, Auckland Bioengineering Institute)".into()
    } else {
        "unknown (see the file's source)".into()
    }
}
