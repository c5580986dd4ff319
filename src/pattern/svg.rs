//! An SVG drawing of a pattern: both layers on the unwrapped cylinder,
//! fragments shaded and named, axes in mm for a given R.

use super::{Layer, Pattern, wrap01};
use std::fmt::Write;

const COLOURS: [&str; 8] = [
    "#cfe3f5", "#f7d9c4", "#d7efc9", "#f3e5ab", "#e3d0f2", "#f5c6cf", "#c9eee9", "#e6e6e6",
];

/// Draw `pattern` for a bone of generalized radius `radius_mm`.
pub fn pattern_svg(pattern: &Pattern, radius_mm: f64) -> String {
    let (ylo, yhi) = pattern.y_range();
    let pad = 0.6;
    let (ylo, yhi) = (ylo - pad, yhi + pad);
    let circ = std::f64::consts::TAU * radius_mm; // mm across
    let height = (yhi - ylo) * radius_mm; // mm tall
    let scale = 700.0 / circ.max(1e-9); // px per mm
    let (w, h) = (circ * scale, height * scale);
    let (ml, mt, panel_gap) = (60.0, 30.0, 50.0);
    let total_h = mt + 2.0 * h + panel_gap + 50.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="0 0 {:.0} {:.0}" font-family="sans-serif" font-size="12">"#,
        w + ml + 20.0,
        total_h,
        w + ml + 20.0,
        total_h
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (k, layer) in [Layer::Outer, Layer::Inner].into_iter().enumerate() {
        let top = mt + k as f64 * (h + panel_gap);
        let px = |x: f64| ml + wrap01(x) * w;
        let py = |y: f64| top + (y - ylo) / (yhi - ylo) * h;
        let _ = writeln!(
            s,
            r#"<text x="{ml}" y="{:.1}" font-weight="bold">{} layer — AO/OTA {} (R = {radius_mm:.1} mm)</text>"#,
            top - 8.0,
            if layer == Layer::Outer {
                "Outer (periosteal)"
            } else {
                "Inner (endosteal)"
            },
            pattern.ao_type.code()
        );
        // Shade regions on a grid of cells, runs of one region merged per row.
        let (nx, ny) = (160usize, 60usize);
        let mut grid = vec![u32::MAX; nx * ny];
        for j in 0..ny {
            let y = ylo + (j as f64 + 0.5) / ny as f64 * (yhi - ylo);
            let row = region_row(pattern, layer, y, nx);
            let mut run_start = 0usize;
            let mut run_region = usize::MAX;
            for i in 0..=nx {
                let r = if i < nx {
                    let x = (i as f64 + 0.5) / nx as f64;
                    let _ = x;
                    grid[j * nx + i] = row[i];
                    row[i] as usize
                } else {
                    usize::MAX
                };
                if r != run_region {
                    if run_region != usize::MAX {
                        let _ = writeln!(
                            s,
                            r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}"/>"#,
                            ml + run_start as f64 / nx as f64 * w,
                            top + j as f64 / ny as f64 * h,
                            (i - run_start) as f64 / nx as f64 * w + 0.4,
                            h / ny as f64 + 0.4,
                            COLOURS[run_region % COLOURS.len()]
                        );
                    }
                    run_start = i;
                    run_region = r;
                }
            }
        }
        for e in &pattern.edges {
            // Split the polyline where it crosses the seam.
            let mut d = String::new();
            let line = e.line(layer);
            for (i, p) in line.iter().enumerate() {
                let jump = i > 0 && (wrap01(p[0]) - wrap01(line[i - 1][0])).abs() > 0.5;
                if i > 0 && jump {
                    // Draw to the seam on both sides.
                    let q = line[i - 1];
                    let seam = if p[0].floor() != q[0].floor() {
                        p[0].floor().max(q[0].floor())
                    } else {
                        p[0].round()
                    };
                    let t = (seam - q[0]) / (p[0] - q[0]);
                    let ys = q[1] + t * (p[1] - q[1]);
                    let (xa, xb) = if p[0] > q[0] {
                        (ml + w, ml)
                    } else {
                        (ml, ml + w)
                    };
                    let _ = write!(d, "L{xa:.2},{:.2} M{xb:.2},{:.2} ", py(ys), py(ys));
                }
                let _ = write!(
                    d,
                    "{}{:.2},{:.2} ",
                    if i == 0 { "M" } else { "L" },
                    px(p[0]),
                    py(p[1])
                );
            }
            let _ = writeln!(
                s,
                r##"<path d="{d}" fill="none" stroke="#222" stroke-width="1.5"/>"##
            );
        }
        for (r, cell) in label_cells(&grid, nx, ny, pattern.regions.len())
            .into_iter()
            .enumerate()
        {
            if let Some((i, j)) = cell {
                let _ = writeln!(
                    s,
                    r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" dominant-baseline="middle">{r}: {}</text>"#,
                    ml + (i as f64 + 0.5) / nx as f64 * w,
                    top + (j as f64 + 0.5) / ny as f64 * h,
                    pattern.regions[r].role.name()
                );
            }
        }
        let _ = writeln!(
            s,
            r##"<rect x="{ml}" y="{top:.1}" width="{w:.1}" height="{h:.1}" fill="none" stroke="#888"/>"##
        );
        // Axes in mm.
        let step = nice_step(circ / 8.0);
        let mut mm = 0.0;
        while mm <= circ + 1e-9 {
            let x = ml + mm * scale;
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#888"/><text x="{x:.1}" y="{:.1}" text-anchor="middle" font-size="10">{mm:.0}</text>"##,
                top + h,
                top + h + 4.0,
                top + h + 15.0
            );
            mm += step;
        }
        let ystep = nice_step(height / 6.0);
        let mut ymm = (ylo * radius_mm / ystep).ceil() * ystep;
        while ymm <= yhi * radius_mm {
            let y = py(ymm / radius_mm);
            let _ = writeln!(
                s,
                r##"<line x1="{:.1}" y1="{y:.1}" x2="{ml}" y2="{y:.1}" stroke="#888"/><text x="{:.1}" y="{:.1}" text-anchor="end" font-size="10">{ymm:.0}</text>"##,
                ml - 4.0,
                ml - 6.0,
                y + 3.0
            );
            ymm += ystep;
        }
    }
    let _ = writeln!(
        s,
        r#"<text x="{ml}" y="{:.1}" font-size="11">x: around the shaft (mm of outer circumference, φ = 0 anterior); y: along the shaft (mm, distal down)</text>"#,
        total_h - 12.0
    );
    s.push_str("</svg>\n");
    s
}

/// The cell to label each region at: the one of its cells farthest (in
/// cells, 8-neighbour steps, x periodic across the seam) from any other
/// region and from the drawing's top and bottom, so that a label sits inside
/// its own region even when the region wraps around the seam or curls round
/// another (its centroid then lies elsewhere). Ties go to the first cell in
/// row order; `None` for a region with no cell.
fn label_cells(grid: &[u32], nx: usize, ny: usize, regions: usize) -> Vec<Option<(usize, usize)>> {
    let at = |i: usize, j: usize| grid[j * nx + i];
    let mut dist = vec![u32::MAX; nx * ny];
    let mut queue = std::collections::VecDeque::new();
    for j in 0..ny {
        for i in 0..nx {
            let r = at(i, j);
            let border = j == 0
                || j + 1 == ny
                || at((i + 1) % nx, j) != r
                || at((i + nx - 1) % nx, j) != r
                || at(i, j - 1) != r
                || at(i, j + 1) != r;
            if border {
                dist[j * nx + i] = 1;
                queue.push_back((i, j));
            }
        }
    }
    while let Some((i, j)) = queue.pop_front() {
        let d = dist[j * nx + i];
        for dj in [-1i64, 0, 1] {
            let jj = j as i64 + dj;
            if jj < 0 || jj >= ny as i64 {
                continue;
            }
            for di in [nx - 1, 0, 1] {
                let (ii, jj) = ((i + di) % nx, jj as usize);
                if dist[jj * nx + ii] == u32::MAX && at(ii, jj) == at(i, j) {
                    dist[jj * nx + ii] = d + 1;
                    queue.push_back((ii, jj));
                }
            }
        }
    }
    let mut best: Vec<Option<(u32, usize, usize)>> = vec![None; regions];
    for j in 0..ny {
        for i in 0..nx {
            let r = at(i, j) as usize;
            let d = dist[j * nx + i];
            if let Some(b) = best.get_mut(r)
                && b.is_none_or(|(bd, _, _)| d > bd)
            {
                *b = Some((d, i, j));
            }
        }
    }
    best.into_iter()
        .map(|b| b.map(|(_, i, j)| (i, j)))
        .collect()
}

/// [`Pattern::region_at`] at x = (i + ½)/nx for every column i of the row at
/// `y`: each line segment visits only the columns it spans.
fn region_row(pattern: &Pattern, layer: Layer, y: f64, nx: usize) -> Vec<u32> {
    let mut best = vec![(f64::INFINITY, 1u32); nx];
    let n = nx as f64;
    for e in &pattern.edges {
        for w in e.line(layer).windows(2) {
            let (p, q) = (w[0], w[1]);
            let Some((lo, hi)) = crate::pattern::x_span(p, q) else {
                continue;
            };
            // Columns k with (k + ½)/nx in [lo, hi), taken modulo nx.
            let k0 = (lo * n - 0.5).ceil() as i64;
            let k1 = (hi * n - 0.5).ceil() as i64;
            for k in k0..k1.min(k0 + nx as i64) {
                let xs = (k as f64 + 0.5) / n;
                let t = (xs - p[0]) / (q[0] - p[0]);
                let yc = p[1] + t * (q[1] - p[1]);
                let cell = &mut best[k.rem_euclid(nx as i64) as usize];
                if yc > y && yc < cell.0 {
                    // Walking +x, left is +y: the point below is on the right.
                    *cell = (yc, if q[0] > p[0] { e.right } else { e.left });
                }
            }
        }
    }
    best.into_iter().map(|b| b.1).collect()
}

fn nice_step(raw: f64) -> f64 {
    let e = 10f64.powf(raw.max(1e-9).log10().floor());
    let m = raw / e;
    e * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::{AoType, Engine, Rules};
    use crate::vocab::BoneKind;
    use rand::SeedableRng;

    /// Each region's label in the drawing, as pattern coordinates (x in
    /// turns, y in R) of the label's anchor, per layer.
    fn labels(svg: &str, p: &Pattern) -> Vec<(Layer, u32, f64, f64)> {
        // The same frame as pattern_svg.
        let (ylo, yhi) = p.y_range();
        let (ylo, yhi) = (ylo - 0.6, yhi + 0.6);
        let w = 700.0;
        let h = (yhi - ylo) * w / std::f64::consts::TAU;
        let mut out = Vec::new();
        for line in svg.lines().filter(|l| l.contains("dominant-baseline")) {
            let num = |key: &str| -> f64 {
                let a = line.find(key).unwrap() + key.len();
                line[a..a + line[a..].find('"').unwrap()].parse().unwrap()
            };
            let (x, y) = (num(" x=\""), num(" y=\""));
            let r: u32 = line[line.find('>').unwrap() + 1..]
                .split(':')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let (layer, top) = if y < 30.0 + h + 25.0 {
                (Layer::Outer, 30.0)
            } else {
                (Layer::Inner, 30.0 + h + 50.0)
            };
            out.push((layer, r, (x - 60.0) / w, ylo + (y - top) / h * (yhi - ylo)));
        }
        out
    }

    #[test]
    fn every_label_sits_inside_its_own_region_wherever_the_seam_falls() {
        let rules = Rules::embedded().unwrap();
        for ao in AoType::ALL {
            let engine = Engine::new(&rules, BoneKind::Femur, ao).unwrap();
            for seed in 0..3 {
                let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
                let base = engine.sample_valid(&mut rng, 200).unwrap().0;
                // Turn the pattern around the shaft so its regions straddle the seam.
                for shift in [0.0, 0.2, 0.45, 0.7, 0.9] {
                    let mut p = base.clone();
                    for n in &mut p.nodes {
                        n.outer[0] += shift;
                        n.inner[0] += shift;
                    }
                    for e in &mut p.edges {
                        for q in e.outer.iter_mut().chain(e.inner.iter_mut()) {
                            q[0] += shift;
                        }
                    }
                    let svg = pattern_svg(&p, 12.0);
                    let found = labels(&svg, &p);
                    assert!(
                        found.len() >= 4,
                        "{ao:?} seed {seed} shift {shift}: {found:?}"
                    );
                    for (layer, r, x, y) in found {
                        assert_eq!(
                            p.region_at(layer, x, y),
                            r,
                            "{ao:?} seed {seed} shift {shift}: label {r} on {layer:?} at ({x:.3}, {y:.3})"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn region_row_agrees_with_region_at() {
        let rules = Rules::embedded().unwrap();
        let nx = 160;
        for ao in AoType::ALL {
            let engine = Engine::new(&rules, BoneKind::Femur, ao).unwrap();
            for seed in 0..6 {
                let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
                let p = engine.sample_valid(&mut rng, 200).unwrap().0;
                let (ylo, yhi) = p.y_range();
                for layer in [Layer::Outer, Layer::Inner] {
                    for j in 0..25 {
                        let y = ylo - 0.1 + (j as f64 + 0.5) / 25.0 * (yhi - ylo + 0.2);
                        let row = region_row(&p, layer, y, nx);
                        for (i, r) in row.iter().enumerate() {
                            let x = (i as f64 + 0.5) / nx as f64;
                            assert_eq!(
                                *r,
                                p.region_at(layer, x, y),
                                "{ao:?} seed {seed} at ({x}, {y})"
                            );
                        }
                    }
                }
            }
        }
    }
}
