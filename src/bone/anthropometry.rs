//! Population statistics of long-bone dimensions and correlated draws from them.
//!
//! Humerus, radius, femur and tibia come from the Goldman Osteometric Data Set
//! summary (Auerbach & Ruff 2004, 2006), embedded from `data/`. The ulna and
//! the fibula have no Goldman figures; their values are the suggested ones in
//! `reference.md` (ulna length 260 mm, Pretorius 2021; fibula 375 / 345 mm,
//! Naidoo), with suggested SDs and correlations.

use super::{BoneKind, Sex};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

const GOLDMAN: &str = include_str!("data/anthropometry_goldman.csv");
const GOLDMAN_R: &str = include_str!("data/anthropometry_goldman_correlation.csv");

/// The dimensions a procedural bone is built from, mm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dimensions {
    /// Maximum length.
    pub length: f64,
    /// Midshaft medio-lateral diameter.
    pub ml: f64,
    /// Midshaft antero-posterior diameter.
    pub ap: f64,
    /// Epiphyseal breadth: epicondylar (femur, humerus), plateau (tibia); suggested for the others.
    pub breadth: f64,
    /// Head diameter (femur, humerus); suggested for the others.
    pub head: f64,
}

/// Measure names, in the order of [`Dimensions`] fields.
const MEASURES: [&str; 5] = [
    "max_length",
    "midshaft_ml_diameter",
    "midshaft_ap_diameter",
    "breadth",
    "head_diameter",
];

/// Means, SDs (mm) and the correlation matrix of the five measures of one bone and sex.
#[derive(Clone, Debug)]
pub struct Population {
    /// Mean of each measure, mm.
    pub mean: [f64; 5],
    /// Standard deviation of each measure, mm.
    pub sd: [f64; 5],
    /// Pearson correlation matrix.
    pub corr: [[f64; 5]; 5],
}

fn breadth_name(kind: BoneKind) -> &'static str {
    match kind {
        BoneKind::Tibia => "plateau_breadth",
        _ => "epicondylar_breadth",
    }
}

fn measure_index(kind: BoneKind, name: &str) -> Option<usize> {
    if name == breadth_name(kind) {
        return Some(3);
    }
    MEASURES.iter().position(|m| *m == name)
}

/// Suggested values where the data set has none: (mean, sd) per measure as a share of length.
fn suggested(kind: BoneKind, sex: Sex) -> Population {
    let female = sex == Sex::Female;
    // (length, ml, ap, breadth, head)
    let (l, ml, ap, br, hd) = match kind {
        BoneKind::Ulna => (if female { 240.0 } else { 260.0 }, 12.0, 14.0, 22.0, 20.0),
        BoneKind::Fibula => (if female { 345.0 } else { 375.0 }, 13.5, 14.5, 26.0, 25.0),
        BoneKind::Radius => (if female { 218.0 } else { 241.4 }, 14.0, 11.0, 32.0, 21.0),
        BoneKind::Humerus => (if female { 287.1 } else { 313.1 }, 19.5, 19.4, 56.0, 42.0),
        BoneKind::Tibia => (if female { 333.9 } else { 363.5 }, 21.0, 26.0, 68.0, 46.0),
        BoneKind::Femur => (if female { 404.3 } else { 439.3 }, 25.5, 27.0, 75.0, 42.0),
    };
    let s = if female { 0.93 } else { 1.0 };
    let mean = [l, ml * s, ap * s, br * s, hd * s];
    let sd = [
        0.065 * l,
        0.09 * mean[1],
        0.09 * mean[2],
        0.06 * mean[3],
        0.07 * mean[4],
    ];
    let mut corr = [[0.0; 5]; 5];
    for (i, row) in corr.iter_mut().enumerate() {
        for (j, c) in row.iter_mut().enumerate() {
            *c = if i == j {
                1.0
            } else if i == 0 || j == 0 {
                0.4
            } else {
                0.5
            };
        }
    }
    Population { mean, sd, corr }
}

/// The population statistics of `kind` and `sex`: Goldman where it has the
/// measure, suggested values for the rest (and for the ulna and fibula).
pub fn population(kind: BoneKind, sex: Sex) -> Population {
    let mut pop = suggested(kind, sex);
    let sex_name = match sex {
        Sex::Female => "female",
        Sex::Male => "male",
    };
    let mut have = [false; 5];
    for line in GOLDMAN.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 6 || f[0] != kind.name() || f[1] != sex_name {
            continue;
        }
        if let (Some(i), Ok(m), Ok(s)) = (
            measure_index(kind, f[3]),
            f[4].parse::<f64>(),
            f[5].parse::<f64>(),
        ) {
            pop.mean[i] = m;
            pop.sd[i] = s;
            have[i] = true;
        }
    }
    for line in GOLDMAN_R.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 5 || f[0] != kind.name() || f[1] != sex_name {
            continue;
        }
        if let (Some(i), Some(j), Ok(r)) = (
            measure_index(kind, f[2]),
            measure_index(kind, f[3]),
            f[4].parse::<f64>(),
        ) {
            pop.corr[i][j] = r;
            pop.corr[j][i] = r;
        }
    }
    // Keep the breadth and head consistent with the midshaft where the table lacks them.
    if !have[3] {
        pop.mean[3] = pop.mean[3].max(1.6 * pop.mean[1]);
    }
    pop
}

/// Lower Cholesky factor of a correlation matrix; a ridge is added until it is positive definite.
fn cholesky(c: &[[f64; 5]; 5]) -> [[f64; 5]; 5] {
    let mut ridge = 0.0;
    loop {
        let mut l = [[0.0; 5]; 5];
        let mut ok = true;
        'outer: for i in 0..5 {
            for j in 0..=i {
                let a = if i == j {
                    (c[i][j] + ridge) / (1.0 + ridge)
                } else {
                    c[i][j] / (1.0 + ridge)
                };
                let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                if i == j {
                    let d = a - s;
                    if d <= 1e-9 {
                        ok = false;
                        break 'outer;
                    }
                    l[i][j] = d.sqrt();
                } else {
                    l[i][j] = (a - s) / l[j][j];
                }
            }
        }
        if ok {
            return l;
        }
        ridge += 0.05;
    }
}

/// SplitMix64 step: a fixed, portable mix of a 64-bit value.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Draw correlated dimensions for (kind, sex, seed): standard normals through
/// the Cholesky factor of the correlation matrix, clamped to ±2.5 SD.
/// The side does not enter, so the left and right bones of a seed are mirror images.
pub fn draw(kind: BoneKind, sex: Sex, seed: u64) -> Dimensions {
    let pop = population(kind, sex);
    let key = mix64(mix64(seed) ^ ((kind as u64) << 8 | sex as u64));
    let mut rng = rand_pcg::Pcg64::seed_from_u64(key);
    let z: [f64; 5] = std::array::from_fn(|_| {
        let x: f64 = StandardNormal.sample(&mut rng);
        x.clamp(-2.5, 2.5)
    });
    let l = cholesky(&pop.corr);
    let x: [f64; 5] = std::array::from_fn(|i| {
        let c: f64 = (0..=i).map(|k| l[i][k] * z[k]).sum();
        pop.mean[i] + pop.sd[i] * c.clamp(-3.0, 3.0)
    });
    Dimensions {
        length: x[0],
        ml: x[1],
        ap: x[2],
        breadth: x[3],
        head: x[4],
    }
}

/// The population mean dimensions of (kind, sex).
pub fn mean(kind: BoneKind, sex: Sex) -> Dimensions {
    let m = population(kind, sex).mean;
    Dimensions {
        length: m[0],
        ml: m[1],
        ap: m[2],
        breadth: m[3],
        head: m[4],
    }
}
