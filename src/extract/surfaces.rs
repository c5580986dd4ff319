//! Which faces of a fragment are the outer cortex, the canal and the
//! fracture surface: its labels when it has them (label 3 is the fracture
//! surface), otherwise from geometry — a face's smoothed normal against the
//! radial direction of the shaft, its depth in the intact cortex when the
//! bone is known, and region growing: the fracture surface is what joins
//! the periosteal to the endosteal surface.

use super::{ExtractError, ShaftFrame};
use crate::bone::AxialCoord;
use crate::mesh::{FaceGrid, Label, Mesh};
use glam::DVec3;

/// How a fragment's surfaces were found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceSource {
    /// From the mesh's face labels.
    Labels,
    /// From geometry (an unlabelled mesh, e.g. a CT segmentation).
    Geometry,
}

/// A fragment with its surfaces found and its vertices charted.
#[derive(Clone, Debug)]
pub struct FragmentSurfaces {
    /// The fragment's name (its file), for messages.
    pub name: String,
    /// The mesh.
    pub mesh: Mesh,
    /// Per face: outer cortex, canal, fracture, or unlabelled (outside the shaft).
    pub labels: Vec<Label>,
    /// Per vertex: (v, φ, r) in the frame, `None` outside its window.
    pub coords: Vec<Option<AxialCoord>>,
    /// How the labels were found.
    pub source: SurfaceSource,
}

/// Normals within this angle of the radial direction are cortical (cos 40°).
const RADIAL_COS: f64 = 0.766;
/// Depth in the cortex (0 outer … 1 canal) beyond which a face cannot be
/// a cortical surface.
const DEPTH_MARGIN: f64 = 0.2;
/// A face whose centroid lies within this distance of the intact bone's
/// cortex, mm, and whose normal is within 45° of the intact face's there
/// ([`ON_INTACT_COS`]) is that cortex. A fracture surface meets the cortex
/// at about a right angle, so only its faces that touch the cortex come
/// this near, and their normals differ.
const ON_INTACT_MM: f64 = 1.0;
/// cos 45°.
const ON_INTACT_COS: f64 = 0.707;

/// Every face's three edges as (undirected edge key, face), sorted: the
/// faces of one edge are consecutive. A sort rather than a map of edges to
/// face lists: no allocation per edge, and several times faster on the
/// hundreds of thousands of faces of a segmentation.
fn sorted_edges(mesh: &Mesh) -> Vec<(u64, u32)> {
    let mut e: Vec<(u64, u32)> = Vec::with_capacity(3 * mesh.triangles.len());
    for (f, t) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            e.push(((a.min(b) as u64) << 32 | a.max(b) as u64, f as u32));
        }
    }
    e.sort_unstable();
    e
}

/// Runs of equal edge keys in [`sorted_edges`]: the faces of each edge.
fn edge_runs(e: &[(u64, u32)]) -> impl Iterator<Item = &[(u64, u32)]> {
    e.chunk_by(|a, b| a.0 == b.0)
}

/// Boundary edges of a mesh (used by one face only): 0 for a closed mesh.
pub fn open_edges(mesh: &Mesh) -> usize {
    edge_runs(&sorted_edges(mesh))
        .filter(|r| r.len() == 1)
        .count()
}

/// Face adjacency across edges shared by exactly two faces.
fn face_neighbours(mesh: &Mesh) -> Vec<Vec<u32>> {
    let mut nb = vec![Vec::with_capacity(3); mesh.triangles.len()];
    for r in edge_runs(&sorted_edges(mesh)) {
        if let [(_, f), (_, g)] = r {
            nb[*f as usize].push(*g);
            nb[*g as usize].push(*f);
        }
    }
    nb
}

/// Find the surfaces of a fragment. `name` names it in errors.
pub fn find_surfaces(
    mesh: Mesh,
    frame: &ShaftFrame,
    name: &str,
) -> Result<FragmentSurfaces, ExtractError> {
    let err = |what: String| ExtractError::Fragment {
        name: name.to_string(),
        what,
    };
    if mesh.triangles.is_empty() {
        return Err(err("the mesh has no faces".into()));
    }
    let open = open_edges(&mesh);
    if open > 0 {
        return Err(err(format!(
            "the mesh is open ({open} boundary edges): a fragment must be a closed surface"
        )));
    }
    let coords = frame.locate_all(&mesh.positions);
    if coords.iter().all(|c| c.is_none()) {
        return Err(err(
            "no vertex lies along the shaft axis: not a fragment of this bone".into(),
        ));
    }
    let labelled = mesh.labels.contains(&Label::Fracture);
    let (labels, source) = if labelled {
        (mesh.labels.clone(), SurfaceSource::Labels)
    } else {
        (
            classify_geometry(&mesh, &coords, frame),
            SurfaceSource::Geometry,
        )
    };
    let has = |l: Label| labels.contains(&l);
    if !has(Label::Canal) {
        return Err(err(
            "no canal surface found (no face faces the shaft axis): not a hollow bone fragment"
                .into(),
        ));
    }
    if !has(Label::Fracture) {
        return Err(err(
            "no fracture surface found between the outer and the canal surface".into(),
        ));
    }
    if !has(Label::OuterCortex) {
        return Err(err("no outer cortical surface found".into()));
    }
    Ok(FragmentSurfaces {
        name: name.to_string(),
        mesh,
        labels,
        coords,
        source,
    })
}

/// Labels of an unlabelled fragment from its geometry.
fn classify_geometry(mesh: &Mesh, coords: &[Option<AxialCoord>], frame: &ShaftFrame) -> Vec<Label> {
    let nv = mesh.positions.len();
    let nf = mesh.triangles.len();
    // Vertex normals (area-weighted), smoothed over the one-ring three times:
    // a segmentation's staircase averages out over about 1.5 voxels.
    let mut vn = vec![DVec3::ZERO; nv];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let n = (b - a).cross(c - a);
        for i in t {
            vn[*i as usize] += n;
        }
    }
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            adj[a as usize].push(b);
        }
    }
    for _ in 0..3 {
        let prev = vn.clone();
        for i in 0..nv {
            let mut s = prev[i].normalize_or_zero() * 2.0;
            for &j in &adj[i] {
                s += prev[j as usize].normalize_or_zero();
            }
            vn[i] = s;
        }
    }
    let radial = |i: usize| -> Option<DVec3> {
        let a = coords[i]?;
        let (c, t, _, _) = frame.centerline.frame_at(a.v);
        let d = mesh.positions[i] - c;
        (d - t * d.dot(t)).try_normalize()
    };
    let rad: Vec<Option<DVec3>> = (0..nv).map(radial).collect();
    // The intact bone's cortex, when known: a face that lies on it and
    // faces the same way is cortex, whatever its angle to the radial
    // direction (crests, ridges and flat walls of real bones).
    let intact = frame.intact.as_deref().and_then(|m| {
        FaceGrid::new(m, |f| {
            matches!(m.labels[f], Label::OuterCortex | Label::Canal)
        })
        .map(|g| (m, g))
    });
    let on_intact = |f: usize, n: DVec3| -> Option<Label> {
        let (m, grid) = intact.as_ref()?;
        let [a, b, c] = mesh.corners(f);
        let (_, g) = grid.nearest_within((a + b + c) / 3.0, ON_INTACT_MM)?;
        let [p, q, r] = m.corners(g as usize);
        let ng = (q - p).cross(r - p).try_normalize()?;
        (n.dot(ng) > ON_INTACT_COS).then(|| m.labels[g as usize])
    };
    let label_of = |f: usize| -> Label {
        let t = &mesh.triangles[f];
        let (mut n, mut r) = (DVec3::ZERO, DVec3::ZERO);
        let mut ok = true;
        let mut depth = 0.0;
        let mut depth_n = 0;
        for &i in t {
            let i = i as usize;
            n += vn[i].normalize_or_zero();
            match rad[i] {
                Some(d) => r += d,
                None => ok = false,
            }
            if let Some(dd) = coords[i].as_ref().and_then(|a| frame.depth(a)) {
                depth += dd;
                depth_n += 1;
            }
        }
        if !ok {
            return Label::Unlabelled;
        }
        let (Some(n), Some(r)) = (n.try_normalize(), r.try_normalize()) else {
            return Label::Unlabelled;
        };
        let c = n.dot(r);
        let deep = depth_n == 3 && {
            let d = depth / 3.0;
            d > DEPTH_MARGIN && d < 1.0 - DEPTH_MARGIN
        };
        if deep {
            Label::Fracture
        } else if c > RADIAL_COS {
            Label::OuterCortex
        } else if c < -RADIAL_COS {
            Label::Canal
        } else {
            on_intact(f, n).unwrap_or(Label::Fracture)
        }
    };
    let labels: Vec<Label> = {
        use rayon::prelude::*;
        (0..nf).into_par_iter().map(label_of).collect()
    };
    // Region growing: a fracture candidate region that does not join the
    // canal to the outer surface is not a fracture (bone ends, the caps of
    // the canal, ridges such as the linea aspera); a small cortical island
    // inside a fracture region is fracture surface.
    let nb = face_neighbours(mesh);
    let mut comp = vec![u32::MAX; nf];
    let mut members: Vec<Vec<u32>> = Vec::new();
    for seed in 0..nf {
        if comp[seed] != u32::MAX {
            continue;
        }
        let id = members.len() as u32;
        let l = labels[seed];
        let mut stack = vec![seed as u32];
        comp[seed] = id;
        let mut list = Vec::new();
        while let Some(f) = stack.pop() {
            list.push(f);
            for &g in &nb[f as usize] {
                if comp[g as usize] == u32::MAX && labels[g as usize] == l {
                    comp[g as usize] = id;
                    stack.push(g);
                }
            }
        }
        members.push(list);
    }
    let largest = |l: Label| {
        members
            .iter()
            .filter(|m| labels[m[0] as usize] == l)
            .map(|m| m.len())
            .max()
            .unwrap_or(0)
    };
    let (big_outer, big_canal) = (largest(Label::OuterCortex), largest(Label::Canal));
    let mut new = labels.clone();
    for m in &members {
        let l = labels[m[0] as usize];
        let mut touches = [false; 4];
        for &f in m {
            for &g in &nb[f as usize] {
                touches[labels[g as usize].code() as usize] = true;
            }
        }
        let relabel = match l {
            Label::Fracture if !(touches[1] && touches[2]) => Some(if touches[2] {
                Label::Canal
            } else {
                Label::OuterCortex
            }),
            Label::OuterCortex if m.len() * 20 < big_outer && !touches[0] => Some(Label::Fracture),
            Label::Canal if m.len() * 20 < big_canal && !touches[0] => Some(Label::Fracture),
            _ => None,
        };
        if let Some(r) = relabel {
            for &f in m {
                new[f as usize] = r;
            }
        }
    }
    // The fracture surface is one or a few large regions: a fracture
    // region under a tenth of the largest (a ridge, the closed end of the
    // canal) is cortex.
    let frac: Vec<&Vec<u32>> = members
        .iter()
        .filter(|m| {
            new[m[0] as usize] == Label::Fracture && labels[m[0] as usize] == Label::Fracture
        })
        .collect();
    let area = |m: &Vec<u32>| -> f64 {
        m.iter()
            .map(|&f| {
                let [a, b, c] = mesh.corners(f as usize);
                crate::mesh::triangle_area(a, b, c)
            })
            .sum()
    };
    let areas: Vec<f64> = frac.iter().map(|m| area(m)).collect();
    let big = areas.iter().copied().fold(0.0, f64::max);
    for (m, a) in frac.iter().zip(&areas) {
        if *a < 0.1 * big {
            for &f in m.iter() {
                new[f as usize] = Label::OuterCortex;
            }
        }
    }
    new
}
