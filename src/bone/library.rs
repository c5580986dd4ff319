//! The bone library: BONE specs and the listing in `configs/bones.toml`.
//!
//! A BONE is one of
//! - a procedural spec: a bone name with optional `:`-separated fields, e.g.
//!   `femur`, `tibia:female:left:seed=3`, `ulna:mean:tris=100000`. Fields:
//!   `male|female|m|f`, `left|right|l|r`, `seed=N`, `mean`, `tris=N` (target
//!   triangles), `edge=MM` (target edge length), and dimension overrides in mm
//!   `length=`, `ap=`, `ml=`, `breadth=`, `head=`, `thickness=`;
//! - a mesh file path (`.stl`, `.obj`, `.ply`) with optional fields:
//!   `bones/x.stl:component=1:unit=cm:kind=tibia:side=left:repair:edge=1.5:smoothing=0.25`,
//!   `:proximal=+z:anterior=-y` (directions in the file's coordinates),
//!   `:canal=inner.stl` (the canal from a second file, beside the first);
//! - a name listed in the library.

use super::import::{
    ImportError, ImportOptions, Unit, import_mesh, input_surface, parse_direction,
};
use super::procedural::{ProceduralError, ProceduralSpec, Resolution, procedural_bone};
use super::{Bone, BoneKind, Sex, Side};
use crate::mesh::Mesh;
use crate::mesh::io::{parse_mesh, read_mesh};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The embedded library listing (`configs/bones.toml`).
pub(crate) const EMBEDDED_LIBRARY: &str = include_str!("../../configs/bones.toml");

/// Why a BONE could not be resolved.
#[derive(Debug, thiserror::Error)]
pub enum BoneError {
    /// The spec does not parse.
    #[error("bone spec '{spec}': {detail}")]
    Spec {
        /// The spec as given.
        spec: String,
        /// What is wrong.
        detail: String,
    },
    /// Building a procedural bone failed.
    #[error("bone spec '{spec}'")]
    Procedural {
        /// The spec.
        spec: String,
        /// Why.
        source: ProceduralError,
    },
    /// Importing a mesh file failed.
    #[error(transparent)]
    Import(#[from] ImportError),
    /// The library file is unreadable or malformed.
    #[error("bone library {path}: {detail}")]
    Library {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// A parsed BONE.
#[derive(Clone, Debug, PartialEq)]
pub enum BoneSpec {
    /// A procedural bone.
    Procedural(ProceduralSpec),
    /// A mesh file with import options.
    File {
        /// The file.
        path: PathBuf,
        /// How to import it.
        options: ImportOptions,
    },
    /// A name to look up in the library.
    Named(String),
}

/// One library entry.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LibraryEntry {
    /// The name used as BONE.
    pub name: String,
    /// A procedural spec or a file spec (relative paths from the library's base folder).
    pub spec: String,
    /// A line for `bones list`.
    #[serde(default)]
    pub description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LibraryFile {
    #[serde(default)]
    bone: Vec<LibraryEntry>,
}

/// Where the relative mesh paths of a library's entries start.
#[derive(Clone, Debug, PartialEq)]
pub enum LibraryBase {
    /// A folder on the disk (a listing read from a file: the file's folder).
    Folder(PathBuf),
    /// The embedded listing: its `../bones/NAME` paths are the meshes embedded
    /// in the binary ([`super::embedded_mesh`]), whatever the current folder.
    Embedded,
}

/// A bone library: named entries and where their relative paths start.
#[derive(Clone, Debug, PartialEq)]
pub struct Library {
    /// The entries, in file order.
    pub entries: Vec<LibraryEntry>,
    /// Relative file paths in entries are taken from here.
    pub base: LibraryBase,
    /// Where the listing came from (a path or `<embedded configs/bones.toml>`).
    pub origin: String,
}

impl Library {
    /// Parse a listing; relative paths in it start at `base`.
    pub fn parse(text: &str, base: LibraryBase, origin: &str) -> Result<Library, BoneError> {
        let f: LibraryFile = toml::from_str(text).map_err(|e| BoneError::Library {
            path: origin.into(),
            detail: e.to_string(),
        })?;
        let mut seen = std::collections::HashSet::new();
        for e in &f.bone {
            if !seen.insert(e.name.clone()) {
                return Err(BoneError::Library {
                    path: origin.into(),
                    detail: format!("the name '{}' is listed twice", e.name),
                });
            }
            if BoneKind::parse(&e.name).is_some() {
                return Err(BoneError::Library {
                    path: origin.into(),
                    detail: format!("the name '{}' is a bone kind; choose another", e.name),
                });
            }
        }
        Ok(Library {
            entries: f.bone,
            base,
            origin: origin.to_string(),
        })
    }

    /// Read a listing from a file; relative paths start at the file's folder.
    pub fn load(path: &Path) -> Result<Library, BoneError> {
        let text = std::fs::read_to_string(path).map_err(|e| BoneError::Library {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        Library::parse(
            &text,
            LibraryBase::Folder(path.parent().unwrap_or(Path::new(".")).to_path_buf()),
            &path.display().to_string(),
        )
    }

    /// The embedded listing; its mesh files are the embedded `bones/` meshes.
    pub fn embedded() -> Library {
        Library::parse(
            EMBEDDED_LIBRARY,
            LibraryBase::Embedded,
            "<embedded configs/bones.toml>",
        )
        .expect("the embedded library parses (tested)")
    }

    /// The entry called `name`.
    pub fn get(&self, name: &str) -> Option<&LibraryEntry> {
        self.entries.iter().find(|e| e.name == name)
    }
}

fn is_mesh_path(s: &str) -> bool {
    let l = s.to_ascii_lowercase();
    l.ends_with(".stl") || l.ends_with(".obj") || l.ends_with(".ply")
}

/// Parse a BONE string.
pub fn parse_spec(spec: &str) -> Result<BoneSpec, BoneError> {
    let err = |detail: String| BoneError::Spec {
        spec: spec.to_string(),
        detail,
    };
    let s = spec.trim();
    if s.is_empty() {
        return Err(err("empty".into()));
    }
    // A file path: the longest prefix ending in a mesh extension.
    let parts: Vec<&str> = s.split(':').collect();
    for k in (1..=parts.len()).rev() {
        let head = parts[..k].join(":");
        // (a last part `canal=x.stl` is a field naming a mesh, not the path's end)
        if is_mesh_path(&head) && !(k > 1 && parts[k - 1].trim_start().starts_with("canal=")) {
            let mut o = ImportOptions::default();
            for f in &parts[k..] {
                let (key, val) = f
                    .split_once('=')
                    .map(|(a, b)| (a.trim(), Some(b.trim())))
                    .unwrap_or((f.trim(), None));
                let num = |v: Option<&str>| -> Result<f64, BoneError> {
                    v.and_then(|x| x.parse::<f64>().ok())
                        .ok_or_else(|| err(format!("field '{key}' needs a number")))
                };
                match key {
                    "component" => o.component = Some(num(val)? as usize),
                    "unit" => {
                        o.unit = Some(
                            val.and_then(Unit::parse)
                                .ok_or_else(|| err("unit must be m, cm or mm".into()))?,
                        )
                    }
                    "kind" => {
                        o.kind = Some(
                            val.and_then(BoneKind::parse)
                                .ok_or_else(|| err("kind must be a bone name".into()))?,
                        )
                    }
                    "side" => {
                        o.side = Some(
                            Side::parse(val.unwrap_or(""))
                                .ok_or_else(|| err("side must be left or right".into()))?,
                        )
                    }
                    flag if val.is_none() && Side::parse(flag).is_some() => {
                        o.side = Side::parse(flag)
                    }
                    "repair" => o.repair = true,
                    "edge" => o.edge_length_mm = num(val)?,
                    "smoothing" => o.max_smoothing_mm = num(val)?,
                    "canal" => {
                        o.canal_file = Some(PathBuf::from(
                            val.filter(|v| !v.is_empty())
                                .ok_or_else(|| err("canal needs a mesh file: canal=FILE".into()))?,
                        ))
                    }
                    "proximal" | "anterior" => {
                        let d = val.and_then(parse_direction).ok_or_else(|| {
                            err(format!(
                                "{key} must be a direction: +x, -x, +y, -y, +z, -z or a,b,c"
                            ))
                        })?;
                        if key == "proximal" {
                            o.proximal = Some(d);
                        } else {
                            o.anterior = Some(d);
                        }
                    }
                    _ => {
                        return Err(err(format!(
                            "unknown file field '{key}' (expected component=, unit=, kind=, side=, repair, edge=, smoothing=, proximal=, anterior=, canal=)"
                        )));
                    }
                }
            }
            return Ok(BoneSpec::File {
                path: PathBuf::from(head),
                options: o,
            });
        }
    }
    let Some(kind) = BoneKind::parse(parts[0]) else {
        if parts.len() == 1 && !s.contains('/') {
            return Ok(BoneSpec::Named(s.to_string()));
        }
        return Err(err(format!(
            "'{}' is not a bone (femur, tibia, fibula, humerus, radius, ulna), a mesh file or a library name",
            parts[0]
        )));
    };
    let mut p = ProceduralSpec::new(kind);
    for f in &parts[1..] {
        let f = f.trim();
        let (key, val) = f
            .split_once('=')
            .map(|(a, b)| (a.trim(), Some(b.trim())))
            .unwrap_or((f, None));
        let num = |v: Option<&str>| -> Result<f64, BoneError> {
            v.and_then(|x| x.parse::<f64>().ok())
                .ok_or_else(|| err(format!("field '{key}' needs a number")))
        };
        let flag = (val.is_none()).then_some(key);
        if let Some(sex) = flag.and_then(Sex::parse) {
            p.sex = sex;
            continue;
        }
        if let Some(side) = flag.and_then(Side::parse) {
            p.side = side;
            continue;
        }
        match key.to_ascii_lowercase().as_str() {
            "mean" => p.mean = true,
            "seed" => {
                p.seed = val
                    .and_then(|x| x.parse::<u64>().ok())
                    .ok_or_else(|| err("seed needs a whole number".into()))?
            }
            "sex" => {
                p.sex = Sex::parse(val.unwrap_or(""))
                    .ok_or_else(|| err("sex must be male or female".into()))?
            }
            "side" => {
                p.side = Side::parse(val.unwrap_or(""))
                    .ok_or_else(|| err("side must be left or right".into()))?
            }
            "tris" | "triangles" => p.resolution = Resolution::Triangles(num(val)? as usize),
            "edge" => p.resolution = Resolution::EdgeLength(num(val)?),
            "length" | "ap" | "ml" | "breadth" | "head" | "thickness" => {
                p.overrides.push((key.to_string(), num(val)?))
            }
            _ => return Err(err(format!("unknown field '{key}'"))),
        }
    }
    Ok(BoneSpec::Procedural(p))
}

/// Build the bone a BONE string stands for: procedural, imported, or from the library.
pub fn resolve(spec: &str, library: &Library) -> Result<Bone, BoneError> {
    Ok(resolve_depth(spec, library, 0, false)?.0)
}

/// Build the bone a BONE string stands for, with the embedded library: what
/// `[[bones]] spec` and `--bone` mean everywhere.
pub fn resolve_embedded(spec: &str) -> Result<Bone, BoneError> {
    resolve(spec, &Library::embedded())
}

/// [`resolve`], and for a bone imported from a mesh file the surface it was
/// imported from ([`super::input_surface`]: mm, in the bone's coordinates);
/// `None` for procedural bones.
pub fn resolve_with_input(
    spec: &str,
    library: &Library,
) -> Result<(Bone, Option<Mesh>), BoneError> {
    resolve_depth(spec, library, 0, true)
}

/// Import the mesh `raw` read from `path`, and with `want_input` its input surface.
fn import_raw(
    raw: &Mesh,
    path: &Path,
    options: &ImportOptions,
    want_input: bool,
) -> Result<(Bone, Option<Mesh>), BoneError> {
    let bone = import_mesh(raw, path, options)?.0;
    let input = if want_input {
        let scale = bone
            .meta
            .params
            .iter()
            .find(|(k, _)| k == "unit_scale")
            .map_or(1.0, |(_, v)| *v);
        Some(input_surface(raw, path, options, scale)?)
    } else {
        None
    };
    Ok((bone, input))
}

fn resolve_depth(
    spec: &str,
    library: &Library,
    depth: usize,
    want_input: bool,
) -> Result<(Bone, Option<Mesh>), BoneError> {
    match parse_spec(spec)? {
        BoneSpec::Procedural(p) => {
            procedural_bone(&p)
                .map(|b| (b, None))
                .map_err(|source| BoneError::Procedural {
                    spec: spec.to_string(),
                    source,
                })
        }
        BoneSpec::File { path, options } => {
            let file = |path: &Path| -> Result<(Bone, Option<Mesh>), BoneError> {
                let raw = read_mesh(path).map_err(ImportError::from)?;
                import_raw(&raw, path, &options, want_input)
            };
            if depth == 0 || path.is_absolute() {
                return file(&path);
            }
            match &library.base {
                LibraryBase::Folder(base) => file(&base.join(path)),
                LibraryBase::Embedded => {
                    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
                    let bytes =
                        super::embedded::embedded_mesh(name).ok_or_else(|| BoneError::Spec {
                            spec: spec.to_string(),
                            detail: format!(
                                "{} is not among the meshes embedded from bones/ ({})",
                                path.display(),
                                super::embedded::embedded_mesh_names()
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        })?;
                    let shown = Path::new("bones").join(name);
                    let raw = parse_mesh(bytes, &shown).map_err(ImportError::from)?;
                    import_raw(&raw, &shown, &options, want_input)
                }
            }
        }
        BoneSpec::Named(name) => {
            let Some(e) = library.get(&name) else {
                let known: Vec<&str> = library.entries.iter().map(|e| e.name.as_str()).collect();
                return Err(BoneError::Spec {
                    spec: spec.to_string(),
                    detail: format!(
                        "not a bone kind, mesh file or library name (library {}: {})",
                        library.origin,
                        known.join(", ")
                    ),
                });
            };
            if depth > 4 {
                return Err(BoneError::Spec {
                    spec: spec.to_string(),
                    detail: "library entries refer to each other in a loop".into(),
                });
            }
            let (mut b, input) = resolve_depth(&e.spec, library, depth + 1, want_input)?;
            b.meta.id = e.name.clone();
            Ok((b, input))
        }
    }
}
