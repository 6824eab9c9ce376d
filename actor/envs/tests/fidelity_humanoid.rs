//! Humanoid-v4 and Humanoid-v5 against Gymnasium 1.4.0 itself (through actor/envs/tests/reference/
//! gym_rollout.py): every observation value and reward within 1e-6 relative (no absolute slack),
//! terminated/truncated exact, over several seeds, random (25% beyond the bounds) and scripted
//! actions, 300 steps with unseeded resets after each episode end; v5 and v4 with non-default
//! kwargs too. Besides the tolerance, each rollout reports how many values are not bit-identical
//! (observations compared after f32 rounding of Gymnasium's float64, rewards as float64): the same
//! libmujoco runs the same calls in the same order, so none should be, and the tests require that.
//! (Reading Gymnasium's numbers back exactly needs serde_json's `float_roundtrip`, which the
//! workspace enables; without it serde_json's parser is off by one ulp now and then, which showed
//! up here as a few values in 100,000 within tolerance but not bit-identical.)
//! Plus bad input, bad configuration, the state round trip, `info()` and a no-allocation check.

mod common;

use common::{assert_refuses, reference_rollout, replay, spoilt, ActionJson, Record, Rollout, Tolerance};
use devvfs_envs::humanoid::{self, Humanoid, HumanoidConfig, HumanoidVersion};
use devvfs_envs::rng::NumpyRng;
use devvfs_envs::{Action, Env, EnvError, Space, TimeLimit};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::process::Command;

const TOL: Tolerance = Tolerance { atol: 0.0, rtol: 1e-6 };
const SEEDS: [u64; 3] = [0, 1, 42];
const STEPS: usize = 300;

// ---- allocation counting (per thread, so parallel tests do not disturb it) ----------------------

struct CountingAlloc;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count_allocation() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_allocation();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

// ---- helpers ----------------------------------------------------------------------------------

fn config(version: HumanoidVersion, kwargs_json: &str) -> HumanoidConfig {
    let mut config = HumanoidConfig::from_json(kwargs_json).expect("kwargs");
    config.version = version;
    config.validate().expect("valid config");
    config
}

#[derive(Debug, Default)]
struct Exactness {
    records: usize,
    episodes: usize,
    obs_values: usize,
    obs_not_bitwise: usize,
    rewards_not_bitwise: usize,
    max_rel_obs: f64,
    max_rel_reward: f64,
}

fn rel(ours: f64, theirs: f64) -> f64 {
    if ours == theirs {
        0.0
    } else {
        (ours - theirs).abs() / theirs.abs()
    }
}

/// Replays `rollout` a second time, counting values that are not bit-identical to Gymnasium's.
fn exactness(env: &mut dyn Env, rollout: &Rollout) -> Exactness {
    let mut obs = vec![0f32; env.observation_space().flat_dim()];
    let mut e = Exactness { records: rollout.records.len(), ..Default::default() };
    for record in &rollout.records {
        let theirs = match record {
            Record::Reset { reset, obs: theirs } => {
                env.reset(*reset, &mut obs).unwrap();
                e.episodes += 1;
                theirs
            }
            Record::Step { action, obs: theirs, reward, .. } => {
                let ActionJson::Continuous(a) = action else { panic!("continuous action expected") };
                let step = env.step(Action::Continuous(a), &mut obs).unwrap();
                if step.reward.to_bits() != reward.to_bits() {
                    e.rewards_not_bitwise += 1;
                }
                e.max_rel_reward = e.max_rel_reward.max(rel(step.reward, *reward));
                theirs
            }
        };
        for (&o, &t) in obs.iter().zip(theirs) {
            e.obs_values += 1;
            if o.to_bits() != (t as f32).to_bits() {
                e.obs_not_bitwise += 1;
            }
            e.max_rel_obs = e.max_rel_obs.max(rel(o as f64, t));
        }
    }
    e
}

fn check_against_gymnasium(version: HumanoidVersion, kwargs_json: &str, seed: u64, mode: &str) {
    let config = config(version, kwargs_json);
    let id = version.id();
    let rollout = reference_rollout(id, seed, STEPS, mode, kwargs_json);
    assert_eq!(rollout.env_id, id);
    let mut env = humanoid::make(config.clone()).unwrap();
    if let Err(e) = replay(&mut env, &rollout, TOL) {
        panic!("{id} {kwargs_json} seed {seed} {mode}: {e}");
    }
    let mut env = humanoid::make(config).unwrap();
    let e = exactness(&mut env, &rollout);
    eprintln!(
        "{id} {kwargs_json} seed {seed} {mode}: {} records, {} episodes; max relative difference \
         obs {:e}, reward {:e}; not bit-identical: {} of {} obs values, {} rewards",
        e.records,
        e.episodes,
        e.max_rel_obs,
        e.max_rel_reward,
        e.obs_not_bitwise,
        e.obs_values,
        e.rewards_not_bitwise
    );
    assert!(
        e.obs_not_bitwise == 0 && e.rewards_not_bitwise == 0,
        "{id} {kwargs_json} seed {seed} {mode}: within tolerance but not bit-identical: {e:?}"
    );
}

/// [`check_against_gymnasium`] with each of `kwargs_json` from each `(seed, mode)` of `runs`.
fn check_runs(version: HumanoidVersion, kwargs_json: &[&str], runs: &[(u64, &str)]) {
    for kwargs in kwargs_json {
        for &(seed, mode) in runs {
            check_against_gymnasium(version, kwargs, seed, mode);
        }
    }
}

/// Every seed of [`SEEDS`], with random and with scripted actions.
fn every_seed_both_modes() -> Vec<(u64, &'static str)> {
    SEEDS.iter().flat_map(|&seed| [(seed, "random"), (seed, "scripted")]).collect()
}

/// Actions drawn 25% beyond the bounds, as gym_rollout.py's random mode does.
fn random_actions(seed: u64, n: usize) -> Vec<Vec<f32>> {
    let mut rng = NumpyRng::from_seed(seed);
    (0..n).map(|_| (0..17).map(|_| rng.uniform(-0.6, 0.6) as f32).collect()).collect()
}

// ---- fidelity -----------------------------------------------------------------------------------

#[test]
fn v4_matches_gymnasium() {
    check_runs(HumanoidVersion::V4, &["{}"], &every_seed_both_modes());
}

#[test]
fn v5_matches_gymnasium() {
    check_runs(HumanoidVersion::V5, &["{}"], &every_seed_both_modes());
}

#[test]
fn v5_with_kwargs_matches_gymnasium() {
    let kwargs = [
        r#"{"reset_noise_scale": 0.1, "ctrl_cost_weight": 0.3}"#,
        concat!(
            r#"{"forward_reward_weight": 2.0, "contact_cost_weight": 1e-5, "healthy_reward": 3.0, "#,
            r#""healthy_z_range": [0.8, 2.1], "reset_noise_scale": 0.05}"#
        ),
        // Episodes of 300 steps, mostly on the ground; the contact cost is clipped on both sides.
        concat!(
            r#"{"terminate_when_unhealthy": false, "exclude_current_positions_from_observation": false, "#,
            r#""include_cinert_in_observation": false, "include_cfrc_ext_in_observation": false, "#,
            r#""contact_cost_range": [0.001, 0.05], "contact_cost_weight": 1e-4, "frame_skip": 4}"#
        ),
        concat!(
            r#"{"include_cvel_in_observation": false, "include_qfrc_actuator_in_observation": false, "#,
            r#""ctrl_cost_weight": 0.0}"#
        ),
    ];
    check_runs(HumanoidVersion::V5, &kwargs, &[(3, "random"), (4, "scripted")]);
}

#[test]
fn v4_with_kwargs_matches_gymnasium() {
    let kwargs = [
        r#"{"reset_noise_scale": 0.1, "ctrl_cost_weight": 0.3, "forward_reward_weight": 0.5}"#,
        concat!(
            r#"{"terminate_when_unhealthy": false, "exclude_current_positions_from_observation": false, "#,
            r#""healthy_z_range": [1.1, 1.9]}"#
        ),
    ];
    check_runs(HumanoidVersion::V4, &kwargs, &[(5, "random"), (6, "scripted")]);
}

/// `info()` against Gymnasium's info dict after a reset and a few steps.
#[test]
fn info_matches_gymnasium() {
    let script = r#"
import json, sys, warnings
warnings.filterwarnings("ignore")
import numpy as np, gymnasium as gym
out = []
for env_id in ["Humanoid-v4", "Humanoid-v5"]:
    env = gym.make(env_id)
    _, info = env.reset(seed=11)
    infos = [info]
    for t in range(5):
        a = (0.4 * np.sin(0.3 * t + np.arange(17))).astype(np.float32)
        infos.append(env.step(a)[4])
    flat = []
    for info in infos:
        d = {}
        for k, v in info.items():
            v = np.asarray(v, dtype=np.float64)
            if v.ndim == 0:
                d[k] = float(v)
            else:
                for i, x in enumerate(v):
                    d[f"{k}[{i}]"] = float(x)
        flat.append(d)
    out.append(flat)
json.dump(out, sys.stdout)
"#;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new(root.join(".venv/bin/python")).args(["-c", script]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let theirs: Vec<Vec<serde_json::Map<String, serde_json::Value>>> =
        serde_json::from_slice(&out.stdout).unwrap();
    for (version, theirs) in [HumanoidVersion::V4, HumanoidVersion::V5].into_iter().zip(theirs) {
        let mut env = humanoid::make(HumanoidConfig { version, ..Default::default() }).unwrap();
        let mut obs = vec![0f32; env.observation_space().flat_dim()];
        env.reset(Some(11), &mut obs).unwrap();
        for (t, theirs) in theirs.iter().enumerate() {
            if t > 0 {
                let a: Vec<f32> =
                    (0..17).map(|i| (0.4 * (0.3 * (t - 1) as f64 + i as f64).sin()) as f32).collect();
                env.step(Action::Continuous(&a), &mut obs).unwrap();
            }
            let ours = env.info();
            // (serde_json's map is sorted, so the keys are compared as sets.)
            let mut names: Vec<&str> = ours.iter().map(|(k, _)| *k).collect();
            names.sort_unstable();
            let their_names: Vec<&str> = theirs.keys().map(|k| k.as_str()).collect();
            assert_eq!(names, their_names, "{} info keys at record {t}", version.id());
            for (k, v) in ours {
                let w = theirs[k].as_f64().unwrap();
                // distance_from_origin: numpy's norm goes through BLAS ddot; all else is exact.
                let tol = if k == "distance_from_origin" { 1e-15 } else { 0.0 };
                assert!(
                    rel(v, w) <= tol,
                    "{} info {k} at record {t}: {v:e} vs Gymnasium's {w:e}",
                    version.id()
                );
            }
        }
    }
}

// ---- spaces, ids, bad input ----------------------------------------------------------------------

#[test]
fn ids_and_spaces() {
    let cases: [(&str, usize); 5] = [
        (r#"{"version": "v4"}"#, 376),
        (r#"{"version": "v4", "exclude_current_positions_from_observation": false}"#, 378),
        (r#"{}"#, 348),
        (r#"{"exclude_current_positions_from_observation": false}"#, 350),
        (
            r#"{"include_cinert_in_observation": false, "include_cfrc_ext_in_observation": false}"#,
            348 - 130 - 78,
        ),
    ];
    for (json, dim) in cases {
        let env = Humanoid::new(HumanoidConfig::from_json(json).unwrap()).unwrap();
        assert_eq!(env.observation_space().flat_dim(), dim, "{json}");
        assert_eq!(env.action_space(), &Space::uniform_box(17, -0.4, 0.4));
        assert_eq!(env.id(), if json.contains("v4") { "Humanoid-v4" } else { "Humanoid-v5" });
    }
    let env = humanoid::make(HumanoidConfig::v4()).unwrap();
    assert_eq!(env.max_episode_steps(), 1000);
    let h = env.inner();
    assert_eq!(h.body_names()[1], "torso");
    assert_eq!(h.body_id("left_foot"), Some(9));
    assert_eq!(h.geom_names()[0], "floor");
    assert_eq!(h.geom_types()[0], 0); // plane
    assert_eq!(h.geom_types().len(), h.geom_xpos().len());
    assert_eq!(h.body_xpos().len(), 14);
    assert!((h.dt() - 0.015).abs() < 1e-15);
}

#[test]
fn bad_actions_are_errors_and_change_nothing() {
    let mut env = humanoid::make(HumanoidConfig::v5()).unwrap();
    let mut obs = vec![0f32; 348];
    let good = [0.1f32; 17];
    assert_eq!(env.step(Action::Continuous(&good), &mut obs), Err(EnvError::NotReset));
    env.reset(Some(0), &mut obs).unwrap();
    env.step(Action::Continuous(&good), &mut obs).unwrap();
    let before = env.state();
    let obs_before = obs.clone();
    let mut nan = good;
    nan[3] = f32::NAN;
    let mut inf = good;
    inf[16] = f32::INFINITY;
    let mut neg_inf = good;
    neg_inf[0] = f32::NEG_INFINITY;
    assert_eq!(
        env.step(Action::Continuous(&good[..16]), &mut obs),
        Err(EnvError::ActionLength { expected: 17, got: 16 })
    );
    assert_eq!(
        env.step(Action::Continuous(&[0.0; 18]), &mut obs),
        Err(EnvError::ActionLength { expected: 17, got: 18 })
    );
    assert!(matches!(
        env.step(Action::Continuous(&nan), &mut obs),
        Err(EnvError::ActionNotFinite { index: 3, .. })
    ));
    assert!(matches!(
        env.step(Action::Continuous(&inf), &mut obs),
        Err(EnvError::ActionNotFinite { index: 16, .. })
    ));
    assert!(matches!(
        env.step(Action::Continuous(&neg_inf), &mut obs),
        Err(EnvError::ActionNotFinite { index: 0, .. })
    ));
    assert!(matches!(env.step(Action::Discrete(1), &mut obs), Err(EnvError::ActionKind { .. })));
    let mut short = vec![0f32; 347];
    assert_eq!(
        env.step(Action::Continuous(&good), &mut short),
        Err(EnvError::ObservationBuffer { expected: 348, got: 347 })
    );
    assert_eq!(env.reset(None, &mut short), Err(EnvError::ObservationBuffer { expected: 348, got: 347 }));
    assert_eq!(env.state(), before, "a refused action changed the state");
    assert_eq!(obs, obs_before, "a refused action wrote the observation");
}

#[test]
fn bad_configs_are_errors() {
    let bad = [
        (r#"{"frame_skip": 0}"#, "frame_skip"),
        (r#"{"ctrl_cost_weight": -0.1}"#, "ctrl_cost_weight"),
        (r#"{"contact_cost_weight": -1}"#, "contact_cost_weight"),
        (r#"{"reset_noise_scale": -0.01}"#, "reset_noise_scale"),
        (r#"{"healthy_z_range": [2.0, 1.0]}"#, "healthy_z_range"),
        (r#"{"healthy_z_range": [1.0, 1.0]}"#, "healthy_z_range"),
        (r#"{"contact_cost_range": [1.0, 0.0]}"#, "contact_cost_range"),
        (r#"{"version": "v4", "contact_cost_weight": 1e-6}"#, "contact_cost_weight"),
        (r#"{"version": "v4", "frame_skip": 4}"#, "frame_skip"),
        (r#"{"version": "v4", "include_cvel_in_observation": false}"#, "include_cvel_in_observation"),
        (r#"{"xml_file": "humanoid.xml"}"#, "xml_file"),
        (r#"{"version": "v3"}"#, "v3"),
        (r#"{"ctrl_cost_weight": "big"}"#, "big"),
    ];
    for (json, field) in bad {
        match HumanoidConfig::from_json(json) {
            Err(EnvError::Config(message)) => assert!(message.contains(field), "{json}: {message}"),
            other => panic!("{json}: expected a Config error, got {other:?}"),
        }
    }
    // Non-finite values cannot come through JSON; through the struct they are refused too.
    for config in [
        HumanoidConfig { forward_reward_weight: f64::NAN, ..Default::default() },
        HumanoidConfig { healthy_reward: f64::INFINITY, ..Default::default() },
        HumanoidConfig { reset_noise_scale: f64::NAN, ..Default::default() },
        HumanoidConfig { healthy_z_range: (f64::NAN, 2.0), ..Default::default() },
    ] {
        assert!(matches!(Humanoid::new(config), Err(EnvError::Config(_))));
    }
    // Unbounded contact-cost bounds are written as null.
    let c = HumanoidConfig::from_json(r#"{"contact_cost_range": [null, 3.5]}"#).unwrap();
    assert_eq!(c.contact_cost_range, (f64::NEG_INFINITY, 3.5));
    let json = serde_json::to_string(&HumanoidConfig::v5()).unwrap();
    assert_eq!(HumanoidConfig::from_json(&json).unwrap(), HumanoidConfig::v5());
}

// ---- state --------------------------------------------------------------------------------------

/// state() from one environment, set_state() on a fresh one, the same actions (with unseeded
/// resets at episode ends, so the random stream is part of it): identical observations, rewards,
/// flags and info, bit for bit, including the observation set_state writes.
#[test]
fn state_round_trip_continues_exactly() {
    for version in [HumanoidVersion::V4, HumanoidVersion::V5] {
        let config = HumanoidConfig { version, ..Default::default() };
        let mut a = humanoid::make(config.clone()).unwrap();
        let dim = a.observation_space().flat_dim();
        let (mut obs_a, mut obs_b) = (vec![0f32; dim], vec![0f32; dim]);
        let actions = random_actions(99, 400);
        a.reset(Some(21), &mut obs_a).unwrap();
        for act in &actions[..37] {
            if a.step(Action::Continuous(act), &mut obs_a).unwrap().terminated {
                a.reset(None, &mut obs_a).unwrap();
            }
        }
        let state = a.state();
        let mut b: TimeLimit<Humanoid> = humanoid::make(config).unwrap();
        b.set_state(&state, &mut obs_b).unwrap();
        assert_eq!(obs_a, obs_b, "{}: the observation set_state wrote", version.id());
        assert_eq!(a.info(), b.info());
        assert_eq!(b.state(), state);
        let mut episodes = 0;
        for act in &actions[37..] {
            let sa = a.step(Action::Continuous(act), &mut obs_a).unwrap();
            let sb = b.step(Action::Continuous(act), &mut obs_b).unwrap();
            assert_eq!(obs_a, obs_b);
            assert_eq!(sa.reward.to_bits(), sb.reward.to_bits());
            assert_eq!((sa.terminated, sa.truncated), (sb.terminated, sb.truncated));
            assert_eq!(a.info(), b.info());
            if sa.terminated {
                a.reset(None, &mut obs_a).unwrap();
                b.reset(None, &mut obs_b).unwrap();
                assert_eq!(obs_a, obs_b, "after an unseeded reset");
                episodes += 1;
            }
        }
        assert!(episodes > 0, "the round trip should cross an episode end");
        assert_eq!(a.state(), b.state());
    }
}

#[test]
fn bad_states_are_errors() {
    let mut v5 = Humanoid::new(HumanoidConfig::v5()).unwrap();
    let mut v4 = Humanoid::new(HumanoidConfig::v4()).unwrap();
    let mut obs = vec![0f32; 348];
    v5.reset(Some(1), &mut obs).unwrap();
    let state = v5.state();
    assert_refuses(&mut v4, [state.clone()], &mut [0f32; 376]);
    let short = spoilt(&state, |s| s.data.truncate(s.data.len() - 1));
    let nan = spoilt(&state, |s| s.data[5] = f64::NAN);
    let flag = spoilt(&state, |s| s.data[0] = 0.5);
    assert_refuses(&mut v5, [short, nan, flag], &mut obs);
    assert_eq!(v5.state(), state, "a refused state changed the environment");
    // A state taken before any reset restores to "not reset".
    let fresh = Humanoid::new(HumanoidConfig::v5()).unwrap().state();
    v5.set_state(&fresh, &mut obs).unwrap();
    assert_eq!(v5.step(Action::Continuous(&[0.0; 17]), &mut obs), Err(EnvError::NotReset));
}

#[test]
fn reset_to_sets_the_joint_state() {
    let mut env = Humanoid::new(HumanoidConfig::v5()).unwrap();
    let mut obs = vec![0f32; 348];
    let mut qpos = env.model().qpos0().to_vec();
    qpos[2] = 1.3;
    let qvel = vec![0.01; 23];
    env.reset_to(&qpos, &qvel, &mut obs).unwrap();
    assert_eq!(env.qpos(), &qpos[..]);
    assert_eq!(env.torso_height(), 1.3);
    assert_eq!(obs[0], 1.3f32);
    env.step(Action::Continuous(&[0.0; 17]), &mut obs).unwrap();
    assert!(matches!(env.reset_to(&qpos[..23], &qvel, &mut obs), Err(EnvError::State(_))));
}

// ---- performance properties -------------------------------------------------------------------

#[test]
fn step_does_not_allocate() {
    let mut env = humanoid::make(HumanoidConfig::v5()).unwrap();
    let mut obs = vec![0f32; 348];
    let actions = random_actions(5, 200);
    env.reset(Some(0), &mut obs).unwrap();
    let before = allocations();
    for act in &actions {
        if env.step(Action::Continuous(act), &mut obs).unwrap().terminated {
            env.reset(None, &mut obs).unwrap();
        }
    }
    assert_eq!(allocations() - before, 0, "step/reset allocated");
}

/// Rough single-core rate: `cargo test --release --test fidelity_humanoid -- --ignored --nocapture`.
/// Two environments run the very same trajectory (same actions, same resets), one through `step`,
/// one through `set_ctrl` + `step_physics_only`, in alternating chunks of the same steps; the
/// median over chunks of each rate and of the per-chunk ratio keeps other processes on the
/// machine mostly out of the comparison.
#[test]
#[ignore]
fn throughput() {
    use std::time::Instant;
    let (rounds, chunk) = (40, 500);
    let actions = random_actions(8, 1000);
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    for version in [HumanoidVersion::V4, HumanoidVersion::V5] {
        let config = HumanoidConfig { version, ..Default::default() };
        let (mut a, mut b) = (humanoid::make(config.clone()).unwrap(), humanoid::make(config).unwrap());
        let mut obs = vec![0f32; a.observation_space().flat_dim()];
        a.reset(Some(0), &mut obs).unwrap();
        b.reset(Some(0), &mut obs).unwrap();
        let (mut env_rates, mut physics_rates, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
        let mut i = 0;
        for _ in 0..rounds {
            let t = Instant::now();
            for k in 0..chunk {
                let s = a.step(Action::Continuous(&actions[(i + k) % 1000]), &mut obs).unwrap();
                if s.terminated || s.truncated {
                    a.reset(None, &mut obs).unwrap();
                }
            }
            let env_rate = chunk as f64 / t.elapsed().as_secs_f64();
            let t = Instant::now();
            for k in 0..chunk {
                let h = b.inner_mut();
                h.set_ctrl(&actions[(i + k) % 1000]).unwrap();
                h.step_physics_only();
                if h.is_terminated() {
                    b.reset(None, &mut obs).unwrap();
                }
            }
            let physics_rate = chunk as f64 / t.elapsed().as_secs_f64();
            env_rates.push(env_rate);
            physics_rates.push(physics_rate);
            ratios.push(env_rate / physics_rate);
            i += chunk;
        }
        eprintln!(
            "{}: env {:.0} steps/s, step_physics_only {:.0} steps/s (medians), median ratio {:.3}",
            version.id(),
            median(&mut env_rates),
            median(&mut physics_rates),
            median(&mut ratios)
        );
    }
}
