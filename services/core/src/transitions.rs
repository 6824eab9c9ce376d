//! Off-policy experience: [`Transition`], one borrowed step (a DDQN step, or a selector's SMDP
//! option transition with its tau), and [`TransitionBatch`], many of them as a struct of arrays
//! (what an actor collects, the carriers ship and the replay buffer stores).

/// One transition, borrowed from the caller. The DDQN target built from it is
/// `reward + gamma^tau * Q_target(next_obs, argmax_a Q(next_obs, a)) * (1 - terminated)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition<'a> {
    pub obs: &'a [f32],
    pub action: u32,
    /// The reward, or for an option the discounted sum `sum_{k<tau} gamma^k r_{t+k}`.
    pub reward: f32,
    /// The observation after the step (on truncation: the episode's final observation, not
    /// the next episode's first).
    pub next_obs: &'a [f32],
    /// True only when the episode really ended (Gymnasium `terminated`). A time-limit
    /// truncation is not a termination: the target bootstraps through it.
    pub terminated: bool,
    /// Steps the transition spans (1 for a primitive step; the option's length for an SMDP
    /// transition). At least 1.
    pub tau: u32,
}

/// Transitions of one actor, struct of arrays (`obs` and `next_obs` row-major, `obs_dim` wide).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TransitionBatch {
    pub obs_dim: usize,
    /// Q-network version that chose the actions (the oldest, if several were used).
    pub policy_version: u64,
    pub obs: Vec<f32>,
    pub actions: Vec<u32>,
    /// Reward, or for an option its discounted return.
    pub rewards: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub taus: Vec<u32>,
    /// Undiscounted returns of the episodes that ended in these transitions.
    pub episode_returns: Vec<f64>,
}

impl TransitionBatch {
    pub fn new(obs_dim: usize, policy_version: u64) -> Self {
        TransitionBatch { obs_dim, policy_version, ..Default::default() }
    }

    pub fn len(&self) -> usize {
        self.actions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Appends one transition (the replay's own borrowed form) and whether it was truncated.
    pub fn push(&mut self, t: &Transition<'_>, truncated: bool) {
        self.obs.extend_from_slice(t.obs);
        self.actions.push(t.action);
        self.rewards.push(t.reward);
        self.next_obs.extend_from_slice(t.next_obs);
        self.terminated.push(t.terminated);
        self.truncated.push(truncated);
        self.taus.push(t.tau);
    }

    /// Transition `i` as the replay buffer takes it.
    pub fn get(&self, i: usize) -> Option<Transition<'_>> {
        let d = self.obs_dim;
        (i < self.len()).then(|| Transition {
            obs: &self.obs[i * d..(i + 1) * d],
            action: self.actions[i],
            reward: self.rewards[i],
            next_obs: &self.next_obs[i * d..(i + 1) * d],
            terminated: self.terminated[i],
            tau: self.taus[i],
        })
    }

    /// Environment steps these transitions span (the sum of their taus).
    pub fn env_steps(&self) -> u64 {
        self.taus.iter().map(|&t| t as u64).sum()
    }

    /// Empties the batch for reuse under `policy_version`.
    pub fn clear(&mut self, policy_version: u64) {
        self.policy_version = policy_version;
        self.obs.clear();
        self.actions.clear();
        self.rewards.clear();
        self.next_obs.clear();
        self.terminated.clear();
        self.truncated.clear();
        self.taus.clear();
        self.episode_returns.clear();
    }
}
