//! devvfs envs: environments with Gymnasium's semantics: `reset(seed)` -> observation, `step(action)` ->
//! observation, reward, terminated, truncated; Box and Discrete spaces; exportable state.
//!
//! Each environment reproduces its Gymnasium 1.4.0 namesake step for step (see the fidelity
//! tests in `actor/envs/tests/`), including the random draws `reset(seed)` makes.

pub mod box2d;
pub mod classic;
pub mod cli;
pub mod mujoco;
pub mod registry;
pub mod rng;
pub mod spec;
pub mod task;
pub mod time_limit;
pub mod vec_env;

// Each environment by its own name too (`devvfs_envs::lunar_lander`), whatever engine runs it.
pub use box2d::{bipedal_walker, lunar_lander};
pub use classic::{classic_control, mountain_car};
pub use mujoco::humanoid;
pub use time_limit::TimeLimit;
pub use vec_env::{BatchActions, VecEnv};

use serde::{Deserialize, Serialize};

pub use devvfs_core::Space;

/// One action, borrowed from the caller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action<'a> {
    Discrete(u32),
    Continuous(&'a [f32]),
}

/// What `step` returns besides the observation (written into the caller's buffer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// Errors an environment reports instead of panicking or stepping bad input.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EnvError {
    #[error("action has {got} values, the action space needs {expected}")]
    ActionLength { expected: usize, got: usize },
    #[error("action value {index} is {value}, not a finite number")]
    ActionNotFinite { index: usize, value: f32 },
    #[error("discrete action {action} is outside 0..{n}")]
    ActionOutOfRange { action: u32, n: u32 },
    #[error("a {got} action was given to an environment with a {expected} action space")]
    ActionKind { expected: &'static str, got: &'static str },
    #[error("observation buffer has {got} values, the observation space needs {expected}")]
    ObservationBuffer { expected: usize, got: usize },
    #[error("step called before reset")]
    NotReset,
    #[error("invalid state: {0}")]
    State(String),
    #[error("unknown environment {0:?}; known: {1}")]
    UnknownEnv(String, String),
    #[error("{0}")]
    Config(String),
}

/// An environment's full simulator state, enough to continue an episode exactly where it was
/// (bodies, velocities, episode variables and the random stream). `data`'s layout belongs to
/// the environment named by `env_id` and is documented there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    pub env_id: String,
    pub data: Vec<f64>,
    pub rng: rng::RngState,
    pub elapsed_steps: u64,
}

/// A [`SimState`] as JSON keeps it, for checkpoints and recordings alike: the 128-bit PCG64
/// words as decimal strings (JSON numbers stop at 64 bits) and non-finite data values as
/// `"NaN"` / `"inf"` (BipedalWalker marks absent contacts with NaN), so it reads back bit for bit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimStateJson {
    pub env_id: String,
    #[serde(with = "devvfs_core::json::f64s")]
    pub data: Vec<f64>,
    pub rng_state: String,
    pub rng_inc: String,
    pub rng_buffered_u32: Option<u32>,
    pub elapsed_steps: u64,
}

impl From<&SimState> for SimStateJson {
    fn from(s: &SimState) -> Self {
        SimStateJson {
            env_id: s.env_id.clone(),
            data: s.data.clone(),
            rng_state: s.rng.state.to_string(),
            rng_inc: s.rng.inc.to_string(),
            rng_buffered_u32: s.rng.buffered_u32,
            elapsed_steps: s.elapsed_steps,
        }
    }
}

impl SimStateJson {
    /// The state back, or what in the JSON is not a valid state.
    pub fn to_sim(&self) -> Result<SimState, String> {
        let word = |s: &str| s.parse::<u128>().map_err(|e| format!("random-stream word {s:?}: {e}"));
        Ok(SimState {
            env_id: self.env_id.clone(),
            data: self.data.clone(),
            rng: rng::RngState { state: word(&self.rng_state)?, inc: word(&self.rng_inc)?, buffered_u32: self.rng_buffered_u32 },
            elapsed_steps: self.elapsed_steps,
        })
    }
}

#[cfg(test)]
mod sim_state_json_tests {
    #[test]
    fn non_finite_data_and_128_bit_words_survive_json() {
        let s = super::SimState {
            env_id: "BipedalWalker-v3".into(),
            data: vec![1.5, f64::NAN, f64::INFINITY, -0.0, f64::MIN_POSITIVE],
            rng: super::rng::RngState { state: u128::MAX - 7, inc: (1u128 << 100) + 3, buffered_u32: Some(9) },
            elapsed_steps: 42,
        };
        let text = serde_json::to_string(&super::SimStateJson::from(&s)).unwrap();
        let back = serde_json::from_str::<super::SimStateJson>(&text).unwrap().to_sim().unwrap();
        assert_eq!((back.rng.state, back.rng.inc, back.rng.buffered_u32, back.elapsed_steps), (s.rng.state, s.rng.inc, Some(9), 42));
        assert!(back.data.iter().zip(&s.data).all(|(a, b)| a.to_bits() == b.to_bits()), "{text}");
        let bad = text.replace(&s.rng.inc.to_string(), "12x");
        assert!(serde_json::from_str::<super::SimStateJson>(&bad).unwrap().to_sim().unwrap_err().contains("12x"));
    }
}

/// Time spent inside the physics engine (Box2D's world step, MuJoCo's `mj_step`s), for the
/// engine-alone benchmark: the same trajectory, timed at the engine call. Off by default, when
/// it costs one branch per step.
#[derive(Clone, Debug, Default)]
pub struct PhysicsClock {
    enabled: bool,
    total: std::time::Duration,
}

impl PhysicsClock {
    pub fn enable(&mut self) {
        self.enabled = true;
    }
    pub fn total(&self) -> std::time::Duration {
        self.total
    }
    /// Runs `f` (the engine call), timing it when enabled.
    #[inline]
    pub fn time<R>(&mut self, f: impl FnOnce() -> R) -> R {
        if !self.enabled {
            return f();
        }
        let t0 = std::time::Instant::now();
        let r = f();
        self.total += t0.elapsed();
        r
    }
}

/// A Gymnasium-style environment. Observations are written into a caller-owned buffer, so a
/// step allocates nothing.
pub trait Env: Send {
    /// Gymnasium's id, e.g. "LunarLander-v3".
    fn id(&self) -> &str;
    fn observation_space(&self) -> &Space;
    fn action_space(&self) -> &Space;
    /// Gymnasium's `reset(seed=seed)`: with a seed, reseeds the random stream as
    /// `np.random.default_rng(seed)`; without, continues the stream.
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError>;
    /// Gymnasium's `step(action)`. Bad actions are errors and leave the state untouched.
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError>;
    /// Named per-step diagnostics (Gymnasium's `info`), built only when asked for.
    fn info(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// A picture of the current state, drawn like Gymnasium's `render()` (None where an
    /// environment has no drawing).
    fn render(&self) -> Option<devvfs_core::canvas::Canvas> {
        None
    }
    /// The clock around the physics engine call, for environments that have an engine.
    fn physics_clock(&mut self) -> Option<&mut PhysicsClock> {
        None
    }
    /// The full simulator state.
    fn state(&self) -> SimState;
    /// Restores a state taken by `state()` from an environment of the same id; writes the
    /// observation of that state into `obs`.
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError>;
}

/// Checks an action against a space: length, finiteness, discrete range, kind.
pub fn check_action(space: &Space, action: Action<'_>) -> Result<(), EnvError> {
    match (space, action) {
        (Space::Discrete { n }, Action::Discrete(a)) => {
            if a < *n {
                Ok(())
            } else {
                Err(EnvError::ActionOutOfRange { action: a, n: *n })
            }
        }
        (Space::Box { low, .. }, Action::Continuous(values)) => {
            if values.len() != low.len() {
                return Err(EnvError::ActionLength { expected: low.len(), got: values.len() });
            }
            match values.iter().position(|v| !v.is_finite()) {
                Some(index) => Err(EnvError::ActionNotFinite { index, value: values[index] }),
                None => Ok(()),
            }
        }
        (Space::Discrete { .. }, Action::Continuous(_)) => {
            Err(EnvError::ActionKind { expected: "discrete", got: "continuous" })
        }
        (Space::Box { .. }, Action::Discrete(_)) => {
            Err(EnvError::ActionKind { expected: "continuous", got: "discrete" })
        }
    }
}

/// What every `reset(seed)` does first: checks the observation buffer, then, given a seed,
/// restarts `rng` as `np.random.default_rng(seed)` (without one the stream goes on).
pub fn begin_reset(space: &Space, obs: &[f32], rng: &mut rng::NumpyRng, seed: Option<u64>) -> Result<(), EnvError> {
    check_obs_buffer(space, obs)?;
    if let Some(seed) = seed {
        *rng = rng::NumpyRng::from_seed(seed);
    }
    Ok(())
}

/// `state`'s data if it is a state of `id` with exactly `n` values (a closed-form
/// environment's), else the error saying what it is.
pub fn state_values<'a>(state: &'a SimState, id: &str, n: usize) -> Result<&'a [f64], EnvError> {
    if state.env_id != id || state.data.len() != n {
        return Err(EnvError::State(format!("expected a {id} state of {n} values, got {} with {}", state.env_id, state.data.len())));
    }
    Ok(&state.data)
}

/// Checks that an observation buffer fits a space.
pub fn check_obs_buffer(space: &Space, obs: &[f32]) -> Result<(), EnvError> {
    let expected = space.flat_dim();
    if obs.len() == expected {
        Ok(())
    } else {
        Err(EnvError::ObservationBuffer { expected, got: obs.len() })
    }
}
