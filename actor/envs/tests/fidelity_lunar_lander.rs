//! LunarLander-v3 (discrete, continuous, with wind) against Gymnasium 1.4.0, step by step, from
//! the same seeds; bad input; clipping; the state round trip.
//!
//! # Engine: why `third_party/wrapped2d` matters here
//!
//! Gymnasium's Box2D is pybox2d 2.3.10, which bundles Box2D **2.3.0**; crates.io's `wrapped2d`
//! 0.4.2 bundles Box2D **2.3.1**. Diffing the two source trees (pybox2d's sdist against
//! wrapped2d's `Box2D/`), the only change on a code path LunarLander reaches is
//! `b2Sweep::Advance` (b2Math.h), used by continuous collision (time of impact) when a body would
//! otherwise pass into the ground within a step:
//!
//! ```text
//! 2.3.0 (Gymnasium): c0 = (1.0f - beta) * c0 + beta * c;   a0 = (1.0f - beta) * a0 + beta * a;
//! 2.3.1 (wrapped2d): c0 += beta * (c - c0);                 a0 += beta * (a - a0);
//! ```
//!
//! Algebraically equal, rounded differently in f32. (The other differences are the polygon
//! welding in `b2PolygonShape::Set`, a no-op for these convex shapes; polygon-polygon collision,
//! which the lander never does; a damping formula that is the identity at zero damping;
//! `g_blockSolve`, on by default; a contact search in `SetTransform`, never called; extra manifold
//! outputs; debug drawing.) The workspace builds `third_party/wrapped2d`, a copy altered to the
//! 2.3.0 formula (its PYBOX2D.md). With it every rollout below matches Gymnasium bit for bit:
//! observations and rewards, 29 rollouts of 600 steps, wind and custom gravity included
//! (measured with the tolerance set to 0). With crates.io's unaltered wrapped2d the rollouts are
//! bit-exact until a rollout's first time-of-impact event, after which the ~1e-7 difference grows
//! through the contacts: 6 of the 29 rollouts then left 1e-4 on the reward (100 x a distance), by
//! up to 2.8e-4, and the others drifted by up to 4.4e-5 in the observation. A failure here after a
//! ground impact most likely means that patch is not in effect.
mod common;

use common::lander::heuristic;
use common::{assert_refuses, reference_rollout, replay, spoilt, Tolerance};
use devvfs_envs::lunar_lander::{LunarLander, LunarLanderConfig};
use devvfs_envs::{Action, Env, EnvError};

const TOL: Tolerance = Tolerance { atol: 1e-4, rtol: 0.0 };
const SEEDS: [u64; 3] = [0, 7, 12345];
const STEPS: usize = 600;

const ENGINE_NOTE: &str = "if the first difference follows a ground impact, check that the workspace builds \
third_party/wrapped2d (Box2D's b2Sweep::Advance altered to the 2.3.0 formula Gymnasium's pybox2d uses; see this file's header)";

/// Replays Gymnasium's rollouts of each (seed, mode) on `make(config)`; panics listing every
/// rollout that leaves the tolerance.
fn check(gym_id: &str, kwargs: &str, config: LunarLanderConfig, seeds: &[u64], modes: &[&str]) {
    let mut failures = Vec::new();
    for &seed in seeds {
        for &mode in modes {
            let rollout = reference_rollout(gym_id, seed, STEPS, mode, kwargs);
            let mut env = LunarLander::make(config.clone()).unwrap();
            match replay(&mut env, &rollout, TOL) {
                Ok(worst) => {
                    eprintln!("{gym_id} {kwargs} seed {seed} {mode}: largest observation difference {worst:e}")
                }
                Err(e) => failures.push(format!("{gym_id} {kwargs} seed {seed} {mode}: {e}")),
            }
        }
    }
    assert!(failures.is_empty(), "{}\n({ENGINE_NOTE})", failures.join("\n"));
}

#[test]
fn discrete_matches_gymnasium() {
    check("LunarLander-v3", "{}", LunarLanderConfig::default(), &SEEDS, &["random", "scripted"]);
}

#[test]
fn continuous_matches_gymnasium() {
    let config = LunarLanderConfig { continuous: true, ..Default::default() };
    check("LunarLanderContinuous-v3", "{}", config.clone(), &SEEDS, &["random", "scripted"]);
    // The same class through the other spelling.
    check("LunarLander-v3", r#"{"continuous": true}"#, config, &[3], &["random"]);
}

#[test]
fn wind_matches_gymnasium() {
    let wind = LunarLanderConfig { enable_wind: true, ..Default::default() };
    check("LunarLander-v3", r#"{"enable_wind": true}"#, wind.clone(), &SEEDS, &["random", "scripted"]);
    let continuous = LunarLanderConfig { continuous: true, ..wind };
    check("LunarLanderContinuous-v3", r#"{"enable_wind": true}"#, continuous, &[1, 2], &["random", "scripted"]);
    let custom = LunarLanderConfig {
        continuous: false,
        gravity: -7.5,
        enable_wind: true,
        wind_power: 5.0,
        turbulence_power: 0.5,
    };
    let kwargs = r#"{"gravity": -7.5, "enable_wind": true, "wind_power": 5.0, "turbulence_power": 0.5}"#;
    check("LunarLander-v3", kwargs, custom, &[4, 5], &["random", "scripted"]);
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut obs = [0f32; 8];
    let mut discrete = LunarLander::make(LunarLanderConfig::default()).unwrap();
    assert_eq!(discrete.step(Action::Discrete(0), &mut obs), Err(EnvError::NotReset));
    discrete.reset(Some(1), &mut obs).unwrap();
    let before = discrete.state();
    assert_eq!(discrete.step(Action::Discrete(4), &mut obs), Err(EnvError::ActionOutOfRange { action: 4, n: 4 }));
    assert!(matches!(discrete.step(Action::Continuous(&[0.0, 0.0]), &mut obs), Err(EnvError::ActionKind { .. })));
    assert!(matches!(discrete.step(Action::Discrete(1), &mut [0f32; 7]), Err(EnvError::ObservationBuffer { .. })));
    assert!(matches!(discrete.reset(Some(1), &mut [0f32; 9]), Err(EnvError::ObservationBuffer { .. })));
    assert_eq!(discrete.state(), before, "a rejected call must not touch the environment");

    let mut continuous = LunarLander::make(LunarLanderConfig { continuous: true, ..Default::default() }).unwrap();
    assert_eq!(continuous.step(Action::Continuous(&[0.0, 0.0]), &mut obs), Err(EnvError::NotReset));
    continuous.reset(Some(2), &mut obs).unwrap();
    let before = continuous.state();
    assert_eq!(
        continuous.step(Action::Continuous(&[0.5]), &mut obs),
        Err(EnvError::ActionLength { expected: 2, got: 1 })
    );
    assert_eq!(
        continuous.step(Action::Continuous(&[0.5, 0.0, 1.0]), &mut obs),
        Err(EnvError::ActionLength { expected: 2, got: 3 })
    );
    assert!(matches!(
        continuous.step(Action::Continuous(&[f32::NAN, 0.0]), &mut obs),
        Err(EnvError::ActionNotFinite { index: 0, .. })
    ));
    assert!(matches!(
        continuous.step(Action::Continuous(&[0.0, f32::INFINITY]), &mut obs),
        Err(EnvError::ActionNotFinite { index: 1, .. })
    ));
    assert!(matches!(
        continuous.step(Action::Continuous(&[f32::NEG_INFINITY, 0.0]), &mut obs),
        Err(EnvError::ActionNotFinite { index: 0, .. })
    ));
    assert!(matches!(continuous.step(Action::Discrete(2), &mut obs), Err(EnvError::ActionKind { .. })));
    assert_eq!(continuous.state(), before, "a rejected action must not step the environment");

    // Gymnasium asserts -12 < gravity < 0; we return the error instead.
    for gravity in [0.0, -12.0, 1.0, -20.0, f64::NAN, f64::NEG_INFINITY] {
        match LunarLander::new(LunarLanderConfig { gravity, ..Default::default() }) {
            Err(EnvError::Config(msg)) => assert!(msg.contains("gravity") && msg.contains("-12"), "{msg}"),
            other => panic!("gravity {gravity}: {:?}", other.err()),
        }
    }
    for (wind_power, turbulence_power) in [(f64::NAN, 1.5), (15.0, f64::INFINITY)] {
        let config = LunarLanderConfig { enable_wind: true, wind_power, turbulence_power, ..Default::default() };
        assert!(matches!(LunarLander::make(config), Err(EnvError::Config(_))));
    }
    // Outside the recommended ranges Gymnasium only warns, and so do we accept.
    assert!(
        LunarLander::new(LunarLanderConfig { wind_power: 25.0, turbulence_power: 3.0, ..Default::default() }).is_ok()
    );

    // set_state refuses foreign or malformed states.
    let mut other = LunarLander::new(LunarLanderConfig::default()).unwrap();
    assert!(
        matches!(other.set_state(&before, &mut obs), Err(EnvError::State(_))),
        "continuous state into discrete env"
    );
    let state = discrete.state();
    let short = spoilt(&state, |s| s.data.truncate(s.data.len() - 1));
    let nan = spoilt(&state, |s| s.data[11] = f64::NAN);
    let flag = spoilt(&state, |s| s.data[30] = 0.5);
    let not_reset = LunarLander::new(LunarLanderConfig::default()).unwrap().state();
    assert_refuses(&mut other, [short, nan, flag, not_reset], &mut obs);
    assert_eq!(other.step(Action::Discrete(0), &mut obs), Err(EnvError::NotReset), "failed restores leave it unreset");
}

#[test]
fn continuous_actions_are_clipped() {
    let config = LunarLanderConfig { continuous: true, ..Default::default() };
    let (mut a, mut b) = (LunarLander::make(config.clone()).unwrap(), LunarLander::make(config).unwrap());
    let (mut oa, mut ob) = ([0f32; 8], [0f32; 8]);
    a.reset(Some(11), &mut oa).unwrap();
    b.reset(Some(11), &mut ob).unwrap();
    for (wild, tame) in [([5.0f32, -7.0], [1.0f32, -1.0]), ([-3.0, 2.0], [-1.0, 1.0]), ([1.5, 0.2], [1.0, 0.2])] {
        let sa = a.step(Action::Continuous(&wild), &mut oa).unwrap();
        let sb = b.step(Action::Continuous(&tame), &mut ob).unwrap();
        assert_eq!((oa, sa), (ob, sb), "{wild:?} must act as {tame:?}");
    }
    // From a restored mid-flight state too.
    let state = a.state();
    b.set_state(&state, &mut ob).unwrap();
    let sa = a.step(Action::Continuous(&[2.5, 0.7]), &mut oa).unwrap();
    let sb = b.step(Action::Continuous(&[1.0, 0.7]), &mut ob).unwrap();
    assert_eq!((oa, sa), (ob, sb));
}

/// Runs `env` from `reset(seed)` with the heuristic until `stop` says so; returns the last
/// observation (`None` if the episode ended first).
fn fly(env: &mut dyn Env, seed: u64, stop: impl Fn(usize, &[f32; 8]) -> bool) -> Option<[f32; 8]> {
    let mut obs = [0f32; 8];
    env.reset(Some(seed), &mut obs).unwrap();
    for t in 0.. {
        if stop(t, &obs) {
            return Some(obs);
        }
        let step = env.step(Action::Discrete(heuristic(&obs)), &mut obs).unwrap();
        if step.terminated || step.truncated {
            return None;
        }
    }
    unreachable!()
}

/// Steps both environments with the heuristic (driven by `a`'s observation) for `n` steps or until
/// either episode ends; returns the largest observation and reward differences, the number of
/// steps, and whether both episodes ended together (or neither did).
fn follow(a: &mut dyn Env, b: &mut dyn Env, mut obs: [f32; 8], n: usize) -> (f64, f64, usize, bool) {
    let mut ob = [0f32; 8];
    let (mut worst_obs, mut worst_reward) = (0f64, 0f64);
    for t in 0..n {
        let action = Action::Discrete(heuristic(&obs));
        let sa = a.step(action, &mut obs).unwrap();
        let sb = b.step(action, &mut ob).unwrap();
        for (x, y) in obs.iter().zip(ob.iter()) {
            worst_obs = worst_obs.max((*x as f64 - *y as f64).abs());
        }
        worst_reward = worst_reward.max((sa.reward - sb.reward).abs());
        let (ea, eb) = (sa.terminated || sa.truncated, sb.terminated || sb.truncated);
        if ea || eb {
            return (worst_obs, worst_reward, t + 1, (sa.terminated, sa.truncated) == (sb.terminated, sb.truncated));
        }
    }
    (worst_obs, worst_reward, n, true)
}

/// Where a restore is tried: mid-flight (step 40), and at touchdown (the first step with both
/// legs on the ground, the hardest moment: the impact is being absorbed).
fn restore_points() -> [(&'static str, Box<dyn Fn(usize, &[f32; 8]) -> bool>); 2] {
    [("in flight", Box::new(|t, _| t == 40)), ("at touchdown", Box::new(|_, o| o[6] == 1.0 && o[7] == 1.0))]
}

#[test]
fn state_round_trips_exactly() {
    for continuous in [false, true] {
        let config = LunarLanderConfig { continuous, enable_wind: continuous, ..Default::default() };
        for (name, stop) in restore_points() {
            let mut a = LunarLander::make(config.clone()).unwrap();
            let mut b = LunarLander::make(config.clone()).unwrap();
            let mut ob = [0f32; 8];
            let obs = if continuous {
                // The continuous env driven by the discrete heuristic's choices, as throttles.
                let mut obs = [0f32; 8];
                a.reset(Some(21), &mut obs).unwrap();
                for t in 0.. {
                    if stop(t, &obs) {
                        break;
                    }
                    let act = match heuristic(&obs) {
                        2 => [1.0, 0.0],
                        1 => [0.0, -1.0],
                        3 => [0.0, 1.0],
                        _ => [-1.0, 0.0],
                    };
                    let step = a.step(Action::Continuous(&act), &mut obs).unwrap();
                    assert!(!step.terminated, "continuous episode ended before the restore point {name}");
                }
                obs
            } else {
                fly(&mut a, 21, stop).expect("the heuristic reaches the restore point")
            };
            let state = a.state();
            b.set_state(&state, &mut ob).unwrap();
            assert_eq!(ob, obs, "{name}: set_state writes the state's observation");
            assert_eq!(b.state(), state, "{name}: state() after set_state gives the same state back");
            if continuous {
                // Continue with fixed throttles; exactness is what matters here.
                let mut oa = obs;
                for t in 0..300 {
                    let act = [((t % 7) as f32 - 3.0) / 3.0, ((t % 5) as f32 - 2.0) / 2.0];
                    let sa = a.step(Action::Continuous(&act), &mut oa).unwrap();
                    let sb = b.step(Action::Continuous(&act), &mut ob).unwrap();
                    assert_eq!((oa, sa), (ob, sb), "continuous, restored {name}, step {t}");
                    if sa.terminated || sa.truncated {
                        break;
                    }
                }
            } else {
                let (dobs, drew, n, same_end) = follow(&mut a, &mut b, obs, 1000);
                eprintln!("restored {name}: {n} steps to the episode's end, differences {dobs:e} / {drew:e}");
                // The replay rebuilds Box2D's hidden state too (warm starts, contact order, sleep
                // timers): the restored episode is the original, bit for bit, to its end.
                assert!(dobs == 0.0 && drew == 0.0 && same_end, "restored {name}: {dobs:e} {drew:e} {same_end}");
            }
        }
    }
}

#[test]
fn snapshot_only_restore_is_close() {
    // Without the replay section (as from an episode longer than 1000 steps, or a hand-made
    // state) set_state builds a fresh world from the snapshot: Box2D's warm-start impulses,
    // contact order and sleep timers start from zero.
    let config = LunarLanderConfig::default();
    for (name, stop) in restore_points() {
        let mut a = LunarLander::make(config.clone()).unwrap();
        let mut b = LunarLander::make(config.clone()).unwrap();
        let mut ob = [0f32; 8];
        let obs = fly(&mut a, 21, stop).expect("the heuristic reaches the restore point");
        let mut state = a.state();
        state.data.truncate(devvfs_envs::lunar_lander::STATE_LEN);
        b.set_state(&state, &mut ob).unwrap();
        assert_eq!(ob, obs, "{name}: the snapshot's observation");
        let mut back = b.state();
        back.data.truncate(devvfs_envs::lunar_lander::STATE_LEN);
        assert_eq!(back, state, "{name}: positions, angles and velocities restore exactly");
        let (dobs, drew, n, same_end) = follow(&mut a, &mut b, obs, 50);
        eprintln!("snapshot-only restore {name}: over {n} steps, differences {dobs:e} / {drew:e}, same end {same_end}");
        // Measured (seed 21): in flight 4.8e-7 in the observation over 50 steps, rewards within
        // 1.4e-5 (the legs' joint solve starts without its warm start, and 180 iterations make
        // up for it). At touchdown the contacts' warm-start impulses carry the impact, and a
        // fresh world solves it differently: the angular velocity observation differs by up to
        // ~0.17 and rewards by ~1.4 in the first steps, and the episode falls asleep (+100)
        // later, since the sleep timer restarts (up to 0.5 s, 25 steps). Hence the exact replay.
        let bound = if name == "in flight" { 1e-5 } else { 0.5 };
        assert!(dobs < bound, "snapshot-only restore {name}: observation differs by {dobs:e}");
    }

    // A state whose snapshot was edited no longer replays to itself: the snapshot wins.
    let mut a = LunarLander::make(LunarLanderConfig::default()).unwrap();
    let mut ob = [0f32; 8];
    fly(&mut a, 3, |t, _| t == 10).unwrap();
    let mut state = a.state();
    state.data[14] += 0.5; // lander velocity x
    let mut b = LunarLander::make(LunarLanderConfig::default()).unwrap();
    b.set_state(&state, &mut ob).unwrap();
    let back = b.state();
    assert_eq!(back.data.len(), devvfs_envs::lunar_lander::STATE_LEN, "no replay for an edited state");
    assert_eq!(back.data[..], state.data[..devvfs_envs::lunar_lander::STATE_LEN]);
}

/// A rough single-core rate: `cargo test --release -p devvfs-actor --test fidelity_lunar_lander
/// -- --ignored --nocapture throughput`.
#[test]
#[ignore]
fn throughput() {
    use std::time::Instant;
    let mut env = LunarLander::new(LunarLanderConfig::default()).unwrap();
    let mut obs = [0f32; 8];
    let mut lengths = Vec::new();
    let (mut steps, mut x) = (0usize, 12345u64);
    let start = Instant::now();
    let mut step_time = std::time::Duration::ZERO;
    for seed in 0..300u64 {
        env.reset(Some(seed), &mut obs).unwrap();
        let t0 = Instant::now();
        let mut n = 0;
        loop {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let step = env.step(Action::Discrete((x % 4) as u32), &mut obs).unwrap();
            n += 1;
            if step.terminated || n == 1000 {
                break;
            }
        }
        step_time += t0.elapsed();
        steps += n;
        lengths.push(n);
    }
    let total = start.elapsed();
    eprintln!(
        "step(): {steps} steps, {:.0} steps/s counting only steps, {:.0} steps/s with resets",
        steps as f64 / step_time.as_secs_f64(),
        steps as f64 / total.as_secs_f64()
    );
    // Box2D alone over episodes of the same lengths (no engine impulses, so the lander falls
    // and lands instead of following the random actions: a comparable mix of flight and contact).
    let mut physics_time = std::time::Duration::ZERO;
    for (seed, &n) in lengths.iter().enumerate() {
        env.reset(Some(seed as u64), &mut obs).unwrap();
        let t0 = Instant::now();
        for _ in 0..n {
            env.step_physics_only();
        }
        physics_time += t0.elapsed();
    }
    eprintln!("step_physics_only(): {:.0} steps/s", steps as f64 / physics_time.as_secs_f64());
}
