//! Environments by Gymnasium id, as `gym.make(id)` builds them (with `TimeLimit`), and the
//! physics-only stepping each one offers to the engine-alone benchmark.

use super::bipedal_walker::{BipedalWalker, BipedalWalkerConfig};
use super::classic_control::{CartPole, Pendulum};
use super::humanoid::{Humanoid, HumanoidConfig};
use super::lunar_lander::{LunarLander, LunarLanderConfig};
use super::rng::NumpyRng;
use super::{Env, EnvError, Space};

/// Every id `make` knows.
pub const ENV_IDS: [&str; 8] = [
    "CartPole-v1",
    "Pendulum-v1",
    "LunarLander-v3",
    "LunarLanderContinuous-v3",
    "BipedalWalker-v3",
    "BipedalWalkerHardcore-v3",
    "Humanoid-v4",
    "Humanoid-v5",
];

fn lunar(continuous: bool) -> LunarLanderConfig {
    LunarLanderConfig { continuous, ..LunarLanderConfig::default() }
}

/// `gym.make(id)` with Gymnasium's default arguments.
pub fn make(id: &str) -> Result<Box<dyn Env>, EnvError> {
    Ok(match id {
        "CartPole-v1" => Box::new(CartPole::make()),
        "Pendulum-v1" => Box::new(Pendulum::make()),
        "LunarLander-v3" => Box::new(LunarLander::make(lunar(false))?),
        "LunarLanderContinuous-v3" => Box::new(LunarLander::make(lunar(true))?),
        "BipedalWalker-v3" => Box::new(BipedalWalker::make(BipedalWalkerConfig { hardcore: false })?),
        "BipedalWalkerHardcore-v3" => Box::new(BipedalWalker::make(BipedalWalkerConfig { hardcore: true })?),
        "Humanoid-v4" => Box::new(super::humanoid::make(HumanoidConfig::v4())?),
        "Humanoid-v5" => Box::new(super::humanoid::make(HumanoidConfig::v5())?),
        _ => return Err(EnvError::UnknownEnv(id.into(), ENV_IDS.join(", "))),
    })
}

/// An environment's simulator stepped as one env step steps it, with nothing else: no
/// observation, reward or action handling. For the engine-alone benchmark.
pub trait PhysicsOnly {
    /// Starts an episode as `reset(seed)` does (the simulator state, not the observation work).
    fn reset(&mut self, seed: u64) -> Result<(), EnvError>;
    fn step(&mut self);
}

struct Physics<E> {
    env: E,
    obs: Vec<f32>,
    step: fn(&mut E),
    after_reset: fn(&mut E, u64) -> Result<(), EnvError>,
}

impl<E: Env> PhysicsOnly for Physics<E> {
    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.env.reset(Some(seed), &mut self.obs)?;
        (self.after_reset)(&mut self.env, seed)
    }
    fn step(&mut self) {
        (self.step)(&mut self.env)
    }
}

fn physics<E: Env + 'static>(env: E, step: fn(&mut E)) -> Box<dyn PhysicsOnly> {
    let obs = vec![0.0; env.observation_space().flat_dim()];
    Box::new(Physics { env, obs, step, after_reset: |_, _| Ok(()) })
}

/// The Humanoid's physics-only run holds random controls (drawn per episode, within the
/// action space) so the engine integrates the kind of motion the random-policy benchmark makes.
fn humanoid_physics(config: HumanoidConfig) -> Result<Box<dyn PhysicsOnly>, EnvError> {
    let env = Humanoid::new(config)?;
    let obs = vec![0.0; env.observation_space().flat_dim()];
    let after_reset = |env: &mut Humanoid, seed: u64| {
        let Space::Box { low, high } = env.action_space().clone() else { unreachable!("Humanoid acts in a Box") };
        let mut rng = NumpyRng::from_seed(seed);
        let ctrl: Vec<f32> = low.iter().zip(&high).map(|(&l, &h)| rng.uniform(l as f64, h as f64) as f32).collect();
        env.set_ctrl(&ctrl)
    };
    Ok(Box::new(Physics { env, obs, step: Humanoid::step_physics_only, after_reset }))
}

/// The physics-only form of `id`, or None for environments with no engine (classic control).
pub fn physics_only(id: &str) -> Result<Option<Box<dyn PhysicsOnly>>, EnvError> {
    Ok(Some(match id {
        "LunarLander-v3" => physics(LunarLander::new(lunar(false))?, LunarLander::step_physics_only),
        "LunarLanderContinuous-v3" => physics(LunarLander::new(lunar(true))?, LunarLander::step_physics_only),
        "BipedalWalker-v3" => physics(BipedalWalker::new(BipedalWalkerConfig { hardcore: false })?, BipedalWalker::step_physics_only),
        "BipedalWalkerHardcore-v3" => {
            physics(BipedalWalker::new(BipedalWalkerConfig { hardcore: true })?, BipedalWalker::step_physics_only)
        }
        "Humanoid-v4" => humanoid_physics(HumanoidConfig::v4())?,
        "Humanoid-v5" => humanoid_physics(HumanoidConfig::v5())?,
        "CartPole-v1" | "Pendulum-v1" => return Ok(None),
        _ => return Err(EnvError::UnknownEnv(id.into(), ENV_IDS.join(", "))),
    }))
}
