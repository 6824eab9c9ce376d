//! CartPole-v1 and Pendulum-v1 against Gymnasium 1.4.0, step by step, from the same seeds.
mod common;

use common::{reference_rollout, replay, Tolerance};
use devvfs_envs::classic_control::{CartPole, Pendulum};
use devvfs_envs::{Action, Env, EnvError};

const TOL: Tolerance = Tolerance { atol: 1e-4, rtol: 0.0 };

/// `make`'s environment replays Gymnasium's `id` for `steps` steps from seeds 0, 7 and 12345,
/// with random and with scripted actions.
fn assert_matches_gymnasium<E: Env>(id: &str, steps: usize, make: fn() -> E) {
    for seed in [0, 7, 12345] {
        for mode in ["random", "scripted"] {
            let rollout = reference_rollout(id, seed, steps, mode, "{}");
            let mut env = make();
            let worst = replay(&mut env, &rollout, TOL).unwrap_or_else(|e| panic!("{id} seed {seed} {mode}: {e}"));
            // Same arithmetic in f64 on both sides: anything but float-rounding noise is a bug.
            assert!(worst < 1e-6, "{id} seed {seed} {mode}: largest difference {worst:e}");
        }
    }
}

#[test]
fn cartpole_matches_gymnasium() {
    assert_matches_gymnasium("CartPole-v1", 600, CartPole::make);
}

#[test]
fn pendulum_matches_gymnasium() {
    assert_matches_gymnasium("Pendulum-v1", 450, Pendulum::make);
}

#[test]
fn bad_actions_are_typed_errors() {
    let mut obs = [0f32; 4];
    let mut cartpole = CartPole::make();
    assert_eq!(cartpole.step(Action::Discrete(0), &mut obs), Err(EnvError::NotReset));
    cartpole.reset(Some(1), &mut obs).unwrap();
    assert_eq!(cartpole.step(Action::Discrete(2), &mut obs), Err(EnvError::ActionOutOfRange { action: 2, n: 2 }));
    assert!(matches!(cartpole.step(Action::Continuous(&[1.0]), &mut obs), Err(EnvError::ActionKind { .. })));
    assert!(matches!(cartpole.step(Action::Discrete(1), &mut [0f32; 3]), Err(EnvError::ObservationBuffer { .. })));

    let mut obs = [0f32; 3];
    let mut pendulum = Pendulum::make();
    pendulum.reset(Some(1), &mut obs).unwrap();
    let before = pendulum.state();
    assert_eq!(pendulum.step(Action::Continuous(&[]), &mut obs), Err(EnvError::ActionLength { expected: 1, got: 0 }));
    assert!(matches!(pendulum.step(Action::Continuous(&[f32::NAN]), &mut obs), Err(EnvError::ActionNotFinite { .. })));
    assert!(matches!(pendulum.step(Action::Continuous(&[f32::INFINITY]), &mut obs), Err(EnvError::ActionNotFinite { .. })));
    assert_eq!(pendulum.state(), before, "a rejected action must not step the environment");
    assert!(Pendulum::new(f64::NAN).is_err());
}

#[test]
fn pendulum_clips_torque_and_state_round_trips() {
    let (mut a, mut b) = (Pendulum::make(), Pendulum::make());
    let (mut oa, mut ob) = ([0f32; 3], [0f32; 3]);
    a.reset(Some(3), &mut oa).unwrap();
    b.set_state(&a.state(), &mut ob).unwrap();
    assert_eq!(oa, ob);
    let ra = a.step(Action::Continuous(&[9.0]), &mut oa).unwrap();
    let rb = b.step(Action::Continuous(&[2.0]), &mut ob).unwrap();
    assert_eq!((oa, ra), (ob, rb), "torque beyond 2 is clipped to 2");
}
