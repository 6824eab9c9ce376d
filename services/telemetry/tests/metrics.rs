//! Metrics files read back: CSV rows and columns, TensorBoard event records with both CRCs,
//! reopening (append, widening, a torn last line) and damaged event files.

use devvfs_telemetry::metrics::{read_csv, read_events, MetricsWriter, FILE_VERSION};
use devvfs_telemetry::TelemetryError;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("devvfs-telemetry-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn csv_and_event_file_round_trip() {
    let dir = tmp("metrics");
    let mut w = MetricsWriter::create(&dir).unwrap();
    w.write(100, &[("return", -12.5), ("loss", 0.25)]).unwrap();
    w.write(200, &[("return", 3.0)]).unwrap();
    w.write(300, &[("return", f64::NAN), ("loss", 1e-9)]).unwrap();
    w.flush().unwrap();
    let events_path = w.events_path().to_path_buf();
    drop(w);

    let (header, rows) = read_csv(&dir.join("metrics.csv")).unwrap();
    assert_eq!(header, ["step", "wall_time", "return", "loss"]);
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0][0], Some(100.0));
    assert_eq!(rows[0][2..], [Some(-12.5), Some(0.25)]);
    assert_eq!(rows[1][2..], [Some(3.0), None]);
    assert!(rows[2][2].unwrap().is_nan());
    assert!(rows[0][1].unwrap() > 1.6e9, "wall time is Unix seconds");

    let name = events_path.file_name().unwrap().to_str().unwrap().to_string();
    assert!(name.starts_with("events.out.tfevents."), "{name}");
    let ev = read_events(&events_path).unwrap();
    assert_eq!(ev.len(), 4);
    assert_eq!(ev[0].file_version.as_deref(), Some(FILE_VERSION));
    assert!(ev[0].values.is_empty());
    assert_eq!(ev[1].step, 100);
    assert_eq!(ev[1].values, [("return".to_string(), -12.5f32), ("loss".to_string(), 0.25f32)]);
    assert_eq!(ev[2].step, 200);
    assert_eq!(ev[2].values, [("return".to_string(), 3.0f32)]);
    assert!(ev[3].values[0].1.is_nan());
    assert!(ev[1].wall_time >= ev[0].wall_time && ev[0].wall_time > 1.6e9);

    // A flipped byte anywhere is caught by a CRC (length or data), never decoded.
    let bytes = std::fs::read(&events_path).unwrap();
    for at in [3, 10, 20, bytes.len() - 2] {
        let mut b = bytes.clone();
        b[at] ^= 0x40;
        let p = dir.join("damaged.tfevents");
        std::fs::write(&p, &b).unwrap();
        let e = read_events(&p).unwrap_err();
        assert!(matches!(e, TelemetryError::Format { .. }) && e.to_string().contains("CRC") || e.to_string().contains("truncated"), "byte {at}: {e}");
    }
    let p = dir.join("short.tfevents");
    std::fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
    assert!(read_events(&p).unwrap_err().to_string().contains("truncated"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn reopening_appends_widens_and_drops_a_torn_line() {
    let dir = tmp("reopen");
    {
        let mut w = MetricsWriter::create(&dir).unwrap();
        w.write(1, &[("a", 1.0)]).unwrap();
    }
    // A crash mid-line leaves a torn last line.
    let csv = dir.join("metrics.csv");
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text.push_str("2,17000");
    std::fs::write(&csv, text).unwrap();
    let mut w = MetricsWriter::create(&dir).unwrap();
    assert_eq!(w.columns(), ["a"]);
    w.write(2, &[("a", 2.0)]).unwrap();
    w.write(3, &[("b", 30.0), ("a", 3.0)]).unwrap();
    w.flush().unwrap();
    let (header, rows) = read_csv(&csv).unwrap();
    assert_eq!(header, ["step", "wall_time", "a", "b"]);
    let steps: Vec<_> = rows.iter().map(|r| r[0].unwrap()).collect();
    assert_eq!(steps, [1.0, 2.0, 3.0]);
    assert_eq!(rows[0][2..], [Some(1.0), None]);
    assert_eq!(rows[2][2..], [Some(3.0), Some(30.0)]);
    // Each create made its own event file; both read back.
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.to_string_lossy().contains("tfevents")).collect();
    files.sort();
    assert_eq!(files.len(), 2);
    let total: usize = files.iter().map(|f| read_events(f).unwrap().len()).sum();
    assert_eq!(total, 2 + 3);
    // Names that cannot be columns are typed errors.
    for bad in ["", "a,b", "step", "x\ny"] {
        assert!(matches!(w.write(4, &[(bad, 1.0)]), Err(TelemetryError::MetricName { .. })), "{bad:?}");
    }
    assert!(matches!(w.write(4, &[("a", 1.0), ("a", 2.0)]), Err(TelemetryError::MetricName { .. })));
    drop(w);
    // A file that is not ours is refused, not overwritten.
    std::fs::write(&csv, "time,value\n1,2\n").unwrap();
    assert!(matches!(MetricsWriter::create(&dir), Err(TelemetryError::Format { .. })));
    std::fs::remove_dir_all(&dir).unwrap();
}
