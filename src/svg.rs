//! SVG charts drawn by hand: the one histogram writer, used by `bonefrac
//! stats` (fragment volumes) and `bonefrac patterns report` (measured values
//! against the rule tables' limits).

use std::fmt::Write;

/// One bar of a histogram: lower edge, upper edge (in the chart's unit) and count.
pub type Bin = (f64, f64, u64);

/// A histogram to draw.
#[derive(Clone, Debug)]
pub struct Histogram<'a> {
    /// Title above the chart (escaped for XML).
    pub title: &'a str,
    /// Unit of the x axis, written under it.
    pub unit: &'a str,
    /// The bars, left to right, of equal width; the x axis runs from the
    /// first bar's lower edge to the last bar's upper edge.
    pub bins: &'a [Bin],
    /// Vertical lines drawn dashed in red with a label, e.g. a rule's
    /// `min` and `max`; a non-finite value or one outside the axis is not drawn.
    pub markers: &'a [(f64, String)],
    /// Decimals of the x-axis values (the bars' tooltips get one more).
    pub decimals: usize,
}

/// Escape `&`, `<` and `>` for XML text.
pub(crate) fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// An SVG bar chart of a histogram: bars with their range and count as
/// tooltips, both axes with five ticks each, the markers, the unit and `count`.
pub fn histogram_svg(hist: &Histogram) -> String {
    let (w, h, ml, mb, mt, mr) = (640.0, 360.0, 60.0, 50.0, 30.0, 20.0);
    let (bins, unit, d) = (hist.bins, hist.unit, hist.decimals);
    let pw = w - ml - mr;
    let ph = h - mt - mb;
    let max = bins.iter().map(|b| b.2).max().unwrap_or(0).max(1) as f64;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="18" text-anchor="middle" font-size="13">{}</text>"#,
        w / 2.0,
        xml(hist.title)
    );
    let n = bins.len().max(1) as f64;
    for (i, b) in bins.iter().enumerate() {
        let bh = ph * b.2 as f64 / max;
        let x = ml + pw * i as f64 / n;
        let _ = writeln!(
            s,
            r##"<rect x="{x:.2}" y="{:.2}" width="{:.2}" height="{bh:.2}" fill="#4c78a8"><title>{:.p$}–{:.p$} {unit}: {}</title></rect>"##,
            mt + ph - bh,
            (pw / n - 1.0).max(0.5),
            b.0,
            b.1,
            b.2,
            p = d + 1
        );
    }
    let _ = writeln!(
        s,
        r#"<line x1="{ml}" y1="{}" x2="{}" y2="{}" stroke="black"/>"#,
        mt + ph,
        ml + pw,
        mt + ph
    );
    let _ = writeln!(
        s,
        r#"<line x1="{ml}" y1="{mt}" x2="{ml}" y2="{}" stroke="black"/>"#,
        mt + ph
    );
    if let (Some(first), Some(last)) = (bins.first(), bins.last()) {
        let (lo, hi) = (first.0, last.1);
        for k in 0..=4 {
            let t = k as f64 / 4.0;
            let v = lo + t * (hi - lo);
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{}" text-anchor="middle">{v:.d$}</text>"#,
                ml + t * pw,
                mt + ph + 16.0
            );
        }
        for (v, label) in hist.markers {
            if !(v.is_finite() && *v >= lo && *v <= hi && hi > lo) {
                continue;
            }
            let x = ml + (v - lo) / (hi - lo) * pw;
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{mt}" x2="{x:.1}" y2="{:.1}" stroke="#c00" stroke-dasharray="4,3"/><text x="{x:.1}" y="{:.1}" fill="#c00" text-anchor="middle">{}</text>"##,
                mt + ph,
                mt - 2.0,
                xml(label)
            );
        }
    }
    for k in 0..=4 {
        let t = k as f64 / 4.0;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{:.1}" text-anchor="end">{:.0}</text>"#,
            ml - 6.0,
            mt + ph - t * ph + 4.0,
            t * max
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        ml + pw / 2.0,
        h - 10.0,
        xml(unit)
    );
    let _ = writeln!(
        s,
        r#"<text x="14" y="{}" text-anchor="middle" transform="rotate(-90 14 {})">count</text>"#,
        mt + ph / 2.0,
        mt + ph / 2.0
    );
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_inside_the_axis_are_drawn_and_text_is_escaped() {
        let bins = [(0.0, 1.0, 2), (1.0, 2.0, 5)];
        let markers = [(0.5, "min 0.5".to_string()), (3.0, "max 3".to_string())];
        let s = histogram_svg(&Histogram {
            title: "a < b & c",
            unit: "mm",
            bins: &bins,
            markers: &markers,
            decimals: 2,
        });
        assert!(s.contains("a &lt; b &amp; c"));
        assert!(s.contains(">min 0.5</text>"));
        assert!(!s.contains("max 3"), "a marker off the axis is not drawn");
        assert!(s.contains("<title>1.000–2.000 mm: 5</title>"));
        assert!(s.contains(">2.00</text>"));
        assert_eq!(s.matches("<rect x=").count(), 2);
    }
}
