//! The thesis's BipedalWalker terrains (6.1.1) and tasks (6.1.2-6.1.4): without their obstacles
//! (and on Gymnasium's hills) they are Gymnasium's BipedalWalker-v3 bit for bit; the overhang is
//! a body (an upright walker runs into it and falls, the lidar sees it when it is below the
//! hull); each step's top is where it is configured; each task's reset is deterministic, its
//! rewards are what the module says, its state round-trips mid-episode; every id is an EnvSpec;
//! the start pictures show the overhang and the stairs.
mod common;

use common::pictures::{check_pictures, docs_img, write_pictures};
use common::{assert_refuses, info, reference_rollout, replay, spoilt, Tolerance};
use devvfs_envs::box2d::bipedal_walker::{BipedalWalker, Scene, HULL_AHEAD, INIT_X, TERRAIN_HEIGHT};
use devvfs_envs::box2d::bipedal_walker_course::*;
use devvfs_envs::box2d::bipedal_walker_tasks::*;
use devvfs_envs::{registry, Action, Env, SimState, SimStateJson, TimeLimit};
use devvfs_core::canvas::Canvas;
use devvfs_core::fixtures::Picture;

fn make(task: &Task) -> TimeLimit<BipedalWalkerTask> {
    BipedalWalkerTask::make(&CourseConfig::default(), TaskRules::default(), task.clone()).unwrap()
}

/// Gymnasium's `BipedalWalkerHeuristics` (bipedal_walker.py), line for line but in float64
/// (numpy computes it in float32): an upright gait that reads no lidar value.
struct Heuristic {
    state: u8,
    moving_leg: usize,
    supporting_knee_angle: f64,
}

impl Heuristic {
    const STAY_ON_ONE_LEG: u8 = 1;
    const PUT_OTHER_DOWN: u8 = 2;
    const PUSH_OFF: u8 = 3;
    const SPEED: f64 = 0.29;
    const SUPPORT_KNEE_ANGLE: f64 = 0.1;

    fn new() -> Self {
        Heuristic { state: Self::STAY_ON_ONE_LEG, moving_leg: 0, supporting_knee_angle: Self::SUPPORT_KNEE_ANGLE }
    }

    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        let s: Vec<f64> = obs.iter().map(|&v| v as f64).collect();
        let supporting_leg = 1 - self.moving_leg;
        let (moving, supporting) = (4 + 5 * self.moving_leg, 4 + 5 * supporting_leg);
        let mut hip_targ = [None; 2];
        let mut knee_targ = [None; 2];
        if self.state == Self::STAY_ON_ONE_LEG {
            hip_targ[self.moving_leg] = Some(1.1);
            knee_targ[self.moving_leg] = Some(-0.6);
            self.supporting_knee_angle += 0.03;
            if s[2] > Self::SPEED {
                self.supporting_knee_angle += 0.03;
            }
            self.supporting_knee_angle = self.supporting_knee_angle.min(Self::SUPPORT_KNEE_ANGLE);
            knee_targ[supporting_leg] = Some(self.supporting_knee_angle);
            if s[supporting] < 0.10 {
                self.state = Self::PUT_OTHER_DOWN;
            }
        }
        if self.state == Self::PUT_OTHER_DOWN {
            hip_targ[self.moving_leg] = Some(0.1);
            knee_targ[self.moving_leg] = Some(Self::SUPPORT_KNEE_ANGLE);
            knee_targ[supporting_leg] = Some(self.supporting_knee_angle);
            if s[moving + 4] != 0.0 {
                self.state = Self::PUSH_OFF;
                self.supporting_knee_angle = s[moving + 2].min(Self::SUPPORT_KNEE_ANGLE);
            }
        }
        if self.state == Self::PUSH_OFF {
            knee_targ[self.moving_leg] = Some(self.supporting_knee_angle);
            knee_targ[supporting_leg] = Some(1.0);
            if s[supporting + 2] > 0.88 || s[2] > 1.2 * Self::SPEED {
                self.state = Self::STAY_ON_ONE_LEG;
                self.moving_leg = 1 - self.moving_leg;
            }
        }
        // Python's `if hip_targ[0]:` is false for None and for 0.0.
        let set = |t: Option<f64>| t.filter(|&v| v != 0.0);
        let mut hip_todo = [0.0; 2];
        let mut knee_todo = [0.0; 2];
        for leg in 0..2 {
            let b = 4 + 5 * leg;
            if let Some(t) = set(hip_targ[leg]) {
                hip_todo[leg] = 0.9 * (t - s[b]) - 0.25 * s[b + 1];
            }
            if let Some(t) = set(knee_targ[leg]) {
                knee_todo[leg] = 4.0 * (t - s[b + 2]) - 0.25 * s[b + 3];
            }
            hip_todo[leg] -= 0.9 * (0.0 - s[0]) - 1.5 * s[1];
            knee_todo[leg] -= 15.0 * s[3];
        }
        [hip_todo[0], knee_todo[0], hip_todo[1], knee_todo[1]].map(|v| (0.5 * v).clamp(-1.0, 1.0) as f32)
    }
}

/// Walks `env` with the heuristic from `reset(seed)` until it terminates or `steps` pass;
/// returns every step's (observation, reward, terminated) and the hull's x after it.
fn walk(env: &mut dyn Env, seed: u64, steps: usize, hull_x: impl Fn(&dyn Env) -> f64) -> Vec<(Vec<f32>, f64, bool, f64)> {
    let mut obs = vec![0f32; 24];
    env.reset(Some(seed), &mut obs).unwrap();
    let mut h = Heuristic::new();
    let mut out = Vec::new();
    for _ in 0..steps {
        let a = h.act(&obs);
        let step = env.step(Action::Continuous(&a), &mut obs).unwrap();
        out.push((obs.clone(), step.reward, step.terminated, hull_x(&*env)));
        if step.terminated || step.truncated {
            break;
        }
    }
    out
}

#[test]
fn without_its_obstacles_it_is_gymnasium_bit_for_bit() {
    // Each terrain with its overhang and stairs taken away and Gymnasium's hills back is
    // Gymnasium's terrain; built so, under the variant's id, it replays Gymnasium's own
    // BipedalWalker-v3 rollouts with zero tolerance.
    let bare = CourseConfig { flat_ground: false, obstacles: false, ..CourseConfig::default() };
    let exact = Tolerance { atol: 0.0, rtol: 0.0 };
    for terrain in Terrain::ALL {
        assert_eq!(bare.scene(terrain).unwrap(), Scene::GYMNASIUM);
        assert!(!CourseConfig::default().scene(terrain).unwrap().bodies.is_empty());
    }
    for (seed, mode) in [(0, "random"), (3, "scripted"), (8, "scripted")] {
        let rollout = reference_rollout("BipedalWalker-v3", seed, 700, mode, "{}");
        for terrain in Terrain::ALL {
            let mut env = bare.make(terrain).unwrap();
            let worst = replay(&mut env, &rollout, exact).unwrap_or_else(|e| panic!("{terrain:?} seed {seed} {mode}: {e}"));
            assert_eq!(worst, 0.0);
        }
    }
    // Flat ground makes the hills' draws all the same: the clouds and the hull's initial push
    // (the observation after reset) are Gymnasium's.
    let flat = CourseConfig { obstacles: false, ..CourseConfig::default() };
    let (mut ours, mut gym) = (flat.make(Terrain::Course).unwrap(), BipedalWalker::make(Default::default()).unwrap());
    let (mut oa, mut ob) = ([0f32; 24], [0f32; 24]);
    for seed in [0, 5] {
        ours.reset(Some(seed), &mut oa).unwrap();
        gym.reset(Some(seed), &mut ob).unwrap();
        let (sa, sb) = (ours.state(), gym.state());
        assert_eq!(sa.data[261..361], sb.data[261..361], "clouds, seed {seed}");
        assert_eq!(sa.rng, sb.rng, "the stream after reset, seed {seed}");
        assert!(sa.data[61..261].iter().all(|&y| y == TERRAIN_HEIGHT), "flat");
        assert!(sb.data[61..261].iter().any(|&y| (y - TERRAIN_HEIGHT).abs() > 0.1), "Gymnasium's hills");
        assert_eq!(oa[..4], ob[..4], "the hull after the initial push, seed {seed}");
    }
}

#[test]
fn the_overhang_is_a_body_the_walker_runs_into_and_the_lidar_sees() {
    let course = CourseConfig::default();
    let (x0, x1) = course.layout(Terrain::Grass).overhang.unwrap();
    // Gymnasium's upright gait on the grass terrain: its hull's nose hits the overhang's near
    // edge and the walk ends as a fall (-100), at standing height.
    let mut grass = course.make(Terrain::Grass).unwrap();
    let walked = walk(&mut grass, 2, 1000, |e| e.state().data[26]);
    let &(_, reward, terminated, x) = walked.last().unwrap();
    let status = grass.inner().walker_status().unwrap();
    eprintln!("upright gait: fell after {} steps, hull at x {x:.3} y {:.3} (overhang from {x0})", walked.len(), status.y - TERRAIN_HEIGHT);
    assert!(terminated && reward == -100.0 && status.game_over, "{status:?}");
    assert!((x + HULL_AHEAD - x0).abs() < 0.3, "the nose at the overhang: hull x {x}");
    assert!(status.y - TERRAIN_HEIGHT > 1.9, "standing height: {status:?}");
    // Without it the same gait walks on past where it was.
    let mut bare = CourseConfig { obstacles: false, ..course.clone() }.make(Terrain::Grass).unwrap();
    let free = walk(&mut bare, 2, 1000, |e| e.state().data[26]);
    assert!(free.iter().any(|w| w.3 > x1 + 1.0), "no overhang, no fall");

    // The lidar sees it: lowered to 1.5 above the ground, below the upright hull's centre, the
    // near-horizontal rays hit its near face while the walker approaches; the gait does not read
    // the lidar, so the walk is the bare one until then and every difference is the overhang.
    let low = CourseConfig { overhang_clearance: 1.5, ..course.clone() };
    let mut env = low.make(Terrain::Grass).unwrap();
    let near = walk(&mut env, 2, 1000, |e| e.state().data[26]);
    let mut seen = 0;
    for (t, (w, f)) in near.iter().zip(&free).enumerate() {
        if w.2 {
            break; // the hull touched it
        }
        let (lidar_low, lidar_free) = (&w.0[14..24], &f.0[14..24]);
        assert_eq!(w.0[..14], f.0[..14], "step {t}: the same walk until the hull touches it");
        if lidar_low != lidar_free {
            assert!(lidar_low.iter().zip(lidar_free).all(|(a, b)| a <= b), "step {t}: shorter, never longer");
            seen += 1;
        }
    }
    eprintln!("overhang at clearance 1.5: seen by the lidar on {seen} steps before contact (of {})", near.len());
    assert!(seen >= 3, "the lidar saw the overhang on {seen} steps");
    // At the default clearance it is above the upright hull's centre: the downward rays pass
    // under it, and the lidar reads as on bare ground (what the task's observation shows).
    let default_seen = walked.iter().zip(&free).filter(|(w, f)| w.0[14..24] != f.0[14..24]).count();
    eprintln!("overhang at the default clearance {}: seen on {default_seen} steps", course.overhang_clearance);
}

#[test]
fn surfaces_are_where_configured() {
    let custom = CourseConfig { stair_count: 4, stair_rise: 0.4, stair_run: 1.5, stairs_down: false, ..CourseConfig::default() };
    for course in [CourseConfig::default(), custom] {
        for terrain in Terrain::ALL {
            let mut env = course.build(terrain, terrain.id()).unwrap();
            let mut obs = [0f32; 24];
            env.reset(Some(0), &mut obs).unwrap();
            let layout = course.layout(terrain);
            let g = TERRAIN_HEIGHT as f32 as f64;
            let close = |got: Option<f64>, want: f64, at: f64| {
                let got = got.unwrap_or_else(|| panic!("{terrain:?}: nothing at x {at}"));
                assert!((got - want).abs() < 1e-5, "{terrain:?} at x {at}: surface {got}, expected {want}");
            };
            if let Some((x0, x1)) = layout.stairs {
                let n = course.stair_count as usize;
                let treads = if course.stairs_down { 2 * n - 1 } else { n };
                assert!((x1 - x0 - treads as f64 * course.stair_run).abs() < 1e-9);
                for j in 0..treads {
                    let x = x0 + (j as f64 + 0.5) * course.stair_run;
                    let up = if j < n { j + 1 } else { 2 * n - 1 - j };
                    close(env.surface_height(x), g + up as f64 * course.stair_rise, x);
                }
                close(env.surface_height(x0 - 0.1), g, x0 - 0.1);
                close(env.surface_height(x1 + 0.1), g, x1 + 0.1);
            }
            if let Some((x0, x1)) = layout.overhang {
                let top = g + course.overhang_clearance + course.overhang_thickness;
                close(env.surface_height((x0 + x1) / 2.0), top, (x0 + x1) / 2.0);
                close(env.surface_height(x0 - 0.1), g, x0 - 0.1);
                close(env.surface_height(x1 + 0.1), g, x1 + 0.1);
            }
            let last = layout.stairs.or(layout.overhang).unwrap().1;
            assert!((layout.finish_x - last - 1.0).abs() < 1e-12, "the finish: the whole hull past the last obstacle");
        }
    }
    // The course: the overhang, the gap, the stairs.
    let c = CourseConfig::default();
    let l = c.layout(Terrain::Course);
    assert_eq!(l.stairs.unwrap().0, l.overhang.unwrap().1 + c.stairs_gap);
}

#[test]
fn resets_are_deterministic_and_start_before_the_obstacles() {
    let course = CourseConfig::default();
    for task in Task::all() {
        let (mut a, mut b) = (make(&task), make(&task));
        let (mut oa, mut ob) = ([0f32; 24], [0f32; 24]);
        let mut starts = Vec::new();
        for seed in [0, 1, 2] {
            a.reset(Some(seed), &mut oa).unwrap();
            b.reset(Some(seed), &mut ob).unwrap();
            assert_eq!(oa, ob, "{}: reset({seed}) twice", task.id());
            assert_eq!(a.state(), b.state(), "{}: reset({seed}) twice", task.id());
            assert_eq!((info(&a, "success"), info(&a, "fell"), info(&a, "waypoints_reached")), (0.0, 0.0, 0.0));
            let s = a.inner().walker().walker_status().unwrap();
            let layout = course.layout(task.terrain());
            let first = layout.overhang.or(layout.stairs).unwrap().0;
            assert!((s.x - INIT_X).abs() < 0.05 && s.x + HULL_AHEAD < first, "{}: {s:?}", task.id());
            assert!((info(&a, "progress") - s.x / layout.finish_x).abs() < 1e-12);
            starts.push(oa);
        }
        assert_ne!(starts[0], starts[1], "{}: Gymnasium's random push at reset", task.id());
    }
}

/// Moves every walker body `dx` along x in a state (hull and the four leg parts), and
/// Gymnasium's `prev_shaping` with them (130 / SCALE per unit), so the move earns nothing.
fn shifted(state: &SimState, dx: f64) -> SimState {
    let mut s = state.clone();
    for body in 0..5 {
        s.data[26 + 6 * body] += dx;
    }
    s.data[6] += 130.0 * dx / 30.0;
    s
}

#[test]
fn rewards_are_what_the_tasks_say() {
    let course = CourseConfig::default();
    let seed = 4;
    // Each task walked by the heuristic next to the bare course terrain (Gymnasium's reward) and
    // the skills' bare terrains, with the same actions: identical physics, the task's reward.
    for task in Task::all() {
        let mut env = make(&task);
        let mut gym = course.make(task.terrain()).unwrap();
        let (mut obs, mut gobs) = ([0f32; 24], [0f32; 24]);
        env.reset(Some(seed), &mut obs).unwrap();
        gym.reset(Some(seed), &mut gobs).unwrap();
        let mut h = Heuristic::new();
        let mut paid_waypoints = 0.0;
        for t in 0..1000 {
            let a = h.act(&obs);
            let s = env.step(Action::Continuous(&a), &mut obs).unwrap();
            let g = gym.step(Action::Continuous(&a), &mut gobs).unwrap();
            assert_eq!(obs, gobs, "{} step {t}", task.id());
            let st = env.inner().walker().walker_status().unwrap();
            let energy: f64 = a.iter().map(|v| 0.028 * v.abs().min(1.0) as f64).sum();
            if g.terminated {
                // The upright gait runs into the overhang or stumbles on the stairs.
                assert!(s.terminated && s.reward == -100.0 && info(&env, "fell") == 1.0, "{} step {t}", task.id());
                assert_eq!(g.reward, -100.0);
                break;
            }
            assert!(!s.terminated, "{} step {t}", task.id());
            let expected = match &task {
                Task::Grass(r) => g.reward + r.velocity_weight * st.vx,
                Task::Stairs(r) => {
                    let excess = ((obs[4] as f64 - obs[9] as f64).abs() - r.hip_spread_limit).max(0.0);
                    g.reward + r.velocity_weight * st.vx - r.hip_penalty * excess
                }
                Task::Selector(_) | Task::Sparse(_) => 0.0,
                Task::IntermediateGoals(r) => {
                    let new = info(&env, "waypoints_reached") - paid_waypoints;
                    paid_waypoints += new;
                    new * r.waypoint_reward
                }
                Task::Distance(r) => {
                    // Gymnasium's reward with its energy cost given back (float32 rounding aside).
                    assert!((s.reward - r.velocity_weight * st.vx - g.reward - energy).abs() < 1e-5, "step {t}");
                    st.shaping_reward + r.velocity_weight * st.vx
                }
            };
            assert!((s.reward - expected).abs() < 1e-9, "{} step {t}: {} vs {expected}", task.id(), s.reward);
        }
        if matches!(task, Task::IntermediateGoals(_)) {
            assert!(paid_waypoints >= 1.0, "the gait passed a waypoint before the overhang");
        }
    }

    // Success: moved to just before the finish line, the walker crosses it; the reward holds the
    // success reward, the episode ends, progress is 1 (the overhang raised out of the way: at the
    // finish line the hull's rear has just left the overhang). The fall ends it with -100.
    let high = CourseConfig { overhang_clearance: 4.0, ..CourseConfig::default() };
    for task in Task::all() {
        let mut env = BipedalWalkerTask::make(&high, TaskRules::default(), task.clone()).unwrap();
        let mut obs = [0f32; 24];
        env.reset(Some(seed), &mut obs).unwrap();
        let finish = env.inner().layout().finish_x;
        let mut s = env.state();
        s = shifted(&s, finish - 0.02 - env.inner().walker().walker_status().unwrap().x);
        s.data[26 + 3] = 2.0; // the hull's vx: it moves on by 0.04 in a step
        env.set_state(&s, &mut obs).unwrap();
        let step = env.step(Action::Continuous(&[0.0; 4]), &mut obs).unwrap();
        // The skills and the distance baseline add their small per-step terms; the moved walker
        // passed every waypoint in one step.
        let (success_reward, others) = match &task {
            Task::Grass(r) => (r.success_reward, 1.0),
            Task::Stairs(r) => (r.success_reward, 1.0),
            Task::Selector(r) | Task::Sparse(r) => (r.success_reward, 0.0),
            Task::IntermediateGoals(r) => (r.success_reward + info(&env, "waypoints_reached") * r.waypoint_reward, 0.0),
            Task::Distance(r) => (r.success_reward, 1.0),
        };
        assert!(step.terminated && (step.reward - success_reward).abs() <= others, "{}: {step:?}", task.id());
        assert_eq!((info(&env, "success"), info(&env, "fell"), info(&env, "progress")), (1.0, 0.0, 1.0), "{}", task.id());

        // No torque: the walker folds up and its hull hits the ground.
        env.reset(Some(seed), &mut obs).unwrap();
        let mut last = None;
        for _ in 0..300 {
            let step = env.step(Action::Continuous(&[0.0; 4]), &mut obs).unwrap();
            if step.terminated {
                last = Some(step);
                break;
            }
        }
        let last = last.unwrap_or_else(|| panic!("{}: never fell", task.id()));
        assert_eq!(last.reward, -100.0, "{}", task.id());
        assert_eq!((info(&env, "success"), info(&env, "fell")), (0.0, 1.0), "{}", task.id());
        assert!(info(&env, "progress") > 0.1 && info(&env, "progress") < 0.5, "{}", task.id());
    }
}

#[test]
fn states_round_trip_mid_episode() {
    for task in Task::all() {
        for k in [1usize, 40, 150] {
            let mut a = make(&task);
            let mut oa = [0f32; 24];
            a.reset(Some(k as u64), &mut oa).unwrap();
            let mut h = Heuristic::new();
            for _ in 0..k {
                let x = h.act(&oa);
                if a.step(Action::Continuous(&x), &mut oa).unwrap().terminated {
                    break;
                }
            }
            let s = a.state();
            let json = serde_json::to_string(&SimStateJson::from(&s)).unwrap();
            let s2 = serde_json::from_str::<SimStateJson>(&json).unwrap().to_sim().unwrap();
            let (mut b, mut c) = (make(&task), make(&task));
            let (mut ob, mut oc) = ([0f32; 24], [0f32; 24]);
            c.reset(Some(99), &mut oc).unwrap(); // another history must not matter
            b.set_state(&s2, &mut ob).unwrap();
            c.set_state(&s, &mut oc).unwrap();
            assert_eq!((ob, oc), (oa, oa), "{} after {k}: restored observation", task.id());
            assert!(b.state().data.iter().zip(&s.data).all(|(x, y)| x.to_bits() == y.to_bits()), "{}: state read back", task.id());
            assert_eq!((b.info(), c.info()), (a.info(), a.info()), "{}: task variables", task.id());
            // Two restores continue identically (rewards, flags and task variables too).
            let (mut hb, mut hc) = (Heuristic::new(), Heuristic::new());
            for t in 0..60 {
                let (xb, xc) = (hb.act(&ob), hc.act(&oc));
                let (sb, sc) = (b.step(Action::Continuous(&xb), &mut ob).unwrap(), c.step(Action::Continuous(&xc), &mut oc).unwrap());
                assert_eq!((ob, sb, b.info()), (oc, sc, c.info()), "{} after {k}, step {t}", task.id());
                if sb.terminated {
                    break;
                }
            }
        }
    }
    // Bad task values are typed errors and leave the environment as it was.
    let mut env = make(&Task::IntermediateGoals(GoalsReward::default()));
    let mut obs = [0f32; 24];
    env.reset(Some(1), &mut obs).unwrap();
    let before = env.state();
    let n = before.data.len();
    let edit = |i: usize, v: f64| spoilt(&before, |s| s.data[i] = v);
    let wrong_id = SimState { env_id: "BipedalWalkerCourse-v0".into(), ..before.clone() };
    let short = SimState { data: before.data[..2].to_vec(), ..before.clone() };
    let bad = [edit(n - 3, 0.5), edit(n - 2, 2.0), edit(n - 1, -1.0), edit(n - 1, 1.5), edit(n - 1, 1e6), wrong_id, short];
    assert_refuses(&mut env, bad, &mut obs);
    assert_eq!(env.state(), before);
}

#[test]
fn registered_as_env_specs() {
    let course = CourseConfig::default();
    let mut plain: Vec<Box<dyn Env>> = Terrain::ALL.iter().map(|&t| Box::new(course.make(t).unwrap()) as Box<dyn Env>).collect();
    plain.extend(Task::all().iter().map(|t| Box::new(make(t)) as Box<dyn Env>));
    let (mut oa, mut ob) = ([0f32; 24], [0f32; 24]);
    for mut ours in plain {
        let id = ours.id().to_string();
        let spec = registry::spec(&id).unwrap();
        assert_eq!((spec.max_episode_steps, spec.dt), (1600, 0.02), "{id}");
        let mut made = registry::make(&id).unwrap();
        ours.reset(Some(4), &mut oa).unwrap();
        made.reset(Some(4), &mut ob).unwrap();
        assert_eq!((oa, ours.state()), (ob, made.state()), "{id}: make(id) is the plain constructor");
        let mut h = Heuristic::new();
        for t in 0..200 {
            let x = h.act(&oa);
            let (a, b) = (ours.step(Action::Continuous(&x), &mut oa).unwrap(), made.step(Action::Continuous(&x), &mut ob).unwrap());
            assert_eq!((oa, a, ours.info()), (ob, b, made.info()), "{id} step {t}");
            if a.terminated {
                break;
            }
        }
    }
    // Keyword arguments: checked, unknown names refused, values reach the terrain.
    let e = registry::make_with("BipedalWalkerGrass-v0", &serde_json::json!({ "overhang_clearance": -1.0 })).err().unwrap();
    assert!(e.to_string().contains("overhang_clearance"), "{e}");
    let e = registry::make_with("BipedalWalkerCourse-v0", &serde_json::json!({ "stair_run": 30.0 })).err().unwrap();
    assert!(e.to_string().contains("past Gymnasium's end of the terrain"), "{e}");
    let e = registry::make_with("BipedalWalkerCourse-Grass-v0", &serde_json::json!({ "hip_penalty": 1.0 })).err().unwrap();
    assert!(e.to_string().contains("no keyword argument `hip_penalty`"), "{e}");
    let e = registry::make_with("BipedalWalkerStairs-v0", &serde_json::json!({ "fall_reward": 1.0 })).err().unwrap();
    assert!(e.to_string().contains("no keyword argument `fall_reward`"), "{e}");
    let e = registry::make_with("BipedalWalkerCourse-Stairs-v0", &serde_json::json!({ "stairs_x": 3.0 })).err().unwrap();
    assert!(e.to_string().contains("ahead of the walker's nose"), "{e}");
    let e = registry::make_with("BipedalWalkerCourse-IntermediateGoals-v0", &serde_json::json!({ "waypoint_spacing": 0.0 })).err().unwrap();
    assert!(e.to_string().contains("waypoint_spacing is 0; it must be at least 0.1"), "{e}");
    let e = registry::spec("BipedalWalkerCourse-Stairs-v0").unwrap().check(&serde_json::json!({ "hip_spread_limit": -1.0 })).unwrap_err();
    assert!(e.to_string().contains("hip_spread_limit"), "{e}");
    let mut two = registry::make_with("BipedalWalkerStairs-v0", &serde_json::json!({ "stair_count": 2, "stairs_down": false })).unwrap();
    two.reset(Some(0), &mut oa).unwrap();
    assert_eq!(two.state().data[361], 2.0, "two steps, no descent: two obstacles");
    let mut sparse = registry::make_with("BipedalWalkerCourse-Sparse-v0", &serde_json::json!({ "fall_reward": -7.0 })).unwrap();
    sparse.reset(Some(0), &mut oa).unwrap();
    let last = (0..300).map(|_| sparse.step(Action::Continuous(&[0.0; 4]), &mut oa).unwrap()).find(|s| s.terminated).unwrap();
    assert_eq!(last.reward, -7.0);
}

// ---- Start pictures ----

/// Every id's picture right after `reset(Some(0))`.
fn start_pictures() -> Vec<(&'static str, Canvas)> {
    let course = CourseConfig::default();
    let mut envs: Vec<(&'static str, Box<dyn Env>)> =
        Terrain::ALL.iter().map(|&t| (t.id(), Box::new(course.make(t).unwrap()) as Box<dyn Env>)).collect();
    envs.extend(Task::all().iter().map(|t| (t.id(), Box::new(make(t)) as Box<dyn Env>)));
    envs.into_iter()
        .map(|(id, mut env)| {
            let mut obs = [0f32; 24];
            env.reset(Some(0), &mut obs).unwrap();
            (id, env.render().unwrap())
        })
        .collect()
}

/// A picture shows the terrain: several colours, the overhang's and the stairs' colour where
/// the id has them (hundreds of pixels), not where it has none.
fn check_picture(id: &str, p: &Picture) {
    assert_eq!(p.size(), (600, 400), "{id}");
    assert!(p.colours() >= 6, "{id}: {} colours", p.colours());
    let has_overhang = id.contains("Grass") || id.contains("Course") && !id.contains("Stairs-");
    let has_stairs = id.contains("Stairs") || id.contains("Course") && !id.contains("Grass-");
    let (overhang, stairs) = (p.count(OVERHANG_FILL), p.count(STAIRS_FILL));
    eprintln!("{id}: {overhang} overhang pixels, {stairs} stairs pixels");
    assert_eq!(overhang > 1000, has_overhang, "{id}: {overhang} overhang pixels");
    assert_eq!(stairs > 300, has_stairs, "{id}: {stairs} stairs pixels");
    assert_eq!(overhang == 0, !has_overhang, "{id}");
    assert_eq!(stairs == 0, !has_stairs, "{id}");
}

#[test]
fn start_pictures_show_the_obstacles() {
    // Drawn now and committed (docs/img/bipedalwalker, written by `write_start_pictures`).
    check_pictures(&docs_img("bipedalwalker"), start_pictures(), check_picture);
}

/// Rewrites docs/img/bipedalwalker/*.png: `cargo test --release -p devvfs-envs --test
/// bipedal_walker_variants -- --ignored write_start_pictures`.
#[test]
#[ignore]
fn write_start_pictures() {
    write_pictures(&docs_img("bipedalwalker"), start_pictures());
}
