//! `devvfs-plot-curve`: draws learning curves written by `devvfs-train-ppo` (`curve.csv`:
//! columns `steps` and `mean_return`) as a PNG line plot on the project's software canvas
//! (`devvfs_actor::render::Canvas`), with no plotting stack.
//!
//! ```text
//! devvfs-plot-curve --out PLOT.png [--target Y] CURVE.csv [CURVE.csv ...]
//! ```
//!
//! One line per CSV (colours in the order given), x = environment steps, y = mean return of
//! the last 100 training episodes, light grid with numeric tick labels (steps as `k` / `M`), and
//! the target as a dashed red line. Axis titles are left to the caption.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use devvfs_actor::render::{Canvas, Rgb};

#[derive(Debug, thiserror::Error)]
enum PlotError {
    #[error("usage: devvfs-plot-curve --out PLOT.png [--target Y] CURVE.csv [CURVE.csv ...] ({0})")]
    Usage(String),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {what}")]
    Csv { path: PathBuf, what: String },
}

/// 3x5 glyphs (rows top to bottom, 3 bits each, high bit left) for tick labels.
fn glyph(c: char) -> Option<[u8; 5]> {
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
        'M' => [5, 7, 7, 5, 5],
        'k' => [4, 5, 6, 5, 5],
        _ => return None,
    })
}

const SCALE: i64 = 2;

fn text_width(s: &str) -> i64 {
    s.chars().count() as i64 * 4 * SCALE - SCALE
}

/// Draws `s` with its top-left corner at (x, y).
fn text(c: &mut Canvas, s: &str, x: i64, y: i64, color: Rgb) {
    for (k, ch) in s.chars().enumerate() {
        let Some(g) = glyph(ch) else { continue };
        let x0 = x + k as i64 * 4 * SCALE;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..SCALE {
                        for dx in 0..SCALE {
                            c.put(x0 + col * SCALE + dx, y + row as i64 * SCALE + dy, color);
                        }
                    }
                }
            }
        }
    }
}

/// Tick spacing of 1, 2 or 5 times a power of ten giving about `n` ticks over `span`.
fn nice_step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * p).find(|&s| s >= raw).unwrap_or(10.0 * p)
}

fn steps_label(v: f64) -> String {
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

fn read_curve(path: &Path) -> Result<Vec<(f64, f64)>, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io { path: path.into(), source })?;
    let csv = |what: String| PlotError::Csv { path: path.into(), what };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or_else(|| csv("empty file".into()))?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| h.trim() == name).ok_or_else(|| csv(format!("no `{name}` column")));
    let (xs, ys) = (col("steps")?, col("mean_return")?);
    let mut out = vec![];
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let (Some(x), Some(y)) = (f.get(xs), f.get(ys)) else { return Err(csv(format!("line {} has too few fields", i + 2))) };
        if y.trim().is_empty() {
            continue; // no finished episode yet
        }
        let parse = |s: &str| s.trim().parse::<f64>().map_err(|_| csv(format!("line {}: {s:?} is not a number", i + 2)));
        out.push((parse(x)?, parse(y)?));
    }
    Ok(out)
}

fn plot(curves: &[Vec<(f64, f64)>], target: Option<f64>) -> Canvas {
    let (w, h) = (800i64, 450i64);
    let (left, right, top, bottom) = (64i64, 32i64, 16i64, 36i64);
    let mut c = Canvas::new(w as usize, h as usize, [255, 255, 255]);
    let pts = curves.iter().flatten();
    let x_max = pts.clone().map(|p| p.0).fold(1.0f64, f64::max);
    let mut y_min = pts.clone().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let mut y_max = pts.map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    if let Some(t) = target {
        y_min = y_min.min(t);
        y_max = y_max.max(t);
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    let ys = nice_step((y_max - y_min).max(1.0), 6.0);
    let (y_lo, y_hi) = ((y_min / ys).floor() * ys, (y_max / ys).ceil() * ys);
    let xs = nice_step(x_max, 8.0);
    let x_hi = (x_max / xs).ceil() * xs;
    let (pw, ph) = ((w - left - right) as f64, (h - top - bottom) as f64);
    let px = |x: f64| left as f64 + x / x_hi * pw;
    let py = |y: f64| top as f64 + (y_hi - y) / (y_hi - y_lo) * ph;
    let (grid, axis, label) = ([225, 225, 225], [60, 60, 60], [40, 40, 40]);
    let mut y = y_lo;
    while y <= y_hi + ys * 0.5 {
        c.line((px(0.0), py(y)), (px(x_hi), py(y)), if y == 0.0 { [170, 170, 170] } else { grid }, 1.0);
        let s = format!("{y:.0}");
        text(&mut c, &s, left - 8 - text_width(&s), py(y) as i64 - 5, label);
        y += ys;
    }
    let mut x = 0.0;
    while x <= x_hi + xs * 0.5 {
        c.line((px(x), py(y_lo)), (px(x), py(y_hi)), grid, 1.0);
        let s = steps_label(x);
        text(&mut c, &s, px(x) as i64 - text_width(&s) / 2, h - bottom + 10, label);
        x += xs;
    }
    c.line((px(0.0), py(y_lo)), (px(x_hi), py(y_lo)), axis, 1.5);
    c.line((px(0.0), py(y_lo)), (px(0.0), py(y_hi)), axis, 1.5);
    if let Some(t) = target {
        let mut x = 0.0;
        let dash = x_hi / 80.0;
        while x < x_hi {
            c.line((px(x), py(t)), (px((x + dash * 0.6).min(x_hi)), py(t)), [210, 40, 40], 2.0);
            x += dash;
        }
    }
    const COLORS: [Rgb; 6] = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [148, 103, 189], [140, 86, 75], [23, 190, 207]];
    for (k, curve) in curves.iter().enumerate() {
        for pair in curve.windows(2) {
            c.line((px(pair[0].0), py(pair[0].1)), (px(pair[1].0), py(pair[1].1)), COLORS[k % COLORS.len()], 2.0);
        }
    }
    c
}

fn run(argv: &[String]) -> Result<PathBuf, PlotError> {
    let (mut out, mut target, mut csvs) = (None, None, vec![]);
    let mut it = argv.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or_else(|| PlotError::Usage("--out needs a path".into()))?)),
            "--target" => {
                let v = it.next().ok_or_else(|| PlotError::Usage("--target needs a number".into()))?;
                target = Some(v.parse::<f64>().ok().filter(|t| t.is_finite()).ok_or_else(|| PlotError::Usage(format!("--target {v:?} is not a number")))?);
            }
            s if s.starts_with("--") => return Err(PlotError::Usage(format!("unknown option {s:?}"))),
            s => csvs.push(PathBuf::from(s)),
        }
    }
    let out = out.ok_or_else(|| PlotError::Usage("--out is required".into()))?;
    if csvs.is_empty() {
        return Err(PlotError::Usage("give at least one CSV".into()));
    }
    let curves = csvs.iter().map(|p| read_curve(p)).collect::<Result<Vec<_>, _>>()?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::Io { path: dir.into(), source })?;
    }
    plot(&curves, target).save_png(&out).map_err(|source| PlotError::Io { path: out.clone(), source })?;
    Ok(out)
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    match run(&argv) {
        Ok(out) => {
            println!("wrote {}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("devvfs-plot-curve: {e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_and_labels() {
        assert_eq!(nice_step(1_000_000.0, 8.0), 200_000.0);
        assert_eq!(steps_label(1_500_000.0), "1.5M");
        assert_eq!(steps_label(200_000.0), "200k");
        assert_eq!(steps_label(0.0), "0");
        let c = plot(&[vec![(0.0, -200.0), (1e6, 250.0)]], Some(200.0));
        assert_eq!((c.width, c.height), (800, 450));
    }
}
