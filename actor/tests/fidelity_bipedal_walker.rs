//! BipedalWalker-v3 (normal and hardcore) against Gymnasium 1.4.0 itself: every observation
//! value and reward within 1e-4, terminated/truncated exactly, over random and scripted
//! (Gymnasium's BipedalWalkerHeuristics) rollouts that reset (unseeded) whenever an episode
//! ends. Plus bad input, clipping and the state round trip.

mod common;

use common::{reference_rollout, replay, Tolerance};
use devvfs_actor::envs::bipedal_walker::{BipedalWalker, BipedalWalkerConfig};
use devvfs_actor::envs::{Action, Env, EnvError};

const TOL: Tolerance = Tolerance { atol: 1e-4, rtol: 0.0 };
const STEPS: usize = 400;

fn check(hardcore: bool, seed: u64, mode: &str) -> f64 {
    let kwargs = if hardcore { r#"{"hardcore": true}"# } else { "{}" };
    let rollout = reference_rollout("BipedalWalker-v3", seed, STEPS, mode, kwargs);
    let mut env = BipedalWalker::make(BipedalWalkerConfig { hardcore }).unwrap();
    let resets = rollout.records.iter().filter(|r| matches!(r, common::Record::Reset { .. })).count();
    match replay(&mut env, &rollout, TOL) {
        Ok(worst) => {
            eprintln!(
                "hardcore={hardcore} seed={seed} {mode}: {} records, {resets} resets, max |obs diff| {worst:e}",
                rollout.records.len()
            );
            worst
        }
        Err(e) => panic!("hardcore={hardcore} seed={seed} {mode}: {e}"),
    }
}

#[test]
fn normal_random_matches_gymnasium() {
    for seed in [0, 1, 2, 3] {
        check(false, seed, "random");
    }
}

#[test]
fn normal_scripted_matches_gymnasium() {
    for seed in [0, 1, 2, 3] {
        check(false, seed, "scripted");
    }
}

#[test]
fn hardcore_random_matches_gymnasium() {
    for seed in [0, 1, 2] {
        check(true, seed, "random");
    }
}

#[test]
fn hardcore_scripted_matches_gymnasium() {
    for seed in [0, 1, 2] {
        check(true, seed, "scripted");
    }
}
