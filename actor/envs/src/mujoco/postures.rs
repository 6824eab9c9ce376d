//! The Humanoid's developmental postures (thesis 7.1: prone, pushup, crawl, kneel, lunge, stand)
//! as data: full MuJoCo states on the floor, made by the `devvfs-postures` tool and kept as JSON
//! in configs/postures/, for the postural skills' start and target states. Each file records
//! the design it came from, the tool settings, the PD controller that holds it and the two rest
//! checks (no control; that controller); docs/DECISIONS.md ("Humanoid postures") says why.
//!
//! Gymnasium's humanoid is nearly a rag doll without control (joint springs of 0-20 N m/rad,
//! no knee or elbow stiffness, sphere feet), so only lying prone rests passively; the others
//! are [`Support::Held`]: static on the floor while the Humanoid's own motors hold the joint
//! targets (within their control range), and they sag or fall within a fraction of a second
//! once the control stops. Each file records how long it stays within the tolerance without control.

use crate::humanoid::{Humanoid, HumanoidConfig, View};
use crate::rng::NumpyRng;
use crate::{Env, EnvError};
use devvfs_core::canvas::Canvas;
use mujoco_rs::prelude::MjtObjBase;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The postures, in developmental order.
pub const NAMES: [&str; 6] = ["prone", "pushup", "crawl", "kneel", "lunge", "stand"];

/// Lengths of humanoid.xml's `qpos` (root x, y, z, quaternion w, x, y, z, 17 hinges) and `qvel`.
pub const NQ: usize = 24;
pub const NV: usize = 23;

/// The hinges that count in a postural skill's joint error and goal vector: every joint but the
/// six arm joints (thesis 7.1.2: "excluding arms and root orientation joints").
pub const RELEVANT_JOINTS: [&str; 11] = [
    "abdomen_z",
    "abdomen_y",
    "abdomen_x",
    "right_hip_x",
    "right_hip_z",
    "right_hip_y",
    "right_knee",
    "left_hip_x",
    "left_hip_z",
    "left_hip_y",
    "left_knee",
];

/// The "twelve relevant joints" of the thesis's joint error (Tables 7.1, 7.2) as `qpos` indices:
/// the torso height `qpos[2]`, then the 11 [`RELEVANT_JOINTS`] (`qpos[7..18]`). This is
/// Gymnasium's observed `qpos[2:]` without the root quaternion and the arms.
pub const RELEVANT_QPOS: [usize; 12] = [2, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17];

/// Version of the posture file format and of the tool that writes it.
pub const FORMAT_VERSION: u32 = 1;

/// Side of each view in the committed pictures (px), and the gap between views.
pub const PICTURE_PANEL: usize = 280;
pub const PICTURE_GAP: usize = 6;

/// The environment variable that overrides [`postures_dir`].
pub const DIR_ENV: &str = "DEVVFS_POSTURES_DIR";

/// What keeps a posture still.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Support {
    /// At rest with no control at all (`ctrl = 0`): passes [`Posture::rest_check`].
    Passive,
    /// Still while the motors hold the joint targets ([`Posture::hold`]): passes
    /// [`Posture::held_check`]; without control it sags (see `rest_check.within_tolerance_s`).
    Held,
}

/// How far a posture may move over a check and still count as staying put.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestTolerance {
    /// Simulated seconds the check runs (rounded up to whole physics steps of 0.003 s).
    pub seconds: f64,
    /// Largest distance of the root (torso frame origin) from where it started.
    pub max_root_displacement_m: f64,
    /// Largest change of any of the 17 hinge angles.
    pub max_joint_drift_rad: f64,
    /// Largest change of the torso height `qpos[2]`.
    pub max_torso_height_change_m: f64,
}

/// The tolerance both checks use: 2 s, 1 cm, 2 degrees, 5 mm (docs/DECISIONS.md).
pub const REST_TOLERANCE: RestTolerance = RestTolerance {
    seconds: 2.0,
    max_root_displacement_m: 0.01,
    max_joint_drift_rad: 0.035,
    max_torso_height_change_m: 0.005,
};

/// What a check measured: the largest excursions over the whole run, and how long the state
/// stayed within the tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestCheck {
    pub tolerance: RestTolerance,
    /// Physics steps run (each 0.003 s).
    pub steps: u32,
    pub max_root_displacement_m: f64,
    pub max_joint_drift_rad: f64,
    pub max_torso_height_change_m: f64,
    /// Simulated time until the first step outside the tolerance (`steps * 0.003` if none).
    pub within_tolerance_s: f64,
    /// Every step within the tolerance.
    pub passed: bool,
}

/// A PD controller on the Humanoid's 17 motors that holds joint targets: per actuator,
/// `ctrl = (kp * (target - q) - kd * qdot) / gear`, written every physics step; MuJoCo clamps
/// `ctrl` to the motors' range `[-0.4, 0.4]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldController {
    /// Actuator names in humanoid.xml's order (the order of `ctrl`).
    pub actuators: Vec<String>,
    /// Joint targets (rad), one per actuator.
    pub targets_rad: Vec<f64>,
    /// Stiffness (N m/rad) and damping (N m s/rad), one per actuator.
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    /// The largest `|ctrl|` the controller commands at the stored state (zero velocity).
    pub max_ctrl_at_rest: f64,
}

/// The hand-made pose a posture was settled from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Design {
    /// Root orientation as extrinsic x-y-z Euler angles (roll, pitch, yaw) in degrees; pitch 90
    /// lies the torso face down with the head toward +x.
    pub root_euler_deg: [f64; 3],
    /// Joint angles in degrees (joints not named are 0).
    pub joint_targets_deg: BTreeMap<String, f64>,
}

/// The settings of the tool run that made a posture (see `devvfs-postures`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratorSettings {
    /// PD natural frequency (rad/s): `kp = I w^2`, `kd = 2 zeta w I`, `I` the joint's effective
    /// inertia `1 / (M^-1)_ii` at the design pose.
    pub pd_omega: f64,
    pub pd_damping_ratio: f64,
    /// Seconds held by the motors plus a virtual PD on the root orientation, which keeps the
    /// body from toppling while it lands on the floor.
    pub landing_s: f64,
    /// Newton steps on the root orientation target that make the virtual root PD's torque
    /// vanish (the body balanced on its own supports); 0 = none.
    pub balance_iterations: u32,
    /// Seconds held by the motors alone after the root PD is gone.
    pub motor_settle_s: f64,
    /// For a passive posture: seconds at rest with no control before the state is stored.
    pub passive_settle_s: f64,
}

/// Which tool made a posture, and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratorRecord {
    pub tool: String,
    pub version: u32,
    pub settings: GeneratorSettings,
}

/// One posture: a full MuJoCo state (zero velocity) of Gymnasium's humanoid.xml on the floor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Posture {
    pub name: String,
    pub description: String,
    pub support: Support,
    /// 24 values: root position (m), root quaternion (w, x, y, z), the 17 hinges (rad).
    pub qpos: Vec<f64>,
    /// 23 zeros.
    pub qvel: Vec<f64>,
    pub design: Design,
    pub hold: HoldController,
    pub generator: GeneratorRecord,
    /// [`check_rest`] with no control.
    pub rest_check: RestCheck,
    /// [`check_rest`] under [`Posture::hold`].
    pub held_check: RestCheck,
}

/// Why a posture could not be read, written or checked.
#[derive(Debug, thiserror::Error)]
pub enum PostureError {
    #[error("posture file {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("posture file {}: {message}", path.display())]
    Json { path: PathBuf, message: String },
    #[error("posture {name:?}: {reason}")]
    Invalid { name: String, reason: String },
    #[error(transparent)]
    Env(#[from] EnvError),
}

/// Uniform noise a task adds to a start posture: each relevant hinge angle gets
/// `uniform(-joint_angle_rad, joint_angle_rad)` and its velocity `uniform(-joint_velocity, ..)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostureNoise {
    pub joint_angle_rad: f64,
    pub joint_velocity: f64,
}

/// A postural skill's states by posture name: where it starts (plus noise) and what it reaches for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostureTransition {
    pub start: String,
    pub target: String,
    #[serde(default)]
    pub noise: PostureNoise,
}

impl PostureTransition {
    /// Loads the start and target postures from `dir`.
    pub fn resolve(&self, dir: &Path) -> Result<(Posture, Posture), PostureError> {
        Ok((load_from(dir, &self.start)?, load_from(dir, &self.target)?))
    }
}

/// The repository's root (this crate lives in actor/envs).
pub fn repository_root() -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    crate_dir.parent().and_then(Path::parent).unwrap_or(crate_dir).to_path_buf()
}

/// Where the posture files are: `$DEVVFS_POSTURES_DIR`, else the repository's configs/postures.
pub fn postures_dir() -> PathBuf {
    match std::env::var_os(DIR_ENV) {
        Some(dir) => PathBuf::from(dir),
        None => repository_root().join("configs/postures"),
    }
}

/// Where the posture pictures are kept: the repository's docs/img/postures.
pub fn pictures_dir() -> PathBuf {
    repository_root().join("docs/img/postures")
}

/// The posture `name` from [`postures_dir`].
pub fn load(name: &str) -> Result<Posture, PostureError> {
    load_from(&postures_dir(), name)
}

/// All [`NAMES`], in order, from [`postures_dir`].
pub fn all() -> Result<Vec<Posture>, PostureError> {
    all_from(&postures_dir())
}

/// All [`NAMES`], in order, from `dir`.
pub fn all_from(dir: &Path) -> Result<Vec<Posture>, PostureError> {
    NAMES.iter().map(|name| load_from(dir, name)).collect()
}

/// The file of posture `name` in `dir`: `dir/name.json`.
pub fn path_in(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}.json"))
}

/// Reads and validates `dir/name.json`; the name inside must match.
pub fn load_from(dir: &Path, name: &str) -> Result<Posture, PostureError> {
    let path = path_in(dir, name);
    let text = std::fs::read_to_string(&path).map_err(|source| PostureError::Io { path: path.clone(), source })?;
    let posture: Posture =
        serde_json::from_str(&text).map_err(|e| PostureError::Json { path: path.clone(), message: e.to_string() })?;
    if posture.name != name {
        return Err(PostureError::Invalid {
            name: name.to_string(),
            reason: format!("{} holds posture {:?}", path.display(), posture.name),
        });
    }
    posture.validate()?;
    Ok(posture)
}

impl Posture {
    /// Checks the shapes and values: 24 finite `qpos` with a unit root quaternion (within 1e-9),
    /// 23 finite `qvel`, and a controller of 17 finite entries with non-negative gains.
    pub fn validate(&self) -> Result<(), PostureError> {
        let bad = |reason: String| Err(PostureError::Invalid { name: self.name.clone(), reason });
        if self.qpos.len() != NQ || self.qvel.len() != NV {
            return bad(format!("qpos has {} values and qvel {}, expected {NQ} and {NV}", self.qpos.len(), self.qvel.len()));
        }
        if let Some(i) = self.qpos.iter().chain(&self.qvel).position(|v| !v.is_finite()) {
            return bad(format!("value {i} of qpos then qvel is not finite"));
        }
        let norm = self.qpos[3..7].iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-9 {
            return bad(format!("the root quaternion has norm {norm}, not 1"));
        }
        let h = &self.hold;
        let n = h.actuators.len();
        if n != 17 || h.targets_rad.len() != n || h.kp.len() != n || h.kd.len() != n {
            return bad("the hold controller needs 17 actuators, targets, kp and kd".to_string());
        }
        if h.targets_rad.iter().chain(&h.kp).chain(&h.kd).any(|v| !v.is_finite())
            || h.kp.iter().chain(&h.kd).any(|&v| v < 0.0)
        {
            return bad("the hold controller has a non-finite value or a negative gain".to_string());
        }
        Ok(())
    }

    /// Writes `dir/<name>.json` (pretty JSON, shortest round-trip numbers).
    pub fn save_to(&self, dir: &Path) -> Result<PathBuf, PostureError> {
        self.validate()?;
        let path = path_in(dir, &self.name);
        let io = |source| PostureError::Io { path: path.clone(), source };
        std::fs::create_dir_all(dir).map_err(io)?;
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| PostureError::Json { path: path.clone(), message: e.to_string() })?;
        std::fs::write(&path, text + "\n").map_err(io)?;
        Ok(path)
    }

    /// The torso height, `qpos[2]` (the thesis's z).
    pub fn torso_height(&self) -> f64 {
        self.qpos[2]
    }

    /// The goal vector of a skill that reaches for this posture: the [`RELEVANT_QPOS`] values.
    pub fn goal_vector(&self) -> [f64; 12] {
        RELEVANT_QPOS.map(|i| self.qpos[i])
    }

    /// Euclidean distance between `qpos`'s [`RELEVANT_QPOS`] values and this posture's.
    pub fn relevant_distance(&self, qpos: &[f64]) -> f64 {
        RELEVANT_QPOS.iter().map(|&i| (qpos[i] - self.qpos[i]).powi(2)).sum::<f64>().sqrt()
    }

    /// A start state drawn around this posture: the relevant hinges' angles and velocities
    /// perturbed by `noise` (angles first, then velocities, in [`RELEVANT_JOINTS`] order).
    pub fn perturbed_state(&self, noise: &PostureNoise, rng: &mut NumpyRng) -> (Vec<f64>, Vec<f64>) {
        let (mut qpos, mut qvel) = (self.qpos.clone(), self.qvel.clone());
        let hinges = &RELEVANT_QPOS[1..];
        for &i in hinges {
            qpos[i] += rng.uniform(-noise.joint_angle_rad, noise.joint_angle_rad);
        }
        // A hinge's velocity index is its position index less one (the quaternion has 4
        // coordinates but 3 velocities).
        for &i in hinges {
            qvel[i - 1] += rng.uniform(-noise.joint_velocity, noise.joint_velocity);
        }
        (qpos, qvel)
    }

    /// The state `alpha` of the way from this posture to `target` (0: this one, 1: the target):
    /// root position and hinges interpolated linearly, the root quaternion normalised-linearly
    /// (along the shorter arc), velocities zero. Named `self.name->target.name`.
    pub fn blended(&self, target: &Posture, alpha: f64) -> Posture {
        let mut qpos: Vec<f64> = self.qpos.iter().zip(&target.qpos).map(|(a, b)| a + alpha * (b - a)).collect();
        let dot: f64 = self.qpos[3..7].iter().zip(&target.qpos[3..7]).map(|(a, b)| a * b).sum();
        let sign = if dot < 0.0 { -1.0 } else { 1.0 };
        for i in 3..7 {
            qpos[i] = self.qpos[i] + alpha * (sign * target.qpos[i] - self.qpos[i]);
        }
        let norm = qpos[3..7].iter().map(|v| v * v).sum::<f64>().sqrt();
        qpos[3..7].iter_mut().for_each(|v| *v /= norm);
        Posture { name: format!("{}->{}", self.name, target.name), qpos, qvel: vec![0.0; self.qvel.len()], ..self.clone() }
    }

    /// The posture's picture: side, front and top views (each `panel` px square, 6 px apart)
    /// of the geom projection, [`Humanoid::render_view`].
    pub fn picture(&self, panel: usize) -> Result<Canvas, PostureError> {
        let mut humanoid = Humanoid::new(HumanoidConfig::v4())?;
        let mut obs = vec![0f32; humanoid.observation_space().flat_dim()];
        humanoid.reset_to(&self.qpos, &self.qvel, &mut obs)?;
        let views = [View::Side, View::Front, View::Top].map(|v| humanoid.render_view(v, panel));
        Ok(Canvas::filmstrip(&views, 3, PICTURE_GAP))
    }

    /// Whether the recorded check that the support calls for passed: `rest_check` for a
    /// passive posture, `held_check` for a held one.
    pub fn stays_put(&self) -> bool {
        match self.support {
            Support::Passive => self.rest_check.passed,
            Support::Held => self.held_check.passed,
        }
    }

    /// Runs both checks on the stored state now: (no control, under [`Posture::hold`]).
    pub fn check(&self) -> Result<(RestCheck, RestCheck), PostureError> {
        Ok((
            check_rest(&self.qpos, &self.qvel, None, &REST_TOLERANCE)?,
            check_rest(&self.qpos, &self.qvel, Some(&self.hold), &REST_TOLERANCE)?,
        ))
    }
}

/// One physics step per env step (`frame_skip` 1), so a controller can act every 0.003 s; the
/// physics of v4 and v5 is the same humanoid.xml.
fn single_step_humanoid() -> Result<Humanoid, EnvError> {
    Humanoid::new(HumanoidConfig { frame_skip: 1, ..HumanoidConfig::v5() })
}

/// For each named actuator: its `ctrl` index, its joint's `qpos` and `qvel` indices, its gear.
fn actuator_joints(humanoid: &Humanoid, names: &[String]) -> Result<Vec<(usize, usize, usize, f64)>, EnvError> {
    let m = humanoid.model();
    names
        .iter()
        .map(|name| {
            let a = m
                .name_to_id(MjtObjBase::mjOBJ_ACTUATOR, name)
                .ok_or_else(|| EnvError::Config(format!("humanoid.xml has no actuator {name:?}")))?;
            let joint = m.actuator_trnid()[a][0] as usize;
            Ok((a, m.jnt_qposadr()[joint] as usize, m.jnt_dofadr()[joint] as usize, m.actuator_gear()[a][0]))
        })
        .collect()
}

/// Steps the humanoid from `(qpos, qvel)` for `tolerance.seconds`, with `ctrl = 0` or under
/// `control`, and measures how far it moves. Deterministic: the same input gives the same figures.
pub fn check_rest(
    qpos: &[f64],
    qvel: &[f64],
    control: Option<&HoldController>,
    tolerance: &RestTolerance,
) -> Result<RestCheck, PostureError> {
    let mut humanoid = single_step_humanoid()?;
    let mut obs = vec![0f32; humanoid.observation_space().flat_dim()];
    humanoid.reset_to(qpos, qvel, &mut obs)?;
    let joints = match control {
        Some(c) => actuator_joints(&humanoid, &c.actuators)?,
        None => Vec::new(),
    };
    let dt = humanoid.dt();
    let steps = (tolerance.seconds / dt - 1e-9).ceil().max(0.0) as u32;
    let mut ctrl = vec![0f32; humanoid.action_space().flat_dim()];
    let mut check = RestCheck {
        tolerance: *tolerance,
        steps,
        max_root_displacement_m: 0.0,
        max_joint_drift_rad: 0.0,
        max_torso_height_change_m: 0.0,
        within_tolerance_s: steps as f64 * dt,
        passed: true,
    };
    for step in 0..steps {
        if let Some(c) = control {
            let (q, v) = (humanoid.qpos(), humanoid.qvel());
            for (k, &(a, qa, da, gear)) in joints.iter().enumerate() {
                ctrl[a] = ((c.kp[k] * (c.targets_rad[k] - q[qa]) - c.kd[k] * v[da]) / gear) as f32;
            }
        }
        humanoid.set_ctrl(&ctrl)?;
        humanoid.step_physics_only();
        let q = humanoid.qpos();
        let root = ((0..3).map(|i| (q[i] - qpos[i]).powi(2)).sum::<f64>()).sqrt();
        let joint = (7..NQ).map(|i| (q[i] - qpos[i]).abs()).fold(0.0, f64::max);
        let height = (q[2] - qpos[2]).abs();
        check.max_root_displacement_m = check.max_root_displacement_m.max(root);
        check.max_joint_drift_rad = check.max_joint_drift_rad.max(joint);
        check.max_torso_height_change_m = check.max_torso_height_change_m.max(height);
        let within = root <= tolerance.max_root_displacement_m
            && joint <= tolerance.max_joint_drift_rad
            && height <= tolerance.max_torso_height_change_m;
        if !within && check.passed {
            check.passed = false;
            check.within_tolerance_s = step as f64 * dt;
        }
    }
    Ok(check)
}
