//! A shaded picture of a bone's outer shell, to look at its shape: four
//! views (anterior, medial, posterior, lateral; proximal end up) of the
//! mesh rasterised with a z-buffer and Lambert shading, with the ends
//! enlarged below, written as PNG.
//!
//! `cargo run --release --example render_bone -- BONE OUT.png [WIDTH_PX]`
//! (BONE: a procedural spec such as `femur:male:right:mean:tris=100000` or
//! a library name; or a `.ply`/`.stl`/`.obj` file drawn as it is, in the
//! canonical frame `bones export` writes: +z proximal, +y anterior).

use bonefrac::bone::{Bone, resolve_embedded};
use bonefrac::mesh::Label;
use bonefrac::mesh::io::read_mesh;
use glam::DVec3;
use std::io::Write;
use std::path::Path;

/// A grey image with a depth buffer.
struct Image {
    w: usize,
    h: usize,
    rgb: Vec<[u8; 3]>,
    depth: Vec<f64>,
}

impl Image {
    fn new(w: usize, h: usize) -> Image {
        Image {
            w,
            h,
            rgb: vec![[255, 255, 255]; w * h],
            depth: vec![f64::INFINITY; w * h],
        }
    }

    /// Draw the faces of `tris` (world mm) seen along `view` with `up` up,
    /// scaled by `px_per_mm` into the box at pixel (`x0`, `y0`) of size `bw` × `bh`, centred on `centre`.
    #[allow(clippy::too_many_arguments)]
    fn draw(
        &mut self,
        tris: &[[DVec3; 3]],
        view: DVec3,
        up: DVec3,
        centre: DVec3,
        px_per_mm: f64,
        (x0, y0, bw, bh): (usize, usize, usize, usize),
    ) {
        let right = up.cross(view).normalize();
        let up = view.cross(right).normalize();
        let light = (-view + up * 0.6 + right * 0.4).normalize();
        for t in tris {
            let n = (t[1] - t[0]).cross(t[2] - t[0]);
            let len = n.length();
            if len < 1e-15 {
                continue;
            }
            let n = n / len;
            if n.dot(view) >= 0.0 {
                continue; // back face
            }
            let shade = 0.25 + 0.75 * n.dot(light).max(0.0);
            let col = [
                (shade * 230.0) as u8,
                (shade * 215.0) as u8,
                (shade * 180.0) as u8,
            ];
            let p: Vec<(f64, f64, f64)> = t
                .iter()
                .map(|q| {
                    let d = *q - centre;
                    (
                        x0 as f64 + 0.5 * bw as f64 + d.dot(right) * px_per_mm,
                        y0 as f64 + 0.5 * bh as f64 - d.dot(up) * px_per_mm,
                        d.dot(view),
                    )
                })
                .collect();
            let xmin = p
                .iter()
                .map(|q| q.0)
                .fold(f64::MAX, f64::min)
                .floor()
                .max(x0 as f64) as usize;
            let xmax = p
                .iter()
                .map(|q| q.0)
                .fold(f64::MIN, f64::max)
                .ceil()
                .min((x0 + bw - 1) as f64);
            let ymin = p
                .iter()
                .map(|q| q.1)
                .fold(f64::MAX, f64::min)
                .floor()
                .max(y0 as f64) as usize;
            let ymax = p
                .iter()
                .map(|q| q.1)
                .fold(f64::MIN, f64::max)
                .ceil()
                .min((y0 + bh - 1) as f64);
            if xmax < 0.0 || ymax < 0.0 {
                continue;
            }
            let area =
                (p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[2].0 - p[0].0) * (p[1].1 - p[0].1);
            if area.abs() < 1e-12 {
                continue;
            }
            for y in ymin..=ymax as usize {
                for x in xmin..=xmax as usize {
                    let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                    let e = |a: (f64, f64, f64), b: (f64, f64, f64)| {
                        ((b.0 - a.0) * (cy - a.1) - (b.1 - a.1) * (cx - a.0)) / area
                    };
                    let (w0, w1, w2) = (e(p[1], p[2]), e(p[2], p[0]), e(p[0], p[1]));
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let z = w0 * p[0].2 + w1 * p[1].2 + w2 * p[2].2;
                    let i = y * self.w + x;
                    if z < self.depth[i] {
                        self.depth[i] = z;
                        self.rgb[i] = col;
                    }
                }
            }
        }
    }

    fn png(&self) -> Vec<u8> {
        let mut raw = Vec::with_capacity(self.h * (1 + 3 * self.w));
        for y in 0..self.h {
            raw.push(0);
            for x in 0..self.w {
                raw.extend_from_slice(&self.rgb[y * self.w + x]);
            }
        }
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(&raw).unwrap();
        let data = z.finish().unwrap();
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let chunk = |out: &mut Vec<u8>, kind: &[u8], body: &[u8]| {
            out.extend_from_slice(&(body.len() as u32).to_be_bytes());
            let mut c = kind.to_vec();
            c.extend_from_slice(body);
            out.extend_from_slice(&c);
            out.extend_from_slice(&crc32(&c).to_be_bytes());
        };
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&(self.w as u32).to_be_bytes());
        ihdr.extend_from_slice(&(self.h as u32).to_be_bytes());
        ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
        chunk(&mut out, b"IHDR", &ihdr);
        chunk(&mut out, b"IDAT", &data);
        chunk(&mut out, b"IEND", &[]);
        out
    }
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!("usage: render_bone BONE OUT.png [WIDTH_PX]");
        std::process::exit(2);
    }
    let is_file = [".ply", ".stl", ".obj"]
        .iter()
        .any(|e| args[0].to_ascii_lowercase().ends_with(e));
    let width: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1600);
    let (tris, p0, p1, ant): (Vec<[DVec3; 3]>, DVec3, DVec3, DVec3) = if is_file {
        let mesh = read_mesh(Path::new(&args[0])).unwrap_or_else(|e| {
            eprintln!("{}: {e}", args[0]);
            std::process::exit(1);
        });
        let outer: Vec<usize> = (0..mesh.triangles.len())
            .filter(|&f| matches!(mesh.labels[f], Label::OuterCortex | Label::Unlabelled))
            .collect();
        let (lo, hi) = mesh.bounding_box().expect("an empty mesh");
        let c = 0.5 * (lo + hi);
        (
            outer.iter().map(|&f| mesh.corners(f)).collect(),
            DVec3::new(c.x, c.y, hi.z),
            DVec3::new(c.x, c.y, lo.z),
            DVec3::Y,
        )
    } else {
        let bone: Bone = resolve_embedded(&args[0]).unwrap_or_else(|e| {
            eprintln!("{}: {e}", args[0]);
            std::process::exit(1);
        });
        let cl = &bone.centerline;
        let (p0, _, _, _) = cl.frame_at(0.0);
        let (p1, _, _, _) = cl.frame_at(cl.length());
        let (_, _, ant, _) = cl.frame_at(0.5 * cl.length());
        let tris = (0..bone.mesh.triangles.len())
            .filter(|&f| bone.mesh.labels[f] == Label::OuterCortex)
            .map(|f| bone.mesh.corners(f))
            .collect();
        (tris, p0, p1, ant)
    };
    let axis = (p0 - p1).normalize(); // proximal up
    let ant = (ant - axis * ant.dot(axis)).normalize();
    let side = axis.cross(ant);
    let len = p0.distance(p1) * 1.12;
    let mid = 0.5 * (p0 + p1);
    // Top row: four whole-bone views; bottom row: the proximal and distal ends, ×2.5.
    let col_w = width / 4;
    let scale = (col_w as f64 * 0.9 / (0.45 * len)).min(width as f64 * 0.9 / (4.0 * 0.3 * len));
    let top_h = (len * scale) as usize + 20;
    let end_h = col_w;
    let mut img = Image::new(width, top_h + 2 * end_h);
    let views = [ant * -1.0, side * -1.0, ant, side];
    for (k, view) in views.iter().enumerate() {
        // Looking along `view` (from anterior: view = −anterior).
        img.draw(&tris, *view, axis, mid, scale, (k * col_w, 0, col_w, top_h));
    }
    let zoom = scale * 2.5;
    let reach = 0.5 * end_h as f64 / zoom;
    for (row, end) in [
        (0, p0 - axis * (0.5 * reach - 10.0)),
        (1, p1 + axis * (0.5 * reach - 10.0)),
    ] {
        for (k, view) in views.iter().enumerate() {
            img.draw(
                &tris,
                *view,
                axis,
                end,
                zoom,
                (k * col_w, top_h + row * end_h, col_w, end_h),
            );
        }
    }
    std::fs::write(&args[1], img.png()).expect("write the picture");
    println!(
        "{}: {} outer faces; views anterior, medial/lateral, posterior, lateral/medial",
        args[1],
        tris.len()
    );
}
