//! MountainCar-v0 against Gymnasium 1.4.0, step by step, from the same seeds: random actions,
//! and energy pumping that reaches the flag (and the left wall); its kwargs; its picture.
mod common;

use common::{reference_rollout, replay, Record, Tolerance};
use devvfs_envs::{registry, Action, EnvError};

/// Both sides compute in float64 with the same libm: the float32 observations must be equal.
const EXACT: Tolerance = Tolerance { atol: 0.0, rtol: 0.0 };

#[test]
fn mountain_car_matches_gymnasium() {
    for seed in [0, 7, 12345] {
        for (mode, kwargs) in [("random", "{}"), ("scripted", "{}"), ("scripted", r#"{"goal_velocity": 0.05}"#)] {
            let rollout = reference_rollout("MountainCar-v0", seed, 600, mode, kwargs);
            let mut env = registry::make_with("MountainCar-v0", &serde_json::from_str(kwargs).unwrap()).unwrap();
            replay(env.as_mut(), &rollout, EXACT).unwrap_or_else(|e| panic!("seed {seed} {mode} {kwargs}: {e}"));
            let ends = |terminated: bool| rollout.records.iter().filter(|r| matches!(r, Record::Step { terminated: t, truncated: u, .. } if *t == terminated && (*t || *u))).count();
            if mode == "scripted" {
                assert!(ends(true) >= 4, "seed {seed} {kwargs}: the pumping car should reach the flag every episode");
                let at_wall = rollout.records.iter().any(|r| matches!(r, Record::Step { obs, .. } if obs[0] == -1.2f32 as f64));
                assert!(at_wall, "seed {seed} {kwargs}: the pumping car should touch the left wall");
            } else {
                assert!(ends(false) >= 2, "seed {seed}: random episodes should run into the 200-step limit");
            }
        }
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut env = registry::make("MountainCar-v0").unwrap();
    let mut obs = [0f32; 2];
    assert_eq!(env.step(Action::Discrete(1), &mut obs), Err(EnvError::NotReset));
    env.reset(Some(3), &mut obs).unwrap();
    let before = env.state();
    assert_eq!(env.step(Action::Discrete(3), &mut obs), Err(EnvError::ActionOutOfRange { action: 3, n: 3 }));
    assert!(matches!(env.step(Action::Continuous(&[1.0]), &mut obs), Err(EnvError::ActionKind { .. })));
    assert_eq!(env.state(), before, "a rejected action must not step the environment");
    let mut other = registry::make("MountainCar-v0").unwrap();
    let mut other_obs = [0f32; 2];
    other.set_state(&before, &mut other_obs).unwrap();
    assert_eq!((env.step(Action::Discrete(2), &mut obs).unwrap(), obs), (other.step(Action::Discrete(2), &mut other_obs).unwrap(), other_obs));
    assert!(registry::make_with("MountainCar-v0", &serde_json::json!({ "goal_velocity": "fast" })).is_err());
    assert!(registry::make_with("MountainCar-v0", &serde_json::json!({ "force": 0.01 })).is_err());
}

#[test]
fn the_picture_shows_the_valley_the_car_and_the_flag() {
    let mut env = registry::make("MountainCar-v0").unwrap();
    let mut obs = [0f32; 2];
    env.reset(Some(0), &mut obs).unwrap();
    let c = env.render().expect("MountainCar draws");
    assert_eq!((c.width, c.height), (600, 400));
    let count = |colour: [u8; 3]| (0..c.height).flat_map(|y| (0..c.width).map(move |x| (x, y))).filter(|&(x, y)| c.pixel(x, y) == colour).count();
    assert!(count([204, 204, 0]) > 100, "the yellow flag");
    assert!(count([128, 128, 128]) > 100, "the grey wheels");
    assert!(count([0, 0, 0]) > 800 + 600, "the black car body and the track");
    // the car sits in the valley's bottom half at reset, left of the flag
    let black_left: usize = (0..c.height).map(|y| (0..300).filter(|&x| c.pixel(x, y) == [0, 0, 0]).count()).sum();
    assert!(black_left > 800, "the car starts left of centre");
}
