//! The actor's off-policy loop (DDQN): steps its environments epsilon-greedily with the newest
//! published Q-network and delivers the transitions through the carrier, while the learner
//! trains on its own schedule; a full ingestion queue at the learner makes delivery wait.
//! In a selector run (the assignment's `selector_json`) the environments are option
//! environments over the task env and the skills (their checkpoints fetched from the learner
//! as run artifacts into the local cache first), built as `devvfs-train-selector` builds them:
//! each transition is one option, with its tau and discounted option reward; episode returns
//! are the option-discounted sums (as `DdqnSelector` reports them).

use std::sync::atomic::{AtomicBool, Ordering};

use devvfs_envs::{registry, BatchActions, Env, VecEnv};
use devvfs_sampling::options::option_tau;
use devvfs_sampling::SelectorSpec;
use devvfs_sampling::{act_epsilon_greedy, step_transition};
use devvfs_sampling::SamplingError;
use devvfs_nets::{param_infos, set_param_values, ActionSpec, Net, Rng};
use devvfs_transport::{ActorCarrier, ArtifactCache, Assignment, OffPolicyAssignment, RejectKind, TransitionBatch, TransportError, WeightsReply};

use crate::{ActorError, ActorOptions, ActorSummary, Backoff};

/// How the off-policy loop ended.
pub(crate) enum OffPolicyEnd {
    /// The learner ended the run.
    Finished,
    /// `stop` was set or `max_rollouts` deliveries were made.
    Stopped,
    /// The learner forgot this actor: register again.
    Reregister,
}

/// Acts for an off-policy assignment until the run ends, `stop`, or the learner forgets us.
pub(crate) fn run_off_policy<C: ActorCarrier>(
    carrier: &mut C,
    a: &Assignment,
    o: &OffPolicyAssignment,
    opts: &ActorOptions,
    stop: &AtomicBool,
    summary: &mut ActorSummary,
    backoff: &mut Backoff,
) -> Result<OffPolicyEnd, ActorError> {
    let device = devvfs_nets::inference_device();
    let n_actions = match a.net.action {
        ActionSpec::Discrete { n } => n,
        ref other => return Err(ActorError::WeightsMismatch(format!("an off-policy run needs discrete actions, the learner says {other:?}"))),
    };
    let env_id = a.env_id.clone();
    let selector = if o.selector_json.is_empty() {
        None
    } else {
        let mut spec = SelectorSpec::from_json(&o.selector_json)?;
        let cache = ArtifactCache::new(&opts.cache_dir);
        loop {
            match crate::skills::materialise_skills(carrier, &a.artifacts, &mut spec, &cache) {
                Ok(()) => break,
                Err(e) => {
                    if let Some(end) = after_failure(e, backoff, stop)? {
                        return Ok(end);
                    }
                }
            }
        }
        backoff.reset();
        Some(spec.maker(&env_id)?)
    };
    let mut env = match selector {
        None => {
            let kwargs = a.env_kwargs()?;
            VecEnv::from_fn(a.num_envs, || registry::make_with(&env_id, &kwargs))
        }
        Some(mut make) => VecEnv::from_fn(a.num_envs, || Ok(Box::new(make()?) as Box<dyn Env>)),
    }
    .map_err(SamplingError::from)?;
    let options = !o.selector_json.is_empty();
    if env.obs_dim() != o.q_net.input_dim || o.q_net.output_dim != n_actions {
        return Err(ActorError::WeightsMismatch(format!(
            "Q-network {} -> {}, the environment has {} observations and {n_actions} actions",
            o.q_net.input_dim,
            o.q_net.output_dim,
            env.obs_dim()
        )));
    }
    let mut obs = env.reset(Some(a.seed)).map_err(SamplingError::from)?.to_vec();
    let mut q = Net::new(&o.q_net, &mut Rng::derive(a.seed, 0x0051_444e), &device)?;
    let infos = param_infos(&q);
    let mut rng = Rng::derive(a.seed, 0x0045_514e);
    let n = env.num_envs();
    let mut epsilon = o.epsilon;
    let mut version: Option<u64> = None;
    let mut want = a.policy_version;
    let mut actions = Vec::with_capacity(n);
    let mut batch = TransitionBatch::new(env.obs_dim(), 0);
    let mut running = vec![0.0f64; n];
    loop {
        if stop.load(Ordering::SeqCst) || opts.max_rollouts.is_some_and(|m| summary.delivered >= m) {
            return Ok(OffPolicyEnd::Stopped);
        }
        if !carrier.known() {
            tracing::warn!(actor = a.actor_id, "the learner forgot this actor; registering again");
            return Ok(OffPolicyEnd::Reregister);
        }
        if version.is_none_or(|v| v < want) {
            match carrier.weights(want) {
                Ok(WeightsReply::Policy(p)) => {
                    backoff.reset();
                    if p.infos != infos {
                        return Err(ActorError::WeightsMismatch(format!("{} parameters received, the Q-network has {}", p.infos.len(), infos.len())));
                    }
                    q = set_param_values(q, &p.params, &device)?;
                    version = Some(p.version);
                }
                Ok(WeightsReply::NotYet) => {
                    backoff.reset();
                    if version.is_none() {
                        continue;
                    }
                }
                Ok(WeightsReply::Finished) => return Ok(OffPolicyEnd::Finished),
                Err(e) => match after_failure(e, backoff, stop)? {
                    Some(end) => return Ok(end),
                    None => continue,
                },
            }
        }
        let Some(v) = version else { continue };
        batch.clear(v);
        for _ in 0..o.push_steps {
            act_epsilon_greedy(&q, &obs, n_actions, epsilon, &mut rng, &device, &mut actions)?;
            env.step(BatchActions::Discrete(&actions)).map_err(SamplingError::from)?;
            for i in 0..n {
                let mut t = step_transition(&env, &obs, &actions, i);
                if options {
                    t.tau = option_tau(env.env(i));
                }
                batch.push(&t, env.truncated()[i]);
                running[i] += env.rewards()[i];
                if env.terminated()[i] || env.truncated()[i] {
                    batch.episode_returns.push(running[i]);
                    running[i] = 0.0;
                }
            }
            obs.copy_from_slice(env.obs());
        }
        // The same batch until the learner takes it (or refuses it for good).
        loop {
            match carrier.deliver_transitions(&batch) {
                Ok(ack) => {
                    backoff.reset();
                    if ack.finished {
                        return Ok(OffPolicyEnd::Finished);
                    }
                    if ack.epsilon.is_finite() {
                        epsilon = ack.epsilon.clamp(0.0, 1.0);
                    }
                    want = ack.current_version.max(want);
                    match ack.result {
                        Ok(()) => summary.delivered += 1,
                        Err(r) => match r.kind {
                            RejectKind::StaleVersion => summary.stale += 1,
                            RejectKind::UnknownActor | RejectKind::UnknownRun => return Ok(OffPolicyEnd::Reregister),
                            _ => return Err(ActorError::Rejected(r)),
                        },
                    }
                    break;
                }
                Err(e) => {
                    if let Some(end) = after_failure(e, backoff, stop)? {
                        return Ok(end);
                    }
                }
            }
        }
    }
}

/// What a failed call to the learner means: re-register when it forgot this actor; for an
/// error worth retrying, wait out the backoff, then stop if asked meanwhile (`None`: try
/// again); anything else ends the actor with that error.
fn after_failure(e: TransportError, backoff: &mut Backoff, stop: &AtomicBool) -> Result<Option<OffPolicyEnd>, ActorError> {
    match e {
        TransportError::UnknownActor => Ok(Some(OffPolicyEnd::Reregister)),
        e if e.is_retryable() => {
            backoff.wait(e, stop)?;
            Ok(stop.load(Ordering::SeqCst).then_some(OffPolicyEnd::Stopped))
        }
        e => Err(e.into()),
    }
}
