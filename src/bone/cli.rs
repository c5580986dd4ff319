//! `bonefrac bones …`: list, inspect, import and export bones.

use super::import::{ImportOptions, Unit, import_all, import_bone};
use super::library::{Library, resolve};
use super::picture::{bone_png, bone_svg, plane_section};
use super::{Bone, BoneKind, Side, thinnest_wall};
use crate::fsutil::write_atomic;
use crate::mesh::io::ply_bytes;
use crate::mesh::{Label, check_solid};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The `bones` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum BonesCommand {
    /// List the library: its named bones and the procedural kinds.
    List {
        /// Library listing (TOML). Default: the embedded configs/bones.toml.
        #[arg(long)]
        library: Option<PathBuf>,
    },
    /// Print a bone's dimensions, R and t at midshaft, diaphysis, triangle counts and checks.
    Inspect {
        /// BONE: a library name, a procedural spec (`tibia:female:left:seed=3`) or a mesh file.
        bone: String,
        /// Library listing (TOML). Default: the embedded configs/bones.toml.
        #[arg(long)]
        library: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Import a mesh file (STL, OBJ, PLY) as a hollow bone and report what was done.
    Import {
        /// The mesh file.
        file: PathBuf,
        /// Unit of the file (m, cm, mm); inferred from the length when absent.
        #[arg(long)]
        unit: Option<String>,
        /// Which bone (detected from the file name when absent).
        #[arg(long)]
        kind: Option<String>,
        /// Body side (detected from the file name when absent).
        #[arg(long)]
        side: Option<String>,
        /// Component of a file with several (0 = the largest).
        #[arg(long)]
        component: Option<usize>,
        /// Import every component.
        #[arg(long)]
        split: bool,
        /// Fix what can be fixed (weld, drop degenerate and duplicate faces, reorient) and report it.
        #[arg(long)]
        repair: bool,
        /// Target edge length of the remeshed shaft, mm.
        #[arg(long, default_value_t = 1.5)]
        edge: f64,
        /// Write the hollow bone(s) here as PLY (with --split, `_cN` is added to the stem).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write the intact bone (both shells) as PLY, and a picture beside it.
    Export {
        /// BONE: a library name, a procedural spec or a mesh file.
        bone: String,
        /// The PLY file to write.
        #[arg(long)]
        out: PathBuf,
        /// The picture (.png or .svg). Default: the PLY path with .png.
        #[arg(long)]
        picture: Option<PathBuf>,
        /// Library listing (TOML). Default: the embedded configs/bones.toml.
        #[arg(long)]
        library: Option<PathBuf>,
    },
}

fn library(path: Option<&Path>) -> Result<Library> {
    Ok(match path {
        Some(p) => Library::load(p)?,
        None => Library::embedded(),
    })
}

/// Midshaft AP and ML extents of the outer shell in the normal plane, mm.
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

/// A summary of a bone for `inspect`.
pub fn inspect_json(bone: &Bone) -> serde_json::Value {
    let v = 0.5 * (bone.diaphysis[0] + bone.diaphysis[1]);
    let p = bone.profile_at(v);
    let (ap, ml) = midshaft_diameters(bone);
    let outer = bone
        .mesh
        .labels
        .iter()
        .filter(|l| **l == Label::OuterCortex)
        .count();
    let canal = bone
        .mesh
        .labels
        .iter()
        .filter(|l| **l == Label::Canal)
        .count();
    let check = check_solid(&bone.mesh);
    let (wall, _) = thinnest_wall(&bone.mesh, 2.0 * super::canal::WALL_SEARCH_MM);
    let (lo, hi) = bone.mesh.bounding_box().unwrap_or_default();
    serde_json::json!({
        "id": bone.meta.id,
        "kind": bone.meta.kind.name(),
        "ao_segment": bone.meta.kind.ao_segment(),
        "side": bone.meta.side,
        "sex": bone.meta.sex,
        "source": bone.meta.source,
        "licence": bone.meta.licence,
        "params": bone.meta.params.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "centerline_length_mm": bone.centerline.length(),
        "bounding_box_mm": [hi.x - lo.x, hi.y - lo.y, hi.z - lo.z],
        "midshaft": { "v_mm": v, "R_mm": p.radius, "t_mm": p.thickness, "ap_diameter_mm": ap, "ml_diameter_mm": ml },
        "diaphysis_mm": bone.diaphysis,
        "triangles": { "total": bone.mesh.face_count(), "outer": outer, "canal": canal, "vertices": bone.mesh.vertex_count() },
        "checks": {
            "solid": check.as_ref().map(|_| "ok".to_string()).unwrap_or_else(|e| e.to_string()),
            "volume_mm3": check.as_ref().map(|r| r.volume).unwrap_or(f64::NAN),
            "components": check.as_ref().map(|r| r.components).unwrap_or(0),
            "thinnest_wall_mm": wall,
        },
    })
}

fn print_inspect(j: &serde_json::Value) {
    let g = |p: &str| j.pointer(p).cloned().unwrap_or_default();
    let f = |p: &str| g(p).as_f64().unwrap_or(f64::NAN);
    println!(
        "{} — {} (AO {}), side {}, sex {}",
        g("/id").as_str().unwrap_or(""),
        g("/kind").as_str().unwrap_or(""),
        g("/ao_segment").as_str().unwrap_or(""),
        g("/side"),
        g("/sex")
    );
    println!("  source   {}", g("/source").as_str().unwrap_or(""));
    println!("  licence  {}", g("/licence").as_str().unwrap_or(""));
    if let Some(m) = g("/params").as_object() {
        let s: Vec<String> = m
            .iter()
            .map(|(k, v)| format!("{k} {:.2}", v.as_f64().unwrap_or(f64::NAN)))
            .collect();
        println!("  params   {}", s.join(", "));
    }
    println!(
        "  centerline {:.1} mm; bounding box {}",
        f("/centerline_length_mm"),
        g("/bounding_box_mm")
    );
    println!(
        "  midshaft v = {:.1} mm: R = {:.2} mm, t = {:.2} mm, AP {:.2} mm, ML {:.2} mm",
        f("/midshaft/v_mm"),
        f("/midshaft/R_mm"),
        f("/midshaft/t_mm"),
        f("/midshaft/ap_diameter_mm"),
        f("/midshaft/ml_diameter_mm")
    );
    println!(
        "  diaphysis {:.1}..{:.1} mm",
        f("/diaphysis_mm/0"),
        f("/diaphysis_mm/1")
    );
    println!(
        "  triangles {} (outer {}, canal {}), vertices {}",
        g("/triangles/total"),
        g("/triangles/outer"),
        g("/triangles/canal"),
        g("/triangles/vertices")
    );
    println!(
        "  checks: solid {}, {} components, volume {:.0} mm³, thinnest wall {:.2} mm",
        g("/checks/solid").as_str().unwrap_or(""),
        g("/checks/components"),
        f("/checks/volume_mm3"),
        f("/checks/thinnest_wall_mm")
    );
}

fn write_bone(bone: &Bone, out: &Path) -> Result<()> {
    let comments = vec![
        format!("bonefrac intact bone {}", bone.meta.id),
        format!("source {}", bone.meta.source),
        format!("licence {}", bone.meta.licence),
    ];
    write_atomic(out, &ply_bytes(&bone.mesh, &comments))
        .with_context(|| format!("writing {}", out.display()))
}

fn write_picture(bone: &Bone, path: &Path) -> Result<()> {
    let bytes = match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("svg") => bone_svg(bone).into_bytes(),
        Some("png") => bone_png(bone),
        _ => bail!("{}: the picture must be .png or .svg", path.display()),
    };
    write_atomic(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

/// Run a `bones` subcommand.
pub fn run(cmd: BonesCommand) -> Result<ExitCode> {
    match cmd {
        BonesCommand::List { library: lib } => {
            let lib = library(lib.as_deref())?;
            println!(
                "procedural: {} (e.g. `tibia:female:left:seed=3`, `femur:mean:tris=200000`)",
                BoneKind::ALL.map(|k| k.name()).join(", ")
            );
            println!("library {}:", lib.origin);
            for e in &lib.entries {
                println!("  {:<24} {:<60} {}", e.name, e.spec, e.description);
            }
            Ok(ExitCode::SUCCESS)
        }
        BonesCommand::Inspect {
            bone,
            library: lib,
            json,
        } => {
            let lib = library(lib.as_deref())?;
            let b = resolve(&bone, &lib)?;
            let j = inspect_json(&b);
            if json {
                println!("{}", serde_json::to_string_pretty(&j)?);
            } else {
                print_inspect(&j);
            }
            Ok(
                if j.pointer("/checks/solid").and_then(|s| s.as_str()) == Some("ok") {
                    ExitCode::SUCCESS
                } else {
                    ExitCode::from(1)
                },
            )
        }
        BonesCommand::Import {
            file,
            unit,
            kind,
            side,
            component,
            split,
            repair,
            edge,
            out,
        } => {
            let mut o = ImportOptions::default();
            o.unit = unit
                .map(|u| {
                    Unit::parse(&u).with_context(|| format!("--unit {u}: expected m, cm or mm"))
                })
                .transpose()?;
            o.kind = kind
                .map(|k| {
                    BoneKind::parse(&k).with_context(|| format!("--kind {k}: not a bone name"))
                })
                .transpose()?;
            o.side = side
                .map(|s| match s.to_ascii_lowercase().as_str() {
                    "left" | "l" => Ok(Side::Left),
                    "right" | "r" => Ok(Side::Right),
                    _ => Err(anyhow::anyhow!("--side {s}: expected left or right")),
                })
                .transpose()?;
            o.component = component;
            o.repair = repair;
            o.edge_length_mm = edge;
            let results = if split {
                import_all(&file, &o)?
            } else {
                vec![import_bone(&file, &o)?]
            };
            let many = results.len() > 1;
            for (b, r) in &results {
                println!("{}", serde_json::to_string_pretty(r)?);
                for rep in &r.repairs {
                    eprintln!("{}: repair: {rep}", file.display());
                }
                eprintln!(
                    "{}: {} {:?}, {:.1} mm ({}; unit {}), {} → {} faces, thinnest wall {:.2} mm",
                    file.display(),
                    b.meta.kind.name(),
                    b.meta.side,
                    r.length_mm,
                    r.side_source,
                    r.unit_source,
                    r.faces_read,
                    r.faces,
                    r.thinnest_wall_mm
                );
                if let Some(out) = &out {
                    let path = if many {
                        let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("bone");
                        out.with_file_name(format!("{stem}_c{}.ply", r.component))
                    } else {
                        out.clone()
                    };
                    write_bone(b, &path)?;
                    eprintln!("wrote {}", path.display());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        BonesCommand::Export {
            bone,
            out,
            picture,
            library: lib,
        } => {
            let lib = library(lib.as_deref())?;
            let b = resolve(&bone, &lib)?;
            check_solid(&b.mesh)
                .with_context(|| format!("{}: the bone failed the mesh checks", b.meta.id))?;
            write_bone(&b, &out)?;
            let pic = picture.unwrap_or_else(|| out.with_extension("png"));
            write_picture(&b, &pic)?;
            eprintln!(
                "wrote {} ({} faces) and {}",
                out.display(),
                b.mesh.face_count(),
                pic.display()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
