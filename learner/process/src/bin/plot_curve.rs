//! `devvfs-plot-curve`: draws learning curves written by `devvfs-train-ppo` (`curve.csv`:
//! columns `steps` and `mean_return`) as a PNG line plot on the project's software canvas
//! (`devvfs_telemetry::plot`, which also draws replayed episodes' signals), with no plotting stack.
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

use devvfs_core::canvas::Canvas;
use devvfs_telemetry::plot::{draw, LinePlot, Series};

#[derive(Debug, thiserror::Error)]
enum PlotError {
    #[error("usage: devvfs-plot-curve --out PLOT.png [--target Y] CURVE.csv [CURVE.csv ...] ({0})")]
    Usage(String),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {what}")]
    Csv { path: PathBuf, what: String },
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

/// One line per curve (colours in the order given) and the target as a dashed red line, drawn
/// by the telemetry crate's line plot.
fn plot(curves: &[Vec<(f64, f64)>], target: Option<f64>) -> Canvas {
    let series = curves.iter().map(|c| Series { name: String::new(), points: c.clone() }).collect();
    draw(&LinePlot { series, target, ..LinePlot::default() })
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
    fn plot_size() {
        let c = plot(&[vec![(0.0, -200.0), (1e6, 250.0)]], Some(200.0));
        assert_eq!((c.width, c.height), (800, 450));
    }
}
