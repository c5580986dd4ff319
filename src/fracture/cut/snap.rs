//! Step 2 of cutting one pattern line: snap (approximation / hybrid) where
//! it keeps a valid chain; pin the points around an invalid link and retry;
//! and the chain's validity test (consecutive cut points share one face).

use super::Proto;
use super::zone::VertexFaces;
use rustc_hash::FxHashSet as HashSet;

/// The chain of cut points after snapping `protos` (see [`snap`]) with
/// `threshold` (a fraction of the edge length, > 0): where a snapped chain
/// has a link whose points share no face, the original points around it are
/// pinned (never snapped) and the chain is rebuilt, up to 64 times; `protos`
/// unchanged when no valid chain was found. `tris` are the shell's faces,
/// `zf` the zone faces among them, `used` the vertices already on a cut.
pub(super) fn snap_chain(
    protos: &[Proto],
    threshold: f64,
    tris: &[[u32; 3]],
    zf: &[usize],
    used: &HashSet<u32>,
    vertex_faces: &VertexFaces,
) -> Vec<Proto> {
    let mut pinned = HashSet::default();
    for _ in 0..64 {
        let snapped = snap(protos, threshold, tris, zf, used, &pinned);
        let items: Vec<Proto> = snapped.iter().map(|x| x.0).collect();
        match first_bad_link(&items, vertex_faces) {
            None => return items,
            Some(k) => {
                let (a, b) = (snapped[k].1, snapped[k + 1].1);
                for i in a.saturating_sub(1)..=(b + 1).min(protos.len() - 1) {
                    pinned.insert(i);
                }
            }
        }
    }
    protos.to_vec()
}

/// Snap crossings within `threshold` (a fraction of the edge length) of an
/// edge end, and pattern points as close to a corner, onto that mesh vertex;
/// junctions and vertices already on a cut are never snapped. Crossings of
/// edges at a snapped vertex next to it are absorbed.
fn snap(
    protos: &[Proto],
    threshold: f64,
    tris: &[[u32; 3]],
    zf: &[usize],
    used: &HashSet<u32>,
    pinned: &HashSet<usize>,
) -> Vec<(Proto, usize)> {
    let mut out: Vec<(Proto, usize)> = Vec::with_capacity(protos.len());
    let mut mine: HashSet<u32> = HashSet::default();
    let incident = |p: &Proto, w: u32| match *p {
        Proto::Cross { edge, .. } => edge.0 == w || edge.1 == w,
        _ => false,
    };
    for (n, p) in protos.iter().enumerate() {
        let last = n == protos.len() - 1;
        if pinned.contains(&n) {
            out.push((*p, n));
            continue;
        }
        // (a line's first and last events stay as they are: a closed line
        // repeats its first, a junction is its lines' shared vertex)
        let ends = n == 0 || last;
        let cand = match *p {
            Proto::Cross {
                edge,
                te,
                node: None,
            } if te < threshold && !ends => Some(edge.0),
            Proto::Cross {
                edge,
                te,
                node: None,
            } if te > 1.0 - threshold && !ends => Some(edge.1),
            Proto::Point {
                zf: k,
                bary,
                node: None,
            } if !last && n > 0 => {
                let (i, b) = bary.iter().enumerate().fold((0, f64::MIN), |acc, (i, &b)| {
                    if b > acc.1 { (i, b) } else { acc }
                });
                if b <= 1.0 - threshold && bary.iter().any(|&x| x < threshold) {
                    // Close to an edge but not a corner: drop the point, the
                    // cut runs straight between its neighbours in this face.
                    continue;
                }
                (b > 1.0 - threshold).then(|| tris[zf[k as usize]][i])
            }
            _ => None,
        };
        let prev_is = |w: u32, out: &[(Proto, usize)]| matches!(out.last(), Some((Proto::Vertex { w: v, .. }, _)) if *v == w);
        match cand {
            Some(w) if !used.contains(&w) && (!mine.contains(&w) || prev_is(w, &out)) => {
                if prev_is(w, &out) {
                    continue; // the same vertex again
                }
                // Absorb crossings of edges at w just before it (not the
                // line's first event).
                while out
                    .last()
                    .is_some_and(|q| incident(&q.0, w) && !pinned.contains(&q.1) && q.1 != 0)
                {
                    out.pop();
                }
                mine.insert(w);
                out.push((Proto::Vertex { w, node: None }, n));
            }
            _ => {
                if let Some((Proto::Vertex { w, .. }, _)) = out.last() {
                    if incident(p, *w) && !ends {
                        continue; // absorbed by the vertex before it
                    }
                }
                out.push((*p, n));
            }
        }
    }
    out
}

/// Index of the first consecutive pair that shares no face, if any.
fn first_bad_link(chain: &[Proto], faces: &VertexFaces) -> Option<usize> {
    (0..chain.len().saturating_sub(1)).find(|&k| chain_faces(&chain[k..k + 2], faces).is_none())
}

/// For each consecutive pair of cut points, the zone face holding the
/// segment between them, or `None` when the segment is an existing mesh edge.
/// `None` overall when some pair shares no face (an invalid chain).
pub(super) fn chain_faces(chain: &[Proto], faces: &VertexFaces) -> Option<Vec<Option<u32>>> {
    let faces_of = |p: &Proto| -> Vec<u32> {
        match *p {
            Proto::Point { zf, .. } => vec![zf],
            Proto::Cross { edge, .. } => faces.of_edge(edge.0, edge.1),
            Proto::Vertex { w, .. } => faces.of(w).to_vec(),
        }
    };
    let mut out = Vec::with_capacity(chain.len());
    for w in chain.windows(2) {
        if let (Proto::Vertex { w: a, .. }, Proto::Vertex { w: b, .. }) = (w[0], w[1]) {
            if a == b || faces.of_edge(a, b).len() != 2 {
                return None;
            }
            out.push(None);
            continue;
        }
        // A segment from a snapped vertex along one of its own edges is degenerate.
        for (v, o) in [(w[0], w[1]), (w[1], w[0])] {
            if let (Proto::Vertex { w: a, .. }, Proto::Cross { edge, .. }) = (v, o) {
                if edge.0 == a || edge.1 == a {
                    return None;
                }
            }
        }
        let fa = faces_of(&w[0]);
        let fb = faces_of(&w[1]);
        let common: Vec<u32> = fa.iter().copied().filter(|f| fb.contains(f)).collect();
        if common.len() != 1 {
            return None;
        }
        out.push(Some(common[0]));
    }
    Some(out)
}
