//! The replay command line (`FILE.mcap [--out DIR] [--frames N] [--tolerance X] [--no-video]`)
//! as one clap argument group, shared by `devvfs-replay replay` and `orchestrator replay`.

use std::path::PathBuf;

use clap::Args;

use crate::replay::ReplayOptions;

/// What to replay and how ([`crate::replay::replay`]).
#[derive(Args, Clone, Debug)]
pub struct ReplayArgs {
    /// The recording to replay
    #[arg(value_name = "FILE.mcap")]
    pub file: PathBuf,
    /// Folder for the report's pictures, plots and video (default: FILE.replay)
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Frames in the filmstrip, spread evenly from the first to the last step
    #[arg(long, value_name = "N", default_value_t = ReplayOptions::default().filmstrip_frames)]
    pub frames: usize,
    /// Largest absolute difference of an observation value, reward or state value that still matches
    #[arg(long, value_name = "X", default_value_t = ReplayOptions::default().tolerance)]
    pub tolerance: f64,
    /// Do not write episode.mp4 (written only when ffmpeg is on PATH)
    #[arg(long)]
    pub no_video: bool,
}

impl ReplayArgs {
    /// The folder the replay writes into.
    pub fn out_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| self.file.with_extension("replay"))
    }

    /// The replay's options.
    pub fn options(&self) -> ReplayOptions {
        ReplayOptions { filmstrip_frames: self.frames, tolerance: self.tolerance, video: !self.no_video, ..ReplayOptions::default() }
    }
}
