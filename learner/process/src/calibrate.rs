//! Hand-off calibration (thesis 7.1.2): runs a trained Humanoid postural skill for T_option
//! steps from its task's start distribution and turns the states it hands over into the next
//! skill's start-noise `ranges` (offsets from the next task's start posture), so the next skill
//! trains from where its predecessor actually leaves the body. The band per coordinate is the
//! 5th-95th percentile of the kept episodes' offsets, widened on each side by `margin` times
//! its width and stretched to contain 0 (the posture itself); docs/DECISIONS.md gives why.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use devvfs_envs::mujoco::humanoid_tasks::{PosturalSkill, PosturalTask, PosturalTaskConfig, HINGES};
use devvfs_envs::mujoco::postures::{self, RELEVANT_JOINTS};
use devvfs_envs::{registry, Env, EnvError};
use devvfs_nets::{NetsError, Rng};
use devvfs_sampling::options::{OptionError, Skill};
use serde::{Deserialize, Serialize};

/// Thesis 7.1.3's option length: what a selector runs a skill for before it hands over.
pub const T_OPTION: u32 = 150;
/// Episodes measured when the caller gives no count.
pub const DEFAULT_EPISODES: u32 = 20;
/// Each side of the 5th-95th percentile band grows by this fraction of its width.
pub const DEFAULT_MARGIN: f64 = 0.25;
/// The band's percentiles.
pub const BAND: (f64, f64) = (0.05, 0.95);

/// Why a calibration could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error("{0} is not a Humanoid postural task (Humanoid-CrawlToKneel-v0, ...): only those have start postures to calibrate")]
    NotPostural(String),
    #[error("environment: {0}")]
    Env(#[from] EnvError),
    #[error("{0}")]
    Skill(#[from] OptionError),
    #[error("policy: {0}")]
    Nets(#[from] NetsError),
    #[error("posture: {0}")]
    Posture(String),
    #[error("kwargs: {0}")]
    Kwargs(String),
    #[error("invalid setting: {0}")]
    Config(String),
    #[error("none of the {episodes} episodes reached step {t_option} without falling or diverging: there is no hand-off to calibrate to")]
    NoHandoff { episodes: u32, t_option: u32 },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

/// What to calibrate.
#[derive(Clone, Debug)]
pub struct CalibrateOptions {
    /// The trained skill's PPO checkpoint directory.
    pub checkpoint: PathBuf,
    /// The skill's task (a postural task id) and its kwargs (missing ones default).
    pub env_id: String,
    pub env_kwargs: serde_json::Map<String, serde_json::Value>,
    /// The next skill's task: its start posture is what offsets are measured from.
    pub next_env_id: String,
    pub episodes: u32,
    pub t_option: u32,
    /// Episode k resets with `seed + k`; also seeds stochastic actions.
    pub seed: u64,
    pub margin: f64,
    /// Sample actions instead of the policy's mean (the selector runs skills deterministically
    /// by default).
    pub stochastic: bool,
}

/// One coordinate's measured offsets and the range written for it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoordinateBand {
    pub p05: f64,
    pub p95: f64,
    pub mean: f64,
    pub sd: f64,
    pub range: [f64; 2],
}

/// A calibration's result: the next task's kwargs and how they were made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub env_id: String,
    pub next_env_id: String,
    pub checkpoint: PathBuf,
    pub t_option: u32,
    pub episodes: u32,
    /// Episodes that ended (fell or diverged) before `t_option`: left out of the bands.
    pub ended_early: u32,
    pub margin: f64,
    pub seed: u64,
    pub bands: BTreeMap<String, CoordinateBand>,
}

impl Calibration {
    /// The next task's kwargs: `{"ranges": {name: [low, high], ...}}` (merge into its
    /// `--env-json` / `train_config`).
    pub fn kwargs(&self) -> serde_json::Value {
        let ranges: BTreeMap<&str, [f64; 2]> = self.bands.iter().map(|(k, b)| (k.as_str(), b.range)).collect();
        serde_json::json!({ "ranges": ranges })
    }
}

/// The measured coordinates, as `StartNoise::ranges` names them: torso height, orientation
/// (a rotation vector about the world axes), the root's six velocities, and each relevant
/// hinge's angle and velocity. The root's x and y are left out (the task is the same anywhere
/// on the floor).
fn coordinate_names() -> Vec<String> {
    let mut v: Vec<String> = ["root_z", "root_roll", "root_pitch", "root_yaw", "root_vx", "root_vy", "root_vz", "root_wx", "root_wy", "root_wz"].map(String::from).into();
    v.extend(RELEVANT_JOINTS.iter().map(|j| j.to_string()));
    v.extend(RELEVANT_JOINTS.iter().map(|j| format!("{j}_vel")));
    v
}

/// The rotation vector (axis times angle, world frame) taking quaternion `from` to `to`
/// (w, x, y, z): `to = r * from`.
fn rotation_vector(from: &[f64], to: &[f64]) -> [f64; 3] {
    // r = to * conj(from)
    let (a, b) = (to, [from[0], -from[1], -from[2], -from[3]]);
    let mut r = [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ];
    if r[0] < 0.0 {
        r = r.map(|x| -x);
    }
    let s = (r[1] * r[1] + r[2] * r[2] + r[3] * r[3]).sqrt();
    if s < 1e-12 {
        return [2.0 * r[1], 2.0 * r[2], 2.0 * r[3]];
    }
    let angle = 2.0 * s.atan2(r[0]);
    [r[1] / s * angle, r[2] / s * angle, r[3] / s * angle]
}

/// The offsets of state (`qpos`, `qvel`) from `start` (qpos, qvel), in [`coordinate_names`] order.
fn offsets(qpos: &[f64], qvel: &[f64], start_qpos: &[f64], start_qvel: &[f64]) -> Vec<f64> {
    let mut v = vec![qpos[2] - start_qpos[2]];
    v.extend(rotation_vector(&start_qpos[3..7], &qpos[3..7]));
    v.extend((0..6).map(|i| qvel[i] - start_qvel[i]));
    let hinge = |j: &str| HINGES.iter().position(|h| *h == j).unwrap_or(0);
    v.extend(RELEVANT_JOINTS.iter().map(|j| qpos[7 + hinge(j)] - start_qpos[7 + hinge(j)]));
    v.extend(RELEVANT_JOINTS.iter().map(|j| qvel[6 + hinge(j)] - start_qvel[6 + hinge(j)]));
    v
}

/// The `q` quantile of sorted `v` (linear interpolation, numpy's default).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let x = q * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    if i + 1 < sorted.len() {
        sorted[i] + f * (sorted[i + 1] - sorted[i])
    } else {
        sorted[i]
    }
}

/// The band of `values` (see the module documentation).
pub fn band(values: &[f64], margin: f64) -> CoordinateBand {
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let (p05, p95) = (quantile(&s, BAND.0), quantile(&s, BAND.1));
    let mean = s.iter().sum::<f64>() / s.len() as f64;
    let sd = (s.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / s.len() as f64).sqrt();
    let w = p95 - p05;
    let range = [(p05 - margin * w).min(0.0), (p95 + margin * w).max(0.0)];
    CoordinateBand { p05, p95, mean, sd, range }
}

/// The postural task `env_id` with `kwargs` over its defaults.
fn postural_task(env_id: &str, kwargs: &serde_json::Map<String, serde_json::Value>) -> Result<PosturalTask, CalibrateError> {
    let skill = PosturalSkill::from_id(env_id).ok_or_else(|| CalibrateError::NotPostural(env_id.into()))?;
    let mut all = (registry::spec(env_id)?.kwargs.defaults)();
    for (k, v) in kwargs {
        if !all.contains_key(k) {
            return Err(CalibrateError::Kwargs(format!("{env_id} takes no `{k}`")));
        }
        all.insert(k.clone(), v.clone());
    }
    let config: PosturalTaskConfig = serde_json::from_value(serde_json::Value::Object(all)).map_err(|e| CalibrateError::Kwargs(e.to_string()))?;
    Ok(PosturalTask::new(skill, config)?)
}

/// Runs the calibration (see the module documentation).
pub fn calibrate(o: &CalibrateOptions) -> Result<Calibration, CalibrateError> {
    if o.episodes == 0 || o.t_option == 0 {
        return Err(CalibrateError::Config(format!("episodes ({}) and t_option ({}) must be at least 1", o.episodes, o.t_option)));
    }
    if !(o.margin.is_finite() && o.margin >= 0.0) {
        return Err(CalibrateError::Config(format!("margin is {}; it must be a finite number >= 0", o.margin)));
    }
    let next = PosturalSkill::from_id(&o.next_env_id).ok_or_else(|| CalibrateError::NotPostural(o.next_env_id.clone()))?;
    let start = postures::load(next.postures().0).map_err(|e| CalibrateError::Posture(e.to_string()))?;
    let mut task = postural_task(&o.env_id, &o.env_kwargs)?;
    let mut policy = Skill::load_dir("skill", &o.checkpoint, None)?;
    policy.bind(&task)?;
    let mut obs = vec![0.0f32; task.observation_space().flat_dim()];
    let mut rng = Rng::new(o.seed);
    let mut kept: Vec<Vec<f64>> = Vec::new();
    for k in 0..o.episodes {
        task.reset(Some(o.seed + k as u64), &mut obs)?;
        let mut ended = false;
        for _ in 0..o.t_option {
            let action = policy.act(&obs, &mut rng, !o.stochastic)?;
            let owned: Vec<f32> = match action {
                devvfs_envs::Action::Continuous(a) => a.to_vec(),
                devvfs_envs::Action::Discrete(_) => return Err(CalibrateError::Config("a postural skill acts continuously".into())),
            };
            let step = task.step(devvfs_envs::Action::Continuous(&owned), &mut obs)?;
            if step.terminated {
                ended = true;
                break;
            }
        }
        if !ended {
            let h = task.postural_humanoid().humanoid();
            kept.push(offsets(h.qpos(), h.qvel(), &start.qpos, &start.qvel));
        }
    }
    if kept.is_empty() {
        return Err(CalibrateError::NoHandoff { episodes: o.episodes, t_option: o.t_option });
    }
    let bands = coordinate_names().into_iter().enumerate().map(|(i, name)| (name, band(&kept.iter().map(|v| v[i]).collect::<Vec<_>>(), o.margin))).collect();
    Ok(Calibration {
        env_id: o.env_id.clone(),
        next_env_id: o.next_env_id.clone(),
        checkpoint: o.checkpoint.clone(),
        t_option: o.t_option,
        episodes: o.episodes,
        ended_early: o.episodes - kept.len() as u32,
        margin: o.margin,
        seed: o.seed,
        bands,
    })
}

/// Writes the next task's kwargs to `kwargs_path` and the whole calibration beside it
/// (`<stem>.calibration.json`); returns that second path.
pub fn write(c: &Calibration, kwargs_path: &Path) -> Result<PathBuf, CalibrateError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CalibrateError::Io { path, source }
    };
    if let Some(d) = kwargs_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    std::fs::write(kwargs_path, pretty(&c.kwargs())).map_err(io(kwargs_path))?;
    let stem = kwargs_path.file_stem().unwrap_or_default().to_string_lossy();
    let details = kwargs_path.with_file_name(format!("{stem}.calibration.json"));
    std::fs::write(&details, pretty(c)).map_err(io(&details))?;
    Ok(details)
}

/// Pretty JSON with a final newline.
fn pretty(v: &impl Serialize) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|_| "null".into()) + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_band_covers_its_percentiles_widened_and_the_posture() {
        let v: Vec<f64> = (0..=100).map(|i| 1.0 + i as f64 / 100.0).collect();
        let b = band(&v, 0.5);
        assert!((b.p05 - 1.05).abs() < 1e-9 && (b.p95 - 1.95).abs() < 1e-9, "{b:?}");
        assert_eq!(b.range[0], 0.0, "stretched to contain the posture's 0");
        assert!((b.range[1] - 2.4).abs() < 1e-9, "{b:?}");
    }

    #[test]
    fn the_rotation_vector_of_a_turn_about_one_axis_is_that_turn() {
        let q = [1.0, 0.0, 0.0, 0.0];
        let a: f64 = 0.3;
        let turned = [(a / 2.0).cos(), 0.0, (a / 2.0).sin(), 0.0];
        let r = rotation_vector(&q, &turned);
        assert!((r[1] - a).abs() < 1e-12 && r[0].abs() < 1e-12 && r[2].abs() < 1e-12, "{r:?}");
    }
}
