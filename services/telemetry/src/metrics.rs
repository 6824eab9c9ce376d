//! Metrics files for people: `metrics.csv` (one row per `write`) and a TensorBoard event file
//! (`events.out.tfevents.<secs>.<host>`), both in a run's folder.
//!
//! # CSV
//! Columns `step,wall_time,<names...>`; the names come from the first row written, in its
//! order. Reopening a folder that already has a `metrics.csv` appends to it under its header
//! (a resumed run continues the file; an incomplete last line, left by a crash mid-write, is
//! dropped first). A name that the header lacks, given later, widens the header: the file is
//! rewritten once (to a temporary file, then renamed) with the new column appended and empty
//! fields in the earlier rows. A name the header has but a row lacks is an empty field.
//! Values are written with Rust's shortest round-trip formatting (`NaN`, `inf` as such).
//!
//! # TensorBoard
//! TFRecord framing (`u64` length, masked CRC-32C of the length, the bytes, masked CRC-32C of
//! the bytes; all little-endian) around `tensorflow.Event` protobufs encoded by hand: first
//! `Event { wall_time, step: 0, file_version: "brain.Event:2" }`, then per `write` one
//! `Event { wall_time, step, summary { value { tag, simple_value } ... } }` (values as f32).
//! Each `create` starts a new event file, as TensorBoard expects of a resumed run (it reads
//! every event file in the folder). [`read_events`] reads such files back, checking both CRCs
//! of every record.
//!
//! # Resuming
//! [`MetricsWriter::continue_from`]`(dir, step)` first drops what the folder holds after
//! `step` ([`truncate_after`]: CSV rows and events of later steps, which a run resumed from a
//! checkpoint at `step` writes again), so each step appears once; at step 0 (a fresh run) the
//! folder starts empty.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::crc32c::masked_crc32c;
use crate::error::{io, Result, TelemetryError};

pub const CSV_FILE: &str = "metrics.csv";
/// TensorBoard's file-version string for the first record.
pub const FILE_VERSION: &str = "brain.Event:2";

/// Writes `metrics.csv` and an event file in one folder.
pub struct MetricsWriter {
    dir: PathBuf,
    csv_path: PathBuf,
    csv: BufWriter<File>,
    /// Metric names of the CSV header after `step,wall_time` (empty until the first row).
    columns: Vec<String>,
    events_path: PathBuf,
    events: BufWriter<File>,
}

fn wall_time() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

fn host_name() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default();
    let clean: String = raw.trim().chars().filter(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')).collect();
    if clean.is_empty() {
        "localhost".into()
    } else {
        clean
    }
}

fn check_name(name: &str) -> Result<()> {
    let bad = |reason| Err(TelemetryError::MetricName { name: name.into(), reason });
    if name.is_empty() {
        return bad("is empty");
    }
    if name.chars().any(|c| matches!(c, ',' | '"' | '\n' | '\r')) {
        return bad("contains a comma, quote or line break");
    }
    if name == "step" || name == "wall_time" {
        return bad("is a column the writer fills itself");
    }
    Ok(())
}

impl MetricsWriter {
    /// Opens (creating `dir`) `dir/metrics.csv` for appending and a new event file.
    pub fn create(dir: &Path) -> Result<MetricsWriter> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let csv_path = dir.join(CSV_FILE);
        let columns = prepare_csv(&csv_path)?;
        let csv = OpenOptions::new().create(true).append(true).open(&csv_path).map_err(io(&csv_path))?;
        let secs = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        let base = format!("events.out.tfevents.{secs}.{}", host_name());
        let mut events_path = dir.join(&base);
        let mut n = 0;
        while events_path.exists() {
            n += 1;
            events_path = dir.join(format!("{base}.{n}"));
        }
        let file = OpenOptions::new().create_new(true).write(true).open(&events_path).map_err(io(&events_path))?;
        let mut w = MetricsWriter {
            dir: dir.to_path_buf(),
            csv_path,
            csv: BufWriter::new(csv),
            columns,
            events_path,
            events: BufWriter::new(file),
        };
        let first = encode_event(wall_time(), 0, EventWhat::FileVersion(FILE_VERSION));
        w.write_record(&first)?;
        w.flush()?;
        Ok(w)
    }

    /// [`truncate_after`]`(dir, step)`, then [`create`](Self::create): the writer of a run
    /// that continues from `step` (0: a fresh run).
    pub fn continue_from(dir: &Path, step: u64) -> Result<MetricsWriter> {
        truncate_after(dir, step)?;
        Self::create(dir)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
    pub fn csv_path(&self) -> &Path {
        &self.csv_path
    }
    pub fn events_path(&self) -> &Path {
        &self.events_path
    }
    /// The CSV's metric columns (after `step,wall_time`).
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// One row: `values` at `step` (to both files; buffered until [`flush`](Self::flush)).
    pub fn write(&mut self, step: u64, values: &[(&str, f64)]) -> Result<()> {
        for (i, (name, _)) in values.iter().enumerate() {
            check_name(name)?;
            if values[..i].iter().any(|(n, _)| n == name) {
                return Err(TelemetryError::MetricName { name: name.to_string(), reason: "appears twice in one row" });
            }
        }
        let t = wall_time();
        let new: Vec<String> = values.iter().filter(|(n, _)| !self.columns.iter().any(|c| c == n)).map(|(n, _)| n.to_string()).collect();
        if !new.is_empty() {
            self.widen(new)?;
        }
        let mut line = format!("{step},{t}");
        for c in &self.columns {
            line.push(',');
            if let Some((_, v)) = values.iter().find(|(n, _)| n == c) {
                line.push_str(&v.to_string());
            }
        }
        line.push('\n');
        self.csv.write_all(line.as_bytes()).map_err(io(&self.csv_path))?;
        let step_i64 = i64::try_from(step).unwrap_or(i64::MAX);
        let record = encode_event(t, step_i64, EventWhat::Summary(values));
        self.write_record(&record)
    }

    /// Flushes both files to the operating system.
    pub fn flush(&mut self) -> Result<()> {
        self.csv.flush().map_err(io(&self.csv_path))?;
        self.events.flush().map_err(io(&self.events_path))
    }

    fn write_record(&mut self, data: &[u8]) -> Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        let mut buf = Vec::with_capacity(data.len() + 16);
        buf.extend_from_slice(&len);
        buf.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
        buf.extend_from_slice(data);
        buf.extend_from_slice(&masked_crc32c(data).to_le_bytes());
        self.events.write_all(&buf).map_err(io(&self.events_path))
    }

    /// Rewrites the CSV with `new` columns appended to the header (earlier rows padded).
    fn widen(&mut self, new: Vec<String>) -> Result<()> {
        self.csv.flush().map_err(io(&self.csv_path))?;
        let old = std::fs::read_to_string(&self.csv_path).map_err(io(&self.csv_path))?;
        let pad = ",".repeat(new.len());
        self.columns.extend(new);
        let mut out = String::with_capacity(old.len() + 64);
        out.push_str("step,wall_time");
        for c in &self.columns {
            out.push(',');
            out.push_str(c);
        }
        out.push('\n');
        for line in old.lines().skip(1) {
            out.push_str(line);
            out.push_str(&pad);
            out.push('\n');
        }
        let tmp = self.dir.join(format!(".{CSV_FILE}.tmp"));
        std::fs::write(&tmp, out).map_err(io(&tmp))?;
        std::fs::rename(&tmp, &self.csv_path).map_err(io(&self.csv_path))?;
        let f = OpenOptions::new().append(true).open(&self.csv_path).map_err(io(&self.csv_path))?;
        self.csv = BufWriter::new(f);
        Ok(())
    }
}

impl Drop for MetricsWriter {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// Reads an existing CSV's header (its metric columns) and drops an incomplete last line.
fn prepare_csv(path: &Path) -> Result<Vec<String>> {
    let mut f = match OpenOptions::new().read(true).write(true).open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(TelemetryError::Io { path: path.into(), source: e }),
    };
    let mut bytes = Vec::new();
    f.read_to_end(&mut bytes).map_err(io(path))?;
    let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    if keep < bytes.len() {
        f.set_len(keep as u64).map_err(io(path))?;
        f.seek(SeekFrom::End(0)).map_err(io(path))?;
    }
    let text = std::str::from_utf8(&bytes[..keep]).map_err(|_| TelemetryError::Format { path: path.into(), what: "not UTF-8".into() })?;
    let Some(header) = text.lines().next() else { return Ok(Vec::new()) };
    let mut cols = header.split(',');
    if cols.next() != Some("step") || cols.next() != Some("wall_time") {
        return Err(TelemetryError::Format { path: path.into(), what: format!("header {header:?} does not start with step,wall_time") });
    }
    Ok(cols.map(str::to_string).collect())
}

enum EventWhat<'a> {
    FileVersion(&'a str),
    Summary(&'a [(&'a str, f64)]),
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn len_field(out: &mut Vec<u8>, tag: u8, bytes: &[u8]) {
    out.push(tag);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

fn encode_event(wall_time: f64, step: i64, what: EventWhat<'_>) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    out.push(0x09); // 1: wall_time, double
    out.extend_from_slice(&wall_time.to_le_bytes());
    if step != 0 {
        out.push(0x10); // 2: step, int64
        varint(&mut out, step as u64);
    }
    match what {
        EventWhat::FileVersion(v) => len_field(&mut out, 0x1a, v.as_bytes()), // 3: file_version
        EventWhat::Summary(values) => {
            let mut summary = Vec::new();
            for (tag, v) in values {
                let mut value = Vec::new();
                len_field(&mut value, 0x0a, tag.as_bytes()); // Value.tag = 1
                value.push(0x15); // Value.simple_value = 2, float
                value.extend_from_slice(&(*v as f32).to_le_bytes());
                len_field(&mut summary, 0x0a, &value); // Summary.value = 1
            }
            len_field(&mut out, 0x2a, &summary); // 5: summary
        }
    }
    out
}

/// One event read back from an event file.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    pub wall_time: f64,
    pub step: i64,
    pub file_version: Option<String>,
    /// `(tag, simple_value)` of the summary's values.
    pub values: Vec<(String, f32)>,
}

/// A protobuf field: (number, wire value).
enum Wire<'a> {
    Varint(u64),
    Fixed64([u8; 8]),
    Bytes(&'a [u8]),
    Fixed32([u8; 4]),
}

fn fields(mut b: &[u8]) -> std::result::Result<Vec<(u64, Wire<'_>)>, String> {
    fn read_varint(b: &mut &[u8]) -> std::result::Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let (&byte, rest) = b.split_first().ok_or("truncated varint")?;
            *b = rest;
            v |= ((byte & 0x7f) as u64) << shift;
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("varint longer than 10 bytes".into())
    }
    let mut out = Vec::new();
    while !b.is_empty() {
        let key = read_varint(&mut b)?;
        let (num, wt) = (key >> 3, key & 7);
        fn take<'a>(b: &mut &'a [u8], n: usize, num: u64) -> std::result::Result<&'a [u8], String> {
            if b.len() < n {
                return Err(format!("field {num} runs past the end"));
            }
            let (x, rest) = b.split_at(n);
            *b = rest;
            Ok(x)
        }
        let w = match wt {
            0 => Wire::Varint(read_varint(&mut b)?),
            1 => Wire::Fixed64(take(&mut b, 8, num)?.try_into().map_err(|_| "fixed64")?),
            2 => {
                let n = read_varint(&mut b)?;
                Wire::Bytes(take(&mut b, usize::try_from(n).map_err(|_| "length")?, num)?)
            }
            5 => Wire::Fixed32(take(&mut b, 4, num)?.try_into().map_err(|_| "fixed32")?),
            _ => return Err(format!("field {num} has unsupported wire type {wt}")),
        };
        out.push((num, w));
    }
    Ok(out)
}

fn decode_event(data: &[u8]) -> std::result::Result<Event, String> {
    let mut e = Event { wall_time: 0.0, step: 0, file_version: None, values: Vec::new() };
    for (num, w) in fields(data)? {
        match (num, w) {
            (1, Wire::Fixed64(b)) => e.wall_time = f64::from_le_bytes(b),
            (2, Wire::Varint(v)) => e.step = v as i64,
            (3, Wire::Bytes(b)) => e.file_version = Some(String::from_utf8(b.to_vec()).map_err(|_| "file_version is not UTF-8")?),
            (5, Wire::Bytes(summary)) => {
                for (n, w) in fields(summary)? {
                    let (1, Wire::Bytes(value)) = (n, w) else { continue };
                    let (mut tag, mut v) = (None, None);
                    for (m, w) in fields(value)? {
                        match (m, w) {
                            (1, Wire::Bytes(t)) => tag = Some(String::from_utf8(t.to_vec()).map_err(|_| "tag is not UTF-8")?),
                            (2, Wire::Fixed32(b)) => v = Some(f32::from_le_bytes(b)),
                            _ => {}
                        }
                    }
                    if let (Some(t), Some(v)) = (tag, v) {
                        e.values.push((t, v));
                    }
                }
            }
            _ => {}
        }
    }
    Ok(e)
}

/// Reads every record of a TFRecord event file, checking the length and data CRCs, and
/// decodes them as `Event`s.
pub fn read_events(path: &Path) -> Result<Vec<Event>> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    Ok(records(path, &bytes)?.into_iter().map(|(_, e)| e).collect())
}

/// An event file's record: its byte range (framing included) and its event.
type Record = (std::ops::Range<usize>, Event);

/// The records of an event file's bytes.
fn records(path: &Path, bytes: &[u8]) -> Result<Vec<Record>> {
    let bad = |what: String| TelemetryError::Format { path: path.into(), what };
    let mut at = 0usize;
    let mut out = Vec::new();
    while at < bytes.len() {
        let k = out.len();
        let head = bytes.get(at..at + 12).ok_or_else(|| bad(format!("record {k}: truncated header")))?;
        let len_bytes: [u8; 8] = head[..8].try_into().expect("8 bytes");
        let crc = u32::from_le_bytes(head[8..12].try_into().expect("4 bytes"));
        if crc != masked_crc32c(&len_bytes) {
            return Err(bad(format!("record {k}: length CRC mismatch")));
        }
        let len = usize::try_from(u64::from_le_bytes(len_bytes)).map_err(|_| bad(format!("record {k}: length too large")))?;
        let end = at.checked_add(12).and_then(|s| s.checked_add(len)).filter(|&e| e + 4 <= bytes.len());
        let Some(end) = end else { return Err(bad(format!("record {k}: truncated data"))) };
        let data = &bytes[at + 12..end];
        let crc = u32::from_le_bytes(bytes[end..end + 4].try_into().expect("4 bytes"));
        if crc != masked_crc32c(data) {
            return Err(bad(format!("record {k}: data CRC mismatch")));
        }
        out.push((at..end + 4, decode_event(data).map_err(|e| bad(format!("record {k}: {e}")))?));
        at = end + 4;
    }
    Ok(out)
}

/// Drops the rows and events of steps after `step` from the metrics in `dir` (its
/// `metrics.csv` and every event file), so that a run continuing from `step` writes each step
/// once. A file left without rows (or with its version record only) is removed, the others
/// rewritten whole (a temporary file renamed over them); an incomplete last CSV line goes too.
/// A missing folder is nothing to do.
pub fn truncate_after(dir: &Path, step: u64) -> Result<()> {
    let entries = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(TelemetryError::Io { path: dir.into(), source: e }),
    };
    for entry in entries {
        let path = entry.map_err(io(dir))?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        if name == CSV_FILE {
            truncate_csv(&path, step)?;
        } else if name.starts_with("events.out.tfevents.") {
            truncate_events(&path, step)?;
        }
    }
    Ok(())
}

fn truncate_csv(path: &Path, step: u64) -> Result<()> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut lines = complete.lines();
    let header = lines.next().unwrap_or_default();
    let rows: Vec<&str> = lines.collect();
    // A row whose step does not parse is kept (read_csv reports it).
    let kept: Vec<&str> = rows.iter().copied().filter(|l| l.split(',').next().and_then(|s| s.parse::<u64>().ok()).is_none_or(|s| s <= step)).collect();
    if kept.is_empty() {
        return std::fs::remove_file(path).map_err(io(path));
    }
    if kept.len() < rows.len() || complete.len() < text.len() {
        let mut out = String::with_capacity(complete.len());
        for line in std::iter::once(header).chain(kept) {
            out.push_str(line);
            out.push('\n');
        }
        replace_file(path, out.as_bytes())?;
    }
    Ok(())
}

fn truncate_events(path: &Path, step: u64) -> Result<()> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let all = records(path, &bytes)?;
    let kept: Vec<&Record> = all.iter().filter(|(_, e)| u64::try_from(e.step).unwrap_or(0) <= step).collect();
    if !kept.iter().any(|(_, e)| e.file_version.is_none()) {
        return std::fs::remove_file(path).map_err(io(path));
    }
    if kept.len() < all.len() {
        let out: Vec<u8> = kept.iter().flat_map(|(r, _)| bytes[r.clone()].iter().copied()).collect();
        replace_file(path, &out)?;
    }
    Ok(())
}

/// Writes `bytes` to a temporary file beside `path`, then renames it over `path`.
fn replace_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// A `metrics.csv` read back: header columns (including `step` and `wall_time`) and rows
/// (`None` for empty fields).
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<Option<f64>>>)> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let bad = |what: String| TelemetryError::Format { path: path.into(), what };
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().ok_or_else(|| bad("empty file".into()))?.split(',').map(str::to_string).collect();
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() {
            return Err(bad(format!("line {} has {} fields, the header {}", i + 2, f.len(), header.len())));
        }
        let row = f
            .iter()
            .map(|s| if s.is_empty() { Ok(None) } else { s.parse::<f64>().map(Some).map_err(|_| bad(format!("line {}: {s:?} is not a number", i + 2))) })
            .collect::<Result<Vec<_>>>()?;
        rows.push(row);
    }
    Ok((header, rows))
}

/// `(step, value)` of `metric` in every row of a metrics.csv that has it (a learning curve).
pub fn metric_series(csv: &Path, metric: &str) -> Result<Vec<(f64, f64)>> {
    let (cols, rows) = read_csv(csv)?;
    let y = cols.iter().position(|c| c == metric).ok_or_else(|| TelemetryError::Format { path: csv.into(), what: format!("no `{metric}` column") })?;
    Ok(rows.iter().filter_map(|r| Some((r.first().copied().flatten()?, r.get(y).copied().flatten()?))).collect())
}

/// Draws `metric` of several runs' metrics.csv files against their `step` column into one PNG
/// (a job's learning curves): a line per run, named in the legend. Runs whose file is missing
/// or lacks the metric are left out; returns how many lines were drawn (nothing is written
/// when none).
pub fn plot_metric(runs: &[(String, PathBuf)], metric: &str, title: &str, out: &Path) -> Result<usize> {
    let mut series = Vec::new();
    for (name, csv) in runs {
        let Ok(points) = metric_series(csv, metric) else { continue };
        if !points.is_empty() {
            series.push(crate::plot::Series { name: name.clone(), points });
        }
    }
    if series.is_empty() {
        return Ok(0);
    }
    let n = series.len();
    let canvas = crate::plot::draw(&crate::plot::LinePlot { title: Some(title.to_string()), series, legend: true, ..Default::default() });
    canvas.save_png(out).map_err(io(out))?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn events_in(dir: &Path) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.path()).filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("events.")).collect();
        v.sort();
        v
    }

    #[test]
    fn continuing_from_a_step_drops_what_came_after_it() {
        let dir = std::env::temp_dir().join(format!("devvfs-metrics-truncate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut w = MetricsWriter::create(&dir).unwrap();
        for s in [10, 20, 30] {
            w.write(s, &[("a", s as f64)]).unwrap();
        }
        drop(w);
        // Resumed from the checkpoint at step 20: step 30 goes, 20 stays; the old event file
        // keeps its version record and steps 10 and 20, a new one starts.
        let mut w = MetricsWriter::continue_from(&dir, 20).unwrap();
        w.write(30, &[("a", 31.0)]).unwrap();
        drop(w);
        let (_, rows) = read_csv(&dir.join(CSV_FILE)).unwrap();
        assert_eq!(rows.iter().map(|r| (r[0].unwrap(), r[2].unwrap())).collect::<Vec<_>>(), [(10.0, 10.0), (20.0, 20.0), (30.0, 31.0)]);
        let files = events_in(&dir);
        assert_eq!(files.len(), 2);
        let steps: Vec<Vec<i64>> = files.iter().map(|f| read_events(f).unwrap().iter().map(|e| e.step).collect()).collect();
        assert!(steps.contains(&vec![0, 10, 20]) && steps.contains(&vec![0, 30]), "{steps:?}");
        // A fresh run (step 0) starts empty.
        let w = MetricsWriter::continue_from(&dir, 0).unwrap();
        assert!(w.columns().is_empty() && std::fs::read_to_string(dir.join(CSV_FILE)).unwrap().is_empty());
        assert_eq!(events_in(&dir).len(), 1, "only the new writer's file");
        drop(w);
        // An incomplete last line (a crash mid-write) is dropped too; a missing folder is fine.
        std::fs::write(dir.join(CSV_FILE), "step,wall_time,a\n5,1,2\n6,1").unwrap();
        truncate_after(&dir, 100).unwrap();
        assert_eq!(std::fs::read_to_string(dir.join(CSV_FILE)).unwrap(), "step,wall_time,a\n5,1,2\n");
        truncate_after(&dir.join("missing"), 0).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
