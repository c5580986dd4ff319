//! Samplers for every diaphyseal AO/OTA 2018 type, driven by the rule
//! tables, and rejection sampling against the validation rules and the
//! classifier.
//!
//! Every line is the graph of a function y(x) over its x-interval (a loop
//! covers one whole turn), so at any x the lines are stacked in y; wedge arcs
//! and splitting lines are built between the lines they connect, which keeps
//! the graph planar by construction. The inner layer is the outer one mapped
//! by a strictly increasing function of y (amplitude scaled by the canal
//! ratio, plus a bevel), so both layers have the same topology.

use super::classify::{Classification, classify};
use super::geom::{InnerMap, NH, Saw, Wave, bump, smoothstep};
use super::rules::{Dist, Rules, RulesError};
use super::topology::check_topology_with;
use super::validate::{Check, Measures, Violation, measure_with, validate};
use super::{AoType, Edge, Node, P2, Pattern, Region, Role, Zone};
use crate::vocab::BoneKind;
use rand::{Rng, RngExt};
use std::f64::consts::TAU;

/// Sampling failed.
#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    /// The rule tables are broken.
    #[error(transparent)]
    Rules(#[from] RulesError),
    /// A parameter the sampler needs has no row.
    #[error("sampling.csv has no row for parameter '{parameter}' that applies to {bone} {ao}")]
    MissingParameter {
        /// Bone name.
        bone: &'static str,
        /// Type code.
        ao: &'static str,
        /// Parameter name.
        parameter: &'static str,
    },
    /// No sample passed within the attempt budget.
    #[error(
        "no {bone} {ao} pattern passed the rules in {attempts} attempts; rejected by: {}",
        .rejections.iter().map(|(r, n)| format!("{r} ({n}×)")).collect::<Vec<_>>().join(", ")
    )]
    Impossible {
        /// Bone name.
        bone: &'static str,
        /// Type code.
        ao: &'static str,
        /// Attempts made.
        attempts: u32,
        /// Rule ids that rejected samples, with counts, most frequent first.
        rejections: Vec<(String, u32)>,
    },
}

/// The outcome of checking one pattern: measures, violations, classification.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    /// The measured geometry.
    pub measures: Measures,
    /// Every rule the pattern breaks (empty: accepted).
    pub violations: Vec<Violation>,
    /// What the geometry classifies as.
    pub classification: Classification,
    /// Attempts used to obtain it (1 for a single check).
    pub attempts: u32,
}

impl Report {
    /// No violation.
    pub fn accepted(&self) -> bool {
        self.violations.is_empty()
    }
}

#[derive(Clone, Copy, Debug)]
struct Params {
    points: Dist,
    waviness: Dist,
    irregularity: Dist,
    bevel: Dist,
    ratio: Dist,
    angle: Dist,
    helix: Dist,
    axial: Dist,
    right: Dist,
    wedge_width: Dist,
    wedge_height: Dist,
    wedge_upper: Dist,
    spiral_wedge: Dist,
    wedge_fragments: Dist,
    segment: Dist,
    intermediates: Dist,
    split: Dist,
}

/// A sampler for one bone and type, with its parameters and rules resolved
/// from the tables once (the hot path does no look-ups).
#[derive(Clone, Debug)]
pub struct Engine {
    /// The bone.
    pub bone: BoneKind,
    /// The type.
    pub ao: AoType,
    /// The bone's typical generalized radius, mm (from `radius_mm`).
    pub radius_mm: f64,
    p: Params,
    checks: Vec<Check>,
    zones: [f64; 3],
}

impl Engine {
    /// Resolve the sampler of `ao` on `bone` from `rules`.
    pub fn new(rules: &Rules, bone: BoneKind, ao: AoType) -> Result<Engine, SampleError> {
        let get = |name: &'static str, needed: bool| -> Result<Dist, SampleError> {
            match rules.param(bone, ao, name) {
                Some(r) => Ok(r.dist()),
                None if needed => Err(SampleError::MissingParameter {
                    bone: bone.name(),
                    ao: ao.code(),
                    parameter: name,
                }),
                None => Ok(Dist::constant(0.0)),
            }
        };
        let req = super::rules::required_params(ao);
        let need = |n: &str| req.contains(&n);
        let g = |n: &'static str| get(n, need(n));
        let p = Params {
            points: g("points")?,
            waviness: g("waviness_r")?,
            irregularity: g("irregularity_r")?,
            bevel: g("bevel_r")?,
            ratio: g("inner_radius_ratio")?,
            angle: g("angle_deg")?,
            helix: g("helix_angle_deg")?,
            axial: g("axial_segment_turns")?,
            right: g("p_right_handed")?,
            wedge_width: g("wedge_width_turns")?,
            wedge_height: g("wedge_height_r")?,
            wedge_upper: g("wedge_upper_share")?,
            spiral_wedge: g("p_spiral_wedge")?,
            wedge_fragments: g("wedge_fragments")?,
            segment: g("segment_length_r")?,
            intermediates: g("intermediate_fragments")?,
            split: g("split_width_turns")?,
        };
        let radius_mm = rules
            .param(bone, ao, "radius_mm")
            .map(|r| r.p1)
            .filter(|r| r.is_finite() && *r > 0.0)
            .unwrap_or(10.0);
        let checks = rules
            .checks(bone, ao)
            .into_iter()
            .filter_map(Check::from_row)
            .collect();
        let shares = rules.zone_shares(bone);
        let mut zones = [0.0; 3];
        let mut acc = 0.0;
        for (i, z) in Zone::ALL.iter().enumerate() {
            acc += shares
                .iter()
                .find(|s| s.0 == *z)
                .map(|s| s.1)
                .unwrap_or(0.0);
            zones[i] = acc;
        }
        if acc <= 0.0 {
            zones = [1.0 / 3.0, 2.0 / 3.0, 1.0];
        }
        Ok(Engine {
            bone,
            ao,
            radius_mm,
            p,
            checks,
            zones,
        })
    }

    /// Draw one pattern (not yet validated). Deterministic for a given `rng` state.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Pattern {
        let mut b = Builder::new(self, rng);
        match self.ao {
            AoType::A1 => b.spiral(self, rng),
            AoType::A2 | AoType::A3 => b.planar(self, rng),
            AoType::B2 | AoType::B3 => b.wedge(self, rng),
            AoType::C2 | AoType::C3 => b.segmental(self, rng),
        }
        // Zone from the table, centre uniform within its third.
        let u: f64 = rng.random();
        let zi = self
            .zones
            .iter()
            .position(|&c| u * self.zones[2] < c)
            .unwrap_or(1);
        let centre = (zi as f64 + rng.random_range(0.02..0.98)) / 3.0;
        b.finish(self, centre)
    }

    /// Check a pattern against this engine's rules: topology, measures,
    /// validation limits and the classifier (a class other than `self.ao` is a violation).
    pub fn evaluate(&self, p: &Pattern) -> Report {
        let mut xs = Vec::with_capacity(2 * super::validate::PROBES);
        let mut violations = check_topology_with(p, &mut xs);
        if violations.iter().any(|v| v.rule_id == "topology.structure") {
            // Indices out of range, lines without points, open loops: the
            // measures and the classifier assume a well-formed graph, so
            // the structure violation is the one answer (nothing is measured).
            return Report {
                measures: Measures {
                    radius_mm: self.radius_mm,
                    ..Measures::default()
                },
                violations,
                classification: Classification {
                    ao_type: None,
                    zone: None,
                    reason: "not measured: the pattern's structure is invalid".into(),
                },
                attempts: 1,
            };
        }
        let m = measure_with(p, self.radius_mm, &mut xs);
        if violations.is_empty() {
            validate(&m, &self.checks, &mut violations);
        }
        let c = classify(p, &m);
        if c.ao_type != Some(self.ao) {
            violations.push(Violation {
                rule_id: "classify".into(),
                measure: "ao_type".into(),
                item: None,
                value: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
                detail: match c.ao_type {
                    Some(t) => format!(
                        "sampled as {} but the geometry classifies as {}: {}",
                        self.ao.code(),
                        t.code(),
                        c.reason
                    ),
                    None => format!(
                        "sampled as {} but the geometry is unclassifiable: {}",
                        self.ao.code(),
                        c.reason
                    ),
                },
            });
        }
        Report {
            measures: m,
            violations,
            classification: c,
            attempts: 1,
        }
    }

    /// Sample until a pattern passes every rule and classifies as `self.ao`,
    /// at most `max_attempts` times.
    pub fn sample_valid<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        max_attempts: u32,
    ) -> Result<(Pattern, Report), SampleError> {
        let mut rejections: Vec<(String, u32)> = Vec::new();
        for attempt in 1..=max_attempts.max(1) {
            let p = self.sample(rng);
            let mut r = self.evaluate(&p);
            if r.accepted() {
                r.attempts = attempt;
                return Ok((p, r));
            }
            for v in &r.violations {
                match rejections.iter_mut().find(|x| x.0 == v.rule_id) {
                    Some(x) => x.1 += 1,
                    None => rejections.push((v.rule_id.clone(), 1)),
                }
            }
        }
        rejections.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
        Err(SampleError::Impossible {
            bone: self.bone.name(),
            ao: self.ao.code(),
            attempts: max_attempts.max(1),
            rejections,
        })
    }
}

/// Draw patterns of `ao` for `bone` until one passes every rule and
/// classifies back to `ao`, at most `max_attempts` times.
pub fn sample_valid<R: Rng + ?Sized>(
    ao: AoType,
    bone: BoneKind,
    rules: &Rules,
    rng: &mut R,
    max_attempts: u32,
) -> Result<(Pattern, Report), SampleError> {
    Engine::new(rules, bone, ao)?.sample_valid(rng, max_attempts)
}

struct Builder {
    n: usize,
    map: InnerMap,
    nodes: Vec<Node>,
    edges: Vec<Edge>,
    regions: Vec<Region>,
    params: Vec<(String, f64)>,
    wav: Dist,
    irr: Dist,
}

impl Builder {
    fn new<R: Rng + ?Sized>(e: &Engine, rng: &mut R) -> Builder {
        let n = e.p.points.sample(rng).round().clamp(8.0, 4096.0) as usize;
        let k = e.p.ratio.sample(rng).clamp(0.05, 1.0);
        let bevel = e.p.bevel.sample(rng);
        Builder {
            n,
            map: InnerMap {
                k,
                bevel,
                half: None,
            },
            nodes: Vec::new(),
            edges: Vec::new(),
            regions: vec![
                Region {
                    role: Role::ProximalMain,
                },
                Region {
                    role: Role::DistalMain,
                },
            ],
            params: vec![("inner_radius_ratio".into(), k), ("bevel_r".into(), bevel)],
            wav: e.p.waviness,
            irr: e.p.irregularity,
        }
    }

    fn wave<R: Rng + ?Sized>(&self, rng: &mut R, base: f64, tilt: f64, waviness: bool) -> Wave {
        let mut harm = [(0.0, 0.0); NH];
        for (i, h) in harm.iter_mut().enumerate() {
            let a = if i < 4 {
                if waviness { self.wav.sample(rng) } else { 0.0 }
            } else {
                self.irr.sample(rng)
            };
            *h = (a, rng.random::<f64>());
        }
        Wave {
            base,
            tilt,
            phase: rng.random(),
            harm,
            saw: None,
        }
    }

    fn node(&mut self, p: P2) -> u32 {
        self.nodes.push(Node {
            outer: p,
            inner: [p[0], self.map.apply(p[1])],
        });
        (self.nodes.len() - 1) as u32
    }

    fn push_edge(
        &mut self,
        start: Option<u32>,
        end: Option<u32>,
        outer: Vec<P2>,
        left: u32,
        right: u32,
    ) {
        let inner = outer.iter().map(|p| [p[0], self.map.apply(p[1])]).collect();
        self.edges.push(Edge {
            start,
            end,
            outer,
            inner,
            left,
            right,
        });
    }

    fn region(&mut self, role: Role) -> u32 {
        self.regions.push(Region { role });
        (self.regions.len() - 1) as u32
    }

    /// A closed loop of one wave over a whole turn from `x0`.
    fn loop_points(&self, w: &Wave, x0: f64) -> Vec<P2> {
        let mut pts = Vec::with_capacity(self.n + 1);
        w.grid(x0, 1.0 / self.n as f64, self.n, &mut pts);
        let first = pts[0];
        pts.push([first[0] + 1.0, first[1]]);
        pts
    }

    /// Points of `f` on `[xa, xb]` with about `n` points per turn, ends exact.
    fn span(&self, f: &dyn Fn(f64) -> f64, xa: f64, xb: f64, pa: P2, pb: P2) -> Vec<P2> {
        let m = (((xb - xa) * self.n as f64).ceil() as usize).max(2);
        let dx = (xb - xa) / m as f64;
        let mut pts = Vec::with_capacity(m + 1);
        pts.push(pa);
        for j in 1..m {
            let x = xa + j as f64 * dx;
            pts.push([x, f(x)]);
        }
        pts.push(pb);
        pts
    }

    /// Points of a wave on `[xa, xb]` by the recurrence, ends set to the nodes.
    fn span_wave(&self, w: &Wave, xa: f64, xb: f64, pa: P2, pb: P2) -> Vec<P2> {
        let m = (((xb - xa) * self.n as f64).ceil() as usize).max(2);
        let mut pts = Vec::with_capacity(m + 1);
        w.grid(xa, (xb - xa) / m as f64, m + 1, &mut pts);
        pts[0] = pa;
        pts[m] = pb;
        pts
    }

    /// A2 / A3: one planar-cut sinusoid around the shaft.
    fn planar_wave<R: Rng + ?Sized>(
        &mut self,
        e: &Engine,
        rng: &mut R,
        base: f64,
        name: &str,
    ) -> Wave {
        let angle = e.p.angle.sample(rng).clamp(0.0, 85.0);
        self.params.push((name.into(), angle));
        self.wave(rng, base, angle.to_radians().tan(), true)
    }

    fn planar<R: Rng + ?Sized>(&mut self, e: &Engine, rng: &mut R) {
        let w = self.planar_wave(e, rng, 0.0, "angle_deg");
        let x0 = rng.random::<f64>();
        let pts = self.loop_points(&w, x0);
        self.push_edge(None, None, pts, 1, 0);
    }

    /// The spiral wave: a helix of `helix_angle_deg` over one turn closed by an axial segment.
    fn spiral_wave<R: Rng + ?Sized>(&mut self, e: &Engine, rng: &mut R) -> Wave {
        let helix = e.p.helix.sample(rng).clamp(1.0, 80.0);
        let w = e.p.axial.sample(rng).clamp(0.005, 0.3);
        let right = e.p.right.sample(rng) >= 0.5;
        let rise = TAU * (1.0 - w) * helix.to_radians().tan() * if right { 1.0 } else { -1.0 };
        let x0 = rng.random::<f64>();
        self.params.push(("helix_angle_deg".into(), helix));
        self.params.push(("axial_segment_turns".into(), w));
        self.params.push(("spiral_rise_r".into(), rise));
        // A helicoid fracture surface keeps the pitch in mm through the
        // cortex: the inner spiral has the same heights (no amplitude scale).
        self.map.k = 1.0;
        let mut wave = self.wave(rng, 0.0, 0.0, true);
        wave.saw = Some(Saw { rise, x0, w });
        wave
    }

    /// A1: the helix part and the axial part of one loop, each on its own grid.
    fn spiral<R: Rng + ?Sized>(&mut self, e: &Engine, rng: &mut R) {
        let wave = self.spiral_wave(e, rng);
        let s = wave.saw.expect("spiral");
        let n1 = ((self.n as f64 * (1.0 - s.w)).ceil() as usize).max(4);
        let n2 = ((self.n as f64 * s.w).ceil() as usize).max(3);
        let mut pts = Vec::with_capacity(n1 + n2 + 1);
        wave.grid(s.x0, (1.0 - s.w) / n1 as f64, n1, &mut pts);
        wave.grid(s.x0 + 1.0 - s.w, s.w / n2 as f64, n2, &mut pts);
        let first = pts[0];
        pts.push([first[0] + 1.0, first[1]]);
        self.push_edge(None, None, pts, 1, 0);
    }

    /// B2 / B3: a main line (planar, or spiral for the B2 torsion variant)
    /// with a wedge between two arcs meeting it at two nodes; B3 splits the
    /// wedge by lines from one arc to the other.
    fn wedge<R: Rng + ?Sized>(&mut self, e: &Engine, rng: &mut R) {
        let spiral = e.ao == AoType::B2 && e.p.spiral_wedge.sample(rng) >= 0.5;
        self.params
            .push(("spiral_wedge".into(), f64::from(u8::from(spiral))));
        let f = if spiral {
            self.spiral_wave(e, rng)
        } else {
            self.planar_wave(e, rng, 0.0, "angle_deg")
        };
        let ww = e.p.wedge_width.sample(rng).clamp(0.05, 0.8);
        let h = e.p.wedge_height.sample(rng).max(0.05);
        let share = e.p.wedge_upper.sample(rng).clamp(0.05, 0.95);
        let (hu, hl) = (h * share, h * (1.0 - share));
        let xc = match f.saw {
            // On the helix, away from the axial segment.
            Some(s) => {
                let room = (1.0 - s.w - ww - 0.04).max(0.0);
                s.x0 + 0.02 + ww / 2.0 + rng.random::<f64>() * room
            }
            None => rng.random::<f64>(),
        };
        self.params.push(("wedge_width_turns".into(), ww));
        self.params.push(("wedge_height_r".into(), h));
        let (xa, xb) = (xc - ww / 2.0, xc + ww / 2.0);
        // Arc irregularity, tapered by the bump and kept inside the wedge.
        let irr_l = self.wave(rng, 0.0, 0.0, false);
        let irr_u = self.wave(rng, 0.0, 0.0, false);
        let lower = move |x: f64| {
            let b = bump((x - xa) / ww);
            f.at(x) - hl * b + (irr_l.at(x) * b).clamp(-0.3 * hl * b, 0.3 * hl * b)
        };
        let upper = move |x: f64| {
            let b = bump((x - xa) / ww);
            f.at(x) + hu * b + (irr_u.at(x) * b).clamp(-0.3 * hu * b, 0.3 * hu * b)
        };
        let pa = [xa, f.at(xa)];
        let pb = [xb, f.at(xb)];
        let na = self.node(pa);
        let nb = self.node(pb);
        let main = self.span_wave(&f, xb, xa + 1.0, pb, [pa[0] + 1.0, pa[1]]);
        self.push_edge(Some(nb), Some(na), main, 1, 0);
        let pieces = if e.ao == AoType::B3 {
            e.p.wedge_fragments.sample(rng).round().clamp(2.0, 8.0) as usize
        } else {
            1
        };
        self.params.push(("wedge_fragments".into(), pieces as f64));
        let roles: Vec<u32> = (0..pieces)
            .map(|k| self.region(Role::Wedge(k as u16)))
            .collect();
        // Split lines: (x on the lower arc, x on the upper arc) per split.
        let mut splits: Vec<(f64, f64)> = Vec::with_capacity(pieces.saturating_sub(1));
        let d = (e.p.split.sample(rng) / 2.0).clamp(0.002, 0.3 * ww / pieces as f64);
        for i in 1..pieces {
            let c = xa + ww * (i as f64 + rng.random_range(-0.15..0.15)) / pieces as f64;
            splits.push(if rng.random::<bool>() {
                (c - d, c + d)
            } else {
                (c + d, c - d)
            });
        }
        self.split_between(&lower, &upper, na, nb, pa, pb, &splits, &roles, 0, 1);
    }

    /// Build the lower and upper boundary of a band split into pieces
    /// (`roles.len()` pieces, `splits.len() == roles.len() - 1` splitting
    /// lines, ordered in x), between the nodes `na` (at `pa`) and `nb` (at `pb`).
    #[allow(clippy::too_many_arguments)]
    fn split_between(
        &mut self,
        lower: &dyn Fn(f64) -> f64,
        upper: &dyn Fn(f64) -> f64,
        na: u32,
        nb: u32,
        pa: P2,
        pb: P2,
        splits: &[(f64, f64)],
        roles: &[u32],
        below: u32,
        above: u32,
    ) {
        let mut lo_nodes = vec![(na, pa)];
        let mut up_nodes = vec![(na, pa)];
        for (i, &(xl, xu)) in splits.iter().enumerate() {
            let pl = [xl, lower(xl)];
            let pu = [xu, upper(xu)];
            let nl = self.node(pl);
            let nu = self.node(pu);
            lo_nodes.push((nl, pl));
            up_nodes.push((nu, pu));
            let (left_piece, right_piece) = (roles[i], roles[i + 1]);
            let (x0, x1) = if xl < xu { (xl, xu) } else { (xu, xl) };
            let rising = xl < xu;
            let line = |x: f64| {
                let t = smoothstep((x - x0) / (x1 - x0));
                let s = if rising { t } else { 1.0 - t };
                lower(x) + s * (upper(x) - lower(x))
            };
            let (ps, pe) = if rising { (pl, pu) } else { (pu, pl) };
            let pts = self.span(&line, x0, x1, ps, pe);
            let (ns, ne) = if rising { (nl, nu) } else { (nu, nl) };
            if rising {
                self.push_edge(Some(ns), Some(ne), pts, left_piece, right_piece);
            } else {
                self.push_edge(Some(ns), Some(ne), pts, right_piece, left_piece);
            }
        }
        lo_nodes.push((nb, pb));
        up_nodes.push((nb, pb));
        for (k, w) in lo_nodes.windows(2).enumerate() {
            let pts = self.span(lower, w[0].1[0], w[1].1[0], w[0].1, w[1].1);
            self.push_edge(Some(w[0].0), Some(w[1].0), pts, roles[k], below);
        }
        for (k, w) in up_nodes.windows(2).enumerate() {
            let pts = self.span(upper, w[0].1[0], w[1].1[0], w[0].1, w[1].1);
            self.push_edge(Some(w[0].0), Some(w[1].0), pts, above, roles[k]);
        }
    }

    /// C2 / C3: two complete lines with an intermediate segment between
    /// them; C3 splits the segment by lines from one to the other.
    fn segmental<R: Rng + ?Sized>(&mut self, e: &Engine, rng: &mut R) {
        let len = e.p.segment.sample(rng).max(0.1);
        self.params.push(("segment_length_r".into(), len));
        self.map.half = Some(len / 2.0);
        let f1 = self.planar_wave(e, rng, -len / 2.0, "angle_deg");
        let f2 = self.planar_wave(e, rng, len / 2.0, "angle_deg_2");
        let x0 = rng.random::<f64>();
        if e.ao == AoType::C2 {
            self.params.push(("intermediate_fragments".into(), 1.0));
            let r = self.region(Role::Intermediate(0));
            let lo = self.loop_points(&f1, x0);
            let up = self.loop_points(&f2, x0);
            self.push_edge(None, None, lo, r, 0);
            self.push_edge(None, None, up, 1, r);
            return;
        }
        let m = e.p.intermediates.sample(rng).round().clamp(2.0, 12.0) as usize;
        self.params
            .push(("intermediate_fragments".into(), m as f64));
        let roles: Vec<u32> = (0..m)
            .map(|k| self.region(Role::Intermediate(k as u16)))
            .collect();
        let d = (e.p.split.sample(rng) / 2.0).clamp(0.002, 0.3 / m as f64);
        let mut splits: Vec<(f64, f64)> = Vec::with_capacity(m);
        for i in 0..m {
            let c = x0 + (i as f64 + 0.5 + rng.random_range(-0.15..0.15)) / m as f64;
            splits.push(if rng.random::<bool>() {
                (c - d, c + d)
            } else {
                (c + d, c - d)
            });
        }
        let lower = |x: f64| f1.at(x);
        let upper = |x: f64| f2.at(x);
        // Nodes of each split line.
        let mut ends = Vec::with_capacity(m);
        for &(xl, xu) in &splits {
            let pl = [xl, lower(xl)];
            let pu = [xu, upper(xu)];
            let nl = self.node(pl);
            let nu = self.node(pu);
            ends.push(((nl, pl), (nu, pu)));
        }
        for (i, &(xl, xu)) in splits.iter().enumerate() {
            // Piece i lies between split i and split i + 1.
            let (left_piece, right_piece) = (roles[(i + m - 1) % m], roles[i]);
            let ((nl, pl), (nu, pu)) = ends[i];
            let rising = xl < xu;
            let (x0s, x1s) = if rising { (xl, xu) } else { (xu, xl) };
            // Both lines on one uniform grid (recurrence), blended by a smooth step.
            let mseg = (((x1s - x0s) * self.n as f64).ceil() as usize).max(2);
            let dx = (x1s - x0s) / mseg as f64;
            let (mut lo, mut up) = (Vec::with_capacity(mseg + 1), Vec::with_capacity(mseg + 1));
            f1.grid(x0s, dx, mseg + 1, &mut lo);
            f2.grid(x0s, dx, mseg + 1, &mut up);
            let mut pts: Vec<P2> = lo
                .iter()
                .zip(&up)
                .enumerate()
                .map(|(j, (a, b))| {
                    let t = smoothstep(j as f64 / mseg as f64);
                    let s = if rising { t } else { 1.0 - t };
                    [a[0], a[1] + s * (b[1] - a[1])]
                })
                .collect();
            let (ps, pe) = if rising { (pl, pu) } else { (pu, pl) };
            pts[0] = ps;
            pts[mseg] = pe;
            if rising {
                self.push_edge(Some(nl), Some(nu), pts, left_piece, right_piece);
            } else {
                self.push_edge(Some(nu), Some(nl), pts, right_piece, left_piece);
            }
        }
        for i in 0..m {
            let j = (i + 1) % m;
            let shift = if j == 0 { 1.0 } else { 0.0 };
            let ((nl0, pl0), (nu0, pu0)) = ends[i];
            let ((nl1, pl1), (nu1, pu1)) = ends[j];
            let pl1s = [pl1[0] + shift, pl1[1]];
            let pu1s = [pu1[0] + shift, pu1[1]];
            let lo = self.span_wave(&f1, pl0[0], pl1s[0], pl0, pl1s);
            self.push_edge(Some(nl0), Some(nl1), lo, roles[i], 0);
            let up = self.span_wave(&f2, pu0[0], pu1s[0], pu0, pu1s);
            self.push_edge(Some(nu0), Some(nu1), up, 1, roles[i]);
        }
    }

    fn finish(self, e: &Engine, centre: f64) -> Pattern {
        Pattern {
            ao_type: e.ao,
            nodes: self.nodes,
            edges: self.edges,
            regions: self.regions,
            params: self.params,
            bone: Some(e.bone),
            centre: Some(centre),
        }
    }
}

/// Validate and classify a pattern (the manual-pattern route) against the
/// rules of `bone` and the type it was drawn as.
pub fn check_pattern(rules: &Rules, bone: BoneKind, p: &Pattern) -> Result<Report, SampleError> {
    Ok(Engine::new(rules, bone, p.ao_type)?.evaluate(p))
}

/// What `bonefrac patterns check` prints: [`check_pattern`]'s report with
/// the bone, the type the pattern was drawn as and the full code it classifies as.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PatternCheck {
    /// The bone whose rules applied.
    pub bone: BoneKind,
    /// The type recorded in the pattern.
    pub drawn_as: AoType,
    /// The full code the geometry classifies as (e.g. `32B2(b)`), if any.
    pub classified_as: Option<String>,
    /// No violation.
    pub accepted: bool,
    /// What the geometry classifies as, and why.
    pub classification: Classification,
    /// Every rule the pattern breaks.
    pub violations: Vec<Violation>,
    /// The measured geometry.
    pub measures: Measures,
}

/// Check a pattern as [`check_pattern`] does and gather what
/// `bonefrac patterns check` prints.
pub fn pattern_check(
    rules: &Rules,
    bone: BoneKind,
    p: &Pattern,
) -> Result<PatternCheck, SampleError> {
    let r = check_pattern(rules, bone, p)?;
    Ok(PatternCheck {
        bone,
        drawn_as: p.ao_type,
        classified_as: r.classification.code(bone),
        accepted: r.accepted(),
        classification: r.classification,
        violations: r.violations,
        measures: r.measures,
    })
}
