//! What the shape of an imported bone says about it: its ends and shaft
//! measured on points spread evenly over the surface, relative to the
//! fitted centerline. The measures feed the recognition of the bone kind
//! ([`recognise_kind`]) and the anatomical frame ([`anatomical_frame`]).

use crate::bone::{BoneKind, Centerline, Side};
use crate::mesh::{Mesh, sample_face};
use glam::DVec3;
use serde::Serialize;
use std::f64::consts::PI;

/// Share of the length at each end measured as the end (its head, condyles, …).
const END_SHARE: f64 = 0.15;
/// Share of the length at each end measured as the tip (the outermost points).
const TIP_SHARE: f64 = 0.03;

/// One end of the bone (or the shaft), measured in the planes normal to the long axis.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Zone {
    /// Largest extent across the axis, mm (the breadth).
    pub breadth: f64,
    /// Extent across the axis perpendicular to the breadth, mm (the depth).
    pub depth: f64,
    /// Unit direction of the breadth, normal to the axis.
    pub major: DVec3,
    /// Mean offset of the zone's surface points from the centerline, mm (normal to the axis).
    pub centroid: DVec3,
    /// Offset of the zone's point farthest from the centerline, mm.
    pub far: DVec3,
    /// Mean offset of the tip's points (the outermost `TIP_SHARE` of the length), mm.
    pub tip: DVec3,
    /// The longest edge of the convex hull of the zone's points projected
    /// along the axis (a flat side: the femur's posterior condylar line):
    /// its unit outward normal and its length, mm.
    pub flat: (DVec3, f64),
}

/// The cross product of (a − o) and (b − o): positive when o → a → b turns left.
#[inline]
fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// A monotone stand-in for the angle of (x, y) around the origin, in
/// [0, 4) counter-clockwise from +x (the "diamond angle"); NaN at the origin.
#[inline]
fn diamond_angle(x: f64, y: f64) -> f64 {
    if y >= 0.0 {
        if x >= 0.0 {
            y / (x + y)
        } else {
            1.0 + -x / (y - x)
        }
    } else if x < 0.0 {
        2.0 + -y / (-x - y)
    } else {
        3.0 + x / (x - y)
    }
}

/// Directions whose extreme points make [`InteriorFilter`]'s polygon.
const FILTER_DIRECTIONS: usize = 64;
/// Angular buckets of [`InteriorFilter`] around its centre.
const FILTER_BUCKETS: usize = 256;

/// Points that cannot be vertices of the convex hull of a 2D point set:
/// those strictly inside (farther in than a rounding error from each side)
/// a triangle of the set's hull. The triangles join a point `o` inside the
/// hull (the mean of the polygon's corners) to the sides of a polygon whose
/// corners are points of the set (its extremes along
/// [`FILTER_DIRECTIONS`] directions, of every 4th point); a point is tried
/// against the triangles whose angle around `o` its own meets (angular
/// buckets), so each costs a few cross products (Akl–Toussaint with a finer
/// polygon: most of a densely sampled zone is dropped before the sort).
struct InteriorFilter {
    o: [f64; 2],
    /// The triangles (o, corner i, corner i + 1) of the polygon's corners
    /// (counter-clockwise, consecutive ones distinct).
    tris: Vec<FilterTriangle>,
    /// Bucket b tries the triangles `tris[list[start[b]..start[b + 1]]]`.
    start: Vec<u32>,
    list: Vec<u32>,
}

/// One triangle (o, a, c) of an [`InteriorFilter`], with the rounding
/// margin (mm² of cross product) of each of its sides.
#[derive(Clone, Copy)]
struct FilterTriangle {
    a: [f64; 2],
    c: [f64; 2],
    /// Margins of the sides a → c, o → a and c → o.
    m: [f64; 3],
}

impl InteriorFilter {
    /// The filter of `pts` with rounding margin `margin` (mm from a side);
    /// `None` when its polygon is degenerate (fewer than 3 corners, or `o`
    /// not inside every side by the margin).
    fn new(pts: &[[f64; 2]], margin: f64) -> Option<InteriorFilter> {
        let mut dirs = [[0.0f64; 2]; FILTER_DIRECTIONS];
        for (k, d) in dirs.iter_mut().enumerate() {
            let a = k as f64 / FILTER_DIRECTIONS as f64 * std::f64::consts::TAU;
            *d = [a.cos(), a.sin()];
        }
        let first = *pts.first()?;
        let mut ext = [first; FILTER_DIRECTIONS];
        let mut best = [0.0f64; FILTER_DIRECTIONS];
        for k in 0..FILTER_DIRECTIONS {
            best[k] = dirs[k][0] * first[0] + dirs[k][1] * first[1];
        }
        for &q in pts.iter().step_by(4) {
            for k in 0..FILTER_DIRECTIONS {
                let v = dirs[k][0] * q[0] + dirs[k][1] * q[1];
                if v > best[k] {
                    best[k] = v;
                    ext[k] = q;
                }
            }
        }
        let mut corners: Vec<[f64; 2]> = Vec::with_capacity(FILTER_DIRECTIONS);
        for q in ext {
            if corners.last() != Some(&q) {
                corners.push(q);
            }
        }
        while corners.len() > 1 && corners.first() == corners.last() {
            corners.pop();
        }
        let n = corners.len();
        if n < 3 {
            return None;
        }
        let o = corners
            .iter()
            .fold([0.0, 0.0], |s, c| [s[0] + c[0], s[1] + c[1]]);
        let o = [o[0] / n as f64, o[1] / n as f64];
        let len = |a: [f64; 2], b: [f64; 2]| ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let mut tris = Vec::with_capacity(n);
        for i in 0..n {
            let (a, c) = (corners[i], corners[(i + 1) % n]);
            let t = FilterTriangle {
                a,
                c,
                m: [margin * len(a, c), margin * len(o, a), margin * len(c, o)],
            };
            // Every triangle must turn counter-clockwise by more than the margin.
            if !(cross(a, c, o) > t.m[0]) {
                return None;
            }
            tris.push(t);
        }
        let bucket = |q: [f64; 2]| {
            let t = diamond_angle(q[0] - o[0], q[1] - o[1]);
            ((t * (FILTER_BUCKETS as f64 / 4.0)) as usize).min(FILTER_BUCKETS - 1)
        };
        // Each triangle listed in the buckets its angle meets, one more each side.
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); FILTER_BUCKETS];
        for i in 0..n {
            let (b0, b1) = (bucket(corners[i]), bucket(corners[(i + 1) % n]));
            let span = (b1 + FILTER_BUCKETS - b0) % FILTER_BUCKETS;
            for k in 0..=span + 2 {
                let b = (b0 + FILTER_BUCKETS + k - 1) % FILTER_BUCKETS;
                if lists[b].last() != Some(&(i as u32)) {
                    lists[b].push(i as u32);
                }
            }
        }
        let mut start = Vec::with_capacity(FILTER_BUCKETS + 1);
        let mut list = Vec::new();
        start.push(0);
        for l in lists {
            list.extend(l);
            start.push(list.len() as u32);
        }
        Some(InteriorFilter {
            o,
            tris,
            start,
            list,
        })
    }

    /// Whether `q` lies strictly inside one of the triangles (so is no hull vertex).
    #[inline]
    fn inside(&self, q: [f64; 2]) -> bool {
        let o = self.o;
        let t = diamond_angle(q[0] - o[0], q[1] - o[1]);
        if !t.is_finite() {
            return false;
        }
        let b = ((t * (FILTER_BUCKETS as f64 / 4.0)) as usize).min(FILTER_BUCKETS - 1);
        self.list[self.start[b] as usize..self.start[b + 1] as usize]
            .iter()
            .any(|&i| {
                let t = &self.tris[i as usize];
                cross(t.a, t.c, q) > t.m[0]
                    && cross(o, t.a, q) > t.m[1]
                    && cross(t.c, o, q) > t.m[2]
            })
    }
}

/// The convex hull of 2D points, counter-clockwise without collinear
/// points, as indices into `pts` (of equal points, the first); empty when
/// fewer than 3 distinct points (Andrew's monotone chain). Points that
/// cannot be vertices ([`InteriorFilter`]: most of a densely sampled zone)
/// are dropped before the sort.
fn convex_hull(pts: &[[f64; 2]]) -> Vec<u32> {
    let scale = pts
        .iter()
        .fold(0.0f64, |s, q| s.max(q[0].abs()).max(q[1].abs()));
    let margin = 1e-9 * scale.max(1e-300);
    let filter = InteriorFilter::new(pts, margin);
    monotone_chain(
        pts.iter()
            .enumerate()
            .filter(|(_, q)| filter.as_ref().is_none_or(|f| !f.inside(**q)))
            .map(|(i, q)| (*q, i as u32))
            .collect(),
    )
}

/// Andrew's monotone chain over the candidate points `(point, index)`: the
/// hull's indices counter-clockwise without collinear points (of equal
/// points, the lowest index); empty when fewer than 3 distinct points.
fn monotone_chain(mut p: Vec<([f64; 2], u32)>) -> Vec<u32> {
    // Sorted by x, then y (total order), then index.
    p.sort_unstable_by(|a, b| {
        a.0[0]
            .total_cmp(&b.0[0])
            .then(a.0[1].total_cmp(&b.0[1]))
            .then(a.1.cmp(&b.1))
    });
    p.dedup_by(|b, a| a.0[0].total_cmp(&b.0[0]).is_eq() && a.0[1].total_cmp(&b.0[1]).is_eq());
    if p.len() < 3 {
        return Vec::new();
    }
    let mut hull: Vec<([f64; 2], u32)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let it: Box<dyn Iterator<Item = &([f64; 2], u32)>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in it {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2].0, hull[hull.len() - 1].0, q.0) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull.into_iter().map(|h| h.1).collect()
}

/// The longest edge of the convex hull `hull` (indices into `pts`, as
/// [`convex_hull`] gives them): (outward unit normal, length).
fn longest_hull_edge(pts: &[[f64; 2]], hull: &[u32]) -> ([f64; 2], f64) {
    let n = hull.len();
    let mut best = ([1.0, 0.0], 0.0);
    for i in 0..n {
        let (a, b) = (pts[hull[i] as usize], pts[hull[(i + 1) % n] as usize]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len > best.1 {
            // Counter-clockwise hull: the outward normal is the edge turned clockwise.
            best = ([dy / len, -dx / len], len);
        }
    }
    best
}

/// The measured shape, in the import's frame: `ends[0]` at the long axis's
/// low end (`s0`), `ends[1]` at its high end.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Shape {
    /// Length along the long axis, mm.
    pub length: f64,
    /// The unit long axis (from `ends[0]` to `ends[1]`).
    pub axis: DVec3,
    /// The middle 30 % of the length.
    pub shaft: Zone,
    /// The two ends.
    pub ends: [Zone; 2],
}

/// Offsets (normal to `axis`) of points at axial positions `s`, with the
/// extents along 72 directions: the zone's measures.
fn zone(offsets: &[(DVec3, f64)], axis: DVec3, tip_of: impl Fn(f64) -> bool) -> Zone {
    let (e1, e2) = super::axis::normal_basis(axis);
    let dir = |k: usize| {
        let a = k as f64 / 72.0 * PI;
        e1 * a.cos() + e2 * a.sin()
    };
    // The extents along every direction are those of the points projected
    // normal to the axis, whose largest and smallest value along a direction
    // are at the vertices of their convex hull: only those are visited (a
    // few hundred of the zone's points; all of them when the hull is
    // degenerate).
    let flat2: Vec<[f64; 2]> = offsets
        .iter()
        .map(|(q, _)| [q.dot(e1), q.dot(e2)])
        .collect();
    let hull = convex_hull(&flat2);
    let extreme: Vec<DVec3> = match hull.is_empty() {
        false => hull.iter().map(|&i| offsets[i as usize].0).collect(),
        true => offsets.iter().map(|(q, _)| *q).collect(),
    };
    let extent = |d: DVec3| {
        let (lo, hi) = extreme.iter().fold((f64::MAX, f64::MIN), |(lo, hi), q| {
            (lo.min(q.dot(d)), hi.max(q.dot(d)))
        });
        hi - lo
    };
    let (kmax, breadth) = (0..72)
        .map(|k| (k, extent(dir(k))))
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .unwrap_or((0, 0.0));
    let major = dir(kmax);
    let depth = extent(axis.cross(major));
    let n = offsets.len().max(1) as f64;
    let centroid = offsets.iter().map(|(q, _)| *q).sum::<DVec3>() / n;
    let far = offsets
        .iter()
        .map(|(q, _)| *q)
        .max_by(|a, b| a.length().total_cmp(&b.length()))
        .unwrap_or(DVec3::ZERO);
    let tips: Vec<DVec3> = offsets
        .iter()
        .filter(|(_, s)| tip_of(*s))
        .map(|(q, _)| *q)
        .collect();
    let tip = tips.iter().copied().sum::<DVec3>() / tips.len().max(1) as f64;
    let (nrm, len) = longest_hull_edge(&flat2, &hull);
    let flat = (e1 * nrm[0] + e2 * nrm[1], len);
    Zone {
        breadth,
        depth,
        major,
        centroid,
        far,
        tip,
        flat,
    }
}

/// Faces per parallel job of [`measure`]'s sampling.
const MEASURE_CHUNK: usize = 16_384;

/// Surface per measured point, in units of the squared spacing: the cell of
/// a triangular lattice of that spacing (√3 / 2).
const POINT_AREA: f64 = 0.866_025_403_784_438_6;

/// Measure `mesh` (mm, centred) around the centerline `cl` fitted along the
/// unit `axis` over `[s0, s1]` (mm): points about length/400 apart over the
/// surface, each taken relative to the centerline point at its axial
/// position. The points are those `sample_faces` gives at that spacing,
/// thinned to one per √3/2 spacing² of surface: a running sum of the
/// areas they stand for (each chunk of [`MEASURE_CHUNK`] faces from ½)
/// keeps a point each time it passes a whole number, so a mesh finer than
/// the spacing is measured on as many points as a coarse one (it was one
/// or more per face: 504 k points for a 166 k-face femur, 55 k now). The
/// faces are sampled in parallel chunks joined in face order and the three
/// zones measured in parallel: the numbers are those of one pass.
pub(crate) fn measure(mesh: &Mesh, cl: &Centerline, axis: DVec3, s: [f64; 2]) -> Shape {
    measure_sampled(mesh, cl, axis, s, true)
}

/// [`measure`] on the thinned points (`thin`) or on every point `sample_faces` gives.
fn measure_sampled(mesh: &Mesh, cl: &Centerline, axis: DVec3, s: [f64; 2], thin: bool) -> Shape {
    use rayon::prelude::*;
    let [s0, s1] = s;
    let length = s1 - s0;
    let spacing = length / 400.0;
    let cell = POINT_AREA * spacing * spacing;
    let n = cl.points.len();
    // The centerline's points are evenly spaced along the axis from s0 to s1.
    let centre = |x: f64| {
        let f = ((x - s0) / length * (n - 1) as f64).clamp(0.0, (n - 1) as f64);
        // (f ≥ 0: the cast is its floor)
        let i = (f as usize).min(n - 2);
        let c = cl.points[i].lerp(cl.points[i + 1], f - i as f64);
        c - axis * c.dot(axis)
    };
    type Parts = [Vec<(DVec3, f64)>; 3];
    let nf = mesh.triangles.len();
    let chunks: Vec<Parts> = (0..nf.div_ceil(MEASURE_CHUNK))
        .into_par_iter()
        .map(|c| {
            let faces = c * MEASURE_CHUNK..((c + 1) * MEASURE_CHUNK).min(nf);
            let mut parts: Parts = Default::default();
            let mut sum = 0.5;
            for f in faces {
                let share = if thin {
                    // The face's points stand for its area: none of them is
                    // kept when the sum does not reach the next whole number.
                    let [a, b, c] = mesh.corners(f);
                    let area = 0.5 * (b - a).cross(c - a).length() / cell;
                    if sum + area < 1.0 {
                        sum += area;
                        continue;
                    }
                    let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
                    let k = ((longest / spacing).ceil() as usize).clamp(1, 64);
                    area / (k * k) as f64
                } else {
                    1.0
                };
                sample_face(mesh, f, spacing, |p| {
                    sum += share;
                    if sum < 1.0 {
                        return;
                    }
                    sum -= sum.floor();
                    let x = p.dot(axis);
                    let q = p - axis * x - centre(x);
                    let u = (x - s0) / length;
                    if u < END_SHARE {
                        parts[0].push((q, u));
                    } else if u > 1.0 - END_SHARE {
                        parts[1].push((q, u));
                    } else if (0.35..=0.65).contains(&u) {
                        parts[2].push((q, u));
                    }
                });
            }
            parts
        })
        .collect();
    let join = |k: usize| -> Vec<(DVec3, f64)> {
        let mut all = Vec::with_capacity(chunks.iter().map(|c| c[k].len()).sum());
        for c in &chunks {
            all.extend_from_slice(&c[k]);
        }
        all
    };
    let (shaft, (lo, hi)) = rayon::join(
        || zone(&join(2), axis, |_| false),
        || {
            rayon::join(
                || zone(&join(0), axis, |u| u < TIP_SHARE),
                || zone(&join(1), axis, |u| u > 1.0 - TIP_SHARE),
            )
        },
    );
    Shape {
        length,
        axis,
        shaft,
        ends: [lo, hi],
    }
}

/// The measures of one end, as reported.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EndReport {
    /// Largest extent across the long axis, mm.
    pub breadth_mm: f64,
    /// Extent perpendicular to it, mm.
    pub depth_mm: f64,
    /// Distance of the end's surface centroid from the shaft's axis, mm.
    pub offset_mm: f64,
    /// Distance of the end's point farthest from the shaft's axis, mm.
    pub reach_mm: f64,
}

/// The shape's measures in `ImportReport`: length, shaft, both ends.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ShapeReport {
    /// Length along the long axis, mm.
    pub length_mm: f64,
    /// Shaft breadth over the middle 30 % of the length, mm.
    pub shaft_breadth_mm: f64,
    /// Shaft depth, mm.
    pub shaft_depth_mm: f64,
    /// The proximal end (its outer 15 %).
    pub proximal: EndReport,
    /// The distal end.
    pub distal: EndReport,
}

impl Shape {
    /// The report, with the proximal end `ends[1]` when `flip`.
    pub(crate) fn report(&self, flip: bool) -> ShapeReport {
        let end = |z: &Zone| EndReport {
            breadth_mm: z.breadth,
            depth_mm: z.depth,
            offset_mm: z.centroid.length(),
            reach_mm: z.far.length(),
        };
        let (p, d) = if flip { (1, 0) } else { (0, 1) };
        ShapeReport {
            length_mm: self.length,
            shaft_breadth_mm: self.shaft.breadth,
            shaft_depth_mm: self.shaft.depth,
            proximal: end(&self.ends[p]),
            distal: end(&self.ends[d]),
        }
    }

    /// Mean shaft diameter, mm.
    fn shaft_diameter(&self) -> f64 {
        0.5 * (self.shaft.breadth + self.shaft.depth)
    }
}

/// Which end is proximal and which way is anterior.
#[derive(Clone, Debug)]
pub(crate) struct Orientation {
    /// The proximal end is `ends[1]` (the long axis's high end).
    pub flip: bool,
    /// Unit anterior direction, normal to the long axis.
    pub anterior: DVec3,
    /// How the proximal end was decided.
    pub proximal_source: String,
    /// How the anterior direction was decided.
    pub anterior_source: String,
}

impl Orientation {
    /// The centerline `cl` (fitted from `ends[0]` to `ends[1]`) from the
    /// proximal end, with φ = 0 anterior.
    pub(crate) fn centerline(&self, cl: &Centerline) -> Option<Centerline> {
        let mut pts = cl.points.clone();
        if self.flip {
            pts.reverse();
        }
        Centerline::new(pts, self.anterior)
    }
}
/// `v` made normal to `axis` and unit; `None` when it has (almost) no part normal to it.
fn across(v: DVec3, axis: DVec3) -> Option<DVec3> {
    let w = v - axis * v.dot(axis);
    (w.length() > 1e-9 * v.length().max(1e-300)).then(|| w.normalize())
}

/// "+x", "-0.2,0.9,0.1", … for a direction in a message.
fn show_dir(d: DVec3) -> String {
    for (name, e) in [("x", DVec3::X), ("y", DVec3::Y), ("z", DVec3::Z)] {
        if d.dot(e) > 1.0 - 1e-12 {
            return format!("+{name}");
        }
        if d.dot(e) < -1.0 + 1e-12 {
            return format!("-{name}");
        }
    }
    format!("{:.3},{:.3},{:.3}", d.x, d.y, d.z)
}

/// Which end is proximal from the shape of a `kind`: `Ok((index, why))`
/// when the measure decides, `Err(why not)` otherwise.
fn proximal_from_shape(shape: &Shape, kind: BoneKind) -> Result<(usize, String), String> {
    let [a, b] = &shape.ends;
    let round = |z: &Zone| z.depth / z.breadth.max(1e-9);
    // (measure at ends[0], at ends[1], proximal has the larger, least ratio, what it is)
    let (ma, mb, larger, least, what) = match kind {
        BoneKind::Femur => (
            a.tip.length(),
            b.tip.length(),
            true,
            2.0,
            "the proximal tip (the femoral head) lies off the shaft's axis, the distal one (between the condyles) near it; offsets, mm",
        ),
        BoneKind::Tibia => (
            a.breadth,
            b.breadth,
            true,
            1.2,
            "the tibial plateau is broader than the distal end; breadths, mm",
        ),
        BoneKind::Humerus => (
            round(a),
            round(b),
            true,
            1.3,
            "the humeral head is round, the distal end broad and flat; depth / breadth",
        ),
        BoneKind::Radius => (
            a.breadth,
            b.breadth,
            false,
            1.15,
            "the radial head is narrower than the distal end; breadths, mm",
        ),
        BoneKind::Ulna => (
            a.breadth,
            b.breadth,
            true,
            1.3,
            "the olecranon and coronoid are broader than the ulnar head; breadths, mm",
        ),
        BoneKind::Fibula => {
            return Err(format!(
                "no measure tells the fibular head from the lateral malleolus reliably (breadths {:.1} and {:.1} mm, depth / breadth {:.2} and {:.2})",
                a.breadth,
                b.breadth,
                round(a),
                round(b)
            ));
        }
    };
    let (hi, lo) = (ma.max(mb), ma.min(mb));
    let ratio = hi / lo.max(1e-9);
    let big = if ma >= mb { 0 } else { 1 };
    let idx = if larger { big } else { 1 - big };
    if ratio >= least {
        Ok((
            idx,
            format!("{what} {hi:.2} vs {lo:.2} (ratio {ratio:.2} ≥ {least})"),
        ))
    } else {
        Err(format!(
            "{what} {ma:.2} vs {mb:.2}: ratio {ratio:.2} < {least}"
        ))
    }
}

/// The anterior direction from the shape of a `kind` of `side` whose proximal
/// end is `ends[p]` (unit `up` towards it): `Ok((direction, why))` or `Err(why not)`.
fn anterior_from_shape(
    shape: &Shape,
    kind: BoneKind,
    side: Side,
    p: usize,
    up: DVec3,
) -> Result<(DVec3, String), String> {
    let axis = shape.axis;
    let (prox, dist) = (&shape.ends[p], &shape.ends[1 - p]);
    let d = shape.shaft_diameter();
    // With the medial direction m (unit, normal to the axis): the frame's
    // +x is lateral for a right bone and medial for a left one, y = z × x.
    let from_medial = |m: DVec3, why: String| -> (DVec3, String) {
        let x = match side {
            Side::Right => -m,
            Side::Left => m,
        };
        (
            up.cross(x).normalize(),
            format!("{why}, and the side ({side:?})"),
        )
    };
    // A line (unit `line`) signed by a feature `f` (mm): decisive when the
    // feature's part along the line is at least `least` × the shaft diameter.
    let signed = |line: DVec3, f: DVec3, least: f64, what: &str| -> Result<DVec3, String> {
        let along = f.dot(line);
        if along.abs() >= least * d {
            Ok(if along > 0.0 { line } else { -line })
        } else {
            Err(format!(
                "{what}: {:.1} mm along the line, less than {least} × the shaft's {d:.1} mm",
                along.abs()
            ))
        }
    };
    match kind {
        BoneKind::Femur => {
            // The posterior condylar line: the distal end's longest flat
            // side (the hull's edge across both condyles' backs); anterior
            // is the other way. (It needs no side: the head is not used.)
            let (out, len) = dist.flat;
            if len < 1.2 * d {
                return Err(format!(
                    "the distal end's longest flat side is {len:.1} mm, less than 1.2 × the shaft's {d:.1} mm: no posterior condylar line"
                ));
            }
            let a = across(-out, axis).ok_or("no posterior condylar line")?;
            Ok((
                a,
                format!("normal to the posterior condylar line ({len:.1} mm), away from it"),
            ))
        }
        BoneKind::Tibia => {
            // The plateau's breadth is medio-lateral; the medial malleolus reaches farthest distally.
            let line = across(prox.major, axis).ok_or("no plateau breadth")?;
            let m = signed(
                line,
                dist.tip,
                0.1,
                "the medial malleolus' side of the plateau's line",
            )?;
            Ok(from_medial(
                m,
                "the plateau's breadth medio-lateral, medial towards the medial malleolus".into(),
            ))
        }
        BoneKind::Humerus => {
            // The epicondylar line (the distal breadth); the medial epicondyle
            // reaches farther from the shaft's axis than the lateral one.
            let line = across(dist.major, axis).ok_or("no distal breadth")?;
            let m = signed(
                line,
                dist.far,
                1.0,
                "the medial epicondyle's side of the epicondylar line",
            )?;
            Ok(from_medial(m, "the epicondylar line medio-lateral, medial towards the farther-reaching epicondyle".into()))
        }
        BoneKind::Radius => Err(
            "no rule checked on a real radius (the styloid's side and the distal breadth were not confirmed)".into(),
        ),
        BoneKind::Ulna => Err(
            "no measure found that points anteriorly on real ulnae (the olecranon's offset did not)".into(),
        ),
        BoneKind::Fibula => Err("no shape rule for the fibula's anterior".into()),
    }
}

/// Decide the anatomical frame of a `kind` of `side` with the `shape`: the
/// declared `proximal` and `anterior` directions (file coordinates, unit)
/// where given, else the shape's rules, else the file's axes (the old
/// convention: the proximal end the positive end of the axis's largest
/// coordinate, φ = 0 along the coordinate axis most normal to it), said so
/// in the sources. An error when a declared direction is unusable.
pub(crate) fn orient(
    shape: &Shape,
    kind: BoneKind,
    side: Side,
    proximal: Option<DVec3>,
    anterior: Option<DVec3>,
) -> Result<Orientation, String> {
    let axis = shape.axis;
    let (p, proximal_source) = match proximal {
        Some(dir) => {
            let c = dir.normalize().dot(axis);
            if c.abs() < 0.5f64.sqrt() {
                return Err(format!(
                    "proximal={} is {:.0}° from the long axis (it must be within 45° of it)",
                    show_dir(dir),
                    c.abs().acos().to_degrees()
                ));
            }
            (
                usize::from(c > 0.0),
                format!("declared (proximal={})", show_dir(dir)),
            )
        }
        None => match proximal_from_shape(shape, kind) {
            Ok((i, why)) => (i, format!("shape: {why}")),
            Err(why) => (
                0,
                format!(
                    "assumed: the end the file's axes put up (the shape does not decide: {why}; declare :proximal=)"
                ),
            ),
        },
    };
    // `axis` runs from ends[0] to ends[1].
    let up = if p == 0 { -axis } else { axis };
    let (anterior, anterior_source) = match anterior {
        Some(dir) => {
            let c = dir.normalize().dot(axis);
            if c.abs() > 0.5f64.sqrt() {
                return Err(format!(
                    "anterior={} is {:.0}° from the long axis (it must be at least 45° from it)",
                    show_dir(dir),
                    c.abs().acos().to_degrees()
                ));
            }
            (
                across(dir, axis).unwrap(),
                format!("declared (anterior={})", show_dir(dir)),
            )
        }
        None => match anterior_from_shape(shape, kind, side, p, up) {
            Ok((a, why)) => (a, format!("shape: {why}")),
            Err(why) => {
                let e = [DVec3::X, DVec3::Y, DVec3::Z]
                    .into_iter()
                    .min_by(|a, b| a.dot(axis).abs().total_cmp(&b.dot(axis).abs()))
                    .unwrap();
                (
                    across(e, axis).unwrap(),
                    format!(
                        "assumed: the file's {} (the shape does not decide: {why}; declare :anterior=)",
                        show_dir(e)
                    ),
                )
            }
        },
    };
    Ok(Orientation {
        flip: p == 1,
        anterior,
        proximal_source,
        anterior_source,
    })
}

/// The body side from the shape, where the anterior does not depend on it:
/// a femur whose anterior came from its condyles (`o`) is a right femur
/// when its head (the proximal tip, medial) lies towards −x of the frame
/// (x = anterior × proximal is lateral on a right bone). `None` when the
/// kind has no such rule or the head lies within 30° of the sagittal plane.
pub(crate) fn side_from_shape(
    shape: &Shape,
    kind: BoneKind,
    o: &Orientation,
) -> Option<(Side, String)> {
    if kind != BoneKind::Femur || !o.anterior_source.starts_with("shape") {
        return None;
    }
    let p = usize::from(o.flip);
    let up = if p == 0 { -shape.axis } else { shape.axis };
    let head = across(shape.ends[p].tip, shape.axis)?;
    let x = o.anterior.cross(up);
    let c = head.dot(x);
    if c.abs() < 0.5 {
        return None;
    }
    let side = if c < 0.0 { Side::Right } else { Side::Left };
    Some((
        side,
        format!(
            "shape (the femoral head lies {:.0}° towards the {} of the sagittal plane)",
            c.abs().asin().to_degrees(),
            if c < 0.0 {
                "−x (medial of a right femur)"
            } else {
                "+x (medial of a left femur)"
            }
        ),
    ))
}

/// The bone kind from the shape, when the measures decide it: `Ok((kind, why))`
/// or `Err(the measures)`. With d the shaft's mean diameter, the ends'
/// breadth B, depth D and reach (farthest point from the shaft's axis), the
/// tip offset (of the outermost 3 % of the length) and the length L, each
/// kind has one rule, and exactly one must hold:
/// - fibula: slender (L ≥ 21 d) with narrow ends (B ≤ 2.5 d);
/// - femur: an end whose tip lies off the axis (≥ 1.2 d: the head) and
///   reaches far (≥ 2 d), L ≥ 300 mm;
/// - humerus: one end broad and flat (B ≥ 2.3 d, D ≤ 0.6 B: the
///   epicondyles), the other broad (≥ 2 d) and round (D ≥ 0.65 B: the
///   head), no tip off the axis (< 1.2 d);
/// - tibia: one end broad (≥ 2.4 d), the other narrower (≥ 1.6 d, 1.25 × less:
///   the plateau and the ankle), both round (D ≥ 0.65 B), L ≥ 280 mm, no head;
/// - ulna: the broader end reaches far (≥ 1.55 d: the olecranon), the
///   other is narrow (< 1.6 d), L < 330 mm;
/// - radius: the broader end reaches less (< 1.55 d) and is not flat
///   (D ≥ 0.62 B), not slender (L < 21 d), L < 330 mm.
pub(crate) fn recognise_kind(shape: &Shape) -> Result<(BoneKind, String), String> {
    let d = shape.shaft_diameter().max(1e-9);
    let l = shape.length;
    let [a, b] = &shape.ends;
    let (big, small) = if a.breadth >= b.breadth {
        (a, b)
    } else {
        (b, a)
    };
    let round = |z: &Zone| z.depth / z.breadth.max(1e-9);
    let tip = a.tip.length().max(b.tip.length()) / d;
    let reach = a.far.length().max(b.far.length()) / d;
    let (bb, bs) = (big.breadth / d, small.breadth / d);
    let flat_round = |f: &Zone, r: &Zone| {
        f.breadth >= 2.3 * d && round(f) <= 0.6 && r.breadth >= 2.0 * d && round(r) >= 0.65
    };
    let rules = [
        (BoneKind::Fibula, l >= 21.0 * d && bb <= 2.5),
        (BoneKind::Femur, tip >= 1.2 && reach >= 2.0 && l >= 300.0),
        (
            BoneKind::Humerus,
            (flat_round(a, b) || flat_round(b, a)) && tip < 1.2,
        ),
        (
            BoneKind::Tibia,
            bb >= 2.4
                && bs >= 1.6
                && bb >= 1.25 * bs
                && round(a) >= 0.65
                && round(b) >= 0.65
                && l >= 280.0
                && tip < 1.2,
        ),
        (
            BoneKind::Ulna,
            big.far.length() >= 1.55 * d && bs < 1.6 && l < 330.0,
        ),
        (
            BoneKind::Radius,
            big.far.length() < 1.55 * d && round(big) >= 0.62 && l < 21.0 * d && l < 330.0,
        ),
    ];
    let hits: Vec<BoneKind> = rules.iter().filter(|r| r.1).map(|r| r.0).collect();
    let measures = format!(
        "L {l:.0} mm = {:.1} d (d {d:.1} mm), ends B {:.1} d / {:.1} d, D/B {:.2} / {:.2}, reach {reach:.2} d, tip {tip:.2} d",
        l / d,
        bb,
        bs,
        round(big),
        round(small)
    );
    match hits[..] {
        [k] => Ok((k, format!("shape ({measures})"))),
        [] => Err(format!("no bone's rule holds: {measures}")),
        _ => Err(format!(
            "the rules of {} all hold: {measures}",
            hits.iter().map(|k| k.name()).collect::<Vec<_>>().join(", ")
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::super::{axis, slicer, weld};
    use super::*;
    use crate::bone::procedural::{ProceduralSpec, procedural_bone};
    use crate::bone::{BoneKind, Side};
    use crate::mesh::Label;

    /// The shape of a mesh in mm as the import measures it.
    fn shape_of(mesh: &Mesh) -> Shape {
        let (welded, _, _) = weld::weld(mesh, weld::weld_tolerance(mesh, 1e-7));
        let mut m = welded;
        let long = axis::long_axis(&m);
        for p in &mut m.positions {
            *p -= long.mean;
        }
        let sl = slicer::Slicer::new(&m, long.axis);
        let cl = axis::fit_centerline(
            &sl,
            long.axis,
            [long.s0, long.s1],
            long.s1 - long.s0,
            std::path::Path::new("x"),
        )
        .unwrap();
        measure(&m, &cl, long.axis, [long.s0, long.s1])
    }

    /// What `zone` gave before it visited only the hull's vertices: the
    /// extents over every point, the hull of the sorted, deduplicated points.
    fn zone_over_every_point(
        offsets: &[(DVec3, f64)],
        axis: DVec3,
    ) -> (f64, f64, DVec3, (DVec3, f64)) {
        let (e1, e2) = crate::bone::import::axis::normal_basis(axis);
        let dir = |k: usize| {
            let a = k as f64 / 72.0 * PI;
            e1 * a.cos() + e2 * a.sin()
        };
        let extent = |d: DVec3| {
            let (lo, hi) = offsets
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), (q, _)| {
                    (lo.min(q.dot(d)), hi.max(q.dot(d)))
                });
            hi - lo
        };
        let (kmax, breadth) = (0..72)
            .map(|k| (k, extent(dir(k))))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            .unwrap();
        let major = dir(kmax);
        let depth = extent(axis.cross(major));
        let mut p: Vec<[f64; 2]> = offsets
            .iter()
            .map(|(q, _)| [q.dot(e1), q.dot(e2)])
            .collect();
        p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        p.dedup();
        let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
            (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        };
        let mut hull: Vec<[f64; 2]> = Vec::new();
        for pass in 0..2 {
            let start = hull.len();
            let order: Vec<[f64; 2]> = if pass == 0 {
                p.clone()
            } else {
                p.iter().rev().copied().collect()
            };
            for q in order {
                while hull.len() >= start + 2
                    && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            hull.pop();
        }
        let mut best = ([1.0, 0.0], 0.0);
        for i in 0..hull.len() {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = (dx * dx + dy * dy).sqrt();
            if len > best.1 {
                best = ([dy / len, -dx / len], len);
            }
        }
        (
            breadth,
            depth,
            major,
            (e1 * best.0[0] + e2 * best.0[1], best.1),
        )
    }

    /// The monotone chain over every point (no filter).
    fn hull_of_every_point(pts: &[[f64; 2]]) -> Vec<u32> {
        monotone_chain(
            pts.iter()
                .enumerate()
                .map(|(i, q)| (*q, i as u32))
                .collect(),
        )
    }

    #[test]
    fn the_interior_filter_keeps_every_hull_vertex() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(13);
        for case in 0..400 {
            let n = rng.random_range(1..3000usize);
            let centre = [rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0)];
            let pts: Vec<[f64; 2]> = (0..n)
                .map(|_| {
                    let a = rng.random_range(0.0..std::f64::consts::TAU);
                    let r: f64 = match case % 5 {
                        // a thin ring (a shaft's outline), a disc, a square grid with
                        // duplicates and collinear points, a segment, a few points
                        0 => rng.random_range(14.0..15.0),
                        1 => rng.random_range(0.0..20.0),
                        _ => 0.0,
                    };
                    match case % 5 {
                        0 | 1 => [centre[0] + r * a.cos(), centre[1] + 0.6 * r * a.sin()],
                        2 => [
                            centre[0] + rng.random_range(0..12) as f64 * 0.5,
                            centre[1] + rng.random_range(0..9) as f64 * 0.5,
                        ],
                        3 => {
                            let t = rng.random_range(0..50) as f64;
                            [centre[0] + 0.25 * t, centre[1] - 0.5 * t]
                        }
                        _ => [rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)],
                    }
                })
                .take(if case % 5 == 4 { n.min(6) } else { n })
                .collect();
            assert_eq!(convex_hull(&pts), hull_of_every_point(&pts), "case {case}");
            if case % 5 == 1 && n > 1000 {
                // Most of a disc is dropped before the sort.
                let f = InteriorFilter::new(&pts, 1e-9 * 70.0).unwrap();
                assert!(f.tris.len() >= 8);
                let kept = pts.iter().filter(|q| !f.inside(**q)).count();
                assert!(kept < n / 10, "case {case}: {kept} of {n} kept");
            }
        }
    }

    #[test]
    fn zones_from_the_hull_vertices_measure_what_every_point_measures() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("bones");
        let mut meshes: Vec<(String, Mesh)> = [
            "opensim_femur_r.stl",
            "opensim_tibia_r.stl",
            "opensim_ulna_r.stl",
            "llp26_femur_l_mean.ply",
        ]
        .iter()
        .map(|f| {
            (
                f.to_string(),
                crate::mesh::io::read_mesh(&dir.join(f)).unwrap(),
            )
        })
        .collect();
        let fine = crate::mesh::subdivide(&meshes[3].1, 3);
        meshes.push(("llp26 femur ×9".into(), fine));
        let mut spec = ProceduralSpec::new(BoneKind::Humerus);
        spec.resolution = crate::bone::Resolution::Triangles(30_000);
        meshes.push((
            "procedural humerus".into(),
            procedural_bone(&spec).unwrap().mesh,
        ));
        for (name, mesh) in &meshes {
            let long = axis::long_axis(mesh);
            let (pts, _) = crate::mesh::sample_faces(mesh, |_| true, (long.s1 - long.s0) / 400.0);
            let all: Vec<(DVec3, f64)> = pts
                .iter()
                .map(|p| {
                    let d = *p - long.mean;
                    let x = d.dot(long.axis);
                    (d - long.axis * x, (x - long.s0) / (long.s1 - long.s0))
                })
                .collect();
            let low: Vec<_> = all.iter().copied().filter(|o| o.1 < 0.15).collect();
            let mid: Vec<_> = all
                .iter()
                .copied()
                .filter(|o| (0.35..=0.65).contains(&o.1))
                .collect();
            for (part, offsets) in [("all", &all), ("low end", &low), ("middle", &mid)] {
                let z = zone(offsets, long.axis, |_| false);
                let (breadth, depth, major, flat) = zone_over_every_point(offsets, long.axis);
                let what = format!("{name}, {part}");
                assert_eq!(z.major, major, "{what}");
                assert_eq!((z.breadth, z.depth), (breadth, depth), "{what}");
                assert_eq!(z.flat, flat, "{what}");
            }
        }
    }

    #[test]
    fn thinned_measures_are_the_dense_ones_within_the_spacing() {
        // measure() keeps one point per √3/2 spacing² of surface; on every
        // shared mesh (each component), a subdivided one and procedural
        // bones its measures stay within the spacing of those on every point
        // sample_faces gives, and decide the kind and the frame alike.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("bones");
        let mut meshes: Vec<(String, Mesh, Option<BoneKind>)> = Vec::new();
        for f in std::fs::read_dir(&dir).unwrap() {
            let f = f.unwrap().path();
            let ext = f.extension().and_then(|e| e.to_str()).unwrap_or("");
            if !["stl", "ply", "obj"].contains(&ext) {
                continue;
            }
            let raw = crate::mesh::io::read_mesh(&f).unwrap();
            let (welded, _, _) = weld::weld(&raw, weld::weld_tolerance(&raw, 1e-7));
            let (comp, n) = crate::mesh::connected_components(&welded);
            let name = f.file_name().unwrap().to_string_lossy().to_string();
            for c in 0..n as u32 {
                let kind = BoneKind::ALL
                    .into_iter()
                    .filter(|k| name.contains(k.name()))
                    .nth(c as usize);
                meshes.push((
                    format!("{name}#{c}"),
                    welded.select_faces(|f| comp[f] == c),
                    kind,
                ));
            }
        }
        let llp = crate::mesh::io::read_mesh(&dir.join("llp26_femur_l_mean.ply")).unwrap();
        meshes.push((
            "llp26 femur ×25".into(),
            crate::mesh::subdivide(&llp, 5),
            Some(BoneKind::Femur),
        ));
        for kind in [BoneKind::Humerus, BoneKind::Tibia, BoneKind::Femur] {
            let mut spec = ProceduralSpec::new(kind);
            spec.resolution = crate::bone::Resolution::Triangles(60_000);
            let b = procedural_bone(&spec).unwrap();
            let outer = b
                .mesh
                .select_faces(|f| b.mesh.labels[f] == Label::OuterCortex);
            meshes.push((format!("procedural {kind:?}"), outer, Some(kind)));
        }
        assert!(meshes.len() >= 12, "{}", meshes.len());
        let angle = |a: DVec3, b: DVec3| a.angle_between(b).to_degrees();
        for (name, mesh, kind) in &meshes {
            let (welded, _, _) = weld::weld(mesh, weld::weld_tolerance(mesh, 1e-7));
            let mut m = welded;
            let long = axis::long_axis(&m);
            for p in &mut m.positions {
                *p -= long.mean;
            }
            let sl = slicer::Slicer::new(&m, long.axis);
            let s = [long.s0, long.s1];
            let len = long.s1 - long.s0;
            let cl =
                axis::fit_centerline(&sl, long.axis, s, len, std::path::Path::new("x")).unwrap();
            let thin = measure_sampled(&m, &cl, long.axis, s, true);
            let dense = measure_sampled(&m, &cl, long.axis, s, false);
            let h = len / 400.0;
            for (part, a, b) in [
                ("shaft", &thin.shaft, &dense.shaft),
                ("end 0", &thin.ends[0], &dense.ends[0]),
                ("end 1", &thin.ends[1], &dense.ends[1]),
            ] {
                let what = format!("{name}, {part}: thinned {a:?}, dense {b:?}");
                assert!((a.breadth - b.breadth).abs() <= 2.0 * h, "{what}");
                assert!((a.depth - b.depth).abs() <= 2.0 * h, "{what}");
                assert!((a.far.length() - b.far.length()).abs() <= 2.0 * h, "{what}");
                // (means: the dense points are one or more per face, so
                // where the faces are small they weigh more than their area)
                let mean_tol = (2.0 * h).max(0.15 * b.breadth);
                assert!(a.centroid.distance(b.centroid) <= mean_tol, "{what}");
                assert!(a.tip.distance(b.tip) <= mean_tol, "{what}");
                // (the longest hull edge's direction matters where it is the
                // femur's posterior condylar line: the anterior, below)
                assert!((a.flat.1 - b.flat.1).abs() <= 3.0 * h, "{what}");
            }
            let (kt, kd) = (recognise_kind(&thin), recognise_kind(&dense));
            assert_eq!(
                kt.as_ref().ok().map(|k| k.0),
                kd.as_ref().ok().map(|k| k.0),
                "{name}"
            );
            if let Some(kind) = kind {
                for side in [Side::Left, Side::Right] {
                    let (ot, od) = (
                        orient(&thin, *kind, side, None, None).unwrap(),
                        orient(&dense, *kind, side, None, None).unwrap(),
                    );
                    assert_eq!(ot.flip, od.flip, "{name}");
                    assert_eq!(
                        ot.anterior_source.split(':').next(),
                        od.anterior_source.split(':').next(),
                        "{name}"
                    );
                    let a = angle(ot.anterior, od.anterior);
                    assert!(a <= 3.0, "{name}: anterior {a:.2}° apart");
                }
            }
        }
    }

    fn show_frame(name: &str, s: &Shape, kind: BoneKind, side: Side) {
        let k = recognise_kind(s);
        let o = orient(s, kind, side, None, None).unwrap();
        let p = if o.flip { 1 } else { 0 };
        let up = if p == 0 { -s.axis } else { s.axis };
        let dist = &s.ends[1 - p];
        let post = across(dist.centroid, s.axis).unwrap_or(DVec3::ZERO);
        eprintln!(
            "   kind {:?}\n   up {:.2} anterior {:.2} (cos to -distal flat {:.2} len {:.1}, -prox flat {:.2} len {:.1}; -distal centroid {:.2}, to -prox tip {:.2})\n   {}\n   {}",
            k.map(|x| x.0),
            up,
            o.anterior,
            -dist.flat.0.dot(o.anterior),
            dist.flat.1,
            -s.ends[p].flat.0.dot(o.anterior),
            s.ends[p].flat.1,
            -post.dot(o.anterior),
            -across(s.ends[p].tip, s.axis)
                .unwrap_or(DVec3::ZERO)
                .dot(o.anterior),
            o.proximal_source,
            o.anterior_source
        );
        let _ = name;
    }

    fn show(name: &str, s: &Shape) {
        let z = |z: &Zone| {
            format!(
                "B {:5.1} D {:5.1} c {:5.1} far {:5.1} tip {:5.1}",
                z.breadth,
                z.depth,
                z.centroid.length(),
                z.far.length(),
                z.tip.length()
            )
        };
        eprintln!(
            "{name:28} L {:5.1} shaft {:4.1}x{:4.1} | s0 {} | s1 {}",
            s.length,
            s.shaft.breadth,
            s.shaft.depth,
            z(&s.ends[0]),
            z(&s.ends[1])
        );
    }

    #[test]
    #[ignore]
    fn print_shapes() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("bones");
        for name in [
            "opensim_femur_r.stl",
            "opensim_tibia_r.stl",
            "opensim_fibula_r.stl",
            "opensim_humerus_r.stl",
            "opensim_radius_r.stl",
            "opensim_ulna_r.stl",
            "llp26_femur_l_mean.ply",
            "llp26_femur_l_sample1.ply",
            "llp26_tibia_fibula_l_mean.ply",
        ] {
            let raw = crate::mesh::io::read_mesh(&dir.join(name)).unwrap();
            let (welded, _, _) = weld::weld(&raw, weld::weld_tolerance(&raw, 1e-7));
            let (comp, n) = crate::mesh::connected_components(&welded);
            for c in 0..n as u32 {
                let m = welded.select_faces(|f| comp[f] == c);
                let sh = shape_of(&m);
                show(&format!("{name}#{c}"), &sh);
                let kind = if name.contains("femur") {
                    BoneKind::Femur
                } else if name.contains("tibia") {
                    [BoneKind::Tibia, BoneKind::Fibula][c as usize]
                } else {
                    BoneKind::ALL
                        .into_iter()
                        .find(|k| name.contains(k.name()))
                        .unwrap()
                };
                let side = if name.contains("_l_") {
                    Side::Left
                } else {
                    Side::Right
                };
                show_frame(name, &sh, kind, side);
            }
        }
        for kind in BoneKind::ALL {
            for seed in 0..3 {
                let mut sp = ProceduralSpec::new(kind);
                sp.seed = seed;
                sp.side = if seed == 1 { Side::Left } else { Side::Right };
                let b = procedural_bone(&sp).unwrap();
                let outer = b
                    .mesh
                    .select_faces(|f| b.mesh.labels[f] == Label::OuterCortex);
                let sh = shape_of(&outer);
                show(&format!("proc {kind:?} {seed}"), &sh);
                show_frame("", &sh, kind, sp.side);
            }
        }
    }
}
