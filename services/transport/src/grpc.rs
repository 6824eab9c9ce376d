//! The gRPC carrier: the learner's tonic service over a [`LearnerHub`] ([`serve`]) and the
//! actor's blocking client ([`GrpcCarrier`], which owns a small tokio runtime that also sends
//! heartbeats while the actor computes).

use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use devvfs_learner::Rollout;
use devvfs_proto::v1::learner_client::LearnerClient;
use devvfs_proto::v1::learner_server::{Learner, LearnerServer};
pub use devvfs_proto::v1::LearnerStatus;
use devvfs_proto::v1::{
    HeartbeatRequest, HeartbeatResponse, PushAck, RegisterRequest, RejectReason, RunAssignment, StatusRequest, TrajectoryChunk, WeightsChunk,
    WeightsRequest,
};
use tokio_stream::Stream;
use tonic::transport::{Channel, Endpoint, Server};
use tonic::{Request, Response, Status, Streaming};

use crate::carrier::{ActorCarrier, Assignment, Delivery, WeightsReply, LONG_POLL};
use crate::codec::{rollout_to_chunks, ChunkAssembler, ChunkHeader, WeightsAssembler};
use crate::error::{RejectKind, Rejection, TransportError};
use crate::hub::LearnerHub;

/// Most concurrent requests one connection may have in flight at the learner.
const CONCURRENCY_PER_CONNECTION: usize = 16;

struct Service {
    hub: Arc<LearnerHub>,
}

type WeightsStream = Pin<Box<dyn Stream<Item = Result<WeightsChunk, Status>> + Send>>;

fn refuse(e: TransportError) -> Status {
    match e {
        TransportError::Refused(m) => Status::failed_precondition(m),
        TransportError::Unavailable(m) => Status::resource_exhausted(m),
        other => Status::internal(other.to_string()),
    }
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
            num_envs: a.num_envs as u32,
            rollout_length: a.rollout_length as u32,
            seed: a.seed,
            net_config_json,
            max_chunk_bytes: a.max_chunk_bytes as u64,
            heartbeat_interval_ms: a.heartbeat_interval.as_millis().min(u32::MAX as u128) as u32,
            policy_version: a.policy_version,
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
                Ok(_) => PushAck { accepted: true, reason: RejectReason::Unspecified as i32, detail: String::new(), current_version },
                Err(r) => PushAck { accepted: false, reason: r.kind.to_proto() as i32, detail: r.detail, current_version },
            }
        };
        let mut first = true;
        loop {
            let chunk = match stream.message().await {
                Ok(Some(c)) => c,
                Ok(None) => {
                    let r = asm.finish().err().unwrap_or_else(|| Rejection::new(RejectKind::Incomplete, "empty stream"));
                    return Ok(Response::new(ack(Err(hub.record_rejection(r)))));
                }
                // The actor went away mid-rollout: its partial rollout is dropped here.
                Err(s) => {
                    tracing::warn!(status = %s, "a rollout stream broke off; dropping the partial rollout");
                    return Err(s);
                }
            };
            if first {
                first = false;
                if let Err(r) = hub.precheck(&chunk.run_id, chunk.actor_id, chunk.policy_version) {
                    return Ok(Response::new(ack(Err(r))));
                }
            }
            match asm.push(chunk) {
                Err(r) => return Ok(Response::new(ack(Err(hub.record_rejection(r))))),
                Ok(None) => {}
                Ok(Some((rollout, returns))) => {
                    let Some((run, actor, _)) = asm.identity() else {
                        return Err(Status::internal("assembled rollout without identity"));
                    };
                    let (run, actor) = (run.to_string(), actor);
                    let result = hub.accept(&run, actor, rollout, returns);
                    return Ok(Response::new(ack(result)));
                }
            }
        }
    }

    async fn heartbeat(&self, req: Request<HeartbeatRequest>) -> Result<Response<HeartbeatResponse>, Status> {
        let r = req.into_inner();
        let b = self.hub.heartbeat(&r.run_id, r.actor_id);
        Ok(Response::new(HeartbeatResponse { policy_version: b.policy_version, known: b.known, finished: b.finished }))
    }

    async fn get_status(&self, _req: Request<StatusRequest>) -> Result<Response<LearnerStatus>, Status> {
        Ok(Response::new(self.hub.status()))
    }
}

/// Serves the learner's gRPC service on `listener` until `shutdown` completes.
pub async fn serve(hub: Arc<LearnerHub>, listener: tokio::net::TcpListener, shutdown: impl Future<Output = ()> + Send) -> Result<(), TransportError> {
    let limit = hub.config().max_chunk_bytes * 2 + 64 * 1024;
    let svc = LearnerServer::new(Service { hub }).max_decoding_message_size(limit).max_encoding_message_size(limit);
    Server::builder()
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
    client: LearnerClient<Channel>,
    assignment: Option<Assignment>,
    known: Arc<AtomicBool>,
    beat: Option<tokio::task::JoinHandle<()>>,
    seq: u64,
}

/// Most bytes of one message an actor accepts from the learner.
const CLIENT_MAX_MESSAGE: usize = 64 << 20;

impl GrpcCarrier {
    /// A carrier for the learner at `url` (`http://HOST:PORT`); connects on first use.
    pub fn new(url: &str) -> Result<Self, TransportError> {
        let bad = |detail: String| TransportError::BadAddress { url: url.to_string(), detail };
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().thread_name("devvfs-grpc").build()?;
        let endpoint = Endpoint::from_shared(url.to_string())
            .map_err(|e| bad(e.to_string()))?
            .connect_timeout(Duration::from_secs(2))
            .tcp_nodelay(true)
            .http2_keep_alive_interval(Duration::from_secs(10))
            .keep_alive_timeout(Duration::from_secs(5));
        let channel = {
            let _guard = rt.enter();
            endpoint.connect_lazy()
        };
        let client = LearnerClient::new(channel).max_decoding_message_size(CLIENT_MAX_MESSAGE).max_encoding_message_size(CLIENT_MAX_MESSAGE);
        Ok(GrpcCarrier { rt, client, assignment: None, known: Arc::new(AtomicBool::new(false)), beat: None, seq: 0 })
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
        let net = serde_json::from_str(&a.net_config_json).map_err(|e| TransportError::Protocol(format!("net_config_json: {e}")))?;
        if a.num_envs == 0 || a.rollout_length == 0 || a.heartbeat_interval_ms == 0 {
            return Err(TransportError::Protocol(format!("assignment of {} envs x {} steps, heartbeat {} ms", a.num_envs, a.rollout_length, a.heartbeat_interval_ms)));
        }
        let assignment = Assignment {
            run_id: a.run_id,
            actor_id: a.actor_id,
            env_id: a.env_id,
            num_envs: a.num_envs as usize,
            rollout_length: a.rollout_length as usize,
            seed: a.seed,
            net,
            max_chunk_bytes: (a.max_chunk_bytes as usize).clamp(4096, CLIENT_MAX_MESSAGE),
            heartbeat_interval: Duration::from_millis(a.heartbeat_interval_ms as u64),
            policy_version: a.policy_version,
        };
        self.known.store(true, Ordering::SeqCst);
        let (mut client, known, interval) = (self.client.clone(), self.known.clone(), assignment.heartbeat_interval);
        let (run_id, actor_id) = (assignment.run_id.clone(), assignment.actor_id);
        self.beat = Some(self.rt.spawn(async move {
            let mut tick = tokio::time::interval(interval);
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            loop {
                tick.tick().await;
                let mut req = Request::new(HeartbeatRequest { run_id: run_id.clone(), actor_id });
                req.set_timeout(interval.max(Duration::from_secs(1)));
                match client.heartbeat(req).await {
                    Ok(r) => {
                        if !r.into_inner().known {
                            known.store(false, Ordering::SeqCst);
                        }
                    }
                    Err(s) => tracing::debug!(status = %s, "heartbeat failed"),
                }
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
}
