//! The gRPC carrier against a real server on 127.0.0.1: weights round trip, accepted
//! rollouts, and typed, counted rejections (stale version, duplicate, NaN, unknown actor);
//! run artifacts fetched in chunks over gRPC and in process, verified by SHA-256.

use std::time::Duration;

use devvfs_core::Rollout;
use devvfs_core::{ActionSpec, ActorCriticConfig, Actions, Activation, ParamInfo};
use devvfs_transport::{serve, ActorCarrier, Delivery, GrpcCarrier, HubConfig, HubInit, InProcCarrier, LearnerHub, PolicySnapshot, RejectKind, TransportError, WeightsReply};

/// A rollout of this run's shape (2 environments x 4 steps of 3 observations) from `version`.
fn rollout(version: u64) -> Rollout {
    devvfs_core::fixtures::rollout(2, 4, 3, version)
}

/// This test run's hub config (2 environments x 4 steps, chunks of at most `max_chunk_bytes`).
fn config(max_chunk_bytes: usize) -> HubConfig {
    let net = ActorCriticConfig::mlp(3, &[4], Activation::Tanh, ActionSpec::Discrete { n: 2 });
    HubConfig {
        run_id: "test-run".into(),
        env_id: "CartPole-v1".into(),
        env_config_json: String::new(),
        num_envs: 2,
        rollout_length: 4,
        seed: 0,
        net,
        max_chunk_bytes,
        heartbeat_interval: Duration::from_millis(100),
        actor_timeout: Duration::from_secs(5),
        max_actors: 4,
        min_actors: 1,
    }
}

#[test]
fn grpc_carrier_round_trips_and_rejects_with_typed_reasons() {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    let cfg = HubConfig { env_config_json: r#"{"sutton_barto_reward":true}"#.into(), ..config(1 << 20) };
    let policy = PolicySnapshot { version: 0, infos: vec![ParamInfo { name: "w".into(), shape: vec![2, 3] }], params: vec![vec![0.5, -1.0, 2.0, 0.0, 1.0, 3.0]] };
    let hub = LearnerHub::new(cfg, policy.clone(), HubInit::default());
    let listener = rt.block_on(tokio::net::TcpListener::bind("127.0.0.1:0")).unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let server = rt.spawn(serve(hub.clone(), listener, async move {
        let _ = rx.await;
    }));

    let mut c = GrpcCarrier::new(&url).unwrap();
    let a = c.register("t").unwrap();
    assert_eq!((a.run_id.as_str(), a.num_envs, a.rollout_length), ("test-run", 2, 4));
    assert_eq!(a.env_kwargs().unwrap(), serde_json::json!({"sutton_barto_reward": true}), "the environment's keyword arguments travel");
    match c.weights(0).unwrap() {
        WeightsReply::Policy(p) => assert_eq!(*p, policy),
        other => panic!("{other:?}"),
    }
    assert_eq!(c.deliver(&rollout(0), &[3.0]).unwrap(), Delivery::Accepted { current_version: 0 });
    let kind = |d: Delivery| match d {
        Delivery::Rejected { rejection, .. } => rejection.kind,
        other => panic!("{other:?}"),
    };
    assert_eq!(kind(c.deliver(&rollout(0), &[]).unwrap()), RejectKind::Duplicate);
    assert_eq!(kind(c.deliver(&rollout(7), &[]).unwrap()), RejectKind::StaleVersion);
    let mut bad = rollout(0);
    bad.rewards[3] = f32::NAN;
    // A second actor (the first already delivered for version 0).
    let mut c2 = GrpcCarrier::new(&url).unwrap();
    c2.register("t2").unwrap();
    assert_eq!(kind(c2.deliver(&bad, &[]).unwrap()), RejectKind::NonFinite);
    let mut wrong = rollout(0);
    wrong.actions = Actions::Discrete(vec![5; 8]);
    assert_eq!(kind(c2.deliver(&wrong, &[]).unwrap()), RejectKind::BadShape);
    let st = c.status().unwrap();
    assert_eq!(st.live_actors, 2);
    let total: u64 = st.rejections.iter().map(|r| r.count).sum();
    assert_eq!(total, 4, "{:?}", st.rejections);
    // The run ends: a weights request is told so.
    hub.finish();
    assert!(matches!(c.weights(1).unwrap(), WeightsReply::Finished));
    let _ = tx.send(());
    rt.block_on(async { tokio::time::timeout(Duration::from_secs(5), server).await }).unwrap().unwrap().unwrap();
}

#[test]
fn artifacts_travel_in_chunks_and_are_verified() {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    let policy = PolicySnapshot { version: 0, infos: vec![ParamInfo { name: "w".into(), shape: vec![1] }], params: vec![vec![0.0]] };
    // Chunks of 4 KiB: the 10000-byte file takes three.
    let hub = LearnerHub::new(config(4096), policy, HubInit::default());
    let data: Vec<u8> = (0..10_000u32).map(|i| (i % 253) as u8).collect();
    let info = hub.add_artifact("skills/a/model.safetensors", data.clone().into()).unwrap();
    assert_eq!(info.size, 10_000);
    assert_eq!(info.sha256, devvfs_transport::artifacts::sha256_hex(&data));
    assert!(matches!(hub.add_artifact("skills/a/model.safetensors", vec![1].into()), Err(TransportError::Refused(_))), "a name is served once");
    let listener = rt.block_on(tokio::net::TcpListener::bind("127.0.0.1:0")).unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let server = rt.spawn(serve(hub.clone(), listener, async move {
        let _ = rx.await;
    }));

    let mut g = GrpcCarrier::new(&url).unwrap();
    let mut p = InProcCarrier::new(hub.clone());
    assert!(matches!(g.artifact(&info), Err(TransportError::NotRegistered)));
    for c in [&mut g as &mut dyn ActorCarrier, &mut p] {
        let a = c.register("t").unwrap();
        assert_eq!(a.artifacts, vec![info.clone()], "the manifest");
        assert_eq!(c.artifact(&info).unwrap(), data);
        // A manifest that does not match what the learner sends is refused.
        let mut wrong = info.clone();
        wrong.sha256 = devvfs_transport::artifacts::sha256_hex(b"other");
        match c.artifact(&wrong) {
            Err(TransportError::Artifact { detail, .. }) => assert!(detail.contains("SHA-256"), "{detail}"),
            other => panic!("{other:?}"),
        }
        let mut unknown = info.clone();
        unknown.name = "skills/b/meta.json".into();
        match c.artifact(&unknown) {
            Err(TransportError::Refused(m)) => assert!(m.contains("no artifact named \"skills/b/meta.json\""), "{m}"),
            other => panic!("{other:?}"),
        }
    }
    let _ = tx.send(());
    rt.block_on(async { tokio::time::timeout(Duration::from_secs(5), server).await }).unwrap().unwrap().unwrap();
}
