//! Task success of evaluation episodes (docs/spec.md, "Success"): the thesis's "the agent
//! achieves the target behavior within the episode horizon", made concrete per Gymnasium task.

use std::path::{Path, PathBuf};

use devvfs_envs::spec::Success;

/// The success rule of a registered environment (its `EnvSpec::success`); `None` where the
/// task has none or the id is not registered.
pub fn criterion(env_id: &str) -> Option<Success> {
    devvfs_envs::registry::spec(env_id).ok()?.success
}

pub use devvfs_envs::spec::EpisodeEnd;

/// Whether `e` succeeded under `rule` (see [`Success::judge`]).
pub fn judge(rule: Success, e: &EpisodeEnd) -> Option<bool> {
    rule.judge(e)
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
    Some(end_of(&rec))
}

/// How the episode of `rec` ended: its summary's flags, its last step's reward and info.
pub fn end_of(rec: &devvfs_telemetry::record::Recording) -> EpisodeEnd {
    let last = rec.steps.last();
    EpisodeEnd {
        terminated: rec.summary.terminated,
        truncated: rec.summary.truncated,
        last_reward: last.map(|s| s.reward),
        last_info: Some(last.map_or_else(|| rec.reset.info.clone(), |s| s.info.clone())),
    }
}

/// The greedy evaluation episodes of a selector run's `summary.json` (`eval_episodes`), each
/// with its last reward and info from its recording (`recordings`, one per episode in order;
/// older runs name only the first, `recording`) where there is one that ended the same way.
pub fn selector_ends(summary_json: &Path) -> Vec<EpisodeEnd> {
    let Ok(bytes) = std::fs::read(summary_json) else { return Vec::new() };
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&bytes) else { return Vec::new() };
    let mut ends: Vec<EpisodeEnd> = v["eval_episodes"]
        .as_array()
        .map(|eps| eps.iter().map(|e| EpisodeEnd { terminated: e["terminated"].as_bool().unwrap_or(false), truncated: e["truncated"].as_bool().unwrap_or(false), ..EpisodeEnd::default() }).collect())
        .unwrap_or_default();
    for (end, path) in ends.iter_mut().zip(selector_recordings(&v)) {
        if let Some(rec) = path.and_then(|p| recording_end(&p)) {
            if (end.terminated, end.truncated) == (rec.terminated, rec.truncated) {
                *end = rec;
            }
        }
    }
    ends
}

/// The recording of each evaluation episode a selector's `summary.json` names, in episode
/// order (`None` where an episode has none).
pub fn selector_recordings(summary: &serde_json::Value) -> Vec<Option<PathBuf>> {
    let path = |p: &serde_json::Value| p.as_str().map(PathBuf::from);
    match summary["recordings"].as_array() {
        Some(all) => all.iter().map(path).collect(),
        None => vec![path(&summary["recording"])],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn end(terminated: bool, truncated: bool, last_reward: Option<f64>) -> EpisodeEnd {
        EpisodeEnd { terminated, truncated, last_reward, last_info: None }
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

    /// The hard LunarLander tasks judge their `success` info, however the episode ended: a
    /// takeoff that reached its goal and ran into the time limit succeeded.
    #[test]
    fn info_flag_rule() {
        let with = |terminated, truncated, flag: Option<f64>| EpisodeEnd {
            terminated,
            truncated,
            last_reward: Some(-100.0),
            last_info: Some(flag.map(|f| BTreeMap::from([("success".to_string(), f)])).unwrap_or_default()),
        };
        for id in ["LunarLanderHard-Takeoff-v0", "LunarLanderHard-Center-v0", "LunarLanderHard-Land-v0", "LunarLanderHard-Selector-v0", "LunarLanderHard-Distance-v0"] {
            let rule = criterion(id).unwrap();
            assert_eq!(rule, Success::InfoFlag("success"), "{id}");
            assert_eq!(judge(rule, &with(false, true, Some(1.0))), Some(true), "{id}");
            assert_eq!(judge(rule, &with(true, false, Some(1.0))), Some(true), "{id}");
            assert_eq!(judge(rule, &with(true, false, Some(0.0))), Some(false), "{id}");
            assert_eq!(judge(rule, &with(false, true, None)), Some(false), "{id}: no such info is no success");
            assert_eq!(judge(rule, &end(true, false, Some(1000.0))), None, "{id}: no info, no verdict");
        }
    }
}
