//! VFS selectors (thesis section 3.2-3.3): a high-level DDQN or PPO over option environments
//! ([`devvfs_sampling::options::OptionEnv`]: observation Z(s), action = skill index), discounting
//! each option by gamma^tau, and greedy evaluation (the thesis's selector presets are
//! [`crate::presets::DomainPresets`]).
//!
//! # SMDP discounting
//! An option of `tau` task steps yields `R = sum_{k<tau} gamma^k r_{t+k}` (the option layer sums
//! it with the selector's gamma, per task step; both selectors check the two gammas agree).
//! - DDQN: the transition carries `tau`, the target is `R + gamma^tau * Q'(s', argmax_a Q(s', a))`
//!   (zero bootstrap on termination, bootstrapped through truncation), see [`crate::ddqn`].
//! - PPO: GAE over decisions with a per-transition discount ([`smdp_gae`]):
//!   `delta_t = R_t + gamma^tau_t * V(s_{t+1}) - V(s_t)`,
//!   `A_t = delta_t + gamma^tau_t * lambda * A_{t+1}` (cut where an episode ended). lambda stays
//!   per decision (it weights n-option returns); with every tau = 1 this is ordinary GAE.
//!   The collector is the ordinary [`Collector`]; the option lengths come back through each
//!   option environment's [`TauLog`]. (A plain [`crate::runner::Trainer`] also runs over option
//!   environments unchanged, but discounts every decision by gamma alone.)
//!
//! Budgets (`RunConfig::total_timesteps`, DDQN's epsilon schedule, PPO's `rollout_length`)
//! count decisions (options); task steps are reported beside them.

use devvfs_envs::{Env, EnvError, VecEnv};
use devvfs_nets::{ActorCritic, Actions, Checkpoint, Net, Rng, RunningMeanStd};
use devvfs_sampling::options::{option_tau, OptionEnv, TauLog};
use devvfs_sampling::{argmax, q_values, Collector, CollectorState, RunConfig};
use serde::{Deserialize, Serialize};

use crate::config::PpoConfig;
use crate::ddqn::{Ddqn, DdqnConfig};
use crate::ddqn_runner::{DdqnProgress, EpsilonGreedyEnvs};
use crate::error::{LearnerError, Result};
use crate::metrics::{names, RunMetrics};
use crate::ppo::Ppo;
use crate::runner::Progress;
use crate::train_loop::{anneal_by_updates, run_loop, updates_in};
use devvfs_core::Rollout;

/// The thesis's three domains (their presets: [`crate::presets::DomainPresets`]).
pub use devvfs_envs::spec::Domain;

/// Generalised advantage estimates and returns over SMDP transitions (see the module docs):
/// per transition the discount is `gamma^taus[k]`. `taus` is time-major like the rollout.
pub fn smdp_gae(r: &Rollout, taus: &[u32], gamma: f64, lambda: f64) -> Result<(Vec<f32>, Vec<f32>)> {
    if taus.len() != r.len() {
        return Err(LearnerError::Rollout(format!("{} option lengths for {} transitions", taus.len(), r.len())));
    }
    if let Some(k) = taus.iter().position(|&t| t == 0) {
        return Err(LearnerError::Rollout(format!("option length 0 at transition {k} (at least 1)")));
    }
    Ok(r.gae_with_discounts(|k| gamma.powf(taus[k] as f64), lambda))
}

fn check_gamma(env: &OptionEnv, gamma: f64, field: &'static str) -> Result<()> {
    let g = env.config().gamma;
    if (g - gamma).abs() > 1e-12 {
        return Err(LearnerError::Config {
            field,
            value: format!("{gamma} (the option layer discounts with {g})"),
            allowed: "the option layer's gamma, so that an option's reward and its gamma^tau bootstrap agree",
        });
    }
    Ok(())
}

/// `run.num_envs` option environments from `make` in a collector, each logging its options'
/// taus (returned in environment order); every environment's discount must be `gamma`.
fn option_collector(mut make: impl FnMut() -> std::result::Result<OptionEnv, EnvError>, run: &RunConfig, gamma: f64) -> Result<(Collector, Vec<TauLog>)> {
    let mut logs = Vec::with_capacity(run.num_envs);
    let mut bad_gamma = None;
    let collector = Collector::new(
        || {
            let mut env = make()?;
            if let Err(e) = check_gamma(&env, gamma, "gamma") {
                bad_gamma.get_or_insert(e);
            }
            let log = TauLog::default();
            env.log_taus_to(log.clone());
            logs.push(log);
            Ok(Box::new(env) as Box<dyn Env>)
        },
        run.clone(),
        gamma,
    )?;
    match bad_gamma {
        Some(e) => Err(e),
        None => Ok((collector, logs)),
    }
}

/// PPO over option environments with SMDP GAE, in one process.
pub struct PpoSelector {
    pub ppo: Ppo,
    pub collector: Collector,
    pub run: RunConfig,
    logs: Vec<TauLog>,
    task_steps: u64,
    taus: Vec<u32>,
    /// Where each step's metrics go, once [`PpoSelector::record_metrics`] was called.
    metrics: Option<RunMetrics>,
}

impl PpoSelector {
    /// `run.num_envs` option environments from `make` (reset with seeds `run.seed + i`).
    pub fn new(make: impl FnMut() -> std::result::Result<OptionEnv, EnvError>, ppo: PpoConfig, run: RunConfig) -> Result<Self> {
        ppo.validate()?;
        let (collector, logs) = option_collector(make, &run, ppo.gamma)?;
        let ppo = Ppo::new(ppo, collector.observation_space(), collector.action_space(), run.seed)?;
        Ok(PpoSelector { ppo, collector, run, logs, task_steps: 0, taus: Vec::new(), metrics: None })
    }

    /// A selector continuing exactly where [`PpoSelector::checkpoint`] stopped (its learner,
    /// option environments, normaliser and task-step count).
    pub fn resume(make: impl FnMut() -> std::result::Result<OptionEnv, EnvError>, ck: &Checkpoint) -> Result<Self> {
        let (ppo, runner) = Ppo::from_checkpoint(ck)?;
        let field = |name: &str| runner.get(name).cloned().ok_or_else(|| LearnerError::Checkpoint(format!("runner.{name} is missing (not a PPO selector's checkpoint, or one from before selectors resumed)")));
        let run: RunConfig = serde_json::from_value(field("run")?).map_err(|e| LearnerError::Checkpoint(format!("runner.run: {e}")))?;
        let state: CollectorState = serde_json::from_value(field("collector")?).map_err(|e| LearnerError::Checkpoint(format!("runner.collector: {e}")))?;
        let task_steps = field("task_steps")?.as_u64().ok_or_else(|| LearnerError::Checkpoint("runner.task_steps is not a count".into()))?;
        let (mut collector, logs) = option_collector(make, &run, ppo.config.gamma)?;
        collector.restore(&state)?;
        if let Some(n) = collector.obs_norm_mut() {
            ck.load_normalizer("obs_norm.", n)?;
        }
        Ok(PpoSelector { ppo, collector, run, logs, task_steps, taus: Vec::new(), metrics: None })
    }


    /// From now on every [`step`](Self::step) writes its metrics row (steps: decisions) into
    /// `out/metrics/` (what it holds beyond the current step is dropped).
    pub fn record_metrics(&mut self, out: &std::path::Path) -> Result<()> {
        self.metrics = Some(RunMetrics::open(out, self.collector.steps(), self.ppo.state().updates)?);
        Ok(())
    }

    pub fn total_updates(&self) -> u64 {
        updates_in(self.run.total_timesteps, self.ppo.config.rollout_length, self.run.num_envs)
    }
    pub fn done(&self) -> bool {
        self.ppo.state().updates >= self.total_updates()
    }
    /// Task-environment steps taken so far (the sum of the options' lengths).
    pub fn task_steps(&self) -> u64 {
        self.task_steps
    }

    /// Collects `rollout_length` decisions per environment and updates on them. `steps` in
    /// the progress counts decisions; `mean_return` is over the options' discounted rewards.
    pub fn step(&mut self) -> Result<Progress> {
        let total = self.total_updates();
        anneal_by_updates(&mut self.ppo, total);
        let policy = self.ppo.policy();
        for log in &self.logs {
            log.lock().map_err(|_| LearnerError::Rollout("a tau log's lock is poisoned".into()))?.clear();
        }
        let (len, n) = (self.ppo.config.rollout_length, self.run.num_envs);
        let rollout = self.collector.collect(&policy, len, self.ppo.state().policy_version)?;
        self.taus.clear();
        self.taus.resize(len * n, 1);
        for (i, log) in self.logs.iter().enumerate() {
            let log = log.lock().map_err(|_| LearnerError::Rollout("a tau log's lock is poisoned".into()))?;
            if log.len() != len {
                return Err(LearnerError::Rollout(format!("option environment {i} logged {} options in a rollout of {len}", log.len())));
            }
            for (t, &tau) in log.iter().enumerate() {
                self.taus[t * n + i] = tau;
                self.task_steps += tau as u64;
            }
        }
        let c = &self.ppo.config;
        let (adv, ret) = smdp_gae(&rollout, &self.taus, c.gamma, c.gae_lambda)?;
        let stats = self.ppo.update_with_advantages(&rollout, &adv, &ret)?;
        let p = Progress::after_update(&self.ppo, &self.collector, stats);
        if let Some(m) = self.metrics.as_mut() {
            m.write(p.steps, p.update, p.metrics(false).put(names::TASK_STEPS, self.task_steps as f64))?;
        }
        Ok(p)
    }

    /// Trains until `total_timesteps` decisions, reporting every `report_every` updates.
    pub fn run(&mut self, report_every: u64, report: impl FnMut(&Progress)) -> Result<()> {
        run_loop(self, "ppo selector", Self::done, Self::step, report_every, report)
    }

    /// The selector's weights and state: a PPO checkpoint as `Trainer::checkpoint` writes it
    /// (with the Z normaliser where the run normalises), `runner` holding the run and the
    /// task-step count.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        let runner = serde_json::json!({ "run": self.run, "selector": "ppo", "task_steps": self.task_steps, "collector": self.collector.state() });
        let mut ck = self.ppo.checkpoint(runner)?;
        if let Some(n) = self.collector.obs_norm() {
            crate::runner::attach_obs_norm(&mut ck, n);
        }
        Ok(ck)
    }
}

/// DDQN over option environments, in one process: epsilon-greedy over Z(s), every option a
/// transition with its tau (the stepping is [`EpsilonGreedyEnvs`], as the flat DDQN trainer's).
pub struct DdqnSelector {
    pub ddqn: Ddqn,
    pub run: RunConfig,
    /// Steps are decisions (options).
    envs: EpsilonGreedyEnvs,
    task_steps: u64,
    /// Where each step's metrics go, once [`DdqnSelector::record_metrics`] was called.
    metrics: Option<RunMetrics>,
}

impl DdqnSelector {
    /// `run.num_envs` option environments from `make`, reset with seeds `run.seed + i`; the
    /// epsilon schedule spans `run.total_timesteps` decisions.
    pub fn new(mut make: impl FnMut() -> std::result::Result<OptionEnv, EnvError>, config: DdqnConfig, run: RunConfig) -> Result<Self> {
        run.validate()?;
        config.validate()?;
        if run.normalize_obs || run.normalize_reward {
            return Err(LearnerError::Config { field: "normalize_obs", value: "true".into(), allowed: "false (the DDQN selector trains on raw Z(s) and option rewards)" });
        }
        let mut envs: Vec<Box<dyn Env>> = Vec::with_capacity(run.num_envs);
        for _ in 0..run.num_envs {
            let env = make()?;
            check_gamma(&env, config.gamma, "gamma")?;
            envs.push(Box::new(env));
        }
        let mut env = VecEnv::new(envs)?;
        let obs = env.reset(Some(run.seed))?.to_vec();
        let ddqn = Ddqn::new(config, env.observation_space().clone(), env.action_space().clone(), run.total_timesteps, run.seed)?;
        let envs = EpsilonGreedyEnvs::new(env, obs, &ddqn, Rng::derive(run.seed, 0x0053_454c));
        Ok(DdqnSelector { ddqn, run, envs, task_steps: 0, metrics: None })
    }

    /// From now on every [`step`](Self::step) writes its metrics row (steps: decisions) into
    /// `out/metrics/` (what it holds beyond the current step is dropped).
    pub fn record_metrics(&mut self, out: &std::path::Path) -> Result<()> {
        self.metrics = Some(RunMetrics::open(out, self.options(), self.ddqn.state().updates)?);
        Ok(())
    }

    pub fn done(&self) -> bool {
        self.options() >= self.run.total_timesteps
    }
    /// Decisions (options) taken.
    pub fn options(&self) -> u64 {
        self.envs.steps
    }
    pub fn task_steps(&self) -> u64 {
        self.task_steps
    }
    pub fn episodes(&self) -> u64 {
        self.envs.episodes.episodes
    }
    /// Mean (option-discounted) return of the last (up to) 100 finished episodes.
    pub fn mean_recent_return(&self) -> Option<f64> {
        self.envs.episodes.mean_recent_return()
    }

    /// Decides until an update has run (or the budget is spent). `steps` counts decisions.
    pub fn step(&mut self) -> Result<DdqnProgress> {
        let task_steps = &mut self.task_steps;
        let p = self.envs.until_update(&mut self.ddqn, self.run.total_timesteps, |env, i| {
            let tau = option_tau(env.env(i));
            *task_steps += tau as u64;
            tau
        })?;
        if let Some(m) = self.metrics.as_mut() {
            m.write(p.steps, p.update, p.metrics().put(names::TASK_STEPS, self.task_steps as f64))?;
        }
        Ok(p)
    }

    /// Trains until `total_timesteps` decisions, reporting every `report_every` updates.
    pub fn run(&mut self, report_every: u64, report: impl FnMut(&DdqnProgress)) -> Result<()> {
        run_loop(self, "ddqn selector", Self::done, Self::step, report_every, report)
    }

    /// The selector's networks and state (a DDQN checkpoint; with `include_replay` the buffer).
    pub fn checkpoint(&self, include_replay: bool) -> Result<Checkpoint> {
        let runner = serde_json::json!({ "run": self.run, "selector": "ddqn", "options": self.options(), "task_steps": self.task_steps });
        self.ddqn.checkpoint(include_replay, runner)
    }
}

/// One evaluation episode of a selector.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SelectorEpisode {
    /// The skill chosen at each decision.
    pub skills: Vec<u32>,
    /// Each option's length in task steps.
    pub taus: Vec<u32>,
    /// Undiscounted task return.
    pub task_return: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// Decisions after which an evaluation episode is abandoned as endless (the task environment
/// lacks a time limit).
pub const MAX_EVAL_DECISIONS: usize = 1_000_000;

/// Runs `episodes` episodes on fresh option environments seeded `seed, seed + 1, ...`, the
/// selector `choose` mapping Z(s) to a skill (e.g. [`greedy_q`], [`ppo_mode`]).
pub fn evaluate_selector(
    mut make: impl FnMut() -> std::result::Result<OptionEnv, EnvError>,
    mut choose: impl FnMut(&[f32]) -> Result<u32>,
    episodes: usize,
    seed: u64,
) -> Result<Vec<SelectorEpisode>> {
    let mut out = Vec::with_capacity(episodes);
    for e in 0..episodes {
        let mut env = make()?;
        let mut z = vec![0.0f32; env.num_skills()];
        env.reset(Some(seed + e as u64), &mut z)?;
        let mut ep = SelectorEpisode::default();
        loop {
            if ep.skills.len() >= MAX_EVAL_DECISIONS {
                return Err(LearnerError::Config { field: "task environment", value: format!("an episode of {MAX_EVAL_DECISIONS} options"), allowed: "an environment with a time limit" });
            }
            let k = choose(&z)?;
            let step = env.step(devvfs_envs::Action::Discrete(k), &mut z)?;
            let o = *env.last_option();
            ep.skills.push(k);
            ep.taus.push(o.tau);
            ep.task_return += o.task_return;
            if step.terminated || step.truncated {
                ep.terminated = step.terminated;
                ep.truncated = step.truncated;
                break;
            }
        }
        out.push(ep);
    }
    Ok(out)
}

/// The greedy DDQN selector: argmax_k Q(Z, k).
pub fn greedy_q(q: &Net) -> impl FnMut(&[f32]) -> Result<u32> + '_ {
    let device = devvfs_nets::inference_device();
    move |z| Ok(argmax(&q_values(q, z, &device)?) as u32)
}

/// The deterministic PPO selector: the mode of its policy over Z (normalised with `obs_norm`
/// where the run normalised observations).
pub fn ppo_mode<'a>(policy: &'a ActorCritic, obs_norm: Option<&'a RunningMeanStd>) -> impl FnMut(&[f32]) -> Result<u32> + 'a {
    let device = devvfs_nets::inference_device();
    let mut rng = Rng::new(0);
    move |z| {
        let mut x = z.to_vec();
        if let Some(n) = obs_norm {
            n.normalize(&mut x);
        }
        match policy.act(&x, &mut rng, true, false, &device)?.actions {
            Actions::Discrete(a) => a.first().copied().ok_or_else(|| LearnerError::Rollout("the policy returned no action".into())),
            Actions::Continuous(_) => Err(LearnerError::Rollout("a selector policy must be Discrete".into())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use devvfs_core::fixtures::one_env as rollout;

    #[test]
    fn smdp_gae_is_gae_with_unit_taus_and_discounts_by_gamma_to_the_tau() {
        let r = rollout(&[1.0, 2.0, 3.0, 0.5], &[0.5, 0.6, 0.7, 0.1], &[false, false, true, false], &[true, false, false, false], &[4.0, 0.0, 0.0, 0.0], 10.0);
        let (g, l) = (0.9, 0.8);
        let (a1, r1) = r.gae(g, l);
        let (a2, r2) = smdp_gae(&r, &[1; 4], g, l).unwrap();
        assert_eq!((a1, r1), (a2, r2));
        // Step 1 (not done, tau 3) bootstraps V(s_2) = 0.7 with 0.9^3; step 2 terminates.
        let taus = [2, 3, 1, 5];
        let (a, _) = smdp_gae(&r, &taus, g, l).unwrap();
        let d3 = 0.5 + 0.9f64.powi(5) * 10.0 - 0.1;
        let d2 = 3.0 - 0.7;
        let d1 = 2.0 + 0.9f64.powi(3) * 0.7 - 0.6;
        let d0 = 1.0 + 0.9f64.powi(2) * 4.0 - 0.5; // truncated: V(final), chain cut
        assert!((a[3] as f64 - d3).abs() < 1e-5);
        assert!((a[2] as f64 - d2).abs() < 1e-5);
        assert!((a[1] as f64 - (d1 + 0.9f64.powi(3) * l * d2)).abs() < 1e-5);
        assert!((a[0] as f64 - d0).abs() < 1e-5);
        assert!(smdp_gae(&r, &[1, 1, 1], g, l).is_err());
        assert!(smdp_gae(&r, &[1, 0, 1, 1], g, l).is_err());
    }
}
