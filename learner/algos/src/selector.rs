//! VFS selectors (thesis section 3.2-3.3): a high-level DDQN or PPO over option environments
//! ([`devvfs_sampling::options::OptionEnv`]: observation Z(s), action = skill index), discounting
//! each option by gamma^tau, with the thesis's selector presets and greedy evaluation.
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

use std::collections::VecDeque;

use devvfs_envs::{BatchActions, Env, EnvError, VecEnv};
use devvfs_sampling::options::{option_tau, OptionConfig, OptionEnv, TauLog};
use devvfs_nets::{ActorCritic, Actions, Checkpoint, Net, Rng, RunningMeanStd};
use serde::{Deserialize, Serialize};

use crate::config::PpoConfig;
use crate::ddqn::{Ddqn, DdqnConfig, DdqnStats};
use devvfs_sampling::{argmax, epsilon_greedy, q_values};
use crate::ddqn_runner::DdqnProgress;
use crate::error::{LearnerError, Result};
use crate::ppo::Ppo;
use devvfs_core::Transition;
use devvfs_core::Rollout;
use crate::runner::Progress;
use devvfs_sampling::{Collector, RunConfig};

/// The thesis's three domains, for their selector presets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Domain {
    LunarLander,
    BipedalWalker,
    Humanoid,
}

impl Domain {
    /// The option horizons the thesis evaluates (Tables 5.2, 6.2, 7.4).
    pub fn t_options(self) -> &'static [u32] {
        match self {
            Domain::LunarLander => &[50, 75, 100],
            Domain::BipedalWalker => &[100, 200, 250],
            Domain::Humanoid => &[150],
        }
    }
    /// The representative horizon: LunarLander 100 (every condition succeeds), BipedalWalker
    /// 200 (the baseline-comparison configuration, section 6.2), Humanoid 150.
    pub fn default_t_option(self) -> u32 {
        match self {
            Domain::LunarLander => 100,
            Domain::BipedalWalker => 200,
            Domain::Humanoid => 150,
        }
    }
    /// Tables C.3 / D.3 / E.3.
    pub fn ddqn(self) -> DdqnConfig {
        match self {
            Domain::LunarLander => DdqnConfig::lunar_lander_selector(),
            Domain::BipedalWalker => DdqnConfig::bipedal_walker_selector(),
            Domain::Humanoid => DdqnConfig::humanoid_selector(),
        }
    }
    /// Tables C.2 / D.2 / E.2.
    pub fn ppo(self) -> PpoConfig {
        match self {
            Domain::LunarLander => PpoConfig::lunar_lander_selector(),
            Domain::BipedalWalker | Domain::Humanoid => PpoConfig::bipedal_walker_selector(),
        }
    }
    /// The option layer for horizon `t_option` with the selector tables' gamma (0.999),
    /// deterministic skills.
    pub fn options(self, t_option: u32) -> OptionConfig {
        OptionConfig::new(t_option, 0.999)
    }
}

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

/// PPO over option environments with SMDP GAE, in one process.
pub struct PpoSelector {
    pub ppo: Ppo,
    pub collector: Collector,
    pub run: RunConfig,
    logs: Vec<TauLog>,
    task_steps: u64,
    taus: Vec<u32>,
}

impl PpoSelector {
    /// `run.num_envs` option environments from `make` (reset with seeds `run.seed + i`).
    pub fn new(mut make: impl FnMut() -> std::result::Result<OptionEnv, EnvError>, ppo: PpoConfig, run: RunConfig) -> Result<Self> {
        ppo.validate()?;
        let mut logs = Vec::with_capacity(run.num_envs);
        let mut bad_gamma = None;
        let collector = Collector::new(
            || {
                let mut env = make()?;
                if let Err(e) = check_gamma(&env, ppo.gamma, "gamma") {
                    bad_gamma.get_or_insert(e);
                }
                let log = TauLog::default();
                env.log_taus_to(log.clone());
                logs.push(log);
                Ok(Box::new(env) as Box<dyn Env>)
            },
            run.clone(),
            ppo.gamma,
        )?;
        if let Some(e) = bad_gamma {
            return Err(e);
        }
        let ppo = Ppo::new(ppo, collector.observation_space(), collector.action_space(), run.seed)?;
        Ok(PpoSelector { ppo, collector, run, logs, task_steps: 0, taus: Vec::new() })
    }

    pub fn total_updates(&self) -> u64 {
        self.run.total_timesteps.div_ceil((self.ppo.config.rollout_length * self.run.num_envs) as u64)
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
        if self.ppo.config.anneal_lr {
            let frac = 1.0 - self.ppo.state().updates as f64 / self.total_updates() as f64;
            self.ppo.set_lr_scale(frac);
        }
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
        Ok(Progress {
            update: self.ppo.state().updates,
            steps: self.collector.steps(),
            episodes: self.collector.episodes(),
            mean_return: self.collector.mean_recent_return(),
            stats,
        })
    }

    /// Trains until `total_timesteps` decisions, reporting every `report_every` updates.
    pub fn run(&mut self, report_every: u64, mut report: impl FnMut(&Progress)) -> Result<()> {
        while !self.done() {
            let p = self.step()?;
            if report_every > 0 && (p.update % report_every == 0 || self.done()) {
                tracing::info!(update = p.update, options = p.steps, task_steps = self.task_steps, mean_return = ?p.mean_return, "ppo selector progress");
                report(&p);
            }
        }
        Ok(())
    }

    /// The selector's weights and state: a PPO checkpoint as `Trainer::checkpoint` writes it
    /// (with the Z normaliser where the run normalises), `runner` holding the run and the
    /// task-step count.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        let runner = serde_json::json!({ "run": self.run, "selector": "ppo", "task_steps": self.task_steps });
        let mut ck = self.ppo.checkpoint(runner)?;
        if let Some(n) = self.collector.obs_norm() {
            ck.add_normalizer("obs_norm.", n);
            ck.meta["obs_norm"] = serde_json::json!({ "clip": n.clip, "eps": n.eps });
        }
        Ok(ck)
    }
}

/// DDQN over option environments, in one process: epsilon-greedy over Z(s), every option a
/// transition with its tau.
pub struct DdqnSelector {
    pub ddqn: Ddqn,
    pub run: RunConfig,
    env: VecEnv,
    obs: Vec<f32>,
    rng: Rng,
    ep_return: Vec<f64>,
    recent: VecDeque<f64>,
    episodes: u64,
    options: u64,
    task_steps: u64,
    policy: Net,
    policy_version: u64,
    actions: Vec<u32>,
    device: devvfs_nets::burn::tensor::Device,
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
        let n = run.num_envs;
        Ok(DdqnSelector {
            policy: ddqn.policy(),
            policy_version: ddqn.state().policy_version,
            ddqn,
            rng: Rng::derive(run.seed, 0x0053_454c),
            ep_return: vec![0.0; n],
            recent: VecDeque::new(),
            episodes: 0,
            options: 0,
            task_steps: 0,
            env,
            run,
            obs,
            actions: Vec::with_capacity(n),
            device: devvfs_nets::inference_device(),
        })
    }

    pub fn done(&self) -> bool {
        self.options >= self.run.total_timesteps
    }
    /// Decisions (options) taken.
    pub fn options(&self) -> u64 {
        self.options
    }
    pub fn task_steps(&self) -> u64 {
        self.task_steps
    }
    pub fn episodes(&self) -> u64 {
        self.episodes
    }
    /// Mean (option-discounted) return of the last (up to) 100 finished episodes.
    pub fn mean_recent_return(&self) -> Option<f64> {
        (!self.recent.is_empty()).then(|| self.recent.iter().sum::<f64>() / self.recent.len() as f64)
    }

    /// One decision in every environment; returns the last update's statistics, if one ran.
    fn decide(&mut self) -> Result<Option<DdqnStats>> {
        let (n, d, na) = (self.env.num_envs(), self.env.obs_dim(), self.ddqn.n_actions());
        let eps = self.ddqn.acting_epsilon();
        if eps >= 1.0 {
            self.actions.clear();
            for _ in 0..n {
                let _ = self.rng.uniform();
                self.actions.push(self.rng.below(na) as u32);
            }
        } else {
            if self.policy_version != self.ddqn.state().policy_version {
                self.policy = self.ddqn.policy();
                self.policy_version = self.ddqn.state().policy_version;
            }
            let q = q_values(&self.policy, &self.obs, &self.device)?;
            epsilon_greedy(&q, na, eps, &mut self.rng, &mut self.actions);
        }
        self.env.step(BatchActions::Discrete(&self.actions))?;
        self.options += n as u64;
        let mut last = None;
        for i in 0..n {
            let (rew, term, trunc) = (self.env.rewards()[i], self.env.terminated()[i], self.env.truncated()[i]);
            let tau = option_tau(self.env.env(i));
            self.task_steps += tau as u64;
            let done = term || trunc;
            let next = if done { &self.env.final_obs()[i * d..(i + 1) * d] } else { &self.env.obs()[i * d..(i + 1) * d] };
            let t = Transition { obs: &self.obs[i * d..(i + 1) * d], action: self.actions[i], reward: rew as f32, next_obs: next, terminated: term, tau };
            if self.ddqn.observe(&t)? {
                last = Some(self.ddqn.update()?);
            }
            self.ep_return[i] += rew;
            if done {
                self.episodes += 1;
                self.recent.push_back(self.ep_return[i]);
                if self.recent.len() > 100 {
                    self.recent.pop_front();
                }
                self.ep_return[i] = 0.0;
            }
        }
        self.obs.copy_from_slice(self.env.obs());
        Ok(last)
    }

    /// Decides until an update has run (or the budget is spent). `steps` counts decisions.
    pub fn step(&mut self) -> Result<DdqnProgress> {
        let mut stats = None;
        while stats.is_none() && !self.done() {
            stats = self.decide()?;
        }
        Ok(DdqnProgress {
            update: self.ddqn.state().updates,
            steps: self.options,
            episodes: self.episodes,
            mean_return: self.mean_recent_return(),
            epsilon: self.ddqn.epsilon(),
            stats: stats.unwrap_or_default(),
        })
    }

    /// Trains until `total_timesteps` decisions, reporting every `report_every` updates.
    pub fn run(&mut self, report_every: u64, mut report: impl FnMut(&DdqnProgress)) -> Result<()> {
        while !self.done() {
            let p = self.step()?;
            if report_every > 0 && (p.update % report_every == 0 || self.done()) {
                tracing::info!(update = p.update, options = p.steps, task_steps = self.task_steps, mean_return = ?p.mean_return, epsilon = p.epsilon, "ddqn selector progress");
                report(&p);
            }
        }
        Ok(())
    }

    /// The selector's networks and state (a DDQN checkpoint; with `include_replay` the buffer).
    pub fn checkpoint(&self, include_replay: bool) -> Result<Checkpoint> {
        let runner = serde_json::json!({ "run": self.run, "selector": "ddqn", "options": self.options, "task_steps": self.task_steps });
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

    #[test]
    fn presets_follow_the_tables() {
        for d in [Domain::LunarLander, Domain::BipedalWalker, Domain::Humanoid] {
            d.ddqn().validate().unwrap();
            d.ppo().validate().unwrap();
            d.options(d.default_t_option()).validate().unwrap();
            assert!(d.t_options().contains(&d.default_t_option()));
            assert_eq!(d.ddqn().gamma, d.options(1).gamma);
            assert_eq!(d.ppo().gamma, d.options(1).gamma);
        }
        assert_eq!(Domain::LunarLander.ddqn().updates_per_option, 2);
        assert_eq!(Domain::Humanoid.ddqn().updates_per_option, 1);
        assert_eq!(Domain::LunarLander.ppo().rollout_length, 128);
    }
}
