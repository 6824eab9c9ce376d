//! devvfs learner runtime: the learner role. Synchronous PPO rounds over rollouts from any
//! carrier ([`run_rounds`]): wait until every live actor delivered its rollout for policy
//! version k (dropping actors that fall silent), concatenate them, [`Ppo::update`] (the very
//! code of the in-process runner), publish k+1; checkpoints every N updates and at the end;
//! [`load_newest`] resumes. Observation and reward normalisation live on the learner
//! ([`norm`]). Every update's metrics go to `OUT/metrics/` (through
//! `devvfs_algos::metrics`, as the in-process trainers'). The `learner` binary puts this
//! behind gRPC.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use devvfs_algos::presets;

use devvfs_sampling::RunConfig;
use devvfs_algos::metrics::{names, Row, RunMetrics};
use devvfs_algos::{with_overrides, LearnerError, Ppo, PpoConfig, UpdateStats};
use devvfs_core::{ActorCriticConfig, Rollout};
use devvfs_nets::{param_infos, Checkpoint, NetsError};
use devvfs_transport::{HubConfig, HubInit, LearnerHub, PolicySnapshot};
use serde::{Deserialize, Serialize};

pub mod calibrate;
pub mod cli;
pub mod ddqn;
pub mod norm;
pub mod selector_eval;
pub mod synthetic;

use norm::RoundNorm;

/// Errors of the learner role.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Learner(#[from] LearnerError),
    #[error(transparent)]
    Nets(#[from] NetsError),
    #[error(transparent)]
    Sampling(#[from] devvfs_sampling::SamplingError),
    #[error("malformed rollout: {0}")]
    Rollout(#[from] devvfs_core::RolloutError),
    #[error("environment: {0}")]
    Env(#[from] devvfs_envs::EnvError),
    #[error("{0}")]
    Unsupported(String),
    #[error("checkpoint {path}: {detail}")]
    Checkpoint { path: PathBuf, detail: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

pub type Result<T, E = RuntimeError> = std::result::Result<T, E>;

/// The run's state outside PPO, saved in checkpoints (`runner.distributed` in meta.json).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    pub run_id: String,
    pub env_id: String,
    /// The environment's keyword arguments (a JSON object; `{}` or absent: the entry's
    /// defaults), sent to every actor in its assignment.
    #[serde(default)]
    pub env_config: serde_json::Value,
    /// `num_envs` is per actor; `total_timesteps` counts all actors' steps.
    pub run: RunConfig,
    pub steps: u64,
    pub episodes: u64,
    pub recent_returns: Vec<f64>,
    pub next_actor_id: u64,
    /// The run's observation and reward statistics (checkpoints before them have none).
    #[serde(default)]
    pub norm: RoundNorm,
}

/// A fresh PPO learner for `env_id` with a named preset (a runner preset or a thesis table,
/// see `devvfs_algos::presets`), `seed`, optional JSON overrides of its PpoConfig / RunConfig
/// fields, and the environment's keyword arguments (`env_json`, a JSON object; checked by
/// building the environment).
pub fn new_run(env_id: &str, preset: &str, seed: u64, ppo_json: Option<&str>, run_json: Option<&str>, env_json: Option<&str>) -> Result<(Ppo, RunState)> {
    let (ppo, run) = presets::ppo_with_run(env_id, preset, seed)?;
    let ppo: PpoConfig = with_overrides(ppo, ppo_json, "--ppo-json")?;
    let run: RunConfig = with_overrides(run, run_json, "--run-json")?;
    ppo.validate()?;
    run.validate()?;
    let env_config = serde_json::Value::Object(crate::cli::env_kwargs(env_json, "--env-json")?);
    let env = devvfs_envs::registry::make_with(env_id, &env_config)?;
    let norm = RoundNorm::for_run(&run, env.observation_space().flat_dim(), ppo.gamma);
    let learner = Ppo::new(ppo, env.observation_space().clone(), env.action_space().clone(), seed)?;
    let run_id = format!("{env_id}-s{seed}-{}", std::process::id());
    Ok((learner, RunState { run_id, env_id: env_id.to_string(), env_config, run, steps: 0, episodes: 0, recent_returns: Vec::new(), next_actor_id: 0, norm }))
}

/// The policy to publish: the network's parameters, then the published observation
/// normaliser it acts under, if the run normalises observations.
pub fn snapshot(ppo: &Ppo, norm: &RoundNorm) -> PolicySnapshot {
    let (mut infos, mut params) = (ppo.param_infos().to_vec(), ppo.params().to_vec());
    if let Some(n) = norm.published_obs() {
        for (info, values) in n.to_tensors() {
            infos.push(info);
            params.push(values);
        }
    }
    PolicySnapshot { version: ppo.state().policy_version, infos, params }
}

/// How a hub treats its actors: how often they beat, how long one may fall silent, how many.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorLimits {
    pub heartbeat_interval: Duration,
    /// An actor silent for this long is dropped.
    pub actor_timeout: Duration,
    pub max_actors: usize,
    /// The first update waits for this many actors.
    pub min_actors: usize,
}

impl ActorLimits {
    /// The `learner` binary's: a heartbeat every quarter of `actor_timeout`, within 50 ms to 2 s.
    pub fn with_timeout(actor_timeout: Duration, max_actors: usize, min_actors: usize) -> Self {
        let heartbeat_interval = (actor_timeout / 4).clamp(Duration::from_millis(50), Duration::from_secs(2));
        ActorLimits { heartbeat_interval, actor_timeout, max_actors, min_actors }
    }
}

/// The keyword arguments as an assignment carries them: empty for the entry's defaults.
fn env_config_json(kwargs: &serde_json::Value) -> String {
    match kwargs {
        serde_json::Value::Null => String::new(),
        serde_json::Value::Object(m) if m.is_empty() => String::new(),
        v => v.to_string(),
    }
}

/// The hub of run `s` (its ids, environments per actor and seed) for `net`, taking rollouts of
/// `rollout_length` steps (DDQN: pushes of that many transitions) in chunks of at most 1 MiB.
pub fn hub_config(s: &RunState, rollout_length: usize, net: ActorCriticConfig, limits: ActorLimits) -> HubConfig {
    HubConfig {
        run_id: s.run_id.clone(),
        env_id: s.env_id.clone(),
        env_config_json: env_config_json(&s.env_config),
        num_envs: s.run.num_envs,
        rollout_length,
        seed: s.run.seed,
        net,
        max_chunk_bytes: 1 << 20,
        heartbeat_interval: limits.heartbeat_interval,
        actor_timeout: limits.actor_timeout,
        max_actors: limits.max_actors,
        min_actors: limits.min_actors,
    }
}

/// Counters a hub for this run starts from.
pub fn hub_init(ppo: &Ppo, s: &RunState) -> HubInit {
    HubInit { next_actor_id: s.next_actor_id, updates: ppo.state().updates, steps: s.steps, episodes: s.episodes, recent_returns: s.recent_returns.clone() }
}

const CHECKPOINTS: &str = "checkpoints";
/// Checkpoints kept (the newest).
pub const KEEP_CHECKPOINTS: usize = 3;

/// Saves `out/checkpoints/update-NNNNNNNN/` (complete before it gets its name) and prunes old ones.
pub fn save_checkpoint(out: &Path, ppo: &Ppo, s: &RunState) -> Result<PathBuf> {
    let runner = serde_json::json!({ "distributed": s });
    let mut ck = ppo.checkpoint(runner)?;
    if let Some(n) = &s.norm.obs {
        // For readers that load the policy as a skill or evaluate it (the JSON copy in
        // runner.distributed is what a resume reads).
        devvfs_algos::runner::attach_obs_norm(&mut ck, n);
    }
    save_checkpoint_dir(out, ppo.state().updates, &ck)
}

/// Saves any algorithm's checkpoint as `out/checkpoints/update-NNNNNNNN/` (complete before
/// it gets its name) and prunes old ones.
pub fn save_checkpoint_dir(out: &Path, updates: u64, ck: &Checkpoint) -> Result<PathBuf> {
    let root = out.join(CHECKPOINTS);
    let name = format!("update-{updates:08}");
    let tmp = root.join(format!(".{name}.tmp"));
    let dir = root.join(&name);
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RuntimeError::Io { path, source }
    };
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    ck.save(&tmp)?;
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
    }
    std::fs::rename(&tmp, &dir).map_err(io(&dir))?;
    let mut all = list_checkpoints(&root)?;
    while all.len() > KEEP_CHECKPOINTS {
        let old = all.remove(0);
        let _ = std::fs::remove_dir_all(&old);
    }
    Ok(dir)
}

fn list_checkpoints(root: &Path) -> Result<Vec<PathBuf>> {
    let rd = match std::fs::read_dir(root) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(RuntimeError::Io { path: root.to_path_buf(), source }),
    };
    let mut v: Vec<(u64, PathBuf)> = rd
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let n = name.strip_prefix("update-")?.parse::<u64>().ok()?;
            Some((n, e.path()))
        })
        .collect();
    v.sort();
    Ok(v.into_iter().map(|(_, p)| p).collect())
}

/// The newest checkpoint under `out`, as a learner and its run state.
pub fn load_newest(out: &Path) -> Result<(Ppo, RunState, PathBuf)> {
    let (ck, dir) = load_newest_checkpoint(out)?;
    let (ppo, runner) = Ppo::from_checkpoint(&ck)?;
    let s: RunState = serde_json::from_value(runner["distributed"].clone())
        .map_err(|e| RuntimeError::Checkpoint { path: dir.clone(), detail: format!("runner.distributed: {e} (not a distributed run's checkpoint?)") })?;
    if param_infos(&ppo.policy()) != ppo.param_infos() {
        return Err(RuntimeError::Checkpoint { path: dir, detail: "parameter layout differs from the network".into() });
    }
    Ok((ppo, s, dir))
}

/// The newest checkpoint under `out` (any algorithm's) and its folder.
pub fn load_newest_checkpoint(out: &Path) -> Result<(Checkpoint, PathBuf)> {
    let root = out.join(CHECKPOINTS);
    let Some(dir) = list_checkpoints(&root)?.pop() else {
        return Err(RuntimeError::Checkpoint { path: root, detail: "no checkpoint to resume from".into() });
    };
    Ok((Checkpoint::load(&dir)?, dir))
}

/// One line of progress, after each update.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RoundReport {
    pub update: u64,
    pub policy_version: u64,
    pub steps: u64,
    /// Actors whose rollouts made up this update.
    pub actors: Vec<u64>,
    pub mean_return: Option<f64>,
    pub episodes: u64,
    pub wall_s: f64,
    pub stats: UpdateStats,
    /// The run uses RND (its statistics are in `stats`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub rnd: bool,
    /// Humanoid runs: the round's mean torso height ([`names::TORSO_HEIGHT`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torso_height: Option<f64>,
}

impl RoundReport {
    /// Its metrics row: the episodes, the update's statistics (RND's too) and the round's actors.
    pub fn metrics(&self) -> Row {
        let mut row = Row::new();
        row.episodes(self.mean_return, self.episodes).ppo("", &self.stats).put(names::ACTORS, self.actors.len() as f64);
        if self.rnd {
            row.rnd(&self.stats);
        }
        if let Some(z) = self.torso_height {
            row.put(names::TORSO_HEIGHT, z);
        }
        row
    }
}

/// The mean of the first observation value over every step of `parts` (raw observations):
/// on the Humanoid, whose first observation is the torso's height, the round's mean height.
fn mean_first_obs(parts: &[(u64, Rollout)]) -> Option<f64> {
    let (sum, n) = parts.iter().map(|(_, r)| devvfs_algos::metrics::first_column(&r.obs, r.obs_dim)).fold((0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    (n > 0).then(|| sum / n as f64)
}

/// How the rounds ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoundsEnd {
    /// `total_timesteps` reached.
    Done,
    /// `stop` was set (SIGTERM).
    Stopped,
}

/// Synchronous PPO rounds until the step budget is spent or `stop` is set; with `out`, each
/// update's metrics go to `out/metrics/` (from the run's current step: a resumed run's rows
/// after its checkpoint are dropped) and checkpoints every `checkpoint_every` updates (0:
/// never). The caller checkpoints at the end.
pub fn run_rounds(
    ppo: &mut Ppo,
    state: &mut RunState,
    hub: &LearnerHub,
    out: Option<&Path>,
    checkpoint_every: u64,
    stop: &AtomicBool,
    mut report: impl FnMut(&RoundReport),
) -> Result<RoundsEnd> {
    let t0 = Instant::now();
    let mut metrics = out.map(|out| RunMetrics::open(out, state.steps, ppo.state().updates)).transpose()?;
    let humanoid = devvfs_algos::metrics::logs_torso_height(&state.env_id);
    while state.steps < state.run.total_timesteps {
        // One span per round: collecting for `version`, then the update that publishes version + 1.
        let span = tracing::info_span!("round", run = %state.run_id, version = ppo.state().policy_version);
        let _round = span.enter();
        let Some(round) = hub.wait_round(stop) else {
            return Ok(RoundsEnd::Stopped);
        };
        let actors: Vec<u64> = round.rollouts.iter().map(|(id, _)| *id).collect();
        tracing::debug!(?actors, "round complete; updating");
        let mut parts = round.rollouts;
        let torso_height = humanoid.then(|| mean_first_obs(&parts)).flatten();
        let raw_obs = state.norm.prepare(&mut parts)?;
        let parts: Vec<Rollout> = parts.into_iter().map(|(_, r)| r).collect();
        let batch = Rollout::concat_envs(&parts)?;
        if ppo.config.anneal_lr {
            ppo.set_lr_scale(1.0 - state.steps as f64 / state.run.total_timesteps.max(1) as f64);
        }
        let stats = ppo.update(&batch)?;
        state.norm.merge(raw_obs)?;
        state.steps += batch.len() as u64;
        hub.publish(snapshot(ppo, &state.norm), ppo.state().updates, state.steps, &round.episode_returns);
        let (mean_return, episodes, recent) = hub.returns();
        state.episodes = episodes;
        state.recent_returns = recent;
        state.next_actor_id = hub.next_actor_id();
        let r = RoundReport { update: ppo.state().updates, policy_version: ppo.state().policy_version, steps: state.steps, actors, mean_return, episodes, wall_s: t0.elapsed().as_secs_f64(), stats, rnd: ppo.rnd().is_some(), torso_height };
        if let Some(m) = metrics.as_mut() {
            m.write(r.steps, r.update, &r.metrics())?;
        }
        report(&r);
        if let Some(out) = out {
            if checkpoint_every > 0 && ppo.state().updates % checkpoint_every == 0 {
                let dir = save_checkpoint(out, ppo, state)?;
                tracing::info!(path = %dir.display(), "checkpoint");
            }
        }
        if stop.load(Ordering::SeqCst) {
            return Ok(RoundsEnd::Stopped);
        }
    }
    Ok(RoundsEnd::Done)
}

/// Makes `path` (a progress.jsonl) end at update `last_update`: lines of later updates
/// describe work a crash lost (they came after the checkpoint a resume starts from), so they
/// are dropped, keeping the curve free of duplicates. Rewritten atomically (a temporary file
/// renamed over it); lines that do not parse are kept. Returns how many lines were dropped.
pub fn trim_progress(path: &Path, last_update: u64) -> Result<usize> {
    let io = |source| RuntimeError::Io { path: path.to_path_buf(), source };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io(e)),
    };
    let mut kept = String::with_capacity(text.len());
    let mut dropped = 0;
    for line in text.lines() {
        let update = serde_json::from_str::<serde_json::Value>(line).ok().and_then(|v| v["update"].as_u64());
        if update.is_some_and(|u| u > last_update) {
            dropped += 1;
        } else if !line.trim().is_empty() {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    if dropped > 0 {
        let tmp = path.with_extension("jsonl.tmp");
        std::fs::write(&tmp, kept).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)?;
    }
    Ok(dropped)
}

/// A learner's status as one JSON object (what `learner --status-of URL` prints).
pub fn status_json(s: &devvfs_transport::grpc::LearnerStatus) -> serde_json::Value {
    let rejections: serde_json::Map<String, serde_json::Value> = s
        .rejections
        .iter()
        .map(|r| {
            let name = reject_name(r.reason);
            (name, serde_json::Value::from(r.count))
        })
        .collect();
    serde_json::json!({
        "run_id": s.run_id,
        "env_id": s.env_id,
        "policy_version": s.policy_version,
        "updates": s.updates,
        "steps": s.steps,
        "live_actors": s.live_actors,
        "mean_return": s.mean_return.is_finite().then_some(s.mean_return),
        "episodes": s.episodes,
        "last_round_actors": s.last_round_actors,
        "actors_timed_out": s.actors_timed_out,
        "actors_disconnected": s.actors_disconnected,
        "rejections": rejections,
        "finished": s.finished,
        "env_steps_per_s": s.env_steps_per_s,
        "updates_per_s": s.updates_per_s,
        "inbox_depth": s.inbox_depth,
        "max_inbox_depth": s.max_inbox_depth,
        "assembling_streams": s.assembling_streams,
        "max_assembling_streams": s.max_assembling_streams,
        "inflight_pushes": s.inflight_pushes,
        "max_inflight_pushes": s.max_inflight_pushes,
        "last_policy_lag": s.last_policy_lag,
        "max_policy_lag": s.max_policy_lag,
        "allowed_policy_lag": s.allowed_policy_lag,
        "rollouts_accepted": s.rollouts_accepted,
        "bytes_received": s.bytes_received,
    })
}

/// `REJECT_REASON_BAD_SHAPE` -> `bad_shape`; unknown numbers as they are.
fn reject_name(reason: i32) -> String {
    match devvfs_transport::RejectKind::ALL.into_iter().find(|k| k.to_proto() as i32 == reason) {
        Some(k) => k.to_proto().as_str_name().trim_start_matches("REJECT_REASON_").to_ascii_lowercase(),
        None => reason.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trim_progress_drops_lines_after_the_checkpoint() {
        let dir = std::env::temp_dir().join(format!("devvfs-trim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("progress.jsonl");
        assert_eq!(trim_progress(&p, 3).unwrap(), 0, "no file: nothing to do");
        let lines: Vec<String> = (1..=7).map(|u| format!("{{\"update\":{u},\"steps\":{}}}", u * 10)).collect();
        std::fs::write(&p, lines.join("\n") + "\nnot json\n").unwrap();
        assert_eq!(trim_progress(&p, 4).unwrap(), 3);
        let kept = std::fs::read_to_string(&p).unwrap();
        assert_eq!(kept, lines[..4].join("\n") + "\nnot json\n");
        assert_eq!(trim_progress(&p, 4).unwrap(), 0, "idempotent");
        assert!(!p.with_extension("jsonl.tmp").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
