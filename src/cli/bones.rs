//! `bonefrac bones …`: list, inspect, import and export bones.

use anyhow::{Context, Result, bail};
use bonefrac::bone::import::{ImportOptions, Unit, import_all, import_bone, parse_direction};
use bonefrac::bone::library::{Library, resolve, resolve_with_input};
use bonefrac::bone::picture::{bone_png, bone_svg};
use bonefrac::bone::{Bone, BoneKind, BoneSummary, Side, summarize_against};
use bonefrac::fsutil::write_atomic;
use bonefrac::mesh::check_solid;
use bonefrac::mesh::io::ply_bytes;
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
    /// Print a bone's dimensions, R and t at midshaft, diaphysis, triangle counts and checks;
    /// for an imported bone, how far its outer surface is from the input's (both ways).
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
        /// The proximal direction in the file's coordinates (+x, -y, +z, … or a,b,c), when the shape does not decide it.
        #[arg(long, allow_hyphen_values = true)]
        proximal: Option<String>,
        /// The anterior direction in the file's coordinates (+x, -y, … or a,b,c), when the shape does not decide it.
        #[arg(long, allow_hyphen_values = true)]
        anterior: Option<String>,
        /// The canal (endosteal surface) as a closed shell in this second file, same coordinates and unit.
        #[arg(long)]
        canal: Option<PathBuf>,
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

fn print_inspect(s: &BoneSummary) {
    let opt = |v: Option<String>| v.unwrap_or_else(|| "null".into());
    println!(
        "{} — {} (AO {}), side {}, sex {}",
        s.id,
        s.kind.name(),
        s.ao_segment,
        format!("{:?}", s.side).to_lowercase(),
        opt(s.sex.map(|x| format!("{x:?}").to_lowercase()))
    );
    println!("  source   {}", s.source);
    println!("  licence  {}", s.licence);
    if !s.params.is_empty() {
        let p: Vec<String> = s
            .params
            .iter()
            .map(|(k, v)| format!("{k} {v:.2}"))
            .collect();
        println!("  params   {}", p.join(", "));
    }
    let [bx, by, bz] = s.bounding_box_mm;
    println!(
        "  centerline {:.1} mm; bounding box {bx:.1} × {by:.1} × {bz:.1} mm",
        s.centerline_length_mm
    );
    let m = &s.midshaft;
    println!(
        "  midshaft v = {:.1} mm: R = {:.2} mm, t = {:.2} mm, AP {:.2} mm, ML {:.2} mm",
        m.v_mm, m.r_mm, m.t_mm, m.ap_diameter_mm, m.ml_diameter_mm
    );
    println!(
        "  diaphysis {:.1}..{:.1} mm",
        s.diaphysis_mm[0], s.diaphysis_mm[1]
    );
    let t = &s.triangles;
    println!(
        "  triangles {} (outer {}, canal {}), vertices {}",
        t.total, t.outer, t.canal, t.vertices
    );
    let c = &s.checks;
    println!(
        "  checks: solid {}, {} components, volume {:.0} mm³, thinnest wall {:.2} mm",
        c.solid, c.components, c.volume_mm3, c.thinnest_wall_mm
    );
    if let Some(f) = &s.surface {
        let line = |name: &str, d: &bonefrac::bone::DistanceStats| {
            println!(
                "    {name}: median {:.3} mm, mean {:.3}, p95 {:.3}, max {:.3} mm at v = {:.1} mm ({} points)",
                d.median_mm, d.mean_mm, d.p95_mm, d.max_mm, d.max_at_v_mm, d.samples
            )
        };
        println!(
            "  surface against the input (points {:.1} mm apart):",
            f.spacing_mm
        );
        line("bone → input", &f.built_to_input);
        line("input → bone", &f.input_to_built);
    }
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
            let (b, input) = resolve_with_input(&bone, &lib)?;
            let summary = summarize_against(&b, input.as_ref());
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print_inspect(&summary);
            }
            Ok(if summary.is_solid() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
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
            proximal,
            anterior,
            canal,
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
                .map(|s| {
                    Side::parse(&s).with_context(|| format!("--side {s}: expected left or right"))
                })
                .transpose()?;
            let direction = |flag: &str, v: Option<String>| {
                v.map(|d| {
                    parse_direction(&d).with_context(|| {
                        format!("--{flag} {d}: expected +x, -x, +y, -y, +z, -z or a,b,c")
                    })
                })
                .transpose()
            };
            o.proximal = direction("proximal", proximal)?;
            o.anterior = direction("anterior", anterior)?;
            o.canal_file = canal;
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
                    "{}: proximal end {}; anterior {}",
                    file.display(),
                    r.proximal_source,
                    r.anterior_source
                );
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
