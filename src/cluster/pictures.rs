//! Pictures of the hierarchy, because people read these by eye: the dendrogram with its cut-off
//! line as SVG (the paper's Figure 4), and the features at frame 0 coloured by terminal group
//! as PNG (its Figures 1 and 3).

use std::fmt::Write as _;
use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::draw_filled_circle_mut;

use crate::cluster::linkage::Merge;
use crate::error::Result;
use crate::output::write_atomic;
use crate::palette::group_colour;

/// The leaves of the dendrogram in drawing order: a depth-first walk from the root.
fn leaf_order(merges: &[Merge], n: usize) -> Vec<usize> {
    let mut order = Vec::with_capacity(n);
    let mut stack = vec![n + merges.len() - 1];
    while let Some(c) = stack.pop() {
        if c < n {
            order.push(c);
        } else {
            let m = &merges[c - n];
            stack.push(m.b);
            stack.push(m.a);
        }
    }
    order
}

/// Writes the dendrogram as SVG: merges as brackets, leaves coloured by `labels`, and a dashed
/// line at `cut_height`.
pub fn write_dendrogram_svg(path: &Path, merges: &[Merge], labels: &[usize], cut_height: f64) -> Result<()> {
    let n = labels.len();
    let (width, height, margin) = (960.0f64, 480.0f64, 40.0f64);
    let top = merges.last().map_or(1.0, |m| m.height).max(1e-12);
    let sx = (width - 2.0 * margin) / n.max(2) as f64;
    let y_of = |h: f64| height - margin - (h / top) * (height - 2.0 * margin);
    let mut x = vec![0f64; n + merges.len()];
    let mut y = vec![y_of(0.0); n + merges.len()];
    for (rank, leaf) in leaf_order(merges, n).into_iter().enumerate() {
        x[leaf] = margin + (rank as f64 + 0.5) * sx;
    }
    let mut group = vec![None; n + merges.len()];
    for (i, &l) in labels.iter().enumerate() {
        group[i] = Some(l);
    }
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (i, m) in merges.iter().enumerate() {
        let c = n + i;
        x[c] = 0.5 * (x[m.a] + x[m.b]);
        y[c] = y_of(m.height);
        group[c] = if group[m.a] == group[m.b] { group[m.a] } else { None };
        let colour = match group[c] {
            Some(g) => {
                let [r, gr, b] = group_colour(g);
                format!("rgb({r},{gr},{b})")
            }
            None => "black".into(),
        };
        let _ = writeln!(
            svg,
            r#"<polyline points="{:.1},{:.1} {:.1},{:.1} {:.1},{:.1} {:.1},{:.1}" fill="none" stroke="{colour}" stroke-width="1.2"/>"#,
            x[m.a], y[m.a], x[m.a], y[c], x[m.b], y[c], x[m.b], y[m.b]
        );
    }
    let cy = y_of(cut_height);
    let _ = writeln!(
        svg,
        r#"<line x1="{margin}" y1="{cy:.1}" x2="{:.1}" y2="{cy:.1}" stroke="red" stroke-dasharray="6,4" stroke-width="1.5"/>"#,
        width - margin
    );
    let groups = labels.iter().max().map_or(0, |m| m + 1);
    let _ =
        writeln!(svg, r#"<text x="{margin}" y="{:.1}" fill="red">cut-off: {groups} terminal groups</text>"#, cy - 6.0);
    let _ = writeln!(svg, r#"<text x="{margin}" y="20">{n} features, height of the top merge {top:.3}</text>"#);
    svg.push_str("</svg>\n");
    write_atomic(path, |w| w.write_all(svg.as_bytes()))
}

/// Writes the features at their frame-0 positions, coloured by group, over `background` (the
/// first frame, or black).
pub fn write_groups_png(path: &Path, background: RgbImage, positions: &[[f32; 2]], labels: &[usize]) -> Result<()> {
    let mut img = background;
    for (p, &l) in positions.iter().zip(labels) {
        let centre = (p[0].round() as i32, p[1].round() as i32);
        draw_filled_circle_mut(&mut img, centre, 4, Rgb([0, 0, 0]));
        draw_filled_circle_mut(&mut img, centre, 3, Rgb(group_colour(l)));
    }
    crate::footage::write_image(path, &img.into())
}
