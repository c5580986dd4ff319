//! A picture of a round trip: the true pattern's lines and the extracted
//! ones over each other on both unwrapped layers, in mm — what a reader
//! looks at to see where and how an extraction went wrong.

use crate::pattern::{Layer, Pattern};
use std::fmt::Write;

/// Draw `truth` (black) and `extracted` (red, when there is one) on both
/// layers. x is in mm around the layer (turns × 2πρ, ρ = `radius_mm` on the
/// outer layer and `inner_radius_mm` on the inner one), y in mm along the
/// shaft (units of R × `radius_mm`), both from the case's placement.
pub fn overlay_svg(
    truth: &Pattern,
    extracted: Option<&Pattern>,
    radius_mm: f64,
    inner_radius_mm: f64,
    title: &str,
) -> String {
    let (mut ylo, mut yhi) = truth.y_range();
    if let Some(e) = extracted {
        let (a, b) = e.y_range();
        ylo = ylo.min(a);
        yhi = yhi.max(b);
    }
    let pad = 0.3;
    let (ylo, yhi) = ((ylo - pad) * radius_mm, (yhi + pad) * radius_mm);
    let circ_out = std::f64::consts::TAU * radius_mm;
    let scale = 700.0 / circ_out.max(1e-9); // px per mm, the same on both panels
    let h = (yhi - ylo) * scale;
    let (ml, mt, gap) = (60.0, 40.0, 60.0);
    let width = circ_out * scale + ml + 20.0;
    let total_h = mt + 2.0 * h + gap + 40.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{total_h:.0}" viewBox="0 0 {width:.0} {total_h:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{ml}" y="16" font-weight="bold">{}</text>"#,
        xml_escape(title)
    );
    for (k, layer) in [Layer::Outer, Layer::Inner].into_iter().enumerate() {
        let rho = if layer == Layer::Outer {
            radius_mm
        } else {
            inner_radius_mm
        };
        let circ = std::f64::consts::TAU * rho;
        let w = circ * scale;
        let top = mt + k as f64 * (h + gap);
        let _ = writeln!(
            s,
            r#"<text x="{ml}" y="{:.1}">{} layer (ρ = {rho:.1} mm): true black, extracted red</text>"#,
            top - 6.0,
            if layer == Layer::Outer {
                "outer (periosteal)"
            } else {
                "inner (endosteal)"
            }
        );
        let _ = writeln!(
            s,
            r##"<clipPath id="c{k}"><rect x="{ml}" y="{top:.1}" width="{w:.1}" height="{h:.1}"/></clipPath><rect x="{ml}" y="{top:.1}" width="{w:.1}" height="{h:.1}" fill="none" stroke="#888"/>"##
        );
        // Axes: every 10 mm.
        let mut t = (ylo / 10.0).ceil() * 10.0;
        while t <= yhi {
            let y = top + (t - ylo) * scale;
            let _ = writeln!(
                s,
                r##"<line x1="{:.1}" y1="{y:.1}" x2="{ml}" y2="{y:.1}" stroke="#888"/><text x="{:.1}" y="{:.1}" text-anchor="end">{t:.0}</text>"##,
                ml - 4.0,
                ml - 6.0,
                y + 4.0
            );
            t += 10.0;
        }
        let mut t = 0.0;
        while t <= circ {
            let x = ml + t * scale;
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#888"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{t:.0}</text>"##,
                top + h,
                top + h + 4.0,
                top + h + 16.0
            );
            t += 10.0;
        }
        let _ = writeln!(s, r#"<g clip-path="url(#c{k})" fill="none">"#);
        let mut draw = |p: &Pattern, colour: &str, width: f64| {
            for e in &p.edges {
                let pts = e.line(layer);
                if pts.len() < 2 {
                    continue;
                }
                // The polyline shifted so it starts in [0, 1), then drawn again one
                // turn to the left and right: the clip keeps what lies on the chart.
                let s0 = pts[0][0].floor();
                for shift in [-1.0, 0.0, 1.0] {
                    let d: String = pts
                        .iter()
                        .map(|q| {
                            format!(
                                "{:.1},{:.1} ",
                                ml + (q[0] - s0 + shift) * w,
                                top + (q[1] * radius_mm - ylo) * scale
                            )
                        })
                        .collect();
                    let _ = writeln!(
                        s,
                        r#"<polyline points="{d}" stroke="{colour}" stroke-width="{width}"/>"#
                    );
                }
            }
            for n in &p.nodes {
                let q = if layer == Layer::Outer {
                    n.outer
                } else {
                    n.inner
                };
                let x = ml + (q[0] - q[0].floor()) * w;
                let y = top + (q[1] * radius_mm - ylo) * scale;
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" stroke="{colour}"/>"#
                );
            }
        };
        draw(truth, "black", 2.0);
        if let Some(e) = extracted {
            draw(e, "#d62728", 1.2);
        }
        let _ = writeln!(s, "</g>");
    }
    let _ = writeln!(
        s,
        r#"<text x="{ml}" y="{:.1}">x: mm around the layer from φ0; y: mm along the shaft from the pattern's centre</text>"#,
        total_h - 8.0
    );
    s.push_str("</svg>\n");
    s
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
