//! Radiographs of a CT: cone-beam line integrals of its attenuation, and
//! one projected mask per fragment.
//!
//! A [`View`] puts a point source at `sod_mm` from the isocentre (the CT's
//! centre) and a flat detector at `sdd_mm` from the source, both turned by
//! `azimuth_deg` about the long axis (+z): 0° is AP (the source anterior,
//! the beam running anterior to posterior), 90° puts the source on the
//! patient's right. The image's columns run along `z × s` (s the unit
//! vector from the isocentre to the source: for AP, the patient's right is
//! on the image's left, as a radiograph is read), its rows from proximal
//! (top) to distal. [`Geometry::projection`] is the 3×4 matrix that takes RAS
//! mm (homogeneous) to (column, row, 1) up to scale, pixel centres at
//! integers.
//!
//! [`render_view`]:
//! - the image: per pixel, the ray from the source to the pixel's centre
//!   through the CT by Joseph's method (a sample per voxel plane across the
//!   ray, bilinear in the plane) of μ = μ_water (1 + HU/1000) (HU → μ at
//!   the view's effective energy, μ_water from NIST XCOM), summed: the line
//!   integral ∫μ dl (Beer–Lambert: I = I₀ e^−∫μ dl); with `photons`, I is
//!   drawn from a Poisson law of mean I₀ e^−∫μ dl (plus the scatter
//!   fraction of I₀'s mean primary) and the image is −ln(I/I₀);
//! - the masks: each fragment mesh's triangles projected by the same matrix
//!   and filled (pixel centres inside), which is the fragment's exact
//!   silhouette; and the fracture-surface faces of all fragments likewise.

use crate::mesh::{Label, Mesh};
use crate::volume::Grid;
use glam::{DMat3, DVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One radiographic view (`[[output.radiographs.views]]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct View {
    /// The view's name, in its files' names (`xray_<name>.png`). Default value: "ap".
    pub name: String,
    /// The source's angle about the long axis from anterior towards the
    /// patient's right, degrees: 0 AP, 90 lateral (from the right), 45 an
    /// oblique. Default value: 0.
    pub azimuth_deg: f64,
    /// Source to detector, mm. Default value: 1150.
    pub sdd_mm: f64,
    /// Source to isocentre (the CT's centre), mm. Default value: 1000.
    pub sod_mm: f64,
    /// Detector columns and rows, pixels. Default value: [512, 512].
    pub pixels: [usize; 2],
    /// Detector pixel pitch, mm; none: the detector fits the CT's extent
    /// (its corners' projections) with 4 % to spare. Default value: none.
    pub pixel_mm: Option<f64>,
}

impl Default for View {
    fn default() -> Self {
        View {
            name: "ap".into(),
            azimuth_deg: 0.0,
            sdd_mm: 1150.0,
            sod_mm: 1000.0,
            pixels: [512, 512],
            pixel_mm: None,
        }
    }
}

/// Options of the radiographs (`[output.radiographs]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RadiographOptions {
    /// Write radiographs (needs `output.volume`). Default value: false.
    pub enabled: bool,
    /// The views. Default value: AP (0°) and lateral (90°).
    pub views: Vec<View>,
    /// Effective energy of the beam, keV (μ_water from NIST XCOM, 30–150
    /// keV, interpolated log-log). Default value: 60.
    pub energy_kev: f64,
    /// Photons per pixel reaching the detector unattenuated (I₀) for
    /// quantum noise; 0: none, the exact line integral. Default value: 0.
    pub photons: f64,
    /// Scatter as a share of the mean primary signal, added uniformly. Default value: 0.
    pub scatter_fraction: f64,
    /// Image value per unit of ∫μ dl in the 16-bit PNG. Default value: 1000.
    pub png_scale: f64,
}

impl Default for RadiographOptions {
    fn default() -> Self {
        RadiographOptions {
            enabled: false,
            views: vec![
                View::default(),
                View {
                    name: "lateral".into(),
                    azimuth_deg: 90.0,
                    ..View::default()
                },
            ],
            energy_kev: 60.0,
            photons: 0.0,
            scatter_fraction: 0.0,
            png_scale: 1000.0,
        }
    }
}

impl RadiographOptions {
    /// Check the options (with `volume`: whether `output.volume` is on, which
    /// radiographs need): `Err((dotted field, message))`.
    pub fn validate(&self, volume: bool) -> Result<(), (String, String)> {
        let f = |k: &str| format!("output.radiographs.{k}");
        if !self.enabled {
            return Ok(());
        }
        if !volume {
            return Err((
                f("enabled"),
                "radiographs are made from the CT: set output.volume.enabled = true".into(),
            ));
        }
        if self.views.is_empty() {
            return Err((f("views"), "no view".into()));
        }
        for (k, x, lo, hi) in [
            ("energy_kev", self.energy_kev, 30.0, 150.0),
            ("photons", self.photons, 0.0, 1e12),
            ("scatter_fraction", self.scatter_fraction, 0.0, 10.0),
            ("png_scale", self.png_scale, 1e-6, 1e9),
        ] {
            if !(x.is_finite() && (lo..=hi).contains(&x)) {
                return Err((f(k), format!("{x} must be within [{lo}, {hi}]")));
            }
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, v) in self.views.iter().enumerate() {
            let at = |k: &str| format!("output.radiographs.views[{i}].{k}");
            let ok_name = !v.name.is_empty()
                && v.name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !ok_name {
                return Err((
                    at("name"),
                    format!(
                        "{:?}: letters, digits, _ and - only (it names files)",
                        v.name
                    ),
                ));
            }
            if !names.insert(v.name.as_str()) {
                return Err((at("name"), format!("{:?} names two views", v.name)));
            }
            if !(v.azimuth_deg.is_finite()) {
                return Err((at("azimuth_deg"), "must be finite".into()));
            }
            if !(v.sod_mm.is_finite()
                && v.sod_mm > 0.0
                && v.sdd_mm.is_finite()
                && v.sdd_mm > v.sod_mm)
            {
                return Err((
                    at("sdd_mm"),
                    format!(
                        "source to detector {} mm must exceed source to isocentre {} mm > 0",
                        v.sdd_mm, v.sod_mm
                    ),
                ));
            }
            if !v.pixels.iter().all(|p| (1..=8192).contains(p)) {
                return Err((
                    at("pixels"),
                    format!("{:?}: each within 1..=8192", v.pixels),
                ));
            }
            if let Some(p) = v.pixel_mm {
                if !(p.is_finite() && p > 0.0 && p <= 100.0) {
                    return Err((at("pixel_mm"), format!("{p} must be within (0, 100] mm")));
                }
            }
        }
        Ok(())
    }
}

/// Water's mass attenuation coefficient with coherent scattering, cm²/g
/// (NIST XCOM), at 30, 40, 50, 60, 80, 100 and 150 keV.
const WATER: [(f64, f64); 7] = [
    (30.0, 0.3756),
    (40.0, 0.2683),
    (50.0, 0.2269),
    (60.0, 0.2059),
    (80.0, 0.1837),
    (100.0, 0.1707),
    (150.0, 0.1505),
];

/// μ of water at `kev` (clamped to 30–150 keV), per mm (density 1 g/cm³).
pub fn mu_water_per_mm(kev: f64) -> f64 {
    let e = kev.clamp(WATER[0].0, WATER[WATER.len() - 1].0);
    let i = WATER
        .windows(2)
        .position(|w| e <= w[1].0)
        .unwrap_or(WATER.len() - 2);
    let ((e0, m0), (e1, m1)) = (WATER[i], WATER[i + 1]);
    let t = (e.ln() - e0.ln()) / (e1.ln() - e0.ln());
    (m0.ln() + t * (m1.ln() - m0.ln())).exp() / 10.0
}

/// A view's geometry once placed: source, detector axes and pitch.
#[derive(Clone, Copy, Debug)]
pub struct Geometry {
    /// The source, RAS mm.
    pub source: DVec3,
    /// Unit vector from the isocentre to the source.
    pub s: DVec3,
    /// The detector's column direction (unit).
    pub u: DVec3,
    /// The detector's row direction (unit: distal).
    pub v: DVec3,
    /// Source to detector, mm.
    pub sdd: f64,
    /// Pixel pitch, mm.
    pub pitch: f64,
    /// Columns, rows.
    pub pixels: [usize; 2],
}

impl Geometry {
    /// The 3×4 projection matrix (row-major): RAS mm → (column, row, 1)·w.
    pub fn projection(&self) -> [[f64; 4]; 3] {
        let f = self.sdd / self.pitch;
        let (cx, cy) = (
            0.5 * (self.pixels[0] as f64 - 1.0),
            0.5 * (self.pixels[1] as f64 - 1.0),
        );
        // Camera rows: u, v and the beam direction −s; K = [f 0 cx; 0 f cy; 0 0 1].
        let r = DMat3::from_cols(self.u, self.v, -self.s).transpose();
        let t = -(r * self.source);
        let k = DMat3::from_cols(
            DVec3::new(f, 0.0, 0.0),
            DVec3::new(0.0, f, 0.0),
            DVec3::new(cx, cy, 1.0),
        );
        let kr = k * r;
        let kt = k * t;
        let row = |i: usize| [kr.col(0)[i], kr.col(1)[i], kr.col(2)[i], kt[i]];
        [row(0), row(1), row(2)]
    }

    /// Where `p` (RAS mm) lands on the detector: (column, row), pixel
    /// centres at integers; `None` behind the source.
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        let d = p - self.source;
        let depth = -d.dot(self.s);
        if depth <= 1e-9 {
            return None;
        }
        let f = self.sdd / (self.pitch * depth);
        Some((
            0.5 * (self.pixels[0] as f64 - 1.0) + f * d.dot(self.u),
            0.5 * (self.pixels[1] as f64 - 1.0) + f * d.dot(self.v),
        ))
    }

    /// The detector position of pixel (column, row)'s centre, RAS mm.
    pub fn pixel(&self, col: f64, row: f64) -> DVec3 {
        let centre = self.source - self.s * self.sdd;
        centre
            + self.u * (col - 0.5 * (self.pixels[0] as f64 - 1.0)) * self.pitch
            + self.v * (row - 0.5 * (self.pixels[1] as f64 - 1.0)) * self.pitch
    }
}

impl View {
    /// The view placed around `grid` (its centre the isocentre).
    pub fn geometry(&self, grid: &Grid) -> Geometry {
        let o = DVec3::from_array(grid.origin);
        let far = o + DVec3::from_array(grid.spacing)
            * DVec3::new(
                grid.dims[0] as f64 - 1.0,
                grid.dims[1] as f64 - 1.0,
                grid.dims[2] as f64 - 1.0,
            );
        let c = 0.5 * (o + far);
        let a = self.azimuth_deg.to_radians();
        let s = DVec3::new(a.sin(), a.cos(), 0.0);
        let u = DVec3::Z.cross(s);
        let v = -DVec3::Z;
        let mut g = Geometry {
            source: c + s * self.sod_mm,
            s,
            u,
            v,
            sdd: self.sdd_mm,
            pitch: self.pixel_mm.unwrap_or(1.0),
            pixels: self.pixels,
        };
        if self.pixel_mm.is_none() {
            // Fit the eight corners of the grid's box.
            let mut need: f64 = 0.0;
            for k in 0..8 {
                let p = DVec3::new(
                    if k & 1 == 0 { o.x } else { far.x },
                    if k & 2 == 0 { o.y } else { far.y },
                    if k & 4 == 0 { o.z } else { far.z },
                );
                let d = p - g.source;
                let depth = (-d.dot(s)).max(1e-9);
                let m = self.sdd_mm / depth;
                need = need
                    .max(2.0 * (d.dot(u) * m).abs() / self.pixels[0] as f64)
                    .max(2.0 * (d.dot(v) * m).abs() / self.pixels[1] as f64);
            }
            g.pitch = need * 1.04;
        }
        g
    }
}

/// One rendered view.
#[derive(Clone, Debug)]
pub struct Radiograph {
    /// Its geometry.
    pub geometry: Geometry,
    /// ∫μ dl per pixel, row-major (columns fastest).
    pub line_integral: Vec<f32>,
    /// Per fragment, its mask (row-major, true inside its silhouette).
    pub masks: Vec<Vec<bool>>,
    /// The fracture surfaces' mask.
    pub fracture: Vec<bool>,
}

/// Render `view` of a CT (`hu` on `grid`, RAS) and its fragments (`meshes`,
/// RAS, in the CT's pose), as the module says; quantum noise from `seed`.
pub fn render_view(
    grid: &Grid,
    hu: &[i16],
    meshes: &[&Mesh],
    view: &View,
    opts: &RadiographOptions,
    seed: u64,
) -> Radiograph {
    let g = view.geometry(grid);
    let mu_w = mu_water_per_mm(opts.energy_kev) as f32;
    let [w, h] = g.pixels;
    let mut line_integral = vec![0f32; w * h];
    line_integral
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(row, out)| {
            for (col, px) in out.iter_mut().enumerate() {
                let end = g.pixel(col as f64, row as f64);
                *px = mu_w * ray_sum(grid, hu, g.source, end) / 1000.0;
            }
        });
    if opts.photons > 0.0 {
        add_quantum_noise(&mut line_integral, opts, seed);
    }
    let masks = meshes.par_iter().map(|m| fill(&g, m, |_| true)).collect();
    let mut fracture = vec![false; w * h];
    for m in meshes {
        let f = fill(&g, m, |l| l == Label::Fracture);
        for (a, b) in fracture.iter_mut().zip(f) {
            *a |= b;
        }
    }
    Radiograph {
        geometry: g,
        line_integral,
        masks,
        fracture,
    }
}

/// ∫ (1000 + HU) dl from `a` to `b` through the grid by Joseph's method
/// (P. M. Joseph, "An improved algorithm for reprojecting rays through
/// pixel images", IEEE TMI 1(3), 1982): one sample per voxel plane across
/// the ray's principal axis, bilinear in that plane, each worth the ray's
/// length between two planes. Voxels outside read as HU −1000 (μ = 0).
fn ray_sum(grid: &Grid, hu: &[i16], a: DVec3, b: DVec3) -> f32 {
    let o = DVec3::from_array(grid.origin);
    let sp = DVec3::from_array(grid.spacing);
    let dims = grid.dims;
    // The ray in index space: q(t) = q0 + t·dq, t in [0, 1].
    let q0 = (a - o) / sp;
    let dq = (b - a) / sp;
    let m = if dq.x.abs() >= dq.y.abs() && dq.x.abs() >= dq.z.abs() {
        0
    } else if dq.y.abs() >= dq.z.abs() {
        1
    } else {
        2
    };
    if dq[m].abs() < 1e-12 {
        return 0.0;
    }
    let (u, w) = ((m + 1) % 3, (m + 2) % 3);
    let stride = [1, dims[0], dims[0] * dims[1]];
    // Planes p along m between the ends and inside the grid.
    let (t_lo, t_hi) = (
        (0.0 - q0[m]) / dq[m],
        ((dims[m] - 1) as f64 - q0[m]) / dq[m],
    );
    let (t_lo, t_hi) = (t_lo.min(t_hi).max(0.0), t_lo.max(t_hi).min(1.0));
    if t_hi < t_lo {
        return 0.0;
    }
    let (pa, pb) = (q0[m] + t_lo * dq[m], q0[m] + t_hi * dq[m]);
    let (p0, p1) = (pa.min(pb).ceil() as isize, pa.max(pb).floor() as isize);
    let (nu, nw) = (dims[u] as isize, dims[w] as isize);
    let at = |p: isize, i: isize, j: isize| -> f32 {
        if i < 0 || j < 0 || i >= nu || j >= nw {
            return 0.0;
        }
        let idx = p as usize * stride[m] + i as usize * stride[u] + j as usize * stride[w];
        (1000.0 + hu[idx] as f32).max(0.0)
    };
    let mut sum = 0.0f32;
    for p in p0..=p1 {
        let t = (p as f64 - q0[m]) / dq[m];
        let (qu, qw) = (q0[u] + t * dq[u], q0[w] + t * dq[w]);
        let (fu, fw) = (qu.floor(), qw.floor());
        let (i, j) = (fu as isize, fw as isize);
        if i < -1 || j < -1 || i >= nu || j >= nw {
            continue;
        }
        let (tu, tw) = ((qu - fu) as f32, (qw - fw) as f32);
        let c0 = at(p, i, j) * (1.0 - tu) + at(p, i + 1, j) * tu;
        let c1 = at(p, i, j + 1) * (1.0 - tu) + at(p, i + 1, j + 1) * tu;
        sum += c0 * (1.0 - tw) + c1 * tw;
    }
    // World length between consecutive planes.
    let step = (b - a).length() / dq[m].abs();
    sum * step as f32
}

/// Quantum noise and scatter on the line integrals (see the module).
fn add_quantum_noise(p: &mut [f32], opts: &RadiographOptions, seed: u64) {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Poisson};
    let i0 = opts.photons;
    let mean_primary: f64 =
        p.iter().map(|x| i0 * (-(*x as f64)).exp()).sum::<f64>() / p.len().max(1) as f64;
    let scatter = opts.scatter_fraction.max(0.0) * mean_primary;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    for x in p.iter_mut() {
        let mean = i0 * (-(*x as f64)).exp() + scatter;
        let n = Poisson::new(mean.max(1e-9))
            .map(|d| d.sample(&mut rng))
            .unwrap_or(mean);
        *x = (-((n.max(0.5)) / i0).ln()) as f32;
    }
}

/// The pixels whose centres lie inside the projection of a face of `m`
/// whose label passes `keep`.
fn fill(g: &Geometry, m: &Mesh, keep: impl Fn(Label) -> bool) -> Vec<bool> {
    let [w, h] = g.pixels;
    let mut mask = vec![false; w * h];
    let projected: Vec<Option<(f64, f64)>> = m.positions.iter().map(|p| g.project(*p)).collect();
    for (f, t) in m.triangles.iter().enumerate() {
        if !keep(m.labels.get(f).copied().unwrap_or(Label::Unlabelled)) {
            continue;
        }
        let (Some(a), Some(b), Some(c)) = (
            projected[t[0] as usize],
            projected[t[1] as usize],
            projected[t[2] as usize],
        ) else {
            continue;
        };
        let (x0, x1) = (a.0.min(b.0).min(c.0), a.0.max(b.0).max(c.0));
        let (y0, y1) = (a.1.min(b.1).min(c.1), a.1.max(b.1).max(c.1));
        if x1 < 0.0 || y1 < 0.0 || x0 > (w - 1) as f64 || y0 > (h - 1) as f64 {
            continue;
        }
        let area = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area == 0.0 {
            continue;
        }
        let edge = |p: (f64, f64), q: (f64, f64), x: f64, y: f64| {
            ((q.0 - p.0) * (y - p.1) - (q.1 - p.1) * (x - p.0)) * area.signum()
        };
        for y in (y0.ceil().max(0.0) as usize)..=(y1.floor().min((h - 1) as f64) as usize) {
            for x in (x0.ceil().max(0.0) as usize)..=(x1.floor().min((w - 1) as f64) as usize) {
                let (xf, yf) = (x as f64, y as f64);
                if edge(a, b, xf, yf) >= 0.0
                    && edge(b, c, xf, yf) >= 0.0
                    && edge(c, a, xf, yf) >= 0.0
                {
                    mask[x + w * y] = true;
                }
            }
        }
    }
    mask
}

/// A 16-bit grey PNG of the line integrals (value = ∫μ dl · `scale`,
/// clamped to 0..=65535).
pub fn png16(r: &Radiograph, scale: f64) -> Vec<u8> {
    let [w, h] = r.geometry.pixels;
    let mut data = Vec::with_capacity(2 * w * h);
    for x in &r.line_integral {
        let v = ((*x as f64) * scale).round().clamp(0.0, 65535.0) as u16;
        data.extend_from_slice(&v.to_be_bytes());
    }
    encode_png(w, h, png::BitDepth::Sixteen, &data)
}

/// An 8-bit PNG of a mask (255 inside).
pub fn mask_png(mask: &[bool], pixels: [usize; 2]) -> Vec<u8> {
    let data: Vec<u8> = mask.iter().map(|m| if *m { 255 } else { 0 }).collect();
    encode_png(pixels[0], pixels[1], png::BitDepth::Eight, &data)
}

fn encode_png(w: usize, h: usize, depth: png::BitDepth, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, w as u32, h as u32);
        e.set_color(png::ColorType::Grayscale);
        e.set_depth(depth);
        let mut wr = e.write_header().expect("PNG header to memory");
        wr.write_image_data(data).expect("PNG data to memory");
    }
    out
}

/// A mask's COCO run-length encoding (uncompressed: `counts` alternate
/// runs of 0 and 1 in column-major order, starting with 0s) and its box
/// `[x, y, width, height]` and area (pixels).
pub fn coco_rle(mask: &[bool], pixels: [usize; 2]) -> (Vec<u32>, [u32; 4], u64) {
    let [w, h] = pixels;
    let mut counts = Vec::new();
    let (mut run, mut cur) = (0u32, false);
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    let mut area = 0u64;
    for x in 0..w {
        for y in 0..h {
            let m = mask[x + w * y];
            if m {
                area += 1;
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x);
                y1 = y1.max(y);
            }
            if m != cur {
                counts.push(run);
                run = 0;
                cur = m;
            }
            run += 1;
        }
    }
    counts.push(run);
    let bbox = if area == 0 {
        [0, 0, 0, 0]
    } else {
        [
            x0 as u32,
            y0 as u32,
            (x1 - x0 + 1) as u32,
            (y1 - y0 + 1) as u32,
        ]
    };
    (counts, bbox, area)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn water_attenuation_matches_xcom_at_the_table_points() {
        assert!((mu_water_per_mm(60.0) - 0.02059).abs() < 1e-9);
        let m = mu_water_per_mm(70.0);
        assert!(m < 0.02059 && m > 0.01837, "{m}");
    }

    #[test]
    fn projection_matrix_agrees_with_project() {
        let grid = Grid {
            dims: [40, 30, 100],
            origin: [-10.0, -7.5, -50.0],
            spacing: [0.5, 0.5, 1.0],
        };
        for az in [0.0, 37.0, 90.0] {
            let v = View {
                azimuth_deg: az,
                ..View::default()
            };
            let g = v.geometry(&grid);
            let p = g.projection();
            for x in [DVec3::new(3.0, -2.0, 10.0), DVec3::new(-8.0, 5.0, -40.0)] {
                let h = [0, 1, 2].map(|r| p[r][0] * x.x + p[r][1] * x.y + p[r][2] * x.z + p[r][3]);
                let (c, r) = g.project(x).unwrap();
                assert!((h[0] / h[2] - c).abs() < 1e-9 && (h[1] / h[2] - r).abs() < 1e-9);
            }
            // A pixel's centre projects back onto itself.
            let (c, r) = g.project(g.pixel(100.0, 200.0)).unwrap();
            assert!((c - 100.0).abs() < 1e-9 && (r - 200.0).abs() < 1e-9);
        }
        // AP: the patient's right (+x) on the image's left, proximal (+z) at the top.
        let g = View::default().geometry(&grid);
        let (cr, _) = g.project(DVec3::new(5.0, 0.0, 0.0)).unwrap();
        let (cl, _) = g.project(DVec3::new(-5.0, 0.0, 0.0)).unwrap();
        assert!(cr < cl);
        let (_, top) = g.project(DVec3::new(0.0, 0.0, 40.0)).unwrap();
        let (_, bottom) = g.project(DVec3::new(0.0, 0.0, -40.0)).unwrap();
        assert!(top < bottom);
    }

    /// A tube of known μ along z: each pixel of the central row against the
    /// closed-form chord through the annulus of its cone-beam ray.
    #[test]
    fn a_tube_projects_to_its_closed_form_line_integrals() {
        let (r1, r2, h) = (6.0, 10.0, 1000.0);
        let s = 0.2;
        let n = 121;
        let grid = Grid {
            dims: [n, n, 11],
            origin: [-12.0, -12.0, -1.0],
            spacing: [s, s, s],
        };
        let mut hu = vec![-1000i16; grid.len()];
        for k in 0..11 {
            for j in 0..n {
                for i in 0..n {
                    let p = grid.point(i, j, k);
                    let r = p.truncate().length();
                    if (r1..=r2).contains(&r) {
                        hu[i + n * (j + n * k)] = h as i16;
                    }
                }
            }
        }
        let view = View {
            pixels: [64, 3],
            pixel_mm: Some(0.5),
            ..View::default()
        };
        let opts = RadiographOptions::default();
        let img = render_view(&grid, &hu, &[], &view, &opts, 0);
        let g = img.geometry;
        let mu = mu_water_per_mm(opts.energy_kev) * (1.0 + h / 1000.0);
        let chord = |b: f64| {
            let c = |r: f64| {
                if b < r {
                    2.0 * (r * r - b * b).sqrt()
                } else {
                    0.0
                }
            };
            c(r2) - c(r1)
        };
        let (mut worst, mut got_sum, mut want_sum) = (0.0f64, 0.0, 0.0);
        for col in 0..64 {
            let end = g.pixel(col as f64, 1.0);
            // The ray's closest approach to the z axis (it runs in z = 0).
            let (a, d) = (g.source.truncate(), (end - g.source).truncate());
            let t = -a.dot(d) / d.length_squared();
            let b = (a + d * t).length();
            let want = mu * chord(b);
            let got = img.line_integral[col + 64] as f64;
            (got_sum, want_sum) = (got_sum + got, want_sum + want);
            // Away from the grazing rays, where a voxel's staircase counts.
            if b < r1 - 1.0 || (b > r1 + 1.0 && b < r2 - 1.0) {
                worst = worst.max((got - want).abs() / want);
            } else if b > r2 + 0.5 {
                assert!(got.abs() < 1e-6, "col {col}: {got} outside the tube");
            }
        }
        assert!(worst < 0.025, "worst relative error {worst}");
        assert!(
            (got_sum - want_sum).abs() < 0.005 * want_sum,
            "{got_sum} vs {want_sum}"
        );
    }

    #[test]
    fn rle_round_trips() {
        let pixels = [5, 4];
        let mut m = vec![false; 20];
        for &(x, y) in &[(1, 1), (1, 2), (2, 2), (4, 3)] {
            m[x + 5 * y] = true;
        }
        let (counts, bbox, area) = coco_rle(&m, pixels);
        assert_eq!(area, 4);
        assert_eq!(bbox, [1, 1, 4, 3]);
        assert_eq!(counts.iter().sum::<u32>(), 20);
        // Decode column-major.
        let mut back = vec![false; 20];
        let (mut i, mut v) = (0usize, false);
        for c in counts {
            for _ in 0..c {
                let (x, y) = (i / 4, i % 4);
                back[x + 5 * y] = v;
                i += 1;
            }
            v = !v;
        }
        assert_eq!(back, m);
    }
}
