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
///
/// Each vertex is keyed by its position rounded to the `tol` grid; the
/// vertices of a key become the first one's, numbered in order of first
/// appearance. When every key is distinct (a mesh read from a file is
/// already welded by its corners' exact bits, so that is the usual case,
/// found by sorting the keys in parallel) nothing merges and the vertices
/// keep their order: the hash map is then not built.
pub(super) fn weld(mesh: &Mesh, tol: f64) -> (Mesh, usize, usize) {
    use rayon::prelude::*;
    let key = |p: DVec3| {
        [
            (p.x / tol).round() as i64,
            (p.y / tol).round() as i64,
            (p.z / tol).round() as i64,
        ]
    };
    // (the keys are only kept when two of them may be equal)
    if all_distinct_by(mesh.positions.len(), |i| key(mesh.positions[i])) {
        return weld_keyed(mesh, None);
    }
    let keys: Vec<[i64; 3]> = mesh.positions.par_iter().map(|p| key(*p)).collect();
    weld_keyed(mesh, Some(&keys))
}

/// Whether no two of `keys` are equal ([`all_distinct_by`]).
#[cfg(test)]
fn all_distinct(keys: &[[i64; 3]]) -> bool {
    all_distinct_by(keys.len(), |i| keys[i])
}

/// Whether no two of the `n` keys `key(0..n)` are equal. Their 64-bit
/// hashes are sorted (a third of the bytes of the keys): distinct hashes
/// are distinct keys; only when two hashes are equal are the keys
/// themselves sorted to decide.
fn all_distinct_by(n: usize, key: impl Fn(usize) -> [i64; 3] + Sync) -> bool {
    use rayon::prelude::*;
    let hash = |k: &[i64; 3]| {
        let mut h = rustc_hash::FxHasher::default();
        std::hash::Hash::hash(k, &mut h);
        std::hash::Hasher::finish(&h)
    };
    let mut hashes: Vec<u64> = (0..n).into_par_iter().map(|i| hash(&key(i))).collect();
    hashes.par_sort_unstable();
    hashes.windows(2).all(|w| w[0] != w[1]) || {
        let mut sorted: Vec<[i64; 3]> = (0..n).into_par_iter().map(&key).collect();
        sorted.par_sort_unstable();
        sorted.windows(2).all(|w| w[0] != w[1])
    }
}

/// [`weld`] with each vertex's grid key `keys` (through a hash map), or
/// `None` when no two keys are equal (then nothing merges).
fn weld_keyed(mesh: &Mesh, keys: Option<&[[i64; 3]]>) -> (Mesh, usize, usize) {
    let (positions, remap) = match keys {
        None => (mesh.positions.clone(), None),
        Some(keys) => {
            let mut map: FxHashMap<[i64; 3], u32> =
                FxHashMap::with_capacity_and_hasher(mesh.positions.len(), Default::default());
            let mut positions = Vec::new();
            let remap: Vec<u32> = mesh
                .positions
                .iter()
                .zip(keys)
                .map(|(p, k)| {
                    *map.entry(*k).or_insert_with(|| {
                        positions.push(*p);
                        positions.len() as u32 - 1
                    })
                })
                .collect();
            (positions, Some(remap))
        }
    };
    let merged = mesh.positions.len() - positions.len();
    let nf = mesh.triangles.len();
    let mut out = Mesh {
        positions,
        triangles: Vec::with_capacity(nf),
        labels: Vec::with_capacity(nf),
        fragments: Vec::with_capacity(nf),
    };
    let mut collapsed = 0;
    for (f, t) in mesh.triangles.iter().enumerate() {
        let t = match &remap {
            Some(remap) => t.map(|i| remap[i as usize]),
            None => *t,
        };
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welding_without_the_map_is_welding_with_it() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let base = crate::fixtures::octahedron(6);
        for case in 0..20 {
            let mut m = base.clone();
            // Some cases get copies of vertices a hair away (welded), and
            // faces that collapse once they are.
            if case % 2 == 1 {
                for _ in 0..rng.random_range(1..20) {
                    let v = rng.random_range(0..m.positions.len());
                    let q = m.positions[v] + DVec3::splat(1e-9);
                    m.positions.push(q);
                    let f = rng.random_range(0..m.triangles.len());
                    let k = rng.random_range(0..3);
                    if m.triangles[f].contains(&(v as u32)) {
                        continue;
                    }
                    m.triangles[f][k] = m.positions.len() as u32 - 1;
                }
            }
            let tol = weld_tolerance(&m, 1e-7);
            let key = |p: DVec3| {
                [
                    (p.x / tol).round() as i64,
                    (p.y / tol).round() as i64,
                    (p.z / tol).round() as i64,
                ]
            };
            let keys: Vec<[i64; 3]> = m.positions.iter().map(|p| key(*p)).collect();
            let (a, am, ac) = weld(&m, tol);
            let (b, bm, bc) = weld_keyed(&m, Some(&keys));
            assert_eq!((am, ac), (bm, bc), "case {case}");
            assert_eq!(am > 0, case % 2 == 1, "case {case}");
            assert_eq!(a.positions, b.positions, "case {case}");
            assert_eq!(a.triangles, b.triangles, "case {case}");
            assert_eq!(a.labels, b.labels, "case {case}");
            assert_eq!(a.fragments, b.fragments, "case {case}");
        }
    }

    #[test]
    fn distinct_keys_are_found_as_a_sort_finds_them() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(12);
        for case in 0..200 {
            let n = rng.random_range(0..300usize);
            let span = [2i64, 50, 1 << 40][case % 3];
            let keys: Vec<[i64; 3]> = (0..n)
                .map(|_| [0; 3].map(|_| rng.random_range(-span..span)))
                .collect();
            let mut sorted = keys.clone();
            sorted.sort_unstable();
            let want = sorted.windows(2).all(|w| w[0] != w[1]);
            assert_eq!(all_distinct(&keys), want, "case {case}");
        }
    }
}
