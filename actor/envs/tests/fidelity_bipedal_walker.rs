//! BipedalWalker-v3 and BipedalWalkerHardcore-v3 against Gymnasium 1.4.0 itself: every
//! observation value and reward within 1e-4 (in practice identical: the maximum difference is
//! printed and has been 0), terminated/truncated exactly, over random and scripted (Gymnasium's
//! BipedalWalkerHeuristics) rollouts that reset, unseeded, whenever an episode ends. Plus bad
//! input, clipping, and the state round trip.
//!
//! Why it matches bit for bit, and what it took (see bipedal_walker.rs and
//! third_party/wrapped2d/PYBOX2D.md):
//! * pybox2d 2.3.10, Gymnasium's Box2D, compiles Box2D 2.3.0 sources where wrapped2d bundles
//!   2.3.1. Two differences change numbers here: `b2Sweep::Advance` (time-of-impact sub-steps,
//!   every time a leg hits the ground fast; with 2.3.1 the walker drifted past 1e-4 within
//!   ~60 steps) and `b2CollidePolygons` (hardcore's obstacles). The workspace uses a vendored
//!   wrapped2d with those two pieces restored to 2.3.0.
//! * pybox2d's `revoluteJointDef(bodyA=..., bodyB=...)` sets `referenceAngle` from the bodies.
//! * The b2World lives across resets and bodies are created and destroyed in Gymnasium's order:
//!   Box2D's contact order follows broad-phase proxy ids, so the world's history changes the
//!   physics of later episodes (measured in Gymnasium itself: up to 0.3 rad in one step).

mod common;

use common::{assert_refuses, reference_rollout, replay, spoilt, Record, Tolerance};
use devvfs_envs::bipedal_walker::{BipedalWalker, BipedalWalkerConfig};
use devvfs_envs::rng::NumpyRng;
use devvfs_envs::{Action, Env, EnvError, SimState};

const TOL: Tolerance = Tolerance { atol: 1e-4, rtol: 0.0 };

/// Counts this thread's heap allocations (Rust's; Box2D's C++ pools are its own business).
struct CountingAlloc;
thread_local! {
    static ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}
#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;
fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}
const STEPS: usize = 400;

fn config(hardcore: bool) -> BipedalWalkerConfig {
    BipedalWalkerConfig { hardcore }
}

/// Replays a Gymnasium rollout (gym.make of the registered id, so the same TimeLimit) on ours.
fn check(hardcore: bool, seed: u64, steps: usize, mode: &str) -> f64 {
    let id = if hardcore { "BipedalWalkerHardcore-v3" } else { "BipedalWalker-v3" };
    let rollout = reference_rollout(id, seed, steps, mode, "{}");
    let mut env = BipedalWalker::make(config(hardcore)).unwrap();
    assert_eq!(env.id(), id);
    let count = |f: fn(&Record) -> bool| rollout.records.iter().filter(|r| f(r)).count();
    let resets = count(|r| matches!(r, Record::Reset { .. }));
    let terminated = count(|r| matches!(r, Record::Step { terminated: true, .. }));
    let truncated = count(|r| matches!(r, Record::Step { truncated: true, .. }));
    match replay(&mut env, &rollout, TOL) {
        Ok(worst) => {
            eprintln!(
                "{id} seed={seed} {mode}: {steps} steps, {resets} resets ({terminated} terminated, \
                 {truncated} truncated), max |obs diff| {worst:e}"
            );
            worst
        }
        Err(e) => panic!("{id} seed={seed} {mode}: {e}"),
    }
}

#[test]
fn normal_random_matches_gymnasium() {
    for seed in [0, 1, 2, 3] {
        check(false, seed, STEPS, "random");
    }
}

#[test]
fn normal_scripted_matches_gymnasium() {
    for seed in [0, 1, 2, 3] {
        check(false, seed, STEPS, "scripted");
    }
}

#[test]
fn hardcore_random_matches_gymnasium() {
    for seed in [0, 1, 2] {
        check(true, seed, STEPS, "random");
    }
}

#[test]
fn hardcore_scripted_matches_gymnasium() {
    for seed in [0, 1, 2] {
        check(true, seed, STEPS, "scripted");
    }
}

/// Long scripted rollouts: the heuristic walks over the obstacles (polygon contacts), falls,
/// reaches the far end, and episodes run into the time limit.
#[test]
fn long_scripted_rollouts_match_gymnasium() {
    check(false, 7, 3500, "scripted");
    check(true, 7, 3500, "scripted");
}

fn random_actions(seed: u64, n: usize) -> Vec<[f32; 4]> {
    let mut rng = NumpyRng::from_seed(seed);
    (0..n).map(|_| [0; 4].map(|_: i32| rng.uniform(-1.2, 1.2) as f32)).collect()
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let mut env = BipedalWalker::make(config(false)).unwrap();
    let mut obs = vec![0f32; 24];
    assert_eq!(env.step(Action::Continuous(&[0.0; 4]), &mut obs), Err(EnvError::NotReset));
    assert_eq!(env.reset(Some(3), &mut [0f32; 23]), Err(EnvError::ObservationBuffer { expected: 24, got: 23 }));

    env.reset(Some(3), &mut obs).unwrap();
    let mut twin = BipedalWalker::make(config(false)).unwrap();
    let mut twin_obs = vec![0f32; 24];
    twin.reset(Some(3), &mut twin_obs).unwrap();
    for a in random_actions(1, 20) {
        env.step(Action::Continuous(&a), &mut obs).unwrap();
        twin.step(Action::Continuous(&a), &mut twin_obs).unwrap();
    }
    let before = env.state();
    let obs_before = obs.clone();

    assert_eq!(
        env.step(Action::Continuous(&[0.0; 3]), &mut obs),
        Err(EnvError::ActionLength { expected: 4, got: 3 })
    );
    assert_eq!(
        env.step(Action::Continuous(&[0.0; 5]), &mut obs),
        Err(EnvError::ActionLength { expected: 4, got: 5 })
    );
    assert!(matches!(
        env.step(Action::Continuous(&[0.0, f32::NAN, 0.0, 0.0]), &mut obs),
        Err(EnvError::ActionNotFinite { index: 1, .. })
    ));
    assert_eq!(
        env.step(Action::Continuous(&[0.0, 0.0, f32::INFINITY, 0.0]), &mut obs),
        Err(EnvError::ActionNotFinite { index: 2, value: f32::INFINITY })
    );
    assert_eq!(
        env.step(Action::Continuous(&[f32::NEG_INFINITY, 0.0, 0.0, 0.0]), &mut obs),
        Err(EnvError::ActionNotFinite { index: 0, value: f32::NEG_INFINITY })
    );
    assert_eq!(
        env.step(Action::Discrete(1), &mut obs),
        Err(EnvError::ActionKind { expected: "continuous", got: "discrete" })
    );
    assert_eq!(
        env.step(Action::Continuous(&[0.0; 4]), &mut [0f32; 25]),
        Err(EnvError::ObservationBuffer { expected: 24, got: 25 })
    );
    assert_eq!(obs, obs_before, "a refused step wrote the observation");
    assert_eq!(env.state(), before, "a refused step changed the state");

    // And the episode goes on exactly as the twin's, which saw no bad input.
    for a in random_actions(2, 50) {
        let s = env.step(Action::Continuous(&a), &mut obs).unwrap();
        let t = twin.step(Action::Continuous(&a), &mut twin_obs).unwrap();
        assert_eq!((&obs, s), (&twin_obs, t));
    }

    // Bad states are typed errors too, and leave the environment as it was.
    let before = env.state();
    let bad = [
        SimState { env_id: "BipedalWalkerHardcore-v3".into(), ..before.clone() },
        spoilt(&before, |s| s.data.truncate(100)),
        spoilt(&before, |s| s.data[30] = f64::NAN),
        spoilt(&before, |s| s.data[26] = 1e300),
        spoilt(&before, |s| s.data[4] = 0.5),
        SimState { data: vec![], ..before.clone() },
    ];
    assert_refuses(&mut env, bad, &mut obs);
    assert_eq!(env.state(), before);
}

/// Out-of-range actions are clipped as Gymnasium clips them: [5, -7, 3, -2] steps exactly as
/// [1, -1, 1, -1] (motor speed from the sign, torque and energy cost from the clipped size).
#[test]
fn out_of_range_actions_are_clipped() {
    for hardcore in [false, true] {
        let mut a = BipedalWalker::make(config(hardcore)).unwrap();
        let mut b = BipedalWalker::make(config(hardcore)).unwrap();
        let (mut oa, mut ob) = (vec![0f32; 24], vec![0f32; 24]);
        a.reset(Some(11), &mut oa).unwrap();
        b.reset(Some(11), &mut ob).unwrap();
        for x in random_actions(5, 30) {
            let clipped = x.map(|v| v.clamp(-1.0, 1.0));
            let sa = a.step(Action::Continuous(&x), &mut oa).unwrap();
            let sb = b.step(Action::Continuous(&clipped), &mut ob).unwrap();
            assert_eq!((&oa, sa), (&ob, sb));
        }
        let sa = a.step(Action::Continuous(&[5.0, -7.0, 3.0, -2.0]), &mut oa).unwrap();
        let sb = b.step(Action::Continuous(&[1.0, -1.0, 1.0, -1.0]), &mut ob).unwrap();
        assert_eq!((&oa, sa), (&ob, sb));
        assert_eq!(a.state(), b.state());
    }
}

/// state() then set_state() on a fresh environment. What is exact, and what is not:
/// * the restored observation is the original's, bit for bit, and so is the state read back;
/// * restoring one state into two environments (one fresh, one with another history) gives the
///   same trajectory bit for bit;
/// * continuing with the same actions, the restored environment agrees with the original only
///   approximately. The rebuilt Box2D world lacks the original's contact cache (which body
///   pairs have a contact depends on fat AABBs with a history of their own, and those contacts
///   decide time-of-impact sub-steps and the solver's order), its warm-start impulses and its
///   broad-phase ids; wrapped2d can restore none of these. Printed below: the largest
///   difference of the physical observation values (all but the two ground-contact flags)
///   after one step and over the following steps, and whether the flags agreed after one step
///   (the state lists the lower-leg contacts so that the rebuilt world's first contact events
///   are read as Gymnasium's world would have produced them; time-of-impact sub-steps on
///   contacts only the original had can still make them differ for a step or a few).
#[test]
fn state_round_trip() {
    for hardcore in [false, true] {
        for (seed, k) in [(0u64, 1usize), (1, 30), (2, 120), (3, 250), (4, 400)] {
            let mut a = BipedalWalker::make(config(hardcore)).unwrap();
            let (mut oa, mut ob, mut oc) = (vec![0f32; 24], vec![0f32; 24], vec![0f32; 24]);
            a.reset(Some(seed), &mut oa).unwrap();
            let actions = random_actions(100 + seed, k + 60);
            for x in &actions[..k] {
                if a.step(Action::Continuous(x), &mut oa).unwrap().terminated {
                    a.reset(None, &mut oa).unwrap();
                }
            }
            let s = a.state();
            let json = serde_json::to_string(&s).unwrap();
            let s2: SimState = serde_json::from_str(&json).unwrap();
            assert_eq!(s2, s, "SimState does not survive JSON");

            let mut b = BipedalWalker::make(config(hardcore)).unwrap();
            let mut c = BipedalWalker::make(config(hardcore)).unwrap();
            c.reset(Some(99), &mut oc).unwrap(); // another history must not matter
            b.set_state(&s, &mut ob).unwrap();
            c.set_state(&s2, &mut oc).unwrap();
            assert_eq!(ob, oa, "restored observation");
            assert_eq!(oc, oa, "restored observation");
            assert_eq!(b.state(), s, "state read back after set_state");

            let physical = |x: &[f32], y: &[f32]| {
                (0..24).filter(|&i| i != 8 && i != 13).map(|i| (x[i] - y[i]).abs()).fold(0f32, f32::max)
            };
            let (mut first, mut flags_agree, mut worst) = (None, true, 0f32);
            for x in &actions[k..] {
                let sa = a.step(Action::Continuous(x), &mut oa).unwrap();
                let sb = b.step(Action::Continuous(x), &mut ob).unwrap();
                let sc = c.step(Action::Continuous(x), &mut oc).unwrap();
                assert_eq!((&ob, sb), (&oc, sc), "two restores of one state diverged");
                let d = physical(&oa, &ob);
                if first.is_none() {
                    first = Some(d);
                    flags_agree = (oa[8], oa[13]) == (ob[8], ob[13]);
                }
                worst = worst.max(d);
                if sa.terminated || sb.terminated {
                    break;
                }
            }
            let first = first.unwrap_or(0.0);
            eprintln!(
                "hardcore={hardcore} seed={seed} after {k} steps: restored obs exact; vs the original: \
                 after 1 step {first:e} (flags {}), max over the next {} steps {worst:e}",
                if flags_agree { "agree" } else { "differ" },
                actions.len() - k
            );
        }
    }
}

#[test]
fn steps_do_not_allocate() {
    for hardcore in [false, true] {
        let mut env = BipedalWalker::make(config(hardcore)).unwrap();
        let mut obs = vec![0f32; 24];
        let at_reset = allocations();
        env.reset(Some(1), &mut obs).unwrap();
        assert!(allocations() > at_reset, "the counter counts (a reset builds bodies)");
        let actions = random_actions(3, 300);
        let before = allocations();
        for a in &actions {
            if env.step(Action::Continuous(a), &mut obs).unwrap().terminated {
                break;
            }
        }
        env.inner_mut().step_physics_only();
        assert_eq!(allocations() - before, 0, "steps allocated");
    }
}

#[test]
fn episode_and_geometry_basics() {
    let mut env = BipedalWalker::make(config(true)).unwrap();
    assert_eq!(env.max_episode_steps(), 2000);
    assert_eq!(BipedalWalker::make(config(false)).unwrap().max_episode_steps(), 1600);
    assert!(env.inner().geometry().bodies.is_empty());
    let mut obs = vec![0f32; 24];
    env.reset(Some(5), &mut obs).unwrap();
    let g = env.inner().geometry();
    // 199 edges, the obstacles, 4 legs and the hull; 10 lidar rays; 10 clouds.
    assert!(g.bodies.len() >= 199 + 5);
    assert_eq!(g.lidar.len(), 10);
    assert_eq!(g.clouds.len(), 10);
    assert_eq!(g.terrain_fill.len(), 199);
    // The lidar rays end where the observation says: at fraction * range.
    for (i, (p1, p2)) in g.lidar.iter().enumerate() {
        let len = ((p2[0] - p1[0]).powi(2) + (p2[1] - p1[1]).powi(2)).sqrt();
        assert!((len - obs[14 + i] as f64 * 160.0 / 30.0).abs() < 1e-4, "lidar {i}");
    }
    // step_physics_only advances the world as a step does, with the same motor commands.
    let mut twin = BipedalWalker::make(config(true)).unwrap();
    let mut twin_obs = vec![0f32; 24];
    twin.reset(Some(5), &mut twin_obs).unwrap();
    let x = [0.3, -0.4, 0.5, -0.6];
    env.step(Action::Continuous(&x), &mut obs).unwrap();
    twin.step(Action::Continuous(&x), &mut twin_obs).unwrap();
    env.inner_mut().step_physics_only();
    twin.step(Action::Continuous(&x), &mut twin_obs).unwrap();
    let (sa, sb) = (env.inner().state(), twin.inner().state());
    assert_eq!(sa.data[26..56], sb.data[26..56], "bodies after step_physics_only");
}
