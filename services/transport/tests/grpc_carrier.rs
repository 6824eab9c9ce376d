//! The gRPC carrier against a real server on 127.0.0.1: weights round trip, accepted
//! rollouts, and typed, counted rejections (stale version, duplicate, NaN, unknown actor).

use std::time::Duration;

use devvfs_core::Rollout;
use devvfs_core::{ActionSpec, ActorCriticConfig, Actions, Activation, ParamInfo};
use devvfs_transport::{serve, ActorCarrier, Delivery, GrpcCarrier, HubConfig, HubInit, LearnerHub, PolicySnapshot, RejectKind, WeightsReply};

/// A rollout of this run's shape (2 environments x 4 steps of 3 observations) from `version`.
fn rollout(version: u64) -> Rollout {
    devvfs_core::fixtures::rollout(2, 4, 3, version)
}

#[test]
fn grpc_carrier_round_trips_and_rejects_with_typed_reasons() {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    let net = ActorCriticConfig::mlp(3, &[4], Activation::Tanh, ActionSpec::Discrete { n: 2 });
    let cfg = HubConfig {
        run_id: "test-run".into(),
        env_id: "CartPole-v1".into(),
        num_envs: 2,
        rollout_length: 4,
        seed: 0,
        net,
        max_chunk_bytes: 1 << 20,
        heartbeat_interval: Duration::from_millis(100),
        actor_timeout: Duration::from_secs(5),
        max_actors: 4,
        min_actors: 1,
    };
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
