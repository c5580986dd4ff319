//! Height maps as PNG heat maps: φ in degrees across, depth through the
//! cortex in mm down (periosteal layer on top), a colour bar in mm. Several
//! maps side by side share one colour scale. Text is drawn with the
//! embedded DejaVu Sans (`assets/fonts`), PNG encoded by the `png` crate.

use super::HeightMap;
use ab_glyph::{Font, FontRef, PxScale, ScaleFont};

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Viridis, nine stops (matplotlib's colour map, CC0).
const VIRIDIS: [[f64; 3]; 9] = [
    [68.0, 1.0, 84.0],
    [71.0, 44.0, 122.0],
    [59.0, 81.0, 139.0],
    [44.0, 113.0, 142.0],
    [33.0, 144.0, 141.0],
    [39.0, 173.0, 129.0],
    [92.0, 200.0, 99.0],
    [170.0, 220.0, 50.0],
    [253.0, 231.0, 37.0],
];

fn colour(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let i = (t.floor() as usize).min(VIRIDIS.len() - 2);
    let s = t - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|k| (a[k] + (b[k] - a[k]) * s).round() as u8)
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
    font: FontRef<'static>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![255; w * h * 3],
            font: FontRef::try_from_slice(FONT).expect("the embedded font parses"),
        }
    }

    fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.w && y < self.h {
            let i = (y * self.w + x) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    fn rect(&mut self, x0: usize, y0: usize, w: usize, h: usize, c: [u8; 3]) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.set(x, y, c);
            }
        }
    }

    fn text_width(&self, s: &str, size: f32) -> f32 {
        let f = self.font.as_scaled(PxScale::from(size));
        s.chars().map(|c| f.h_advance(f.glyph_id(c))).sum()
    }

    /// Text with its left end at x (anchor 0), centre (0.5) or right end (1),
    /// its baseline at y.
    fn text(&mut self, s: &str, x: f32, y: f32, size: f32, anchor: f32) {
        let scale = PxScale::from(size);
        let x0 = x - anchor * self.text_width(s, size);
        let mut caret = x0;
        let font = self.font.clone();
        let f = font.as_scaled(scale);
        for ch in s.chars() {
            let id = f.glyph_id(ch);
            let g = id.with_scale_and_position(scale, ab_glyph::point(caret, y));
            caret += f.h_advance(id);
            if let Some(o) = font.outline_glyph(g) {
                let b = o.px_bounds();
                o.draw(|gx, gy, cov| {
                    let (px, py) = (b.min.x as i64 + gx as i64, b.min.y as i64 + gy as i64);
                    if px < 0 || py < 0 {
                        return;
                    }
                    let (px, py) = (px as usize, py as usize);
                    if px >= self.w || py >= self.h {
                        return;
                    }
                    let i = (py * self.w + px) * 3;
                    for k in 0..3 {
                        let old = self.px[i + k] as f32;
                        self.px[i + k] = (old * (1.0 - cov)).round() as u8;
                    }
                });
            }
        }
    }

    fn png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.w as u32, self.h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().expect("PNG header to memory");
            wr.write_image_data(&self.px).expect("PNG data to memory");
        }
        out
    }
}

const PLOT_W: usize = 720;
const PLOT_H: usize = 220;
const LEFT: usize = 70;
const TOP: usize = 40;
const BOTTOM: usize = 50;
const GAP: usize = 40;
const BAR: usize = 110;
const GREY: [u8; 3] = [220, 220, 220];
const INK: [u8; 3] = [0, 0, 0];

/// One height map as a PNG, its colour scale from its own range.
pub fn heightmap_png(m: &HeightMap, title: &str) -> Vec<u8> {
    heightmaps_png(&[(m, title)], None)
}

/// Height maps side by side with one colour scale: `scale` (lo, hi mm), or
/// the range over all maps.
pub fn heightmaps_png(maps: &[(&HeightMap, &str)], scale: Option<(f64, f64)>) -> Vec<u8> {
    let (lo, hi) = scale.unwrap_or_else(|| {
        maps.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (m, _)| {
                (a.min(m.min_mm), b.max(m.max_mm))
            })
    });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 0.5, lo + 0.5)
    } else {
        (0.0, 1.0)
    };
    let n = maps.len().max(1);
    let w = LEFT + n * PLOT_W + (n - 1) * (GAP + LEFT) + GAP + BAR;
    let h = TOP + PLOT_H + BOTTOM;
    let mut cv = Canvas::new(w, h);
    for (k, (m, title)) in maps.iter().enumerate() {
        let x0 = LEFT + k * (PLOT_W + GAP + LEFT);
        let (ncol, nrow) = (m.phi_deg.len().max(1), m.depth.len().max(1));
        for py in 0..PLOT_H {
            let row = (py * nrow / PLOT_H).min(nrow - 1);
            for px in 0..PLOT_W {
                let col = (px * ncol / PLOT_W).min(ncol - 1);
                let v = m.heights.get(row * ncol + col).copied().unwrap_or(f64::NAN);
                let c = if v.is_finite() {
                    colour((v - lo) / (hi - lo))
                } else {
                    GREY
                };
                cv.set(x0 + px, TOP + py, c);
            }
        }
        // Frame and ticks.
        cv.rect(x0 - 1, TOP - 1, PLOT_W + 2, 1, INK);
        cv.rect(x0 - 1, TOP + PLOT_H, PLOT_W + 2, 1, INK);
        cv.rect(x0 - 1, TOP - 1, 1, PLOT_H + 2, INK);
        cv.rect(x0 + PLOT_W, TOP - 1, 1, PLOT_H + 2, INK);
        for deg in [0, 45, 90, 135, 180, 225, 270, 315, 360] {
            let x = x0 + (deg as usize * PLOT_W / 360).min(PLOT_W);
            cv.rect(x, TOP + PLOT_H, 1, 5, INK);
            cv.text(
                &format!("{deg}"),
                x as f32,
                (TOP + PLOT_H + 18) as f32,
                12.0,
                0.5,
            );
        }
        cv.text(
            "φ around the shaft (degrees)",
            (x0 + PLOT_W / 2) as f32,
            (TOP + PLOT_H + 40) as f32,
            13.0,
            0.5,
        );
        for k in 0..=2 {
            let y = TOP + k * (PLOT_H - 1) / 2;
            cv.rect(x0 - 5, y, 5, 1, INK);
            cv.text(
                &format!("{:.1}", m.thickness_mm * k as f64 / 2.0),
                (x0 - 8) as f32,
                (y + 4) as f32,
                12.0,
                1.0,
            );
        }
        cv.text("depth (mm)", (x0 - 40) as f32, (TOP - 8) as f32, 12.0, 0.5);
        cv.text(
            &format!(
                "{title}   mean {:.2} mm, range {:.2} mm",
                m.mean_mm, m.range_mm
            ),
            x0 as f32,
            (TOP - 14) as f32,
            14.0,
            0.0,
        );
    }
    // Colour bar.
    let bx = w - BAR + 10;
    for py in 0..PLOT_H {
        let t = 1.0 - py as f64 / (PLOT_H - 1) as f64;
        let c = colour(t);
        cv.rect(bx, TOP + py, 18, 1, c);
    }
    for k in 0..=4 {
        let y = TOP + k * (PLOT_H - 1) / 4;
        let v = hi - (hi - lo) * k as f64 / 4.0;
        cv.rect(bx + 18, y, 4, 1, INK);
        cv.text(
            &format!("{v:.1}"),
            (bx + 25) as f32,
            (y + 4) as f32,
            12.0,
            0.0,
        );
    }
    cv.text("height (mm)", (bx + 9) as f32, (TOP - 8) as f32, 12.0, 0.5);
    cv.png()
}
