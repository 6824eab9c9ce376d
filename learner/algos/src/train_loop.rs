//! What every in-process trainer (PPO, DDQN, the selectors, HIRO-PPO) shares: the run loop
//! (`step` until `done`, reporting every N updates and at the end), the update budget of
//! on-policy runs, and linear learning-rate annealing over it.

use crate::error::Result;
use crate::ppo::Ppo;

/// A trainer's report after one step.
pub trait Reported {
    /// Updates so far.
    fn update(&self) -> u64;
    /// One `tracing` line about it, from the trainer named `trainer`.
    fn log(&self, trainer: &str);
}

/// Runs `step` until `done`, handing the progress of every `report_every`-th update (and of
/// the last step) to `report` and the log (`report_every` 0: never).
pub fn run_loop<T, P: Reported>(
    trainer: &mut T,
    name: &str,
    done: fn(&T) -> bool,
    step: fn(&mut T) -> Result<P>,
    report_every: u64,
    mut report: impl FnMut(&P),
) -> Result<()> {
    while !done(trainer) {
        let p = step(trainer)?;
        if report_every > 0 && (p.update() % report_every == 0 || done(trainer)) {
            p.log(name);
            report(&p);
        }
    }
    Ok(())
}

/// Updates of `rollout_length` steps in each of `num_envs` environments that a budget of
/// `total_timesteps` takes (the last one may pass it).
pub fn updates_in(total_timesteps: u64, rollout_length: usize, num_envs: usize) -> u64 {
    total_timesteps.div_ceil((rollout_length * num_envs) as u64)
}

/// With `anneal_lr`, sets both learning rates to the fraction of `total_updates` still to
/// come (CleanRL's `frac = 1 - (update - 1) / num_updates`).
pub fn anneal_by_updates(ppo: &mut Ppo, total_updates: u64) {
    if ppo.config.anneal_lr {
        let frac = 1.0 - ppo.state().updates as f64 / total_updates as f64;
        ppo.set_lr_scale(frac);
    }
}
