//! The Humanoid rise tasks (mujoco/humanoid_rise.rs) and the COM stability margin: every entry
//! builds from the crawl posture with its observation; the upright, goals and distance rewards
//! are their formulas; forward motion and the goals are recorded once reached; the support
//! margin is a signed distance to the contacts' hull; a state taken and restored continues
//! exactly; bad kwargs are typed errors.

use devvfs_envs::mujoco::humanoid::support_margin;
use devvfs_envs::mujoco::humanoid_rise::{RiseTask, RISE_MAX_EPISODE_STEPS, SUB_POSTURES};
use devvfs_envs::mujoco::humanoid_tasks::HUMANOID_OBS_DIM;
use devvfs_envs::mujoco::postures;
use devvfs_envs::spec::Success;
use devvfs_envs::{registry, Action, Env, EnvError};
use serde_json::{json, Value};

const SELECTOR: &str = "Humanoid-Rise-Selector-v0";
const SPARSE: &str = "Humanoid-Rise-Sparse-v0";
const GOALS: &str = "Humanoid-Rise-IntermediateGoals-v0";
const DISTANCE: &str = "Humanoid-Rise-Distance-v0";

fn make(id: &str, kwargs: Value) -> Box<dyn Env> {
    registry::make_with(id, &kwargs).unwrap()
}

fn info(env: &dyn Env, key: &str) -> f64 {
    env.info().into_iter().find(|(k, _)| *k == key).unwrap_or_else(|| panic!("no info {key}")).1
}

fn action(t: usize) -> Vec<f32> {
    (0..17).map(|j| 0.4 * ((t * 5 + j * 3) as f32 * 0.29).sin()).collect()
}

#[test]
fn every_rise_entry_starts_at_the_crawl_with_its_observation() {
    let crawl = postures::load("crawl").unwrap();
    for task in RiseTask::all() {
        let id = task.id();
        let spec = registry::spec(id).unwrap();
        assert_eq!((spec.max_episode_steps, spec.success), (RISE_MAX_EPISODE_STEPS, Some(Success::InfoFlag("success"))), "{id}");
        assert_eq!(spec.presets.baseline, Some("E.4"), "{id}");
        assert_eq!(registry::goal_dim(id), 0, "{id}: no goal branch");
        let mut env = registry::make(id).unwrap();
        let dim = if id == GOALS { HUMANOID_OBS_DIM + SUB_POSTURES.len() } else { HUMANOID_OBS_DIM };
        assert_eq!((env.observation_space().flat_dim(), env.action_space().flat_dim()), (dim, 17), "{id}");
        let mut obs = vec![f32::NAN; dim];
        env.reset(Some(3), &mut obs).unwrap();
        assert!(obs.iter().all(|v| v.is_finite()), "{id}");
        assert!((info(env.as_ref(), "torso_height") - crawl.qpos[2]).abs() <= 0.01 + 1e-12, "{id}: starts at the crawl's height");
        assert_eq!(info(env.as_ref(), "success"), 0.0, "{id}");
    }
}

#[test]
fn the_upright_reward_is_paid_only_at_the_target_height() {
    // From the crawl (0.6 m) the sparse reward is 0 until 1.2 m.
    let mut env = make(SPARSE, json!({}));
    let mut obs = vec![0f32; HUMANOID_OBS_DIM];
    env.reset(Some(1), &mut obs).unwrap();
    for t in 0..20 {
        let s = env.step(Action::Continuous(&action(t)), &mut obs).unwrap();
        assert_eq!((s.reward, s.terminated), (0.0, false), "step {t}");
    }
    assert_eq!((info(env.as_ref(), "success"), info(env.as_ref(), "distance_forward")), (0.0, 0.0));
    // With the target below the crawl, every step pays upright_reward + forward_weight v_x, v_x
    // the COM's velocity over the step; the target is reached at the first step and forward
    // motion once the COM is forward_distance ahead of its x there.
    let dt = registry::spec(SELECTOR).unwrap().dt;
    let mut env = make(SELECTOR, json!({ "target_height": 0.1, "upright_reward": 2.0, "forward_weight": 3.0, "forward_distance": 1e-4, "walk_height": 0.1 }));
    env.reset(Some(1), &mut obs).unwrap();
    let mut x = info(env.as_ref(), "com_x");
    let mut forward_at = None;
    for t in 0..30 {
        let s = env.step(Action::Continuous(&action(t)), &mut obs).unwrap();
        let x_new = info(env.as_ref(), "com_x");
        let expected = 2.0 + 3.0 * (x_new - x) / dt;
        assert!((s.reward - expected).abs() < 1e-9, "step {t}: {} vs {expected}", s.reward);
        assert_eq!(info(env.as_ref(), "success"), 1.0);
        if forward_at.is_none() && info(env.as_ref(), "forward_motion") == 1.0 {
            assert!(info(env.as_ref(), "distance_forward") >= 1e-4);
            forward_at = Some(t);
        }
        if forward_at.is_some() {
            assert_eq!(info(env.as_ref(), "forward_motion"), 1.0, "forward motion stays recorded");
        }
        x = x_new;
    }
    assert!(forward_at.is_some(), "the sweep moves the COM 0.1 mm forward within 30 steps");
}

#[test]
fn the_distance_reward_is_humanoid_standups() {
    let mut env = make(DISTANCE, json!({ "impact_weight": 0.0 }));
    let mut obs = vec![0f32; HUMANOID_OBS_DIM];
    env.reset(Some(2), &mut obs).unwrap();
    for t in 0..10 {
        let s = env.step(Action::Continuous(&action(t)), &mut obs).unwrap();
        let (z, energy) = (info(env.as_ref(), "torso_height"), info(env.as_ref(), "energy"));
        let a = action(t);
        assert!((energy - a.iter().map(|&u| (u as f64) * (u as f64)).sum::<f64>()).abs() < 1e-9, "energy is sum u^2");
        let expected = z / 0.003 - 0.1 * energy + 1.0;
        assert!((s.reward - expected).abs() < 1e-6, "step {t}: {} vs {expected}", s.reward);
    }
    // The impact cost only lowers it.
    let mut with_impact = make(DISTANCE, json!({}));
    with_impact.reset(Some(2), &mut obs).unwrap();
    let mut without = make(DISTANCE, json!({ "impact_weight": 0.0 }));
    without.reset(Some(2), &mut obs).unwrap();
    for t in 0..10 {
        let a = with_impact.step(Action::Continuous(&action(t)), &mut obs).unwrap().reward;
        let b = without.step(Action::Continuous(&action(t)), &mut obs).unwrap().reward;
        assert!(a <= b && b - a <= 10.0, "step {t}: {a} vs {b}");
    }
}

#[test]
fn the_goals_observation_and_rewards() {
    let subs: Vec<_> = SUB_POSTURES.iter().map(|n| postures::load(n).unwrap()).collect();
    let dim = HUMANOID_OBS_DIM + SUB_POSTURES.len();
    let mut env = make(GOALS, json!({ "noise_scale": 0.0 }));
    let mut obs = vec![0f32; dim];
    env.reset(Some(0), &mut obs).unwrap();
    // At the noiseless crawl: no error to the crawl, each other's error from the files.
    let crawl = &subs[0].qpos;
    for (k, p) in subs.iter().enumerate() {
        let expected = p.relevant_distance(crawl) as f32;
        assert!((obs[HUMANOID_OBS_DIM + k] - expected).abs() < 1e-6, "{}: {} vs {expected}", SUB_POSTURES[k], obs[HUMANOID_OBS_DIM + k]);
    }
    assert_eq!(obs[HUMANOID_OBS_DIM], 0.0);
    // Goals the state meets at once pay goal_reward each, once.
    let mut env = make(GOALS, json!({ "goal_reward": 7.0, "goal_height_tolerance": 10.0, "goal_error": 100.0 }));
    env.reset(Some(0), &mut obs).unwrap();
    let first = env.step(Action::Continuous(&action(0)), &mut obs).unwrap();
    assert_eq!((first.reward, info(env.as_ref(), "goals_reached")), (21.0, 3.0));
    let second = env.step(Action::Continuous(&action(1)), &mut obs).unwrap();
    assert_eq!(second.reward, 0.0);
    // Unreachable goals pay nothing.
    let mut env = make(GOALS, json!({ "goal_error": 0.0 }));
    env.reset(Some(0), &mut obs).unwrap();
    for t in 0..5 {
        assert_eq!(env.step(Action::Continuous(&action(t)), &mut obs).unwrap().reward, 0.0);
    }
    assert_eq!(info(env.as_ref(), "goals_reached"), 0.0);
}

#[test]
fn the_support_margin_is_a_signed_distance_to_the_hull() {
    let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [1.0, 1.0], [2.0, 1.0]];
    let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-12;
    assert!(close(support_margin([1.0, 1.0], &square), 1.0), "centre: 1 from every edge");
    assert!(close(support_margin([0.5, 1.0], &square), 0.5));
    assert!(close(support_margin([3.0, 1.0], &square), -1.0), "outside: negative");
    assert!(close(support_margin([3.0, 3.0], &square), -(2f64).sqrt()), "beyond a corner");
    assert!(close(support_margin([1.0, 1.0], &[[1.0, 4.0]]), -3.0), "one point");
    assert!(close(support_margin([1.0, 1.0], &[[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]]), -1.0), "collinear: a segment");
    assert_eq!(support_margin([0.0, 0.0], &[]), None);
    // On hands and knees the COM lies over the support.
    let mut env = make(SELECTOR, json!({ "noise_scale": 0.0 }));
    let mut obs = vec![0f32; HUMANOID_OBS_DIM];
    env.reset(Some(0), &mut obs).unwrap();
    env.step(Action::Continuous(&[0.0; 17]), &mut obs).unwrap();
    assert_eq!(info(env.as_ref(), "airborne"), 0.0);
    let margin = info(env.as_ref(), "com_margin");
    assert!(margin > 0.0 && margin < 0.5, "crawl margin {margin}");
}

#[test]
fn a_restored_rise_state_continues_exactly() {
    for id in [SELECTOR, GOALS, DISTANCE] {
        let kwargs = json!({ "target_height": 0.5, "forward_distance": 0.001, "goal_height_tolerance": 10.0, "goal_error": 100.0 });
        let kwargs = if id == DISTANCE { json!({}) } else if id == SELECTOR { json!({ "target_height": 0.5, "forward_distance": 0.001 }) } else { kwargs };
        let mut a = make(id, kwargs.clone());
        let dim = a.observation_space().flat_dim();
        let mut obs = vec![0f32; dim];
        a.reset(Some(5), &mut obs).unwrap();
        for t in 0..15 {
            a.step(Action::Continuous(&action(t)), &mut obs).unwrap();
        }
        let state = a.state();
        let mut b = make(id, kwargs);
        let mut obs_b = vec![0f32; dim];
        b.set_state(&state, &mut obs_b).unwrap();
        // The contacts are MuJoCo's of the last collision pass: after a step, those of its last
        // substep's start; after a restore, those at the restored positions. So the margin
        // alone may differ until the next step.
        let without_margin = |e: &dyn Env| e.info().into_iter().filter(|(k, _)| *k != "com_margin").collect::<Vec<_>>();
        assert_eq!(without_margin(a.as_ref()), without_margin(b.as_ref()), "{id}");
        for t in 15..30 {
            let (sa, sb) = (a.step(Action::Continuous(&action(t)), &mut obs).unwrap(), b.step(Action::Continuous(&action(t)), &mut obs_b).unwrap());
            assert_eq!((sa.reward.to_bits(), sa.terminated, &obs), (sb.reward.to_bits(), sb.terminated, &obs_b), "{id} step {t}");
            assert_eq!(a.info(), b.info(), "{id} step {t}");
        }
    }
}

#[test]
fn bad_rise_kwargs_are_typed_errors() {
    for (id, kwargs, names) in [
        (SPARSE, json!({ "target_height": 0.0 }), "target_height"),
        (SPARSE, json!({ "forward_weight": "fast" }), "invalid type"),
        (GOALS, json!({ "goal_error": -1.0 }), "goal_error"),
        (DISTANCE, json!({ "ctrl_cost_weight": -0.1 }), "ctrl_cost_weight"),
        (DISTANCE, json!({ "goal_reward": 1.0 }), "no keyword argument"),
        (SELECTOR, json!({ "bridge_fraction": 2.0 }), "bridge_fraction"),
    ] {
        let spec = registry::spec(id).unwrap();
        let e = spec.check(&kwargs).unwrap_err();
        assert!(matches!(&e, EnvError::Config(m) if m.contains(names)), "{id} {kwargs}: {e}");
        assert!(registry::make_with(id, &kwargs).is_err(), "{id} {kwargs}");
    }
}
