//! Many environments stepped in one process with no allocation per step: flat observation,
//! reward and done buffers, and same-step auto-reset that keeps each ended episode's final
//! observation (needed to bootstrap V(s_T) on truncation).

use super::{check_action, Action, Env, EnvError, Space};

/// A batch of actions, one per environment, in flat form.
#[derive(Clone, Copy, Debug)]
pub enum BatchActions<'a> {
    /// One index per environment.
    Discrete(&'a [u32]),
    /// `num_envs * action_dim` values, environment-major.
    Continuous(&'a [f32]),
}

pub struct VecEnv {
    envs: Vec<Box<dyn Env>>,
    obs_dim: usize,
    action_dim: usize,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

impl VecEnv {
    /// Batches environments that share their observation and action spaces.
    pub fn new(envs: Vec<Box<dyn Env>>) -> Result<Self, EnvError> {
        let first = envs.first().ok_or_else(|| EnvError::Config("a VecEnv needs at least one environment".into()))?;
        let (obs_space, act_space) = (first.observation_space().clone(), first.action_space().clone());
        if let Some(i) = envs.iter().position(|e| *e.observation_space() != obs_space || *e.action_space() != act_space) {
            return Err(EnvError::Config(format!(
                "environment {i} ({}) has other spaces than environment 0 ({})",
                envs[i].id(),
                first.id()
            )));
        }
        let n = envs.len();
        let obs_dim = obs_space.flat_dim();
        Ok(VecEnv {
            envs,
            obs_dim,
            action_dim: act_space.flat_dim(),
            obs: vec![0.0; n * obs_dim],
            final_obs: vec![0.0; n * obs_dim],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
        })
    }

    /// `n` environments made by `make`.
    pub fn from_fn(n: usize, mut make: impl FnMut() -> Result<Box<dyn Env>, EnvError>) -> Result<Self, EnvError> {
        Self::new((0..n).map(|_| make()).collect::<Result<_, _>>()?)
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn observation_space(&self) -> &Space {
        self.envs[0].observation_space()
    }
    pub fn action_space(&self) -> &Space {
        self.envs[0].action_space()
    }
    pub fn env(&self, i: usize) -> &dyn Env {
        self.envs[i].as_ref()
    }
    pub fn env_mut(&mut self, i: usize) -> &mut dyn Env {
        self.envs[i].as_mut()
    }

    /// Resets every environment; with a seed, environment i gets `seed + i` (as Gymnasium's
    /// vector environments do).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<&[f32], EnvError> {
        for (i, (env, obs)) in self.envs.iter_mut().zip(self.obs.chunks_exact_mut(self.obs_dim)).enumerate() {
            env.reset(seed.map(|s| s + i as u64), obs)?;
        }
        self.terminated.fill(false);
        self.truncated.fill(false);
        Ok(&self.obs)
    }

    /// Steps every environment. An environment whose episode ends is reset at once: its row of
    /// `obs()` holds the new episode's first observation and its row of `final_obs()` the last
    /// observation of the episode that ended. The whole batch is checked before anything is
    /// stepped, so a bad action leaves every environment as it was.
    pub fn step(&mut self, actions: BatchActions<'_>) -> Result<(), EnvError> {
        let n = self.envs.len();
        let given = match actions {
            BatchActions::Discrete(a) => a.len(),
            BatchActions::Continuous(a) => a.len() / self.action_dim.max(1),
        };
        let whole = match actions {
            BatchActions::Discrete(a) => a.len() == n,
            BatchActions::Continuous(a) => a.len() == n * self.action_dim,
        };
        if !whole {
            return Err(EnvError::Config(format!("{given} actions given for {n} environments")));
        }
        for i in 0..n {
            check_action(self.envs[i].action_space(), self.action(actions, i))?;
        }
        for i in 0..n {
            let action = self.action(actions, i);
            let rows = i * self.obs_dim..(i + 1) * self.obs_dim;
            let step = self.envs[i].step(action, &mut self.obs[rows.clone()])?;
            self.rewards[i] = step.reward;
            self.terminated[i] = step.terminated;
            self.truncated[i] = step.truncated;
            if step.terminated || step.truncated {
                self.final_obs[rows.clone()].copy_from_slice(&self.obs[rows.clone()]);
                self.envs[i].reset(None, &mut self.obs[rows])?;
            }
        }
        Ok(())
    }

    fn action<'a>(&self, actions: BatchActions<'a>, i: usize) -> Action<'a> {
        match actions {
            BatchActions::Discrete(a) => Action::Discrete(a[i]),
            BatchActions::Continuous(a) => Action::Continuous(&a[i * self.action_dim..(i + 1) * self.action_dim]),
        }
    }

    /// Current observations, `num_envs * obs_dim`, environment-major.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// Row i: the last observation of the episode that ended at the latest step in env i
    /// (meaningful only where `terminated()[i] || truncated()[i]`).
    pub fn final_obs(&self) -> &[f32] {
        &self.final_obs
    }
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }
}
