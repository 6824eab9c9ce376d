//! Task success of evaluation episodes (docs/spec.md, "Success"): the thesis's "the agent
//! achieves the target behavior within the episode horizon", made concrete per Gymnasium task.

use std::path::Path;

/// What success means on a task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Criterion {
    /// The episode reaches the time limit without terminating (CartPole: the pole stays up
    /// for all 500 steps).
    TimeLimit,
    /// The episode terminates with the lander at rest: Gymnasium's +100 terminal reward (a
    /// crash or leaving the screen is -100; running out of time is no landing).
    Landed,
    /// The episode terminates at the end of the terrain: a termination whose reward is not
    /// the -100 of a fall (running out of time is no success).
    ReachedEnd,
}

/// The criterion of a Gymnasium environment id; `None` where the task has no goal to reach
/// (Pendulum) or none defined here yet (Humanoid: the thesis's postures need their targets).
pub fn criterion(env_id: &str) -> Option<Criterion> {
    match env_id {
        id if id.starts_with("CartPole") => Some(Criterion::TimeLimit),
        id if id.starts_with("LunarLander") => Some(Criterion::Landed),
        id if id.starts_with("BipedalWalker") => Some(Criterion::ReachedEnd),
        _ => None,
    }
}

/// How an evaluation episode ended.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeEnd {
    pub terminated: bool,
    pub truncated: bool,
    /// The reward of the last task step, where known.
    pub last_reward: Option<f64>,
}

impl Criterion {
    /// Whether `e` succeeded; `None` where the episode does not say (a reward-based criterion
    /// without the last reward, or an episode that neither terminated nor was truncated).
    pub fn judge(self, e: &EpisodeEnd) -> Option<bool> {
        match self {
            Criterion::TimeLimit => (e.terminated || e.truncated).then_some(e.truncated && !e.terminated),
            Criterion::Landed | Criterion::ReachedEnd if !e.terminated => e.truncated.then_some(false),
            Criterion::Landed => e.last_reward.map(|r| r == 100.0),
            Criterion::ReachedEnd => e.last_reward.map(|r| r != -100.0),
        }
    }
}

/// The fraction of `episodes` that succeeded on `env_id` and how many episodes it counts
/// (those that say); `None` where the task has no criterion or no episode says.
pub fn rate(env_id: &str, episodes: &[EpisodeEnd]) -> Option<(f64, usize)> {
    let c = criterion(env_id)?;
    let judged: Vec<bool> = episodes.iter().filter_map(|e| c.judge(e)).collect();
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
        assert_eq!(c.judge(&end(false, true, Some(1.0))), Some(true));
        assert_eq!(c.judge(&end(true, false, Some(1.0))), Some(false));
        assert_eq!(c.judge(&end(false, false, None)), None);
        let l = criterion("LunarLander-v3").unwrap();
        assert_eq!(l.judge(&end(true, false, Some(100.0))), Some(true));
        assert_eq!(l.judge(&end(true, false, Some(-100.0))), Some(false));
        assert_eq!(l.judge(&end(false, true, Some(0.3))), Some(false));
        assert_eq!(l.judge(&end(true, false, None)), None);
        let b = criterion("BipedalWalkerHardcore-v3").unwrap();
        assert_eq!(b.judge(&end(true, false, Some(0.2))), Some(true));
        assert_eq!(b.judge(&end(true, false, Some(-100.0))), Some(false));
        assert_eq!(criterion("Pendulum-v1"), None);
        assert_eq!(criterion("Humanoid-v5"), None);
        assert_eq!(rate("CartPole-v1", &[end(false, true, None), end(true, false, None), end(false, true, None), end(false, false, None)]), Some((2.0 / 3.0, 3)));
        assert_eq!(rate("LunarLander-v3", &[end(true, false, None)]), None);
        assert_eq!(rate("Pendulum-v1", &[end(false, true, None)]), None);
    }
}
