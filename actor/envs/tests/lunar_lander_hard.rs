//! The hard LunarLander (thesis 5.1.1) and its tasks (5.1.2-5.1.4): without its extra geometry it
//! is Gymnasium's LunarLander-v3 bit for bit; the platform is a body (landed on, crashed into);
//! each task's reset is deterministic and starts where it says; states round-trip mid-episode;
//! scripted controllers meet every success rule; the start pictures show the platform.
mod common;

use common::lander::heuristic_to;
use common::pictures::{check_pictures, docs_img, write_pictures};
use common::{info, reference_rollout, replay, Tolerance};
use devvfs_envs::box2d::lunar_lander::{LunarLander, Scene, Start, SCALE, STATE_LEN, VIEWPORT_H};
use devvfs_envs::box2d::lunar_lander_hard::{HardLanderConfig, HARD_ID, WORLD_H, WORLD_W};
use devvfs_envs::box2d::lunar_lander_tasks::*;
use devvfs_envs::{registry, Action, Env, EnvError, SimStateJson, TimeLimit};
use devvfs_core::canvas::Canvas;
use devvfs_core::fixtures::Picture;

fn make(task: &Task) -> TimeLimit<LunarLanderTask> {
    LunarLanderTask::make(&HardLanderConfig::default(), TaskRules::default(), task.clone()).unwrap()
}

/// The script's pilot gains: a stronger pull toward the target's x than Gymnasium's (1.5 and 1.5
/// for its 0.5 and 1.0: the flights here are 7 units long).
const PILOT_GAINS: (f64, f64) = (1.5, 1.5);

/// A scripted stand-in for the skills and the selector: flies to the takeoff goal, then to the
/// center goal, then lands (the phase moves on when it is at its goal and slower than 0.5 units/s).
struct Script {
    goals: [(f64, f64); 3],
    phase: usize,
}

impl Script {
    fn new(env: &LunarLanderTask) -> Self {
        let origin = env.lander().scene().observation_origin();
        let to_obs = |p: (f64, f64)| ((p.0 - origin.0) / (WORLD_W / 2.0), (p.1 - origin.1) / (WORLD_H / 2.0));
        let phase = match env.task() {
            Task::Center(_) => 1,
            Task::Land(_) => 2,
            _ => 0,
        };
        Script { goals: env.goal_points().map(to_obs), phase }
    }

    fn act(&mut self, obs: &[f32; 8]) -> u32 {
        if self.phase < 2 {
            let g = self.goals[self.phase];
            let d = ((obs[0] as f64 - g.0) * WORLD_W / 2.0).hypot((obs[1] as f64 - g.1) * WORLD_H / 2.0);
            let speed = (obs[2] as f64 * 50.0 / (WORLD_W / 2.0)).hypot(obs[3] as f64 * 50.0 / (WORLD_H / 2.0));
            // The pilot moves on once close and slow (tighter than the tasks' goal radius, so
            // that it arrives where the next leg of its flight starts).
            if d <= 0.5 && speed < 0.5 {
                self.phase += 1;
            }
        }
        heuristic_to(obs, self.goals[self.phase], PILOT_GAINS, self.phase == 2)
    }
}

/// What an episode did: return, steps, whether it terminated, the task's info at the end.
struct Outcome {
    ret: f64,
    steps: usize,
    terminated: bool,
    success: bool,
    rewards: Vec<f64>,
}

fn run_script(env: &mut TimeLimit<LunarLanderTask>, seed: u64) -> Outcome {
    let mut obs = [0f32; 8];
    env.reset(Some(seed), &mut obs).unwrap();
    let mut script = Script::new(env.inner());
    let mut out = Outcome { ret: 0.0, steps: 0, terminated: false, success: false, rewards: Vec::new() };
    loop {
        let step = env.step(Action::Discrete(script.act(&obs)), &mut obs).unwrap();
        out.ret += step.reward;
        out.steps += 1;
        out.rewards.push(step.reward);
        if step.terminated || step.truncated {
            out.terminated = step.terminated;
            out.success = info(env, "success") == 1.0;
            return out;
        }
    }
}

#[test]
fn without_its_geometry_it_is_gymnasium_bit_for_bit() {
    // The hard variant's scene with the platform, the flat ground and the resting start taken
    // away is Gymnasium's scene; built so, under the hard id, it replays Gymnasium's own
    // LunarLander-v3 rollouts with zero tolerance.
    let hard = HardLanderConfig::default();
    let mut scene = hard.scene(hard.resting_start()).unwrap();
    assert!(scene.platform.is_some() && scene.flat_ground.is_some());
    scene.platform = None;
    scene.flat_ground = None;
    scene.start = Start::Gymnasium;
    assert_eq!(scene, Scene::GYMNASIUM);
    let exact = Tolerance { atol: 0.0, rtol: 0.0 };
    for seed in [0, 7] {
        for mode in ["random", "scripted"] {
            let rollout = reference_rollout("LunarLander-v3", seed, 600, mode, "{}");
            let mut env = TimeLimit::new(LunarLander::with_scene(hard.gymnasium(), scene, HARD_ID).unwrap(), 1000);
            let worst = replay(&mut env, &rollout, exact).unwrap_or_else(|e| panic!("seed {seed} {mode}: {e}"));
            assert_eq!(worst, 0.0);
        }
    }
}

/// The bare variant in `start` (noise-free), stepped with `action` until it terminates or 300
/// steps pass; returns the last status and reward.
fn drop_from(start: Start, edit: impl Fn(&mut Vec<f64>)) -> (devvfs_envs::box2d::lunar_lander::LanderStatus, f64, usize) {
    let hard = HardLanderConfig::default();
    let mut env = LunarLander::with_scene(hard.gymnasium(), hard.scene(start).unwrap(), HARD_ID).unwrap();
    let mut obs = [0f32; 8];
    env.reset(Some(3), &mut obs).unwrap();
    let mut state = env.state();
    state.data.truncate(STATE_LEN);
    edit(&mut state.data);
    env.set_state(&state, &mut obs).unwrap();
    let mut last = 0.0;
    for t in 0..300 {
        let step = env.step(Action::Discrete(0), &mut obs).unwrap();
        last = step.reward;
        if step.terminated {
            return (env.lander_status().unwrap(), last, t + 1);
        }
    }
    (env.lander_status().unwrap(), last, 300)
}

#[test]
fn the_platform_is_a_body() {
    let hard = HardLanderConfig::default();
    let top = hard.pad_y();
    // Dropped onto it, feet 0.1 above its top: lands on its legs and comes to rest there
    // (Gymnasium's rule ends the bare variant with +100 when the lander sleeps).
    let (s, reward, steps) = drop_from(Start::Airborne { x: hard.platform_x, y: top + 0.72, noise_x: 0.0, noise_y: 0.0, noise_vx: 0.0, noise_vy: 0.0 }, |_| {});
    eprintln!("dropped on the platform: at rest after {steps} steps at y {} (top {top})", s.y);
    assert!(!s.game_over && !s.awake && reward == 100.0, "{s:?} {reward}");
    assert!(s.leg_contact == [true, true] && s.y > top + 0.5 && (s.x - hard.platform_x).abs() < 0.1, "{s:?}");

    // Flown into its left side at 5 units/s, at mid height: the hull hits the wall (a crash),
    // and stays left of it.
    let x1 = hard.platform_x - hard.platform_width / 2.0;
    let side = Start::Airborne { x: x1 - 2.0, y: hard.ground_y + 2.0, noise_x: 0.0, noise_y: 0.0, noise_vx: 0.0, noise_vy: 0.0 };
    let (s, reward, steps) = drop_from(side, |d| {
        for body in 0..3 {
            d[11 + 6 * body + 3] = 5.0; // vx of the hull and both legs
        }
    });
    eprintln!("flown into the side: crashed after {steps} steps at x {} (wall at {x1})", s.x);
    assert!(s.game_over && reward == -100.0, "{s:?} {reward}");
    assert!(s.x < x1 && s.y > hard.ground_y + 0.7 && s.y < top, "{s:?}");

    // Without the platform the same flight passes where the wall was.
    let mut env = LunarLander::with_scene(
        hard.gymnasium(),
        Scene { platform: None, ..hard.scene(side).unwrap() },
        HARD_ID,
    )
    .unwrap();
    let mut obs = [0f32; 8];
    env.reset(Some(3), &mut obs).unwrap();
    let mut state = env.state();
    state.data.truncate(STATE_LEN);
    for body in 0..3 {
        state.data[11 + 6 * body + 3] = 5.0;
    }
    env.set_state(&state, &mut obs).unwrap();
    for _ in 0..25 {
        env.step(Action::Discrete(0), &mut obs).unwrap();
    }
    assert!(env.lander_status().unwrap().x > x1, "no platform, no wall");
}

#[test]
fn resets_are_deterministic_and_start_where_they_say() {
    let hard = HardLanderConfig::default();
    let rules = TaskRules::default();
    // Takeoff's training start (lifted, half the starts at rest) beside the defaults.
    let lifted = Task::Takeoff(TakeoffReward { start_lift: 5.0, rest_after_steps: 0, ..TakeoffReward::default() });
    for task in Task::all().into_iter().chain([lifted]) {
        let (mut a, mut b) = (make(&task), make(&task));
        let (mut oa, mut ob) = ([0f32; 8], [0f32; 8]);
        let mut starts = Vec::new();
        let mut resting = 0;
        let seeds: Vec<u64> = if matches!(task, Task::Takeoff(TakeoffReward { start_lift, .. }) if start_lift > 0.0) { (0..40).collect() } else { vec![0, 1, 2] };
        for &seed in &seeds {
            a.reset(Some(seed), &mut oa).unwrap();
            b.reset(Some(seed), &mut ob).unwrap();
            assert_eq!(oa, ob, "{}: reset({seed}) twice", task.id());
            assert_eq!(a.state(), b.state(), "{}: reset({seed}) twice", task.id());
            assert_eq!(info(&a, "success"), 0.0);
            let s = a.inner().lander().lander_status().unwrap();
            let speed = s.vx.hypot(s.vy);
            match task {
                Task::Center(CenterReward { start_noise, .. }) | Task::Land(LandReward { start_noise, .. }) => {
                    // In the air, still (one reset step of gravity: 0.2 units/s), within the noise
                    // box around its start.
                    let x0 = if matches!(task, Task::Center(_)) { hard.start_x } else { hard.platform_x };
                    assert!(oa[6] == 0.0 && oa[7] == 0.0 && !s.game_over, "{}: {oa:?}", task.id());
                    assert!((s.x - x0).abs() <= start_noise && (s.y - rules.cruise_y).abs() <= start_noise + 0.01);
                    assert!(speed < 0.21, "{}: speed {speed}", task.id());
                    if matches!(task, Task::Land(_)) {
                        assert!(s.y > hard.pad_y() + 1.0, "land starts above the pad: {s:?}");
                    }
                }
                Task::Takeoff(TakeoffReward { start_lift, .. }) if start_lift > 0.0 => {
                    // Upright and still above its resting point, at most `start_lift` higher.
                    let rest = hard.ground_y + 0.63;
                    assert!((s.x - hard.start_x).abs() < 1e-3 && !s.game_over, "{s:?}");
                    assert!(s.y >= rest - 0.02 && s.y <= rest + start_lift + 0.02, "{s:?}");
                    assert!(speed < 0.21 && s.angle.abs() < 1e-3, "{}: speed {speed}, angle {}", task.id(), s.angle);
                    resting += (oa[6] == 1.0 && oa[7] == 1.0) as usize;
                }
                _ => {
                    // Resting on the ground left of the platform: both legs down, no speed.
                    assert!(oa[6] == 1.0 && oa[7] == 1.0 && !s.game_over, "{}: {oa:?}", task.id());
                    assert!((s.x - hard.start_x).abs() < 1e-3 && (s.y - hard.ground_y - 0.63).abs() < 0.02, "{s:?}");
                    assert!(speed < 1e-5 && s.angle.abs() < 1e-3, "{}: speed {speed}, angle {}", task.id(), s.angle);
                    assert!(oa[2].abs() < 1e-5 && oa[3].abs() < 1e-5);
                }
            }
            starts.push(oa);
        }
        if seeds.len() > 3 {
            // rest_fraction 0.5: about half of the 40 starts rest on the ground.
            assert!((10..=30).contains(&resting), "{resting} of {} lifted starts rest", seeds.len());
        }
        let noisy = matches!(task, Task::Center(_) | Task::Land(_)) || matches!(task, Task::Takeoff(TakeoffReward { start_lift, .. }) if start_lift > 0.0);
        assert_eq!(starts[0] != starts[1], noisy, "{}: seeds {} the start", task.id(), if noisy { "move" } else { "keep" });
    }
}

#[test]
fn state_round_trips_mid_episode() {
    for task in Task::all() {
        for restore_at in [30usize, 60] {
            let mut a = make(&task);
            let mut obs = [0f32; 8];
            a.reset(Some(5), &mut obs).unwrap();
            let mut script = Script::new(a.inner());
            for _ in 0..restore_at {
                let step = a.step(Action::Discrete(script.act(&obs)), &mut obs).unwrap();
                assert!(!step.terminated && !step.truncated, "{}: ended before step {restore_at}", task.id());
            }
            // Through the JSON form recordings and checkpoints keep.
            let json = serde_json::to_string(&SimStateJson::from(&a.state())).unwrap();
            let state = serde_json::from_str::<SimStateJson>(&json).unwrap().to_sim().unwrap();
            assert_eq!(state, a.state());
            let mut b = make(&task);
            let mut ob = [0f32; 8];
            b.set_state(&state, &mut ob).unwrap();
            assert_eq!(ob, obs, "{}: set_state writes the state's observation", task.id());
            assert_eq!(b.state(), state, "{}: state() gives back what set_state took", task.id());
            assert_eq!(b.info(), a.info(), "{}: the task's progress comes back", task.id());
            let mut script_b = Script { goals: script.goals, phase: script.phase };
            for t in 0..1000 {
                let (act_a, act_b) = (script.act(&obs), script_b.act(&ob));
                let sa = a.step(Action::Discrete(act_a), &mut obs).unwrap();
                let sb = b.step(Action::Discrete(act_b), &mut ob).unwrap();
                assert_eq!((obs, sa, a.info()), (ob, sb, b.info()), "{}: restored at {restore_at}, step {t}", task.id());
                if sa.terminated || sa.truncated {
                    break;
                }
            }
        }
    }
    // Refused: another task's state, a state without the task's values, a bad task value.
    let mut takeoff = make(&Task::all()[0]);
    let mut land = make(&Task::all()[2]);
    let mut obs = [0f32; 8];
    land.reset(Some(1), &mut obs).unwrap();
    assert!(matches!(takeoff.set_state(&land.state(), &mut obs), Err(EnvError::State(_))));
    takeoff.reset(Some(1), &mut obs).unwrap();
    let mut bad = takeoff.state();
    *bad.data.last_mut().unwrap() = 0.5;
    assert!(matches!(takeoff.set_state(&bad, &mut obs), Err(EnvError::State(_))));
    bad.data.truncate(3);
    assert!(matches!(takeoff.set_state(&bad, &mut obs), Err(EnvError::State(_))));
}

#[test]
fn scripted_skills_meet_their_success_rules() {
    let rules = TaskRules::default();
    for task in &Task::all()[..3] {
        for seed in 0..4 {
            let mut env = make(task);
            let out = run_script(&mut env, seed);
            eprintln!("{} seed {seed}: {} steps, return {:.1}, success {}", task.id(), out.steps, out.ret, out.success);
            assert!(out.success, "{} seed {seed}: the scripted controller reaches the target", task.id());
            match task {
                // Takeoff and center end on reaching their goal (`end_on_goal`), with its reward.
                Task::Takeoff(_) | Task::Center(_) => {
                    assert!(out.terminated && out.steps < 200, "{}", task.id());
                    assert!(*out.rewards.last().unwrap() >= 100.0, "{}: the goal reward", task.id());
                }
                // Land ends on the safe landing, with its success reward.
                _ => {
                    let status = env.inner().lander().lander_status().unwrap();
                    assert!(out.terminated && *out.rewards.last().unwrap() > 200.0, "{}", task.id());
                    assert!(env.inner().safe_landing(&status) && status.y > HardLanderConfig::default().pad_y());
                    assert!((status.x - HardLanderConfig::default().platform_x).abs() <= rules.landing_tolerance);
                }
            }
        }
    }
}

#[test]
fn the_scripted_skill_sequence_lands_on_the_pad() {
    // Takeoff, center, land in order: the selector's task and the baselines' are solvable, and
    // pay what they say: the landing's 1000 (intermediate goals: 100 + 100 more, once each).
    for (k, task) in Task::all()[3..].iter().enumerate() {
        let mut env = make(task);
        let out = run_script(&mut env, 10 + k as u64);
        eprintln!("{}: {} steps, return {:.1}", task.id(), out.steps, out.ret);
        assert!(out.terminated && out.success && *out.rewards.last().unwrap() >= 1000.0, "{}", task.id());
        match task {
            Task::Selector(_) | Task::Sparse(_) => assert_eq!(out.ret, 1000.0),
            Task::IntermediateGoals(_) => {
                assert_eq!(out.ret, 1200.0);
                assert_eq!(out.rewards.iter().filter(|&&r| r == 100.0).count(), 2);
                assert_eq!(info(&env, "goals_reached"), 2.0);
            }
            _ => assert!(out.ret > 1000.0 && out.rewards.iter().all(|&r| r > 0.0)),
        }
    }
    // Doing nothing on the sparse task earns nothing and ends at the horizon.
    let mut env = make(&Task::all()[4]);
    let mut obs = [0f32; 8];
    env.reset(Some(0), &mut obs).unwrap();
    let mut total = 0.0;
    for t in 0..1000 {
        let step = env.step(Action::Discrete(0), &mut obs).unwrap();
        total += step.reward;
        assert!(!step.terminated && step.truncated == (t == 999));
    }
    assert_eq!(total, 0.0);
}

#[test]
fn crashing_and_leaving_cost_the_crash_reward() {
    // Full throttle straight up leaves through the ceiling, from every start.
    for task in Task::all() {
        let mut env = make(&task);
        let mut obs = [0f32; 8];
        env.reset(Some(2), &mut obs).unwrap();
        let mut last = None;
        for _ in 0..400 {
            let step = env.step(Action::Discrete(2), &mut obs).unwrap();
            if step.terminated || step.truncated {
                last = Some(step);
                break;
            }
        }
        let step = last.unwrap_or_else(|| panic!("{}: full throttle never ended", task.id()));
        if matches!(task, Task::Takeoff(_)) {
            // Takeoff's goal lies on the way up: the episode ends there, a success.
            assert!(step.terminated && step.reward >= 100.0 && info(&env, "success") == 1.0, "{step:?}");
            continue;
        }
        assert!(step.terminated && step.reward == -100.0, "{}: {step:?}", task.id());
        assert_eq!((info(&env, "out_of_bounds"), info(&env, "crashed")), (1.0, 0.0), "{}", task.id());
        // Passing through takeoff's goal on the way up is takeoff's success; nothing else succeeds.
        assert_eq!(info(&env, "success"), if matches!(task, Task::Takeoff(_)) { 1.0 } else { 0.0 }, "{}", task.id());
    }
    // Center flown into the platform's side (its start state given 5 units/s to the right, at
    // mid height): a crash.
    let hard = HardLanderConfig::default();
    let mut env = make(&Task::all()[1]);
    let mut obs = [0f32; 8];
    env.reset(Some(2), &mut obs).unwrap();
    let mut state = env.state();
    let mut data = state.data[..STATE_LEN].to_vec();
    for body in 0..3 {
        data[11 + 6 * body + 1] += hard.pad_y() - hard.platform_height / 2.0 - TaskRules::default().cruise_y;
        data[11 + 6 * body + 3] = 5.0;
    }
    data.extend_from_slice(&state.data[state.data.len() - TASK_TAIL..]);
    state.data = data;
    env.set_state(&state, &mut obs).unwrap();
    let mut last = None;
    for _ in 0..100 {
        let step = env.step(Action::Discrete(0), &mut obs).unwrap();
        if step.terminated {
            last = Some(step);
            break;
        }
    }
    assert_eq!(last.map(|s| s.reward), Some(-100.0));
    assert_eq!((info(&env, "crashed"), info(&env, "out_of_bounds")), (1.0, 0.0));
    assert!(env.inner().lander().lander_status().unwrap().x < hard.platform_x - hard.platform_width / 2.0);
}

#[test]
fn land_can_start_moving_and_still_starts_as_before_without_velocity_noise() {
    let hard = HardLanderConfig::default();
    let moving = Task::Land(LandReward { start_vx_noise: 2.0, start_vy_noise: 1.0, ..LandReward::default() });
    let (mut still, mut moved) = (make(&Task::Land(LandReward::default())), make(&moving));
    let (mut a, mut b) = ([0f32; 8], [0f32; 8]);
    let mut fastest: f64 = 0.0;
    for seed in 0..20 {
        still.reset(Some(seed), &mut a).unwrap();
        moved.reset(Some(seed), &mut b).unwrap();
        // The position draws come first, so the same seed starts at the same place (moved by
        // the reset's one step, 1/50 s, at most 0.05 units: 0.005 in observation units).
        assert!((a[0] - b[0]).abs() < 0.006 && (a[1] - b[1]).abs() < 0.006, "seed {seed}: {a:?} {b:?}");
        let s = moved.inner().lander().lander_status().unwrap();
        // Within the boxes (one reset step of gravity aside: 0.2 units/s).
        assert!(s.vx.abs() <= 2.0 + 1e-6 && s.vy.abs() <= 1.0 + 0.21, "seed {seed}: {s:?}");
        assert!(!s.game_over && s.y > hard.pad_y() + 1.0, "{s:?}");
        fastest = fastest.max(s.vx.abs());
    }
    assert!(fastest > 1.0, "20 starts drawn from +-2 reach at most {fastest}");
}

#[test]
fn bad_kwargs_are_typed_errors() {
    let hard = HardLanderConfig::default();
    let rules = TaskRules::default;
    let cases: Vec<(HardLanderConfig, TaskRules, Task)> = vec![
        (HardLanderConfig { platform_width: -1.0, ..hard.clone() }, rules(), Task::all()[0].clone()),
        (HardLanderConfig { platform_height: 0.0, ..hard.clone() }, rules(), Task::all()[0].clone()),
        (HardLanderConfig { platform_x: 19.5, ..hard.clone() }, rules(), Task::all()[0].clone()),
        (HardLanderConfig { start_x: f64::NAN, ..hard.clone() }, rules(), Task::all()[0].clone()),
        (HardLanderConfig { gravity: -13.0, ..hard.clone() }, rules(), Task::all()[0].clone()),
        (hard.clone(), TaskRules { cruise_y: 5.0, ..rules() }, Task::all()[0].clone()),
        (hard.clone(), TaskRules { goal_radius: 0.0, ..rules() }, Task::all()[0].clone()),
        (hard.clone(), TaskRules { ceiling: f64::INFINITY, ..rules() }, Task::all()[0].clone()),
        (hard.clone(), rules(), Task::Center(CenterReward { start_noise: 4.0, ..Default::default() })),
        (hard.clone(), rules(), Task::Land(LandReward { start_noise: -0.1, ..Default::default() })),
        (hard.clone(), rules(), Task::Land(LandReward { start_vx_noise: -1.0, ..Default::default() })),
        (hard.clone(), rules(), Task::Land(LandReward { start_vy_noise: f64::NAN, ..Default::default() })),
        (hard.clone(), rules(), Task::Sparse(SparseReward { success_reward: f64::NAN })),
    ];
    for (lander, rules, task) in cases {
        match LunarLanderTask::new(&lander, rules.clone(), task.clone()) {
            Err(EnvError::Config(msg)) => eprintln!("refused: {msg}"),
            Err(e) => panic!("{lander:?} {rules:?} {task:?}: not a config error: {e}"),
            Ok(_) => panic!("{lander:?} {rules:?} {task:?}: accepted"),
        }
    }
    // Keyword arguments as JSON: one flat object, every field optional.
    let config: TaskConfig<TakeoffReward> =
        serde_json::from_str(r#"{"platform_height": 2.5, "goal_radius": 0.4, "vx_penalty": 1.0}"#).unwrap();
    assert_eq!((config.lander.platform_height, config.rules.goal_radius, config.reward.vx_penalty), (2.5, 0.4, 1.0));
    assert_eq!(config.lander.start_x, hard.start_x);
    assert!(serde_json::from_str::<TaskConfig<LandReward>>(r#"{"legs_bonus": "x"}"#).is_err());
}

/// Each id's start picture (seed 0): the bare variant's and every task's.
fn start_pictures() -> Vec<(&'static str, Canvas)> {
    let mut obs = [0f32; 8];
    let mut bare = HardLanderConfig::default().make().unwrap();
    bare.reset(Some(0), &mut obs).unwrap();
    let mut out = vec![(HARD_ID, bare.render().unwrap())];
    for task in Task::all() {
        let mut env = make(&task);
        env.reset(Some(0), &mut obs).unwrap();
        out.push((task.id(), env.render().unwrap()));
    }
    out
}

/// A picture shows the scene: several colours, the platform white (moon) where the sky would be
/// black, the sky black beside it.
fn check_picture(id: &str, p: &Picture) {
    let hard = HardLanderConfig::default();
    let at = |x: f64, y: f64| p.pixel((x * SCALE) as usize, (VIEWPORT_H - y * SCALE) as usize);
    assert_eq!(p.size(), (600, 400), "{id}");
    assert!(p.colours() >= 4, "{id}: {} colours", p.colours());
    let mid = hard.ground_y + hard.platform_height / 2.0;
    assert_eq!(at(hard.platform_x, mid), [255, 255, 255], "{id}: the platform");
    assert_eq!(at(hard.platform_x + hard.platform_width / 2.0 + 1.0, mid), [0, 0, 0], "{id}: the sky beside it");
    assert_eq!(at(1.0, hard.ground_y / 2.0), [255, 255, 255], "{id}: the ground");
}

#[test]
fn start_pictures_show_the_platform() {
    // Drawn now and committed (docs/img/lunarlander-hard, written by `write_start_pictures`).
    check_pictures(&docs_img("lunarlander-hard"), start_pictures(), check_picture);
}

/// Rewrites docs/img/lunarlander-hard/*.png: `cargo test --release -p devvfs-envs --test
/// lunar_lander_hard -- --ignored write_start_pictures`.
#[test]
#[ignore]
fn write_start_pictures() {
    write_pictures(&docs_img("lunarlander-hard"), start_pictures());
}


#[test]
fn registered_as_env_specs() {
    let mut obs = [0f32; 8];
    let mut plain: Vec<(Box<dyn Env>, u64)> = vec![(Box::new(HardLanderConfig::default().make().unwrap()), 1000)];
    for task in Task::all() {
        let limit = task.max_episode_steps();
        plain.push((Box::new(make(&task)), limit));
    }
    for (mut ours, limit) in plain {
        let id = ours.id().to_string();
        let spec = registry::spec(&id).unwrap();
        assert_eq!((spec.max_episode_steps, spec.dt), (limit, 0.02), "{id}");
        let mut made = registry::make(&id).unwrap();
        let mut obs2 = [0f32; 8];
        ours.reset(Some(4), &mut obs).unwrap();
        made.reset(Some(4), &mut obs2).unwrap();
        assert_eq!((obs, ours.state()), (obs2, made.state()), "{id}: make(id) is the plain constructor");
        for t in 0..limit {
            let (a, b) = (ours.step(Action::Discrete((t % 4) as u32), &mut obs).unwrap(), made.step(Action::Discrete((t % 4) as u32), &mut obs2).unwrap());
            assert_eq!((obs, a, ours.info()), (obs2, b, made.info()), "{id} step {t}");
            if a.terminated {
                break;
            }
            assert_eq!(a.truncated, t + 1 == limit, "{id}: its time limit");
        }
    }
    // Keyword arguments: checked by the task, unknown names refused, values reach the task.
    let e = registry::make_with("LunarLanderHard-Takeoff-v0", &serde_json::json!({ "goal_radius": -1.0 })).err().unwrap();
    assert!(e.to_string().contains("goal_radius"), "{e}");
    let e = registry::make_with("LunarLanderHard-Land-v0", &serde_json::json!({ "vx_penalty": 1.0 })).err().unwrap();
    assert!(e.to_string().contains("no keyword argument `vx_penalty`"), "{e}");
    let e = registry::make_with("LunarLanderHard-v0", &serde_json::json!({ "cruise_y": 8.0 })).err().unwrap();
    assert!(e.to_string().contains("no keyword argument `cruise_y`"), "{e}");
    let still = serde_json::json!({ "start_noise": 0.0, "platform_height": 2.0 });
    let mut center = registry::make_with("LunarLanderHard-Center-v0", &still).unwrap();
    let mut starts = Vec::new();
    for seed in [1, 2] {
        center.reset(Some(seed), &mut obs).unwrap();
        starts.push(obs);
    }
    assert_eq!(starts[0], starts[1], "no start noise");
    let top = HardLanderConfig::default().ground_y + 2.0;
    let expected = ((TaskRules::default().cruise_y - (top + 0.6)) / (WORLD_H / 2.0)) as f32;
    assert!((obs[1] - expected).abs() < 0.01, "the observation's y is relative to the 2-unit platform's top");
}

#[test]
fn takeoffs_resting_starts_begin_after_the_delay() {
    let task = Task::Takeoff(TakeoffReward { start_lift: 5.0, rest_after_steps: 100, ..TakeoffReward::default() });
    let mut env = make(&task);
    let mut obs = [0f32; 8];
    let (mut steps, mut before, mut after, mut resting_after) = (0u64, 0, 0, 0);
    for seed in 0..200 {
        let start_steps = steps;
        env.reset(Some(seed), &mut obs).unwrap();
        let resting = obs[6] == 1.0 && obs[7] == 1.0;
        if start_steps < 100 {
            assert!(!resting, "lifted starts only in the first 100 steps (reset {seed} after {start_steps})");
            before += 1;
        } else {
            after += 1;
            resting_after += resting as usize;
        }
        for _ in 0..10 {
            steps += 1;
            let s = env.step(Action::Discrete(0), &mut obs).unwrap();
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    assert!(before >= 10 && after >= 150, "{before} {after}");
    assert!(resting_after * 4 >= after && resting_after * 4 <= 3 * after, "{resting_after} of {after} starts rest after the delay (rest_fraction 0.5)");
    // A fresh environment starts over (the delay counts this environment's steps).
    let mut fresh = make(&task);
    fresh.reset(Some(40), &mut obs).unwrap();
    assert!(!(obs[6] == 1.0 && obs[7] == 1.0));
}
