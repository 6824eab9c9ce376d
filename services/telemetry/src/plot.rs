//! Line plots as PNG on the project's software canvas (`devvfs_core::canvas::Canvas`), with
//! no plotting stack: learning curves (`devvfs-plot-curve`) and the signals of a replayed
//! episode (reward, return, VFS values, actions) are drawn by [`draw`].

use devvfs_core::canvas::{Canvas, Rgb};

/// Matplotlib's default colour cycle.
pub const COLORS: [Rgb; 8] =
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75], [227, 119, 194], [23, 190, 207]];

/// One line: a name for the legend and its points (x, y); non-finite points are skipped.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// A line plot: x from 0 (or below) to the largest x, y around the data, grid with numeric tick
/// labels (x as `k` / `M`), an optional title and legend, and an optional dashed red target line.
#[derive(Clone, Debug)]
pub struct LinePlot {
    pub width: usize,
    pub height: usize,
    pub title: Option<String>,
    pub series: Vec<Series>,
    pub target: Option<f64>,
    /// Draws the series' names in a legend (top right).
    pub legend: bool,
}

impl Default for LinePlot {
    fn default() -> Self {
        LinePlot { width: 800, height: 450, title: None, series: Vec::new(), target: None, legend: false }
    }
}

/// 3x5 glyphs (rows top to bottom, 3 bits each, high bit left); lower-case letters other than
/// `k` draw as capitals.
fn glyph(c: char) -> Option<[u8; 5]> {
    let c = if c == 'k' { c } else { c.to_ascii_uppercase() };
    Some(match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '-' => [0, 0, 7, 0, 0],
        '.' => [0, 0, 0, 0, 2],
        'k' => [4, 5, 6, 5, 5],
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        '_' => [0, 0, 0, 0, 7],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        '/' => [1, 1, 2, 4, 4],
        ':' => [0, 2, 0, 2, 0],
        '=' => [0, 7, 0, 7, 0],
        '+' => [0, 2, 7, 2, 0],
        ',' => [0, 0, 0, 2, 4],
        ' ' => [0, 0, 0, 0, 0],
        '[' => [3, 2, 2, 2, 3],
        ']' => [6, 2, 2, 2, 6],
        '%' => [5, 1, 2, 4, 5],
        '*' => [0, 5, 2, 5, 0],
        '<' => [1, 2, 4, 2, 1],
        '>' => [4, 2, 1, 2, 4],
        '|' => [2, 2, 2, 2, 2],
        _ => return None,
    })
}

/// Pixel size of one glyph dot.
pub const TEXT_SCALE: i64 = 2;

/// Width in pixels of `s` drawn by [`text`].
pub fn text_width(s: &str) -> i64 {
    s.chars().count() as i64 * 4 * TEXT_SCALE - TEXT_SCALE
}

/// Draws `s` (digits, letters, `-._()/:=+,[]%*<>|`) with its top-left corner at (x, y); glyphs are
/// 5 dots (10 pixels) high.
pub fn text(c: &mut Canvas, s: &str, x: i64, y: i64, color: Rgb) {
    for (k, ch) in s.chars().enumerate() {
        let Some(g) = glyph(ch) else { continue };
        let x0 = x + k as i64 * 4 * TEXT_SCALE;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..TEXT_SCALE {
                        for dx in 0..TEXT_SCALE {
                            c.put(x0 + col * TEXT_SCALE + dx, y + row as i64 * TEXT_SCALE + dy, color);
                        }
                    }
                }
            }
        }
    }
}

/// Tick spacing of 1, 2 or 5 times a power of ten giving about `n` ticks over `span`.
pub fn nice_step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * p).find(|&s| s >= raw).unwrap_or(10.0 * p)
}

/// Step counts as `1.5M`, `200k`, `40`.
pub fn steps_label(v: f64) -> String {
    let trim = |x: f64| {
        let s = format!("{x:.1}");
        s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
    };
    if v.abs() >= 1e6 {
        format!("{}M", trim(v / 1e6))
    } else if v.abs() >= 1e3 {
        format!("{}k", trim(v / 1e3))
    } else {
        trim(v)
    }
}

/// A tick's label: step counts (`1.5M`, `200k`) from a tick spacing of 1000 up, else the
/// value with as many decimals as the spacing needs.
pub fn tick_label(v: f64, step: f64) -> String {
    if step >= 1000.0 {
        return steps_label(v);
    }
    let decimals = if step >= 1.0 { 0 } else { (-step.log10()).ceil() as usize };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        "0".into()
    } else {
        s
    }
}

/// The ticks of a data range: its spacing (about `n` ticks) and the range widened to whole ticks.
pub fn ticks(lo: f64, hi: f64, n: f64) -> (f64, f64, f64) {
    let step = nice_step(hi - lo, n);
    (step, (lo / step).floor() * step, (hi / step).ceil() * step)
}

/// A plot area on a canvas: data coordinates to pixels.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// The plot area's left and top pixel, width and height.
    pub left: f64,
    pub top: f64,
    pub width: f64,
    pub height: f64,
    /// The data ranges it shows.
    pub x: (f64, f64),
    pub y: (f64, f64),
}

impl Frame {
    pub fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x.0) / (self.x.1 - self.x.0) * self.width
    }
    pub fn py(&self, y: f64) -> f64 {
        self.top + (self.y.1 - y) / (self.y.1 - self.y.0) * self.height
    }
}

/// Grid, tick labels and axes for data in `x` and `y` (each widened to whole ticks, about 8 and
/// 6 of them; an empty range is widened by 0.5 each way) inside the rectangle (left, top,
/// width, height) of `c`, the labels within it; returns the plot area.
pub fn axes(c: &mut Canvas, rect: (i64, i64, i64, i64), x: (f64, f64), y: (f64, f64)) -> Frame {
    let widen = |(lo, hi): (f64, f64)| if hi - lo < 1e-9 { (lo - 0.5, hi + 0.5) } else { (lo, hi) };
    let (x, y) = (widen(x), widen(y));
    let (ys, y_lo, y_hi) = ticks(y.0, y.1, 6.0);
    let (xs, x_lo, x_hi) = ticks(x.0, x.1, 8.0);
    let y_labels: Vec<(f64, String)> = (0..).map(|k| y_lo + k as f64 * ys).take_while(|&v| v <= y_hi + ys * 0.5).map(|v| (v, tick_label(v, ys))).collect();
    let left = rect.0 + 24 + y_labels.iter().map(|(_, s)| text_width(s)).max().unwrap_or(0).max(40);
    let bottom = rect.1 + rect.3 - 36;
    let f = Frame { left: left as f64, top: rect.1 as f64, width: (rect.0 + rect.2 - left) as f64, height: (bottom - rect.1) as f64, x: (x_lo, x_hi), y: (y_lo, y_hi) };
    let (grid, axis, label) = ([225, 225, 225], [60, 60, 60], [40, 40, 40]);
    for (v, s) in &y_labels {
        let zero = v.abs() < ys * 1e-6;
        c.line((f.px(x_lo), f.py(*v)), (f.px(x_hi), f.py(*v)), if zero { [170, 170, 170] } else { grid }, 1.0);
        text(c, s, left - 8 - text_width(s), f.py(*v) as i64 - 5, label);
    }
    for v in (0..).map(|k| x_lo + k as f64 * xs).take_while(|&v| v <= x_hi + xs * 0.5) {
        c.line((f.px(v), f.py(y_lo)), (f.px(v), f.py(y_hi)), grid, 1.0);
        let s = tick_label(v, xs);
        text(c, &s, f.px(v) as i64 - text_width(&s) / 2, bottom + 10, label);
    }
    c.line((f.px(x_lo), f.py(y_lo)), (f.px(x_hi), f.py(y_lo)), axis, 1.5);
    c.line((f.px(x_lo), f.py(y_lo)), (f.px(x_lo), f.py(y_hi)), axis, 1.5);
    f
}

/// A polyline through the finite points of `points` (a dot for a single one).
pub fn polyline(c: &mut Canvas, f: &Frame, points: &[(f64, f64)], color: Rgb, width: f64) {
    let finite: Vec<(f64, f64)> = points.iter().copied().filter(|q| q.0.is_finite() && q.1.is_finite()).collect();
    if finite.len() == 1 {
        c.fill_circle((f.px(finite[0].0), f.py(finite[0].1)), width.max(2.0) + 0.5, color);
    }
    for pair in finite.windows(2) {
        c.line((f.px(pair[0].0), f.py(pair[0].1)), (f.px(pair[1].0), f.py(pair[1].1)), color, width);
    }
}

/// A legend box of coloured line samples and names, its top-right corner at (right, top).
pub fn legend(c: &mut Canvas, entries: &[(String, Rgb)], right: i64, top: i64) {
    let width = entries.iter().map(|(n, _)| text_width(n)).max().unwrap_or(0) + 30;
    let x0 = right - width - 8;
    for (k, (name, color)) in entries.iter().enumerate() {
        let y = top + 8 + k as i64 * 16;
        c.line((x0 as f64, y as f64 + 5.0), (x0 as f64 + 16.0, y as f64 + 5.0), *color, 3.0);
        text(c, name, x0 + 22, y, [40, 40, 40]);
    }
}

/// Draws the plot.
pub fn draw(p: &LinePlot) -> Canvas {
    let (w, h) = (p.width.max(64) as i64, p.height.max(64) as i64);
    let top = if p.title.is_some() { 36i64 } else { 16 };
    let mut c = Canvas::new(w as usize, h as usize, [255, 255, 255]);
    let pts = p.series.iter().flat_map(|s| s.points.iter()).filter(|q| q.0.is_finite() && q.1.is_finite());
    let x_max = pts.clone().map(|q| q.0).fold(1.0f64, f64::max);
    let x_min = pts.clone().map(|q| q.0).fold(0.0f64, f64::min);
    let mut y_min = pts.clone().map(|q| q.1).fold(f64::INFINITY, f64::min);
    let mut y_max = pts.map(|q| q.1).fold(f64::NEG_INFINITY, f64::max);
    if let Some(t) = p.target.filter(|t| t.is_finite()) {
        y_min = y_min.min(t);
        y_max = y_max.max(t);
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    let f = axes(&mut c, (0, top, w - 32, h - top), (x_min, x_max), (y_min, y_max));
    if let Some(t) = p.target.filter(|t| t.is_finite()) {
        let (x_lo, x_hi) = f.x;
        let mut x = x_lo;
        let dash = (x_hi - x_lo) / 80.0;
        while x < x_hi {
            c.line((f.px(x), f.py(t)), (f.px((x + dash * 0.6).min(x_hi)), f.py(t)), [210, 40, 40], 2.0);
            x += dash;
        }
    }
    for (k, s) in p.series.iter().enumerate() {
        polyline(&mut c, &f, &s.points, COLORS[k % COLORS.len()], 2.0);
    }
    if let Some(t) = &p.title {
        text(&mut c, t, f.left as i64, 12, [20, 20, 20]);
    }
    if p.legend {
        let entries: Vec<(String, Rgb)> = p.series.iter().enumerate().map(|(k, s)| (s.name.clone(), COLORS[k % COLORS.len()])).collect();
        legend(&mut c, &entries, w - 32, top);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_labels_and_size() {
        assert_eq!(nice_step(1_000_000.0, 8.0), 200_000.0);
        assert_eq!(steps_label(1_500_000.0), "1.5M");
        assert_eq!(steps_label(200_000.0), "200k");
        assert_eq!(steps_label(0.0), "0");
        let p = LinePlot {
            series: vec![Series { name: "a".into(), points: vec![(0.0, -200.0), (1e6, 250.0)] }],
            target: Some(200.0),
            title: Some("Return".into()),
            legend: true,
            ..LinePlot::default()
        };
        let c = draw(&p);
        assert_eq!((c.width, c.height), (800, 450));
        // The line's colour appears somewhere; a constant series does not break the axes.
        let blue = (0..c.width).any(|x| (0..c.height).any(|y| c.pixel(x, y) == COLORS[0]));
        assert!(blue);
        let flat = draw(&LinePlot { series: vec![Series { name: "f".into(), points: vec![(0.0, 3.0), (5.0, 3.0)] }], ..LinePlot::default() });
        assert_eq!((flat.width, flat.height), (800, 450));
    }
}
