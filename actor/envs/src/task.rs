//! What every task shares (the LunarLander and BipedalWalker tasks): a task is an environment
//! underneath with its own reward, termination and episode progress. A task implements
//! [`TaskLayer`], its own part; [`Env`] for it is written once here: forwarding to the
//! environment underneath, and the progress kept as values at the end of its state's data.

use crate::spec::{defaults_of, KwargsSchema};
use crate::{Action, Env, EnvError, PhysicsClock, SimState, Space, Step};
use devvfs_core::canvas::Canvas;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};

/// A task's own part; every `TaskLayer` is an [`Env`].
pub trait TaskLayer: Send {
    /// The environment underneath, built under the task's id (so its state is the task's).
    type Inner: Env;
    /// What the episode has reached so far: its default at `reset`, exported with the state.
    type Progress: Default;
    /// How many values [`TaskLayer::progress_values`] appends to the inner state's data.
    const TAIL: usize;

    fn inner_env(&self) -> &Self::Inner;
    fn inner_env_mut(&mut self) -> &mut Self::Inner;
    fn progress_mut(&mut self) -> &mut Self::Progress;
    /// The task's reward and termination for the step the environment underneath just took
    /// (`inner` its own result, `obs` the observation reached); updates the progress.
    fn judge_step(&mut self, inner: &Step, obs: &[f32]) -> Result<(f64, bool), EnvError>;
    /// The task's `info()`.
    fn task_info(&self) -> Vec<(&'static str, f64)>;
    /// The task's picture: the environment underneath's unless the task adds to it.
    fn task_render(&self) -> Option<Canvas> {
        self.inner_env().render()
    }
    /// Called at the start of every `reset`, before the environment underneath resets (a task
    /// whose start distribution changes with the episodes it has run changes it here).
    fn before_reset(&mut self) -> Result<(), EnvError> {
        Ok(())
    }
    /// The progress as the [`TaskLayer::TAIL`] values appended to the state.
    fn progress_values(&self) -> Vec<f64>;
    /// The progress those values describe, or what is wrong with them.
    fn read_progress(&self, tail: &[f64]) -> Result<Self::Progress, String>;
}

impl<T: TaskLayer> Env for T {
    fn id(&self) -> &str {
        self.inner_env().id()
    }

    fn observation_space(&self) -> &Space {
        self.inner_env().observation_space()
    }

    fn action_space(&self) -> &Space {
        self.inner_env().action_space()
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.before_reset()?;
        self.inner_env_mut().reset(seed, obs)?;
        *self.progress_mut() = T::Progress::default();
        Ok(())
    }

    /// The task's reward and termination in place of the environment underneath's; a task never
    /// truncates (its `TimeLimit` does).
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        let inner = self.inner_env_mut().step(action, obs)?;
        let (reward, terminated) = self.judge_step(&inner, obs)?;
        Ok(Step { reward, terminated, truncated: false })
    }

    fn info(&self) -> Vec<(&'static str, f64)> {
        self.task_info()
    }

    fn render(&self) -> Option<Canvas> {
        self.task_render()
    }

    fn physics_clock(&mut self) -> Option<&mut PhysicsClock> {
        self.inner_env_mut().physics_clock()
    }

    /// The inner state with the progress appended (a state without data, taken before any
    /// reset, stays without).
    fn state(&self) -> SimState {
        let mut state = self.inner_env().state();
        if !state.data.is_empty() {
            state.data.extend(self.progress_values());
        }
        state
    }

    /// Refuses another id's state and a bad progress before touching anything.
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        let id = self.id().to_owned();
        let bad = |why: String| EnvError::State(format!("{id} state: {why}"));
        if state.env_id != id {
            return Err(bad(format!("it is a state of {:?}", state.env_id)));
        }
        let n = state.data.len();
        if n < T::TAIL {
            return Err(bad(format!("{} task values expected at the end, got {n} values", T::TAIL)));
        }
        let progress = self.read_progress(&state.data[n - T::TAIL..]).map_err(bad)?;
        let inner = SimState { data: state.data[..n - T::TAIL].to_vec(), ..state.clone() };
        self.inner_env_mut().set_state(&inner, obs)?;
        *self.progress_mut() = progress;
        Ok(())
    }
}

/// A flag as a state value: 1 or 0.
pub fn bit(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// State values back as flags, each 1 or 0 (`names` name them in the error).
pub fn flags<const N: usize>(values: &[f64], names: [&str; N]) -> Result<[bool; N], String> {
    let mut out = [false; N];
    for ((f, &v), name) in out.iter_mut().zip(values).zip(names) {
        *f = if v == 1.0 {
            true
        } else if v == 0.0 {
            false
        } else {
            return Err(format!("{name} is {v}; it must be 0 or 1"));
        };
    }
    Ok(out)
}

// ---- Registry entries ----

/// A task's reward parameters as its registry entry declares them.
pub trait TaskReward: Serialize + DeserializeOwned + Default {
    /// The kwargs weighting the reward's terms (`KwargsSchema::reward_weights`).
    const REWARD_WEIGHTS: &'static [&'static str];
    /// The kwarg scaling the start's noise, if the start has any.
    const INIT_NOISE: Option<&'static str> = None;
}

/// The kwargs of a task entry: those of its configuration `C` (defaults `C::default()`'s),
/// weighted and noised as its reward `R` says.
pub const fn task_kwargs<C: Serialize + Default, R: TaskReward>() -> KwargsSchema {
    KwargsSchema { defaults: defaults::<C>, reward_weights: R::REWARD_WEIGHTS, init_noise: R::INIT_NOISE }
}

fn defaults<C: Serialize + Default>() -> Map<String, Value> {
    defaults_of(&C::default(), &[])
}
