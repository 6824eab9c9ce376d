//! Replay of an episode recording: re-simulates it, checks that the replay matches what was
//! recorded, and draws it (filmstrip PNG, a video when `ffmpeg` is on PATH, plots of the
//! recorded signals).
//!
//! # How it re-simulates
//! The environment is `registry::make(meta.env_id)` (or one the caller passes). Where the
//! episode began with `reset(seed)` and the environment is a Box2D one (LunarLander,
//! BipedalWalker), the replay does `reset(seed)` too: Box2D's hidden solver state cannot be
//! set, BipedalWalker's `set_state` continuation drifts, and reset + the same actions is
//! exact. Otherwise (classic control, the MuJoCo Humanoid, or an episode that began from a
//! state set by the caller) it starts from the recorded first state with `set_state`, which
//! continues exactly there. Then every recorded action is applied in order and each step's
//! observation, reward, flags and (where recorded) simulator state are compared with the
//! recording. `matches` holds when the number of steps and every flag agree and the largest
//! observation, reward and state differences are within `tolerance`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use devvfs_envs::{registry, Action, Env, SimState, Space};
use devvfs_core::canvas::Canvas;
use serde::Serialize;

use crate::error::{io, Result, TelemetryError};
use crate::plot::{self, LinePlot, Series};
use crate::record::{read_recording, Recording};

/// How a replay starts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum ReplayStart {
    /// `reset(seed)`, then the recorded actions.
    ResetSeed(u64),
    /// `set_state(recorded first state)`, then the recorded actions.
    RecordedState,
}

pub struct ReplayOptions {
    /// Largest absolute difference of an observation value, reward or state value that still
    /// matches (the environments replay exactly; this allows for another machine's libm).
    pub tolerance: f64,
    /// Frames in the filmstrip, spread evenly from the first to the last step.
    pub filmstrip_frames: usize,
    /// Frames per filmstrip row.
    pub per_row: usize,
    /// Writes `episode.mp4` when `ffmpeg` is on PATH.
    pub video: bool,
    /// The environment to replay in (default: `registry::make(meta.env_id)`), for recordings of
    /// environments built with their own configuration.
    pub env: Option<Box<dyn Env>>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions { tolerance: 1e-5, filmstrip_frames: 8, per_row: 4, video: true, env: None }
    }
}

/// Filmstrip frames are this far apart (pixels).
pub const FILMSTRIP_GAP: usize = 4;

#[derive(Clone, Debug, Serialize)]
pub struct ReplayReport {
    /// Steps replayed (the recording's length when it matches).
    pub steps: u64,
    pub matches: bool,
    pub max_obs_diff: f64,
    pub max_reward_diff: f64,
    /// Largest difference of a recorded state value (None when no state was compared).
    pub max_state_diff: Option<f64>,
    /// terminated/truncated agreed at every step.
    pub flags_match: bool,
    /// The first step (0: the start) that did not match.
    pub first_mismatch: Option<u64>,
    pub start: ReplayStart,
    pub recorded_return: f64,
    pub replayed_return: f64,
    pub filmstrip: PathBuf,
    pub plots: Vec<PathBuf>,
    pub video: Option<PathBuf>,
    /// Things that did not stop the replay (e.g. ffmpeg failing).
    pub warnings: Vec<String>,
}

fn max_diff_f32(a: &[f32], b: &[f32]) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    a.iter().zip(b).map(|(&x, &y)| diff(x as f64, y as f64)).fold(0.0, f64::max)
}

fn diff(x: f64, y: f64) -> f64 {
    if x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()) {
        0.0
    } else if x.is_finite() && y.is_finite() {
        (x - y).abs()
    } else {
        f64::INFINITY
    }
}

fn state_diff(recorded: &SimState, now: &SimState) -> f64 {
    if recorded.data.len() != now.data.len() || recorded.rng != now.rng || recorded.elapsed_steps != now.elapsed_steps {
        return f64::INFINITY;
    }
    recorded.data.iter().zip(&now.data).map(|(&x, &y)| diff(x, y)).fold(0.0, f64::max)
}

/// Where `name` is found on PATH.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| p.is_file())
}

fn rgb_bytes(c: &Canvas) -> Vec<u8> {
    let mut out = Vec::with_capacity(c.width * c.height * 3);
    for y in 0..c.height {
        for x in 0..c.width {
            out.extend_from_slice(&c.pixel(x, y));
        }
    }
    out
}

/// Pipes raw RGB frames into ffmpeg (H.264, yuv420p, padded to even sizes).
struct Video {
    child: Option<std::process::Child>,
    path: PathBuf,
}

impl Video {
    fn start(ffmpeg: &Path, path: PathBuf, width: usize, height: usize, fps: f64) -> std::io::Result<Video> {
        let child = Command::new(ffmpeg)
            .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s"])
            .arg(format!("{width}x{height}"))
            .arg("-r")
            .arg(format!("{fps}"))
            .args(["-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p"])
            .arg(&path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()?;
        Ok(Video { child: Some(child), path })
    }
    fn frame(&mut self, c: &Canvas) -> std::io::Result<()> {
        self.child.as_mut().and_then(|c| c.stdin.as_mut()).ok_or_else(|| std::io::Error::other("ffmpeg stdin closed"))?.write_all(&rgb_bytes(c))
    }
    fn finish(mut self) -> std::result::Result<PathBuf, String> {
        let Some(mut child) = self.child.take() else { return Err("ffmpeg is gone".into()) };
        drop(child.stdin.take());
        let out = child.wait_with_output().map_err(|e| e.to_string())?;
        if out.status.success() {
            Ok(std::mem::take(&mut self.path))
        } else {
            Err(format!("ffmpeg failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr).trim()))
        }
    }
}

impl Drop for Video {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Box2D environments rebuild their world from the reset seed, so a replay can start there.
fn is_box2d(id: &str) -> bool {
    registry::spec(id).is_ok_and(|s| s.engine == devvfs_envs::spec::Engine::Box2d)
}

/// Reads `path`, re-simulates and draws it into `out_dir` (created): `filmstrip.png`,
/// `reward.png`, `return.png`, `actions.png`, `vfs.png` (selector episodes), `skill.png`
/// (selector episodes), `episode.mp4` (with ffmpeg).
pub fn replay(path: &Path, out_dir: &Path, opts: ReplayOptions) -> Result<ReplayReport> {
    let rec = read_recording(path)?;
    replay_recording(&rec, out_dir, opts)
}

/// [`replay`] of a recording already in memory.
pub fn replay_recording(rec: &Recording, out_dir: &Path, mut opts: ReplayOptions) -> Result<ReplayReport> {
    let meta = &rec.meta;
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let mut env = match opts.env.take() {
        Some(e) => e,
        None => registry::make(&meta.env_id)?,
    };
    if env.id() != meta.env_id {
        return Err(TelemetryError::Usage(format!("the recording is of {}, the replay environment is {}", meta.env_id, env.id())));
    }
    if env.observation_space() != &meta.observation_space || env.action_space() != &meta.action_space {
        return Err(TelemetryError::Usage(format!("the replay environment's spaces differ from the recording's ({})", meta.env_id)));
    }
    let tol = opts.tolerance;
    let bad_rec = |what: String| TelemetryError::Usage(format!("recording: {what}"));
    let mut obs = vec![0.0f32; meta.observation_space.flat_dim()];
    let start = start_episode(env.as_mut(), rec, &mut obs)?;
    let mut max_obs = max_diff_f32(&rec.reset.obs, &obs);
    let mut max_reward = 0.0f64;
    let mut max_state: Option<f64> = None;
    let mut flags_match = true;
    let mut first_mismatch = (max_obs > tol).then_some(0u64);
    let recorded_state0 = rec.reset.state.to_sim().map_err(bad_rec)?;
    if start == ReplayStart::ResetSeed(meta.reset_seed.unwrap_or(0)) {
        let d = state_diff(&recorded_state0, &env.state());
        max_state = Some(d);
        if d > tol {
            first_mismatch.get_or_insert(0);
        }
    }
    let n = rec.steps.len();
    let frames_wanted = opts.filmstrip_frames.clamp(1, n + 1);
    let frame_at: Vec<usize> =
        if frames_wanted == 1 { vec![0] } else { (0..frames_wanted).map(|k| (k * n + (frames_wanted - 1) / 2) / (frames_wanted - 1)).collect() };
    let mut frames: Vec<Canvas> = Vec::new();
    let mut warnings = Vec::new();
    let label = |c: &mut Canvas, t: usize| crate::figures::label_box(c, &format!("T={t}"), 2, 2);
    let mut video = None;
    if opts.video {
        if let (Some(ffmpeg), Some(first)) = (on_path("ffmpeg"), env.render()) {
            let fps = 1.0 / meta.dt.max(1e-3);
            match Video::start(&ffmpeg, out_dir.join("episode.mp4"), first.width, first.height, fps) {
                Ok(v) => video = Some(v),
                Err(e) => warnings.push(format!("ffmpeg did not start: {e}")),
            }
        }
    }
    let grab = |env: &dyn Env, t: usize, frames: &mut Vec<Canvas>, video: &mut Option<Video>, warnings: &mut Vec<String>| {
        let want = frame_at.contains(&t);
        if !want && video.is_none() {
            return;
        }
        let Some(mut c) = env.render() else { return };
        if let Some(v) = video.as_mut() {
            if let Err(e) = v.frame(&c) {
                warnings.push(format!("ffmpeg: {e}"));
                *video = None;
            }
        }
        if want {
            label(&mut c, t);
            frames.push(c);
        }
    };
    grab(env.as_ref(), 0, &mut frames, &mut video, &mut warnings);
    let mut replayed_return = 0.0;
    let mut steps_done = 0u64;
    let mut clipped: Vec<f32> = Vec::new();
    for s in &rec.steps {
        let action = recorded_action(&meta.action_space, s, &mut clipped)?;
        let step = env.step(action, &mut obs)?;
        steps_done += 1;
        replayed_return += step.reward;
        let od = max_diff_f32(&s.obs, &obs);
        let rd = diff(s.reward, step.reward);
        let flags = step.terminated == s.terminated && step.truncated == s.truncated;
        let mut bad = od > tol || rd > tol || !flags;
        if let Some(recorded) = &s.state {
            let d = state_diff(&recorded.to_sim().map_err(bad_rec)?, &env.state());
            max_state = Some(max_state.unwrap_or(0.0).max(d));
            bad |= d > tol;
        }
        max_obs = max_obs.max(od);
        max_reward = max_reward.max(rd);
        flags_match &= flags;
        if bad {
            first_mismatch.get_or_insert(s.t);
        }
        grab(env.as_ref(), s.t as usize, &mut frames, &mut video, &mut warnings);
        if (step.terminated || step.truncated) && (s.t as usize) < n {
            // The environment ended where the recording goes on.
            flags_match = false;
            first_mismatch.get_or_insert(s.t);
            break;
        }
    }
    let filmstrip = out_dir.join("filmstrip.png");
    if frames.is_empty() {
        return Err(TelemetryError::Usage(format!("{} draws no frames", meta.env_id)));
    }
    Canvas::filmstrip(&frames, opts.per_row, FILMSTRIP_GAP).save_png(&filmstrip).map_err(io(&filmstrip))?;
    let video = match video.map(Video::finish) {
        Some(Ok(p)) => Some(p),
        Some(Err(e)) => {
            warnings.push(e);
            None
        }
        None => None,
    };
    let plots = draw_plots(rec, out_dir)?;
    let matches = first_mismatch.is_none() && steps_done == n as u64 && flags_match;
    Ok(ReplayReport {
        steps: steps_done,
        matches,
        max_obs_diff: max_obs,
        max_reward_diff: max_reward,
        max_state_diff: max_state,
        flags_match,
        first_mismatch,
        start,
        recorded_return: rec.summary.episode_return,
        replayed_return,
        filmstrip,
        plots,
        video,
        warnings,
    })
}

/// Starts the recorded episode in `env` (see the module docs: `reset(seed)` for Box2D
/// episodes that began with one, else the recorded first state), writing its observation.
fn start_episode(env: &mut dyn Env, rec: &Recording, obs: &mut [f32]) -> Result<ReplayStart> {
    match rec.meta.reset_seed {
        Some(seed) if is_box2d(&rec.meta.env_id) => {
            env.reset(Some(seed), obs)?;
            Ok(ReplayStart::ResetSeed(seed))
        }
        _ => {
            let s = rec.reset.state.to_sim().map_err(|what| TelemetryError::Usage(format!("recording: {what}")))?;
            env.set_state(&s, obs)?;
            Ok(ReplayStart::RecordedState)
        }
    }
}

/// The recorded action of step `s` as the environment takes it (`buf` holds a Box action).
fn recorded_action<'a>(space: &Space, s: &crate::record::StepRecord, buf: &'a mut Vec<f32>) -> Result<Action<'a>> {
    match space {
        Space::Discrete { .. } => {
            let a = s.action.first().copied().unwrap_or(f32::NAN);
            if !(a >= 0.0 && a.fract() == 0.0 && a <= u32::MAX as f32) {
                return Err(TelemetryError::Usage(format!("recording: step {}: discrete action {a} is not an index", s.t)));
            }
            Ok(Action::Discrete(a as u32))
        }
        Space::Box { .. } => {
            buf.clear();
            buf.extend_from_slice(&s.action);
            Ok(Action::Continuous(buf))
        }
    }
}

/// Pictures of the recorded episode at steps `at` (0: the start; steps past its end are left
/// out), re-simulated in `env` (built with the recording's configuration) as [`replay`] does,
/// without checking: (step, picture) in step order.
pub fn frames_at(rec: &Recording, mut env: Box<dyn Env>, at: &[u64]) -> Result<Vec<(u64, Canvas)>> {
    if env.id() != rec.meta.env_id {
        return Err(TelemetryError::Usage(format!("the recording is of {}, the environment is {}", rec.meta.env_id, env.id())));
    }
    let mut obs = vec![0.0f32; env.observation_space().flat_dim()];
    start_episode(env.as_mut(), rec, &mut obs)?;
    let last = at.iter().copied().max().unwrap_or(0).min(rec.steps.len() as u64);
    let mut out = Vec::new();
    let grab = |t: u64, env: &dyn Env, out: &mut Vec<(u64, Canvas)>| {
        if at.contains(&t) {
            if let Some(c) = env.render() {
                out.push((t, c));
            }
        }
    };
    grab(0, env.as_ref(), &mut out);
    let mut buf = Vec::new();
    for s in rec.steps.iter().take(last as usize) {
        let action = recorded_action(&rec.meta.action_space, s, &mut buf)?;
        env.step(action, &mut obs)?;
        grab(s.t, env.as_ref(), &mut out);
    }
    Ok(out)
}

/// The filmstrip's size for `frames` frames of `w` x `h` in rows of `per_row`.
pub fn filmstrip_size(frames: usize, per_row: usize, w: usize, h: usize) -> (usize, usize) {
    let per_row = per_row.clamp(1, frames.max(1));
    let rows = frames.div_ceil(per_row);
    (per_row * w + (per_row - 1) * FILMSTRIP_GAP, rows * h + (rows.max(1) - 1) * FILMSTRIP_GAP)
}

fn save(c: &Canvas, path: PathBuf, out: &mut Vec<PathBuf>) -> Result<()> {
    c.save_png(&path).map_err(io(&path))?;
    out.push(path);
    Ok(())
}

/// Plots of the recorded signals.
fn draw_plots(rec: &Recording, out_dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let xy = |f: &dyn Fn(&crate::record::StepRecord) -> f64| rec.steps.iter().map(|s| (s.t as f64, f(s))).collect::<Vec<_>>();
    let one = |title: &str, name: &str, points| LinePlot { title: Some(title.into()), series: vec![Series { name: name.into(), points }], ..LinePlot::default() };
    save(&plot::draw(&one("reward per step", "reward", xy(&|s| s.reward))), out_dir.join("reward.png"), &mut out)?;
    save(&plot::draw(&one("cumulative return", "return", xy(&|s| s.episode_return))), out_dir.join("return.png"), &mut out)?;
    let dims = rec.meta.action_space.flat_dim();
    let series = (0..dims).map(|j| Series { name: format!("a{j}"), points: xy(&|s| s.action[j] as f64) }).collect();
    let title = if matches!(rec.meta.action_space, Space::Discrete { .. }) { "action (index)" } else { "actions" };
    save(&plot::draw(&LinePlot { title: Some(title.into()), series, legend: dims > 1, ..LinePlot::default() }), out_dir.join("actions.png"), &mut out)?;
    let k = rec.steps.iter().map(|s| s.vfs.len()).max().unwrap_or(0);
    if k > 0 {
        let series = (0..k)
            .map(|j| Series {
                name: rec.meta.skills.get(j).cloned().unwrap_or_else(|| format!("skill {j}")),
                points: rec.steps.iter().filter_map(|s| s.vfs.get(j).map(|&v| (s.t as f64, v as f64))).collect(),
            })
            .collect();
        save(&plot::draw(&LinePlot { title: Some("VFS values per skill".into()), series, legend: true, ..LinePlot::default() }), out_dir.join("vfs.png"), &mut out)?;
    }
    if rec.steps.iter().any(|s| s.skill.is_some()) {
        let points = rec.steps.iter().filter_map(|s| s.skill.map(|k| (s.t as f64, k as f64))).collect();
        save(&plot::draw(&one("active skill", "skill", points)), out_dir.join("skill.png"), &mut out)?;
    }
    if rec.steps.iter().any(|s| s.value.is_some()) {
        let points = rec.steps.iter().filter_map(|s| s.value.map(|v| (s.t as f64, v))).collect();
        save(&plot::draw(&one("policy value V(s)", "value", points)), out_dir.join("value.png"), &mut out)?;
    }
    Ok(out)
}
