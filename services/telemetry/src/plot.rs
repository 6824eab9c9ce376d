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
        _ => return None,
    })
}

/// Pixel size of one glyph dot.
pub const TEXT_SCALE: i64 = 2;

/// Width in pixels of `s` drawn by [`text`].
pub fn text_width(s: &str) -> i64 {
    s.chars().count() as i64 * 4 * TEXT_SCALE - TEXT_SCALE
}

/// Draws `s` (digits, letters, `-._()/:=+,`) with its top-left corner at (x, y); glyphs are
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

/// Draws the plot.
pub fn draw(p: &LinePlot) -> Canvas {
    let (w, h) = (p.width.max(64) as i64, p.height.max(64) as i64);
    let top = if p.title.is_some() { 36i64 } else { 16 };
    let (right, bottom) = (32i64, 36i64);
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
    if y_max - y_min < 1e-9 {
        (y_min, y_max) = (y_min - 0.5, y_max + 0.5);
    }
    let ys = nice_step(y_max - y_min, 6.0);
    let decimals = if ys >= 1.0 { 0 } else { (-ys.log10()).ceil() as usize };
    let (y_lo, y_hi) = ((y_min / ys).floor() * ys, (y_max / ys).ceil() * ys);
    let xs = nice_step(x_max - x_min, 8.0);
    let (x_lo, x_hi) = ((x_min / xs).floor() * xs, (x_max / xs).ceil() * xs);
    let y_labels: Vec<(f64, String)> = {
        let mut v = Vec::new();
        let mut k = 0.0;
        while y_lo + k * ys <= y_hi + ys * 0.5 {
            let y = y_lo + k * ys;
            v.push((y, format!("{y:.decimals$}")));
            k += 1.0;
        }
        v
    };
    let left = 24 + y_labels.iter().map(|(_, s)| text_width(s)).max().unwrap_or(0).max(40);
    let (pw, ph) = ((w - left - right) as f64, (h - top - bottom) as f64);
    let px = |x: f64| left as f64 + (x - x_lo) / (x_hi - x_lo) * pw;
    let py = |y: f64| top as f64 + (y_hi - y) / (y_hi - y_lo) * ph;
    let (grid, axis, label) = ([225, 225, 225], [60, 60, 60], [40, 40, 40]);
    for (y, s) in &y_labels {
        let zero = y.abs() < ys * 1e-6;
        c.line((px(x_lo), py(*y)), (px(x_hi), py(*y)), if zero { [170, 170, 170] } else { grid }, 1.0);
        text(&mut c, s, left - 8 - text_width(s), py(*y) as i64 - 5, label);
    }
    let mut k = 0.0;
    while x_lo + k * xs <= x_hi + xs * 0.5 {
        let x = x_lo + k * xs;
        c.line((px(x), py(y_lo)), (px(x), py(y_hi)), grid, 1.0);
        let s = steps_label(x);
        text(&mut c, &s, px(x) as i64 - text_width(&s) / 2, h - bottom + 10, label);
        k += 1.0;
    }
    c.line((px(x_lo), py(y_lo)), (px(x_hi), py(y_lo)), axis, 1.5);
    c.line((px(x_lo), py(y_lo)), (px(x_lo), py(y_hi)), axis, 1.5);
    if let Some(t) = p.target.filter(|t| t.is_finite()) {
        let mut x = x_lo;
        let dash = (x_hi - x_lo) / 80.0;
        while x < x_hi {
            c.line((px(x), py(t)), (px((x + dash * 0.6).min(x_hi)), py(t)), [210, 40, 40], 2.0);
            x += dash;
        }
    }
    for (k, s) in p.series.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let finite: Vec<(f64, f64)> = s.points.iter().copied().filter(|q| q.0.is_finite() && q.1.is_finite()).collect();
        if finite.len() == 1 {
            c.fill_circle((px(finite[0].0), py(finite[0].1)), 2.5, color);
        }
        for pair in finite.windows(2) {
            c.line((px(pair[0].0), py(pair[0].1)), (px(pair[1].0), py(pair[1].1)), color, 2.0);
        }
    }
    if let Some(t) = &p.title {
        text(&mut c, t, left, 12, [20, 20, 20]);
    }
    if p.legend {
        let width = p.series.iter().map(|s| text_width(&s.name)).max().unwrap_or(0) + 30;
        let x0 = w - right - width - 8;
        for (k, s) in p.series.iter().enumerate() {
            let y = top + 8 + k as i64 * 16;
            let color = COLORS[k % COLORS.len()];
            c.line((x0 as f64, y as f64 + 5.0), (x0 as f64 + 16.0, y as f64 + 5.0), color, 3.0);
            text(&mut c, &s.name, x0 + 22, y, label);
        }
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
