//! Foundation tests: mesh I/O round trips, mesh checks against broken
//! meshes, the A3 fracture's invariants over many seeds, the quickstart run,
//! and bad input from the command line.

use bonefrac::config::{Config, EMBEDDED_DEFAULT};
use bonefrac::fixtures::{ShaftParams, shaft_bone};
use bonefrac::fixtures::{TransverseParams, sample_transverse};
use bonefrac::fracture::{FractureOptions, Placement, fracture};
use bonefrac::mesh::io::{Format, read_mesh, read_mesh_bytes, write_mesh};
use bonefrac::mesh::{CheckOptions, Label, Mesh, Problem, check_mesh, check_solid, signed_volume};
use glam::DVec3;
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::process::Command;

fn shared_bones() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bones")
}

/// A closed, outward tetrahedron.
fn tetra() -> Mesh {
    let p = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(10.0, 0.0, 0.0),
        DVec3::new(0.0, 10.0, 0.0),
        DVec3::new(0.0, 0.0, 10.0),
    ];
    Mesh::new(
        p,
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        Label::OuterCortex,
    )
}

fn small_bone() -> bonefrac::bone::Bone {
    shaft_bone(&ShaftParams {
        target_triangles: 20_000,
        ..ShaftParams::default()
    })
    .unwrap()
}

fn kinds(problems: &[Problem]) -> Vec<&'static str> {
    problems
        .iter()
        .map(|p| match p {
            Problem::BadBuffers { .. } => "bad_buffers",
            Problem::Empty => "empty",
            Problem::OpenEdges { .. } => "open",
            Problem::NonManifoldEdges { .. } => "non_manifold",
            Problem::InconsistentWinding { .. } => "winding",
            Problem::DegenerateFaces { .. } => "degenerate",
            Problem::CoincidentVertices { .. } => "coincident",
            Problem::DuplicateFaces { .. } => "duplicate",
            Problem::InwardOrientation { .. } => "inward",
        })
        .collect()
}

#[test]
fn round_trip_every_format_keeps_geometry_and_labels() {
    let bone = small_bone();
    let dir = tempfile::tempdir().unwrap();
    let v0 = signed_volume(&bone.mesh);
    for fmt in [Format::Ply, Format::Obj, Format::Stl] {
        let path = dir.path().join(format!("bone.{}", fmt.extension()));
        write_mesh(&bone.mesh, &path).unwrap();
        let back = read_mesh(&path).unwrap();
        assert_eq!(back.face_count(), bone.mesh.face_count(), "{fmt:?}");
        assert_eq!(
            back.vertex_count(),
            bone.mesh.vertex_count(),
            "{fmt:?}: vertices welded back to the same count"
        );
        check_solid(&back).unwrap_or_else(|e| panic!("{fmt:?}: {e}"));
        let v = signed_volume(&back);
        assert!((v - v0).abs() < 1e-4 * v0, "{fmt:?}: volume {v} vs {v0}");
        if fmt == Format::Ply {
            assert_eq!(back.labels, bone.mesh.labels, "PLY keeps per-face labels");
            assert_eq!(back.fragments, bone.mesh.fragments);
        }
    }
}

#[test]
fn ascii_ply_and_ascii_stl_read() {
    let ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
element face 4\nproperty list uchar int vertex_indices\nproperty uchar label\nend_header\n\
0 0 0\n10 0 0\n0 10 0\n0 0 10\n3 0 2 1 1\n3 0 1 3 2\n3 0 3 2 3\n3 1 2 3 1\n";
    let m = read_mesh_bytes(ply.as_bytes(), Format::Ply, Path::new("t.ply")).unwrap();
    assert_eq!(m.face_count(), 4);
    assert_eq!(
        m.labels,
        vec![
            Label::OuterCortex,
            Label::Canal,
            Label::Fracture,
            Label::OuterCortex
        ]
    );
    check_solid(&m).unwrap();
    let t = tetra();
    let mut stl = String::from("solid t\n");
    for f in 0..4 {
        stl.push_str("facet normal 0 0 0\nouter loop\n");
        for p in t.corners(f) {
            stl.push_str(&format!("vertex {} {} {}\n", p.x, p.y, p.z));
        }
        stl.push_str("endloop\nendfacet\n");
    }
    stl.push_str("endsolid t\n");
    let m = read_mesh_bytes(stl.as_bytes(), Format::Stl, Path::new("t.stl")).unwrap();
    assert_eq!(m.vertex_count(), 4, "ASCII STL welded");
    check_solid(&m).unwrap();
}

#[test]
fn shared_real_meshes_read_and_pass_checks() {
    let dir = shared_bones();
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if Format::from_path(&path).is_none() {
            continue;
        }
        let m = read_mesh(&path).unwrap_or_else(|e| panic!("{e}"));
        let r = check_mesh(&m, &CheckOptions::default());
        assert!(r.is_valid(), "{}: {:?}", path.display(), r.problems);
        assert!(r.volume > 0.0);
        n += 1;
    }
    assert!(n >= 9, "found {n} shared meshes");
}

#[test]
fn checks_name_each_kind_of_broken_mesh() {
    let good = tetra();
    assert!(check_mesh(&good, &CheckOptions::default()).is_valid());

    let mut open = good.clone();
    open.triangles.pop();
    open.labels.pop();
    open.fragments.pop();
    assert!(kinds(&check_mesh(&open, &CheckOptions::default()).problems).contains(&"open"));

    let mut flipped = good.clone();
    flipped.triangles[0].swap(1, 2);
    assert!(kinds(&check_mesh(&flipped, &CheckOptions::default()).problems).contains(&"winding"));

    let mut inward = good.clone();
    inward.flip();
    assert_eq!(
        kinds(&check_mesh(&inward, &CheckOptions::default()).problems),
        vec!["inward"]
    );

    let mut nonman = good.clone();
    nonman.positions.push(DVec3::new(5.0, 5.0, -5.0));
    nonman.triangles.push([0, 1, 4]);
    nonman.labels.push(Label::OuterCortex);
    nonman.fragments.push(0);
    assert!(
        kinds(&check_mesh(&nonman, &CheckOptions::default()).problems).contains(&"non_manifold")
    );

    let mut degen = good.clone();
    degen.positions.push(DVec3::new(5.0, 0.0, 0.0));
    degen.triangles.push([0, 4, 1]);
    degen.labels.push(Label::OuterCortex);
    degen.fragments.push(0);
    assert!(kinds(&check_mesh(&degen, &CheckOptions::default()).problems).contains(&"degenerate"));

    let mut dup = good.clone();
    dup.triangles.push([2, 1, 0]);
    dup.labels.push(Label::OuterCortex);
    dup.fragments.push(0);
    assert!(kinds(&check_mesh(&dup, &CheckOptions::default()).problems).contains(&"duplicate"));

    // Two closed tetrahedra meeting at a point, each with its own vertex
    // there: every edge is fine, but the file holds one point twice.
    let mut touching = good.clone();
    let mut other = tetra();
    let shift = good.positions[0] - other.positions[3];
    for p in &mut other.positions {
        *p += shift;
    }
    touching.append(&other);
    assert_eq!(
        kinds(&check_mesh(&touching, &CheckOptions::default()).problems),
        vec!["coincident"]
    );

    let mut nan = good.clone();
    nan.positions[0].x = f64::NAN;
    assert_eq!(
        kinds(&check_mesh(&nan, &CheckOptions::default()).problems),
        vec!["bad_buffers"]
    );

    // A cavity inside a solid is fine; the same cavity alone is inward.
    let mut hollow = good.clone();
    let mut cavity = tetra();
    for p in &mut cavity.positions {
        *p = *p * 0.2 + DVec3::splat(1.0);
    }
    cavity.flip();
    hollow.append(&cavity);
    assert!(check_mesh(&hollow, &CheckOptions::default()).is_valid());
    assert_eq!(
        kinds(&check_mesh(&cavity, &CheckOptions::default()).problems),
        vec!["inward"]
    );
}

#[test]
fn procedural_shaft_is_a_valid_hollow_solid() {
    let bone = small_bone();
    let r = check_solid(&bone.mesh).unwrap();
    assert_eq!(r.components, 2, "outer shell and canal");
    let outer = bone
        .mesh
        .select_faces(|f| bone.mesh.labels[f] == Label::OuterCortex);
    let canal = bone
        .mesh
        .select_faces(|f| bone.mesh.labels[f] == Label::Canal);
    assert!(signed_volume(&outer) > 0.0);
    assert!(signed_volume(&canal) < 0.0, "the canal is a cavity");
}

fn a3_case(
    bone: &bonefrac::bone::Bone,
    seed: u64,
    opts: &FractureOptions,
) -> bonefrac::fracture::Fractured {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let p = sample_transverse(&TransverseParams::default(), &mut rng);
    let [d0, d1] = bone.diaphysis;
    let v = d0 + (0.25 + 0.5 * (seed % 7) as f64 / 6.0) * (d1 - d0);
    let pl = Placement {
        v_center: v,
        phi0: seed as f64 * 0.7,
        radius: bone.profile_at(v).radius,
    };
    fracture(bone, &p, &pl, opts, seed).unwrap_or_else(|e| panic!("seed {seed}: {e}"))
}

#[test]
fn a3_fractures_are_watertight_and_conserve_volume_over_many_seeds() {
    let bone = small_bone();
    let opts = FractureOptions::default(); // check = true: solid checks and volume sum inside
    for seed in 0..40 {
        let f = a3_case(&bone, seed, &opts);
        assert_eq!(f.fragments.len(), 2);
        let total: f64 = f.fragments.iter().map(|g| g.volume).sum();
        assert!(
            (total - f.intact_volume).abs() <= 1e-6 * f.intact_volume,
            "seed {seed}"
        );
        for g in &f.fragments {
            check_solid(&g.mesh).unwrap();
            for label in [Label::OuterCortex, Label::Canal, Label::Fracture] {
                assert!(
                    g.areas[label.code() as usize] > 0.0,
                    "seed {seed}: fragment {} has no {label:?}",
                    g.region
                );
            }
        }
    }
}

#[test]
fn mating_surfaces_are_identical_to_the_bit() {
    let bone = small_bone();
    let f = a3_case(&bone, 3, &FractureOptions::default());
    let surf = |m: &Mesh| {
        let mut tris: Vec<[[u64; 3]; 3]> = (0..m.face_count())
            .filter(|&i| m.labels[i] == Label::Fracture)
            .map(|i| {
                let mut c = m.corners(i).map(|p| p.to_array().map(f64::to_bits));
                c.sort();
                c
            })
            .collect();
        tris.sort();
        tris
    };
    let (a, b) = (surf(&f.fragments[0].mesh), surf(&f.fragments[1].mesh));
    assert!(!a.is_empty());
    assert_eq!(a, b);
}

#[test]
fn same_seed_same_fragments() {
    let bone = small_bone();
    let a = a3_case(&bone, 11, &FractureOptions::default());
    let b = a3_case(&bone, 11, &FractureOptions::default());
    for (x, y) in a.fragments.iter().zip(&b.fragments) {
        assert_eq!(x.mesh, y.mesh);
    }
}

#[test]
fn quickstart_run_writes_meshes_and_manifests() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = Config::parse(EMBEDDED_DEFAULT, Path::new("embedded")).unwrap();
    cfg.bones[0].spec = "femur:male:right:mean:tris=20000".into();
    let out = dir.path().join("qs");
    struct Quiet;
    impl bonefrac::dataset::Progress for Quiet {
        fn case_done(&self, _: &bonefrac::dataset::CaseEvent) {}
    }
    let s = bonefrac::dataset::generate(&cfg, &out, &Default::default(), &Quiet).unwrap();
    assert_eq!(s.ok, cfg.dataset.cases);
    let frags = bonefrac::export::read_parquet_rows(&out.join("fragments.parquet")).unwrap();
    let cases = bonefrac::export::read_parquet_rows(&out.join("cases.parquet")).unwrap();
    assert_eq!(cases.height(), cfg.dataset.cases as usize);
    let per_case: Vec<u32> = cases
        .column("fragments")
        .unwrap()
        .u32()
        .unwrap()
        .into_no_null_iter()
        .collect();
    assert!(per_case.iter().all(|&n| n >= 2), "{per_case:?}");
    assert_eq!(frags.height(), per_case.iter().sum::<u32>() as usize);
    let paths = frags.column("path").unwrap().str().unwrap().clone();
    let vols = frags.column("volume_mm3").unwrap().f64().unwrap().clone();
    for (p, v) in paths.iter().zip(vols.iter()) {
        let m = read_mesh(&out.join(p.unwrap())).unwrap();
        check_solid(&m).unwrap();
        assert!((signed_volume(&m) - v.unwrap()).abs() < 1e-3 * v.unwrap());
    }
    // Beside the output only its versions folder, with no staging folder left in it.
    let mut leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    leftovers.sort();
    assert_eq!(leftovers, [".qs.versions", "qs"], "{leftovers:?}");
    let mut versions: Vec<_> = std::fs::read_dir(dir.path().join(".qs.versions"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    versions.sort();
    assert_eq!(versions, [".lock", "v000001"], "{versions:?}");
}

fn bonefrac_cmd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bonefrac"))
}

#[test]
fn bad_config_is_one_clear_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let missing = bonefrac_cmd()
        .args(["generate", "--config", "no/such.toml"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(1));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("no/such.toml"), "{err}");

    let cfg = dir.path().join("bad.toml");
    std::fs::write(
        &cfg,
        "[dataset]\nname = \"x\"\ncases = 2\n\n[output]\nlenght = 400.0\n",
    )
    .unwrap();
    let out = bonefrac_cmd()
        .args(["generate", "--config"])
        .arg(&cfg)
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:6:1") && err.contains("lenght"),
        "{err}"
    );

    std::fs::write(&cfg, "[dataset]\nname = \"x\"\ncases = 0\n").unwrap();
    let out = bonefrac_cmd()
        .args(["config", "check"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("dataset.cases"));
    // Radiographs without the CT they are made from, and a bad view.
    for (text, needle) in [
        (
            "[output.radiographs]\nenabled = true\n",
            "output.radiographs.enabled",
        ),
        (
            "[output.volume]\nenabled = true\n[output.radiographs]\nenabled = true\n[[output.radiographs.views]]\nname = \"ap\"\nsdd_mm = 500.0\nsod_mm = 800.0\n",
            "output.radiographs.views[0].sdd_mm",
        ),
    ] {
        std::fs::write(&cfg, format!("[dataset]\nname = \"x\"\ncases = 1\n{text}")).unwrap();
        let out = bonefrac_cmd()
            .args(["config", "check"])
            .arg(&cfg)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{err}");
    }
    assert!(
        !dir.path().join("outputs").exists(),
        "a failed run leaves nothing"
    );
}

#[test]
fn bad_mesh_files_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8], &str); 4] = [
        ("garbage.ply", b"not a ply at all\n", "garbage.ply"),
        ("short.stl", b"\x00\x01", "short.stl"),
        (
            "bad.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
            "bad.obj",
        ),
        ("mesh.xyz", b"1 2 3\n", "unknown mesh format"),
    ];
    for (name, bytes, needle) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let out = bonefrac_cmd()
            .args(["mesh", "check"])
            .arg(&p)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    // An open mesh reads but fails the check, naming the problem.
    let mut open = tetra();
    open.triangles.pop();
    open.labels.pop();
    open.fragments.pop();
    let p = dir.path().join("open.ply");
    write_mesh(&open, &p).unwrap();
    let out = bonefrac_cmd()
        .args(["mesh", "check"])
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("open edge"));
}

#[test]
fn a_fracture_that_fails_its_check_writes_nothing_and_a_sound_one_writes_what_write_result_writes()
{
    use bonefrac::fracture::check_fractured;
    use bonefrac::one_case::{OneCaseError, OutputOptions, write_result, write_result_checked};
    let bone = small_bone();
    let mut unchecked = FractureOptions::default();
    unchecked.check = false;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let pattern = sample_transverse(&TransverseParams::default(), &mut rng);
    let [d0, d1] = bone.diaphysis;
    let v = 0.5 * (d0 + d1);
    let placement = Placement {
        v_center: v,
        phi0: 0.3,
        radius: bone.profile_at(v).radius,
    };
    let f = fracture(&bone, &pattern, &placement, &unchecked, 5).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let out = OutputOptions::default();

    // A sound fracture: the same files, byte for byte, as write_result's.
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let wa = write_result(&a, &bone, &pattern, &placement, 5, &f, &out).unwrap();
    let wb = write_result_checked(&b, &bone, &pattern, &placement, 5, &f, &out, || {
        check_fractured(&f, &FractureOptions::default())
    })
    .unwrap();
    assert_eq!(wa.len(), wb.len());
    for (x, y) in wa.iter().zip(&wb) {
        assert_eq!(x.file_name(), y.file_name());
        assert_eq!(
            std::fs::read(x).unwrap(),
            std::fs::read(y).unwrap(),
            "{x:?}"
        );
    }

    // A fragment with a face dropped is open: the check fails, and neither
    // the folder nor any file appears.
    let mut broken = f.clone();
    broken.fragments[0].mesh.triangles.pop();
    broken.fragments[0].mesh.labels.pop();
    broken.fragments[0].mesh.fragments.pop();
    let c = tmp.path().join("c");
    let err = write_result_checked(&c, &bone, &pattern, &placement, 5, &broken, &out, || {
        check_fractured(&broken, &FractureOptions::default())
    })
    .unwrap_err();
    assert!(matches!(err, OneCaseError::Fracture(_)), "{err}");
    assert!(err.to_string().contains("fragment 0"), "{err}");
    assert!(!c.exists(), "nothing is written when the check fails");
}
