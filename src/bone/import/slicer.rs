//! Plane sections of the picked component, found without visiting every
//! face: the faces are bucketed by their extent along the long axis once,
//! and a plane visits only the buckets its section can reach. The import
//! takes a few hundred sections (centerline fit, one per shaft ring), so
//! this is what keeps it linear in the face count.

use crate::mesh::Mesh;
use glam::DVec3;

/// Sectors of the radial plane (octants) a [`Slicer`]'s buckets are split into.
const SECTORS: usize = 8;

/// The faces of a mesh (mm, centred on the long axis through the origin)
/// bucketed along `axis`, and by the octant around it of their centroid.
pub(super) struct Slicer<'a> {
    mesh: &'a Mesh,
    axis: DVec3,
    /// Smallest vertex projection on the axis, mm.
    s0: f64,
    /// Bucket width along the axis, mm.
    width: f64,
    /// Buckets along the axis, per sector.
    nb: usize,
    /// Two unit vectors normal to the axis and to each other: the radial
    /// coordinates (x, y) of a point are its offsets along them.
    e: [DVec3; 2],
    /// Bucket b of sector k (the octant of the radial plane holding the
    /// face's centroid) holds `faces[start[i]..start[i + 1]]`, i = k·nb + b,
    /// in increasing face order.
    start: Vec<u32>,
    faces: Vec<u32>,
    /// Each face's first bucket in its sector (a face is reported from one
    /// bucket only).
    first: Vec<u32>,
    /// Largest distance of a vertex from the axis, mm.
    radius: f64,
    /// Per bucket, over the corners of its faces: the box of their radial
    /// coordinates and their smallest and largest position along the axis,
    /// [x_lo, x_hi, y_lo, y_hi, s_lo, s_hi] mm (a tilted plane crosses the
    /// box's column only between two positions along the axis).
    reach: Vec<[f64; 6]>,
    /// Per face: the centre of its corners' box and a radius that holds
    /// the face, mm (a plane farther from the centre than that, by more
    /// than `slack`, cannot cut it).
    spheres: Vec<[f64; 4]>,
    /// Rounding room of the sphere test, mm.
    slack: f64,
}

impl<'a> Slicer<'a> {
    /// Bucket the faces of `mesh` along the unit `axis` (through the origin).
    pub(super) fn new(mesh: &'a Mesh, axis: DVec3) -> Slicer<'a> {
        use rayon::prelude::*;
        let s: Vec<f64> = mesh.positions.par_iter().map(|p| p.dot(axis)).collect();
        let (s0, s1) = s
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        // The largest distance of a vertex from the axis (a maximum: exact
        // in any order).
        let radius = mesh
            .positions
            .par_iter()
            .zip(&s)
            .map(|(p, &si)| (*p - axis * si).length())
            .reduce(|| 0.0, f64::max);
        let nf = mesh.triangles.len();
        let span = |t: &[u32; 3]| {
            let (a, b, c) = (s[t[0] as usize], s[t[1] as usize], s[t[2] as usize]);
            (a.min(b).min(c), a.max(b).max(c))
        };
        let extent: f64 = mesh
            .triangles
            .iter()
            .map(|t| {
                let (lo, hi) = span(t);
                hi - lo
            })
            .sum::<f64>()
            / nf.max(1) as f64;
        let length = (s1 - s0).max(1e-9);
        let width = (length / 4096.0).max(2.0 * extent).max(1e-9);
        let nb = ((length / width) as usize + 1).max(1);
        let bucket = |x: f64| (((x - s0) / width) as usize).min(nb - 1);
        // The radial coordinates of each vertex, and each face's sector.
        let (e1, e2) = super::axis::normal_basis(axis);
        let xy: Vec<[f64; 2]> = mesh
            .positions
            .par_iter()
            .map(|p| [p.dot(e1), p.dot(e2)])
            .collect();
        let sector = |t: &[u32; 3]| {
            let (x, y) = t.iter().fold((0.0, 0.0), |(x, y), &v| {
                (x + xy[v as usize][0], y + xy[v as usize][1])
            });
            usize::from(x < 0.0) * 4 + usize::from(y < 0.0) * 2 + usize::from(x.abs() < y.abs())
        };
        // Each face's sector and first bucket.
        let (home, first): (Vec<u8>, Vec<u32>) = mesh
            .triangles
            .par_iter()
            .map(|t| (sector(t) as u8, bucket(span(t).0) as u32))
            .unzip();
        // The faces of each sector, in face order.
        let mut count = [0usize; SECTORS];
        for &h in &home {
            count[h as usize] += 1;
        }
        let mut of_sector: Vec<Vec<u32>> = count.iter().map(|&c| Vec::with_capacity(c)).collect();
        for (f, &h) in home.iter().enumerate() {
            of_sector[h as usize].push(f as u32);
        }
        // The faces' spheres beside the buckets, which are filled sector by
        // sector in parallel (each in face order) and joined in sector order.
        let ((spheres, extent_max), sectors) = rayon::join(
            || {
                let spheres: Vec<[f64; 4]> = (0..nf)
                    .into_par_iter()
                    .map(|f| {
                        let [a, b, c] = mesh.corners(f);
                        let m = 0.5 * (a.min(b).min(c) + a.max(b).max(c));
                        let rho = a.distance(m).max(b.distance(m)).max(c.distance(m));
                        [m.x, m.y, m.z, rho * (1.0 + 1e-9)]
                    })
                    .collect();
                let far = spheres
                    .iter()
                    .map(|q| q[0].abs().max(q[1].abs()).max(q[2].abs()) + q[3])
                    .fold(0.0f64, f64::max);
                (spheres, far)
            },
            || {
                (0..SECTORS)
                    .into_par_iter()
                    .map(|k| {
                        let mut start = vec![0u32; nb + 1];
                        for &f in &of_sector[k] {
                            let (lo, hi) = span(&mesh.triangles[f as usize]);
                            for b in bucket(lo)..=bucket(hi) {
                                start[b + 1] += 1;
                            }
                        }
                        for b in 0..nb {
                            start[b + 1] += start[b];
                        }
                        let mut fill = start.clone();
                        let mut faces = vec![0u32; start[nb] as usize];
                        let mut reach =
                            vec![[f64::MAX, f64::MIN, f64::MAX, f64::MIN, f64::MAX, f64::MIN]; nb];
                        for &f in &of_sector[k] {
                            let t = &mesh.triangles[f as usize];
                            let (lo, hi) = span(t);
                            let mut bx = [f64::MAX, f64::MIN, f64::MAX, f64::MIN];
                            for &v in t {
                                let [x, y] = xy[v as usize];
                                bx = [bx[0].min(x), bx[1].max(x), bx[2].min(y), bx[3].max(y)];
                            }
                            for b in bucket(lo)..=bucket(hi) {
                                faces[fill[b] as usize] = f;
                                fill[b] += 1;
                                let e = &mut reach[b];
                                *e = [
                                    e[0].min(bx[0]),
                                    e[1].max(bx[1]),
                                    e[2].min(bx[2]),
                                    e[3].max(bx[3]),
                                    e[4].min(lo),
                                    e[5].max(hi),
                                ];
                            }
                        }
                        (start, faces, reach)
                    })
                    .collect::<Vec<_>>()
            },
        );
        let total: usize = sectors.iter().map(|s| s.1.len()).sum();
        let mut start = Vec::with_capacity(SECTORS * nb + 1);
        let mut faces = Vec::with_capacity(total);
        let mut reach = Vec::with_capacity(SECTORS * nb);
        for (st, fs, re) in sectors {
            let base = faces.len() as u32;
            start.extend(st[..nb].iter().map(|x| x + base));
            faces.extend(fs);
            reach.extend(re);
        }
        start.push(faces.len() as u32);
        Slicer {
            mesh,
            axis,
            s0,
            width,
            nb,
            e: [e1, e2],
            start,
            faces,
            first,
            radius,
            reach,
            spheres,
            slack: 1e-9 * (1.0 + extent_max),
        }
    }

    /// The faces that can meet the plane through `c` with unit normal `n`
    /// (in bucket order), handed to `visit`: those whose extent along the
    /// axis meets the range the plane sweeps inside the mesh's bounding
    /// cylinder (every face for a plane within 60° of the axis).
    fn candidates(&self, c: DVec3, n: DVec3, mut visit: impl FnMut(u32)) {
        let nb = self.nb;
        let along = n.dot(self.axis);
        if along.abs() < 0.5 {
            (0..self.mesh.triangles.len() as u32).for_each(visit);
            return;
        }
        // On the plane, s − s_c = −(q − q_c)·n⊥ / (n·axis) for the radial parts q.
        let sc = c.dot(self.axis);
        let qc = (c - self.axis * sc).length();
        let tilt = (n - self.axis * along).length() / along.abs();
        let slack = 1e-9 * (1.0 + sc.abs());
        let reach = (self.radius + qc) * tilt + slack;
        let (lo, hi) = (sc - reach, sc + reach);
        let b_of = |x: f64| ((x - self.s0) / self.width).floor();
        let (b_lo, b_hi) = (b_of(lo), b_of(hi));
        if b_hi < 0.0 || b_lo > (nb - 1) as f64 {
            return;
        }
        let (b_lo, b_hi) = (b_lo.max(0.0) as usize, (b_hi as usize).min(nb - 1));
        // The plane in radial coordinates: s = sc − g(x, y) / along with
        // g = (x − xc)·nx + (y − yc)·ny; over a bucket's box g lies between
        // its values at the box's corners (1e-9 of the sizes in play as
        // room for the rounding of the coordinates).
        let [e1, e2] = self.e;
        let (nx, ny, xc, yc) = (n.dot(e1), n.dot(e2), c.dot(e1), c.dot(e2));
        let room = 1e-9 * (1.0 + sc.abs() + self.radius + qc) / along.abs();
        for k in 0..SECTORS {
            for b in b_lo..=b_hi {
                // The plane misses the bucket's column between the faces'
                // positions along the axis: no face of it meets the plane
                // (and a face that does is reported from a bucket that
                // holds it, so skipping loses none).
                let i = k * nb + b;
                let [x_lo, x_hi, y_lo, y_hi, s_lo, s_hi] = self.reach[i];
                if s_lo > s_hi {
                    continue;
                }
                let (gx0, gx1) = ((x_lo - xc) * nx, (x_hi - xc) * nx);
                let (gy0, gy1) = ((y_lo - yc) * ny, (y_hi - yc) * ny);
                let g_min = gx0.min(gx1) + gy0.min(gy1);
                let g_max = gx0.max(gx1) + gy0.max(gy1);
                let (p0, p1) = (sc - g_max / along, sc - g_min / along);
                let (p_lo, p_hi) = (p0.min(p1) - room, p0.max(p1) + room);
                if s_hi < p_lo || s_lo > p_hi {
                    continue;
                }
                for &f in &self.faces[self.start[i] as usize..self.start[i + 1] as usize] {
                    // Once per face: from the first bucket both it and the range cover.
                    if (self.first[f as usize] as usize).max(b_lo) == b {
                        visit(f);
                    }
                }
            }
        }
    }

    /// Segments where the plane through `c` with unit normal `n` cuts the
    /// mesh, in face order (what a pass over every face gives).
    pub(super) fn slice(&self, c: DVec3, n: DVec3) -> Vec<[DVec3; 2]> {
        let mut hits: Vec<(u32, [DVec3; 2])> = Vec::with_capacity(512);
        // (the plane's distance from the face's sphere first: most
        // candidates are rejected without their corners; 1e-9 of slack for
        // the rounding of the corners' distances, whose signs decide)
        let (cn, slack) = (c.dot(n), self.slack * (1.0 + c.abs().max_element()));
        self.candidates(c, n, |f| {
            let [mx, my, mz, rho] = self.spheres[f as usize];
            if (mx * n.x + my * n.y + mz * n.z - cn).abs() > rho + slack {
                return;
            }
            let p = self.mesh.corners(f as usize);
            let d = p.map(|q| (q - c).dot(n));
            let mut pts = [DVec3::ZERO; 2];
            let mut m = 0;
            for k in 0..3 {
                let (a, b) = (k, (k + 1) % 3);
                if (d[a] < 0.0) != (d[b] < 0.0) {
                    if m < 2 {
                        pts[m] = p[a] + (p[b] - p[a]) * (d[a] / (d[a] - d[b]));
                    }
                    m += 1;
                }
            }
            if m == 2 {
                hits.push((f, pts));
            }
        });
        hits.sort_unstable_by_key(|h| h.0);
        hits.into_iter().map(|h| h.1).collect()
    }

    /// The mesh sliced.
    pub(super) fn mesh(&self) -> &'a Mesh {
        self.mesh
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every segment of a pass over every face, in face order.
    fn slice_all(mesh: &Mesh, c: DVec3, n: DVec3) -> Vec<[DVec3; 2]> {
        let mut out = Vec::new();
        for f in 0..mesh.triangles.len() {
            let p = mesh.corners(f);
            let d = p.map(|q| (q - c).dot(n));
            let mut pts = Vec::new();
            for k in 0..3 {
                let (a, b) = (k, (k + 1) % 3);
                if (d[a] < 0.0) != (d[b] < 0.0) {
                    pts.push(p[a] + (p[b] - p[a]) * (d[a] / (d[a] - d[b])));
                }
            }
            if pts.len() == 2 {
                out.push([pts[0], pts[1]]);
            }
        }
        out
    }

    #[test]
    fn bucketed_slices_are_the_full_pass() {
        // A long, thin octahedron subdivided, long axis z: the fixture's
        // tips (z = −30 and 40 mm) stretched to z = ±100 mm.
        let mut mesh = crate::fixtures::octahedron(9);
        for p in &mut mesh.positions {
            p.z = (p.z + 30.0) * (200.0 / 70.0) - 100.0;
        }
        let slicer = Slicer::new(&mesh, DVec3::Z);
        for k in 0..40 {
            let s = -99.0 + 5.0 * k as f64;
            for n in [
                DVec3::Z,
                DVec3::new(0.3, 0.1, 1.0).normalize(),
                DVec3::new(-0.9, 0.2, 0.7).normalize(),
                DVec3::new(1.0, 0.0, 0.1).normalize(),
            ] {
                let c = DVec3::new(0.5, -0.3, s);
                assert_eq!(slicer.slice(c, n), slice_all(&mesh, c, n), "s {s} n {n}");
            }
        }
        // Random planes through points off the axis, tilted every way (up
        // to 80° from the axis: the sectors' columns and the pass over every
        // face), and a plane through a vertex.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        for k in 0..300 {
            let c = DVec3::new(
                rng.random_range(-8.0..8.0),
                rng.random_range(-8.0..8.0),
                rng.random_range(-105.0..105.0),
            );
            let c = if k % 50 == 0 {
                mesh.positions[k % mesh.positions.len()]
            } else {
                c
            };
            let tilt = rng.random_range(0.0..1.4f64);
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let n = DVec3::new(tilt.sin() * a.cos(), tilt.sin() * a.sin(), tilt.cos());
            assert_eq!(slicer.slice(c, n), slice_all(&mesh, c, n), "c {c} n {n}");
        }
    }
}
