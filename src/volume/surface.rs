//! CT-like fragment meshes: each label's iso-surface by naive surface nets,
//! lightly smoothed (Taubin).

use super::LabelVolume;
use crate::mesh::{Label, Mesh};
use glam::DVec3;

/// One CT-like mesh per label 1..=max: the iso-surface of the label's mask
/// (lightly pre-blurred, as a scanner's partial volume), by naive surface
/// nets, then `smooth` Taubin iterations; in mm, outward, unlabelled.
pub fn ct_like_meshes(vol: &LabelVolume, smooth: usize) -> Vec<Mesh> {
    use fast_surface_nets::ndshape::{RuntimeShape, Shape};
    use fast_surface_nets::{SurfaceNetsBuffer, surface_nets};
    use rayon::prelude::*;
    let max = vol.labels.iter().copied().max().unwrap_or(0);
    let [nx, ny, nz] = vol.grid.dims;
    let g = vol.grid;
    (1..=max)
        .into_par_iter()
        .map(|l| {
            // The label's box plus two voxels.
            let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
            for k in 0..nz {
                for j in 0..ny {
                    let row = &vol.labels[(j + ny * k) * nx..(j + ny * k + 1) * nx];
                    if let Some(i0) = row.iter().position(|x| *x == l) {
                        let i1 = row.iter().rposition(|x| *x == l).unwrap();
                        lo = [lo[0].min(i0), lo[1].min(j), lo[2].min(k)];
                        hi = [hi[0].max(i1), hi[1].max(j), hi[2].max(k)];
                    }
                }
            }
            if lo[0] == usize::MAX {
                return Mesh::default();
            }
            let pad = 2usize;
            let dims: [usize; 3] = [0, 1, 2].map(|a| hi[a] - lo[a] + 1 + 2 * pad);
            let shape = RuntimeShape::<u32, 3>::new(dims.map(|d| d as u32));
            let mut mask = vec![0f32; dims[0] * dims[1] * dims[2]];
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let (gi, gj, gk) = (
                            (lo[0] + i) as isize - pad as isize,
                            (lo[1] + j) as isize - pad as isize,
                            (lo[2] + k) as isize - pad as isize,
                        );
                        if gi < 0 || gj < 0 || gk < 0 {
                            continue;
                        }
                        let (gi, gj, gk) = (gi as usize, gj as usize, gk as usize);
                        if gi >= nx || gj >= ny || gk >= nz {
                            continue;
                        }
                        if vol.labels[gi + nx * (gj + ny * gk)] == l {
                            mask[i + dims[0] * (j + dims[1] * k)] = 1.0;
                        }
                    }
                }
            }
            // Partial volume: a 3-tap blur along each axis (weights ¼ ½ ¼).
            let mut m = mask;
            let st = [1, dims[0], dims[0] * dims[1]];
            for a in 0..3 {
                let src = m.clone();
                for idx in 0..src.len() {
                    let c = [
                        idx % dims[0],
                        (idx / dims[0]) % dims[1],
                        idx / (dims[0] * dims[1]),
                    ];
                    if c[a] == 0 || c[a] + 1 == dims[a] {
                        continue;
                    }
                    m[idx] = 0.25 * src[idx - st[a]] + 0.5 * src[idx] + 0.25 * src[idx + st[a]];
                }
            }
            let sdf: Vec<f32> = m.iter().map(|x| 0.5 - x).collect();
            let mut buf = SurfaceNetsBuffer::default();
            let max_c = dims.map(|d| d as u32 - 1);
            surface_nets(&sdf, &shape, [0; 3], max_c, &mut buf);
            let _ = shape.size();
            let origin = DVec3::from_array(g.origin);
            let positions: Vec<DVec3> = buf
                .positions
                .iter()
                .map(|p| {
                    origin
                        + (DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
                            + DVec3::new(lo[0] as f64, lo[1] as f64, lo[2] as f64)
                            - DVec3::splat(pad as f64))
                            * DVec3::from_array(g.spacing)
                })
                .collect();
            let triangles: Vec<[u32; 3]> = buf
                .indices
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect();
            let mut mesh = Mesh::new(positions, triangles, Label::Unlabelled);
            taubin(&mut mesh, smooth);
            if crate::mesh::signed_volume(&mesh) < 0.0 {
                mesh.flip();
            }
            mesh
        })
        .collect()
}

/// Taubin smoothing (λ = 0.5, μ = −0.53): shrinks staircases, keeps volume.
fn taubin(m: &mut Mesh, iterations: usize) {
    let n = m.positions.len();
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if !adj[a as usize].contains(&b) {
                adj[a as usize].push(b);
                adj[b as usize].push(a);
            }
        }
    }
    for _ in 0..iterations {
        for f in [0.5, -0.53] {
            let p = m.positions.clone();
            for i in 0..n {
                if adj[i].is_empty() {
                    continue;
                }
                let c = adj[i].iter().fold(DVec3::ZERO, |s, j| s + p[*j as usize])
                    / adj[i].len() as f64;
                m.positions[i] = p[i] + (c - p[i]) * f;
            }
        }
    }
}
