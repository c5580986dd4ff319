//! Topology checks: the structure, no crossing or self-intersection of lines
//! on either layer (across the seam too), nodes where three or more regions
//! meet, closed regions, and a consistent stacking of regions along the shaft
//! on both layers.

use super::validate::{Crossing, PROBES, Violation, probe_crossings};
use super::{Layer, P2, Pattern};

fn v(rule: &str, detail: String) -> Violation {
    Violation {
        rule_id: rule.into(),
        measure: "topology".into(),
        item: None,
        value: f64::NAN,
        min: f64::NAN,
        max: f64::NAN,
        detail,
    }
}

/// Check the topology of a pattern; every problem found is returned.
pub fn check_topology(p: &Pattern) -> Vec<Violation> {
    let mut xs = Vec::new();
    check_topology_with(p, &mut xs)
}

/// [`check_topology`], leaving the outer layer's probe crossings in `outer`
/// (sorted by probe and height where a probe meets several lines) for reuse.
pub(crate) fn check_topology_with(p: &Pattern, outer: &mut Vec<Crossing>) -> Vec<Violation> {
    outer.clear();
    let mut out = Vec::new();
    if let Err(e) = p.check_structure() {
        out.push(v("topology.structure", e.0));
        return out;
    }
    // Nodes: at least three edge ends and three distinct regions.
    let mut ends = vec![0u32; p.nodes.len()];
    let mut regs: Vec<Vec<u32>> = vec![Vec::new(); p.nodes.len()];
    for e in &p.edges {
        for n in [e.start, e.end].into_iter().flatten() {
            ends[n as usize] += 1;
            for r in [e.left, e.right] {
                if !regs[n as usize].contains(&r) {
                    regs[n as usize].push(r);
                }
            }
        }
    }
    for (i, (d, r)) in ends.iter().zip(&regs).enumerate() {
        if *d < 3 || r.len() < 3 {
            out.push(v(
                "topology.node",
                format!(
                    "node {i} joins {d} line ends and {} regions; a junction needs three or more",
                    r.len()
                ),
            ));
        }
    }
    // Regions: on at least one edge, with a closed boundary (even node degrees).
    for r in 0..p.regions.len() as u32 {
        let mut deg = vec![0u32; p.nodes.len()];
        let mut any = false;
        for e in p.edges.iter().filter(|e| e.left == r || e.right == r) {
            any = true;
            for n in [e.start, e.end].into_iter().flatten() {
                deg[n as usize] += 1;
            }
        }
        if !any {
            out.push(v(
                "topology.region",
                format!(
                    "region {r} ({}) is bounded by no line",
                    p.regions[r as usize].role.name()
                ),
            ));
        } else if let Some(n) = deg.iter().position(|d| d % 2 == 1) {
            out.push(v(
                "topology.region",
                format!(
                    "the boundary of region {r} ({}) is open at node {n}",
                    p.regions[r as usize].role.name()
                ),
            ));
        }
    }
    for layer in [Layer::Outer, Layer::Inner] {
        crossings(p, layer, &mut out);
        if layer == Layer::Outer {
            stacking(p, layer, &mut out, outer);
        } else {
            let mut xs = Vec::with_capacity(PROBES * 2);
            stacking(p, layer, &mut out, &mut xs);
        }
        if out.len() > 32 {
            break;
        }
    }
    // Layers: each edge runs the same way around the shaft on both.
    for (i, e) in p.edges.iter().enumerate() {
        let span = |l: &[P2]| l[l.len() - 1][0] - l[0][0];
        if (span(&e.outer) - span(&e.inner)).abs() > 0.5 {
            out.push(v(
                "topology.layers",
                format!(
                    "line {i} runs {:.3} turns on the outer layer but {:.3} on the inner",
                    span(&e.outer),
                    span(&e.inner)
                ),
            ));
        }
    }
    out
}

/// Going up at any x the regions must stack consistently: proximal main
/// first, distal main last, each line's lower side the previous line's upper side.
fn stacking(p: &Pattern, layer: Layer, out: &mut Vec<Violation>, xs: &mut Vec<Crossing>) {
    xs.clear();
    probe_crossings(p, layer, PROBES, xs);
    let mut count = [0u32; PROBES];
    for c in xs.iter() {
        count[c.probe as usize] += 1;
    }
    // One line at every probe (a simple fracture): nothing to sort.
    if count.iter().any(|&c| c > 1) {
        xs.sort_unstable_by(|a, b| a.probe.cmp(&b.probe).then(a.y.total_cmp(&b.y)));
    }
    let mut i = 0;
    while i < xs.len() {
        let probe = xs[i].probe;
        let mut j = i;
        while j < xs.len() && xs[j].probe == probe {
            j += 1;
        }
        let run = &xs[i..j];
        let x = (probe as f64 + 0.5) / PROBES as f64;
        let bad = run[0].below != 0
            || run[run.len() - 1].above != 1
            || run.windows(2).any(|w| w[0].above != w[1].below);
        if bad {
            let seq: Vec<String> = run
                .iter()
                .map(|c| format!("{}|line {}|{}", c.below, c.edge, c.above))
                .collect();
            out.push(v(
                "topology.regions",
                format!("{layer:?} layer at x = {x:.3}: going up the regions are {} (must run from 0 to 1 without jumps)", seq.join(" ")),
            ));
            return;
        }
        i = j;
    }
    let present: Option<u32> = count.iter().position(|c| *c == 0).map(|k| k as u32);
    if let Some(pr) = present.as_ref() {
        out.push(v(
            "topology.regions",
            format!(
                "{layer:?} layer: no line at x = {:.3}; the main fragments are not separated",
                (*pr as f64 + 0.5) / PROBES as f64
            ),
        ));
    }
}

#[inline]
fn orient(a: P2, b: P2, c: P2) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Proper crossing of two segments (touching at a point does not count).
#[inline]
fn cross(a: P2, b: P2, c: P2, d: P2) -> bool {
    let eps = 1e-12;
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    if !((o1 > eps && o2 < -eps) || (o1 < -eps && o2 > eps)) {
        return false;
    }
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    (o3 > eps && o4 < -eps) || (o3 < -eps && o4 > eps)
}

fn monotone(l: &[P2]) -> bool {
    l.windows(2).all(|w| w[1][0] > w[0][0]) || l.windows(2).all(|w| w[1][0] < w[0][0])
}

/// Segments of a line sorted by x, as (lo x, hi x, a, b).
fn sorted_segments(l: &[P2], shift: f64, mono: bool) -> Vec<(f64, f64, P2, P2)> {
    let mut s: Vec<(f64, f64, P2, P2)> = l
        .windows(2)
        .map(|w| {
            let a = [w[0][0] + shift, w[0][1]];
            let b = [w[1][0] + shift, w[1][1]];
            (a[0].min(b[0]), a[0].max(b[0]), a, b)
        })
        .collect();
    if mono {
        if s.len() > 1 && s[0].0 > s[1].0 {
            s.reverse();
        }
    } else {
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    s
}

fn range(l: &[P2]) -> (f64, f64) {
    l.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[0]), hi.max(p[0]))
        })
}

type Seg = (f64, f64, P2, P2);

/// Does a segment of `a` cross one of `b` shifted by `sh` turns? Both sorted
/// by their lower x; `both_mono`: both lines x-monotone (merge in O(n + m)).
fn pair_cross(a: &[Seg], b: &[Seg], sh: f64, both_mono: bool) -> bool {
    let shifted = |s: &Seg| {
        (
            s.0 + sh,
            s.1 + sh,
            [s.2[0] + sh, s.2[1]],
            [s.3[0] + sh, s.3[1]],
        )
    };
    if both_mono {
        let (mut ia, mut ib) = (0, 0);
        while ia < a.len() && ib < b.len() {
            let (sa, sb) = (&a[ia], shifted(&b[ib]));
            if sa.1 >= sb.0 && sb.1 >= sa.0 && cross(sa.2, sa.3, sb.2, sb.3) {
                return true;
            }
            if sa.1 < sb.1 { ia += 1 } else { ib += 1 }
        }
        false
    } else {
        a.iter().any(|sa| {
            b.iter().any(|sb| {
                let sb = shifted(sb);
                sb.0 <= sa.1 && sa.0 <= sb.1 && cross(sa.2, sa.3, sb.2, sb.3)
            })
        })
    }
}

fn crossings(p: &Pattern, layer: Layer, out: &mut Vec<Violation>) {
    let lines: Vec<&[P2]> = p.edges.iter().map(|e| e.line(layer)).collect();
    let mono: Vec<bool> = lines.iter().map(|l| monotone(l)).collect();
    let ranges: Vec<(f64, f64)> = lines.iter().map(|l| range(l)).collect();
    let segs: Vec<Vec<Seg>> = if lines.len() > 1 {
        lines
            .iter()
            .zip(&mono)
            .map(|(l, m)| sorted_segments(l, 0.0, *m))
            .collect()
    } else {
        Vec::new()
    };
    for i in 0..lines.len() {
        // Self-intersection: an x-monotone line spanning at most one turn is simple.
        if !mono[i] || ranges[i].1 - ranges[i].0 > 1.0 + 1e-9 {
            for shift in [-1.0, 0.0, 1.0] {
                let a = sorted_segments(lines[i], 0.0, false);
                let b = sorted_segments(lines[i], shift, false);
                let n = a.len();
                let mut hit = false;
                for (ia, sa) in a.iter().enumerate() {
                    for (ib, sb) in b.iter().enumerate() {
                        if shift == 0.0
                            && (ia == ib
                                || ia.abs_diff(ib) == 1
                                || (ia.min(ib) == 0 && ia.max(ib) == n - 1))
                        {
                            continue;
                        }
                        if sb.0 > sa.1 || sa.0 > sb.1 {
                            continue;
                        }
                        if cross(sa.2, sa.3, sb.2, sb.3) {
                            hit = true;
                        }
                    }
                }
                if hit {
                    out.push(v(
                        "topology.self_intersection",
                        format!("line {i} crosses itself on the {layer:?} layer"),
                    ));
                    break;
                }
            }
        }
        for j in i + 1..lines.len() {
            let (ri, rj) = (ranges[i], ranges[j]);
            let s0 = (ri.0 - rj.1).ceil() as i64;
            let s1 = (ri.1 - rj.0).floor() as i64;
            let both = mono[i] && mono[j];
            let hit = (s0..=s1).any(|sh| pair_cross(&segs[i], &segs[j], sh as f64, both));
            if hit {
                out.push(v(
                    "topology.crossing",
                    format!("lines {i} and {j} cross on the {layer:?} layer"),
                ));
            }
        }
    }
}
