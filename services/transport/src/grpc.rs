//! The gRPC carrier: the learner's tonic service over a [`LearnerHub`] ([`serve`]) and the
//! actor's blocking client ([`GrpcCarrier`], which owns a small tokio runtime that also sends
//! heartbeats while the actor computes).

use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use devvfs_core::Rollout;
use devvfs_proto::v1::learner_client::LearnerClient;
use devvfs_proto::v1::learner_server::{Learner, LearnerServer};
pub use devvfs_proto::v1::LearnerStatus;
use devvfs_proto::v1::{
    HeartbeatRequest, HeartbeatResponse, PushAck, RegisterRequest, RejectReason, RunAssignment, StatusRequest, TrajectoryChunk, WeightsChunk,
    WeightsRequest,
};
use tokio_stream::Stream;
use tonic::{Request, Response, Status, Streaming};

use crate::auth::{AuthChannel, AuthConfig, ClientAuth};
use crate::carrier::{ActorCarrier, Assignment, Delivery, WeightsReply, LONG_POLL};
use crate::codec::{rollout_to_chunks, ChunkAssembler, ChunkHeader, WeightsAssembler};
use crate::error::{RejectKind, Rejection, TransportError};
use crate::hub::LearnerHub;
use crate::carrier::TransitionAck;
use crate::transitions::{chunk_to_transitions, transitions_to_chunks, OffPolicyAssignment};
use devvfs_core::TransitionBatch;
use devvfs_proto::v1::{Algorithm, ArtifactChunk, ArtifactRequest, TransitionChunk};
use crate::artifacts::{ArtifactAssembler, ArtifactInfo};

/// Most concurrent requests one connection may have in flight at the learner.
const CONCURRENCY_PER_CONNECTION: usize = 16;

struct Service {
    hub: Arc<LearnerHub>,
    /// True once the server shuts down: open `Attach` streams end, so the graceful shutdown
    /// does not wait on them.
    closing: tokio::sync::watch::Receiver<bool>,
}

type WeightsStream = Pin<Box<dyn Stream<Item = Result<WeightsChunk, Status>> + Send>>;
type AttachStream = Pin<Box<dyn Stream<Item = Result<HeartbeatResponse, Status>> + Send>>;
type ArtifactStream = Pin<Box<dyn Stream<Item = Result<ArtifactChunk, Status>> + Send>>;

fn refuse(e: TransportError) -> Status {
    match e {
        TransportError::Refused(m) => Status::failed_precondition(m),
        TransportError::Unavailable(m) => Status::resource_exhausted(m),
        other => Status::internal(other.to_string()),
    }
}

fn beat_answer(b: crate::hub::Beat) -> HeartbeatResponse {
    HeartbeatResponse { policy_version: b.policy_version, known: b.known, finished: b.finished }
}

#[tonic::async_trait]
impl Learner for Service {
    async fn register(&self, req: Request<RegisterRequest>) -> Result<Response<RunAssignment>, Status> {
        let r = req.into_inner();
        let a = self.hub.register(&r.run_id, &r.actor_name, r.protocol_version).map_err(refuse)?;
        let net_config_json = serde_json::to_string(&a.net).map_err(|e| Status::internal(e.to_string()))?;
        Ok(Response::new(RunAssignment {
            run_id: a.run_id,
            actor_id: a.actor_id,
            env_id: a.env_id,
            env_config_json: a.env_config_json,
            num_envs: a.num_envs as u32,
            rollout_length: a.rollout_length as u32,
            seed: a.seed,
            net_config_json,
            max_chunk_bytes: a.max_chunk_bytes as u64,
            heartbeat_interval_ms: a.heartbeat_interval.as_millis().min(u32::MAX as u128) as u32,
            policy_version: a.policy_version,
            shm_service: self.hub.shm_offer().map(|o| o.0).unwrap_or_default(),
            host_id: self.hub.shm_offer().map(|o| o.1).unwrap_or_default(),
            algorithm: if a.off_policy.is_some() { Algorithm::Ddqn as i32 } else { Algorithm::Ppo as i32 },
            q_net_config_json: match &a.off_policy {
                Some(o) => serde_json::to_string(&o.q_net).map_err(|e| Status::internal(e.to_string()))?,
                None => String::new(),
            },
            acting_epsilon: a.off_policy.as_ref().map_or(0.0, |o| o.epsilon),
            push_steps: a.off_policy.as_ref().map_or(0, |o| o.push_steps.min(u32::MAX as usize) as u32),
            max_policy_lag: a.off_policy.as_ref().map_or(0, |o| o.max_policy_lag),
            selector_json: a.off_policy.as_ref().map_or(String::new(), |o| o.selector_json.clone()),
            artifacts: a.artifacts.iter().map(|i| devvfs_proto::v1::ArtifactInfo { name: i.name.clone(), sha256: i.sha256.clone(), size: i.size }).collect(),
            ..Default::default()
        }))
    }

    type GetWeightsStream = WeightsStream;

    async fn get_weights(&self, req: Request<WeightsRequest>) -> Result<Response<WeightsStream>, Status> {
        let r = req.into_inner();
        if r.run_id != self.hub.config().run_id || !self.hub.touch(r.actor_id) {
            return Err(Status::not_found(format!("actor {} of run {:?} is not registered", r.actor_id, r.run_id)));
        }
        let mut rx = self.hub.subscribe();
        let deadline = tokio::time::Instant::now() + LONG_POLL;
        loop {
            let (version, finished) = *rx.borrow_and_update();
            if finished {
                self.hub.mark_told(r.actor_id);
                let done = WeightsChunk { run_id: r.run_id.clone(), policy_version: version, num_chunks: 1, finished: true, ..Default::default() };
                return Ok(Response::new(Box::pin(tokio_stream::iter([Ok(done)]))));
            }
            if version >= r.min_version {
                let (policy, chunks) = self.hub.policy();
                if policy.version >= r.min_version {
                    let items: Vec<Result<WeightsChunk, Status>> = chunks.iter().cloned().map(Ok).collect();
                    return Ok(Response::new(Box::pin(tokio_stream::iter(items))));
                }
            }
            match tokio::time::timeout_at(deadline, rx.changed()).await {
                Ok(Ok(())) => continue,
                Ok(Err(_)) => return Err(Status::unavailable("the learner is shutting down")),
                // Nothing new: an empty stream means "ask again".
                Err(_) => return Ok(Response::new(Box::pin(tokio_stream::iter(Vec::new())))),
            }
        }
    }

    async fn push_rollout(&self, req: Request<Streaming<TrajectoryChunk>>) -> Result<Response<PushAck>, Status> {
        let mut stream = req.into_inner();
        let hub = &self.hub;
        let mut asm = ChunkAssembler::new(hub.config().spec());
        let ack = |result: Result<u64, Rejection>| {
            let current_version = hub.policy().0.version;
            match result {
                Ok(_) => PushAck { accepted: true, reason: RejectReason::Unspecified as i32, detail: String::new(), current_version, ..Default::default() },
                Err(r) => PushAck { accepted: false, reason: r.kind.to_proto() as i32, detail: r.detail, current_version, ..Default::default() },
            }
        };
        // Counted in the status while it runs; holds the actor's assembly slot once opened.
        let mut push = hub.push_started();
        let span = tracing::info_span!("push", actor = tracing::field::Empty, name = tracing::field::Empty, version = tracing::field::Empty);
        let mut first = true;
        loop {
            let chunk = match stream.message().await {
                Ok(Some(c)) => c,
                Ok(None) => {
                    let r = asm.finish().err().unwrap_or_else(|| Rejection::new(RejectKind::Incomplete, "empty stream"));
                    return Ok(Response::new(ack(Err(span.in_scope(|| hub.record_rejection(r))))));
                }
                // The actor went away mid-rollout: its partial rollout is dropped here.
                Err(s) => {
                    span.in_scope(|| tracing::warn!(status = %s, "a rollout stream broke off; dropping the partial rollout"));
                    return Err(s);
                }
            };
            hub.note_bytes(prost::Message::encoded_len(&chunk));
            if first {
                first = false;
                span.record("actor", chunk.actor_id).record("version", chunk.policy_version);
                span.record("name", hub.actor_name(chunk.actor_id).as_deref().unwrap_or("?"));
                if let Err(r) = span.in_scope(|| push.open_stream(&chunk.run_id, chunk.actor_id, chunk.policy_version)) {
                    return Ok(Response::new(ack(Err(r))));
                }
            }
            match asm.push(chunk) {
                Err(r) => return Ok(Response::new(ack(Err(span.in_scope(|| hub.record_rejection(r)))))),
                Ok(None) => {}
                Ok(Some((rollout, returns))) => {
                    let Some((run, actor, _)) = asm.identity() else {
                        return Err(Status::internal("assembled rollout without identity"));
                    };
                    let (run, actor) = (run.to_string(), actor);
                    let result = span.in_scope(|| hub.accept_via(crate::hub::Via::Grpc, &run, actor, rollout, returns));
                    return Ok(Response::new(ack(result)));
                }
            }
        }
    }

    async fn push_transitions(&self, req: Request<Streaming<TransitionChunk>>) -> Result<Response<PushAck>, Status> {
        let Some(o) = self.hub.off_policy() else {
            return Err(Status::failed_precondition("this learner's run takes rollouts, not transitions"));
        };
        let spec = o.spec.clone();
        let epsilon = o.epsilon();
        let mut stream = req.into_inner();
        let hub = &self.hub;
        let refused = |r: Rejection| {
            let r = hub.record_rejection(r);
            PushAck { accepted: false, reason: r.kind.to_proto() as i32, detail: r.detail, current_version: hub.policy().0.version, acting_epsilon: epsilon, ..Default::default() }
        };
        let mut last: Option<TransitionAck> = None;
        loop {
            let c = match stream.message().await {
                Ok(Some(c)) => c,
                Ok(None) => break,
                Err(s) => {
                    tracing::warn!(status = %s, "a transition stream broke off");
                    return Err(s);
                }
            };
            if let Err(r) = hub.precheck_transitions(&c.run_id, c.actor_id, c.policy_version) {
                let current_version = hub.policy().0.version;
                return Ok(Response::new(PushAck { accepted: false, reason: r.kind.to_proto() as i32, detail: r.detail, current_version, acting_epsilon: epsilon, ..Default::default() }));
            }
            let batch = match chunk_to_transitions(&spec, &c) {
                Ok(b) => b,
                Err(r) => return Ok(Response::new(refused(r))),
            };
            // A full ingestion queue makes this wait (backpressure), off the async workers.
            let (h, run, actor) = (hub.clone(), c.run_id, c.actor_id);
            let ack = tokio::task::spawn_blocking(move || h.accept_transitions(&run, actor, batch)).await.map_err(|e| Status::internal(e.to_string()))?.map_err(refuse)?;
            let stop = ack.result.is_err() || ack.finished;
            last = Some(ack);
            if stop {
                break;
            }
        }
        let Some(ack) = last else {
            return Ok(Response::new(refused(Rejection::new(RejectKind::Incomplete, "an empty transition stream"))));
        };
        let (accepted, reason, detail) = match ack.result {
            Ok(()) => (true, RejectReason::Unspecified as i32, String::new()),
            Err(r) => (false, r.kind.to_proto() as i32, r.detail),
        };
        Ok(Response::new(PushAck { accepted, reason, detail, current_version: ack.current_version, acting_epsilon: ack.epsilon, run_finished: ack.finished }))
    }

    async fn heartbeat(&self, req: Request<HeartbeatRequest>) -> Result<Response<HeartbeatResponse>, Status> {
        let r = req.into_inner();
        Ok(Response::new(beat_answer(self.hub.heartbeat(&r.run_id, r.actor_id))))
    }

    type AttachStream = AttachStream;

    /// Answers each beat like [`Self::heartbeat`]; when the actor's stream breaks or ends, drops
    /// the actor from the run at once ([`LearnerHub::disconnect`]).
    async fn attach(&self, req: Request<Streaming<HeartbeatRequest>>) -> Result<Response<AttachStream>, Status> {
        let mut beats = req.into_inner();
        let (hub, mut closing) = (self.hub.clone(), self.closing.clone());
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        tokio::spawn(async move {
            let mut attached: Option<u64> = None;
            let why = loop {
                let beat = tokio::select! {
                    b = beats.message() => b,
                    _ = closing.wait_for(|&c| c) => return,
                };
                match beat {
                    Ok(Some(b)) => {
                        let id = *attached.get_or_insert(b.actor_id);
                        if id != b.actor_id {
                            break "a second actor id on one liveness stream";
                        }
                        if tx.send(Ok(beat_answer(hub.heartbeat(&b.run_id, b.actor_id)))).await.is_err() {
                            break "its liveness stream's answers could not be sent";
                        }
                    }
                    Ok(None) => break "it closed its liveness stream",
                    Err(_) => break "its liveness stream broke (process or connection gone)",
                }
            };
            if let Some(id) = attached {
                hub.disconnect(id, why);
            }
        });
        Ok(Response::new(Box::pin(tokio_stream::wrappers::ReceiverStream::new(rx))))
    }

    async fn get_status(&self, _req: Request<StatusRequest>) -> Result<Response<LearnerStatus>, Status> {
        Ok(Response::new(self.hub.status()))
    }

    type GetArtifactStream = ArtifactStream;

    /// One artifact in pieces of at most the run's chunk limit (sharing the hub's buffer).
    async fn get_artifact(&self, req: Request<ArtifactRequest>) -> Result<Response<ArtifactStream>, Status> {
        let r = req.into_inner();
        let a = self.hub.artifact(&r.run_id, r.actor_id, &r.name).map_err(|e| match e {
            TransportError::UnknownActor => Status::not_found(format!("actor {} of run {:?} is not registered", r.actor_id, r.run_id)),
            TransportError::Refused(m) => Status::invalid_argument(m),
            other => Status::internal(other.to_string()),
        })?;
        tracing::debug!(actor = r.actor_id, artifact = %r.name, bytes = a.info.size, "serving an artifact");
        let chunks: Vec<Result<ArtifactChunk, Status>> = a.chunks(self.hub.config().max_chunk_bytes).into_iter().map(Ok).collect();
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks))))
    }
}

/// Serves the learner's gRPC service on `listener` until `shutdown` completes.
/// No credentials: for loopback listeners (see [`serve_with_auth`]).
pub async fn serve(hub: Arc<LearnerHub>, listener: tokio::net::TcpListener, shutdown: impl Future<Output = ()> + Send) -> Result<(), TransportError> {
    serve_with_auth(hub, listener, AuthConfig::None, shutdown).await
}

/// [`serve`], with every call's credentials checked against `auth` (see [`crate::auth`]);
/// a non-loopback listener without credentials is refused.
pub async fn serve_with_auth(
    hub: Arc<LearnerHub>,
    listener: tokio::net::TcpListener,
    auth: AuthConfig,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), TransportError> {
    let server_err = |e: crate::auth::AuthError| TransportError::Server(e.to_string());
    auth.check_bind(&listener.local_addr()?).map_err(server_err)?;
    let limit = hub.config().max_chunk_bytes * 2 + 64 * 1024;
    let (closing_tx, closing) = tokio::sync::watch::channel(false);
    let shutdown = async move {
        shutdown.await;
        let _ = closing_tx.send(true);
    };
    let svc = LearnerServer::new(Service { hub, closing }).max_decoding_message_size(limit).max_encoding_message_size(limit);
    auth.server()
        .map_err(server_err)?
        .concurrency_limit_per_connection(CONCURRENCY_PER_CONNECTION)
        .http2_keepalive_interval(Some(Duration::from_secs(10)))
        .http2_keepalive_timeout(Some(Duration::from_secs(5)))
        .tcp_nodelay(true)
        .add_service(svc)
        .serve_with_incoming_shutdown(tokio_stream::wrappers::TcpListenerStream::new(listener), shutdown)
        .await
        .map_err(|e| TransportError::Server(e.to_string()))
}

/// The actor's gRPC carrier. Blocking calls over an internal runtime; the channel reconnects
/// by itself, and every failure to reach the learner is [`TransportError::Unavailable`].
pub struct GrpcCarrier {
    rt: tokio::runtime::Runtime,
    client: LearnerClient<AuthChannel>,
    assignment: Option<Assignment>,
    known: Arc<AtomicBool>,
    beat: Option<tokio::task::JoinHandle<()>>,
    seq: u64,
    /// The learner's same-host offer from the last assignment: (shm service prefix, host id).
    shm_offer: Option<(String, String)>,
}

/// Most bytes of one message an actor accepts from the learner.
const CLIENT_MAX_MESSAGE: usize = 64 << 20;

impl GrpcCarrier {
    /// A carrier for the learner at `url` (`http://HOST:PORT`); connects on first use.
    pub fn new(url: &str) -> Result<Self, TransportError> {
        Self::with_auth(url, &ClientAuth::None)
    }

    /// A carrier that sends `auth`'s credentials with every call (`https://` URLs for mutual
    /// TLS; see [`crate::auth`]).
    pub fn with_auth(url: &str, auth: &ClientAuth) -> Result<Self, TransportError> {
        let bad = |detail: String| TransportError::BadAddress { url: url.to_string(), detail };
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().thread_name("devvfs-grpc").build()?;
        let endpoint = auth
            .endpoint(url)
            .map_err(|e| bad(e.to_string()))?
            .connect_timeout(Duration::from_secs(2))
            .tcp_nodelay(true)
            .http2_keep_alive_interval(Duration::from_secs(10))
            .keep_alive_timeout(Duration::from_secs(5));
        let channel = {
            let _guard = rt.enter();
            endpoint.connect_lazy()
        };
        let client = LearnerClient::new(auth.wrap(channel)).max_decoding_message_size(CLIENT_MAX_MESSAGE).max_encoding_message_size(CLIENT_MAX_MESSAGE);
        Ok(GrpcCarrier { rt, client, assignment: None, known: Arc::new(AtomicBool::new(false)), beat: None, seq: 0, shm_offer: None })
    }

    /// The learner's same-host shared-memory offer in the last assignment: (service prefix,
    /// host id), if it made one.
    pub fn shm_offer(&self) -> Option<&(String, String)> {
        self.shm_offer.as_ref()
    }

    /// The learner's status (for tools and tests).
    pub fn status(&mut self) -> Result<LearnerStatus, TransportError> {
        let mut client = self.client.clone();
        let mut req = Request::new(StatusRequest {});
        req.set_timeout(Duration::from_secs(5));
        self.rt.block_on(async move { client.get_status(req).await }).map(|r| r.into_inner()).map_err(|s| TransportError::from_status(&s))
    }
}

impl Drop for GrpcCarrier {
    fn drop(&mut self) {
        if let Some(b) = self.beat.take() {
            b.abort();
        }
    }
}

impl ActorCarrier for GrpcCarrier {
    fn register(&mut self, name: &str) -> Result<Assignment, TransportError> {
        if let Some(b) = self.beat.take() {
            b.abort();
        }
        let mut client = self.client.clone();
        let mut req = Request::new(RegisterRequest { run_id: String::new(), actor_name: name.to_string(), protocol_version: devvfs_proto::PROTOCOL_VERSION });
        req.set_timeout(Duration::from_secs(5));
        let a = self.rt.block_on(async move { client.register(req).await }).map_err(|s| TransportError::from_status(&s))?.into_inner();
        self.shm_offer = (!a.shm_service.is_empty()).then(|| (a.shm_service.clone(), a.host_id.clone()));
        let net = serde_json::from_str(&a.net_config_json).map_err(|e| TransportError::Protocol(format!("net_config_json: {e}")))?;
        let off_policy = match Algorithm::try_from(a.algorithm) {
            Ok(Algorithm::Ppo) => None,
            Ok(Algorithm::Ddqn) => {
                let q_net = serde_json::from_str(&a.q_net_config_json).map_err(|e| TransportError::Protocol(format!("q_net_config_json: {e}")))?;
                if a.push_steps == 0 || !(0.0..=1.0).contains(&a.acting_epsilon) {
                    return Err(TransportError::Protocol(format!("off-policy assignment with push_steps {} and epsilon {}", a.push_steps, a.acting_epsilon)));
                }
                Some(OffPolicyAssignment { q_net, epsilon: a.acting_epsilon, push_steps: a.push_steps as usize, max_policy_lag: a.max_policy_lag, selector_json: a.selector_json.clone() })
            }
            Err(_) => return Err(TransportError::Refused(format!("algorithm {} is unknown to this actor (a newer learner?)", a.algorithm))),
        };
        if a.num_envs == 0 || a.rollout_length == 0 || a.heartbeat_interval_ms == 0 {
            return Err(TransportError::Protocol(format!("assignment of {} envs x {} steps, heartbeat {} ms", a.num_envs, a.rollout_length, a.heartbeat_interval_ms)));
        }
        let assignment = Assignment {
            run_id: a.run_id,
            actor_id: a.actor_id,
            env_id: a.env_id,
            env_config_json: a.env_config_json,
            num_envs: a.num_envs as usize,
            rollout_length: a.rollout_length as usize,
            seed: a.seed,
            net,
            max_chunk_bytes: (a.max_chunk_bytes as usize).clamp(4096, CLIENT_MAX_MESSAGE),
            heartbeat_interval: Duration::from_millis(a.heartbeat_interval_ms as u64),
            policy_version: a.policy_version,
            off_policy,
            artifacts: a.artifacts.into_iter().map(|i| ArtifactInfo { name: i.name, sha256: i.sha256, size: i.size }).collect(),
        };
        self.known.store(true, Ordering::SeqCst);
        let (mut client, known, interval) = (self.client.clone(), self.known.clone(), assignment.heartbeat_interval);
        let (run_id, actor_id) = (assignment.run_id.clone(), assignment.actor_id);
        // The liveness line: beats every interval on one Attach stream for as long as this
        // registration lives (the learner drops the actor when it breaks); re-attached after a
        // break, when the learner's "unknown" answer makes the actor register again.
        self.beat = Some(self.rt.spawn(async move {
            loop {
                let (tx, rx) = tokio::sync::mpsc::channel(1);
                let run_id = run_id.clone();
                let beats = tokio::spawn(async move {
                    let mut tick = tokio::time::interval(interval);
                    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
                    loop {
                        tick.tick().await;
                        if tx.send(HeartbeatRequest { run_id: run_id.clone(), actor_id }).await.is_err() {
                            break;
                        }
                    }
                });
                match client.attach(Request::new(tokio_stream::wrappers::ReceiverStream::new(rx))).await {
                    Ok(answers) => {
                        let mut answers = answers.into_inner();
                        loop {
                            match answers.message().await {
                                Ok(Some(b)) if !b.known => known.store(false, Ordering::SeqCst),
                                Ok(Some(_)) => {}
                                Ok(None) => break,
                                Err(s) => {
                                    tracing::debug!(status = %s, "the liveness stream broke");
                                    break;
                                }
                            }
                        }
                    }
                    Err(s) => tracing::debug!(status = %s, "attach failed"),
                }
                beats.abort();
                tokio::time::sleep(interval).await;
            }
        }));
        self.seq = 0;
        self.assignment = Some(assignment.clone());
        Ok(assignment)
    }

    fn weights(&mut self, min_version: u64) -> Result<WeightsReply, TransportError> {
        let a = self.assignment.as_ref().ok_or(TransportError::NotRegistered)?;
        let mut client = self.client.clone();
        let mut req = Request::new(WeightsRequest { run_id: a.run_id.clone(), actor_id: a.actor_id, min_version });
        req.set_timeout(LONG_POLL + Duration::from_secs(10));
        self.rt.block_on(async move {
            let mut stream = client.get_weights(req).await.map_err(|s| TransportError::from_status(&s))?.into_inner();
            let mut asm = WeightsAssembler::default();
            let mut any = false;
            while let Some(c) = stream.message().await.map_err(|s| TransportError::from_status(&s))? {
                any = true;
                if c.finished {
                    return Ok(WeightsReply::Finished);
                }
                if let Some(p) = asm.push(c)? {
                    if p.version < min_version {
                        return Err(TransportError::Protocol(format!("asked for policy >= {min_version}, got {}", p.version)));
                    }
                    return Ok(WeightsReply::Policy(Arc::new(p)));
                }
            }
            if any {
                Err(TransportError::Unavailable("the weights stream ended early".into()))
            } else {
                Ok(WeightsReply::NotYet)
            }
        })
    }

    fn deliver(&mut self, rollout: &Rollout, episode_returns: &[f64]) -> Result<Delivery, TransportError> {
        let a = self.assignment.as_ref().ok_or(TransportError::NotRegistered)?;
        let header = ChunkHeader { run_id: a.run_id.clone(), actor_id: a.actor_id, rollout_seq: self.seq };
        self.seq += 1;
        let chunks = rollout_to_chunks(rollout, episode_returns, &header, a.max_chunk_bytes);
        let mut client = self.client.clone();
        let mut req = Request::new(tokio_stream::iter(chunks));
        req.set_timeout(Duration::from_secs(60));
        let ack = self.rt.block_on(async move { client.push_rollout(req).await }).map_err(|s| TransportError::from_status(&s))?.into_inner();
        if ack.accepted {
            return Ok(Delivery::Accepted { current_version: ack.current_version });
        }
        let kind = RejectReason::try_from(ack.reason)
            .ok()
            .and_then(RejectKind::from_proto)
            .ok_or_else(|| TransportError::Protocol(format!("rejection with unknown reason {}", ack.reason)))?;
        Ok(Delivery::Rejected { rejection: Rejection::new(kind, ack.detail), current_version: ack.current_version })
    }

    fn known(&self) -> bool {
        self.known.load(Ordering::SeqCst)
    }

    fn deliver_transitions(&mut self, batch: &TransitionBatch) -> Result<TransitionAck, TransportError> {
        let a = self.assignment.as_ref().ok_or(TransportError::NotRegistered)?;
        let chunks = transitions_to_chunks(batch, &a.run_id, a.actor_id, self.seq, a.max_chunk_bytes);
        self.seq += chunks.len() as u64;
        let mut client = self.client.clone();
        let mut req = Request::new(tokio_stream::iter(chunks));
        // Long enough for a full ingestion queue's wait on the learner.
        req.set_timeout(Duration::from_secs(60));
        let ack = self.rt.block_on(async move { client.push_transitions(req).await }).map_err(|s| TransportError::from_status(&s))?.into_inner();
        let result = if ack.accepted {
            Ok(())
        } else {
            let kind = RejectReason::try_from(ack.reason)
                .ok()
                .and_then(RejectKind::from_proto)
                .ok_or_else(|| TransportError::Protocol(format!("rejection with unknown reason {}", ack.reason)))?;
            Err(Rejection::new(kind, ack.detail))
        };
        Ok(TransitionAck { result, current_version: ack.current_version, epsilon: ack.acting_epsilon, finished: ack.run_finished })
    }

    fn artifact(&mut self, info: &ArtifactInfo) -> Result<Vec<u8>, TransportError> {
        let a = self.assignment.as_ref().ok_or(TransportError::NotRegistered)?;
        let mut client = self.client.clone();
        let mut req = Request::new(ArtifactRequest { run_id: a.run_id.clone(), actor_id: a.actor_id, name: info.name.clone() });
        // A minute, plus a second per 8 MiB (a slow link still finishes a big checkpoint).
        req.set_timeout(Duration::from_secs(60 + info.size / (8 << 20)));
        self.rt.block_on(async move {
            let mut stream = client.get_artifact(req).await.map_err(|s| TransportError::from_status(&s))?.into_inner();
            let mut asm = ArtifactAssembler::new(info);
            while let Some(c) = stream.message().await.map_err(|s| TransportError::from_status(&s))? {
                asm.push(&c)?;
            }
            asm.finish()
        })
    }
}
