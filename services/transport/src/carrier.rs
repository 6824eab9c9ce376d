//! The actor's side of the one carrier interface, and the in-process carrier (a direct handle
//! on the learner's hub, for tests and single-process jobs).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use devvfs_core::Rollout;
use devvfs_core::ActorCriticConfig;

use crate::artifacts::{verify, ArtifactInfo};
use crate::codec::PolicySnapshot;
use crate::error::{Rejection, TransportError};
use crate::hub::LearnerHub;
use crate::transitions::{OffPolicyAssignment};
use devvfs_core::TransitionBatch;

/// What an actor needs to act for a run (the learner's answer to `register`).
#[derive(Clone, Debug, PartialEq)]
pub struct Assignment {
    pub run_id: String,
    pub actor_id: u64,
    pub env_id: String,
    /// The environment's keyword arguments as a JSON object; empty: the entry's defaults.
    pub env_config_json: String,
    pub num_envs: usize,
    pub rollout_length: usize,
    pub seed: u64,
    pub net: ActorCriticConfig,
    pub max_chunk_bytes: usize,
    pub heartbeat_interval: Duration,
    pub policy_version: u64,
    /// Set for off-policy runs (DDQN): act epsilon-greedily with a Q-network and deliver
    /// transitions ([`ActorCarrier::deliver_transitions`]); `net` then only describes the spaces.
    pub off_policy: Option<OffPolicyAssignment>,
    /// The files the learner serves for this run ([`ActorCarrier::artifact`]).
    pub artifacts: Vec<ArtifactInfo>,
}

impl Assignment {
    /// The environment's keyword arguments for `registry::make_with` (`null`: its defaults).
    pub fn env_kwargs(&self) -> Result<serde_json::Value, TransportError> {
        if self.env_config_json.is_empty() {
            return Ok(serde_json::Value::Null);
        }
        serde_json::from_str(&self.env_config_json).map_err(|e| TransportError::Protocol(format!("env_config_json: {e}")))
    }
}

/// The learner's answer to delivered transitions.
#[derive(Clone, Debug, PartialEq)]
pub struct TransitionAck {
    /// `Err` when the learner refused the batch (counted there).
    pub result: Result<(), Rejection>,
    /// The newest published Q-network version.
    pub current_version: u64,
    /// The epsilon to act with from now on.
    pub epsilon: f64,
    /// The run is over: stop.
    pub finished: bool,
}

/// The answer to a request for weights.
#[derive(Clone, Debug)]
pub enum WeightsReply {
    Policy(Arc<PolicySnapshot>),
    /// No policy of the asked version yet; ask again.
    NotYet,
    /// The run is over: stop.
    Finished,
}

/// What became of a delivered rollout.
#[derive(Clone, Debug, PartialEq)]
pub enum Delivery {
    Accepted { current_version: u64 },
    Rejected { rejection: Rejection, current_version: u64 },
}

/// How an actor talks to its learner, whatever carries the bytes. Calls block.
pub trait ActorCarrier {
    /// Joins the run; starts heartbeats. Registering again replaces the old registration.
    fn register(&mut self, name: &str) -> Result<Assignment, TransportError>;
    /// A policy of at least `min_version`, waiting a bounded time for it.
    fn weights(&mut self, min_version: u64) -> Result<WeightsReply, TransportError>;
    /// Hands over one rollout with the returns of the episodes that ended in it.
    fn deliver(&mut self, rollout: &Rollout, episode_returns: &[f64]) -> Result<Delivery, TransportError>;
    /// False once the learner said (by heartbeat) that it no longer knows this actor.
    fn known(&self) -> bool;
    /// Off-policy runs: hands over transitions (waits while the learner's ingestion queue is
    /// full). Carriers without support answer [`TransportError::Refused`].
    fn deliver_transitions(&mut self, _batch: &TransitionBatch) -> Result<TransitionAck, TransportError> {
        Err(TransportError::Refused("transitions are unsupported by this carrier".into()))
    }
    /// The bytes of an artifact of the assignment's manifest, verified against `info` (size
    /// and SHA-256). Carriers without support answer [`TransportError::Refused`].
    fn artifact(&mut self, info: &ArtifactInfo) -> Result<Vec<u8>, TransportError> {
        Err(TransportError::Refused(format!("artifact {:?}: artifacts are unsupported by this carrier", info.name)))
    }
}

/// How long a weights request waits for a new policy before answering `NotYet`.
pub const LONG_POLL: Duration = Duration::from_secs(5);

/// The in-process carrier: calls the hub directly; a thread sends heartbeats.
pub struct InProcCarrier {
    hub: Arc<LearnerHub>,
    actor_id: Option<u64>,
    known: Arc<AtomicBool>,
    beat: Option<(Arc<AtomicBool>, JoinHandle<()>)>,
}

impl InProcCarrier {
    pub fn new(hub: Arc<LearnerHub>) -> Self {
        InProcCarrier { hub, actor_id: None, known: Arc::new(AtomicBool::new(false)), beat: None }
    }

    fn stop_beat(&mut self) {
        if let Some((stop, h)) = self.beat.take() {
            stop.store(true, Ordering::SeqCst);
            let _ = h.join();
        }
    }
}

impl Drop for InProcCarrier {
    fn drop(&mut self) {
        self.stop_beat();
    }
}

impl ActorCarrier for InProcCarrier {
    fn register(&mut self, name: &str) -> Result<Assignment, TransportError> {
        self.stop_beat();
        let a = self.hub.register("", name, devvfs_proto::PROTOCOL_VERSION)?;
        self.actor_id = Some(a.actor_id);
        self.known.store(true, Ordering::SeqCst);
        let (hub, id, known, stop) = (self.hub.clone(), a.actor_id, self.known.clone(), Arc::new(AtomicBool::new(false)));
        let interval = a.heartbeat_interval;
        let stop2 = stop.clone();
        let h = std::thread::spawn(move || {
            while !stop2.load(Ordering::SeqCst) {
                if !hub.touch(id) {
                    known.store(false, Ordering::SeqCst);
                }
                let mut slept = Duration::ZERO;
                while slept < interval && !stop2.load(Ordering::SeqCst) {
                    std::thread::sleep(Duration::from_millis(10));
                    slept += Duration::from_millis(10);
                }
            }
        });
        self.beat = Some((stop, h));
        Ok(a)
    }

    fn weights(&mut self, min_version: u64) -> Result<WeightsReply, TransportError> {
        let id = self.actor_id.ok_or(TransportError::NotRegistered)?;
        if !self.hub.touch(id) {
            return Err(TransportError::UnknownActor);
        }
        Ok(match self.hub.wait_policy(min_version, LONG_POLL) {
            Err(()) => {
                self.hub.mark_told(id);
                WeightsReply::Finished
            }
            Ok(None) => WeightsReply::NotYet,
            Ok(Some(p)) => WeightsReply::Policy(p),
        })
    }

    fn deliver(&mut self, rollout: &Rollout, episode_returns: &[f64]) -> Result<Delivery, TransportError> {
        let id = self.actor_id.ok_or(TransportError::NotRegistered)?;
        let run = self.hub.config().run_id.clone();
        Ok(match self.hub.accept(&run, id, rollout.clone(), episode_returns.to_vec()) {
            Ok(v) => Delivery::Accepted { current_version: v },
            Err(rejection) => Delivery::Rejected { rejection, current_version: self.hub.policy().0.version },
        })
    }

    fn known(&self) -> bool {
        self.known.load(Ordering::SeqCst)
    }

    fn deliver_transitions(&mut self, batch: &TransitionBatch) -> Result<TransitionAck, TransportError> {
        let id = self.actor_id.ok_or(TransportError::NotRegistered)?;
        let run = self.hub.config().run_id.clone();
        self.hub.accept_transitions(&run, id, batch.clone())
    }

    fn artifact(&mut self, info: &ArtifactInfo) -> Result<Vec<u8>, TransportError> {
        let id = self.actor_id.ok_or(TransportError::NotRegistered)?;
        let a = self.hub.artifact(&self.hub.config().run_id, id, &info.name)?;
        verify(info, &a.data)?;
        Ok(a.data.to_vec())
    }
}
