//! Shared by the fidelity tests: records a rollout of Gymnasium's own environment (through
//! `reference/gym_rollout.py` in the project's .venv) and replays it on ours, comparing
//! observation, reward, terminated and truncated at every step. Also: Gymnasium's lander pilot
//! ([`lander`]), the variants' start pictures ([`pictures`]).
#![allow(dead_code)]

pub mod lander;
pub mod pictures;

use devvfs_envs::{Action, Env, EnvError, SimState};
use serde::Deserialize;
use std::path::PathBuf;
use std::process::Command;

#[derive(Deserialize)]
pub struct Rollout {
    pub env_id: String,
    pub seed: u64,
    pub records: Vec<Record>,
}

#[derive(Deserialize)]
#[serde(untagged)]
pub enum Record {
    // Step first: serde tries untagged variants in order, and a missing `reset` would read as None.
    Step { action: ActionJson, obs: Vec<f64>, reward: f64, terminated: bool, truncated: bool },
    Reset { reset: Option<u64>, obs: Vec<f64> },
}

#[derive(Deserialize)]
#[serde(untagged)]
pub enum ActionJson {
    Discrete(u32),
    Continuous(Vec<f32>),
}

/// How close ours must be to Gymnasium's: |ours - theirs| <= atol + rtol * |theirs|
/// (numpy's `isclose`), for every observation value and the reward.
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    pub atol: f64,
    pub rtol: f64,
}

fn project_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs Gymnasium's `env_id` for `steps` steps from `reset(seed)`; `mode` is "random" or
/// "scripted"; `kwargs_json` goes to `gym.make`.
pub fn reference_rollout(env_id: &str, seed: u64, steps: usize, mode: &str, kwargs_json: &str) -> Rollout {
    let root = project_root();
    let python = root.join(".venv/bin/python");
    assert!(python.exists(), "the Python reference is missing ({}): run scripts/setup.sh", python.display());
    let out = Command::new(&python)
        .arg(root.join("actor/envs/tests/reference/gym_rollout.py"))
        .args([env_id, &seed.to_string(), &steps.to_string(), mode, kwargs_json])
        .output()
        .expect("could not start the Python reference");
    assert!(out.status.success(), "gym_rollout.py {env_id} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("gym_rollout.py printed something that is not a rollout")
}

fn compare(what: &str, at: usize, ours: &[f32], theirs: &[f64], tol: Tolerance) -> Result<(), String> {
    if ours.len() != theirs.len() {
        return Err(format!("record {at}: {what} has {} values, Gymnasium's {}", ours.len(), theirs.len()));
    }
    for (i, (&o, &t)) in ours.iter().zip(theirs).enumerate() {
        let o = o as f64;
        if !((o - t).abs() <= tol.atol + tol.rtol * t.abs()) {
            return Err(format!(
                "record {at}: {what}[{i}] is {o:e}, Gymnasium's {t:e} (difference {:e})",
                (o - t).abs()
            ));
        }
    }
    Ok(())
}

/// Replays `rollout` on `env` and returns the first difference from Gymnasium, if any, and the
/// largest absolute observation difference seen.
pub fn replay(env: &mut dyn Env, rollout: &Rollout, tol: Tolerance) -> Result<f64, String> {
    let mut obs = vec![0f32; env.observation_space().flat_dim()];
    let mut worst = 0f64;
    for (at, record) in rollout.records.iter().enumerate() {
        let theirs = match record {
            Record::Reset { reset, obs: theirs } => {
                env.reset(*reset, &mut obs).map_err(|e| format!("record {at}: reset failed: {e}"))?;
                compare("reset observation", at, &obs, theirs, tol)?;
                theirs
            }
            Record::Step { action, obs: theirs, reward, terminated, truncated } => {
                let action = match action {
                    ActionJson::Discrete(a) => Action::Discrete(*a),
                    ActionJson::Continuous(v) => Action::Continuous(v),
                };
                let step = env.step(action, &mut obs).map_err(|e| format!("record {at}: step failed: {e}"))?;
                compare("observation", at, &obs, theirs, tol)?;
                if !((step.reward - reward).abs() <= tol.atol + tol.rtol * reward.abs()) {
                    return Err(format!("record {at}: reward is {:e}, Gymnasium's {reward:e}", step.reward));
                }
                if step.terminated != *terminated || step.truncated != *truncated {
                    return Err(format!(
                        "record {at}: terminated/truncated are {}/{}, Gymnasium's {terminated}/{truncated}",
                        step.terminated, step.truncated
                    ));
                }
                theirs
            }
        };
        for (&o, &t) in obs.iter().zip(theirs) {
            worst = worst.max((o as f64 - t).abs());
        }
    }
    Ok(worst)
}

/// `env`'s `info()` value `name`; panics where it has none.
pub fn info(env: &dyn Env, name: &str) -> f64 {
    env.info().into_iter().find(|(n, _)| *n == name).map(|(_, v)| v).unwrap_or_else(|| panic!("no info {name}"))
}

/// `state` with `edit` applied: a spoilt copy for the refusal checks.
pub fn spoilt(state: &SimState, edit: impl FnOnce(&mut SimState)) -> SimState {
    let mut s = state.clone();
    edit(&mut s);
    s
}

/// `env` refuses each of `states` with a typed error.
pub fn assert_refuses(env: &mut dyn Env, states: impl IntoIterator<Item = SimState>, obs: &mut [f32]) {
    for s in states {
        assert!(matches!(env.set_state(&s, obs), Err(EnvError::State(_))), "{} accepted {s:?}", env.id());
    }
}
