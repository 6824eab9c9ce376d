//! The Humanoid postural-transition tasks (mujoco/humanoid_tasks.rs): every entry builds with
//! Humanoid-v4's observation and the target's goal vector at the end; the start noise is seeded
//! and stays in its ranges; the reward is the documented formula; a still start's reward is its
//! posture error; bridge starts lie between the start and the target, out of the floor; the
//! torso floor ends the episode; bad kwargs are typed errors; a state taken
//! and restored continues exactly.

use devvfs_envs::mujoco::humanoid_tasks::{
    lowest_geom_point, PosturalSkill, PosturalTask, PosturalTaskConfig, GOAL_DIM, HINGES, HUMANOID_OBS_DIM, SKILL_MAX_EPISODE_STEPS,
    WALK_MAX_EPISODE_STEPS,
};
use devvfs_envs::mujoco::postures::{self, RELEVANT_QPOS};
use devvfs_envs::spec::Success;
use devvfs_envs::{registry, Action, Env, EnvError, SimState, SimStateJson};
use mujoco_rs::prelude::MjtObjBase;
use serde_json::json;
use std::collections::BTreeMap;

const OBS_DIM: usize = HUMANOID_OBS_DIM + GOAL_DIM;

fn task(skill: PosturalSkill, edit: impl FnOnce(&mut PosturalTaskConfig)) -> PosturalTask {
    let mut config = skill.default_config();
    edit(&mut config);
    PosturalTask::new(skill, config).unwrap()
}

fn info(env: &dyn Env, key: &str) -> f64 {
    env.info().into_iter().find(|(k, _)| *k == key).unwrap_or_else(|| panic!("no info {key}")).1
}

/// A deterministic action sweeping the motors' range (and past it: the control cost uses the
/// unclipped values).
fn action(t: usize) -> Vec<f32> {
    (0..17).map(|j| 0.5 * ((t * 7 + j * 3) as f32 * 0.37).sin()).collect()
}

#[test]
fn every_entry_makes_388_dims_with_the_target_goal_at_the_end() {
    assert_eq!(OBS_DIM, 388);
    for skill in PosturalSkill::ALL {
        let id = skill.id();
        let spec = registry::spec(id).unwrap();
        assert_eq!(spec.presets.skill, Some("E.1"), "{id}");
        assert_eq!(spec.success, Some(Success::InfoFlag("success")), "{id}");
        let horizon = if skill == PosturalSkill::StandToWalk { WALK_MAX_EPISODE_STEPS } else { SKILL_MAX_EPISODE_STEPS };
        assert_eq!(spec.max_episode_steps, horizon, "{id}");
        assert_eq!(registry::goal_dim(id), GOAL_DIM);
        let mut env = registry::make(id).unwrap();
        assert_eq!((env.id(), env.observation_space().flat_dim(), env.action_space().flat_dim()), (id, OBS_DIM, 17));
        let goal = postures::load(skill.postures().1).unwrap().goal_vector().map(|v| v as f32);
        let mut obs = vec![f32::NAN; OBS_DIM];
        env.reset(Some(0), &mut obs).unwrap();
        assert_eq!(obs[HUMANOID_OBS_DIM..], goal, "{id}");
        let mut obs = vec![f32::NAN; OBS_DIM];
        env.step(Action::Continuous(&action(0)), &mut obs).unwrap();
        assert_eq!(obs[HUMANOID_OBS_DIM..], goal, "{id}");
        assert!(obs.iter().all(|v| v.is_finite()), "{id}");
    }
    assert_eq!(registry::goal_dim("Humanoid-v4"), 0);
    // HINGES are humanoid.xml's hinges in qpos order.
    let t = task(PosturalSkill::CrawlToKneel, |_| {});
    let model = t.postural_humanoid().humanoid().model();
    for (i, name) in HINGES.iter().enumerate() {
        let j = model.name_to_id(MjtObjBase::mjOBJ_JOINT, name).unwrap();
        assert_eq!(model.jnt_qposadr()[j] as usize, 7 + i, "{name}");
    }
}

#[test]
fn reset_noise_is_seeded_and_stays_in_its_ranges() {
    let reset = |t: &mut PosturalTask, seed: u64| {
        let mut obs = vec![0f32; OBS_DIM];
        t.reset(Some(seed), &mut obs).unwrap();
        let h = t.postural_humanoid().humanoid();
        (h.qpos().to_vec(), h.qvel().to_vec(), obs)
    };
    let mut a = task(PosturalSkill::CrawlToKneel, |_| {});
    let mut b = task(PosturalSkill::CrawlToKneel, |_| {});
    assert_eq!(reset(&mut a, 7), reset(&mut b, 7), "same seed, same start");
    assert_eq!(a.state(), b.state());
    assert_ne!(reset(&mut a, 7).0, reset(&mut a, 8).0, "another seed, another start");

    let start = postures::load("crawl").unwrap();
    let n = a.config().noise.clone();
    let hinges = &RELEVANT_QPOS[1..];
    for seed in 0..30 {
        let (q, v, _) = reset(&mut a, seed);
        for (i, (&x, &x0)) in q.iter().zip(&start.qpos).enumerate() {
            let d = (x - x0).abs();
            let bound = if i == 2 { n.height_noise } else if hinges.contains(&i) { n.joint_noise } else { 0.0 };
            assert!(d <= bound, "seed {seed}: qpos[{i}] moved {d} > {bound}");
        }
        for (i, &x) in v.iter().enumerate() {
            let bound = if i < 6 || hinges.contains(&(i + 1)) { n.velocity_noise } else { 0.0 };
            assert!(x.abs() <= bound, "seed {seed}: qvel[{i}] = {x} beyond {bound}");
        }
    }
    // Stand-to-walk's default noise is substantially higher.
    let (walk, chain) = (PosturalSkill::StandToWalk.default_config().noise, n);
    assert!(walk.joint_noise > 2.5 * chain.joint_noise && walk.velocity_noise > 2.5 * chain.velocity_noise && walk.height_noise > chain.height_noise);

    // Per-coordinate ranges replace the defaults; noise_scale scales all; JSON kwargs carry them.
    let ranges = [("left_knee", [0.2, 0.4]), ("left_knee_vel", [-2.0, -1.0]), ("root_yaw", [0.6, 0.6]), ("root_x", [1.0, 1.0])];
    let ranges: BTreeMap<String, [f64; 2]> = ranges.into_iter().map(|(k, r)| (k.to_string(), r)).collect();
    let kwargs = json!({ "noise_scale": 0.5, "ranges": ranges });
    registry::make_with("Humanoid-CrawlToKneel-v0", &kwargs).unwrap();
    let mut t = task(PosturalSkill::CrawlToKneel, |c| {
        c.noise.noise_scale = 0.5;
        c.noise.ranges = ranges.clone();
    });
    let knee = 7 + HINGES.iter().position(|h| *h == "left_knee").unwrap();
    for seed in 0..10 {
        let (q, v, _) = reset(&mut t, seed);
        let dk = q[knee] - start.qpos[knee];
        assert!((0.1..=0.2).contains(&dk), "left_knee offset {dk}");
        assert!((-1.0..=-0.5).contains(&v[knee - 1]), "left_knee velocity {}", v[knee - 1]);
        assert!((q[0] - start.qpos[0] - 0.5).abs() < 1e-12);
        let dot: f64 = (3..7).map(|i| q[i] * start.qpos[i]).sum();
        assert!((2.0 * dot.abs().min(1.0).acos() - 0.3).abs() < 1e-9, "the root turned by 0.3 rad");
        assert!(((3..7).map(|i| q[i] * q[i]).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((q[2] - start.qpos[2]).abs() <= 0.5 * chain.height_noise);
    }
    let mut still = task(PosturalSkill::CrawlToKneel, |c| c.noise.noise_scale = 0.0);
    let (q, v, _) = reset(&mut still, 3);
    assert_eq!((q, v), (start.qpos.clone(), start.qvel.clone()));
}

#[test]
fn bridge_starts_lie_between_start_and_target_and_out_of_the_floor() {
    let (kneel, lunge) = (postures::load("kneel").unwrap(), postures::load("lunge").unwrap());
    let hinges = &RELEVANT_QPOS[1..];
    // Off by default: the thesis's starts, draw for draw.
    let mut plain = task(PosturalSkill::KneelToLunge, |_| {});
    assert_eq!(plain.config().noise.bridge_fraction, 0.0);
    let mut bridged = task(PosturalSkill::KneelToLunge, |c| c.noise.bridge_fraction = 1.0);
    let mut still = task(PosturalSkill::KneelToLunge, |c| {
        c.noise.bridge_fraction = 1.0;
        c.noise.noise_scale = 0.0;
    });
    let noise = bridged.config().noise.joint_noise;
    let mut obs = vec![0f32; OBS_DIM];
    let mut alphas = Vec::new();
    for seed in 0..40 {
        plain.reset(Some(seed), &mut obs).unwrap();
        bridged.reset(Some(seed), &mut obs).unwrap();
        still.reset(Some(seed), &mut obs).unwrap();
        let (q, q0) = (bridged.postural_humanoid().humanoid().qpos(), still.postural_humanoid().humanoid().qpos());
        // Each relevant hinge lies between the two postures' (within the noise); without noise,
        // every hinge is one blend `alpha` of the way.
        let a = (q0[16] - kneel.qpos[16]) / (lunge.qpos[16] - kneel.qpos[16]);
        assert!((0.0..=1.0).contains(&a), "seed {seed}: alpha {a}");
        for &i in hinges {
            let (lo, hi) = (kneel.qpos[i].min(lunge.qpos[i]), kneel.qpos[i].max(lunge.qpos[i]));
            assert!(q[i] >= lo - noise - 1e-12 && q[i] <= hi + noise + 1e-12, "seed {seed}: qpos[{i}] = {} outside [{lo}, {hi}]", q[i]);
            let expected = kneel.qpos[i] + a * (lunge.qpos[i] - kneel.qpos[i]);
            assert!((q0[i] - expected).abs() < 1e-9, "seed {seed}: qpos[{i}] is not the blend");
        }
        for t in [&bridged, &still] {
            let lowest = lowest_geom_point(t.postural_humanoid().humanoid());
            assert!(lowest > -1e-9, "seed {seed}: a limb {lowest} m into the floor");
        }
        alphas.push(a);
        assert_ne!(plain.postural_humanoid().humanoid().qpos(), q);
    }
    // The blends cover the bridge.
    assert!(alphas.iter().any(|&a| a < 0.2) && alphas.iter().any(|&a| a > 0.8), "{alphas:?}");
    // Half the starts on the bridge, half at the start posture.
    let mut half = task(PosturalSkill::KneelToLunge, |c| {
        c.noise.bridge_fraction = 0.5;
        c.noise.noise_scale = 0.0;
    });
    let on_bridge = (0..40)
        .filter(|&seed| {
            half.reset(Some(seed), &mut obs).unwrap();
            half.postural_humanoid().humanoid().qpos() != kneel.qpos.as_slice()
        })
        .count();
    assert!((10..=30).contains(&on_bridge), "{on_bridge} of 40 on the bridge");
}

#[test]
fn foot_contacts_show_in_the_info() {
    let mut obs = vec![0f32; OBS_DIM];
    // Standing, both feet are on the floor; lifted half a metre, neither is.
    for (lift, expected) in [(0.0, 1.0), (0.5, 0.0)] {
        let mut walk = task(PosturalSkill::StandToWalk, |c| {
            (c.noise.joint_noise, c.noise.height_noise, c.noise.velocity_noise) = (0.0, 0.0, 0.0);
            c.noise.ranges = BTreeMap::from([("root_z".to_string(), [lift, lift])]);
        });
        walk.reset(Some(0), &mut obs).unwrap();
        walk.step(Action::Continuous(&[0.0; 17]), &mut obs).unwrap();
        assert_eq!((info(&walk, "left_foot_contact"), info(&walk, "right_foot_contact")), (expected, expected), "lifted {lift} m");
    }
}

#[test]
fn the_reward_is_the_formula_of_qpos_qvel_and_the_action() {
    for skill in [PosturalSkill::CrawlToKneel, PosturalSkill::StandToWalk] {
        let mut t = task(skill, |_| {});
        let c = t.config().clone();
        let target = t.target().qpos.clone();
        let mut obs = vec![0f32; OBS_DIM];
        t.reset(Some(11), &mut obs).unwrap();
        for step in 0..5 {
            let a = action(step);
            let s = t.step(Action::Continuous(&a), &mut obs).unwrap();
            if s.terminated {
                break;
            }
            let h = t.postural_humanoid().humanoid();
            let (q, v) = (h.qpos(), h.qvel());
            let joints: f64 = RELEVANT_QPOS[1..].iter().map(|&i| (q[i] - target[i]).abs()).sum();
            let speed = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let u2: f64 = a.iter().map(|&x| (x as f64) * (x as f64)).sum();
            let vel = h.last_terms().unwrap();
            let expected = -c.height_weight * (q[2] - target[2]).abs() - c.joint_weight * joints - c.velocity_weight * speed - c.ctrl_cost_weight * u2
                + c.healthy_reward
                + c.x_velocity_weight * vel.x_velocity
                + c.y_velocity_weight * vel.y_velocity;
            assert!((s.reward - expected).abs() < 1e-9, "{skill:?} step {step}: {} vs {expected}", s.reward);
            // The observation is Humanoid-v4's: qpos[2..] then qvel first.
            assert_eq!(obs[0], q[2] as f32);
            assert_eq!(obs[22], v[0] as f32);
        }
    }
    let walk = PosturalSkill::StandToWalk.default_config();
    assert_eq!((walk.velocity_weight, walk.healthy_reward, walk.x_velocity_weight, walk.y_velocity_weight), (0.0, 5.0, 1.0, 1.0));
    let chain = PosturalSkill::KneelToLunge.default_config();
    assert_eq!((chain.height_weight, chain.joint_weight, chain.ctrl_cost_weight, chain.healthy_reward), (5.0, 1.0, 0.1, 0.0));
}

#[test]
fn a_still_start_is_paid_its_posture_error() {
    // Prone rests without control (postures.rs), so a zero action keeps the start still.
    for skill in [PosturalSkill::ProneToCrawl, PosturalSkill::ProneToPushup] {
        let mut t = task(skill, |c| c.noise.noise_scale = 0.0);
        let (start, target) = (t.postural_humanoid().start().qpos.clone(), t.target().qpos.clone());
        let error = 5.0 * (start[2] - target[2]).abs() + RELEVANT_QPOS[1..].iter().map(|&i| (start[i] - target[i]).abs()).sum::<f64>();
        let mut obs = vec![0f32; OBS_DIM];
        t.reset(Some(0), &mut obs).unwrap();
        let s = t.step(Action::Continuous(&[0.0; 17]), &mut obs).unwrap();
        assert!((s.reward + error).abs() < 2e-3, "{skill:?}: {} vs {}", s.reward, -error);
        assert!(!s.terminated);
    }
}

#[test]
fn the_torso_floor_ends_the_episode() {
    // By default a chain task has no floor (it runs to its horizon); with one, a crawl that
    // collapses without control ends at the step that crosses 0.3 m, with the fall term.
    assert_eq!(PosturalSkill::CrawlToKneel.default_config().min_torso_height, 0.0);
    let mut t = task(PosturalSkill::CrawlToKneel, |c| {
        c.noise.noise_scale = 0.0;
        c.min_torso_height = 0.3;
    });
    let floor = t.config().min_torso_height;
    let mut obs = vec![0f32; OBS_DIM];
    t.reset(Some(0), &mut obs).unwrap();
    let mut ended = None;
    for step in 0..SKILL_MAX_EPISODE_STEPS {
        let s = t.step(Action::Continuous(&[0.0; 17]), &mut obs).unwrap();
        let z = t.postural_humanoid().humanoid().torso_height();
        assert_eq!(s.terminated, z < floor, "step {step}: z {z}");
        if s.terminated {
            let terms = t.terms();
            assert!((s.reward - (terms.reward() - t.config().fall_horizon * terms.posture_cost)).abs() < 1e-9);
            assert_eq!((info(&t, "fell"), info(&t, "success")), (1.0, 0.0));
            ended = Some(step);
            break;
        }
        assert_eq!(info(&t, "fell"), 0.0);
    }
    assert!(ended.is_some(), "the crawl did not fall without control");
    // A floor above the start ends the first step; through the registry the episode is not
    // truncated.
    let mut env = registry::make_with("Humanoid-CrawlToKneel-v0", &json!({ "min_torso_height": 0.7 })).unwrap();
    env.reset(Some(0), &mut obs).unwrap();
    let s = env.step(Action::Continuous(&[0.0; 17]), &mut obs).unwrap();
    assert!(s.terminated && !s.truncated);
    assert_eq!(info(env.as_ref(), "fell"), 1.0);
    // Success: within success_error of the target at the end.
    let mut lenient = task(PosturalSkill::CrawlToKneel, |c| c.success_error = Some(10.0));
    lenient.reset(Some(0), &mut obs).unwrap();
    lenient.step(Action::Continuous(&[0.0; 17]), &mut obs).unwrap();
    assert_eq!(info(&lenient, "success"), 1.0);
    assert!(info(&lenient, "joint_error") > 0.5 && info(&lenient, "joint_velocity_l1") > 0.0);
}

#[test]
fn bad_kwargs_are_typed_errors() {
    let spec = registry::spec("Humanoid-KneelToLunge-v0").unwrap();
    for (kwargs, names) in [
        (json!({ "joint_noise": -0.1 }), "joint_noise"),
        (json!({ "height_weight": "heavy" }), "invalid type"),
        (json!({ "fall_horizon": -1 }), "fall_horizon"),
        (json!({ "success_error": -0.5 }), "success_error"),
        (json!({ "ranges": { "left_elbowz": [0, 1] } }), "left_elbowz"),
        (json!({ "ranges": { "left_knee": [1, 0] } }), "ranges.left_knee"),
        (json!({ "ranges": { "left_knee": [1] } }), "ranges: invalid length 1"),
        (json!({ "ranges": [1, 2] }), "ranges: invalid type"),
        (json!({ "no_such": 1 }), "no keyword argument"),
        (json!({ "bridge_fraction": 1.5 }), "bridge_fraction"),
    ] {
        let e = spec.check(&kwargs).unwrap_err();
        assert!(matches!(&e, EnvError::Config(m) if m.contains(names)), "{kwargs}: {e}");
        assert!(registry::make_with(spec.id, &kwargs).is_err(), "{kwargs}");
    }
}

#[test]
fn a_restored_state_continues_exactly() {
    for id in ["Humanoid-LungeToStand-v0", "Humanoid-StandToWalk-v0"] {
        let mut env = registry::make(id).unwrap();
        let mut obs = vec![0f32; OBS_DIM];
        env.reset(Some(4), &mut obs).unwrap();
        for t in 0..3 {
            env.step(Action::Continuous(&action(t)), &mut obs).unwrap();
        }
        let state = env.state();
        let json = serde_json::to_string(&SimStateJson::from(&state)).unwrap();
        let state: SimState = serde_json::from_str::<SimStateJson>(&json).unwrap().to_sim().unwrap();
        let next = |env: &mut Box<dyn Env>| {
            let mut obs = vec![0f32; OBS_DIM];
            let mut steps = Vec::new();
            for t in 3..6 {
                steps.push(env.step(Action::Continuous(&action(t)), &mut obs).unwrap());
            }
            env.reset(None, &mut obs).unwrap(); // the start-noise stream continues too
            (steps, obs, env.info())
        };
        let first = next(&mut env);
        let mut other = registry::make(id).unwrap();
        let mut restored = vec![0f32; OBS_DIM];
        other.set_state(&state, &mut restored).unwrap();
        assert_eq!(restored[HUMANOID_OBS_DIM..], obs[HUMANOID_OBS_DIM..]);
        assert_eq!(next(&mut other), first, "{id}");
        let mut foreign = registry::make("Humanoid-CrawlToKneel-v0").unwrap();
        assert!(matches!(foreign.set_state(&state, &mut restored), Err(EnvError::State(_))));
    }
}
