//! The distributed round loop with the in-process carrier: two actor threads (the same
//! `run_actor` as the `actor` binary) and the learner's `run_rounds` (the same as the
//! `learner` binary) train CartPole-v1 in one process.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use devvfs_actor::{run_actor, ActorOptions};
use devvfs_learner::{hub_config, hub_init, new_run, run_rounds, snapshot, ActorLimits, RoundsEnd};
use devvfs_transport::{InProcCarrier, LearnerHub};

#[test]
fn two_inproc_actors_train_cartpole_in_synchronous_rounds() {
    let t0 = std::time::Instant::now();
    let (mut ppo, mut state) = new_run("CartPole-v1", "zoo", 3, None, None, None).unwrap();
    // 2 actors x 8 envs x 32 steps = 512 steps per update; 40 updates.
    state.run.total_timesteps = 40 * 512;
    let limits = ActorLimits { heartbeat_interval: Duration::from_millis(100), actor_timeout: Duration::from_secs(5), max_actors: 8, min_actors: 2 };
    let cfg = hub_config(&state, ppo.config.rollout_length, ppo.net_config().clone(), limits);
    let hub = LearnerHub::new(cfg, snapshot(&ppo, &state.norm), hub_init(&ppo, &state));
    let actors: Vec<_> = (0..2)
        .map(|i| {
            let hub = hub.clone();
            std::thread::spawn(move || {
                let mut c = InProcCarrier::new(hub);
                let opts = ActorOptions { name: format!("inproc-{i}"), give_up_after: Duration::from_secs(20), ..ActorOptions::default() };
                run_actor(&mut c, &opts, &AtomicBool::new(false))
            })
        })
        .collect();
    let stop = Arc::new(AtomicBool::new(false));
    let mut reports = Vec::new();
    let end = run_rounds(&mut ppo, &mut state, &hub, None, 0, &stop, |r| reports.push(r.clone())).unwrap();
    hub.finish();
    assert_eq!(end, RoundsEnd::Done);
    for a in actors {
        let s = a.join().unwrap().unwrap();
        assert!(s.finished && s.delivered >= 20, "{s:?}");
    }
    assert_eq!(ppo.state().policy_version, 40);
    assert!(reports.iter().all(|r| r.actors.len() == 2), "every round had both actors");
    let last = reports.last().unwrap().mean_return.unwrap();
    eprintln!("in-process distributed CartPole: mean return {last:.1} after {} updates, {:.1}s", reports.len(), t0.elapsed().as_secs_f64());
    // A random policy averages about 22 on CartPole-v1.
    assert!(last > 60.0, "mean return {last}");
    assert!(hub.rejections().is_empty(), "{:?}", hub.rejections());
}
