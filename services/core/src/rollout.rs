//! The on-policy batch format: what an actor (in-process or remote) delivers to PPO, and GAE
//! over it. Time-major: index `t * num_envs + i` is step t of environment i.

use crate::actions::Actions;
use crate::error::RolloutError;

type Result<T> = std::result::Result<T, RolloutError>;

/// `num_steps` steps of `num_envs` environments under one policy version.
#[derive(Clone, Debug, PartialEq)]
pub struct Rollout {
    pub num_envs: usize,
    pub num_steps: usize,
    pub obs_dim: usize,
    /// Observations the policy saw (normalised, if the run normalises), `T * N * obs_dim`. In
    /// transit from an actor acting under a learner's published normaliser: the raw ones
    /// (the learner normalises them; devvfs_learner::norm).
    pub obs: Vec<f32>,
    /// Actions taken, as sampled (before any clipping to the action space): `T * N` indices
    /// or `T * N * action_dim` values.
    pub actions: Actions,
    /// log pi_old(a_t | s_t), `T * N`.
    pub log_probs: Vec<f32>,
    /// V_old(s_t), `T * N`.
    pub values: Vec<f32>,
    /// Rewards as trained on (scaled, if the run scales rewards), `T * N`; from actors, raw
    /// (a distributed learner scales them).
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// V_old(final observation) where `truncated` (bootstrapped), ignored elsewhere, `T * N`.
    pub truncation_values: Vec<f32>,
    /// V_old(s_T) of the observation after the last step, `N`.
    pub last_values: Vec<f32>,
    /// Version of the policy that acted.
    pub policy_version: u64,
    /// RND runs (a critic with an intrinsic value head): what the learner computes intrinsic
    /// rewards and their returns from; `None` otherwise.
    pub intrinsic: Option<IntrinsicStream>,
}

/// `name` has `want` values (a rollout array's length check).
fn expect_len(name: &str, got: usize, want: usize) -> Result<()> {
    if got == want {
        Ok(())
    } else {
        Err(RolloutError(format!("{name} has {got} values, expected {want}")))
    }
}

/// What a rollout of an RND run carries besides the extrinsic one (same time-major layout).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IntrinsicStream {
    /// V_int(s_t) from the critic's second head, `T * N`.
    pub values: Vec<f32>,
    /// V_int(s_T) of the observation after the last step, `N`.
    pub last_values: Vec<f32>,
    /// The raw observation after each step (the episode's final observation where it
    /// ended), `T * N * obs_dim`: what the intrinsic reward of step t is computed on.
    pub next_obs: Vec<f32>,
}

impl IntrinsicStream {
    /// Checks the lengths against the rollout it came with.
    pub fn validate(&self, rollout: &Rollout) -> Result<()> {
        let n = rollout.len();
        expect_len("intrinsic values", self.values.len(), n)?;
        expect_len("intrinsic last_values", self.last_values.len(), rollout.num_envs)?;
        expect_len("intrinsic next_obs", self.next_obs.len(), n * rollout.obs_dim)
    }

    /// Non-episodic GAE of the intrinsic stream: no cut and no zero bootstrap where an
    /// episode ended (the intrinsic return runs on into the next episode, whose first
    /// observation is the next row, as in Burda et al. and CleanRL). Returns (A, A + V).
    pub fn gae(&self, rewards: &[f32], num_envs: usize, num_steps: usize, gamma: f64, lambda: f64) -> (Vec<f32>, Vec<f32>) {
        let n = num_envs;
        let mut adv = vec![0.0f32; num_steps * n];
        let mut ret = vec![0.0f32; num_steps * n];
        for i in 0..n {
            let mut next_adv = 0.0f64;
            for t in (0..num_steps).rev() {
                let k = t * n + i;
                let next_value = if t + 1 == num_steps { self.last_values[i] } else { self.values[k + n] } as f64;
                let delta = rewards[k] as f64 + gamma * next_value - self.values[k] as f64;
                let a = delta + gamma * lambda * next_adv;
                adv[k] = a as f32;
                ret[k] = (a + self.values[k] as f64) as f32;
                next_adv = a;
            }
        }
        (adv, ret)
    }
}

impl Rollout {
    pub fn len(&self) -> usize {
        self.num_envs * self.num_steps
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks that every array has the length the sizes promise.
    pub fn validate(&self, action_width: usize, discrete: bool) -> Result<()> {
        let n = self.len();
        if n == 0 {
            return Err(RolloutError("empty rollout".into()));
        }
        expect_len("obs", self.obs.len(), n * self.obs_dim)?;
        match (&self.actions, discrete) {
            (Actions::Discrete(a), true) => expect_len("actions", a.len(), n)?,
            (Actions::Continuous(a), false) => expect_len("actions", a.len(), n * action_width)?,
            _ => return Err(RolloutError("action kind does not match the policy".into())),
        }
        expect_len("log_probs", self.log_probs.len(), n)?;
        expect_len("values", self.values.len(), n)?;
        expect_len("rewards", self.rewards.len(), n)?;
        expect_len("terminated", self.terminated.len(), n)?;
        expect_len("truncated", self.truncated.len(), n)?;
        expect_len("truncation_values", self.truncation_values.len(), n)?;
        expect_len("last_values", self.last_values.len(), self.num_envs)?;
        if let Some(s) = &self.intrinsic {
            s.validate(self)?;
        }
        Ok(())
    }

    /// One rollout of all the environments of `parts` (same `num_steps`, `obs_dim`, policy
    /// version and action kind), environments in the order given: what a synchronous
    /// distributed round hands to `Ppo::update` (devvfs-algos). Each part should be valid.
    pub fn concat_envs(parts: &[Rollout]) -> Result<Rollout> {
        let Some(first) = parts.first() else {
            return Err(RolloutError("no rollouts to concatenate".into()));
        };
        let (t_len, d) = (first.num_steps, first.obs_dim);
        for p in parts {
            if p.num_steps != t_len || p.obs_dim != d || p.policy_version != first.policy_version {
                return Err(RolloutError(format!(
                    "cannot concatenate a rollout of {} steps, obs_dim {}, version {} with one of {t_len} steps, obs_dim {d}, version {}",
                    p.num_steps, p.obs_dim, p.policy_version, first.policy_version
                )));
            }
        }
        let n: usize = parts.iter().map(|p| p.num_envs).sum();
        let width = match &first.actions {
            Actions::Discrete(_) => 1,
            Actions::Continuous(a) => a.len() / first.len().max(1),
        };
        let mut out = Rollout {
            num_envs: n,
            num_steps: t_len,
            obs_dim: d,
            obs: Vec::with_capacity(t_len * n * d),
            actions: match &first.actions {
                Actions::Discrete(_) => Actions::Discrete(Vec::with_capacity(t_len * n)),
                Actions::Continuous(_) => Actions::Continuous(Vec::with_capacity(t_len * n * width)),
            },
            log_probs: Vec::with_capacity(t_len * n),
            values: Vec::with_capacity(t_len * n),
            rewards: Vec::with_capacity(t_len * n),
            terminated: Vec::with_capacity(t_len * n),
            truncated: Vec::with_capacity(t_len * n),
            truncation_values: Vec::with_capacity(t_len * n),
            last_values: parts.iter().flat_map(|p| p.last_values.iter().copied()).collect(),
            policy_version: first.policy_version,
            intrinsic: None,
        };
        // Every part has the intrinsic stream or none does.
        let streams: Vec<&IntrinsicStream> = parts.iter().filter_map(|p| p.intrinsic.as_ref()).collect();
        if !streams.is_empty() && streams.len() != parts.len() {
            return Err(RolloutError(format!("{} of {} rollouts carry an intrinsic stream", streams.len(), parts.len())));
        }
        let mut intrinsic = (!streams.is_empty()).then(|| IntrinsicStream {
            values: Vec::with_capacity(t_len * n),
            last_values: streams.iter().flat_map(|s| s.last_values.iter().copied()).collect(),
            next_obs: Vec::with_capacity(t_len * n * d),
        });
        for t in 0..t_len {
            for p in parts {
                let (a, b) = (t * p.num_envs, (t + 1) * p.num_envs);
                out.obs.extend_from_slice(&p.obs[a * d..b * d]);
                match (&mut out.actions, &p.actions) {
                    (Actions::Discrete(o), Actions::Discrete(x)) => o.extend_from_slice(&x[a..b]),
                    (Actions::Continuous(o), Actions::Continuous(x)) if x.len() == p.len() * width => o.extend_from_slice(&x[a * width..b * width]),
                    _ => return Err(RolloutError("cannot concatenate rollouts of different action kinds or widths".into())),
                }
                out.log_probs.extend_from_slice(&p.log_probs[a..b]);
                out.values.extend_from_slice(&p.values[a..b]);
                out.rewards.extend_from_slice(&p.rewards[a..b]);
                out.terminated.extend_from_slice(&p.terminated[a..b]);
                out.truncated.extend_from_slice(&p.truncated[a..b]);
                out.truncation_values.extend_from_slice(&p.truncation_values[a..b]);
                if let (Some(o), Some(x)) = (intrinsic.as_mut(), p.intrinsic.as_ref()) {
                    o.values.extend_from_slice(&x.values[a..b]);
                    o.next_obs.extend_from_slice(&x.next_obs[a * d..b * d]);
                }
            }
        }
        out.intrinsic = intrinsic;
        out.validate(width, matches!(first.actions, Actions::Discrete(_)))?;
        Ok(out)
    }

    /// Generalised advantage estimates and returns (A + V), `T * N` each:
    /// delta_t = r_t + gamma * V(s_{t+1}) - V(s_t), with V(s_{t+1}) = 0 on termination and
    /// V(final observation) on truncation; A_t = delta_t + gamma * lambda * A_{t+1}, the sum
    /// cut where an episode ended.
    pub fn gae(&self, gamma: f64, lambda: f64) -> (Vec<f32>, Vec<f32>) {
        self.gae_with_discounts(|_| gamma, lambda)
    }

    /// GAE with a discount per transition `k` (time-major index): `gamma` for ordinary steps,
    /// `gamma^tau` for SMDP transitions of a selector. Same recursion as [`Rollout::gae`].
    pub fn gae_with_discounts(&self, discount: impl Fn(usize) -> f64, lambda: f64) -> (Vec<f32>, Vec<f32>) {
        let (t_len, n) = (self.num_steps, self.num_envs);
        let mut adv = vec![0.0f32; t_len * n];
        let mut ret = vec![0.0f32; t_len * n];
        for i in 0..n {
            let mut next_adv = 0.0f64;
            for t in (0..t_len).rev() {
                let k = t * n + i;
                let next_value = if self.terminated[k] {
                    0.0
                } else if self.truncated[k] {
                    self.truncation_values[k] as f64
                } else if t + 1 == t_len {
                    self.last_values[i] as f64
                } else {
                    self.values[k + n] as f64
                };
                let gamma = discount(k);
                let done = self.terminated[k] || self.truncated[k];
                let delta = self.rewards[k] as f64 + gamma * next_value - self.values[k] as f64;
                let a = delta + if done { 0.0 } else { gamma * lambda * next_adv };
                adv[k] = a as f32;
                ret[k] = (a + self.values[k] as f64) as f32;
                next_adv = a;
            }
        }
        (adv, ret)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::one_env;

    #[test]
    fn concat_envs_interleaves_time_major_and_keeps_gae() {
        let a = one_env(&[1.0, 2.0, 3.0], &[0.5, 0.6, 0.7], &[false, true, false], &[false; 3], &[0.0; 3], 10.0);
        let b = one_env(&[4.0, 5.0, 6.0], &[0.1, 0.2, 0.3], &[false; 3], &[false, true, false], &[0.0, 4.0, 0.0], -1.0);
        let c = Rollout::concat_envs(&[a.clone(), b.clone()]).unwrap();
        assert_eq!((c.num_envs, c.num_steps), (2, 3));
        assert_eq!(c.rewards, vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        assert_eq!(c.last_values, vec![10.0, -1.0]);
        let (adv, _) = c.gae(0.9, 0.8);
        let (adv_a, _) = a.gae(0.9, 0.8);
        let (adv_b, _) = b.gae(0.9, 0.8);
        for t in 0..3 {
            assert_eq!(adv[2 * t], adv_a[t]);
            assert_eq!(adv[2 * t + 1], adv_b[t]);
        }
        let mut other = b.clone();
        other.policy_version = 1;
        assert!(Rollout::concat_envs(&[a.clone(), other]).is_err());
        assert!(Rollout::concat_envs(&[]).is_err());

        // Intrinsic streams interleave the same way; all parts carry one or none does.
        let stream = |base: f32| IntrinsicStream { values: vec![base, base + 1.0, base + 2.0], last_values: vec![base + 9.0], next_obs: (0..3 * a.obs_dim).map(|k| base + k as f32).collect() };
        let (mut ai, mut bi) = (a.clone(), b.clone());
        ai.intrinsic = Some(stream(0.0));
        bi.intrinsic = Some(stream(100.0));
        let c = Rollout::concat_envs(&[ai.clone(), bi]).unwrap();
        let s = c.intrinsic.as_ref().unwrap();
        assert_eq!(s.values, vec![0.0, 100.0, 1.0, 101.0, 2.0, 102.0]);
        assert_eq!(s.last_values, vec![9.0, 109.0]);
        let d = a.obs_dim;
        assert_eq!(&s.next_obs[d..2 * d], &stream(100.0).next_obs[..d]);
        assert!(Rollout::concat_envs(&[ai, b]).is_err());
    }

    #[test]
    fn bootstraps_on_truncation_not_on_termination() {
        let (g, l) = (0.9, 0.8);
        // Step 1 terminates: no bootstrap.
        let r = one_env(&[1.0, 2.0, 3.0], &[0.5, 0.6, 0.7], &[false, true, false], &[false; 3], &[0.0; 3], 10.0);
        let (adv, ret) = r.gae(g, l);
        let d2 = 3.0 + 0.9 * 10.0 - 0.7;
        let d1 = 2.0 - 0.6;
        let d0 = 1.0 + 0.9 * 0.6 - 0.5;
        assert!((adv[2] as f64 - d2).abs() < 1e-5);
        assert!((adv[1] as f64 - d1).abs() < 1e-5);
        assert!((adv[0] as f64 - (d0 + g * l * d1)).abs() < 1e-5);
        assert!((ret[1] as f64 - 2.0).abs() < 1e-5);
        // Same but truncated with V(final) = 4: bootstrap, and the chain is still cut.
        let r = one_env(&[1.0, 2.0, 3.0], &[0.5, 0.6, 0.7], &[false; 3], &[false, true, false], &[0.0, 4.0, 0.0], 10.0);
        let (adv, _) = r.gae(g, l);
        let d1 = 2.0 + 0.9 * 4.0 - 0.6;
        assert!((adv[1] as f64 - d1).abs() < 1e-5);
        assert!((adv[0] as f64 - (d0 + g * l * d1)).abs() < 1e-5);
    }
}
