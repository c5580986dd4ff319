//! The first steps of the import: weld the vertices of the mesh as read and
//! pick the component to import.

use super::{ImportError, ImportOptions};
use crate::mesh::{Mesh, Problem, connected_components};
use glam::DVec3;
use rustc_hash::FxHashMap;
use std::path::Path;

/// Weld vertices within `tol` (grid hashing, mm or file units), drop faces
/// that collapse. Returns the mesh, how many vertices merged and how many
/// faces collapsed.
pub(super) fn weld(mesh: &Mesh, tol: f64) -> (Mesh, usize, usize) {
    let key = |p: DVec3| {
        [
            (p.x / tol).round() as i64,
            (p.y / tol).round() as i64,
            (p.z / tol).round() as i64,
        ]
    };
    let mut map: FxHashMap<[i64; 3], u32> =
        FxHashMap::with_capacity_and_hasher(mesh.positions.len(), Default::default());
    let mut positions = Vec::new();
    let remap: Vec<u32> = mesh
        .positions
        .iter()
        .map(|p| {
            *map.entry(key(*p)).or_insert_with(|| {
                positions.push(*p);
                positions.len() as u32 - 1
            })
        })
        .collect();
    let merged = mesh.positions.len() - positions.len();
    let mut out = Mesh {
        positions,
        ..Mesh::default()
    };
    let mut collapsed = 0;
    for (f, t) in mesh.triangles.iter().enumerate() {
        let t = t.map(|i| remap[i as usize]);
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            collapsed += 1;
            continue;
        }
        out.triangles.push(t);
        out.labels.push(mesh.labels[f]);
        out.fragments.push(mesh.fragments[f]);
    }
    (out, merged, collapsed)
}

/// The weld tolerance of `raw`: `fraction` of its bounding-box diagonal (file
/// units), at least 1e-12.
pub(super) fn weld_tolerance(raw: &Mesh, fraction: f64) -> f64 {
    let diag = raw
        .bounding_box()
        .map(|(lo, hi)| (hi - lo).length())
        .unwrap_or(1.0);
    (fraction * diag).max(1e-12)
}

/// Weld `raw` ([`weld`] at [`weld_tolerance`]); faces collapsed by welding
/// are an error unless `opts.repair`. What was done is added to `repairs`.
pub(super) fn weld_step(
    raw: &Mesh,
    path: &Path,
    opts: &ImportOptions,
    repairs: &mut Vec<String>,
) -> Result<Mesh, ImportError> {
    let (mesh, merged, collapsed) = weld(raw, weld_tolerance(raw, opts.weld_fraction));
    if merged > 0 {
        repairs.push(format!("welded {merged} duplicate vertices"));
    }
    if collapsed > 0 {
        if !opts.repair {
            return Err(ImportError::Invalid {
                path: path.to_path_buf(),
                problems: vec![Problem::DegenerateFaces {
                    count: collapsed,
                    example: 0,
                }],
                repaired: false,
            });
        }
        repairs.push(format!("dropped {collapsed} face(s) collapsed by welding"));
    }
    Ok(mesh)
}

/// The component picked from a welded mesh.
pub(super) struct Picked {
    /// The component's faces (all of them when the mesh has one component).
    pub mesh: Mesh,
    /// Its index, 0 = the largest.
    pub index: usize,
    /// How many components the mesh has.
    pub ncomp: usize,
}

/// Pick component `choice` (0 = the largest; `None`: the mesh must have one
/// component) of the welded `mesh`; components are ordered by face count,
/// largest first, ties by first face. `comps` are the mesh's
/// `connected_components` when already known (found otherwise).
pub(super) fn pick_component(
    mesh: Mesh,
    path: &Path,
    choice: Option<usize>,
    comps: Option<(Vec<u32>, usize)>,
) -> Result<Picked, ImportError> {
    let (comp, ncomp) = comps.unwrap_or_else(|| connected_components(&mesh));
    let mut count = vec![0usize; ncomp];
    for &c in &comp {
        count[c as usize] += 1;
    }
    let mut sizes: Vec<(usize, u32)> = count
        .into_iter()
        .enumerate()
        .map(|(c, n)| (n, c as u32))
        .collect();
    sizes.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let index = match choice {
        None if ncomp > 1 => {
            return Err(ImportError::SeveralComponents {
                path: path.to_path_buf(),
                count: ncomp,
                sizes: sizes.iter().map(|s| s.0).collect(),
            });
        }
        None => 0,
        Some(i) if i >= ncomp => {
            return Err(ImportError::NoSuchComponent {
                path: path.to_path_buf(),
                index: i,
                count: ncomp,
            });
        }
        Some(i) => i,
    };
    let mesh = if ncomp > 1 {
        let c = sizes[index].1;
        mesh.select_faces(|f| comp[f] == c)
    } else {
        mesh
    };
    Ok(Picked { mesh, index, ncomp })
}
