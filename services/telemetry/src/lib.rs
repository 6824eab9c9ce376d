//! devvfs telemetry: metrics files (CSV and TensorBoard event files), MCAP recordings of
//! evaluation episodes, and replay of those recordings into filmstrips and plots.
//!
//! # API
//! - [`metrics::MetricsWriter`]: `MetricsWriter::create(dir)` opens `dir/metrics.csv`
//!   (appending on reopen) and a new `dir/events.out.tfevents.<secs>.<host>`;
//!   `.write(step, &[(name, value)])`, `.flush()`. [`metrics::read_events`] and
//!   [`metrics::read_csv`] read them back (CRCs checked). Behaviour on new names, resumes and
//!   crashes: see the module docs.
//! - [`record::record_episode`]: one deterministic evaluation episode of a PPO checkpoint on
//!   an environment, recorded to `FILE.mcap` (topics `/episode/meta`, `/episode/reset`,
//!   `/episode/step`, `/episode/summary`; JSON with jsonschema schemas, zstd chunks).
//!   [`record::EpisodeRecorder`] records any loop step by step (selector episodes: the active
//!   skill and the VFS values Z(s) per task step). [`record::read_recording`] reads one back.
//! - [`replay::replay`]`(path, out_dir, opts) -> ReplayReport`: re-simulates a recording,
//!   checks that it matches (largest observation / reward / state differences and a verdict),
//!   draws `filmstrip.png`, plots (reward, return, actions, VFS values, active skill, value)
//!   and `episode.mp4` when ffmpeg is on PATH.
//! - [`plot`]: line plots on the software canvas (also behind `devvfs-plot-curve`).
//! - [`figures`]: report figures (panels in a grid with segment-coloured lines and bands,
//!   heatmaps, labelled filmstrip rows); [`replay::frames_at`] gives a recording's pictures.
//! - The `devvfs-replay` binary: `record` and `replay` from the command line.

pub mod cli;
pub mod crc32c;
pub mod error;
pub mod figures;
pub use devvfs_core::json;
pub mod metrics;
pub mod plot;
pub mod record;
pub mod replay;

pub use error::{Result, TelemetryError};
pub use metrics::MetricsWriter;
pub use record::{read_recording, record_episode, EpisodeRecorder, RecordEpisode, RecordingMeta, RecordingSummary, TaskRecording};
pub use replay::{replay, ReplayOptions, ReplayReport};
