//! Import of real bone meshes (STL, OBJ, PLY; m, cm or mm) as hollow bones.
//!
//! Steps: read → weld → pick a component → check (or `repair`) → units →
//! long axis (PCA) and centerline (smoothed centroids of cross-sections) →
//! the shape measured (`anatomy`): the kind when the name does not say it,
//! the anatomical frame (proximal end, anterior = φ = 0) →
//! the shaft is remeshed as a swept tube (rays from the centerline to the
//! original surface in each normal plane, smoothed so coarse facets become
//! round) between two cut planes, and stitched to the original ends → the
//! canal is synthesised inside the diaphysis from a thickness profile and
//! checked against the outer shell.
//!
//! Each step is a function of its own, in the submodule named for it:
//! `weld` (weld, pick a component), `repair` (check or repair), `axis`
//! (long axis, centerline), `shaft` (the swept shaft, with `ends` for
//! the cut ends) and `hollow` (canal, profile); `import_mesh` runs them
//! in order.

mod anatomy;
mod axis;
mod ends;
mod hollow;
mod layers;
mod rays;
mod repair;
mod shaft;
mod slicer;
mod weld;

use super::canal::CanalError;
use super::canal::CanalOptions;
use super::{Bone, BoneKind, BoneMeta, Side};
use crate::mesh::io::{MeshIoError, parse_mesh, read_mesh};
use crate::mesh::{CheckOptions, Mesh, Problem, check_connected_mesh, connected_components};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A direction in a file's coordinates: `+x`, `-y`, `z` (= `+z`), or three
/// numbers `a,b,c` (made unit); `None` for anything else or a zero vector.
pub fn parse_direction(s: &str) -> Option<glam::DVec3> {
    let t = s.trim().to_ascii_lowercase();
    let (sign, name) = match t.strip_prefix('-') {
        Some(r) => (-1.0, r),
        None => (1.0, t.strip_prefix('+').unwrap_or(&t)),
    };
    let d = match name {
        "x" => glam::DVec3::X,
        "y" => glam::DVec3::Y,
        "z" => glam::DVec3::Z,
        _ => {
            let v: Vec<f64> = t
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .ok()?;
            if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                return None;
            }
            return glam::DVec3::new(v[0], v[1], v[2]).try_normalize();
        }
    };
    Some(d * sign)
}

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
    /// Largest radial move of a shaft sample by the smoothing that rounds
    /// a coarse mesh's facets, mm: the remeshed surface stays this close to
    /// the input's. Default value: 0.08.
    pub max_smoothing_mm: f64,
    /// Vertices closer than this fraction of the bounding-box diagonal are welded. Unitless. Default value: 1e-7.
    pub weld_fraction: f64,
    /// Canal options (minimum wall). Default value: `CanalOptions::default()`.
    pub canal: CanalOptions,
    /// The proximal direction in the file's coordinates (unit; `:proximal=+z`),
    /// when the shape does not decide it or is to be overridden. Default value: None.
    pub proximal: Option<glam::DVec3>,
    /// The anterior direction in the file's coordinates (unit; `:anterior=+y`),
    /// when the shape does not decide it or is to be overridden. Default value: None.
    pub anterior: Option<glam::DVec3>,
    /// The canal (endosteal surface) as a closed shell in a second file, in
    /// the same coordinates and unit (`:canal=FILE`; relative to the bone
    /// file's folder). Default value: None.
    pub canal_file: Option<PathBuf>,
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
            max_smoothing_mm: 0.08,
            weld_fraction: 1e-7,
            canal: CanalOptions::default(),
            proximal: None,
            anterior: None,
            canal_file: None,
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
    /// Where the canal came from: `the file's inner shell` (a two-layer
    /// file: its second shell lies inside the first) or `synthesised`.
    pub canal: String,
    /// The unit and whether it was declared or inferred.
    pub unit: Unit,
    /// `declared` or `inferred from the length …`.
    pub unit_source: String,
    /// Where the bone kind came from.
    pub kind_source: String,
    /// Where the side came from.
    pub side_source: String,
    /// How the proximal end was decided (`shape: …`, `declared`).
    pub proximal_source: String,
    /// How the anterior direction (φ = 0) was decided.
    pub anterior_source: String,
    /// The shape's measures the kind and the frame were decided from.
    pub shape: anatomy::ShapeReport,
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
    /// One closed shell with tunnels: a canal that opens through the ends.
    #[error(
        "{path}: the surface has {genus} tunnel(s) through it (genus {genus}), as a segmentation whose canal opens into the ends gives; bonefrac takes the canal as a closed second shell inside the outer one (close the canal in the segmentation), or a bone without one"
    )]
    Tunnel {
        /// The file.
        path: PathBuf,
        /// The genus of the surface.
        genus: usize,
    },
    /// The bone kind could not be detected.
    #[error(
        "{path}: cannot tell which bone this is: the file name names none and the shape does not decide ({detail}); declare it (kind=femur, tibia, fibula, humerus, radius or ulna)"
    )]
    UnknownKind {
        /// The file.
        path: PathBuf,
        /// What the shape said.
        detail: String,
    },
    /// The anatomical frame could not be decided, or a declared direction is unusable.
    #[error("{path}: anatomical frame: {detail}")]
    Frame {
        /// The file.
        path: PathBuf,
        /// Why.
        detail: String,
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
    #[error("{path}: canal")]
    Canal {
        /// The file.
        path: PathBuf,
        /// Why.
        source: CanalError,
    },
}

/// Words of a file stem, lower case: split at non-alphanumerics, between
/// letters and digits, and where a lower-case letter meets an upper-case one
/// (`LeftFemur02` → `left`, `femur`, `02`).
fn name_tokens(path: &Path) -> Vec<String> {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut prev: Option<char> = None;
    for c in stem.chars() {
        let split = match prev {
            None => false,
            Some(p) => {
                !c.is_ascii_alphanumeric()
                    || (p.is_ascii_alphabetic() != c.is_ascii_alphabetic())
                    || (p.is_ascii_lowercase() && c.is_ascii_uppercase())
            }
        };
        if split && !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
        if c.is_ascii_alphanumeric() {
            cur.push(c.to_ascii_lowercase());
        }
        prev = Some(c);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The bone a word of a file name names: the bone's name, its adjective or
/// its usual abbreviation (`femur`, `femoral`, `fem`; `tib`, `fib`, `hum`,
/// `rad`, `uln`, …), or a word that starts or ends with a bone's name
/// (`rightfemur`, `femurl`).
pub(crate) fn kind_from_word(w: &str) -> Option<BoneKind> {
    let k = match w {
        "femur" | "femora" | "femoral" | "fem" => BoneKind::Femur,
        "tibia" | "tibiae" | "tibial" | "tib" => BoneKind::Tibia,
        "fibula" | "fibulae" | "fibular" | "fib" => BoneKind::Fibula,
        "humerus" | "humeri" | "humeral" | "hum" => BoneKind::Humerus,
        "radius" | "radii" | "radial" | "rad" => BoneKind::Radius,
        "ulna" | "ulnae" | "ulnar" | "uln" => BoneKind::Ulna,
        _ => {
            return BoneKind::ALL.into_iter().find(|k| {
                w.len() > k.name().len() && (w.starts_with(k.name()) || w.ends_with(k.name()))
            });
        }
    };
    Some(k)
}

/// The bone kind from the file name's words; with several named, the
/// component's position among them when their count matches the components.
/// `None` when the name names no bone.
fn kind_from_name(tokens: &[String], component: usize, ncomp: usize) -> Option<(BoneKind, String)> {
    let mut named: Vec<BoneKind> = Vec::new();
    for k in tokens.iter().filter_map(|t| kind_from_word(t)) {
        if !named.contains(&k) {
            named.push(k);
        }
    }
    match named.len() {
        0 => None,
        1 => Some((named[0], "file name".into())),
        _ if ncomp == named.len() && component < named.len() => Some((
            named[component],
            format!(
                "file name, component {component} of {:?} by size",
                named.iter().map(|k| k.name()).collect::<Vec<_>>()
            ),
        )),
        _ => Some((named[0], "file name (first bone named)".into())),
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

/// The surface a bone was imported from: the outer shell of `raw` (the
/// component `opts` picks, the outer one of a two-layer file), welded as the
/// import welds it, scaled by `unit_scale` (mm per file unit: the bone's
/// `unit_scale` parameter) and so in the bone's coordinates.
pub fn input_surface(
    raw: &Mesh,
    path: &Path,
    opts: &ImportOptions,
    unit_scale: f64,
) -> Result<Mesh, ImportError> {
    let mut repairs = Vec::new();
    let welded = weld::weld_step(raw, path, opts, &mut repairs)?;
    let welded = match opts.component {
        None => layers::split_layers(&welded).map_or(welded, |(outer, _)| outer),
        Some(_) => welded,
    };
    let mut mesh = weld::pick_component(welded, path, opts.component, None)?.mesh;
    for p in &mut mesh.positions {
        *p *= unit_scale;
    }
    Ok(mesh)
}

/// Import every component of a mesh file (largest first) as hollow bones.
pub fn import_all(
    path: &Path,
    opts: &ImportOptions,
) -> Result<Vec<(Bone, ImportReport)>, ImportError> {
    let raw = read_mesh(path)?;
    let (welded, _, _) = weld::weld(&raw, weld::weld_tolerance(&raw, opts.weld_fraction));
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
///
/// The steps: weld and pick the component (`weld::weld_step`,
/// `weld::pick_component`), check or repair (`repair::check_or_repair`),
/// long axis and units (`axis::long_axis`, `choose_unit`; the mesh is
/// then centred and in mm), kind and side from the options or the file name,
/// centerline (`axis::fit_centerline`), the remeshed shaft
/// (`shaft::remesh_shaft`), the canal (`hollow::hollow_out`) and the
/// profile (`hollow::profile`).
pub fn import_mesh(
    raw: &Mesh,
    path: &Path,
    opts: &ImportOptions,
) -> Result<(Bone, ImportReport), ImportError> {
    let mut repairs = Vec::new();
    let welded = weld::weld_step(raw, path, opts, &mut repairs)?;
    // Two nested shells: the outer one and its canal (unless a component is
    // chosen), or the canal from its own file.
    // (the components found once: a split's outer shell is one)
    // (with no choice to make, the long axis of the whole welded mesh beside
    // its components: it is the picked mesh's when the mesh is one shell)
    let (welded, canal, comps, long_early) = match (&opts.canal_file, opts.component) {
        (Some(file), _) => (
            welded,
            Some(read_canal(path, file, opts, &mut repairs)?),
            None,
            None,
        ),
        (None, None) => {
            let (comps, long_whole) = rayon::join(
                || connected_components(&welded),
                || axis::long_axis(&welded),
            );
            match layers::split_layers_given(&welded, &comps) {
                Some((outer, canal)) => {
                    let one = (vec![0; outer.face_count()], 1);
                    (outer, Some(canal), Some(one), None)
                }
                None => {
                    let long = (comps.1 == 1).then_some(long_whole);
                    (welded, None, Some(comps), long)
                }
            }
        }
        (None, Some(_)) => (welded, None, None, None),
    };
    let weld::Picked {
        mut mesh,
        index,
        ncomp,
    } = weld::pick_component(welded, path, opts.component, comps)?;
    // The check of the component beside the first steps, which only read
    // it (rayon::join): its long axis and unit, the mesh centred and in mm,
    // the slicer, the centerline and the shape. They are done again after
    // a repair, and not at all (until after the check) on unsound buffers
    // or an absurd size.
    let long = long_early.unwrap_or_else(|| axis::long_axis(&mesh));
    let units = choose_unit(path, opts.unit, long.s1 - long.s0);
    let spec_mm = match (&units, mesh.validate_buffers()) {
        (Ok(u), Ok(())) => Some(centred_mm(&mesh, long.mean, u.unit.to_mm())),
        _ => None,
    };
    let (report, spec_early) = match (&spec_mm, &units) {
        (Some(m), Ok(u)) => {
            let (report, early) = rayon::join(
                || check_connected_mesh(&mesh, &CheckOptions::default()),
                || first_steps(m, &long, u, path),
            );
            (Some(report), Some(early))
        }
        _ => (None, None),
    };
    let repaired = repair::check_or_repair(&mut mesh, path, opts.repair, &mut repairs, report)?;
    let genus = genus(&mesh);
    if genus > 0 {
        return Err(ImportError::Tunnel {
            path: path.to_path_buf(),
            genus,
        });
    }
    // The canal checked as a solid on its own (pointing out of itself), then into the cavity.
    let mut canal = match canal {
        Some(mut c) => {
            if crate::mesh::signed_volume(&c) < 0.0 {
                c.flip();
            } else {
                repairs.push("reversed the canal's faces (they pointed out of the canal; a canal's point into it)".into());
            }
            repair::check_or_repair(&mut c, path, opts.repair, &mut repairs, None)?;
            c.flip();
            for l in &mut c.labels {
                *l = crate::mesh::Label::Canal;
            }
            Some(c)
        }
        None => None,
    };
    let file_components = if canal.is_some() { 2 } else { ncomp };

    // After a repair (or when they did not run) the first steps on the
    // mesh as it is now.
    let (long, units, again_mm) = match (repaired, spec_mm.is_some(), units) {
        (false, true, Ok(units)) => (long, units, None),
        _ => {
            let long = axis::long_axis(&mesh);
            let units = choose_unit(path, opts.unit, long.s1 - long.s0)?;
            let m = centred_mm(&mesh, long.mean, units.unit.to_mm());
            (long, units, Some(m))
        }
    };
    drop(mesh);
    let scale = units.unit.to_mm();
    if let Some(c) = &mut canal {
        for p in &mut c.positions {
            *p = (*p - long.mean) * scale;
        }
    }
    let (slicer, cl, shape) = match (&again_mm, spec_early) {
        (None, Some(early)) => early,
        _ => first_steps(
            again_mm.as_ref().or(spec_mm.as_ref()).unwrap(),
            &long,
            &units,
            path,
        ),
    };
    let cl = cl?;
    let shape = shape.expect("measured with its centerline");

    // Kind and side: declared, else from the file name, else from the shape.
    let tokens = name_tokens(path);
    let (kind, kind_source) = match opts.kind {
        Some(k) => (k, "declared".to_string()),
        None => match kind_from_name(&tokens, index, ncomp) {
            Some(k) => k,
            None => anatomy::recognise_kind(&shape).map_err(|detail| ImportError::UnknownKind {
                path: path.to_path_buf(),
                detail,
            })?,
        },
    };
    let (mut side, mut side_source) = detect_side(opts.side, &tokens);
    // The anatomical frame: which end is proximal, which way is anterior.
    let orientation =
        anatomy::orient(&shape, kind, side, opts.proximal, opts.anterior).map_err(|detail| {
            ImportError::Frame {
                path: path.to_path_buf(),
                detail,
            }
        })?;
    // A side the name does not give, from the shape where it can say; a
    // name the shape contradicts keeps its side, and the report says so.
    if opts.side.is_none()
        && let Some((s, why)) = anatomy::side_from_shape(&shape, kind, &orientation)
    {
        if side_source.starts_with("assumed") {
            side = s;
            side_source = why;
        } else if s != side {
            side_source = format!(
                "{side_source}, but the {why} says {}: check the file or declare :side=",
                format!("{s:?}").to_lowercase()
            );
        }
    }
    let cl = orientation
        .centerline(&cl)
        .ok_or_else(|| shaft_error(path, 0.0, "degenerate centerline".into()))?;
    let shaft = shaft::remesh_shaft(
        &slicer,
        &cl,
        kind,
        opts.edge_length_mm,
        opts.max_smoothing_mm,
        path,
    )?;
    // The slicer and the centred copy of the input it reads are done with:
    // freed before the canal is built (the import's peak of memory).
    drop(slicer);
    drop((spec_mm, again_mm));
    let canal_source = match (&canal, &opts.canal_file) {
        (Some(_), Some(f)) => format!("the canal file {}", canal_path(path, f).display()),
        (Some(_), None) => "the file's inner shell".to_string(),
        (None, _) => "synthesised".to_string(),
    };
    let hollow = match canal {
        Some(c) => layers::keep_canal(shaft, c, &cl, long.axis, &opts.canal, path)?,
        None => hollow::hollow_out(shaft, &cl, kind, &opts.canal, path)?,
    };
    let profile = hollow::profile(&hollow);
    let n_seg = hollow.rings.n_seg;
    let report = ImportReport {
        path: path.to_path_buf(),
        faces_read: raw.face_count(),
        vertices_read: raw.vertex_count(),
        components: file_components,
        component: index,
        canal: canal_source,
        unit: units.unit,
        unit_source: units.source,
        kind_source,
        side_source,
        proximal_source: orientation.proximal_source.clone(),
        anterior_source: orientation.anterior_source.clone(),
        shape: shape.report(orientation.flip),
        repairs,
        length_mm: units.length,
        faces: hollow.mesh.face_count(),
        outer_faces: hollow.outer_faces,
        thinnest_wall_mm: hollow.wall,
        segments: n_seg,
    };
    // Back to the file's frame (in mm): the import ran centred on the
    // centroid; a translation leaves arc lengths, tangents and frames as
    // they are.
    let offset = long.mean * scale;
    let mut mesh = hollow.mesh;
    for p in &mut mesh.positions {
        *p += offset;
    }
    let mut cl = cl;
    for p in &mut cl.points {
        *p += offset;
    }
    let frame = canonical_frame(&cl, offset);
    let bone = Bone {
        mesh,
        centerline: cl,
        profile,
        diaphysis: hollow.diaphysis,
        meta: BoneMeta {
            id: bone_id(path, index, ncomp),
            kind,
            side,
            sex: None,
            source: path.display().to_string(),
            licence: licence_for(path),
            params: vec![
                ("length".into(), units.length),
                ("midshaft_radius".into(), hollow.r_mid),
                ("midshaft_thickness".into(), hollow.t_mid),
                ("thinnest_wall".into(), hollow.wall),
                ("unit_scale".into(), scale),
                ("segments".into(), n_seg as f64),
            ],
            frame,
        },
    };
    Ok((bone, report))
}

/// The mesh `mesh` centred on `mean` (file units) and scaled by `scale`
/// (mm per file unit), as the import continues with it.
fn centred_mm(mesh: &Mesh, mean: glam::DVec3, scale: f64) -> Mesh {
    let mut m = mesh.clone();
    for p in &mut m.positions {
        *p = (*p - mean) * scale;
    }
    m
}

/// The first steps on the centred mesh `mesh` (mm) along the `long` axis
/// (its ends in file units, as `units` scales them): the slicer, the
/// centerline (or why it cannot be fitted) and the shape measured around it.
fn first_steps<'m>(
    mesh: &'m Mesh,
    long: &axis::LongAxis,
    units: &Units,
    path: &Path,
) -> (
    slicer::Slicer<'m>,
    Result<super::Centerline, ImportError>,
    Option<anatomy::Shape>,
) {
    let scale = units.unit.to_mm();
    let (s0, s1) = (long.s0 * scale, long.s1 * scale);
    let slicer = slicer::Slicer::new(mesh, long.axis);
    let cl = axis::fit_centerline(&slicer, long.axis, [s0, s1], units.length, path);
    let shape = cl
        .as_ref()
        .ok()
        .map(|cl| anatomy::measure(mesh, cl, long.axis, [s0, s1]));
    (slicer, cl, shape)
}

/// Where `:canal=FILE` points: `file` itself when absolute, else in the folder of the bone file `path`.
pub fn canal_path(path: &Path, file: &Path) -> PathBuf {
    if file.is_absolute() {
        file.to_path_buf()
    } else {
        path.parent().unwrap_or(Path::new("")).join(file)
    }
}

/// The canal of the bone file `path` from its own `file` (`:canal=`): read,
/// welded as the bone is, one closed shell (else an error naming that file).
fn read_canal(
    path: &Path,
    file: &Path,
    opts: &ImportOptions,
    repairs: &mut Vec<String>,
) -> Result<Mesh, ImportError> {
    let cpath = canal_path(path, file);
    let raw = read_mesh(&cpath)?;
    let welded = weld::weld_step(&raw, &cpath, opts, repairs)?;
    Ok(weld::pick_component(welded, &cpath, None, None)?.mesh)
}

/// The genus of a closed, edge-manifold, connected mesh: (2 − χ) / 2 with
/// χ = V − E + F.
fn genus(mesh: &Mesh) -> usize {
    let mut used = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let v = used.iter().filter(|u| **u).count() as i64;
    let f = mesh.triangles.len() as i64;
    let chi = v - 3 * f / 2 + f;
    ((2 - chi) / 2).max(0) as usize
}

/// The canonical frame of an imported bone in its file's frame (see
/// [`BoneMeta::frame`]): origin `origin` (the area centroid, mm), +z towards
/// the proximal end of `cl`, +y its φ = 0 direction there.
fn canonical_frame(cl: &super::Centerline, origin: glam::DVec3) -> [[f64; 4]; 4] {
    let z = (cl.points[0] - cl.points[cl.points.len() - 1]).normalize();
    let a = cl.anterior[0];
    let y = (a - z * a.dot(z)).normalize();
    let x = y.cross(z);
    [
        [x.x, y.x, z.x, origin.x],
        [x.y, y.y, z.y, origin.y],
        [x.z, y.z, z.z, origin.z],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// The `ImportError::Shaft` of the file at `path`: what is wrong at arc length `v`, mm.
fn shaft_error(path: &Path, v: f64, detail: String) -> ImportError {
    ImportError::Shaft {
        path: path.to_path_buf(),
        v,
        detail,
    }
}

/// The unit of a file and where it came from.
struct Units {
    unit: Unit,
    /// `declared` or `inferred from the length …`.
    source: String,
    /// The length along the long axis, mm.
    length: f64,
}

/// The unit: `declared`, or inferred from the length along the long axis
/// `len_file` (file units: 50–1000 is mm, 5–50 cm, 0.05–1 m); an error when
/// the length in mm is not 50–1000 mm.
fn choose_unit(path: &Path, declared: Option<Unit>, len_file: f64) -> Result<Units, ImportError> {
    let (unit, source) = match declared {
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
                    path: path.to_path_buf(),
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
    let length = len_file * unit.to_mm();
    if !(50.0..=1000.0).contains(&length) {
        return Err(ImportError::AbsurdSize {
            path: path.to_path_buf(),
            length: len_file,
            unit: format!("{unit:?}").to_lowercase(),
            mm: length,
        });
    }
    Ok(Units {
        unit,
        source,
        length,
    })
}

/// The body side: `declared`, else from the file name's words (`l`, `left`,
/// `r`, `right`), else right; with where it came from.
fn detect_side(declared: Option<Side>, tokens: &[String]) -> (Side, String) {
    match declared {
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
    }
}

/// The bone id: the file stem, with `_c{index}` when the file has several components.
fn bone_id(path: &Path, index: usize, ncomp: usize) -> String {
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("bone")
        .to_string();
    if ncomp > 1 {
        format!("{stem}_c{index}")
    } else {
        stem
    }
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
