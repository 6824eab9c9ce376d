//! Gymnasium's `TimeLimit` wrapper: truncates an episode after `max_episode_steps` steps.

use super::{Action, Env, EnvError, SimState, Space, Step};

pub struct TimeLimit<E> {
    inner: E,
    max_episode_steps: u64,
    elapsed_steps: u64,
}

impl<E: Env> TimeLimit<E> {
    pub fn new(inner: E, max_episode_steps: u64) -> Self {
        TimeLimit { inner, max_episode_steps, elapsed_steps: 0 }
    }

    pub fn inner(&self) -> &E {
        &self.inner
    }

    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    pub fn max_episode_steps(&self) -> u64 {
        self.max_episode_steps
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner.reset(seed, obs)?;
        self.elapsed_steps = 0;
        Ok(())
    }
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        let mut step = self.inner.step(action, obs)?;
        self.elapsed_steps += 1;
        if self.elapsed_steps >= self.max_episode_steps {
            step.truncated = true;
        }
        Ok(step)
    }
    fn info(&self) -> Vec<(&'static str, f64)> {
        self.inner.info()
    }
    fn render(&self) -> Option<devvfs_core::canvas::Canvas> {
        self.inner.render()
    }
    fn physics_clock(&mut self) -> Option<&mut super::PhysicsClock> {
        self.inner.physics_clock()
    }
    fn state(&self) -> SimState {
        SimState { elapsed_steps: self.elapsed_steps, ..self.inner.state() }
    }
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner.set_state(state, obs)?;
        self.elapsed_steps = state.elapsed_steps;
        Ok(())
    }
}
