//! Environments by Gymnasium id, as `gym.make(id)` builds them (with `TimeLimit`).

use super::bipedal_walker::{BipedalWalker, BipedalWalkerConfig};
use super::classic_control::{CartPole, Pendulum};
use super::humanoid::HumanoidConfig;
use super::lunar_lander::{LunarLander, LunarLanderConfig};
use super::{Env, EnvError};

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
