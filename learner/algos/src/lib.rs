//! devvfs algos: the algorithms of the thesis (chapter 2, appendix A) over batches of
//! experience (devvfs-core's `Rollout` and `Transition`), whatever carrier brought them, and
//! their in-process trainers (sampling through devvfs-sampling).
//!
//! - [`config::PpoConfig`]: hyperparameters named and defaulted as in the thesis's tables.
//! - [`ppo::Ppo`]: `update(&Rollout)`, checkpoints, resume.
//! - [`runner`]: the in-process PPO trainer and evaluation.
//! - [`ddqn::Ddqn`] over a [`replay::ReplayBuffer`]: `observe(&Transition)` / `update()`,
//!   checkpoints, resume; [`ddqn_runner::DdqnTrainer`] runs it in-process.
//! - [`rnd::Rnd`]: Random Network Distillation inside PPO (`PpoConfig::rnd`): intrinsic
//!   value head, non-episodic intrinsic GAE, combined advantages.
//! - [`hiro::HiroPpo`]: HIRO-PPO, a goal-proposing high-level PPO over a goal-conditioned
//!   low-level PPO; [`toy::PointMass`] is the toy task its proof runs on.
//! - [`selector`]: the VFS selectors (DDQN, PPO with SMDP GAE) over the actor's option layer.
//! - [`metrics`]: the metrics every trainer writes (CleanRL / SB3 names) and their writer.
//! - [`presets`]: every named configuration (thesis tables, RL Zoo presets, domain presets).

pub mod config;
pub mod ddqn;
pub mod ddqn_config;
pub mod ddqn_runner;
pub mod error;
pub mod hiro;
pub mod metrics;
pub mod ppo;
pub mod presets;
pub mod replay;
pub mod rnd;
pub mod runner;
pub mod selector;
pub mod toy;
pub mod train_loop;

pub use config::{with_overrides, NetworkConfig, PpoConfig};
pub use ddqn::{Ddqn, DdqnConfig, DdqnLoss, DdqnStats, QNetworkConfig};
pub use ddqn_runner::{evaluate_greedy, DdqnProgress, DdqnTrainer};
pub use error::{LearnerError, Result};
pub use hiro::{goal_reaching_distances, HiroConfig, HiroPpo, HiroProgress};
pub use ppo::{Ppo, PpoMeta, PpoState, UpdateStats};
pub use replay::ReplayBuffer;
pub use rnd::{Rnd, RndConfig, RndState};
pub use runner::{evaluate, Progress, Trainer};
