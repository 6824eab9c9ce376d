//! Task success of evaluation episodes (docs/spec.md, "Success"): the thesis's "the agent
//! achieves the target behavior within the episode horizon", made concrete per Gymnasium task.

use std::path::Path;

use devvfs_envs::spec::Success;

/// The success rule of a registered environment (its `EnvSpec::success`); `None` where the
/// task has none or the id is not registered.
pub fn criterion(env_id: &str) -> Option<Success> {
    devvfs_envs::registry::spec(env_id).ok()?.success
}

/// How an evaluation episode ended.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeEnd {
    pub terminated: bool,
    pub truncated: bool,
    /// The reward of the last task step, where known.
    pub last_reward: Option<f64>,
}

/// Whether `e` succeeded under `rule`; `None` where the episode does not say (a reward-based
/// rule without the last reward, or an episode that neither terminated nor was truncated).
pub fn judge(rule: Success, e: &EpisodeEnd) -> Option<bool> {
    match rule {
        Success::ReachesTimeLimit => (e.terminated || e.truncated).then_some(e.truncated && !e.terminated),
        _ if !e.terminated => e.truncated.then_some(false),
        Success::Terminates => Some(true),
        Success::FinalRewardAtLeast(r) => e.last_reward.map(|last| last >= r),
        Success::TerminatesWithoutReward(r) => e.last_reward.map(|last| last != r),
    }
}

/// The fraction of `episodes` that succeeded on `env_id` and how many episodes it counts
/// (those that say); `None` where the task has no criterion or no episode says.
pub fn rate(env_id: &str, episodes: &[EpisodeEnd]) -> Option<(f64, usize)> {
    let c = criterion(env_id)?;
    let judged: Vec<bool> = episodes.iter().filter_map(|e| judge(c, e)).collect();
    (!judged.is_empty()).then(|| (judged.iter().filter(|&&s| s).count() as f64 / judged.len() as f64, judged.len()))
}

/// How a recorded episode ended (`None` for an unreadable recording).
pub fn recording_end(path: &Path) -> Option<EpisodeEnd> {
    let rec = devvfs_telemetry::record::read_recording(path).ok()?;
    Some(EpisodeEnd { terminated: rec.summary.terminated, truncated: rec.summary.truncated, last_reward: rec.steps.last().map(|s| s.reward) })
}

/// The greedy evaluation episodes of a selector run's `summary.json` (`eval_episodes`), the
/// first with its last reward from the recording (`recording`) where there is one.
pub fn selector_ends(summary_json: &Path) -> Vec<EpisodeEnd> {
    let Ok(bytes) = std::fs::read(summary_json) else { return Vec::new() };
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&bytes) else { return Vec::new() };
    let mut ends: Vec<EpisodeEnd> = v["eval_episodes"]
        .as_array()
        .map(|eps| eps.iter().map(|e| EpisodeEnd { terminated: e["terminated"].as_bool().unwrap_or(false), truncated: e["truncated"].as_bool().unwrap_or(false), last_reward: None }).collect())
        .unwrap_or_default();
    if let (Some(first), Some(rec)) = (ends.first_mut(), v["recording"].as_str().and_then(|p| recording_end(Path::new(p)))) {
        if (first.terminated, first.truncated) == (rec.terminated, rec.truncated) {
            first.last_reward = rec.last_reward;
        }
    }
    ends
}

#[cfg(test)]
mod tests {
    use super::*;

    fn end(terminated: bool, truncated: bool, last_reward: Option<f64>) -> EpisodeEnd {
        EpisodeEnd { terminated, truncated, last_reward }
    }

    #[test]
    fn criteria_per_task() {
        let c = criterion("CartPole-v1").unwrap();
        assert_eq!(judge(c, &end(false, true, Some(1.0))), Some(true));
        assert_eq!(judge(c, &end(true, false, Some(1.0))), Some(false));
        assert_eq!(judge(c, &end(false, false, None)), None);
        let l = criterion("LunarLander-v3").unwrap();
        assert_eq!(judge(l, &end(true, false, Some(100.0))), Some(true));
        assert_eq!(judge(l, &end(true, false, Some(-100.0))), Some(false));
        assert_eq!(judge(l, &end(false, true, Some(0.3))), Some(false));
        assert_eq!(judge(l, &end(true, false, None)), None);
        let b = criterion("BipedalWalkerHardcore-v3").unwrap();
        assert_eq!(judge(b, &end(true, false, Some(0.2))), Some(true));
        assert_eq!(judge(b, &end(true, false, Some(-100.0))), Some(false));
        assert_eq!(criterion("Pendulum-v1"), None);
        assert_eq!(criterion("Humanoid-v5"), None);
        assert_eq!(rate("CartPole-v1", &[end(false, true, None), end(true, false, None), end(false, true, None), end(false, false, None)]), Some((2.0 / 3.0, 3)));
        assert_eq!(rate("LunarLander-v3", &[end(true, false, None)]), None);
        assert_eq!(rate("Pendulum-v1", &[end(false, true, None)]), None);
    }
}
