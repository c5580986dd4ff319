//! The bone-specific shapes of the implicit model: per bone kind, the
//! shaft's diameter keys, the end primitives, the ring-centre path, the bow
//! and the cortical thickness, all from the drawn dimensions (mm).

use super::model::{Model, P, Prim, section_extents};
use crate::bone::BoneKind;
use crate::bone::anthropometry::Dimensions;
use std::f64::consts::PI;

/// A sphere, centre `c` (u, x, y) and radius `r`, mm.
fn sph(c: P, r: f64) -> Prim {
    Prim::Sphere { c, r }
}

/// An ellipsoid, centre `c` and radii `r` (u, x, y), mm.
fn ell(c: P, r: P) -> Prim {
    Prim::Ellipsoid { c, r }
}

/// A capsule from `a` to `b` with radius `r`, mm.
fn cap(a: P, b: P, r: f64) -> Prim {
    Prim::Capsule { a, b, r }
}

/// A rounded elliptic cylinder along u: centre, half height, radii (x, y), rounding, mm.
fn rcyl(c: P, half: f64, rx: f64, ry: f64, round: f64) -> Prim {
    Prim::RoundCyl {
        c,
        half,
        rx,
        ry,
        round,
    }
}

/// The shaft's middle diameter keys (u, [ap, ml]), mm: at 20 % of the
/// length the midshaft diameters × `t0`, at 50 % × 1, at 80 % × `t1`.
fn mid(d: &Dimensions, t0: f64, t1: f64) -> Vec<(f64, [f64; 2])> {
    let (l, ap, ml) = (d.length, d.ap, d.ml);
    vec![
        (0.2 * l, [ap * t0, ml * t0]),
        (0.5 * l, [ap, ml]),
        (0.8 * l, [ap * t1, ml * t1]),
    ]
}

/// The implicit model of a right bone of `kind` with dimensions `d` (mm).
pub(super) fn build_model(kind: BoneKind, d: &Dimensions) -> Model {
    let ext = section_extents(kind);
    match kind {
        BoneKind::Femur => femur(d, ext),
        BoneKind::Tibia => tibia(d, ext),
        BoneKind::Fibula => fibula(d, ext),
        BoneKind::Humerus => humerus(d, ext),
        BoneKind::Radius => radius(d, ext),
        BoneKind::Ulna => ulna(d, ext),
    }
}

/// Femur: head (sphere) and neck (capsule), trochanters and the proximal
/// metaphysis (ellipsoids, a sphere), condyles and epicondyles (ellipsoids,
/// spheres); bowed anteriorly by 2.5 % of the length.
/// `d`: the dimensions, mm; `ext`: the raw section's extents ([`section_extents`]).
fn femur(d: &Dimensions, ext: (f64, f64)) -> Model {
    let (l, ap, ml, b, h) = (d.length, d.ap, d.ml, d.breadth, d.head);
    let rh = 0.5 * h;
    let off = 0.95 * h;
    let head_c = [rh, 0.05 * h, -off];
    let mut keys = vec![
        (0.0, [ap * 1.1, ml * 1.2]),
        (0.12 * l, [ap * 1.05, ml * 1.12]),
    ];
    keys.extend(mid(d, 1.02, 1.03));
    keys.push((l - 0.3 * b, [ap * 1.5, 0.75 * b]));
    Model {
        kind: BoneKind::Femur,
        shaft_u: [rh + 0.6 * h, l - 0.3 * b],
        shaft_keys: keys,
        ext,
        parts: vec![
            sph(head_c, rh),
            cap(head_c, [rh + 0.8 * h, 0.0, 0.1 * ml], 0.33 * h),
            ell(
                [rh + 0.62 * h, -0.1 * h, 0.6 * ml],
                [0.6 * h, 0.42 * h, 0.42 * h],
            ),
            sph([rh + 1.5 * h, -0.35 * ap, -0.42 * ml], 0.2 * h),
            ell(
                [rh + 1.15 * h, -0.05 * h, 0.12 * ml],
                [0.9 * h, 0.55 * ap, 0.8 * ml],
            ),
            ell(
                [l - 0.3 * b, -0.12 * b, -0.24 * b],
                [0.3 * b, 0.36 * b, 0.2 * b],
            ),
            ell(
                [l - 0.33 * b, -0.12 * b, 0.24 * b],
                [0.3 * b, 0.36 * b, 0.2 * b],
            ),
            sph([l - 0.36 * b, -0.06 * b, -0.37 * b], 0.11 * b),
            sph([l - 0.38 * b, -0.06 * b, 0.37 * b], 0.1 * b),
            ell([l - 0.38 * b, 0.14 * b, 0.0], [0.26 * b, 0.19 * b, 0.3 * b]),
            ell([l - 0.24 * b, -0.1 * b, 0.0], [0.2 * b, 0.3 * b, 0.3 * b]),
        ],
        cuts: vec![],
        k: 0.16 * h,
        bow: [0.025 * l, 0.0],
        length: l,
        diaphysis_share: 0.65,
        thickness: 0.45 * 0.25 * (ap + ml),
        thick_dir: PI,
        mirror: 1.0,
    }
}

/// Tibia: plateau and distal end (rounded cylinders), proximal metaphysis
/// and tuberosity (ellipsoids), medial malleolus (capsule); bowed laterally
/// by 0.4 % of the length.
/// `d`: the dimensions, mm; `ext`: the raw section's extents ([`section_extents`]).
fn tibia(d: &Dimensions, ext: (f64, f64)) -> Model {
    let (l, ap, ml, b) = (d.length, d.ap, d.ml, d.breadth);
    let mut keys = vec![(0.0, [ap * 1.3, ml * 1.6])];
    keys.extend(mid(d, 1.05, 1.0));
    keys.push((l - 0.2 * b, [ap * 1.35, ml * 1.7]));
    Model {
        kind: BoneKind::Tibia,
        shaft_u: [0.25 * b, l - 0.2 * b],
        shaft_keys: keys,
        ext,
        parts: vec![
            rcyl(
                [0.19 * b, -0.06 * b, 0.0],
                0.19 * b,
                0.34 * b,
                0.5 * b,
                0.08 * b,
            ),
            ell([0.45 * b, -0.03 * b, 0.0], [0.5 * b, 0.3 * b, 0.4 * b]),
            ell(
                [0.62 * b, 0.3 * b, 0.02 * b],
                [0.28 * b, 0.09 * b, 0.12 * b],
            ),
            rcyl(
                [l - 0.2 * b, 0.0, 0.0],
                0.12 * b,
                0.25 * b,
                0.34 * b,
                0.05 * b,
            ),
            cap(
                [l - 0.24 * b, 0.02 * b, -0.27 * b],
                [l - 0.06 * b, 0.02 * b, -0.27 * b],
                0.06 * b,
            ),
        ],
        cuts: vec![],
        k: 0.1 * b,
        bow: [0.0, 0.004 * l],
        length: l,
        diaphysis_share: 0.67,
        thickness: 0.4 * 0.25 * (ap + ml),
        thick_dir: 0.0,
        mirror: 1.0,
    }
}

/// Fibula: head and lateral malleolus (ellipsoids); straight.
/// `d`: the dimensions, mm; `ext`: the raw section's extents ([`section_extents`]).
fn fibula(d: &Dimensions, ext: (f64, f64)) -> Model {
    let (l, ap, ml, b) = (d.length, d.ap, d.ml, d.breadth);
    let mut keys = vec![(0.0, [ap * 1.1, ml * 1.1])];
    keys.extend(mid(d, 1.0, 1.05));
    keys.push((l - 0.5 * b, [ap * 1.3, ml * 1.3]));
    Model {
        kind: BoneKind::Fibula,
        shaft_u: [0.6 * b, l - 0.5 * b],
        shaft_keys: keys,
        ext,
        parts: vec![
            ell(
                [0.5 * b, -0.05 * b, 0.05 * b],
                [0.5 * b, 0.42 * b, 0.48 * b],
            ),
            ell(
                [l - 0.75 * b, -0.05 * b, 0.12 * b],
                [0.75 * b, 0.42 * b, 0.36 * b],
            ),
        ],
        cuts: vec![],
        k: 0.25 * b,
        bow: [0.0, 0.0],
        length: l,
        diaphysis_share: 0.70,
        thickness: 0.36 * 0.25 * (ap + ml),
        thick_dir: 0.0,
        mirror: 1.0,
    }
}

/// Humerus: head (sphere), tubercles and proximal metaphysis (ellipsoids,
/// a sphere), distal condyles and epicondyles (spheres, an ellipsoid); straight.
/// `d`: the dimensions, mm; `ext`: the raw section's extents ([`section_extents`]).
fn humerus(d: &Dimensions, ext: (f64, f64)) -> Model {
    let (l, ap, ml, b, h) = (d.length, d.ap, d.ml, d.breadth, d.head);
    let head_c = [0.5 * h, -0.12 * h, -0.22 * h];
    let mut keys = vec![(0.0, [ap * 1.3, ml * 1.3])];
    keys.extend(mid(d, 1.05, 1.0));
    keys.push((l - 0.22 * b, [ap * 0.95, 0.8 * b]));
    Model {
        kind: BoneKind::Humerus,
        shaft_u: [0.9 * h, l - 0.22 * b],
        shaft_keys: keys,
        ext,
        parts: vec![
            sph(head_c, 0.5 * h),
            ell([0.58 * h, 0.05 * h, 0.3 * h], [0.48 * h, 0.3 * h, 0.26 * h]),
            sph([0.72 * h, 0.32 * h, 0.0], 0.15 * h),
            ell([0.95 * h, 0.0, 0.0], [0.7 * h, 0.4 * h, 0.42 * h]),
            sph([l - 0.2 * b, 0.1 * b, 0.2 * b], 0.17 * b),
            ell(
                [l - 0.2 * b, 0.04 * b, -0.1 * b],
                [0.2 * b, 0.2 * b, 0.18 * b],
            ),
            sph([l - 0.3 * b, -0.02 * b, -0.4 * b], 0.1 * b),
            sph([l - 0.3 * b, 0.0, 0.39 * b], 0.08 * b),
        ],
        cuts: vec![],
        k: 0.12 * h,
        bow: [0.0, 0.0],
        length: l,
        diaphysis_share: 0.65,
        thickness: 0.37 * 0.25 * (ap + ml),
        thick_dir: 0.0,
        mirror: 1.0,
    }
}

/// Radius: head and distal end (rounded cylinders), tuberosity (ellipsoid),
/// styloid process (capsule); bowed laterally by 2 % of the length.
/// `d`: the dimensions, mm; `ext`: the raw section's extents ([`section_extents`]).
fn radius(d: &Dimensions, ext: (f64, f64)) -> Model {
    let (l, ap, ml, b, h) = (d.length, d.ap, d.ml, d.breadth, d.head);
    let mut keys = vec![
        (0.0, [ap * 0.75, ml * 0.7]),
        (0.12 * l, [ap * 0.85, ml * 0.85]),
    ];
    keys.extend(mid(d, 0.95, 1.1));
    keys.push((l - 0.3 * b, [ap * 1.8, 0.8 * b]));
    Model {
        kind: BoneKind::Radius,
        shaft_u: [0.25 * h, l - 0.3 * b],
        shaft_keys: keys,
        ext,
        parts: vec![
            rcyl([0.25 * h, 0.0, 0.0], 0.25 * h, 0.5 * h, 0.5 * h, 0.1 * h),
            ell(
                [0.13 * l, 0.1 * ap, -0.35 * ml],
                [0.05 * l, 0.3 * ap, 0.32 * ml],
            ),
            rcyl(
                [l - 0.25 * b, 0.0, 0.0],
                0.2 * b,
                0.34 * b,
                0.46 * b,
                0.08 * b,
            ),
            cap(
                [l - 0.4 * b, 0.0, 0.36 * b],
                [l - 0.07 * b, 0.0, 0.4 * b],
                0.07 * b,
            ),
        ],
        cuts: vec![],
        k: 0.15 * h,
        bow: [0.0, 0.02 * l],
        length: l,
        diaphysis_share: 0.70,
        thickness: 0.45 * 0.25 * (ap + ml),
        thick_dir: 0.0,
        mirror: 1.0,
    }
}

/// Ulna: olecranon and coronoid process (ellipsoids) with the notch between
/// them carved by a cylinder, head (sphere), styloid process (capsule);
/// bowed laterally by 1 % of the length.
/// `d`: the dimensions, mm; `ext`: the raw section's extents ([`section_extents`]).
fn ulna(d: &Dimensions, ext: (f64, f64)) -> Model {
    let (l, ap, ml, b) = (d.length, d.ap, d.ml, d.breadth);
    let mut keys = vec![
        (0.0, [ap * 1.6, ml * 1.5]),
        (0.15 * l, [ap * 1.35, ml * 1.3]),
    ];
    keys.extend(mid(d, 1.05, 0.9));
    keys.push((l - 0.6 * b, [ap * 0.85, ml * 0.9]));
    Model {
        kind: BoneKind::Ulna,
        shaft_u: [0.1 * l, l - 0.6 * b],
        shaft_keys: keys,
        ext,
        parts: vec![
            ell([0.09 * l, -0.15 * b, 0.0], [0.09 * l, 0.95 * b, 0.55 * b]),
            ell([0.16 * l, 0.2 * b, 0.0], [0.05 * l, 0.45 * b, 0.4 * b]),
            sph([l - 0.7 * b, 0.0, 0.0], 0.4 * b),
            cap(
                [l - 0.65 * b, -0.15 * b, -0.28 * b],
                [l - 0.12 * b, -0.15 * b, -0.28 * b],
                0.12 * b,
            ),
        ],
        cuts: vec![Prim::CylY {
            u: 0.075 * l,
            x: 0.6 * b,
            r: 0.45 * b,
        }],
        k: 0.2 * b,
        bow: [0.0, 0.01 * l],
        length: l,
        diaphysis_share: 0.70,
        thickness: 0.46 * 0.25 * (ap + ml),
        thick_dir: 0.0,
        mirror: 1.0,
    }
}
