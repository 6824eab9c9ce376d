//! Observation and reward normalisation in a distributed PPO run: the learner keeps the one
//! set of statistics. Actors act under the published observation normaliser that travels
//! with the weights and hand back raw observations and rewards; each round the learner
//! normalises the round's observations with that same published normaliser (so acting and
//! learning normalise bit for bit alike), scales the rewards by the running std of the
//! discounted return (each actor's environments keep their own returns, the statistics are
//! one: the in-process collector's rule over the actors' concatenated environments), and after
//! the update merges the round's raw observations into its statistics, actor by actor in id
//! order (Chan's parallel update), for the next version. Saved in the run's checkpoints.

use std::collections::BTreeMap;

use devvfs_core::Rollout;
use devvfs_algos::LearnerError;
use devvfs_nets::RunningMeanStd;
use devvfs_sampling::{ReturnNormalizer, RunConfig};
use serde::{Deserialize, Serialize};

use crate::Result;

/// The run's normalisers (none when the run normalises nothing).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RoundNorm {
    /// Observation statistics; the policy of the next version acts under their published form.
    pub obs: Option<RunningMeanStd>,
    pub reward: Option<RewardScaler>,
}

/// Reward scaling over actors: one return statistic, each actor's environments' own
/// discounted returns (an actor that leaves the run takes its returns along; a new one starts
/// from 0, as its environments do).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    pub rms: RunningMeanStd,
    pub gamma: f64,
    pub clip: f64,
    /// Actor id -> the discounted return of each of its environments.
    pub returns: BTreeMap<u64, Vec<f64>>,
}

/// What a round's observations were before [`RoundNorm::prepare`] normalised them.
pub struct RawObs(Vec<Vec<f32>>);

impl RoundNorm {
    /// The normalisers `run` asks for, on `obs_dim` observations, returns discounted by `gamma`.
    pub fn for_run(run: &RunConfig, obs_dim: usize, gamma: f64) -> Self {
        RoundNorm {
            obs: run.normalize_obs.then(|| RunningMeanStd::new(obs_dim)),
            reward: run.normalize_reward.then(|| RewardScaler { rms: RunningMeanStd::new(1), gamma, clip: run.reward_clip, returns: BTreeMap::new() }),
        }
    }

    /// The observation normaliser the current policy version acts under.
    pub fn published_obs(&self) -> Option<RunningMeanStd> {
        self.obs.as_ref().map(RunningMeanStd::published)
    }

    /// Turns a round's rollouts (actor id, rollout; in id order) from what actors send into
    /// what PPO trains on: observations normalised with the published normaliser, rewards
    /// scaled. Returns the raw observations for [`RoundNorm::merge`] after the update.
    pub fn prepare(&mut self, parts: &mut [(u64, Rollout)]) -> Result<RawObs> {
        let mut raw = Vec::new();
        if let Some(published) = self.published_obs() {
            for (id, r) in parts.iter_mut() {
                if r.obs_dim != published.dim() {
                    return Err(LearnerError::Rollout(format!("actor {id} sent {}-dim observations; the normaliser has {}", r.obs_dim, published.dim())).into());
                }
                raw.push(r.obs.clone());
                published.normalize(&mut r.obs);
            }
        }
        if let Some(s) = self.reward.as_mut() {
            s.scale_round(parts)?;
        }
        Ok(RawObs(raw))
    }

    /// After the update: merges the round's raw observations into the statistics.
    pub fn merge(&mut self, raw: RawObs) -> Result<()> {
        if let Some(n) = self.obs.as_mut() {
            for rows in &raw.0 {
                n.update(rows)?;
            }
        }
        Ok(())
    }
}

impl RewardScaler {
    /// Scales every step of the round, the actors' environments side by side (actor order),
    /// exactly as the in-process collector steps its environments.
    fn scale_round(&mut self, parts: &mut [(u64, Rollout)]) -> Result<()> {
        let Some(steps) = parts.first().map(|(_, r)| r.num_steps) else { return Ok(()) };
        if let Some((id, r)) = parts.iter().find(|(_, r)| r.num_steps != steps) {
            return Err(LearnerError::Rollout(format!("actor {id} sent {} steps where the round has {steps}", r.num_steps)).into());
        }
        // Returns of actors that are no longer in the run go; new actors start from 0.
        self.returns.retain(|id, _| parts.iter().any(|(p, _)| p == id));
        let mut norm = ReturnNormalizer { rms: self.rms.clone(), returns: Vec::new(), gamma: self.gamma };
        for (id, r) in parts.iter() {
            let own = self.returns.entry(*id).or_insert_with(|| vec![0.0; r.num_envs]);
            if own.len() != r.num_envs {
                *own = vec![0.0; r.num_envs];
            }
            norm.returns.extend_from_slice(own);
        }
        let (mut rewards, mut dones, mut scaled) = (Vec::new(), Vec::new(), Vec::new());
        for t in 0..steps {
            rewards.clear();
            dones.clear();
            for (_, r) in parts.iter() {
                let row = t * r.num_envs..(t + 1) * r.num_envs;
                rewards.extend(r.rewards[row.clone()].iter().map(|&x| x as f64));
                dones.extend(row.map(|k| r.terminated[k] || r.truncated[k]));
            }
            scaled.resize(rewards.len(), 0.0);
            norm.scale(&rewards, &dones, self.clip, &mut scaled)?;
            let mut off = 0;
            for (_, r) in parts.iter_mut() {
                let n = r.num_envs;
                r.rewards[t * n..(t + 1) * n].copy_from_slice(&scaled[off..off + n]);
                off += n;
            }
        }
        let mut off = 0;
        for (id, r) in parts.iter() {
            let n = r.num_envs;
            self.returns.insert(*id, norm.returns[off..off + n].to_vec());
            off += n;
        }
        self.rms = norm.rms;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use devvfs_core::Actions;

    fn rollout(num_envs: usize, num_steps: usize, obs_dim: usize, k: u64) -> Rollout {
        let len = num_envs * num_steps;
        let f = |i: usize, m: u64| (((i as u64 * 2654435761 + k * 97 + m) % 1000) as f32) / 100.0 - 3.0;
        Rollout {
            num_envs,
            num_steps,
            obs_dim,
            obs: (0..len * obs_dim).map(|i| f(i, 1) * (1 + i % obs_dim) as f32).collect(),
            actions: Actions::Continuous(vec![0.0; len]),
            log_probs: vec![0.0; len],
            values: vec![0.0; len],
            rewards: (0..len).map(|i| f(i, 2)).collect(),
            terminated: (0..len).map(|i| (i as u64 + k) % 13 == 0).collect(),
            truncated: (0..len).map(|i| (i as u64 + k) % 29 == 0).collect(),
            truncation_values: vec![0.0; len],
            last_values: vec![0.0; num_envs],
            policy_version: 0,
            intrinsic: None,
        }
    }

    fn run() -> RunConfig {
        RunConfig { normalize_obs: true, normalize_reward: true, ..RunConfig::default() }
    }

    #[test]
    fn one_actor_scales_rewards_exactly_as_the_in_process_collector() {
        let mut norm = RoundNorm::for_run(&run(), 3, 0.99);
        let mut inproc = ReturnNormalizer { rms: RunningMeanStd::new(1), returns: vec![0.0; 4], gamma: 0.99 };
        for round in 0..3 {
            let r = rollout(4, 16, 3, round);
            let mut want = vec![0.0f32; r.rewards.len()];
            for t in 0..16 {
                let rew: Vec<f64> = r.rewards[t * 4..(t + 1) * 4].iter().map(|&x| x as f64).collect();
                let dones: Vec<bool> = (t * 4..(t + 1) * 4).map(|k| r.terminated[k] || r.truncated[k]).collect();
                inproc.scale(&rew, &dones, 10.0, &mut want[t * 4..(t + 1) * 4]).unwrap();
            }
            let mut parts = vec![(7, r)];
            norm.prepare(&mut parts).unwrap();
            assert_eq!(parts[0].1.rewards, want, "round {round}");
        }
        assert_eq!(norm.reward.as_ref().unwrap().rms, inproc.rms);
    }

    #[test]
    fn statistics_merged_over_actors_equal_those_of_all_observations() {
        let mut norm = RoundNorm::for_run(&run(), 3, 0.99);
        let mut all = RunningMeanStd::new(3);
        for round in 0..2 {
            let mut parts = vec![(1, rollout(2, 8, 3, round)), (4, rollout(3, 8, 3, round + 10))];
            let raw: Vec<Vec<f32>> = parts.iter().map(|(_, r)| r.obs.clone()).collect();
            let published = norm.published_obs().unwrap();
            let kept = norm.prepare(&mut parts).unwrap();
            for ((_, r), raw) in parts.iter().zip(&raw) {
                let mut want = raw.clone();
                published.normalize(&mut want);
                assert_eq!(r.obs, want, "normalised with the published statistics");
            }
            norm.merge(kept).unwrap();
            all.update(&raw.concat()).unwrap();
        }
        let got = norm.obs.as_ref().unwrap();
        assert!((got.count - all.count).abs() < 1e-9, "{} vs {}", got.count, all.count);
        assert!((got.count - (1e-4 + 2.0 * 40.0)).abs() < 1e-9, "every observation counted once");
        for j in 0..3 {
            assert!((got.mean[j] - all.mean[j]).abs() < 1e-9 && (got.var[j] - all.var[j]).abs() < 1e-9, "column {j}");
        }
    }

    #[test]
    fn a_departed_actor_takes_its_returns_along() {
        let mut norm = RoundNorm::for_run(&run(), 3, 0.99);
        let mut parts = vec![(1, rollout(2, 8, 3, 0)), (2, rollout(2, 8, 3, 1))];
        norm.prepare(&mut parts).unwrap();
        assert_eq!(norm.reward.as_ref().unwrap().returns.keys().copied().collect::<Vec<_>>(), vec![1, 2]);
        let mut parts = vec![(2, rollout(2, 8, 3, 2)), (3, rollout(2, 8, 3, 3))];
        norm.prepare(&mut parts).unwrap();
        assert_eq!(norm.reward.as_ref().unwrap().returns.keys().copied().collect::<Vec<_>>(), vec![2, 3]);
        let mut uneven = vec![(2, rollout(2, 8, 3, 4)), (3, rollout(2, 4, 3, 5))];
        assert!(norm.prepare(&mut uneven).is_err(), "rollouts of one round have one length");
        let mut wrong_dim = vec![(2, rollout(2, 8, 4, 6))];
        assert!(norm.prepare(&mut wrong_dim).is_err());
    }
}
