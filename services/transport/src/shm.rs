//! The same-host carrier over iceoryx2 shared memory: the learner's side ([`serve_shm`], a
//! thread beside the gRPC server) and the actor's [`ShmCarrier`]. Control (register,
//! heartbeats, the end of the run) stays on gRPC; the bulk data moves through shared memory.
//!
//! Why this split: registration and liveness are rare, small and need the learner's answers
//! (assignment, "unknown actor") that gRPC already gives with deadlines and reconnects, so an
//! actor has one way to join whatever carries its data. What is large and frequent goes
//! through iceoryx2:
//! - weights: publish-subscribe `[u8]` with history 1, written once per version by the
//!   learner into one loaned sample (a JSON manifest of names/shapes, then the f32 values) and
//!   read by every actor; an event (`…/weights-ready`) wakes the actors;
//! - rollouts: request-response, request `[u8]` with a [`RolloutHeader`]: the actor writes the
//!   rollout's arrays straight into a loaned request; the learner decodes it once into a
//!   `Rollout` and hands it to [`LearnerHub::accept_via`] (the same checks and rejection
//!   counts as gRPC) and answers a [`ShmAck`]; an event (`…/rollout-sent`) wakes the learner,
//!   another (`…/rollout-acked`) the waiting actor.
//!
//! Nobody polls: the learner serves with two threads, one that publishes each policy the
//! moment the hub has it (blocked on the hub's condition variable, not on a timer) and one
//! that sleeps on the rollout-sent event; an actor sleeps on weights-ready for its policy and
//! on rollout-acked for its answer. The timeouts on those waits only bound shutdown and
//! catch-up work (dead-node cleanup, late subscribers), never the latency of a round.
//!
//! A killed peer wedges nothing: the learner's thread removes dead nodes' resources every
//! second (`try_cleanup_dead_nodes`), an actor waiting for an answer gives up when the server
//! is gone, and an actor re-opens its ports at every registration.

use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use devvfs_core::Rollout;
use devvfs_core::{ActionSpec, Actions, ParamInfo};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::carrier::{ActorCarrier, Assignment, Delivery, WeightsReply, LONG_POLL};
use crate::codec::{PolicySnapshot, RolloutSpec};
use crate::error::{RejectKind, Rejection, TransportError};
use crate::grpc::GrpcCarrier;
use crate::hub::{LearnerHub, Via};

/// Identity of a rollout in shared memory (the run is the service's).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[type_name("devvfs.v1.ShmRolloutHeader")]
pub struct RolloutHeader {
    pub actor_id: u64,
    pub policy_version: u64,
    pub num_envs: u32,
    pub num_steps: u32,
    pub obs_dim: u32,
    pub action_width: u32,
    /// 1: discrete actions (u32), 0: continuous (f32).
    pub discrete: u32,
    pub num_returns: u32,
}

/// Header of a published policy.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[type_name("devvfs.v1.ShmWeightsHeader")]
pub struct WeightsHeader {
    pub version: u64,
    pub num_floats: u64,
    pub manifest_len: u32,
    /// 1: the run is over (no weights follow).
    pub finished: u32,
}

const DETAIL: usize = 240;

/// The learner's answer to a rollout.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("devvfs.v1.ShmAck")]
pub struct ShmAck {
    pub accepted: u32,
    /// `RejectReason` as i32.
    pub reason: i32,
    pub current_version: u64,
    pub detail_len: u32,
    pub detail: [u8; DETAIL],
}

impl ShmAck {
    fn new(result: &Result<u64, Rejection>, current_version: u64) -> Self {
        let mut ack = ShmAck { accepted: 0, reason: 0, current_version, detail_len: 0, detail: [0; DETAIL] };
        match result {
            Ok(_) => ack.accepted = 1,
            Err(r) => {
                ack.reason = r.kind.to_proto() as i32;
                let mut end = r.detail.len().min(DETAIL);
                while !r.detail.is_char_boundary(end) {
                    end -= 1;
                }
                ack.detail[..end].copy_from_slice(&r.detail.as_bytes()[..end]);
                ack.detail_len = end as u32;
            }
        }
        ack
    }
}

/// This machine's identity for "same host": the kernel's boot id (empty if unreadable, which
/// never matches).
pub fn host_id() -> String {
    std::fs::read_to_string("/proc/sys/kernel/random/boot_id").map(|s| s.trim().to_string()).unwrap_or_default()
}

/// The iceoryx2 service prefix of a run.
pub fn service_prefix(run_id: &str) -> String {
    format!("devvfs/{run_id}")
}

fn name(prefix: &str, what: &str) -> Result<ServiceName, String> {
    let s = format!("{prefix}/{what}");
    ServiceName::new(&s).map_err(|e| format!("service name {s:?}: {e:?}"))
}

fn new_node(label: &str) -> Result<Node<ipc::Service>, String> {
    // iceoryx2 logs through its own logger; only its errors are worth a line on stderr.
    set_log_level(LogLevel::Error);
    let n = NodeName::new(label).map_err(|e| format!("node name: {e:?}"))?;
    // The processes handle their own signals (the learner checkpoints on SIGTERM).
    NodeBuilder::new().name(&n).signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().map_err(|e| format!("iceoryx2 node: {e:?}"))
}

fn action_width(a: &ActionSpec) -> usize {
    match a {
        ActionSpec::Discrete { .. } => 1,
        ActionSpec::Gaussian { dim } => *dim,
    }
}

/// Bytes of a rollout in shared memory: obs, actions, log_probs, values, rewards,
/// truncation_values (4 bytes each), last_values (f32), returns (f64), terminated, truncated
/// (one byte each), native byte order.
fn rollout_bytes(n: usize, t: usize, d: usize, w: usize, returns: usize) -> usize {
    let k = n * t;
    4 * (k * d + k * w + 4 * k + n) + 8 * returns + 2 * k
}

/// Services and sizes both sides agree on, from the run's spec.
struct Layout {
    prefix: String,
    max_rollout_bytes: usize,
    max_clients: usize,
    /// Nodes a service admits: every client and the learner's nodes.
    max_nodes: usize,
}

impl Layout {
    fn new(run_id: &str, spec: &RolloutSpec, max_actors: usize) -> Self {
        let (n, t) = (spec.num_envs, spec.num_steps);
        Layout {
            prefix: service_prefix(run_id),
            max_rollout_bytes: rollout_bytes(n, t, spec.obs_dim, action_width(&spec.action), n * t),
            // Room for restarted actors whose dead ports are not cleaned yet, and tools.
            max_clients: max_actors + 4,
            max_nodes: max_actors + 8,
        }
    }
}

fn manifest_json(infos: &[ParamInfo]) -> Vec<u8> {
    let v: Vec<(&str, &[usize])> = infos.iter().map(|p| (p.name.as_str(), p.shape.as_slice())).collect();
    serde_json::to_vec(&v).unwrap_or_default()
}

// ---- learner side ----

/// The learner's iceoryx2 services, served by a thread until stopped or dropped.
pub struct ShmServer {
    prefix: String,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    hub: Arc<LearnerHub>,
}

impl ShmServer {
    /// The service prefix actors open (also advertised in assignments).
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Stops serving and withdraws the offer.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.hub.set_shm_offer(None);
        self.stop.store(true, Ordering::SeqCst);
        self.hub.wake();
        for h in self.threads.drain(..) {
            let _ = h.join();
        }
    }
}

impl Drop for ShmServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Serves the hub's run over iceoryx2 on this host and advertises it (service prefix and this
/// host's id) in the assignments the hub hands out.
pub fn serve_shm(hub: Arc<LearnerHub>) -> Result<ShmServer, TransportError> {
    let prefix = service_prefix(&hub.config().run_id);
    let stop = Arc::new(AtomicBool::new(false));
    let mut server = ShmServer { prefix: prefix.clone(), stop: stop.clone(), threads: Vec::new(), hub: hub.clone() };
    // Rollouts first: its thread creates the run's services after cleaning what a killed
    // learner of the same run left behind.
    let started = spawn_ports(&mut server, "devvfs-shm-rollouts", &hub, &stop, RolloutPorts::open, RolloutPorts::run)
        .and_then(|()| spawn_ports(&mut server, "devvfs-shm-weights", &hub, &stop, WeightsPorts::open, WeightsPorts::run));
    if let Err(e) = started {
        server.shutdown();
        return Err(e);
    }
    hub.set_shm_offer(Some((prefix.clone(), host_id())));
    tracing::info!(service = %prefix, "serving weights and rollouts over iceoryx2 shared memory");
    Ok(server)
}

/// Starts one serving thread: `open` its ports there (iceoryx2 ports stay on the thread that
/// made them), report how that went, then `run` until stopped.
fn spawn_ports<P: 'static>(
    server: &mut ShmServer,
    label: &str,
    hub: &Arc<LearnerHub>,
    stop: &Arc<AtomicBool>,
    open: fn(&LearnerHub) -> Result<P, String>,
    run: fn(&mut P, &LearnerHub, &AtomicBool),
) -> Result<(), TransportError> {
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<(), String>>(1);
    let (hub, stop) = (hub.clone(), stop.clone());
    let thread = std::thread::Builder::new()
        .name(label.into())
        .spawn(move || match open(&hub) {
            Ok(mut ports) => {
                let _ = tx.send(Ok(()));
                run(&mut ports, &hub, &stop);
            }
            Err(e) => {
                let _ = tx.send(Err(e));
            }
        })
        .map_err(TransportError::Io)?;
    server.threads.push(thread);
    match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(TransportError::Server(format!("iceoryx2: {e}"))),
        Err(_) => Err(TransportError::Server(format!("the iceoryx2 thread {label} did not start"))),
    }
}

type RolloutServer = iceoryx2::port::server::Server<ipc::Service, [u8], RolloutHeader, ShmAck, ()>;
type WeightsPublisher = iceoryx2::port::publisher::Publisher<ipc::Service, [u8], WeightsHeader>;

/// An event service of the run (`what`), opened or created with room for every client.
fn event_service(node: &Node<ipc::Service>, layout: &Layout, what: &str) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, String> {
    node.service_builder(&name(&layout.prefix, what)?)
        .event()
        .max_listeners(layout.max_clients)
        .max_notifiers(layout.max_clients)
        .max_nodes(layout.max_nodes)
        .open_or_create()
        .map_err(|e| format!("{what} event: {e:?}"))
}

/// The learner's rollout side (its own thread and node): requests in, answers out.
struct RolloutPorts {
    node: Node<ipc::Service>,
    server: RolloutServer,
    /// Actors notify it after sending a rollout.
    sent: Listener<ipc::Service>,
    /// Notified after each answer (the waiting actors check theirs).
    acked: Notifier<ipc::Service>,
    spec: RolloutSpec,
}

impl RolloutPorts {
    fn open(hub: &LearnerHub) -> Result<Self, String> {
        let c = hub.config();
        let spec = c.spec();
        let layout = Layout::new(&c.run_id, &spec, c.max_actors);
        let node = new_node("devvfs-learner")?;
        // A learner killed before (same run, --resume) may have left ports behind.
        let _ = node.try_cleanup_dead_nodes();
        let rollouts = node
            .service_builder(&name(&layout.prefix, "rollouts")?)
            .request_response::<[u8], ShmAck>()
            .request_user_header::<RolloutHeader>()
            .max_clients(layout.max_clients)
            .max_servers(2)
            .max_nodes(layout.max_nodes)
            .max_active_requests_per_client(2)
            .max_loaned_requests(1)
            .max_response_buffer_size(2)
            .open_or_create()
            .map_err(|e| format!("rollouts service: {e:?}"))?;
        let server = rollouts.server_builder().create().map_err(|e| format!("rollouts server: {e:?}"))?;
        let sent = event_service(&node, &layout, "rollout-sent")?.listener_builder().create().map_err(|e| format!("rollout-sent listener: {e:?}"))?;
        let acked = event_service(&node, &layout, "rollout-acked")?.notifier_builder().create().map_err(|e| format!("rollout-acked notifier: {e:?}"))?;
        Ok(RolloutPorts { node, server, sent, acked, spec })
    }

    /// Answers rollouts as they come (woken by rollout-sent); cleans dead nodes every second.
    fn run(&mut self, hub: &LearnerHub, stop: &AtomicBool) {
        let mut last_cleanup = Instant::now();
        while !stop.load(Ordering::SeqCst) {
            loop {
                match self.server.receive() {
                    Ok(Some(req)) => self.handle(hub, req),
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!(error = ?e, "iceoryx2 receive failed");
                        break;
                    }
                }
            }
            if last_cleanup.elapsed() > Duration::from_secs(1) {
                last_cleanup = Instant::now();
                let _ = self.node.try_cleanup_dead_nodes();
            }
            // The timeout bounds shutdown and the cleanup's turn, not a round's latency.
            let _ = self.sent.timed_wait(|_| {}, SERVE_WAIT);
        }
    }

    fn handle(&self, hub: &LearnerHub, req: ActiveRequest<ipc::Service, [u8], RolloutHeader, ShmAck, ()>) {
        let h = *req.user_header();
        let run = &hub.config().run_id;
        let result = hub
            .precheck(run, h.actor_id, h.policy_version)
            .and_then(|()| decode_rollout(&self.spec, &h, req.payload()).map_err(|r| hub.record_rejection(r)))
            .and_then(|(rollout, returns)| hub.accept_via(Via::Shm, run, h.actor_id, rollout, returns));
        let ack = ShmAck::new(&result, hub.policy().0.version);
        if let Err(e) = req.send_copy(ack) {
            tracing::warn!(actor = h.actor_id, error = ?e, "could not answer a rollout over iceoryx2 (the actor went away?)");
        }
        let _ = self.acked.notify();
    }
}

/// Longest sleep of a learner's serving thread between checks of its stop flag.
const SERVE_WAIT: Duration = Duration::from_millis(100);

/// The learner's weights side (its own thread and node): each policy published once.
struct WeightsPorts {
    _node: Node<ipc::Service>,
    publisher: WeightsPublisher,
    ready: Notifier<ipc::Service>,
    manifest: Vec<u8>,
    max_weights_bytes: usize,
}

impl WeightsPorts {
    fn open(hub: &LearnerHub) -> Result<Self, String> {
        let c = hub.config();
        let layout = Layout::new(&c.run_id, &c.spec(), c.max_actors);
        let node = new_node("devvfs-learner-weights")?;
        let policy = hub.policy().0;
        let manifest = manifest_json(&policy.infos);
        let numel: usize = policy.params.iter().map(|p| p.len()).sum();
        let max_weights_bytes = manifest.len() + 4 * numel;
        let publisher = node
            .service_builder(&name(&layout.prefix, "weights")?)
            .publish_subscribe::<[u8]>()
            .user_header::<WeightsHeader>()
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .enable_safe_overflow(true)
            .max_publishers(2)
            .max_subscribers(layout.max_clients)
            .max_nodes(layout.max_nodes)
            .open_or_create()
            .map_err(|e| format!("weights service: {e:?}"))?
            .publisher_builder()
            .initial_max_slice_len(max_weights_bytes.max(1))
            .max_loaned_samples(1)
            .create()
            .map_err(|e| format!("weights publisher: {e:?}"))?;
        let ready = event_service(&node, &layout, "weights-ready")?.notifier_builder().create().map_err(|e| format!("weights-ready notifier: {e:?}"))?;
        Ok(WeightsPorts { _node: node, publisher, ready, manifest, max_weights_bytes })
    }

    /// Publishes the current policy, then each newer one as the hub publishes it (woken by the
    /// hub itself), and the run's end.
    fn run(&mut self, hub: &LearnerHub, stop: &AtomicBool) {
        let mut published: Option<(u64, bool)> = None;
        while !stop.load(Ordering::SeqCst) {
            let (version, finished) = (hub.policy().0.version, hub.finished());
            if published != Some((version, finished)) {
                match self.publish(hub, version, finished) {
                    Ok(()) => published = Some((version, finished)),
                    Err(e) => tracing::error!(error = %e, version, "could not publish the policy over iceoryx2"),
                }
            }
            // Hands the newest policy (history 1) to subscribers that joined since.
            let _ = self.publisher.update_connections();
            if finished || hub.wait_policy(version + 1, SERVE_WAIT).is_err() {
                // Over (or ending): only shutdown and late subscribers are left to serve.
                std::thread::sleep(SERVE_WAIT);
            }
        }
    }

    fn publish(&mut self, hub: &LearnerHub, version: u64, finished: bool) -> Result<(), String> {
        let policy = hub.policy().0;
        if finished {
            let s = self.publisher.loan_slice_uninit(0).map_err(|e| format!("loan: {e:?}"))?;
            let mut s = s.write_from_fn(|_| 0u8);
            *s.user_header_mut() = WeightsHeader { version, num_floats: 0, manifest_len: 0, finished: 1 };
            s.send().map_err(|e| format!("send: {e:?}"))?;
        } else {
            let manifest = manifest_json(&policy.infos);
            if manifest != self.manifest {
                return Err("the policy's parameter layout changed".into());
            }
            let numel: usize = policy.params.iter().map(|p| p.len()).sum();
            let len = manifest.len() + 4 * numel;
            if len > self.max_weights_bytes {
                return Err(format!("a policy of {len} bytes, the service holds {}", self.max_weights_bytes));
            }
            let mut s = self.publisher.loan_slice_uninit(len).map_err(|e| format!("loan: {e:?}"))?;
            *s.user_header_mut() = WeightsHeader { version: policy.version, num_floats: numel as u64, manifest_len: manifest.len() as u32, finished: 0 };
            let mut w = Writer { buf: s.payload_mut(), at: 0 };
            w.bytes(&manifest);
            for p in &policy.params {
                w.f32s(p);
            }
            debug_assert_eq!(w.at, len);
            // SAFETY: `Writer` wrote every one of the `len` bytes above.
            let s = unsafe { s.assume_init() };
            s.send().map_err(|e| format!("send: {e:?}"))?;
        }
        let _ = self.ready.notify();
        Ok(())
    }
}

/// Writes values into loaned, uninitialised shared memory, front to back.
struct Writer<'a> {
    buf: &'a mut [MaybeUninit<u8>],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, v: &[u8]) {
        for (d, &s) in self.buf[self.at..self.at + v.len()].iter_mut().zip(v) {
            d.write(s);
        }
        self.at += v.len();
    }
    fn words<const N: usize>(&mut self, v: impl ExactSizeIterator<Item = [u8; N]>) {
        let n = v.len() * N;
        for (d, s) in self.buf[self.at..self.at + n].chunks_exact_mut(N).zip(v) {
            for (d, s) in d.iter_mut().zip(s) {
                d.write(s);
            }
        }
        self.at += n;
    }
    fn f32s(&mut self, v: &[f32]) {
        self.words(v.iter().map(|x| x.to_ne_bytes()));
    }
}

/// Reads values front to back; every read is bounds-checked by the caller's length check.
struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> &[u8] {
        let s = &self.buf[self.at..self.at + n];
        self.at += n;
        s
    }
    fn f32s(&mut self, k: usize) -> Vec<f32> {
        self.take(4 * k).chunks_exact(4).map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]])).collect()
    }
    fn u32s(&mut self, k: usize) -> Vec<u32> {
        self.take(4 * k).chunks_exact(4).map(|c| u32::from_ne_bytes([c[0], c[1], c[2], c[3]])).collect()
    }
    fn f64s(&mut self, k: usize) -> Vec<f64> {
        self.take(8 * k).chunks_exact(8).map(|c| f64::from_ne_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])).collect()
    }
    fn bools(&mut self, k: usize, field: &str) -> Result<Vec<bool>, Rejection> {
        let b = self.take(k);
        if let Some(j) = b.iter().position(|&x| x > 1) {
            return Err(Rejection::new(RejectKind::BadDtype, format!("{field}[{j}] is {}, not a bool (0 or 1)", b[j])));
        }
        Ok(b.iter().map(|&x| x == 1).collect())
    }
}

/// A rollout from shared memory, checked against the run's sizes (the hub checks the values).
fn decode_rollout(spec: &RolloutSpec, h: &RolloutHeader, payload: &[u8]) -> Result<(Rollout, Vec<f64>), Rejection> {
    let (n, t, d, w) = (spec.num_envs, spec.num_steps, spec.obs_dim, action_width(&spec.action));
    let discrete = matches!(spec.action, ActionSpec::Discrete { .. });
    if (h.num_envs as usize, h.num_steps as usize, h.obs_dim as usize, h.action_width as usize) != (n, t, d, w) {
        return Err(Rejection::new(
            RejectKind::BadShape,
            format!("rollout of {} envs x {} steps x obs_dim {} x action width {}, the run expects {n} x {t} x {d} x {w}", h.num_envs, h.num_steps, h.obs_dim, h.action_width),
        ));
    }
    if (h.discrete == 1) != discrete || h.discrete > 1 {
        return Err(Rejection::new(RejectKind::BadDtype, "action kind does not match the run"));
    }
    let k = n * t;
    let r = h.num_returns as usize;
    if r > k {
        return Err(Rejection::new(RejectKind::BadShape, format!("{r} episode returns for {k} transitions")));
    }
    let want = rollout_bytes(n, t, d, w, r);
    if payload.len() != want {
        return Err(Rejection::new(RejectKind::BadShape, format!("a rollout of {} bytes, its header needs {want}", payload.len())));
    }
    let mut rd = Reader { buf: payload, at: 0 };
    let obs = rd.f32s(k * d);
    let actions = if discrete { Actions::Discrete(rd.u32s(k)) } else { Actions::Continuous(rd.f32s(k * w)) };
    let log_probs = rd.f32s(k);
    let values = rd.f32s(k);
    let rewards = rd.f32s(k);
    let truncation_values = rd.f32s(k);
    let last_values = rd.f32s(n);
    let returns = rd.f64s(r);
    let terminated = rd.bools(k, "terminated")?;
    let truncated = rd.bools(k, "truncated")?;
    let rollout = Rollout { num_envs: n, num_steps: t, obs_dim: d, obs, actions, log_probs, values, rewards, terminated, truncated, truncation_values, last_values, policy_version: h.policy_version, intrinsic: None };
    Ok((rollout, returns))
}

// ---- actor side ----

/// When an actor uses shared memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShmMode {
    /// Shared memory when the learner offers it on this host (same boot id) and it opens;
    /// gRPC otherwise.
    Auto,
    /// Shared memory or nothing: registering fails (refused) without it.
    Require,
}

type RolloutClient = Client<ipc::Service, [u8], RolloutHeader, ShmAck, ()>;

struct ActorPorts {
    weights: Subscriber<ipc::Service, [u8], WeightsHeader>,
    client: RolloutClient,
    ready: Listener<ipc::Service>,
    sent: Notifier<ipc::Service>,
    acked: Listener<ipc::Service>,
    max_rollout_bytes: usize,
}

impl ActorPorts {
    fn open(node: &Node<ipc::Service>, prefix: &str, a: &Assignment) -> Result<Self, String> {
        let spec = RolloutSpec { num_envs: a.num_envs, num_steps: a.rollout_length, obs_dim: a.net.obs_dim, action: a.net.action.clone(), max_chunk_bytes: a.max_chunk_bytes, intrinsic: false };
        let layout = Layout { prefix: prefix.to_string(), ..Layout::new(&a.run_id, &spec, 0) };
        // `open`, not `open_or_create`: only the learner creates a run's services.
        let weights = node
            .service_builder(&name(prefix, "weights")?)
            .publish_subscribe::<[u8]>()
            .user_header::<WeightsHeader>()
            .open()
            .map_err(|e| format!("weights service: {e:?}"))?
            .subscriber_builder()
            .create()
            .map_err(|e| format!("weights subscriber: {e:?}"))?;
        let client = node
            .service_builder(&name(prefix, "rollouts")?)
            .request_response::<[u8], ShmAck>()
            .request_user_header::<RolloutHeader>()
            .open()
            .map_err(|e| format!("rollouts service: {e:?}"))?
            .client_builder()
            .initial_max_slice_len(layout.max_rollout_bytes)
            .create()
            .map_err(|e| format!("rollouts client: {e:?}"))?;
        let event = |what: &str| node.service_builder(&name(prefix, what)?).event().open().map_err(|e| format!("{what} event: {e:?}"));
        let ready = event("weights-ready")?.listener_builder().create().map_err(|e| format!("weights-ready listener: {e:?}"))?;
        let sent = event("rollout-sent")?.notifier_builder().create().map_err(|e| format!("rollout-sent notifier: {e:?}"))?;
        let acked = event("rollout-acked")?.listener_builder().create().map_err(|e| format!("rollout-acked listener: {e:?}"))?;
        Ok(ActorPorts { weights, client, ready, sent, acked, max_rollout_bytes: layout.max_rollout_bytes })
    }
}

/// The actor's carrier for a learner on this host: registers and beats over gRPC (a
/// [`GrpcCarrier`] inside), and moves weights and rollouts over iceoryx2 when the learner
/// offers it here; in [`ShmMode::Auto`] it falls back to gRPC's data path otherwise.
pub struct ShmCarrier {
    grpc: GrpcCarrier,
    mode: ShmMode,
    node: Option<Node<ipc::Service>>,
    ports: Option<ActorPorts>,
    assignment: Option<Assignment>,
    /// The newest policy read, and the manifest it came with.
    last: Option<Arc<PolicySnapshot>>,
    manifest: Vec<u8>,
    infos: Vec<ParamInfo>,
}

/// Longest wait for the learner's answer to a rollout.
const ACK_TIMEOUT: Duration = Duration::from_secs(60);

impl ShmCarrier {
    /// A carrier over `grpc` (the learner's control connection, with its credentials).
    pub fn new(grpc: GrpcCarrier, mode: ShmMode) -> Self {
        ShmCarrier { grpc, mode, node: None, ports: None, assignment: None, last: None, manifest: Vec::new(), infos: Vec::new() }
    }

    /// Whether the data path is shared memory now (after `register`).
    pub fn using_shm(&self) -> bool {
        self.ports.is_some()
    }

    /// The gRPC carrier underneath (status for tools).
    pub fn grpc(&mut self) -> &mut GrpcCarrier {
        &mut self.grpc
    }

    fn open_ports(&mut self, a: &Assignment) -> Result<ActorPorts, String> {
        let Some((prefix, host)) = self.grpc.shm_offer().cloned() else {
            return Err("the learner offers no shared memory".into());
        };
        let here = host_id();
        if here.is_empty() || host != here {
            return Err(format!("the learner runs on another host (boot id {host:?}, here {here:?})"));
        }
        if self.node.is_none() {
            self.node = Some(new_node("devvfs-actor")?);
        }
        let node = self.node.as_ref().ok_or("no node")?;
        ActorPorts::open(node, &prefix, a)
    }

    fn decode_weights(&mut self, h: &WeightsHeader, payload: &[u8]) -> Result<PolicySnapshot, TransportError> {
        let m = h.manifest_len as usize;
        let numel = usize::try_from(h.num_floats).map_err(|_| TransportError::Protocol("policy too large".into()))?;
        if payload.len() != m.checked_add(numel.saturating_mul(4)).unwrap_or(usize::MAX) {
            return Err(TransportError::Protocol(format!("a policy of {} bytes for a manifest of {m} and {numel} values", payload.len())));
        }
        if payload[..m] != self.manifest[..] {
            let v: Vec<(String, Vec<usize>)> = serde_json::from_slice(&payload[..m]).map_err(|e| TransportError::Protocol(format!("weights manifest: {e}")))?;
            let infos: Vec<ParamInfo> = v.into_iter().map(|(name, shape)| ParamInfo { name, shape }).collect();
            if infos.iter().map(|p| p.numel()).sum::<usize>() != numel {
                return Err(TransportError::Protocol("the weights manifest does not match the values".into()));
            }
            self.manifest = payload[..m].to_vec();
            self.infos = infos;
        }
        let mut rd = Reader { buf: &payload[m..], at: 0 };
        let params: Vec<Vec<f32>> = self.infos.iter().map(|p| rd.f32s(p.numel())).collect();
        if params.iter().flatten().any(|x| !x.is_finite()) {
            return Err(TransportError::Protocol("non-finite weights".into()));
        }
        Ok(PolicySnapshot { version: h.version, infos: self.infos.clone(), params })
    }
}

impl ActorCarrier for ShmCarrier {
    fn register(&mut self, name: &str) -> Result<Assignment, TransportError> {
        self.ports = None;
        self.last = None;
        let a = self.grpc.register(name)?;
        match self.open_ports(&a) {
            Ok(p) => {
                tracing::info!(actor = a.actor_id, "data path: iceoryx2 shared memory");
                self.ports = Some(p);
            }
            Err(e) if self.mode == ShmMode::Auto => tracing::info!(actor = a.actor_id, reason = %e, "data path: gRPC"),
            Err(e) => return Err(TransportError::Refused(format!("shared memory required: {e}"))),
        }
        self.assignment = Some(a.clone());
        Ok(a)
    }

    fn weights(&mut self, min_version: u64) -> Result<WeightsReply, TransportError> {
        if self.ports.is_none() {
            return self.grpc.weights(min_version);
        }
        if let Some(p) = self.last.as_ref().filter(|p| p.version >= min_version) {
            return Ok(WeightsReply::Policy(p.clone()));
        }
        let deadline = Instant::now() + LONG_POLL;
        loop {
            let mut newest = None;
            {
                let Some(ports) = self.ports.as_ref() else { return Err(TransportError::NotRegistered) };
                while let Some(s) = ports.weights.receive().map_err(|e| TransportError::Unavailable(format!("iceoryx2 receive: {e:?}")))? {
                    newest = Some(s);
                }
            }
            if let Some(s) = newest {
                let h = *s.user_header();
                if h.finished == 1 {
                    drop(s);
                    // gRPC says so too, and tells the learner that this actor heard it.
                    return self.grpc.weights(min_version);
                }
                if h.version >= min_version {
                    let p = Arc::new(self.decode_weights(&h, s.payload())?);
                    self.last = Some(p.clone());
                    return Ok(WeightsReply::Policy(p));
                }
            }
            let now = Instant::now();
            if now >= deadline {
                // Nothing new: make sure the learner is still there (an error to back off on).
                self.grpc.status()?;
                return Ok(WeightsReply::NotYet);
            }
            if let Some(ports) = self.ports.as_ref() {
                let _ = ports.ready.timed_wait(|_| {}, (deadline - now).min(Duration::from_millis(50)));
            }
        }
    }

    fn deliver(&mut self, rollout: &Rollout, episode_returns: &[f64]) -> Result<Delivery, TransportError> {
        let (Some(ports), Some(a)) = (self.ports.as_ref(), self.assignment.as_ref()) else {
            return self.grpc.deliver(rollout, episode_returns);
        };
        let (n, t, d) = (rollout.num_envs, rollout.num_steps, rollout.obs_dim);
        let (w, discrete) = match &rollout.actions {
            Actions::Discrete(_) => (1, true),
            Actions::Continuous(x) => (x.len() / rollout.len().max(1), false),
        };
        let k = n * t;
        let lens_ok = rollout.obs.len() == k * d
            && [rollout.log_probs.len(), rollout.values.len(), rollout.rewards.len(), rollout.truncation_values.len(), rollout.terminated.len(), rollout.truncated.len()].iter().all(|&x| x == k)
            && rollout.last_values.len() == n
            && match &rollout.actions {
                Actions::Discrete(x) => x.len() == k,
                Actions::Continuous(x) => x.len() == k * w,
            };
        if !lens_ok {
            return Err(TransportError::Protocol("the rollout's arrays do not match its sizes".into()));
        }
        let len = rollout_bytes(n, t, d, w, episode_returns.len());
        if len > ports.max_rollout_bytes {
            return Err(TransportError::Protocol(format!("a rollout of {len} bytes, the run's services hold {}", ports.max_rollout_bytes)));
        }
        let mut req = ports.client.loan_slice_uninit(len).map_err(|e| TransportError::Unavailable(format!("iceoryx2 loan: {e:?}")))?;
        *req.user_header_mut() = RolloutHeader {
            actor_id: a.actor_id,
            policy_version: rollout.policy_version,
            num_envs: n as u32,
            num_steps: t as u32,
            obs_dim: d as u32,
            action_width: w as u32,
            discrete: discrete as u32,
            num_returns: episode_returns.len() as u32,
        };
        {
            let mut wr = Writer { buf: req.payload_mut(), at: 0 };
            wr.f32s(&rollout.obs);
            match &rollout.actions {
                Actions::Discrete(x) => wr.words(x.iter().map(|v| v.to_ne_bytes())),
                Actions::Continuous(x) => wr.f32s(x),
            }
            wr.f32s(&rollout.log_probs);
            wr.f32s(&rollout.values);
            wr.f32s(&rollout.rewards);
            wr.f32s(&rollout.truncation_values);
            wr.f32s(&rollout.last_values);
            wr.words(episode_returns.iter().map(|v| v.to_ne_bytes()));
            wr.words(rollout.terminated.iter().map(|&b| [b as u8]));
            wr.words(rollout.truncated.iter().map(|&b| [b as u8]));
            debug_assert_eq!(wr.at, len);
        }
        // SAFETY: the writer above initialised all `len` bytes of the loan.
        let req = unsafe { req.assume_init() };
        let pending = req.send().map_err(|e| TransportError::Unavailable(format!("iceoryx2 send: {e:?}")))?;
        if pending.number_of_server_connections() == 0 {
            return Err(TransportError::Unavailable("no learner serves this run's rollouts".into()));
        }
        let _ = ports.sent.notify();
        let deadline = Instant::now() + ACK_TIMEOUT;
        let ack = loop {
            let got = pending.receive().map_err(|e| TransportError::Unavailable(format!("iceoryx2 receive: {e:?}")))?;
            if let Some(r) = got {
                break *r.payload();
            }
            if !pending.is_connected() {
                match pending.receive().map_err(|e| TransportError::Unavailable(format!("iceoryx2 receive: {e:?}")))? {
                    Some(r) => break *r.payload(),
                    None => return Err(TransportError::Unavailable("the learner went away before answering the rollout".into())),
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(TransportError::Unavailable(format!("no answer to the rollout within {ACK_TIMEOUT:?}")));
            }
            // Woken by the learner's rollout-acked after any actor's answer (events latch, so
            // one sent before this wait is not lost); the cap re-checks that the learner lives.
            let _ = ports.acked.timed_wait(|_| {}, (deadline - now).min(SERVE_WAIT));
        };
        if ack.accepted == 1 {
            return Ok(Delivery::Accepted { current_version: ack.current_version });
        }
        let kind = devvfs_proto::v1::RejectReason::try_from(ack.reason)
            .ok()
            .and_then(RejectKind::from_proto)
            .ok_or_else(|| TransportError::Protocol(format!("rejection with unknown reason {}", ack.reason)))?;
        let detail = String::from_utf8_lossy(&ack.detail[..(ack.detail_len as usize).min(DETAIL)]).into_owned();
        Ok(Delivery::Rejected { rejection: Rejection::new(kind, detail), current_version: ack.current_version })
    }

    fn known(&self) -> bool {
        self.grpc.known()
    }

    /// Off-policy transitions go over gRPC (the learner's ingestion queue is its backpressure).
    fn deliver_transitions(&mut self, batch: &devvfs_core::TransitionBatch) -> Result<crate::carrier::TransitionAck, TransportError> {
        self.grpc.deliver_transitions(batch)
    }

    /// Artifacts are rare and fetched once: over gRPC, with the control calls.
    fn artifact(&mut self, info: &crate::artifacts::ArtifactInfo) -> Result<Vec<u8>, TransportError> {
        self.grpc.artifact(info)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hub::HubConfig;
    use crate::HubInit;
    use devvfs_core::ActorCriticConfig;

    use devvfs_core::fixtures::rollout;

    /// A learner hub served over gRPC (control) and iceoryx2 (data) in this process; an
    /// `ShmCarrier` delivers good and malformed rollouts: the bad ones are refused with their
    /// kind, counted, and the server keeps serving.
    #[test]
    fn malformed_rollouts_over_shm_are_rejected_and_counted() {
        let (n, t, d) = (2, 16, 4);
        let net = ActorCriticConfig::mlp(d, &[8], devvfs_core::Activation::Tanh, ActionSpec::Discrete { n: 2 });
        let run_id = format!("shm-unit-{}", std::process::id());
        let cfg = HubConfig {
            run_id: run_id.clone(),
            env_id: "CartPole-v1".into(),
            env_config_json: String::new(),
            num_envs: n,
            rollout_length: t,
            seed: 0,
            net: net.clone(),
            max_chunk_bytes: 1 << 20,
            heartbeat_interval: Duration::from_millis(100),
            actor_timeout: Duration::from_secs(30),
            max_actors: 4,
            min_actors: 1,
        };
        let infos = vec![ParamInfo { name: "w".into(), shape: vec![3, 5] }, ParamInfo { name: "b".into(), shape: vec![5] }];
        let policy = PolicySnapshot { version: 0, infos: infos.clone(), params: vec![(0..15).map(|x| x as f32).collect(), vec![0.5; 5]] };
        let hub = LearnerHub::new(cfg, policy.clone(), HubInit::default());
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
        let listener = rt.block_on(tokio::net::TcpListener::bind("127.0.0.1:0")).unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let server = rt.spawn(crate::grpc::serve(hub.clone(), listener, async move {
            let _ = rx.await;
        }));
        let shm = serve_shm(hub.clone()).unwrap();
        let mut c = ShmCarrier::new(GrpcCarrier::new(&url).unwrap(), ShmMode::Require);
        let a = c.register("unit").unwrap();
        assert!(c.using_shm());
        let WeightsReply::Policy(p) = c.weights(0).unwrap() else { panic!("no policy over shm") };
        assert_eq!(*p, policy);
        let kind = |d: Delivery| match d {
            Delivery::Rejected { rejection, .. } => rejection.kind,
            other => panic!("expected a rejection, got {other:?}"),
        };
        // NaN in an observation.
        let mut bad = rollout(n, t, d, 0);
        bad.obs[7] = f32::NAN;
        assert_eq!(kind(c.deliver(&bad, &[]).unwrap()), RejectKind::NonFinite);
        // Wrong shape: one environment fewer than the run's.
        assert_eq!(kind(c.deliver(&rollout(n - 1, t, d, 0), &[]).unwrap()), RejectKind::BadShape);
        // A stale version and an action out of range.
        assert_eq!(kind(c.deliver(&rollout(n, t, d, 7), &[]).unwrap()), RejectKind::StaleVersion);
        let mut bad = rollout(n, t, d, 0);
        bad.actions = Actions::Discrete(vec![5; n * t]);
        assert_eq!(kind(c.deliver(&bad, &[]).unwrap()), RejectKind::BadShape);
        let rej = hub.rejections();
        assert_eq!((rej[&RejectKind::NonFinite], rej[&RejectKind::BadShape], rej[&RejectKind::StaleVersion]), (1, 2, 1));
        assert_eq!(hub.rollouts_via(Via::Shm), 0);
        // A good one is still taken, over shared memory, and a new policy reaches the actor.
        let good = rollout(n, t, d, 0);
        assert_eq!(c.deliver(&good, &[3.0, 4.5]).unwrap(), Delivery::Accepted { current_version: 0 });
        assert_eq!(hub.rollouts_via(Via::Shm), 1);
        let stop = AtomicBool::new(false);
        let round = hub.wait_round(&stop).unwrap();
        assert_eq!(round.rollouts, vec![(a.actor_id, good)]);
        assert_eq!(round.episode_returns, vec![3.0, 4.5]);
        let next = PolicySnapshot { version: 1, infos, params: vec![vec![-1.0; 15], vec![2.0; 5]] };
        hub.publish(next.clone(), 1, (n * t) as u64, &round.episode_returns);
        let WeightsReply::Policy(p) = c.weights(1).unwrap() else { panic!("no new policy") };
        assert_eq!(*p, next);
        assert_eq!(hub.status().rollouts_shm, 1);
        drop(c);
        shm.stop();
        let _ = tx.send(());
        let _ = rt.block_on(server);
    }
}
