//! Plane sections of the picked component, found without visiting every
//! face: the faces are bucketed by their extent along the long axis once,
//! and a plane visits only the buckets its section can reach. The import
//! takes a few hundred sections (centerline fit, one per shaft ring), so
//! this is what keeps it linear in the face count.

use crate::mesh::Mesh;
use glam::DVec3;

/// The faces of a mesh (mm, centred on the long axis through the origin)
/// bucketed along `axis`.
pub(super) struct Slicer<'a> {
    mesh: &'a Mesh,
    axis: DVec3,
    /// Smallest vertex projection on the axis, mm.
    s0: f64,
    /// Bucket width along the axis, mm.
    width: f64,
    /// Bucket b holds `faces[start[b]..start[b + 1]]`, in increasing face order.
    start: Vec<u32>,
    faces: Vec<u32>,
    /// Each face's first bucket (a face is reported from one bucket only).
    first: Vec<u32>,
    /// Largest distance of a vertex from the axis, mm.
    radius: f64,
    /// Per bucket, over the corners of its faces: the largest distance from
    /// the axis, and the smallest and largest position along it, mm (a
    /// tilted plane meets a bucket only within its own radius's reach).
    reach: Vec<[f64; 3]>,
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
        // Each vertex's distance from the axis.
        let vr: Vec<f64> = mesh
            .positions
            .par_iter()
            .zip(&s)
            .map(|(p, &si)| (*p - axis * si).length())
            .collect();
        let radius = vr.iter().copied().fold(0.0, f64::max);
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
        // The faces' spheres beside the buckets.
        let ((spheres, extent_max), (first, start, faces, reach)) = rayon::join(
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
                let mut first = Vec::with_capacity(nf);
                let mut start = vec![0u32; nb + 1];
                for t in &mesh.triangles {
                    let (lo, hi) = span(t);
                    let (b0, b1) = (bucket(lo), bucket(hi));
                    first.push(b0 as u32);
                    for b in b0..=b1 {
                        start[b + 1] += 1;
                    }
                }
                for b in 0..nb {
                    start[b + 1] += start[b];
                }
                let mut fill = start.clone();
                let mut faces = vec![0u32; start[nb] as usize];
                let mut reach = vec![[0.0, f64::MAX, f64::MIN]; nb];
                for (f, t) in mesh.triangles.iter().enumerate() {
                    let (lo, hi) = span(t);
                    let r = t.iter().map(|&v| vr[v as usize]).fold(0.0, f64::max);
                    for b in bucket(lo)..=bucket(hi) {
                        faces[fill[b] as usize] = f as u32;
                        fill[b] += 1;
                        let e = &mut reach[b];
                        *e = [e[0].max(r), e[1].min(lo), e[2].max(hi)];
                    }
                }
                (first, start, faces, reach)
            },
        );
        Slicer {
            mesh,
            axis,
            s0,
            width,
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
        let nb = self.start.len() - 1;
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
        for b in b_lo..=b_hi {
            // No face of the bucket within its own reach of the plane: none
            // meets it (and a face that does is reported from a bucket that
            // holds it, so skipping loses none).
            let [r, s_lo, s_hi] = self.reach[b];
            let own = (r + qc) * tilt + slack;
            if s_hi < sc - own || s_lo > sc + own {
                continue;
            }
            for &f in &self.faces[self.start[b] as usize..self.start[b + 1] as usize] {
                // Once per face: from the first bucket both it and the range cover.
                if (self.first[f as usize] as usize).max(b_lo) == b {
                    visit(f);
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
    use crate::mesh::{Label, subdivide};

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
        // A long, thin octahedron subdivided, long axis z.
        let p = vec![
            DVec3::new(0.0, 0.0, -100.0),
            DVec3::new(0.0, 0.0, 100.0),
            DVec3::new(10.0, 0.0, 0.0),
            DVec3::new(0.0, 12.0, 3.0),
            DVec3::new(-9.0, 0.0, -2.0),
            DVec3::new(0.0, -11.0, 1.0),
        ];
        let t = vec![
            [0, 3, 2],
            [0, 4, 3],
            [0, 5, 4],
            [0, 2, 5],
            [1, 2, 3],
            [1, 3, 4],
            [1, 4, 5],
            [1, 5, 2],
        ];
        let mesh = subdivide(&Mesh::new(p, t, Label::OuterCortex), 9);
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
    }
}
