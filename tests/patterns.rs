//! The pattern engine: classifier round trip, topology properties, rule-table
//! lint, determinism.

use bonefrac::bone::BoneKind;
use bonefrac::pattern::rules::{EMBEDDED_FREQUENCIES, EMBEDDED_SAMPLING, EMBEDDED_VALIDATION};
use bonefrac::pattern::{AoType, Engine, Rules, check_topology};
use rand::SeedableRng;
use rand_pcg::Pcg64;

fn rules() -> Rules {
    Rules::embedded().expect("embedded rules load")
}

#[test]
fn acceptance_overview() {
    let rules = rules();
    for bone in BoneKind::ALL {
        for ao in AoType::ALL {
            let e = Engine::new(&rules, bone, ao).unwrap();
            let mut rng = Pcg64::seed_from_u64(1);
            let mut ok = 0;
            let mut reasons = std::collections::BTreeMap::new();
            for _ in 0..300 {
                let p = e.sample(&mut rng);
                let r = e.evaluate(&p);
                if r.accepted() {
                    ok += 1;
                } else {
                    for v in &r.violations {
                        *reasons.entry(v.rule_id.clone()).or_insert(0) += 1;
                        if std::env::var("SHOW").is_ok() && reasons[&v.rule_id] < 3 {
                            eprintln!("{} {}: {}", bone.name(), ao.code(), v);
                        }
                    }
                }
            }
            eprintln!("{} {}: {ok}/300 {:?}", bone.name(), ao.code(), reasons);
        }
    }
}
