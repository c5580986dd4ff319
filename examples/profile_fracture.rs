//! Run the A3 bench case many times, for a profiler:
//! `cargo run --release --example profile_fracture -- 335000 50 [TYPE]`.
use bonefrac::fixtures::{ShaftParams, shaft_bone};
use bonefrac::fixtures::{TransverseParams, sample_transverse};
use bonefrac::fracture::{FractureOptions, Placement, PreparedBone};
use rand::SeedableRng;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (target, n) = (
        args.first().copied().unwrap_or(335_000),
        args.get(1).copied().unwrap_or(50),
    );
    let bone = shaft_bone(&ShaftParams {
        target_triangles: target,
        ..ShaftParams::default()
    })
    .unwrap();
    let ao = std::env::args()
        .nth(3)
        .and_then(|t| bonefrac::pattern::AoType::parse(&t));
    let pattern = match ao {
        None => sample_transverse(
            &TransverseParams::default(),
            &mut rand_pcg::Pcg64::seed_from_u64(1),
        ),
        Some(ao) => {
            let rules = bonefrac::pattern::Rules::embedded().unwrap();
            let e = bonefrac::pattern::Engine::new(&rules, bone.meta.kind, ao).unwrap();
            e.sample_valid(&mut rand_pcg::Pcg64::seed_from_u64(1), 200)
                .unwrap()
                .0
        }
    };
    let v = 0.5 * (bone.diaphysis[0] + bone.diaphysis[1]);
    let placement = Placement {
        v_center: v,
        phi0: 0.4,
        radius: bone.profile_at(v).radius,
    };
    eprintln!(
        "pattern {:?}: {} regions, y range {:?}",
        pattern.ao_type,
        pattern.regions.len(),
        pattern.y_range()
    );
    let mut opts = FractureOptions::default();
    opts.check = false;
    let t = std::time::Instant::now();
    let prepared = PreparedBone::new(bone.clone()).unwrap();
    eprintln!(
        "prepare (sort along the centerline): {:.2} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let one = prepared.fracture(&pattern, &placement, &opts, 1).unwrap();
    eprintln!(
        "{:?}; fragment faces {:?}",
        one.quality,
        one.fragments
            .iter()
            .map(|f| f.mesh.face_count())
            .collect::<Vec<_>>()
    );
    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(prepared.fracture(&pattern, &placement, &opts, 1).unwrap());
    }
    println!(
        "{} triangles: {:.2} ms per case",
        bone.mesh.face_count(),
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
}
