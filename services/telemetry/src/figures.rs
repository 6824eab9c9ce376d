//! Report figures on the software canvas: [`Figure`]s of titled panels in a grid (polylines
//! coloured per segment, shaded bands, filled shapes, a legend), [`Heatmap`]s with a value in
//! each cell, and filmstrip rows with their labels ([`labelled_rows`]). `orchestrator report`
//! draws the thesis's figures with them; the line plots of [`crate::plot`] share their axes.

use devvfs_core::canvas::{Canvas, Rgb};

use crate::plot::{self, text, text_width};

const WHITE: Rgb = [255, 255, 255];
const INK: Rgb = [20, 20, 20];

/// `c` mixed with white: `strength` 1 is `c`, 0 is white (faint lines, bands).
pub fn faint(c: Rgb, strength: f64) -> Rgb {
    let s = strength.clamp(0.0, 1.0);
    c.map(|v| (255.0 - (255.0 - v as f64) * s).round() as u8)
}

/// The mix `(1 - t) a + t b`.
pub fn mix(a: Rgb, b: Rgb, t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    [0, 1, 2].map(|i| (a[i] as f64 * (1.0 - t) + b[i] as f64 * t).round() as u8)
}

/// A polyline in data coordinates; segment i (from point i to i + 1) has `colors[i]`, or
/// `colors[0]` when there is one colour.
#[derive(Clone, Debug, Default)]
pub struct Line {
    pub points: Vec<(f64, f64)>,
    pub colors: Vec<Rgb>,
    pub width: f64,
}

impl Line {
    /// One colour throughout.
    pub fn new(points: Vec<(f64, f64)>, color: Rgb, width: f64) -> Line {
        Line { points, colors: vec![color], width }
    }
}

/// A shaded band between `lo` and `hi` over `x` (e.g. mean ± sd).
#[derive(Clone, Debug, Default)]
pub struct Band {
    pub x: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub color: Rgb,
}

/// One panel: axes over its data (or the given ranges) with bands, shapes, then lines on top.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    /// Data ranges; `None`: the data's (shapes included).
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Filled polygons in data coordinates (e.g. terrain), drawn first.
    pub shapes: Vec<(Vec<(f64, f64)>, Rgb)>,
    pub bands: Vec<Band>,
    pub lines: Vec<Line>,
    /// A line of text at the panel's bottom right (e.g. `n = 5`).
    pub note: Option<String>,
    /// A panel without data says this in its middle (e.g. `no recordings`).
    pub empty_text: Option<String>,
}

impl Panel {
    fn has_data(&self) -> bool {
        self.lines.iter().any(|l| !l.points.is_empty()) || self.bands.iter().any(|b| !b.x.is_empty())
    }

    fn range(&self, pick: impl Fn((f64, f64)) -> f64) -> (f64, f64) {
        let mut v: Vec<f64> = self.lines.iter().flat_map(|l| l.points.iter().map(|&p| pick(p))).collect();
        for b in &self.bands {
            for (i, &x) in b.x.iter().enumerate() {
                let (lo, hi) = (b.lo.get(i).copied().unwrap_or(f64::NAN), b.hi.get(i).copied().unwrap_or(f64::NAN));
                v.extend([pick((x, lo)), pick((x, hi))]);
            }
        }
        v.extend(self.shapes.iter().flat_map(|(s, _)| s.iter().map(|&p| pick(p))));
        let v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return (0.0, 1.0);
        }
        (v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    }
}

/// A figure: a title, panels in rows of `cols`, each `panel_size` pixels, and a legend row.
#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
    pub cols: usize,
    pub panel_size: (usize, usize),
    pub legend: Vec<(String, Rgb)>,
}

impl Default for Figure {
    fn default() -> Self {
        Figure { title: String::new(), panels: Vec::new(), cols: 1, panel_size: (440, 320), legend: Vec::new() }
    }
}

/// Height of the figure's title row and of its legend row.
const TITLE_H: usize = 30;
const LEGEND_H: usize = 26;
/// Height of a panel's title above its axes.
const PANEL_TITLE_H: i64 = 22;

/// Draws a [`Figure`].
pub fn draw_figure(fig: &Figure) -> Canvas {
    let cols = fig.cols.clamp(1, fig.panels.len().max(1));
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let (pw, ph) = (fig.panel_size.0.max(120), fig.panel_size.1.max(100));
    let legend_h = if fig.legend.is_empty() { 0 } else { LEGEND_H };
    let legend_w: i64 = fig.legend.iter().map(|(n, _)| 48 + text_width(n)).sum::<i64>() + 10;
    let width = (cols * pw).max((text_width(&fig.title) + 20) as usize).max(legend_w as usize);
    let mut c = Canvas::new(width, TITLE_H + rows * ph + legend_h, WHITE);
    text(&mut c, &fig.title, 10, 10, INK);
    for (i, p) in fig.panels.iter().enumerate() {
        let (x0, y0) = ((i % cols * pw) as i64, (TITLE_H + i / cols * ph) as i64);
        draw_panel(&mut c, p, (x0, y0, pw as i64, ph as i64));
    }
    if !fig.legend.is_empty() {
        let y = (TITLE_H + rows * ph + 6) as i64;
        let mut x = 10i64;
        for (name, color) in &fig.legend {
            c.line((x as f64, y as f64 + 5.0), (x as f64 + 18.0, y as f64 + 5.0), *color, 4.0);
            text(&mut c, name, x + 24, y, INK);
            x += 24 + text_width(name) + 24;
        }
    }
    c
}

/// Draws `p` into the rectangle (left, top, width, height) of `c`.
pub fn draw_panel(c: &mut Canvas, p: &Panel, rect: (i64, i64, i64, i64)) {
    let (x0, y0, w, h) = rect;
    text(c, &p.title, x0 + 12, y0 + 6, INK);
    let x = p.x_range.unwrap_or_else(|| p.range(|q| q.0));
    let y = p.y_range.unwrap_or_else(|| p.range(|q| q.1));
    let f = plot::axes(c, (x0 + 4, y0 + PANEL_TITLE_H + 6, w - 16, h - PANEL_TITLE_H - 8), x, y);
    for (shape, color) in &p.shapes {
        let pts: Vec<(f64, f64)> = shape.iter().map(|&(a, b)| (f.px(a), f.py(b))).collect();
        c.fill_polygon(&pts, *color);
    }
    for b in &p.bands {
        let n = b.x.len().min(b.lo.len()).min(b.hi.len());
        let mut poly: Vec<(f64, f64)> = (0..n).filter(|&i| b.lo[i].is_finite() && b.hi[i].is_finite()).map(|i| (f.px(b.x[i]), f.py(b.hi[i]))).collect();
        poly.extend((0..n).rev().filter(|&i| b.lo[i].is_finite() && b.hi[i].is_finite()).map(|i| (f.px(b.x[i]), f.py(b.lo[i]))));
        c.fill_polygon(&poly, b.color);
    }
    for l in &p.lines {
        if l.colors.len() <= 1 {
            plot::polyline(c, &f, &l.points, l.colors.first().copied().unwrap_or(INK), l.width);
            continue;
        }
        for (i, pair) in l.points.windows(2).enumerate() {
            plot::polyline(c, &f, pair, l.colors[i.min(l.colors.len() - 1)], l.width);
        }
    }
    if !p.has_data() {
        if let Some(t) = &p.empty_text {
            text(c, t, (f.left + f.width / 2.0) as i64 - text_width(t) / 2, (f.top + f.height / 2.0) as i64 - 5, [150, 150, 150]);
        }
    }
    if let Some(n) = &p.note {
        text(c, n, (f.left + f.width) as i64 - text_width(n) - 6, (f.top + f.height) as i64 - 16, [90, 90, 90]);
    }
}

/// One heatmap cell: its fill and the text in it.
#[derive(Clone, Debug)]
pub struct Cell {
    pub color: Rgb,
    pub text: String,
}

/// A table of coloured cells with row and column labels; `None` cells are grey (no data).
#[derive(Clone, Debug, Default)]
pub struct Heatmap {
    pub title: String,
    pub rows: Vec<String>,
    pub cols: Vec<String>,
    pub cells: Vec<Vec<Option<Cell>>>,
    pub legend: Vec<(String, Rgb)>,
    pub cell_size: (usize, usize),
}

/// Draws a [`Heatmap`]; each cell's text is dark on light fills and white on dark ones.
pub fn draw_heatmap(m: &Heatmap) -> Canvas {
    let (cw, ch) = (m.cell_size.0.max(60), m.cell_size.1.max(24));
    let label_w = m.rows.iter().map(|r| text_width(r)).max().unwrap_or(0).max(0) as usize + 24;
    let header_h = 26;
    let legend_h = if m.legend.is_empty() { 0 } else { LEGEND_H };
    let width = (label_w + m.cols.len() * cw + 10).max(text_width(&m.title) as usize + 20);
    let mut c = Canvas::new(width, TITLE_H + header_h + m.rows.len() * ch + legend_h + 6, WHITE);
    text(&mut c, &m.title, 10, 10, INK);
    for (j, col) in m.cols.iter().enumerate() {
        let x = (label_w + j * cw + cw / 2) as i64 - text_width(col) / 2;
        text(&mut c, col, x, (TITLE_H + 6) as i64, INK);
    }
    for (i, row) in m.rows.iter().enumerate() {
        let y = TITLE_H + header_h + i * ch;
        text(&mut c, row, 10, (y + ch / 2) as i64 - 5, INK);
        for j in 0..m.cols.len() {
            let x = label_w + j * cw;
            let cell = m.cells.get(i).and_then(|r| r.get(j)).cloned().flatten();
            let fill = cell.as_ref().map_or([235, 235, 235], |c| c.color);
            let (x0, y0, x1, y1) = (x as f64 + 1.0, y as f64 + 1.0, (x + cw) as f64 - 1.0, (y + ch) as f64 - 1.0);
            c.fill_polygon(&[(x0, y0), (x1, y0), (x1, y1), (x0, y1)], fill);
            let t = cell.map_or_else(|| "-".to_string(), |c| c.text);
            let luma = 0.299 * fill[0] as f64 + 0.587 * fill[1] as f64 + 0.114 * fill[2] as f64;
            let ink = if luma < 120.0 { WHITE } else { INK };
            text(&mut c, &t, (x + cw / 2) as i64 - text_width(&t) / 2, (y + ch / 2) as i64 - 5, ink);
        }
    }
    let mut x = 10i64;
    let y = (TITLE_H + header_h + m.rows.len() * ch + 8) as i64;
    for (name, color) in &m.legend {
        c.fill_polygon(&[(x as f64, y as f64), (x as f64 + 14.0, y as f64), (x as f64 + 14.0, y as f64 + 10.0), (x as f64, y as f64 + 10.0)], *color);
        text(&mut c, name, x + 20, y, INK);
        x += 20 + text_width(name) + 24;
    }
    c
}

/// `s` in a white box with its top-left corner at (x, y) (frame labels: time, values).
pub fn label_box(c: &mut Canvas, s: &str, x: i64, y: i64) {
    let w = text_width(s) as f64;
    let (x, y) = (x as f64, y as f64);
    c.fill_polygon(&[(x, y), (x + w + 8.0, y), (x + w + 8.0, y + 18.0), (x, y + 18.0)], WHITE);
    text(c, s, x as i64 + 4, y as i64 + 4, INK);
}

/// `c` shrunk by `k` in each direction (each pixel the mean of a k x k block).
pub fn shrink(c: &Canvas, k: usize) -> Canvas {
    let k = k.max(1);
    if k == 1 {
        return c.clone();
    }
    let (w, h) = ((c.width / k).max(1), (c.height / k).max(1));
    let mut out = Canvas::new(w, h, WHITE);
    for y in 0..h {
        for x in 0..w {
            let mut sum = [0u32; 3];
            let mut n = 0u32;
            for dy in 0..k {
                for dx in 0..k {
                    let (sx, sy) = (x * k + dx, y * k + dy);
                    if sx < c.width && sy < c.height {
                        let p = c.pixel(sx, sy);
                        for i in 0..3 {
                            sum[i] += p[i] as u32;
                        }
                        n += 1;
                    }
                }
            }
            out.put(x as i64, y as i64, sum.map(|v| (v / n.max(1)) as u8));
        }
    }
    out
}

/// Filmstrip rows under a title: each row's label above its frames, side by side (rows of
/// fewer frames are left-aligned); frames of different sizes take the first frame's cell.
pub fn labelled_rows(title: &str, rows: &[(String, Vec<Canvas>)]) -> Canvas {
    const GAP: usize = 4;
    const LABEL_H: usize = 22;
    let Some(first) = rows.iter().flat_map(|(_, f)| f.first()).next() else {
        let mut c = Canvas::new(400, 60, WHITE);
        text(&mut c, title, 10, 10, INK);
        text(&mut c, "no frames", 10, 36, [150, 150, 150]);
        return c;
    };
    let (fw, fh) = (first.width, first.height);
    let per_row = rows.iter().map(|(_, f)| f.len()).max().unwrap_or(1).max(1);
    let width = (per_row * (fw + GAP) + GAP).max(text_width(title) as usize + 20);
    let mut c = Canvas::new(width, TITLE_H + rows.len() * (LABEL_H + fh + GAP), WHITE);
    text(&mut c, title, 10, 10, INK);
    for (i, (label, frames)) in rows.iter().enumerate() {
        let y = TITLE_H + i * (LABEL_H + fh + GAP);
        text(&mut c, label, GAP as i64 + 2, (y + 6) as i64, INK);
        for (j, f) in frames.iter().enumerate() {
            c.blit(f, GAP + j * (fw + GAP), y + LABEL_H);
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(c: &Canvas, color: Rgb) -> usize {
        (0..c.height).map(|y| (0..c.width).filter(|&x| c.pixel(x, y) == color).count()).sum()
    }

    #[test]
    fn panels_lines_bands_and_segment_colours() {
        let (red, green, blue) = ([214, 39, 40], [44, 160, 44], [31, 119, 180]);
        let panel = Panel {
            title: "DDQN T=75".into(),
            lines: vec![Line { points: vec![(0.0, 0.0), (1.0, 1.0), (2.0, 0.5)], colors: vec![blue, red], width: 3.0 }],
            bands: vec![Band { x: vec![0.0, 1.0, 2.0], lo: vec![-0.2, 0.8, 0.3], hi: vec![0.2, 1.2, 0.7], color: faint(green, 0.3) }],
            note: Some("n = 5".into()),
            ..Panel::default()
        };
        let empty = Panel { title: "PPO T=75".into(), empty_text: Some("no recordings".into()), ..Panel::default() };
        let fig = Figure { title: "trajectories".into(), panels: vec![panel, empty], cols: 2, legend: vec![("takeoff".into(), blue)], ..Figure::default() };
        let c = draw_figure(&fig);
        assert_eq!((c.width, c.height), (880, TITLE_H + 320 + LEGEND_H));
        assert!(count(&c, red) > 20 && count(&c, blue) > 20, "both segments' colours");
        assert!(count(&c, faint(green, 0.3)) > 100, "the band");
        assert_eq!(faint(red, 0.0), [255; 3]);
        assert_eq!(mix(red, blue, 1.0), blue);
    }

    #[test]
    fn heatmap_rows_and_filmstrip_rows() {
        let m = Heatmap {
            title: "skill by terrain".into(),
            rows: vec!["DDQN T=200".into()],
            cols: vec!["overhang".into(), "stairs".into()],
            cells: vec![vec![Some(Cell { color: [31, 119, 180], text: "0.90".into() }), None]],
            cell_size: (120, 40),
            ..Heatmap::default()
        };
        let c = draw_heatmap(&m);
        assert!(count(&c, [31, 119, 180]) > 100 && count(&c, [235, 235, 235]) > 100);
        let frame = Canvas::new(40, 20, [0, 0, 200]);
        let strip = labelled_rows("filmstrips", &[("takeoff".into(), vec![frame.clone(), frame.clone()]), ("land".into(), vec![shrink(&frame, 1)])]);
        assert_eq!(count(&strip, [0, 0, 200]), 3 * 40 * 20);
        assert_eq!((shrink(&frame, 2).width, shrink(&frame, 2).height), (20, 10));
    }
}
