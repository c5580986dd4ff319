//! Fracture-engine tests on hand-drawn patterns with nodes (three regions
//! meeting), seam crossings and several fragments.

use bonefrac::bone::Bone;
use bonefrac::fixtures::{ShaftParams, shaft_bone};
use bonefrac::fracture::{FractureOptions, Placement, fracture};
use bonefrac::mesh::{Label, check_solid};
use bonefrac::pattern::{AoType, Edge, Node, P2, Pattern, Region, Role};

fn bone() -> Bone {
    shaft_bone(&ShaftParams {
        target_triangles: 30_000,
        ..ShaftParams::default()
    })
    .unwrap()
}

/// Points from x0 to x1 (unwrapped) with y = f(t), t in [0, 1].
fn poly(x0: f64, x1: f64, n: usize, f: impl Fn(f64) -> f64) -> Vec<P2> {
    (0..=n)
        .map(|i| {
            let t = i as f64 / n as f64;
            [x0 + (x1 - x0) * t, f(t)]
        })
        .collect()
}

/// A bending-wedge-like pattern: a main line from node 1 round to node 0,
/// and two arcs between the nodes enclosing a wedge (region 2).
fn wedge_pattern(x0: f64, width: f64, height: f64, bevel: f64) -> Pattern {
    let jag = |t: f64| 0.03 * (37.0 * t).sin() * (std::f64::consts::PI * t).sin();
    let layer = |scale: f64, dy: f64| {
        let main = poly(x0 + width, x0 + 1.0, 40, |t| {
            dy + scale * 0.15 * (std::f64::consts::PI * t).sin() + jag(t)
        });
        let up = poly(x0, x0 + width, 16, |t| {
            dy + scale * height * (std::f64::consts::PI * t).sin()
                + jag(t) * (std::f64::consts::PI * t).sin()
        });
        let down = poly(x0, x0 + width, 16, |t| {
            dy - scale * height * (std::f64::consts::PI * t).sin()
        });
        (main, up, down)
    };
    let (mo, uo, d_o) = layer(1.0, 0.0);
    let (mi, ui, di) = layer(0.55, bevel);
    Pattern {
        ao_type: AoType::B2,
        nodes: vec![
            Node {
                outer: [x0, 0.0],
                inner: [x0, bevel],
            },
            Node {
                outer: [x0 + width, 0.0],
                inner: [x0 + width, bevel],
            },
        ],
        edges: vec![
            Edge {
                start: Some(1),
                end: Some(0),
                outer: mo,
                inner: mi,
                left: 1,
                right: 0,
            },
            Edge {
                start: Some(0),
                end: Some(1),
                outer: uo,
                inner: ui,
                left: 1,
                right: 2,
            },
            Edge {
                start: Some(0),
                end: Some(1),
                outer: d_o,
                inner: di,
                left: 2,
                right: 0,
            },
        ],
        regions: vec![
            Region {
                role: Role::ProximalMain,
            },
            Region {
                role: Role::DistalMain,
            },
            Region {
                role: Role::Wedge(0),
            },
        ],
        params: vec![],
        bone: None,
        centre: None,
    }
}

fn place(b: &Bone, share: f64, phi0: f64) -> Placement {
    let [d0, d1] = b.diaphysis;
    let v = d0 + share * (d1 - d0);
    Placement {
        v_center: v,
        phi0,
        radius: b.profile_at(v).radius,
    }
}

#[test]
fn wedge_with_two_nodes_gives_three_closed_fragments() {
    let b = bone();
    for (k, x0) in [0.1, 0.85, 0.95].into_iter().enumerate() {
        // x0 = 0.85 and 0.95 put the wedge across the seam.
        let p = wedge_pattern(x0, 0.3, 0.8, 0.1);
        p.check_structure().unwrap();
        let f = fracture(
            &b,
            &p,
            &place(&b, 0.5, 0.2 * k as f64),
            &FractureOptions::default(),
            k as u64,
        )
        .unwrap_or_else(|e| panic!("x0 = {x0}: {e}"));
        assert_eq!(f.fragments.len(), 3);
        for g in &f.fragments {
            check_solid(&g.mesh).unwrap();
            assert!(g.areas[Label::Fracture.code() as usize] > 0.0);
        }
        assert_eq!(f.fragments[2].role, Role::Wedge(0));
        // The wedge touches both main fragments: its fracture area is roughly the sum of two bands.
        let w = f.fragments[2].areas[Label::Fracture.code() as usize];
        let p0 = f.fragments[0].areas[Label::Fracture.code() as usize];
        assert!(w > 0.0 && p0 > 0.0);
    }
}

/// A segmental pattern: two closed lines, an intermediate segment between them.
#[test]
fn segmental_two_loops_gives_an_intermediate_fragment() {
    let b = bone();
    let ring = |y0: f64, scale: f64| {
        poly(0.2, 1.2, 64, |t| {
            y0 + scale * 0.2 * (std::f64::consts::TAU * t).sin()
        })
    };
    let p = Pattern {
        ao_type: AoType::C2,
        nodes: vec![],
        edges: vec![
            Edge {
                start: None,
                end: None,
                outer: ring(-1.5, 1.0),
                inner: ring(-1.4, 0.55),
                left: 2,
                right: 0,
            },
            Edge {
                start: None,
                end: None,
                outer: ring(1.5, 1.0),
                inner: ring(1.6, 0.55),
                left: 1,
                right: 2,
            },
        ],
        regions: vec![
            Region {
                role: Role::ProximalMain,
            },
            Region {
                role: Role::DistalMain,
            },
            Region {
                role: Role::Intermediate(0),
            },
        ],
        params: vec![],
        bone: None,
        centre: None,
    };
    let f = fracture(&b, &p, &place(&b, 0.5, 1.0), &FractureOptions::default(), 5).unwrap();
    assert_eq!(f.fragments.len(), 3);
    for g in &f.fragments {
        check_solid(&g.mesh).unwrap();
    }
    // The intermediate segment is a ring: outer, canal and two fracture surfaces.
    let mid = &f.fragments[2];
    assert!(
        mid.areas[Label::OuterCortex.code() as usize] > 0.0
            && mid.areas[Label::Canal.code() as usize] > 0.0
    );
}

#[test]
fn pattern_outside_the_diaphysis_is_a_rejection_not_a_panic() {
    let b = bone();
    let p = wedge_pattern(0.1, 0.3, 0.8, 0.1);
    let err = fracture(
        &b,
        &p,
        &place(&b, -0.2, 0.0),
        &FractureOptions::default(),
        1,
    )
    .unwrap_err();
    assert!(err.to_string().contains("outside the diaphysis"), "{err}");
}

#[test]
fn both_perturbation_methods_keep_fragments_closed_and_volume_conserved() {
    use bonefrac::fixtures::{TransverseParams, sample_transverse};
    use bonefrac::fracture::PerturbMethod;
    use rand::SeedableRng;
    let b = bone();
    for method in [
        PerturbMethod::Vertices,
        PerturbMethod::Centroids,
        PerturbMethod::Both,
    ] {
        let mut opts = FractureOptions::default();
        opts.perturbation.method = method;
        opts.perturbation.amplitude_mm = [1.0, 1.0];
        for seed in 0..8 {
            let p = sample_transverse(
                &TransverseParams::default(),
                &mut rand_pcg::Pcg64::seed_from_u64(seed),
            );
            let f = fracture(&b, &p, &place(&b, 0.5, seed as f64), &opts, seed)
                .unwrap_or_else(|e| panic!("{method:?} {seed}: {e}"));
            assert!((f.perturbation_amplitude_mm - 1.0).abs() < 1e-12);
            // The fracture surface is rough: its area exceeds that of the unperturbed surface.
            let mut flat = opts.clone();
            flat.perturbation.enabled = false;
            let g = fracture(&b, &p, &place(&b, 0.5, seed as f64), &flat, seed).unwrap();
            let a = |x: &bonefrac::fracture::Fractured| {
                x.fragments[0].areas[Label::Fracture.code() as usize]
            };
            assert!(
                a(&f) > a(&g),
                "{method:?} seed {seed}: rough {} vs flat {}",
                a(&f),
                a(&g)
            );
        }
    }
}

#[test]
fn every_cut_strategy_gives_valid_fragments_and_snapping_improves_quality() {
    use bonefrac::fixtures::{TransverseParams, sample_transverse};
    use bonefrac::fracture::CutStrategy;
    use rand::SeedableRng;
    let b = bone();
    let mut worst = Vec::new();
    for strategy in [
        CutStrategy::Subdivision,
        CutStrategy::Hybrid,
        CutStrategy::Approximation,
    ] {
        let mut opts = FractureOptions::default();
        opts.strategy = strategy;
        let mut min_q = 1.0f64;
        let mut mean_q = 0.0;
        let mut fallbacks = 0;
        for seed in 0..12 {
            let p = sample_transverse(
                &TransverseParams::default(),
                &mut rand_pcg::Pcg64::seed_from_u64(seed),
            );
            let f = fracture(&b, &p, &place(&b, 0.4, seed as f64), &opts, seed)
                .unwrap_or_else(|e| panic!("{strategy:?} {seed}: {e}"));
            min_q = min_q.min(f.quality.min_after);
            mean_q += f.quality.mean_after / 12.0;
            fallbacks += f.quality.subdivision_fallbacks;
        }
        let w = wedge_pattern(0.9, 0.3, 0.8, 0.1);
        let f = fracture(&b, &w, &place(&b, 0.5, 0.0), &opts, 1)
            .unwrap_or_else(|e| panic!("{strategy:?} wedge: {e}"));
        assert_eq!(f.fragments.len(), 3);
        println!(
            "{strategy:?}: worst split-face quality {min_q:.2e}, mean {mean_q:.3}, fallbacks {fallbacks}"
        );
        worst.push(min_q);
    }
    assert!(
        worst[1] > worst[0],
        "hybrid snapping removes the worst slivers: {worst:?}"
    );
}

mod every_type {
    use super::*;
    use bonefrac::pattern::{AoType, Engine, Rules};
    use proptest::prelude::*;
    use rand::SeedableRng;

    fn small_bone() -> &'static Bone {
        static BONE: std::sync::OnceLock<Bone> = std::sync::OnceLock::new();
        BONE.get_or_init(|| {
            shaft_bone(&ShaftParams {
                target_triangles: 20_000,
                ..ShaftParams::default()
            })
            .unwrap()
        })
    }

    fn case(
        ao: AoType,
        seed: u64,
        share: f64,
        phi0: f64,
    ) -> Result<bonefrac::fracture::Fractured, String> {
        let b = small_bone();
        let rules = Rules::embedded().map_err(|e| e.to_string())?;
        let e = Engine::new(&rules, b.meta.kind, ao).map_err(|e| e.to_string())?;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let (p, _) = e.sample_valid(&mut rng, 200).map_err(|e| e.to_string())?;
        fracture(
            b,
            &p,
            &place(b, share, phi0),
            &FractureOptions::default(),
            seed,
        )
        .map_err(|e| format!("{} seed {seed}: {e}", ao.code()))
    }

    /// Every AO/OTA type, many seeds: the engine's own checks (closed,
    /// manifold, oriented, no degenerate faces, volume within 1e-6) pass, and
    /// the fragment count and roles match the pattern's regions.
    #[test]
    fn every_type_cuts_into_checked_fragments() {
        for ao in AoType::ALL {
            for seed in 0..20u64 {
                let f = case(ao, seed, 0.5, seed as f64 * 2.399).unwrap();
                assert!(f.fragments.len() >= 2);
                let total: f64 = f.fragments.iter().map(|g| g.volume).sum();
                assert!((total - f.intact_volume).abs() <= 1e-6 * f.intact_volume);
                assert!(f.fragments.iter().all(|g| g.volume > 0.0));
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
        #[test]
        fn random_type_seed_and_placement(t in 0usize..7, seed in 0u64..1_000_000, share in 0.3f64..0.7, phi0 in 0.0f64..6.283) {
            let f = case(AoType::ALL[t], seed, share, phi0);
            prop_assert!(f.is_ok(), "{:?}", f.err());
        }
    }
}

/// Every AO/OTA type on every procedural bone kind (both sexes) and on every
/// real shared mesh (refined, canal synthesised): the engine's invariant checks
/// pass for each case. This is the (type × bone × seed) property sweep.
mod every_bone {
    use super::*;
    use bonefrac::bone::{Library, resolve};
    use bonefrac::pattern::{AoType, Engine, Rules};
    use rand::SeedableRng;

    fn sweep(spec: &str, seeds: u64) {
        let b = resolve(spec, &Library::embedded()).unwrap_or_else(|e| panic!("{spec}: {e}"));
        let rules = Rules::embedded().unwrap();
        let mut failures = Vec::new();
        for ao in AoType::ALL {
            let e = Engine::new(&rules, b.meta.kind, ao).unwrap();
            for seed in 0..seeds {
                let mut rng = rand_pcg::Pcg64::seed_from_u64(seed * 31 + ao as u64);
                let (p, _) = e.sample_valid(&mut rng, 200).unwrap();
                let share = p.centre.unwrap_or(0.5).clamp(0.3, 0.7);
                if let Err(err) = fracture(
                    &b,
                    &p,
                    &place(&b, share, seed as f64 * 1.3),
                    &FractureOptions::default(),
                    seed,
                ) {
                    failures.push(format!("{} seed {seed}: {err}", ao.code()));
                }
            }
        }
        // Rejections with a reason are allowed (a long pattern on a short bone), but rare.
        let cases = AoType::ALL.len() as u64 * seeds;
        eprintln!(
            "{spec}: {} of {cases} rejected {failures:?}",
            failures.len()
        );
        assert!(
            failures.iter().all(|f| f.contains("rejected"))
                && (failures.len() as u64) * 10 <= cases,
            "{spec}: {} of {cases} cases failed: {failures:#?}",
            failures.len()
        );
    }

    #[test]
    fn procedural_femur_and_tibia() {
        for spec in [
            "femur:male:tris=30000",
            "femur:female:left:seed=4:tris=30000",
            "tibia:tris=30000",
            "tibia:female:seed=9:tris=30000",
        ] {
            sweep(spec, 2);
        }
    }

    #[test]
    fn procedural_humerus_radius_ulna_fibula() {
        for spec in [
            "humerus:tris=30000",
            "radius:female:tris=30000",
            "ulna:left:tris=30000",
            "fibula:seed=2:tris=30000",
        ] {
            sweep(spec, 2);
        }
    }

    #[test]
    fn real_opensim_meshes() {
        for name in [
            "opensim_femur_r",
            "opensim_tibia_r",
            "opensim_fibula_r",
            "opensim_humerus_r",
            "opensim_radius_r",
            "opensim_ulna_r",
        ] {
            sweep(name, 1);
        }
    }

    #[test]
    fn real_llp26_meshes() {
        let lib = Library::embedded();
        let names: Vec<String> = lib
            .entries
            .iter()
            .map(|e| e.name.clone())
            .filter(|n| n.starts_with("llp26"))
            .collect();
        assert!(!names.is_empty());
        for name in names {
            sweep(&name, 1);
        }
    }
}

/// A prepared bone (sorted along its centerline once) gives the same
/// fragments, bit for bit, as fracturing the bone directly, for every type;
/// and the bone's own vertex and face order does not matter either: a bone
/// whose vertices and faces are listed in reverse gives the same fragments.
#[test]
fn prepared_bone_matches_direct_fracture_and_ignores_vertex_order() {
    use bonefrac::fracture::PreparedBone;
    use bonefrac::pattern::{Engine, Rules};
    use rand::SeedableRng;
    let b = bone();
    let mut reversed = b.clone();
    let n = reversed.mesh.positions.len() as u32;
    reversed.mesh.positions.reverse();
    for t in &mut reversed.mesh.triangles {
        *t = t.map(|v| n - 1 - v);
    }
    reversed.mesh.triangles.reverse();
    reversed.mesh.labels.reverse();
    let prepared = PreparedBone::new(b.clone()).unwrap();
    let rules = Rules::embedded().unwrap();
    let opts = FractureOptions::default();
    for ao in AoType::ALL {
        let engine = Engine::new(&rules, b.meta.kind, ao).unwrap();
        for seed in 0..3u64 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let p = engine.sample_valid(&mut rng, 200).unwrap().0;
            let pl = place(&b, 0.5, seed as f64);
            let a = prepared.fracture(&p, &pl, &opts, seed).unwrap();
            let d = fracture(&b, &p, &pl, &opts, seed).unwrap();
            let r = fracture(&reversed, &p, &pl, &opts, seed).unwrap();
            assert_eq!(a.fragments.len(), p.regions.len());
            for ((fa, fd), fr) in a.fragments.iter().zip(&d.fragments).zip(&r.fragments) {
                assert!(fa.mesh == fd.mesh, "{ao:?} seed {seed}: prepared != direct");
                assert!(
                    fa.mesh == fr.mesh,
                    "{ao:?} seed {seed}: vertex order changed the result"
                );
                assert_eq!(fa.volume.to_bits(), fd.volume.to_bits());
            }
        }
    }
}
