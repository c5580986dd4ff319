//! A picture of a bone for people: two silhouettes (anterior and medial or
//! lateral view) and the midshaft cross-section with the canal, as SVG.
//!
//! Silhouettes are rasterised projections of the outer shell, written as
//! run-length rectangles, so the file stays small at any mesh size.

use super::Bone;
use crate::mesh::Label;
use glam::{DVec2, DVec3};
use std::fmt::Write;

/// Pixel size of the silhouettes, mm. The cross-section is drawn exactly.
const PX: f64 = 0.5;

fn raster(tris: &[[DVec2; 3]], lo: DVec2, w: usize, h: usize) -> Vec<bool> {
    let mut img = vec![false; w * h];
    for t in tris {
        let p: Vec<DVec2> = t.iter().map(|q| (*q - lo) / PX).collect();
        let (x0, x1) = (
            p.iter().map(|q| q.x).fold(f64::MAX, f64::min),
            p.iter().map(|q| q.x).fold(f64::MIN, f64::max),
        );
        let (y0, y1) = (
            p.iter().map(|q| q.y).fold(f64::MAX, f64::min),
            p.iter().map(|q| q.y).fold(f64::MIN, f64::max),
        );
        let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        for y in (y0.floor().max(0.0) as usize)..=(y1.ceil() as usize).min(h - 1) {
            for x in (x0.floor().max(0.0) as usize)..=(x1.ceil() as usize).min(w - 1) {
                let c = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let e = |a: DVec2, b: DVec2| (b - a).perp_dot(c - a) * area.signum();
                if e(p[0], p[1]) >= 0.0 && e(p[1], p[2]) >= 0.0 && e(p[2], p[0]) >= 0.0 {
                    img[y * w + x] = true;
                }
            }
        }
    }
    img
}

/// Segments where the plane through `c` with normal `n` cuts the faces labelled `label`.
pub(crate) fn plane_section(bone: &Bone, label: Label, c: DVec3, n: DVec3) -> Vec<[DVec3; 2]> {
    let m = &bone.mesh;
    let mut out = Vec::new();
    for f in 0..m.triangles.len() {
        if m.labels[f] != label {
            continue;
        }
        let p = m.corners(f);
        let d: Vec<f64> = p.iter().map(|q| (*q - c).dot(n)).collect();
        let mut pts = Vec::with_capacity(2);
        for k in 0..3 {
            let (a, b) = (k, (k + 1) % 3);
            if (d[a] < 0.0) != (d[b] < 0.0) {
                let s = d[a] / (d[a] - d[b]);
                pts.push(p[a] + (p[b] - p[a]) * s);
            }
        }
        if pts.len() == 2 {
            out.push([pts[0], pts[1]]);
        }
    }
    out
}

/// The picture as an SVG document.
pub fn bone_svg(bone: &Bone) -> String {
    let cl = &bone.centerline;
    let vm = 0.5 * (bone.diaphysis[0] + bone.diaphysis[1]);
    let (c0, _, _, _) = cl.frame_at(0.0);
    let (c1, _, _, _) = cl.frame_at(cl.length());
    let axis = (c1 - c0).normalize_or(DVec3::NEG_Z);
    let (cm, tm, am, bm) = cl.frame_at(vm);
    let ant = (am - axis * am.dot(axis)).normalize_or(am);
    let bin = axis.cross(ant);
    let outer: Vec<[DVec3; 3]> = (0..bone.mesh.triangles.len())
        .filter(|&f| bone.mesh.labels[f] == Label::OuterCortex)
        .map(|f| bone.mesh.corners(f))
        .collect();
    let mut svg = String::new();
    let views = [("anterior view", bin), ("side view", ant)];
    let mut panels = Vec::new();
    for (name, right) in views {
        let proj: Vec<[DVec2; 3]> = outer
            .iter()
            .map(|t| t.map(|p| DVec2::new((p - cm).dot(right), (p - c0).dot(axis))))
            .collect();
        let (mut lo, mut hi) = (DVec2::splat(f64::MAX), DVec2::splat(f64::MIN));
        for t in &proj {
            for p in t {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        if !(lo.x < hi.x) {
            lo = DVec2::ZERO;
            hi = DVec2::ONE;
        }
        let w = (((hi.x - lo.x) / PX).ceil() as usize + 1).min(4000);
        let h = (((hi.y - lo.y) / PX).ceil() as usize + 1).min(8000);
        let img = raster(&proj, lo, w, h);
        panels.push((name, lo, hi, w, h, img));
    }
    let total_h = panels.iter().map(|p| p.2.y - p.1.y).fold(0.0, f64::max) + 40.0;
    let sec_w = 6.0 * bone.profile_at(vm).radius.max(5.0);
    let total_w: f64 = panels.iter().map(|p| p.2.x - p.1.x + 20.0).sum::<f64>() + sec_w + 20.0;
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {total_w:.1} {total_h:.1}" width="{:.0}" height="{:.0}" font-family="sans-serif" font-size="6">"#,
        total_w * 2.0,
        total_h * 2.0
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="4" y="8">{} — {} {:?} — {} faces</text>"#,
        bone.meta.id,
        bone.meta.kind.name(),
        bone.meta.side,
        bone.mesh.face_count()
    );
    let mut x_off = 10.0;
    for (name, lo, hi, w, h, img) in &panels {
        let _ = writeln!(
            svg,
            r#"<g transform="translate({x_off:.1},20)"><text x="0" y="-3">{name}</text>"#
        );
        for y in 0..*h {
            let mut x = 0;
            while x < *w {
                if img[y * w + x] {
                    let s = x;
                    while x < *w && img[y * w + x] {
                        x += 1;
                    }
                    let _ = write!(
                        svg,
                        r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.2}" fill="#d9c9a3"/>"##,
                        s as f64 * PX,
                        y as f64 * PX,
                        (x - s) as f64 * PX,
                        PX * 1.02
                    );
                } else {
                    x += 1;
                }
            }
        }
        // Diaphysis bounds.
        for v in bone.diaphysis {
            let (c, _, _, _) = cl.frame_at(v);
            let y = (c - c0).dot(axis) - lo.y;
            let _ = writeln!(
                svg,
                r##"<line x1="0" x2="{:.1}" y1="{y:.1}" y2="{y:.1}" stroke="#c33" stroke-width="0.4" stroke-dasharray="2 2"/>"##,
                hi.x - lo.x
            );
        }
        let _ = writeln!(svg, "</g>");
        x_off += hi.x - lo.x + 20.0;
    }
    // Cross-section at mid-diaphysis, in the normal plane, anterior up.
    let cx = x_off + 0.5 * sec_w;
    let cy = 20.0 + 0.5 * sec_w;
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="17">midshaft section (v = {vm:.0} mm, anterior up)</text>"#,
        x_off
    );
    for (label, color) in [(Label::OuterCortex, "#333"), (Label::Canal, "#c33")] {
        for s in plane_section(bone, label, cm, tm) {
            let p = s.map(|q| DVec2::new((q - cm).dot(bm), (q - cm).dot(am)));
            let _ = writeln!(
                svg,
                r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{color}" stroke-width="0.3"/>"#,
                cx + p[0].x,
                cy - p[0].y,
                cx + p[1].x,
                cy - p[1].y
            );
        }
    }
    let _ = writeln!(svg, "</svg>");
    svg
}

/// A small RGB canvas.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![[255, 255, 255]; w * h],
        }
    }
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            self.px[y as usize * self.w + x as usize] = c;
        }
    }
    fn line(&mut self, a: DVec2, b: DVec2, c: [u8; 3]) {
        let n = ((b - a).length().ceil() as usize).max(1) * 2;
        for k in 0..=n {
            let p = a.lerp(b, k as f64 / n as f64);
            self.set(p.x.round() as i64, p.y.round() as i64, c);
        }
    }
    /// A line from `a` to `b` with an arrowhead at `b`.
    fn arrow(&mut self, a: DVec2, b: DVec2, c: [u8; 3]) {
        self.line(a, b, c);
        let d = (b - a).normalize_or(DVec2::X) * 7.0;
        let n = d.perp() * 0.6;
        self.line(b, b - d + n, c);
        self.line(b, b - d - n, c);
    }

    /// A capital letter of strokes, `size` pixels high, its lower left corner at `at`.
    fn glyph(&mut self, ch: char, at: DVec2, size: f64, c: [u8; 3]) {
        let strokes: &[[(f64, f64); 2]] = match ch {
            'A' => &[
                [(0.0, 0.0), (0.35, 1.0)],
                [(0.35, 1.0), (0.7, 0.0)],
                [(0.15, 0.4), (0.55, 0.4)],
            ],
            _ => &[],
        };
        for [p, q] in strokes {
            let map = |(x, y): (f64, f64)| at + DVec2::new(x * size, -y * size);
            self.line(map(*p), map(*q), c);
        }
    }

    fn png(&self) -> Vec<u8> {
        use std::io::Write as _;
        let mut raw = Vec::with_capacity((self.w * 3 + 1) * self.h);
        for y in 0..self.h {
            raw.push(0u8);
            for x in 0..self.w {
                raw.extend_from_slice(&self.px[y * self.w + x]);
            }
        }
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        let _ = z.write_all(&raw);
        let data = z.finish().unwrap_or_default();
        let mut out = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
        let mut chunk = |kind: &[u8; 4], body: &[u8]| {
            out.extend_from_slice(&(body.len() as u32).to_be_bytes());
            let mut c = flate2::Crc::new();
            c.update(kind);
            c.update(body);
            out.extend_from_slice(kind);
            out.extend_from_slice(body);
            out.extend_from_slice(&c.sum().to_be_bytes());
        };
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&(self.w as u32).to_be_bytes());
        ihdr.extend_from_slice(&(self.h as u32).to_be_bytes());
        ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
        chunk(b"IHDR", &ihdr);
        chunk(b"IDAT", &data);
        chunk(b"IEND", &[]);
        out
    }
}

/// The picture as a PNG image: anterior and side silhouettes (0.5 mm per
/// pixel, proximal end up, diaphysis bounds in red; the side view with
/// anterior to the right) and the midshaft section (8 pixels per mm; outer
/// shell black, canal red, anterior up), the anterior direction (φ = 0)
/// marked by blue arrows and an A.
pub fn bone_png(bone: &Bone) -> Vec<u8> {
    let cl = &bone.centerline;
    let vm = 0.5 * (bone.diaphysis[0] + bone.diaphysis[1]);
    let (c0, _, _, _) = cl.frame_at(0.0);
    let (c1, _, _, _) = cl.frame_at(cl.length());
    let axis = (c1 - c0).normalize_or(DVec3::NEG_Z);
    let (cm, tm, am, bm) = cl.frame_at(vm);
    let ant = (am - axis * am.dot(axis)).normalize_or(am);
    let bin = axis.cross(ant);
    let outer: Vec<[DVec3; 3]> = (0..bone.mesh.triangles.len())
        .filter(|&f| bone.mesh.labels[f] == Label::OuterCortex)
        .map(|f| bone.mesh.corners(f))
        .collect();
    let mut panels = Vec::new();
    for right in [bin, ant] {
        let proj: Vec<[DVec2; 3]> = outer
            .iter()
            .map(|t| t.map(|p| DVec2::new((p - cm).dot(right), (p - c0).dot(axis))))
            .collect();
        let (mut lo, mut hi) = (DVec2::splat(f64::MAX), DVec2::splat(f64::MIN));
        for p in proj.iter().flatten() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if !(lo.x < hi.x) {
            lo = DVec2::ZERO;
            hi = DVec2::ONE;
        }
        let w = (((hi.x - lo.x) / PX).ceil() as usize + 1).min(3000);
        let h = (((hi.y - lo.y) / PX).ceil() as usize + 1).min(4000);
        panels.push((lo, w, h, raster(&proj, lo, w, h)));
    }
    let sec_scale = 8.0;
    let rm = bone.profile_at(vm).radius.max(3.0);
    let sec = ((3.0 * rm * sec_scale) as usize).clamp(64, 1200);
    let pad = 20;
    let width = panels.iter().map(|p| p.1 + pad).sum::<usize>() + sec + 2 * pad;
    let height = panels.iter().map(|p| p.2).max().unwrap_or(1).max(sec) + 2 * pad;
    let mut cv = Canvas::new(width, height);
    let mut x0 = pad;
    for (lo, w, h, img) in &panels {
        for y in 0..*h {
            for x in 0..*w {
                if img[y * w + x] {
                    cv.set((x0 + x) as i64, (pad + y) as i64, [200, 185, 150]);
                }
            }
        }
        for v in bone.diaphysis {
            let (c, _, _, _) = cl.frame_at(v);
            let y = ((c - c0).dot(axis) - lo.y) / PX + pad as f64;
            cv.line(
                DVec2::new(x0 as f64, y),
                DVec2::new((x0 + w) as f64, y),
                [200, 40, 40],
            );
        }
        x0 += w + pad;
    }
    let centre = DVec2::new((x0 + sec / 2) as f64, (pad + sec / 2) as f64);
    for (label, color) in [
        (Label::OuterCortex, [0, 0, 0]),
        (Label::Canal, [200, 30, 30]),
    ] {
        for s in plane_section(bone, label, cm, tm) {
            let p = s.map(|q| centre + DVec2::new((q - cm).dot(bm), -(q - cm).dot(am)) * sec_scale);
            cv.line(p[0], p[1], color);
        }
    }
    cv.line(
        centre - DVec2::new(4.0, 0.0),
        centre + DVec2::new(4.0, 0.0),
        [0, 0, 200],
    );
    // The anterior direction (φ = 0): up in the section, right in the side view.
    let blue = [0, 0, 200];
    let reach = (1.35 * rm * sec_scale).min(0.5 * sec as f64 - 4.0);
    let tip = centre - DVec2::new(0.0, reach);
    cv.arrow(centre, tip, blue);
    cv.glyph('A', tip + DVec2::new(6.0, -2.0), 10.0, blue);
    let (lo, w, _, _) = &panels[1];
    let side_x0 = (pad + panels[0].1 + pad) as f64;
    let (ym, _, _, _) = cl.frame_at(0.06 * cl.length());
    let y = ((ym - c0).dot(axis) - lo.y) / PX + pad as f64;
    let right_edge = side_x0 + *w as f64;
    cv.arrow(
        DVec2::new(right_edge - 40.0, y),
        DVec2::new(right_edge + 6.0, y),
        blue,
    );
    cv.glyph('A', DVec2::new(right_edge - 4.0, y - 16.0), 10.0, blue);
    cv.png()
}
