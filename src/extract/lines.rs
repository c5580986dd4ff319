//! From charted fragment surfaces to a pattern graph.
//!
//! Each layer (the fragments' outer-cortex faces, then their canal faces) is
//! cut by `columns` lines x = const on the unwrapped shaft. Along one column
//! the fragments' faces cover intervals of y; going up, the fragment changes
//! at a fracture line, whose height is the middle of the gap (or overlap)
//! between the two intervals — exact for fragments that mate, the average of
//! both sides for a segmentation. A fracture line is a run of columns with
//! the same change (region below → region above); where the changes of one
//! column differ from the next, the lines that end and start there meet at
//! a node. This is the pattern model's own structure: every line is a
//! function y(x), regions stack from the proximal to the distal fragment.

use super::ExtractError;
use crate::pattern::{Edge, Node, P2};

/// A change of region going up one column: (below, above, y).
pub(super) type Transition = (u32, u32, f64);

/// One layer's columns: the changes going up each column, lowest first.
pub(super) struct Columns {
    pub(super) n: usize,
    pub(super) cols: Vec<Vec<Transition>>,
}

/// An interval of y covered by one region in one column.
#[derive(Clone, Copy, Debug)]
pub(super) struct Span {
    pub(super) region: u32,
    pub(super) lo: f64,
    pub(super) hi: f64,
    /// Distance from the axis at `lo` and at `hi`, mm.
    pub(super) r_lo: f64,
    pub(super) r_hi: f64,
}

/// Where a fragment's fracture surface crosses one column: a segment from
/// `a` to `b`, each (y in units of R, distance from the axis in mm).
#[derive(Clone, Copy, Debug)]
pub(super) struct FractureCut {
    pub(super) region: u32,
    pub(super) a: [f64; 2],
    pub(super) b: [f64; 2],
}

/// Which cortical layer a set of columns is: where the fracture surface is
/// extrapolated to (the periosteal layer lies outward of the fracture
/// surface's samples, the endosteal layer inward).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Side {
    Outer,
    Inner,
}

/// The fracture surface of two fragments that do not mate (a segmentation:
/// rounded edges, a gap of about a voxel) extrapolated to the layer: the
/// height where it meets the layer at `r_layer`, from a straight fit of its
/// height against depth over the cuts of `below` and `above` near `y_mid`
/// that lie deeper than the rounded edge. `None` when too few cuts, or a
/// fit that leaves the neighbourhood of the gap.
fn extrapolate(
    cuts: &[FractureCut],
    below: u32,
    above: u32,
    y_mid: f64,
    gap_r: f64,
    r_layer: f64,
    side: Side,
    radius_mm: f64,
) -> Option<f64> {
    let gap_mm = gap_r.abs() * radius_mm;
    // Out of the rounded edge (about half the gap deep), over 1.5 mm of the wall.
    let d0 = (0.5 * gap_mm).max(0.25);
    let d1 = d0 + 1.5;
    let window = gap_r.abs() + 2.0 * d1 / radius_mm;
    let (mut sw, mut sd, mut sy, mut sdd, mut sdy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut dmin, mut dmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut n = 0usize;
    for c in cuts {
        if c.region != below && c.region != above {
            continue;
        }
        let m = [0.5 * (c.a[0] + c.b[0]), 0.5 * (c.a[1] + c.b[1])];
        if (m[0] - y_mid).abs() > window {
            continue;
        }
        let depth = match side {
            Side::Outer => r_layer - m[1],
            Side::Inner => m[1] - r_layer,
        };
        if !(depth >= d0 && depth <= d1) {
            continue;
        }
        let w = ((c.b[0] - c.a[0]) * radius_mm)
            .hypot(c.b[1] - c.a[1])
            .max(1e-6);
        sw += w;
        sd += w * depth;
        sy += w * m[0];
        sdd += w * depth * depth;
        sdy += w * depth * m[0];
        dmin = dmin.min(depth);
        dmax = dmax.max(depth);
        n += 1;
    }
    if n < 3 || dmax - dmin < 0.3 {
        return None;
    }
    let (md, my) = (sd / sw, sy / sw);
    let var = sdd / sw - md * md;
    if !(var > 1e-9) {
        return None;
    }
    let slope = (sdy / sw - md * my) / var;
    let y0 = my - slope * md;
    if !((y0 - y_mid).abs() <= gap_r.abs() + 0.5 * d1 / radius_mm) {
        return None;
    }
    // The line lies between the two fragments' cortex: kept within the gap,
    // so that column-to-column noise of the fit stays as small as the gap's
    // own (a line that zig-zags by more makes cuts that cross in a face).
    let half = 0.5 * gap_r.abs();
    Some(y0.clamp(y_mid - half, y_mid + half))
}

impl Span {
    /// Widen to cover `s` too (same region), keeping the radii of the ends.
    fn absorb(&mut self, s: &Span) {
        if s.lo < self.lo {
            self.lo = s.lo;
            self.r_lo = s.r_lo;
        }
        if s.hi > self.hi {
            self.hi = s.hi;
            self.r_hi = s.r_hi;
        }
    }
}

impl Columns {
    /// Changes per column from the spans each region's faces cover.
    /// Spans of one region closer than `gap` merge; after sorting, consecutive
    /// spans of the same region merge (a hole in a segmentation). A change
    /// next to the `virtual_region` (a main fragment not given) sits on the
    /// real fragment's edge.
    pub(super) fn from_spans(
        mut spans: Vec<Vec<Span>>,
        gap: f64,
        virtual_region: Option<u32>,
        cuts: Option<(&[Vec<FractureCut>], Side, f64)>,
    ) -> Columns {
        let n = spans.len();
        let mut cols = Vec::with_capacity(n);
        for col in spans.iter_mut() {
            col.sort_by(|a, b| a.region.cmp(&b.region).then(a.lo.total_cmp(&b.lo)));
            let mut merged: Vec<Span> = Vec::with_capacity(col.len());
            for s in col.iter() {
                match merged.last_mut() {
                    Some(m) if m.region == s.region && s.lo <= m.hi + gap => {
                        if s.hi > m.hi {
                            m.hi = s.hi;
                            m.r_hi = s.r_hi;
                        }
                    }
                    _ => merged.push(*s),
                }
            }
            merged.sort_by(|a, b| (a.lo + a.hi).total_cmp(&(b.lo + b.hi)));
            let mut chain: Vec<Span> = Vec::with_capacity(merged.len());
            for s in merged {
                match chain.last_mut() {
                    Some(m) if m.region == s.region => m.absorb(&s),
                    _ => chain.push(s),
                }
            }
            one_span_per_region(&mut chain);
            let ci = cols.len();
            let tr = chain
                .windows(2)
                .map(|w| {
                    let y = if Some(w[1].region) == virtual_region {
                        w[0].hi
                    } else if Some(w[0].region) == virtual_region {
                        w[1].lo
                    } else {
                        let y_mid = 0.5 * (w[0].hi + w[1].lo);
                        let gap_r = w[1].lo - w[0].hi;
                        match cuts {
                            // Fragments that mate exactly meet at the line itself.
                            Some((cuts, side, radius)) if gap_r.abs() > 1e-6 => extrapolate(
                                &cuts[ci],
                                w[0].region,
                                w[1].region,
                                y_mid,
                                gap_r,
                                0.5 * (w[0].r_hi + w[1].r_lo),
                                side,
                                radius,
                            )
                            .unwrap_or(y_mid),
                            _ => y_mid,
                        }
                    };
                    (w[0].region, w[1].region, y)
                })
                .collect();
            cols.push(tr);
        }
        let mut c = Columns { n, cols };
        c.despeckle();
        c
    }

    /// A column whose changes differ from both neighbours while those agree
    /// takes the neighbours' changes (heights averaged): a one-column flicker
    /// of a segmentation is not a junction.
    fn despeckle(&mut self) {
        let n = self.n;
        if n < 3 {
            return;
        }
        let keys = |c: &[Transition]| -> Vec<(u32, u32)> { c.iter().map(|t| (t.0, t.1)).collect() };
        for i in 0..n {
            let (p, q) = ((i + n - 1) % n, (i + 1) % n);
            let (kp, kq, ki) = (
                keys(&self.cols[p]),
                keys(&self.cols[q]),
                keys(&self.cols[i]),
            );
            if kp == kq && ki != kp {
                let avg: Vec<Transition> = self.cols[p]
                    .iter()
                    .zip(&self.cols[q])
                    .map(|(a, b)| (a.0, a.1, 0.5 * (a.2 + b.2)))
                    .collect();
                self.cols[i] = avg;
            }
        }
    }

    /// The first column's x (turns): column c is centred at (c + ½)/n.
    fn x(&self, unwrapped: usize) -> f64 {
        (unwrapped as f64 + 0.5) / self.n as f64
    }
}

/// Make a column's chain of spans (lowest first, neighbours of different
/// regions) visit each region once, as the pattern model's regions stack:
/// while a region comes back, the shortest span of a region that comes
/// back is dropped and equal neighbours merge. A segmentation's staircase
/// along a nearly vertical stretch of a line (a spiral's steep step)
/// otherwise reads as the two fragments alternating up the column.
fn one_span_per_region(chain: &mut Vec<Span>) {
    loop {
        let repeated = |r: u32| chain.iter().filter(|s| s.region == r).count() > 1;
        let Some(k) = (0..chain.len())
            .filter(|&k| repeated(chain[k].region))
            .min_by(|&a, &b| {
                (chain[a].hi - chain[a].lo)
                    .total_cmp(&(chain[b].hi - chain[b].lo))
                    .then(a.cmp(&b))
            })
        else {
            return;
        };
        chain.remove(k);
        let mut merged: Vec<Span> = Vec::with_capacity(chain.len());
        for s in chain.drain(..) {
            match merged.last_mut() {
                Some(m) if m.region == s.region => m.absorb(&s),
                _ => merged.push(s),
            }
        }
        *chain = merged;
    }
}

/// The key of a change within its column: the region pair and how many
/// changes of the same pair lie below it.
type Key = (u32, u32, u32);

fn keyed(col: &[Transition]) -> Vec<(Key, f64)> {
    let mut out: Vec<(Key, f64)> = Vec::with_capacity(col.len());
    for t in col {
        let occ = out.iter().filter(|(k, _)| k.0 == t.0 && k.1 == t.1).count() as u32;
        out.push(((t.0, t.1, occ), t.2));
    }
    out
}

/// One layer's graph: nodes (positions) and lines (node ends, polyline,
/// regions below and above).
#[derive(Clone, Debug)]
pub(super) struct LayerGraph {
    pub(super) nodes: Vec<P2>,
    pub(super) lines: Vec<Line>,
}

#[derive(Clone, Debug)]
pub(super) struct Line {
    pub(super) start: Option<u32>,
    pub(super) end: Option<u32>,
    pub(super) below: u32,
    pub(super) above: u32,
    pub(super) pts: Vec<P2>,
}

struct Run {
    key: Key,
    start: Option<u32>,
    end: Option<u32>,
    pts: Vec<P2>,
    open_begin: bool,
    done: bool,
}

/// Runs of equal changes across the columns, joined at nodes.
pub(super) fn layer_graph(c: &Columns) -> Result<LayerGraph, ExtractError> {
    let n = c.n;
    let keyed_cols: Vec<Vec<(Key, f64)>> = c.cols.iter().map(|k| keyed(k)).collect();
    if keyed_cols.iter().any(|k| k.is_empty()) {
        let i = keyed_cols.iter().position(|k| k.is_empty()).unwrap();
        return Err(ExtractError::Lines(format!(
            "no fracture line at x = {:.3} turns: the fragments do not separate there",
            c.x(i)
        )));
    }
    let same = |a: &[(Key, f64)], b: &[(Key, f64)]| {
        a.len() == b.len() && a.iter().zip(b).all(|(p, q)| p.0 == q.0)
    };
    // Start at a boundary where something changes; none: every line is a loop.
    let b0 = (0..n).find(|&i| !same(&keyed_cols[(i + n - 1) % n], &keyed_cols[i]));
    let Some(b0) = b0 else {
        let lines = keyed_cols[0]
            .iter()
            .enumerate()
            .map(|(j, (k, _))| {
                let mut pts: Vec<P2> = (0..n).map(|i| [c.x(i), keyed_cols[i][j].1]).collect();
                pts.push([pts[0][0] + 1.0, pts[0][1]]);
                Line {
                    start: None,
                    end: None,
                    below: k.0,
                    above: k.1,
                    pts,
                }
            })
            .collect();
        return Ok(LayerGraph {
            nodes: Vec::new(),
            lines,
        });
    };
    let mut nodes: Vec<P2> = Vec::new();
    let mut runs: Vec<Run> = Vec::new();
    let mut open: Vec<(Key, usize)> = Vec::new(); // key → run
    // Nodes made at the first boundary, with the keys that end there.
    let mut first_nodes: Vec<(u32, Vec<Key>)> = Vec::new();
    let mut first_continuing: Vec<Key> = Vec::new();
    for i in 0..n {
        let ci = (b0 + i) % n;
        let prev = &keyed_cols[(ci + n - 1) % n];
        let cur = &keyed_cols[ci];
        let x = c.x(b0 + i);
        let xb = (b0 + i) as f64 / n as f64;
        let cont = |k: &Key, other: &[(Key, f64)]| other.iter().any(|(o, _)| o == k);
        // Gap ids: how many continuing changes lie below.
        let gaps = |col: &[(Key, f64)], other: &[(Key, f64)]| -> Vec<Option<usize>> {
            let mut g = 0;
            col.iter()
                .map(|(k, _)| {
                    if cont(k, other) {
                        g += 1;
                        None
                    } else {
                        Some(g)
                    }
                })
                .collect()
        };
        let gp = gaps(prev, cur);
        let gc = gaps(cur, prev);
        let mut groups: Vec<usize> = gp.iter().chain(&gc).flatten().copied().collect();
        groups.sort_unstable();
        groups.dedup();
        for g in groups {
            let ending: Vec<(Key, f64)> = prev
                .iter()
                .zip(&gp)
                .filter(|(_, x)| **x == Some(g))
                .map(|(k, _)| *k)
                .collect();
            let starting: Vec<(Key, f64)> = cur
                .iter()
                .zip(&gc)
                .filter(|(_, x)| **x == Some(g))
                .map(|(k, _)| *k)
                .collect();
            let ys: Vec<f64> = ending.iter().chain(&starting).map(|k| k.1).collect();
            let y = ys.iter().sum::<f64>() / ys.len() as f64;
            let id = nodes.len() as u32;
            nodes.push([xb, y]);
            if i == 0 {
                first_nodes.push((id, ending.iter().map(|k| k.0).collect()));
            } else {
                for (k, _) in &ending {
                    if let Some(pos) = open.iter().position(|(o, _)| o == k) {
                        let (_, r) = open.remove(pos);
                        runs[r].pts.push([xb, y]);
                        runs[r].end = Some(id);
                        runs[r].done = true;
                    }
                }
            }
            for (k, _) in &starting {
                open.push((*k, runs.len()));
                runs.push(Run {
                    key: *k,
                    start: Some(id),
                    end: None,
                    pts: vec![[xb, y]],
                    open_begin: false,
                    done: false,
                });
            }
        }
        if i == 0 {
            for (k, _) in cur {
                if cont(k, prev) {
                    first_continuing.push(*k);
                    open.push((*k, runs.len()));
                    runs.push(Run {
                        key: *k,
                        start: None,
                        end: None,
                        pts: Vec::new(),
                        open_begin: true,
                        done: false,
                    });
                }
            }
        }
        for (k, y) in cur {
            if let Some((_, r)) = open.iter().find(|(o, _)| o == k) {
                runs[*r].pts.push([x, *y]);
            }
        }
    }
    // Close the runs still open after the last column at the first boundary.
    let mut removed = vec![false; runs.len()];
    for (k, r) in open.clone() {
        if first_continuing.contains(&k) {
            let b = (0..runs.len())
                .find(|&j| runs[j].open_begin && runs[j].key == k)
                .expect("an open beginning for a continuing key");
            if b == r {
                let first = runs[r].pts[0];
                runs[r].pts.push([first[0] + 1.0, first[1]]);
                runs[r].done = true;
            } else {
                let tail: Vec<P2> = runs[b].pts.iter().map(|p| [p[0] + 1.0, p[1]]).collect();
                runs[r].pts.extend(tail);
                runs[r].end = runs[b].end;
                runs[r].done = runs[b].done;
                removed[b] = true;
            }
        } else if let Some((id, _)) = first_nodes.iter().find(|(_, ks)| ks.contains(&k)) {
            let p = nodes[*id as usize];
            runs[r].pts.push([p[0] + 1.0, p[1]]);
            runs[r].end = Some(*id);
            runs[r].done = true;
        }
    }
    let mut lines = Vec::new();
    for (j, r) in runs.into_iter().enumerate() {
        if removed[j] {
            continue;
        }
        if !r.done || r.pts.len() < 2 {
            return Err(ExtractError::Lines(format!(
                "the line between regions {} and {} does not close",
                r.key.0, r.key.1
            )));
        }
        lines.push(Line {
            start: r.start,
            end: r.end,
            below: r.key.0,
            above: r.key.1,
            pts: r.pts,
        });
    }
    Ok(LayerGraph { nodes, lines })
}

/// The two layers' graphs as pattern nodes and edges: each outer line is
/// paired with the inner line between the same regions that overlaps it
/// most in x, and the nodes they end on are paired through them.
pub(super) fn pair_layers(
    outer: &LayerGraph,
    inner: &LayerGraph,
) -> Result<(Vec<Node>, Vec<Edge>), ExtractError> {
    let err = |s: String| Err(ExtractError::Lines(s));
    if outer.lines.len() != inner.lines.len() || outer.nodes.len() != inner.nodes.len() {
        return err(format!(
            "the outer layer has {} lines and {} junctions, the inner layer {} and {}: \
             the layers do not show the same fracture",
            outer.lines.len(),
            outer.nodes.len(),
            inner.lines.len(),
            inner.nodes.len()
        ));
    }
    let span = |l: &Line| (l.pts[0][0], l.pts[l.pts.len() - 1][0]);
    let overlap = |a: (f64, f64), b: (f64, f64)| {
        (-1i32..=1)
            .map(|s| {
                let (b0, b1) = (b.0 + s as f64, b.1 + s as f64);
                (a.1.min(b1) - a.0.max(b0)).max(0.0)
            })
            .fold(0.0, f64::max)
    };
    let mut used = vec![false; inner.lines.len()];
    let mut node_map: Vec<Option<u32>> = vec![None; outer.nodes.len()];
    let mut edges = Vec::with_capacity(outer.lines.len());
    for lo in &outer.lines {
        let best = inner
            .lines
            .iter()
            .enumerate()
            .filter(|(j, li)| !used[*j] && li.below == lo.below && li.above == lo.above)
            .map(|(j, li)| {
                (
                    j,
                    overlap(span(lo), span(li))
                        + 1e-9 * (li.start.is_none() == lo.start.is_none()) as u8 as f64,
                )
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((j, _)) = best else {
            return err(format!(
                "the line between regions {} and {} on the outer layer has no match on the inner layer",
                lo.below, lo.above
            ));
        };
        used[j] = true;
        let li = &inner.lines[j];
        if lo.start.is_none() != li.start.is_none() {
            return err(format!(
                "the line between regions {} and {} is a loop on one layer only",
                lo.below, lo.above
            ));
        }
        for (o, i) in [(lo.start, li.start), (lo.end, li.end)] {
            if let (Some(o), Some(i)) = (o, i) {
                match node_map[o as usize] {
                    None => node_map[o as usize] = Some(i),
                    Some(m) if m == i => {}
                    Some(_) => {
                        return err("the junctions of the two layers do not correspond".into());
                    }
                }
            }
        }
        // The inner polyline shifted by whole turns to sit over the outer one.
        let shift = (lo.pts[0][0] - li.pts[0][0]).round();
        let inner_pts: Vec<P2> = li.pts.iter().map(|p| [p[0] + shift, p[1]]).collect();
        edges.push(Edge {
            start: lo.start,
            end: lo.end,
            outer: lo.pts.clone(),
            inner: inner_pts,
            left: lo.above,
            right: lo.below,
        });
    }
    let mut nodes = Vec::with_capacity(outer.nodes.len());
    for (o, m) in node_map.iter().enumerate() {
        let Some(i) = m else {
            return err(format!("junction {o} ends no line"));
        };
        nodes.push(Node {
            outer: outer.nodes[o],
            inner: inner.nodes[*i as usize],
        });
    }
    // Each edge's inner ends must sit on its nodes' inner positions (up to
    // whole turns): move the polyline ends onto them.
    for e in &mut edges {
        for (node, at_end) in [(e.start, false), (e.end, true)] {
            if let Some(nd) = node {
                let p = nodes[nd as usize].inner;
                let q = if at_end {
                    e.inner.last_mut().unwrap()
                } else {
                    &mut e.inner[0]
                };
                let s = (q[0] - p[0]).round();
                *q = [p[0] + s, p[1]];
            }
        }
    }
    Ok((nodes, edges))
}

/// The inner layer drawn along the outer layer's graph, when the two
/// layers' own graphs differ (a junction that falls between the same two
/// columns on one layer only, a segmentation's noise): each outer line's
/// inner polyline is the inner layer's change between the same regions in
/// the columns the outer line spans (the one nearest the outer line's
/// height where there are several), and each junction's inner position the
/// mean of the inner ends of its lines.
pub(super) fn inner_along_outer(
    outer: &LayerGraph,
    inner: &Columns,
) -> Result<(Vec<Node>, Vec<Edge>), ExtractError> {
    let n = inner.n as f64;
    let mut inner_lines: Vec<Vec<P2>> = Vec::with_capacity(outer.lines.len());
    for l in &outer.lines {
        let (x0, x1) = (l.pts[0][0], l.pts[l.pts.len() - 1][0]);
        let mut pts: Vec<P2> = Vec::new();
        let c0 = (x0 * n - 0.5).ceil() as i64;
        let c1 = (x1 * n - 0.5).floor() as i64;
        let loop_line = l.start.is_none();
        let c1 = if loop_line {
            c0 + inner.n as i64 - 1
        } else {
            c1
        };
        let mut seg = 0usize;
        for c in c0..=c1 {
            let x = (c as f64 + 0.5) / n;
            while seg + 2 < l.pts.len() && l.pts[seg + 1][0] < x {
                seg += 1;
            }
            let (a, b) = (l.pts[seg], l.pts[(seg + 1).min(l.pts.len() - 1)]);
            let y_ref = if b[0] > a[0] {
                a[1] + (b[1] - a[1]) * ((x - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0)
            } else {
                a[1]
            };
            let col = &inner.cols[c.rem_euclid(inner.n as i64) as usize];
            let nearest = |keep: &dyn Fn(&Transition) -> bool| {
                col.iter()
                    .filter(|t| keep(t))
                    .min_by(|p, q| (p.2 - y_ref).abs().total_cmp(&(q.2 - y_ref).abs()))
                    .map(|t| t.2)
            };
            // The same change; else a change out of the same region below or
            // into the same region above (a fragment that does not reach the
            // inner layer there: a thin wedge lost to the voxels, its two
            // lines meeting on the inner layer).
            let y = nearest(&|t| t.0 == l.below && t.1 == l.above)
                .or_else(|| nearest(&|t| t.0 == l.below || t.1 == l.above));
            if let Some(y) = y {
                pts.push([x, y]);
            }
        }
        if pts.is_empty() {
            return Err(ExtractError::Lines(format!(
                "the line between regions {} and {} at x = {:.3} … {:.3} turns, y = {:.2} … {:.2} R \
                 on the outer layer has no counterpart on the inner layer",
                l.below,
                l.above,
                x0,
                x1,
                l.pts.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min),
                l.pts.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max),
            )));
        }
        if loop_line {
            let first = pts[0];
            pts.push([first[0] + 1.0, first[1]]);
        }
        inner_lines.push(pts);
    }
    // Junctions: the mean of their lines' inner ends (x unwrapped near the outer node).
    let mut sum = vec![([0.0f64; 2], 0usize); outer.nodes.len()];
    for (l, pts) in outer.lines.iter().zip(&inner_lines) {
        for (node, p) in [(l.start, pts[0]), (l.end, pts[pts.len() - 1])] {
            if let Some(nd) = node {
                let o = outer.nodes[nd as usize];
                let x = p[0] - (p[0] - o[0]).round();
                let s = &mut sum[nd as usize];
                s.0[0] += x;
                s.0[1] += p[1];
                s.1 += 1;
            }
        }
    }
    let nodes: Vec<Node> = outer
        .nodes
        .iter()
        .zip(&sum)
        .map(|(o, (s, k))| Node {
            outer: *o,
            inner: if *k > 0 {
                [s[0] / *k as f64, s[1] / *k as f64]
            } else {
                *o
            },
        })
        .collect();
    let edges = outer
        .lines
        .iter()
        .zip(inner_lines)
        .map(|(l, mut pts)| {
            if let Some(s) = l.start {
                let p = nodes[s as usize].inner;
                let x = p[0] + (pts[0][0] - p[0]).round();
                pts.insert(0, [x, p[1]]);
            }
            if let Some(e) = l.end {
                let p = nodes[e as usize].inner;
                let last = pts[pts.len() - 1];
                let x = p[0] + (last[0] - p[0]).round();
                pts.push([x, p[1]]);
            }
            Edge {
                start: l.start,
                end: l.end,
                outer: l.pts.clone(),
                inner: pts,
                left: l.above,
                right: l.below,
            }
        })
        .collect();
    Ok((nodes, edges))
}
