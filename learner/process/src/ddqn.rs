//! The learner's off-policy role (DDQN): transitions from any carrier arrive asynchronously in
//! the hub's bounded ingestion queue; this loop feeds them to [`Ddqn::observe`] (the very code
//! of the in-process [`devvfs_algos::DdqnTrainer`]) and runs [`Ddqn::update`] whenever it
//! says one is due, so the preset's gradient steps per transition hold whatever the actors'
//! speed. Q-network weights are published every `publish_every` updates, epsilon follows the
//! learner's global transition count, checkpoints hold the replay buffer for `--resume`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use devvfs_algos::presets::{self, DomainPresets};
use devvfs_sampling::RunConfig;
use devvfs_algos::selector::Domain;
use devvfs_sampling::SelectorSpec;
use devvfs_algos::metrics::{names, Row, RunMetrics};
use devvfs_algos::{with_overrides, Ddqn, DdqnConfig, DdqnStats};
use devvfs_nets::{ActionSpec, ActorCriticConfig};
use devvfs_transport::{HubInit, LearnerHub, OffPolicyConfig, PolicySnapshot};
use serde::{Deserialize, Serialize};

use crate::{load_newest_checkpoint, save_checkpoint_dir, Result, RoundsEnd, RunState, RuntimeError};

/// A fresh DDQN learner for `env_id` (Box observations, Discrete actions) with a named preset
/// (`devvfs_algos::presets::DDQN_NAMES`), `seed`, and optional JSON overrides of its
/// DdqnConfig / RunConfig fields. `run.num_envs` is per actor; `run.total_timesteps` counts
/// all actors' transitions.
pub fn new_ddqn_run(env_id: &str, preset: &str, seed: u64, ddqn_json: Option<&str>, run_json: Option<&str>) -> Result<(Ddqn, RunState)> {
    let Some((config, run)) = presets::ddqn_named(preset, seed) else {
        return Err(RuntimeError::Unsupported(format!("DDQN preset {preset:?}; known: {:?}", presets::DDQN_NAMES)));
    };
    let config: DdqnConfig = with_overrides(config, ddqn_json, "--ddqn-json")?;
    let run: RunConfig = with_overrides(run, run_json, "--run-json")?;
    run.validate()?;
    if run.normalize_obs || run.normalize_reward {
        return Err(RuntimeError::Unsupported("DDQN trains on raw observations and rewards: set normalize_obs and normalize_reward to false".into()));
    }
    let env = devvfs_envs::registry::make(env_id)?;
    let ddqn = Ddqn::new(config, env.observation_space().clone(), env.action_space().clone(), run.total_timesteps, seed)?;
    let run_id = format!("{env_id}-ddqn-s{seed}-{}", std::process::id());
    Ok((ddqn, RunState { run_id, env_id: env_id.to_string(), env_config: Default::default(), run, steps: 0, episodes: 0, recent_returns: Vec::new(), next_actor_id: 0, norm: Default::default() }))
}

/// A fresh DDQN selector run over option environments of `env_id` and `spec`'s skills (every
/// skill directory must exist on this host and on every actor's): the domain's selector
/// DdqnConfig (`Domain::ddqn`, then `ddqn_json`), one env per actor unless `run_json` says
/// otherwise. As in `devvfs-train-selector`, `run.total_timesteps` counts decisions (options,
/// one transition each), all actors together; `RunState::steps` counts task steps (the taus).
pub fn new_selector_run(
    env_id: &str,
    spec: &SelectorSpec,
    domain: Domain,
    seed: u64,
    ddqn_json: Option<&str>,
    run_json: Option<&str>,
) -> Result<(Ddqn, RunState)> {
    let config: DdqnConfig = with_overrides(domain.ddqn(), ddqn_json, "--ddqn-json")?;
    let run: RunConfig = with_overrides(RunConfig { num_envs: 1, total_timesteps: 10_000, seed, ..RunConfig::default() }, run_json, "--run-json")?;
    run.validate()?;
    if run.normalize_obs || run.normalize_reward {
        return Err(RuntimeError::Unsupported("the DDQN selector trains on raw Z(s) and option rewards: set normalize_obs and normalize_reward to false".into()));
    }
    if (config.gamma - spec.options.gamma).abs() > 1e-12 {
        return Err(RuntimeError::Unsupported(format!("DDQN gamma {} but the option layer discounts with {}: they must agree", config.gamma, spec.options.gamma)));
    }
    let env: Box<dyn devvfs_envs::Env> = Box::new(spec.maker(env_id)?()?);
    let ddqn = Ddqn::new(config, env.observation_space().clone(), env.action_space().clone(), run.total_timesteps, seed)?;
    let run_id = format!("{env_id}-selector-ddqn-s{seed}-{}", std::process::id());
    Ok((ddqn, RunState { run_id, env_id: env_id.to_string(), env_config: Default::default(), run, steps: 0, episodes: 0, recent_returns: Vec::new(), next_actor_id: 0, norm: Default::default() }))
}

/// The selector settings of the newest checkpoint under `out` (None: a flat DDQN run).
pub fn newest_selector(out: &Path) -> Result<Option<SelectorSpec>> {
    let (ck, dir) = load_newest_checkpoint(out)?;
    match ck.meta.get("runner").and_then(|r| r.get("selector")).filter(|v| !v.is_null()) {
        None => Ok(None),
        Some(v) => serde_json::from_value(v.clone()).map(Some).map_err(|e| RuntimeError::Checkpoint { path: dir, detail: format!("runner.selector: {e}") }),
    }
}

/// The Q-network to publish.
pub fn ddqn_snapshot(d: &Ddqn) -> PolicySnapshot {
    PolicySnapshot { version: d.state().policy_version, infos: d.param_infos().to_vec(), params: d.params().to_vec() }
}

/// The hub's `net` for an off-policy run: it only describes the spaces (obs_dim, the
/// discrete action count); the Q-network goes in [`OffPolicyConfig::q_net`].
pub fn spaces_config(d: &Ddqn) -> ActorCriticConfig {
    let q = d.net_config();
    ActorCriticConfig::mlp(q.input_dim, &q.hidden, q.activation, ActionSpec::Discrete { n: d.n_actions() })
}

/// The hub's off-policy settings for this learner.
pub fn off_policy_config(d: &Ddqn, push_steps: usize, max_policy_lag: u64, queue_capacity: usize) -> OffPolicyConfig {
    OffPolicyConfig { q_net: d.net_config().clone(), n_actions: d.n_actions(), push_steps, max_policy_lag, queue_capacity, push_wait: Duration::from_secs(20), selector_json: String::new() }
}

/// Counters a hub for this run starts from.
pub fn ddqn_hub_init(d: &Ddqn, s: &RunState) -> HubInit {
    HubInit { next_actor_id: s.next_actor_id, updates: d.state().updates, steps: s.steps, episodes: s.episodes, recent_returns: s.recent_returns.clone() }
}

/// Saves `out/checkpoints/update-NNNNNNNN/` with the replay buffer (for an exact-as-can-be resume).
pub fn save_ddqn_checkpoint(out: &Path, d: &Ddqn, s: &RunState) -> Result<PathBuf> {
    save_ddqn_checkpoint_with(out, d, s, None)
}

/// [`save_ddqn_checkpoint`] of a selector run: `runner.selector` holds its skills and options.
pub fn save_ddqn_checkpoint_with(out: &Path, d: &Ddqn, s: &RunState, selector: Option<&SelectorSpec>) -> Result<PathBuf> {
    let ck = d.checkpoint(true, serde_json::json!({ "distributed": s, "selector": selector }))?;
    save_checkpoint_dir(out, d.state().updates, &ck)
}

/// Whether the newest checkpoint under `out` is a DDQN one.
pub fn newest_is_ddqn(out: &Path) -> bool {
    load_newest_checkpoint(out).is_ok_and(|(ck, _)| ck.meta["algorithm"] == "ddqn")
}

/// The newest DDQN checkpoint under `out`, as a learner and its run state.
pub fn load_newest_ddqn(out: &Path) -> Result<(Ddqn, RunState, PathBuf)> {
    let (ck, dir) = load_newest_checkpoint(out)?;
    let (d, runner) = Ddqn::from_checkpoint(&ck)?;
    let s: RunState = serde_json::from_value(runner["distributed"].clone())
        .map_err(|e| RuntimeError::Checkpoint { path: dir.clone(), detail: format!("runner.distributed: {e} (not a distributed run's checkpoint?)") })?;
    Ok((d, s, dir))
}

/// One line of progress, after each publication of the Q-network.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DdqnReport {
    pub update: u64,
    pub policy_version: u64,
    /// Transitions taken into replay (the epsilon schedule's position).
    pub transitions: u64,
    /// Environment steps they span.
    pub steps: u64,
    /// Transitions ingested per actor id.
    pub ingested: BTreeMap<u64, u64>,
    /// Environment (task) steps those transitions span, per actor id (above `ingested` where
    /// options last more than one step).
    pub ingested_steps: BTreeMap<u64, u64>,
    /// Transitions waiting in the ingestion queue.
    pub queued: usize,
    pub epsilon: f64,
    pub mean_return: Option<f64>,
    pub episodes: u64,
    pub wall_s: f64,
    pub stats: DdqnStats,
}

impl DdqnReport {
    /// Its metrics row (step: transitions, i.e. decisions; a flat run's environment steps): the episodes, epsilon, the update's
    /// statistics, the transitions taken and queued, the task steps they span.
    pub fn metrics(&self) -> Row {
        let mut row = Row::new();
        row.episodes(self.mean_return, self.episodes).put(names::EPSILON, self.epsilon).ddqn(&self.stats);
        row.put(names::TRANSITIONS, self.transitions as f64).put(names::QUEUED, self.queued as f64);
        // Environment steps, which a selector's options span several of per transition.
        row.put(names::TASK_STEPS, self.steps as f64);
        row
    }
}

/// How often the loop publishes and checkpoints, in updates (0: never checkpoint).
#[derive(Clone, Copy, Debug)]
pub struct DdqnSchedule<'a> {
    pub publish_every: u64,
    pub checkpoint_every: u64,
    /// A selector run's settings, saved in every checkpoint (None: a flat run).
    pub selector: Option<&'a SelectorSpec>,
}

/// Ingests transitions and trains until `run.total_timesteps` transitions were taken or `stop`
/// is set; with `out`, every publication's metrics go to `out/metrics/` (step: transitions, the
/// budget's unit, as devvfs-train-selector counts decisions; a resumed run's rows after its
/// checkpoint are dropped). The caller checkpoints at
/// the end.
pub fn run_ddqn(
    d: &mut Ddqn,
    state: &mut RunState,
    hub: &LearnerHub,
    out: Option<&Path>,
    schedule: DdqnSchedule<'_>,
    stop: &AtomicBool,
    mut report: impl FnMut(&DdqnReport),
) -> Result<RoundsEnd> {
    let o = hub.off_policy().ok_or_else(|| RuntimeError::Unsupported("the hub takes rollouts, not transitions (set_off_policy)".into()))?;
    let t0 = Instant::now();
    let total = state.run.total_timesteps;
    let mut returns: Vec<f64> = Vec::new();
    let mut since_publish = 0u64;
    let mut last_stats = DdqnStats::default();
    let mut ingested_steps: BTreeMap<u64, u64> = BTreeMap::new();
    let mut metrics = out.map(|out| RunMetrics::open(out, d.state().steps, d.state().updates)).transpose()?;
    let mut publish = |d: &Ddqn, state: &mut RunState, returns: &mut Vec<f64>, stats: &DdqnStats, ingested_steps: &BTreeMap<u64, u64>| -> Result<()> {
        hub.publish(ddqn_snapshot(d), d.state().updates, state.steps, returns);
        returns.clear();
        let (mean_return, episodes, recent) = hub.returns();
        state.episodes = episodes;
        state.recent_returns = recent;
        state.next_actor_id = hub.next_actor_id();
        let r = DdqnReport {
            update: d.state().updates,
            policy_version: d.state().policy_version,
            transitions: d.state().steps,
            steps: state.steps,
            ingested: o.ingested(),
            ingested_steps: ingested_steps.clone(),
            queued: o.queue.held(),
            epsilon: d.acting_epsilon(),
            mean_return,
            episodes,
            wall_s: t0.elapsed().as_secs_f64(),
            stats: stats.clone(),
        };
        if let Some(m) = metrics.as_mut() {
            m.write(r.transitions, r.update, &r.metrics())?;
        }
        report(&r);
        Ok(())
    };
    o.set_epsilon(d.acting_epsilon());
    while d.state().steps < total {
        if stop.load(Ordering::SeqCst) {
            return Ok(RoundsEnd::Stopped);
        }
        let Some(item) = o.queue.pop(Duration::from_millis(100)) else { continue };
        let b = &item.batch;
        o.note_ingested(item.actor_id, b.len() as u64);
        *ingested_steps.entry(item.actor_id).or_default() += b.env_steps();
        returns.extend_from_slice(&b.episode_returns);
        for i in 0..b.len() {
            // Transitions beyond the budget are dropped.
            let Some(t) = b.get(i).filter(|_| d.state().steps < total) else { break };
            state.steps += t.tau as u64;
            if !d.observe(&t)? {
                continue;
            }
            last_stats = d.update()?;
            since_publish += 1;
            if since_publish >= schedule.publish_every.max(1) {
                since_publish = 0;
                publish(d, state, &mut returns, &last_stats, &ingested_steps)?;
            }
            if let Some(out) = out {
                if schedule.checkpoint_every > 0 && d.state().updates % schedule.checkpoint_every == 0 {
                    let dir = save_ddqn_checkpoint_with(out, d, state, schedule.selector)?;
                    tracing::info!(path = %dir.display(), "checkpoint");
                }
            }
        }
        o.set_epsilon(d.acting_epsilon());
    }
    // One progress line per update: transitions after the last update only go into the checkpoint.
    if since_publish > 0 {
        publish(d, state, &mut returns, &last_stats, &ingested_steps)?;
    }
    Ok(RoundsEnd::Done)
}
