//! Fault tests over the real `learner` and `actor` binaries on 127.0.0.1 (gRPC; `--no-shm`):
//! the learner killed with SIGKILL mid-run and resumed from its checkpoint, a slow learner
//! that holds its actors back while every process's memory stays flat, and malformed rollouts
//! from a raw gRPC client refused, counted and logged while a real actor trains on. Every wait
//! is bounded; processes die with the test.

use std::time::Duration;

use devvfs_core::fixtures::rollout;
use devvfs_e2e::{bin, free_port, log_field, test_dir, vm_rss_kib, Carrier, Cluster, LearnerArgs, S};
use devvfs_proto::v1::learner_client::LearnerClient;
use devvfs_proto::v1::{Dtype, HeartbeatRequest, PushAck, RegisterRequest, RejectReason, RunAssignment, TrajectoryChunk};
use devvfs_transport::codec::{f32_tensor, rollout_to_chunks, ChunkHeader};
use serde_json::Value;
use tonic::codegen::{tokio_stream, Bytes};
use tonic::transport::Channel;

/// Environment steps of one actor's rollout with CartPole-v1's zoo preset (8 envs x 32 steps).
const ROLLOUT_STEPS: u64 = 256;

fn newest_checkpoint(out: &std::path::Path) -> u64 {
    std::fs::read_dir(out.join("checkpoints"))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.strip_prefix("update-")?.parse::<u64>().ok())
        .max()
        .expect("a checkpoint")
}

fn ids(line: &Value) -> Vec<u64> {
    line["actors"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect()
}

#[test]
fn learner_killed_mid_run_resumes_from_its_checkpoint() {
    let out = test_dir("learner-kill9");
    // The restarted learner comes back on the same address, so the running actor finds it.
    let listen = format!("127.0.0.1:{}", free_port());
    let total_updates = 16u64;
    let budget = (total_updates * ROLLOUT_STEPS).to_string();
    let common = ["--actor-timeout-s", "1.5", "--no-shm"];
    // 150 ms per update (fault injection) so that the kill lands between two checkpoints.
    let mut args = vec!["--env", "CartPole-v1", "--seed", "3", "--steps", &budget, "--checkpoint-every", "4", "--update-delay-ms", "150"];
    args.extend(common);
    let mut c = Cluster::start(&out, LearnerArgs::new(&args).listen(&listen), &[], Carrier::Auto);
    c.add_actor("a", Carrier::Auto, &["--max-backoff-s", "0.5"]);
    let killed_at = c.wait_status(60 * S, "an update past a checkpoint", |s| s.updates >= 5 && s.updates % 4 != 0).updates;
    c.learner.kill();
    let before = c.progress();
    let ck = newest_checkpoint(&out);
    assert!(ck >= 4 && ck % 4 == 0 && ck <= before.len() as u64, "checkpoint {ck}, {} progress lines, killed at update {killed_at}", before.len());
    let meta: Value = serde_json::from_str(&std::fs::read_to_string(out.join("checkpoints").join(format!("update-{ck:08}")).join("meta.json")).unwrap()).unwrap();
    let d = &meta["runner"]["distributed"];
    let (ck_steps, next_id) = (d["steps"].as_u64().unwrap(), d["next_actor_id"].as_u64().unwrap());
    assert_eq!(ck_steps, ck * ROLLOUT_STEPS, "one actor's rollout per update");
    assert!(next_id >= 1, "the actor's registration is in the checkpoint");
    let lost = before.len() as u64 - ck;

    c.resume(LearnerArgs::new(&common).listen(&listen), &[], Carrier::Auto);
    c.learner_finishes(90 * S);
    c.actors_finish(30 * S);

    let lines = c.progress();
    let updates: Vec<u64> = lines.iter().map(|l| l["update"].as_u64().unwrap()).collect();
    assert_eq!(updates, (1..=total_updates).collect::<Vec<_>>(), "one line per update: the {lost} lost after the checkpoint were dropped");
    let versions: Vec<u64> = lines.iter().map(|l| l["policy_version"].as_u64().unwrap()).collect();
    assert_eq!(versions, updates, "contiguous policy versions across the crash");
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["steps"].as_u64().unwrap(), (i as u64 + 1) * ROLLOUT_STEPS, "step count of update {}", i + 1);
    }
    let resumed = &lines[ck as usize..];
    assert_eq!(resumed[0]["steps"].as_u64().unwrap(), ck_steps + ROLLOUT_STEPS, "the first resumed update continues from the checkpoint's steps");
    assert!(lines[..ck as usize].iter().all(|l| ids(l).iter().all(|&id| id < next_id)));
    assert!(resumed.iter().all(|l| ids(l).iter().all(|&id| id >= next_id)), "actor ids continue after the checkpoint's next_actor_id {next_id}");
    // Registrations, as the actor logged them: ids never reused, seeds = seed + 1000 * id.
    let log = c.stderr("actor-a");
    let regs: Vec<(u64, u64)> =
        log.lines().filter(|l| l.contains("registered env=")).map(|l| (log_field(l, " actor=").expect("actor id"), log_field(l, "seed=").expect("seed"))).collect();
    assert!(regs.len() >= 2, "registered before and after the crash: {regs:?}");
    assert!(regs.iter().all(|&(id, seed)| seed == 3 + 1000 * id), "{regs:?}");
    assert!(regs.windows(2).all(|w| w[1].0 > w[0].0), "{regs:?}");
    let (last_id, _) = *regs.last().unwrap();
    assert!(last_id >= next_id && ids(resumed.last().unwrap()) == vec![last_id], "{regs:?}");
    eprintln!("kill -9 at update {killed_at}: checkpoint {ck}, {lost} progress line(s) dropped, registrations {regs:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn slow_learner_holds_actors_back_and_memory_stays_flat() {
    let out = test_dir("slow-learner");
    let total_updates = 36u64;
    let delay_ms = 250u64;
    let budget = (total_updates * 2 * ROLLOUT_STEPS).to_string();
    let delay = delay_ms.to_string();
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "4", "--steps", &budget, "--min-actors", "2", "--update-delay-ms", &delay, "--no-shm"]);
    let mut c = Cluster::start(&out, learner, &["a", "b"], Carrier::Auto);
    let pids = [c.learner.pid(), c.actors[0].pid(), c.actors[1].pid()];
    // Memory after a warm-up (allocator arenas, burn's first passes, connections).
    const WARM_UP_UPDATES: u64 = 8;
    let mut base: Option<[u64; 3]> = None;
    let mut peak = [0u64; 3];
    let (mut max_inbox, mut max_assembling, mut max_inflight, mut max_steps_per_s) = (0u32, 0u32, 0u32, 0f64);
    let mut last = None;
    let t = std::time::Instant::now();
    while c.learner.running() {
        assert!(t.elapsed() < 120 * S, "the slow learner did not finish in 120 s");
        if let Ok(s) = c.status() {
            max_inbox = max_inbox.max(s.inbox_depth);
            max_assembling = max_assembling.max(s.assembling_streams);
            max_inflight = max_inflight.max(s.inflight_pushes);
            if s.updates >= 2 {
                max_steps_per_s = max_steps_per_s.max(s.env_steps_per_s);
                // Each update takes at least `delay_ms` (the learner sleeps), whatever the machine.
                assert!(s.updates_per_s <= 1000.0 / delay_ms as f64 + 0.5, "updates/s {} with {delay_ms} ms per update", s.updates_per_s);
            }
            if s.updates >= WARM_UP_UPDATES {
                let rss = pids.map(|p| vm_rss_kib(p).unwrap_or(0));
                if rss.iter().all(|&r| r > 0) {
                    let b0 = *base.get_or_insert(rss);
                    for i in 0..3 {
                        peak[i] = peak[i].max(rss[i].saturating_sub(b0[i]));
                    }
                }
            }
            last = Some(s);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    c.learner_finishes(10 * S);
    c.actors_finish(20 * S);
    let base = base.expect("memory sampled after the warm-up");
    eprintln!("VmRSS after warm-up (KiB) learner/a/b: {base:?}, growth at most {peak:?}; max inbox {max_inbox}, assembling {max_assembling}, in flight {max_inflight} (sampled; high-water marks {} / {} / {}); steps/s up to {max_steps_per_s:.0}", last.as_ref().map_or(0, |s| s.max_inbox_depth), last.as_ref().map_or(0, |s| s.max_assembling_streams), last.as_ref().map_or(0, |s| s.max_inflight_pushes));
    // An actor that kept collecting while the learner sleeps would pile up rollouts of about
    // 10 KB each at its collection speed (hundreds per second: several MB/s, tens of MB over
    // the ~8 s measured), in its own memory or in the learner's; measured growth here is a few
    // hundred KiB on processes of 12-16 MiB. 8 MiB leaves room for allocator noise and breaks
    // under an unbounded queue (it would not catch a slow leak of one rollout per update).
    for (i, who) in ["learner", "actor a", "actor b"].iter().enumerate() {
        assert!(peak[i] < 8 * 1024, "{who}'s VmRSS grew by {} KiB after the warm-up", peak[i]);
    }
    // Bounded queues: one rollout per actor waiting, one stream per actor being assembled, one
    // push per actor in flight (an actor pushes one rollout, then waits for the next policy).
    let last = last.expect("a status");
    assert!(max_inbox <= 2 && last.max_inbox_depth <= 2, "inbox depth {max_inbox} / {}", last.max_inbox_depth);
    assert!(max_assembling <= 2 && last.max_assembling_streams <= 2, "assembling {max_assembling} / {}", last.max_assembling_streams);
    assert!(max_inflight <= 2 && last.max_inflight_pushes <= 2, "in-flight pushes {max_inflight} / {}", last.max_inflight_pushes);
    assert!(max_steps_per_s > 0.0, "env steps/s while training");
    assert!(last.max_policy_lag <= last.allowed_policy_lag);
    assert!(last.rejections.is_empty(), "no rollout refused: {:?}", last.rejections);
    assert!(last.rollouts_accepted <= 2 * (last.updates + 1), "{} rollouts accepted for {} updates", last.rollouts_accepted, last.updates);
    assert!(last.bytes_received >= last.rollouts_accepted * 8 * 32 * 16, "{} bytes for {} rollouts", last.bytes_received, last.rollouts_accepted);
    // Held back: every update took exactly one rollout of each actor.
    let lines = c.progress();
    assert_eq!(lines.len() as u64, total_updates);
    assert!(lines.iter().all(|l| ids(l).len() == 2), "both actors in every round");
    for label in ["actor-a", "actor-b"] {
        let log = c.stderr(label);
        let delivered = log.lines().find(|l| l.contains("actor done")).and_then(|l| log_field(l, "delivered=")).expect("the actor's summary");
        assert!(delivered <= total_updates + 1, "{label} delivered {delivered} rollouts for {total_updates} updates");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The chunks of one rollout from actor `a`, spoilt as `kind` says (Unspecified: well formed).
fn chunks(kind: RejectReason, a: &RunAssignment, obs_dim: usize, version: u64, allowed_lag: u64) -> Vec<TrajectoryChunk> {
    let (n, t) = (a.num_envs as usize, a.rollout_length as usize);
    let mut r = rollout(n, t, obs_dim, version);
    let mut h = ChunkHeader { run_id: a.run_id.clone(), actor_id: a.actor_id, rollout_seq: 0 };
    match kind {
        RejectReason::NonFinite => r.obs[3] = f32::NAN,
        RejectReason::StaleVersion => r.policy_version = version - allowed_lag - 1,
        RejectReason::UnknownRun => h.run_id = "no-such-run".into(),
        RejectReason::UnknownActor => h.actor_id = 999_999,
        _ => {}
    }
    let mut c = rollout_to_chunks(&r, &[], &h, a.max_chunk_bytes as usize);
    let c0 = &mut c[0];
    let steps = c0.obs.as_ref().unwrap().shape[0] as usize;
    match kind {
        RejectReason::BadShape => c0.obs = Some(f32_tensor(&[steps, n, obs_dim + 1], &vec![0.0; steps * n * (obs_dim + 1)])),
        RejectReason::BadDtype => c0.rewards.as_mut().unwrap().dtype = Dtype::F64 as i32,
        RejectReason::Oversized => c0.obs.as_mut().unwrap().data = Bytes::from(vec![0u8; a.max_chunk_bytes as usize + 4096]),
        _ => {}
    }
    c
}

async fn push(client: &mut LearnerClient<Channel>, chunks: Vec<TrajectoryChunk>) -> PushAck {
    let mut req = tonic::Request::new(tokio_stream::iter(chunks));
    req.set_timeout(Duration::from_secs(20));
    client.push_rollout(req).await.expect("the learner answers a push").into_inner()
}

#[test]
fn malformed_chunks_are_refused_counted_and_logged() {
    let out = test_dir("malformed");
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "5", "--steps", "10000000", "--actor-timeout-s", "1.5", "--no-shm"]);
    let mut c = Cluster::start(&out, learner, &["real"], Carrier::Auto);
    let url = c.url.clone();
    let allowed_lag = c.wait_status(60 * S, "3 updates", |s| s.policy_version >= 3).allowed_policy_lag;
    let kinds = [
        RejectReason::UnknownRun,
        RejectReason::UnknownActor,
        RejectReason::StaleVersion,
        RejectReason::BadShape,
        RejectReason::BadDtype,
        RejectReason::NonFinite,
        RejectReason::Oversized,
    ];
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let (raw, version, accepted, others) = rt.block_on(async {
        let mut client = LearnerClient::connect(url.clone()).await.expect("connect");
        let reg = RegisterRequest { run_id: String::new(), actor_name: "raw-bad".into(), protocol_version: devvfs_proto::PROTOCOL_VERSION };
        let a = client.register(reg).await.expect("register").into_inner();
        let obs_dim = serde_json::from_str::<Value>(&a.net_config_json).unwrap()["obs_dim"].as_u64().unwrap() as usize;
        // While this registered actor has not delivered, the round (and so the version) waits
        // for it; it can move once, if an update was under way when it registered.
        let mut version = a.policy_version;
        for kind in kinds {
            client.heartbeat(HeartbeatRequest { run_id: a.run_id.clone(), actor_id: a.actor_id }).await.expect("heartbeat");
            let mut tries = 0;
            let ack = loop {
                let ack = push(&mut client, chunks(kind, &a, obs_dim, version, allowed_lag)).await;
                let moved = ack.current_version != version;
                version = ack.current_version;
                if ack.reason == RejectReason::StaleVersion as i32 && kind != RejectReason::StaleVersion && moved && tries < 3 {
                    tries += 1;
                    continue;
                }
                break ack;
            };
            assert!(!ack.accepted, "{kind:?} accepted");
            assert_eq!(ack.reason, kind as i32, "{kind:?} refused as {:?}: {}", RejectReason::try_from(ack.reason), ack.detail);
            assert!(!ack.detail.is_empty());
        }
        // The same good rollout pushed six times at once: one is taken, none is buffered. If the
        // version moved on meanwhile (all six stale, as in a loaded CI run), again at the new one.
        let mut acks: Vec<PushAck> = Vec::new();
        for _ in 0..3 {
            client.heartbeat(HeartbeatRequest { run_id: a.run_id.clone(), actor_id: a.actor_id }).await.expect("heartbeat");
            let good = chunks(RejectReason::Unspecified, &a, obs_dim, version, allowed_lag);
            let pushes: Vec<_> = (0..6)
                .map(|_| {
                    let (mut c, g) = (client.clone(), good.clone());
                    tokio::spawn(async move { push(&mut c, g).await })
                })
                .collect();
            acks.clear();
            for p in pushes {
                acks.push(p.await.unwrap());
            }
            let newest = acks.iter().map(|k| k.current_version).max().unwrap_or(version);
            if acks.iter().all(|k| k.reason == RejectReason::StaleVersion as i32) && newest != version {
                version = newest;
                continue;
            }
            break;
        }
        let accepted = acks.iter().filter(|k| k.accepted).count();
        let others: Vec<i32> = acks.iter().filter(|k| !k.accepted).map(|k| k.reason).collect();
        (a, version, accepted, others)
    });
    assert_eq!(accepted, 1, "exactly one of six concurrent pushes of one rollout is taken: {others:?}");
    assert!(others.iter().all(|&r| r == RejectReason::Duplicate as i32 || r == RejectReason::StaleVersion as i32), "{others:?}");
    // The raw actor falls silent and is dropped; the real one trains on.
    let s = c.wait_status(30 * S, "the real actor to train on alone", |s| s.live_actors == 1 && s.actors_timed_out >= 1 && s.policy_version >= version + 3 && s.last_round_actors == 1);
    assert!(c.learner.running() && c.actor("real").running(), "learner and real actor are up");
    let count = |k: RejectReason| s.rejections.iter().find(|r| r.reason == k as i32).map(|r| r.count).unwrap_or(0);
    for k in kinds {
        assert!(count(k) >= 1, "{k:?} counted in GetStatus: {:?}", s.rejections);
    }
    assert!(s.max_policy_lag <= s.allowed_policy_lag && s.last_policy_lag <= s.allowed_policy_lag, "lag {} / {}", s.max_policy_lag, s.allowed_policy_lag);
    assert!(s.max_assembling_streams <= 2, "one stream per registered actor: {}", s.max_assembling_streams);
    assert!(s.max_inbox_depth <= 2, "one rollout per live actor: {}", s.max_inbox_depth);
    assert!(s.bytes_received > (1 << 20), "the oversized chunk's bytes are counted: {}", s.bytes_received);
    // The same numbers for a person: `learner --status-of URL`.
    let o = std::process::Command::new(bin("learner")).args(["--status-of", &url]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert!(j["env_steps_per_s"].as_f64().unwrap() > 0.0, "{j}");
    assert!(j["updates_per_s"].as_f64().unwrap() > 0.0, "{j}");
    for name in ["unknown_run", "unknown_actor", "stale_version", "bad_shape", "bad_dtype", "non_finite", "oversized"] {
        assert!(j["rejections"][name].as_u64().unwrap_or(0) >= 1, "{name} in {j}");
    }
    assert!(j["live_actors"].as_u64() == Some(1) && j["rollouts_accepted"].as_u64().unwrap() >= 4, "{j}");
    // The learner logged each refusal with the sender.
    let log = c.stderr("learner");
    let refusals: Vec<&str> = log.lines().filter(|l| l.contains("rejected a rollout")).collect();
    for k in kinds {
        let sender = if k == RejectReason::UnknownActor { "actor=999999".to_string() } else { format!("actor={}", raw.actor_id) };
        assert!(refusals.iter().any(|l| l.contains(&sender) && l.contains(&format!("kind={k:?}"))), "no log line names {sender} for {k:?}:\n{}", refusals.join("\n"));
    }
    assert!(refusals.iter().any(|l| l.contains("raw-bad")), "the sender's name is logged");
    c.stop_learner();
    drop(c);
    let _ = std::fs::remove_dir_all(&out);
}
