//! devvfs actor runtime: the actor role. [`run_actor`] registers with a learner over any
//! [`ActorCarrier`], takes its run config and the newest weights, steps its batch of
//! environments with local inference (the very [`Collector`] of the in-process runner), and
//! hands each rollout back; it re-registers when the learner forgets it and retries with
//! exponential backoff while the learner cannot be reached.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use devvfs_envs::registry;
use devvfs_sampling::{Collector, RunConfig};
use devvfs_core::Rollout;
use devvfs_sampling::SamplingError;
use devvfs_nets::{param_infos, set_param_values, ActorCritic, NetsError, RunningMeanStd};
use devvfs_transport::{ActorCarrier, Delivery, RejectKind, TransportError, WeightsReply};

mod ddqn;
mod skills;

/// How an actor behaves towards its learner.
#[derive(Clone, Debug)]
pub struct ActorOptions {
    /// Name for the learner's logs.
    pub name: String,
    /// First retry delay; doubles up to `max_backoff`.
    pub initial_backoff: Duration,
    pub max_backoff: Duration,
    /// Stop with an error after failing to reach the learner for this long without a break.
    pub give_up_after: Duration,
    /// Stop after delivering this many rollouts (tests); `None`: until the run ends.
    pub max_rollouts: Option<u64>,
    /// Where run artifacts (a selector's skill checkpoints) are cached, `<dir>/<sha256>/<file>`.
    pub cache_dir: PathBuf,
}

/// The default artifact cache: `$XDG_CACHE_HOME/devvfs`, else `$HOME/.cache/devvfs`, else
/// `/tmp/devvfs-cache`.
pub fn default_cache_dir() -> PathBuf {
    let var = |k: &str| std::env::var_os(k).map(PathBuf::from).filter(|p| p.is_absolute());
    match (var("XDG_CACHE_HOME"), var("HOME")) {
        (Some(x), _) => x.join("devvfs"),
        (None, Some(h)) => h.join(".cache").join("devvfs"),
        (None, None) => PathBuf::from("/tmp/devvfs-cache"),
    }
}

impl Default for ActorOptions {
    fn default() -> Self {
        ActorOptions {
            name: format!("actor-{}", std::process::id()),
            initial_backoff: Duration::from_millis(100),
            max_backoff: Duration::from_secs(5),
            give_up_after: Duration::from_secs(120),
            max_rollouts: None,
            cache_dir: default_cache_dir(),
        }
    }
}

/// Why an actor stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    #[error("could not reach the learner for {waited:?} (last error: {last})")]
    Unreachable { waited: Duration, last: TransportError },
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error(transparent)]
    Sampling(#[from] SamplingError),
    #[error("environment: {0}")]
    Env(#[from] devvfs_envs::EnvError),
    #[error(transparent)]
    Nets(#[from] NetsError),
    #[error("the learner's weights do not fit its own network config: {0}")]
    WeightsMismatch(String),
    #[error("the learner rejected this actor's rollout: {0}")]
    Rejected(devvfs_transport::Rejection),
}

/// What an actor did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ActorSummary {
    pub delivered: u64,
    pub stale: u64,
    pub registrations: u64,
    /// True when the learner ended the run; false when stopped otherwise.
    pub finished: bool,
}

struct Backoff {
    initial: Duration,
    max: Duration,
    give_up_after: Duration,
    delay: Duration,
    failing_since: Option<Instant>,
    jitter: u64,
}

impl Backoff {
    fn new(o: &ActorOptions) -> Self {
        Backoff {
            initial: o.initial_backoff,
            max: o.max_backoff,
            give_up_after: o.give_up_after,
            delay: o.initial_backoff,
            failing_since: None,
            jitter: std::process::id() as u64 | 1,
        }
    }
    fn reset(&mut self) {
        self.delay = self.initial;
        self.failing_since = None;
    }
    /// Sleeps before the next try, or gives up.
    fn wait(&mut self, err: TransportError, stop: &AtomicBool) -> Result<(), ActorError> {
        let since = *self.failing_since.get_or_insert_with(Instant::now);
        if since.elapsed() > self.give_up_after {
            return Err(ActorError::Unreachable { waited: since.elapsed(), last: err });
        }
        self.jitter = self.jitter.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let frac = 0.5 + (self.jitter >> 11) as f64 / (1u64 << 53) as f64 * 0.5;
        let d = self.delay.mul_f64(frac);
        tracing::warn!(error = %err, retry_in_ms = d.as_millis() as u64, "learner unreachable");
        let end = Instant::now() + d;
        while Instant::now() < end && !stop.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(20));
        }
        self.delay = (self.delay * 2).min(self.max);
        Ok(())
    }
}

/// Undiscounted returns of the episodes that end, across rollouts.
struct EpisodeTracker {
    running: Vec<f64>,
}

impl EpisodeTracker {
    fn finished_in(&mut self, r: &Rollout) -> Vec<f64> {
        let n = r.num_envs;
        let mut out = Vec::new();
        for t in 0..r.num_steps {
            for i in 0..n {
                let k = t * n + i;
                self.running[i] += r.rewards[k] as f64;
                if r.terminated[k] || r.truncated[k] {
                    out.push(self.running[i]);
                    self.running[i] = 0.0;
                }
            }
        }
        out
    }
}

/// Runs the actor until the learner ends the run, `stop` is set, `max_rollouts` were
/// delivered, or the learner stays unreachable for `give_up_after`.
pub fn run_actor<C: ActorCarrier>(carrier: &mut C, opts: &ActorOptions, stop: &AtomicBool) -> Result<ActorSummary, ActorError> {
    let mut summary = ActorSummary::default();
    let mut backoff = Backoff::new(opts);
    let device = devvfs_nets::inference_device();
    'register: loop {
        if stop.load(Ordering::SeqCst) {
            return Ok(summary);
        }
        let a = match carrier.register(&opts.name) {
            Ok(a) => a,
            Err(e) if e.is_retryable() => {
                backoff.wait(e, stop)?;
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        backoff.reset();
        summary.registrations += 1;
        // Everything this registration does is logged under its run and actor id.
        let span = tracing::info_span!("actor", run = %a.run_id, actor = a.actor_id);
        let _registration = span.enter();
        tracing::info!(env = %a.env_id, num_envs = a.num_envs, seed = a.seed, version = a.policy_version, "registered");
        if let Some(o) = a.off_policy.clone() {
            match ddqn::run_off_policy(carrier, &a, &o, opts, stop, &mut summary, &mut backoff)? {
                ddqn::OffPolicyEnd::Finished => {
                    summary.finished = true;
                    tracing::info!(delivered = summary.delivered, "the run is over");
                    return Ok(summary);
                }
                ddqn::OffPolicyEnd::Stopped => return Ok(summary),
                ddqn::OffPolicyEnd::Reregister => continue 'register,
            }
        }
        let (env_id, kwargs) = (a.env_id.clone(), a.env_kwargs()?);
        let run = RunConfig { num_envs: a.num_envs, seed: a.seed, ..RunConfig::default() };
        let mut collector = Collector::new(|| registry::make_with(&env_id, &kwargs), run, 0.99)?;
        let mut model = ActorCritic::new(&a.net, 0, &device)?;
        let infos = param_infos(&model);
        let mut tracker = EpisodeTracker { running: vec![0.0; a.num_envs] };
        let mut min_version = a.policy_version;
        loop {
            if stop.load(Ordering::SeqCst) || opts.max_rollouts.is_some_and(|m| summary.delivered >= m) {
                return Ok(summary);
            }
            if !carrier.known() {
                tracing::warn!(actor = a.actor_id, "the learner forgot this actor; registering again");
                continue 'register;
            }
            let policy = match carrier.weights(min_version) {
                Ok(WeightsReply::Policy(p)) => {
                    backoff.reset();
                    p
                }
                Ok(WeightsReply::NotYet) => {
                    backoff.reset();
                    continue;
                }
                Ok(WeightsReply::Finished) => {
                    summary.finished = true;
                    tracing::info!(delivered = summary.delivered, "the run is over");
                    return Ok(summary);
                }
                Err(TransportError::UnknownActor) => continue 'register,
                Err(e) if e.is_retryable() => {
                    backoff.wait(e, stop)?;
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            // The network's parameters, then (a run with observation normalisation) the
            // learner's published normaliser, which this rollout acts under.
            if policy.infos.len() < infos.len() || policy.infos[..infos.len()] != infos[..] {
                return Err(ActorError::WeightsMismatch(format!("{} parameters received, the network has {}", policy.infos.len(), infos.len())));
            }
            let norm = RunningMeanStd::split_published(&policy.infos, &policy.params, infos.len()).map_err(|e| ActorError::WeightsMismatch(e.to_string()))?;
            collector.act_with_published_norm(norm);
            model = set_param_values(model, &policy.params[..infos.len()], &device)?;
            let rollout_span = tracing::info_span!("rollout", version = policy.version);
            let _rollout = rollout_span.enter();
            let rollout = collector.collect(&model, a.rollout_length, policy.version)?;
            let returns = tracker.finished_in(&rollout);
            match carrier.deliver(&rollout, &returns) {
                Ok(Delivery::Accepted { .. }) => {
                    summary.delivered += 1;
                    min_version = policy.version + 1;
                }
                Ok(Delivery::Rejected { rejection, current_version }) => match rejection.kind {
                    RejectKind::StaleVersion => {
                        summary.stale += 1;
                        min_version = current_version.max(policy.version + 1);
                    }
                    RejectKind::Duplicate => min_version = policy.version + 1,
                    RejectKind::UnknownActor | RejectKind::UnknownRun => continue 'register,
                    _ => return Err(ActorError::Rejected(rejection)),
                },
                Err(TransportError::UnknownActor) => continue 'register,
                Err(e) if e.is_retryable() => backoff.wait(e, stop)?,
                Err(e) => return Err(e.into()),
            }
        }
    }
}
