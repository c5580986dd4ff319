//! Try the cutter on every pattern type: a shaft bone, a few accepted
//! patterns per type, and the outcome of `fracture` for each.
//! `cargo run --example cut_types [seeds]`

use bonefrac::fixtures::{ShaftParams, shaft_bone};
use bonefrac::fracture::{FractureOptions, Placement, fracture};
use bonefrac::pattern::{AoType, Engine, Rules};
use rand::SeedableRng;
use rand_pcg::Pcg64;

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let bone = shaft_bone(&ShaftParams::default()).expect("shaft");
    let rules = Rules::embedded().expect("rules");
    let [d0, d1] = bone.diaphysis;
    for ao in AoType::ALL {
        let e = Engine::new(&rules, bone.meta.kind, ao).expect("engine");
        let mut ok = 0;
        for seed in 0..seeds {
            let mut rng = Pcg64::seed_from_u64(seed);
            let (p, _) = e.sample_valid(&mut rng, 100).expect("pattern");
            let v = d0 + (0.35 + 0.3 * p.centre.unwrap_or(0.5)) * (d1 - d0);
            let placement = Placement {
                v_center: v,
                phi0: seed as f64 * 2.399,
                radius: bone.profile_at(v).radius,
            };
            match fracture(&bone, &p, &placement, &FractureOptions::default(), seed) {
                Ok(f) => {
                    ok += 1;
                    println!(
                        "{} seed {seed}: ok, {} fragments",
                        ao.code(),
                        f.fragments.len()
                    );
                }
                Err(err) => println!("{} seed {seed}: {err}", ao.code()),
            }
        }
        println!("{}: {ok}/{seeds} cut", ao.code());
    }
}
