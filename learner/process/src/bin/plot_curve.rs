//! `devvfs-plot-curve`: draws learning curves from runs' `metrics/metrics.csv` (any trainer's,
//! e.g. `devvfs-train-ppo`'s: columns `step` and `charts/episodic_return`) as a PNG line plot on
//! the project's software canvas (`devvfs_telemetry::plot`, which also draws replayed episodes'
//! signals), with no plotting stack.
//!
//! One line per CSV (colours in the order given), x = environment steps, y = mean return of
//! the last 100 training episodes, light grid with numeric tick labels (steps as `k` / `M`), and
//! the target as a dashed red line. Axis titles are left to the caption. Flags: [`Cli`]
//! (`devvfs-plot-curve --help`); exit status 0, or 2 on any error.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use devvfs_core::canvas::Canvas;
use devvfs_telemetry::plot::{draw, LinePlot, Series};

/// Draws learning curves (runs' metrics.csv: columns step and charts/episodic_return) as one
/// PNG line plot.
#[derive(Parser)]
#[command(name = "devvfs-plot-curve", version)]
struct Cli {
    /// The PNG to write (its folder is created)
    #[arg(long, value_name = "PLOT.png")]
    out: PathBuf,
    /// The target return, drawn as a dashed red line
    #[arg(long, value_name = "Y", allow_negative_numbers = true, value_parser = finite)]
    target: Option<f64>,
    /// The runs' metrics.csv files, one line each
    #[arg(value_name = "METRICS.csv", required = true)]
    csvs: Vec<PathBuf>,
}

fn finite(s: &str) -> Result<f64, String> {
    s.parse::<f64>().ok().filter(|t| t.is_finite()).ok_or_else(|| format!("{s:?} is not a number"))
}

#[derive(Debug, thiserror::Error)]
enum PlotError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Metrics(#[from] devvfs_telemetry::TelemetryError),
}

/// `(step, mean return)` of a run's metrics.csv (rows before the first finished episode have
/// no return and are left out).
fn read_curve(path: &Path) -> Result<Vec<(f64, f64)>, PlotError> {
    Ok(devvfs_telemetry::metrics::metric_series(path, devvfs_algos::metrics::names::EPISODIC_RETURN)?)
}

/// One line per curve (colours in the order given) and the target as a dashed red line, drawn
/// by the telemetry crate's line plot.
fn plot(curves: &[Vec<(f64, f64)>], target: Option<f64>) -> Canvas {
    let series = curves.iter().map(|c| Series { name: String::new(), points: c.clone() }).collect();
    draw(&LinePlot { series, target, ..LinePlot::default() })
}

fn run(Cli { out, target, csvs }: Cli) -> Result<PathBuf, PlotError> {
    let curves = csvs.iter().map(|p| read_curve(p)).collect::<Result<Vec<_>, _>>()?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::Io { path: dir.into(), source })?;
    }
    plot(&curves, target).save_png(&out).map_err(|source| PlotError::Io { path: out.clone(), source })?;
    Ok(out)
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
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
        let p = devvfs_core::fixtures::Picture::of(&c);
        assert_eq!(p.size(), (800, 450));
        // White around, the curve in the first series' colour, the dashed red target line.
        let (curve, target) = (p.count(devvfs_telemetry::plot::COLORS[0]), p.count([210, 40, 40]));
        assert!(p.pixel(0, 0) == [255; 3] && curve > 100 && target > 100, "{p:?}: {curve} curve and {target} target pixels");
    }
}
