//! Gymnasium 1.4.0's `Humanoid-v4` and `Humanoid-v5` (MuJoCo 3.17.0 through mujoco-rs): the
//! thesis's 3D walker, with read-only accessors for a renderer and for tasks that reuse its
//! reward terms, termination and initial states.
//!
//! # Fidelity
//!
//! The model is Gymnasium's own `humanoid.xml`, compiled in (`DEVVFS_HUMANOID_XML`, put in place
//! by scripts/setup.sh) and loaded from the string; libmujoco is the very binary Python's `mujoco`
//! uses. Every MuJoCo call is the one Gymnasium makes, in the same order, so the physics is bit
//! for bit Gymnasium's:
//! - `reset(seed)`: `mj_resetData`; `qpos = init_qpos + uniform(-s, s, nq)`, then
//!   `qvel = init_qvel + uniform(-s, s, nv)` from numpy's PCG64 stream ([`NumpyRng`]); set both;
//!   `mj_forward`. The observation is read after that (`cfrc_ext` is still zero then, as in Gymnasium).
//! - `step(a)`: the COM before (`xipos` as the last `mj_step` left it), `ctrl = a` (the float32
//!   action widened, **not clipped**: MuJoCo clamps `ctrl` to ctrlrange inside the physics, the
//!   control cost uses the unclipped values in `data.ctrl`), `mj_step` x `frame_skip` (5),
//!   `mj_rnePostConstraint`, the COM after.
//! - Sums follow numpy's order, so rewards are bit-identical too: `mass_center` is `einsum`'s
//!   sequential accumulation over bodies; `np.sum(np.square(..))` (control and contact costs) and
//!   `body_mass.sum()` are numpy's pairwise summation (8 accumulators). Rust never fuses a
//!   multiply-add, nor does numpy here.
//! - The integrator is RK4 (`humanoid.xml`), so `cinert`, `cvel`, `qfrc_actuator`, `xipos` after a
//!   step were computed inside `mj_step`, during RK4's stages, not at the new `qpos` (they differ
//!   from an `mj_forward` there by ~1e-5): that is what Gymnasium observes and what the next
//!   step's COM-before uses. [`Humanoid::state`] therefore carries those arrays
//!   too, so that `set_state` continues exactly (see [`Humanoid::state`] for the layout).
//! - `info()` keys are Gymnasium's; `distance_from_origin` is `sqrt(x*x + y*y)` (numpy's
//!   `norm` uses BLAS `ddot`, which may round the last bit differently); `tendon_length` and
//!   `tendon_velocity` (v5) are split as `tendon_length[0]`, `tendon_length[1]`.

use crate::rng::NumpyRng;
use devvfs_core::canvas::Canvas;
use crate::{begin_reset, check_action, check_obs_buffer, Action, Env, EnvError, SimState, Space, Step, TimeLimit};
use mujoco_rs::mujoco_c::mjtState;
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use serde::{Deserialize, Serialize};

/// Gymnasium's humanoid.xml, compiled in (scripts/setup.sh copies it from the installed package).
const HUMANOID_XML: &str = include_str!(env!("DEVVFS_HUMANOID_XML"));

/// `gym.make`'s `max_episode_steps` for both versions.
pub const MAX_EPISODE_STEPS: u64 = 1000;

/// The part of MuJoCo's state `state()` saves through `mj_getState`: time, qpos, qvel, act,
/// history, qacc_warmstart, ctrl, applied forces, eq_active, mocap, userdata, plugin state.
const MJ_STATE_SPEC: u32 = mjtState::mjSTATE_INTEGRATION as u32;

/// Which Gymnasium version to reproduce.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum HumanoidVersion {
    #[serde(rename = "v4", alias = "Humanoid-v4")]
    V4,
    #[default]
    #[serde(rename = "v5", alias = "Humanoid-v5")]
    V5,
}

impl HumanoidVersion {
    pub fn id(self) -> &'static str {
        match self {
            HumanoidVersion::V4 => "Humanoid-v4",
            HumanoidVersion::V5 => "Humanoid-v5",
        }
    }
}

/// The line of sight of [`Humanoid::render_view`]: `Side` from -y (x to the right, z up),
/// `Front` from +x facing the walker (its left, +y, to the right), `Top` from above (x right, y up).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    Side,
    Front,
    Top,
}

/// The constructor arguments of Gymnasium's `HumanoidEnv` (v4 and v5), with Gymnasium's names
/// and defaults, plus `version`. Deserializes from the JSON of `gym.make`'s kwargs; unknown names
/// are rejected. Fields marked "v5" do not exist in v4 and must keep their defaults there.
/// `xml_file`, `default_camera_config` and the rendering arguments are not supported.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HumanoidConfig {
    /// "v4" or "v5" (default).
    pub version: HumanoidVersion,
    /// v5: MuJoCo steps per env step (default 5; v4 fixes it at 5).
    pub frame_skip: u32,
    pub forward_reward_weight: f64,
    pub ctrl_cost_weight: f64,
    /// v5.
    pub contact_cost_weight: f64,
    /// v5: the contact cost is clipped to `[low, high]`; in JSON a bound may be `null`
    /// (unbounded on that side), default `[null, 10.0]`, Gymnasium's `(-inf, 10.0)`.
    #[serde(with = "bounds_json")]
    pub contact_cost_range: (f64, f64),
    pub healthy_reward: f64,
    pub terminate_when_unhealthy: bool,
    /// Healthy while `low < qpos[2] < high` (the torso's height).
    pub healthy_z_range: (f64, f64),
    pub reset_noise_scale: f64,
    pub exclude_current_positions_from_observation: bool,
    /// v5.
    pub include_cinert_in_observation: bool,
    /// v5.
    pub include_cvel_in_observation: bool,
    /// v5.
    pub include_qfrc_actuator_in_observation: bool,
    /// v5.
    pub include_cfrc_ext_in_observation: bool,
}

impl Default for HumanoidConfig {
    fn default() -> Self {
        HumanoidConfig {
            version: HumanoidVersion::V5,
            frame_skip: 5,
            forward_reward_weight: 1.25,
            ctrl_cost_weight: 0.1,
            contact_cost_weight: 5e-7,
            contact_cost_range: (f64::NEG_INFINITY, 10.0),
            healthy_reward: 5.0,
            terminate_when_unhealthy: true,
            healthy_z_range: (1.0, 2.0),
            reset_noise_scale: 1e-2,
            exclude_current_positions_from_observation: true,
            include_cinert_in_observation: true,
            include_cvel_in_observation: true,
            include_qfrc_actuator_in_observation: true,
            include_cfrc_ext_in_observation: true,
        }
    }
}

impl HumanoidConfig {
    /// Gymnasium's defaults for `Humanoid-v4`.
    pub fn v4() -> Self {
        HumanoidConfig { version: HumanoidVersion::V4, ..Default::default() }
    }

    /// Gymnasium's defaults for `Humanoid-v5`.
    pub fn v5() -> Self {
        HumanoidConfig::default()
    }

    /// Parses the JSON of `gym.make`'s kwargs (plus an optional `"version"`); missing fields keep
    /// Gymnasium's defaults. The result is validated.
    pub fn from_json(json: &str) -> Result<Self, EnvError> {
        let config: HumanoidConfig =
            serde_json::from_str(json).map_err(|e| EnvError::Config(format!("Humanoid config: {e}")))?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every field; the error names the field and its allowed range.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |field: &str, allowed: &str, value: String| {
            Err(EnvError::Config(format!("Humanoid config: {field} is {value}, allowed: {allowed}")))
        };
        if self.frame_skip < 1 {
            return bad("frame_skip", "an integer >= 1", self.frame_skip.to_string());
        }
        for (field, v) in
            [("forward_reward_weight", self.forward_reward_weight), ("healthy_reward", self.healthy_reward)]
        {
            if !v.is_finite() {
                return bad(field, "a finite number", v.to_string());
            }
        }
        for (field, v) in [
            ("ctrl_cost_weight", self.ctrl_cost_weight),
            ("contact_cost_weight", self.contact_cost_weight),
            ("reset_noise_scale", self.reset_noise_scale),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, "a finite number >= 0", v.to_string());
            }
        }
        let (lo, hi) = self.contact_cost_range;
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return bad(
                "contact_cost_range",
                "[low, high] with low <= high (either may be unbounded)",
                format!("[{lo}, {hi}]"),
            );
        }
        let (lo, hi) = self.healthy_z_range;
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return bad("healthy_z_range", "[low, high] with low < high", format!("[{lo}, {hi}]"));
        }
        if self.version == HumanoidVersion::V4 {
            let d = HumanoidConfig::default();
            let v5_only = [
                ("frame_skip", self.frame_skip != d.frame_skip),
                ("contact_cost_weight", self.contact_cost_weight != d.contact_cost_weight),
                ("contact_cost_range", self.contact_cost_range != d.contact_cost_range),
                ("include_cinert_in_observation", !self.include_cinert_in_observation),
                ("include_cvel_in_observation", !self.include_cvel_in_observation),
                ("include_qfrc_actuator_in_observation", !self.include_qfrc_actuator_in_observation),
                ("include_cfrc_ext_in_observation", !self.include_cfrc_ext_in_observation),
            ];
            if let Some((field, _)) = v5_only.iter().find(|(_, changed)| *changed) {
                return Err(EnvError::Config(format!(
                    "Humanoid config: {field} is a Humanoid-v5 argument; Humanoid-v4 takes only its default"
                )));
            }
        }
        Ok(())
    }
}

/// `(f64, f64)` bounds in JSON as `[low, high]`, `null` meaning unbounded on that side.
mod bounds_json {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &(f64, f64), s: S) -> Result<S::Ok, S::Error> {
        let f = |x: f64| if x.is_infinite() { None } else { Some(x) };
        [f(v.0), f(v.1)].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<(f64, f64), D::Error> {
        let [lo, hi] = <[Option<f64>; 2]>::deserialize(d)?;
        Ok((lo.unwrap_or(f64::NEG_INFINITY), hi.unwrap_or(f64::INFINITY)))
    }
}

/// The terms of one step's reward, as Gymnasium computes them (costs positive).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// COM velocity over the step, `(after - before) / dt`.
    pub x_velocity: f64,
    pub y_velocity: f64,
    /// `forward_reward_weight * x_velocity`.
    pub forward_reward: f64,
    /// v4: `float(healthy or terminate_when_unhealthy) * healthy_reward`;
    /// v5: `float(healthy) * healthy_reward`.
    pub healthy_reward: f64,
    /// `ctrl_cost_weight * sum(ctrl^2)`, of the unclipped action.
    pub ctrl_cost: f64,
    /// v5: `clip(contact_cost_weight * sum(cfrc_ext^2), contact_cost_range)`; v4: 0 (not in v4's reward).
    pub contact_cost: f64,
    /// v4: `(forward + healthy) - ctrl`; v5: `(forward + healthy) - (ctrl + contact)`.
    pub reward: f64,
}

/// What `info()` describes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Last {
    Nothing,
    Reset,
    Step { terms: RewardTerms, xy_after: [f64; 2] },
}

/// Gymnasium's `Humanoid-v4` / `Humanoid-v5` (unwrapped; [`make`] adds the 1000-step limit).
pub struct Humanoid {
    config: HumanoidConfig,
    physics_clock: crate::PhysicsClock,
    data: MjData<Box<MjModel>>,
    observation_space: Space,
    action_space: Space,
    rng: NumpyRng,
    init_qpos: Vec<f64>,
    init_qvel: Vec<f64>,
    body_mass: Vec<f64>,
    body_mass_sum: f64,
    dt: f64,
    ready: bool,
    last: Last,
    body_names: Vec<String>,
    geom_names: Vec<String>,
    geom_types: Vec<i32>,
    mj_state_len: usize,
}

/// `Humanoid-v4`/`-v5` as `gym.make` builds it: the environment under a 1000-step [`TimeLimit`].
pub fn make(config: HumanoidConfig) -> Result<TimeLimit<Humanoid>, EnvError> {
    Ok(TimeLimit::new(Humanoid::new(config)?, MAX_EPISODE_STEPS))
}

/// numpy's pairwise summation (`np.add.reduce` on float64) of `f(0) .. f(n-1)`.
fn pairwise_sum(n: usize, f: &impl Fn(usize) -> f64) -> f64 {
    fn block(start: usize, n: usize, f: &impl Fn(usize) -> f64) -> f64 {
        if n < 8 {
            let mut res = 0.0;
            for i in 0..n {
                res += f(start + i);
            }
            res
        } else if n <= 128 {
            let mut r = [0f64; 8];
            for (k, slot) in r.iter_mut().enumerate() {
                *slot = f(start + k);
            }
            let mut i = 8;
            while i < n - n % 8 {
                for (k, slot) in r.iter_mut().enumerate() {
                    *slot += f(start + i + k);
                }
                i += 8;
            }
            let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
            while i < n {
                res += f(start + i);
                i += 1;
            }
            res
        } else {
            let mut n2 = n / 2;
            n2 -= n2 % 8;
            block(start, n2, f) + block(start + n2, n - n2, f)
        }
    }
    // The reduction starts from add's identity: 0.0 + sum.
    0.0 + block(0, n, f)
}

/// `sum(x^2)` as `np.sum(np.square(x))` computes it.
/// The signed distance from `point` to the boundary of the convex hull of `points` (positive
/// inside; a hull of one point or of collinear points has no inside, so the distance is
/// negative); `None` for no points.
pub fn support_margin(point: [f64; 2], points: &[[f64; 2]]) -> Option<f64> {
    let hull = convex_hull(points);
    let (first, last) = (*hull.first()?, *hull.last()?);
    let dist = |p: [f64; 2]| ((point[0] - p[0]).powi(2) + (point[1] - p[1]).powi(2)).sqrt();
    if hull.len() == 1 {
        return Some(-dist(first));
    }
    let edges = hull.windows(2).map(|w| (w[0], w[1])).chain((hull.len() > 2).then_some((last, first)));
    let mut nearest = f64::INFINITY;
    let mut inside = hull.len() > 2;
    for (a, b) in edges {
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let (px, py) = (point[0] - a[0], point[1] - a[1]);
        let t = ((px * ex + py * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
        nearest = nearest.min(dist([a[0] + t * ex, a[1] + t * ey]));
        // Counter-clockwise hull: inside is to the left of every edge.
        inside &= ex * py - ey * px > 0.0;
    }
    Some(if inside { nearest } else { -nearest })
}

/// The convex hull of `points`, counter-clockwise, without collinear or repeated points
/// (Andrew's monotone chain).
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in [p.clone(), p.into_iter().rev().collect()] {
        let floor = hull.len();
        for q in pass {
            while hull.len() >= floor + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

fn sum_of_squares(x: &[f64]) -> f64 {
    pairwise_sum(x.len(), &|i| x[i] * x[i])
}

fn entropy_seed() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    if let Ok(t) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        h.write_u128(t.as_nanos());
    }
    h.finish()
}

impl Humanoid {
    pub fn new(config: HumanoidConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let model = MjModel::from_xml_string(HUMANOID_XML)
            .map_err(|e| EnvError::Config(format!("could not load humanoid.xml: {e}")))?;
        let data = MjData::try_new(Box::new(model))
            .map_err(|e| EnvError::Config(format!("could not allocate MuJoCo data: {e}")))?;
        let m = data.model();
        let nbody = m.nbody() as usize;
        let ngeom = m.ngeom() as usize;
        let name = |t: MjtObjBase, i: usize| m.id_to_name(t, i).unwrap_or("").to_string();
        let body_names = (0..nbody).map(|i| name(MjtObjBase::mjOBJ_BODY, i)).collect();
        let geom_names = (0..ngeom).map(|i| name(MjtObjBase::mjOBJ_GEOM, i)).collect();
        let geom_types = m.geom_type().iter().map(|&t| t as i32).collect();
        let body_mass = m.body_mass().to_vec();
        let body_mass_sum = pairwise_sum(body_mass.len(), &|i| body_mass[i]);
        // MujocoEnv.dt: model.opt.timestep * frame_skip.
        let dt = m.opt().timestep * config.frame_skip as f64;
        let (low, high): (Vec<f32>, Vec<f32>) =
            m.actuator_ctrlrange().iter().map(|r| (r[0] as f32, r[1] as f32)).unzip();
        let action_space = Space::Box { low, high };
        let mj_state_len = m.state_size(MJ_STATE_SPEC);
        let init_qpos = data.qpos().to_vec();
        let init_qvel = data.qvel().to_vec();
        let mut env = Humanoid {
            physics_clock: crate::PhysicsClock::default(),
            config,
            data,
            observation_space: Space::uniform_box(0, 0.0, 0.0),
            action_space,
            rng: NumpyRng::from_seed(entropy_seed()),
            init_qpos,
            init_qvel,
            body_mass,
            body_mass_sum,
            dt,
            ready: false,
            last: Last::Nothing,
            body_names,
            geom_names,
            geom_types,
            mj_state_len,
        };
        let dim = env.observation_dim();
        env.observation_space = Space::uniform_box(dim, f32::NEG_INFINITY, f32::INFINITY);
        Ok(env)
    }

    pub fn config(&self) -> &HumanoidConfig {
        &self.config
    }

    /// Seconds of simulated time per env step (`timestep * frame_skip`).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    fn observation_dim(&self) -> usize {
        let c = &self.config;
        let m = self.data.model();
        let (nq, nv, nbody) = (m.nq() as usize, m.nv() as usize, m.nbody() as usize);
        let skip = if c.exclude_current_positions_from_observation { 2 } else { 0 };
        match c.version {
            HumanoidVersion::V4 => nq - skip + nv + 10 * nbody + 6 * nbody + nv + 6 * nbody,
            HumanoidVersion::V5 => {
                nq - skip
                    + nv
                    + if c.include_cinert_in_observation { 10 * (nbody - 1) } else { 0 }
                    + if c.include_cvel_in_observation { 6 * (nbody - 1) } else { 0 }
                    + if c.include_qfrc_actuator_in_observation { nv - 6 } else { 0 }
                    + if c.include_cfrc_ext_in_observation { 6 * (nbody - 1) } else { 0 }
            }
        }
    }

    // ---- physics ------------------------------------------------------------------------------

    /// Exactly the physics of one env step with the current `ctrl`: `mj_step` x `frame_skip`,
    /// then `mj_rnePostConstraint` (Gymnasium's `_step_mujoco_simulation`). No observation,
    /// reward or bookkeeping; for the engine-alone benchmark.
    pub fn step_physics_only(&mut self) {
        let (data, frame_skip) = (&mut self.data, self.config.frame_skip);
        self.physics_clock.time(|| {
            for _ in 0..frame_skip {
                data.step();
            }
            data.rne_post_constraint();
        });
    }

    /// Writes `data.ctrl` as `step` does (the f32 values widened, not clipped), for
    /// [`Humanoid::step_physics_only`] and tasks that drive the physics themselves.
    pub fn set_ctrl(&mut self, ctrl: &[f32]) -> Result<(), EnvError> {
        check_action(&self.action_space, Action::Continuous(ctrl))?;
        for (c, &a) in self.data.ctrl_mut().iter_mut().zip(ctrl) {
            *c = a as f64;
        }
        Ok(())
    }

    /// Gymnasium's `reset` with `reset_model` replaced by `set_state(qpos, qvel)`: `mj_resetData`,
    /// the given joint state, `mj_forward`; no random draw. For tasks with their own initial
    /// states. Writes the observation.
    pub fn reset_to(&mut self, qpos: &[f64], qvel: &[f64], obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        let (nq, nv) = (self.init_qpos.len(), self.init_qvel.len());
        if qpos.len() != nq || qvel.len() != nv {
            return Err(EnvError::State(format!(
                "reset_to needs {nq} qpos and {nv} qvel values, got {} and {}",
                qpos.len(),
                qvel.len()
            )));
        }
        if let Some(i) = qpos.iter().chain(qvel).position(|v| !v.is_finite()) {
            return Err(EnvError::State(format!("reset_to: value {i} of qpos then qvel is not finite")));
        }
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.write_obs(obs);
        self.ready = true;
        self.last = Last::Reset;
        Ok(())
    }

    // ---- reward terms and termination (reusable by tasks) --------------------------------------

    /// Gymnasium's `mass_center`: the bodies' mass-weighted `xipos`, x and y.
    pub fn mass_center_xy(&self) -> [f64; 2] {
        let xipos = self.data.xipos();
        let mut num = [0f64; 3];
        for (m, p) in self.body_mass.iter().zip(xipos) {
            for j in 0..3 {
                num[j] += m * p[j];
            }
        }
        [num[0] / self.body_mass_sum, num[1] / self.body_mass_sum]
    }

    /// `healthy_z_range.0 < qpos[2] < healthy_z_range.1`.
    pub fn is_healthy(&self) -> bool {
        let z = self.torso_height();
        let (lo, hi) = self.config.healthy_z_range;
        lo < z && z < hi
    }

    /// Gymnasium's `terminated`: unhealthy and `terminate_when_unhealthy`.
    pub fn is_terminated(&self) -> bool {
        self.config.terminate_when_unhealthy && !self.is_healthy()
    }

    /// `ctrl_cost_weight * sum(ctrl^2)` of the current (unclipped) `data.ctrl`.
    pub fn control_cost(&self) -> f64 {
        self.config.ctrl_cost_weight * sum_of_squares(self.data.ctrl())
    }

    /// The energy of the current control, `sum(u_i^2)` over the (unclipped) `data.ctrl` (the
    /// thesis's energy expenditure per step, 7.1.4).
    pub fn energy(&self) -> f64 {
        sum_of_squares(self.data.ctrl())
    }

    /// Whether geom `g` (a MuJoCo geom id) is a plane (the floor).
    pub fn is_plane(&self, g: i32) -> bool {
        const PLANE: i32 = 0;
        usize::try_from(g).ok().and_then(|g| self.geom_types.get(g)) == Some(&PLANE)
    }

    /// The contacts of a body geom with a plane: (the body geom's id, the contact point's x, y).
    fn floor_contact_points(&self) -> impl Iterator<Item = (i32, [f64; 2])> + '_ {
        self.data.contact().iter().filter_map(|c| match (self.is_plane(c.geom[0]), self.is_plane(c.geom[1])) {
            (true, false) => Some((c.geom[1], [c.pos[0], c.pos[1]])),
            (false, true) => Some((c.geom[0], [c.pos[0], c.pos[1]])),
            _ => None,
        })
    }

    /// The ground contacts' points (x, y): every contact of a body geom with a plane.
    pub fn floor_contacts(&self) -> Vec<[f64; 2]> {
        self.floor_contact_points().map(|(_, p)| p).collect()
    }

    /// Whether the `left_foot` and the `right_foot` geom touch a plane (the gait's contacts,
    /// Table 7.3).
    pub fn foot_contacts(&self) -> [bool; 2] {
        let id = |name: &str| self.geom_names.iter().position(|n| n == name).map(|g| g as i32);
        let feet = [id("left_foot"), id("right_foot")];
        let mut touching = [false; 2];
        for (g, _) in self.floor_contact_points() {
            for (t, foot) in touching.iter_mut().zip(feet) {
                *t |= foot == Some(g);
            }
        }
        touching
    }

    /// The centre-of-mass stability margin (7.1.4): the signed distance (m) from the COM's
    /// ground projection to the nearest edge of the ground contacts' convex hull, positive
    /// inside ([`support_margin`]); `None` in the air.
    pub fn com_margin(&self) -> Option<f64> {
        support_margin(self.mass_center_xy(), &self.floor_contacts())
    }

    /// v5's contact cost of the current `cfrc_ext`: `clip(w * sum(cfrc_ext^2), range)`
    /// (computed for v4 too, with v5's default weight, though v4's reward leaves it out).
    pub fn contact_cost(&self) -> f64 {
        let cfrc = self.data.cfrc_ext();
        let sum = pairwise_sum(cfrc.len() * 6, &|i| {
            let v = cfrc[i / 6][i % 6];
            v * v
        });
        let cost = self.config.contact_cost_weight * sum;
        let (lo, hi) = self.config.contact_cost_range;
        // np.clip: NaN stays NaN.
        if cost < lo {
            lo
        } else if cost > hi {
            hi
        } else {
            cost
        }
    }

    /// The reward terms of a step whose COM moved from `xy_before` to `xy_after`, from the
    /// current data, as this version of Gymnasium computes them.
    pub fn reward_terms(&self, xy_before: [f64; 2], xy_after: [f64; 2]) -> RewardTerms {
        let c = &self.config;
        let x_velocity = (xy_after[0] - xy_before[0]) / self.dt;
        let y_velocity = (xy_after[1] - xy_before[1]) / self.dt;
        let forward_reward = c.forward_reward_weight * x_velocity;
        let ctrl_cost = self.control_cost();
        match c.version {
            HumanoidVersion::V4 => {
                let alive = (self.is_healthy() || c.terminate_when_unhealthy) as u8 as f64;
                let healthy_reward = alive * c.healthy_reward;
                let reward = (forward_reward + healthy_reward) - ctrl_cost;
                RewardTerms {
                    x_velocity,
                    y_velocity,
                    forward_reward,
                    healthy_reward,
                    ctrl_cost,
                    contact_cost: 0.0,
                    reward,
                }
            }
            HumanoidVersion::V5 => {
                let healthy_reward = self.is_healthy() as u8 as f64 * c.healthy_reward;
                let contact_cost = self.contact_cost();
                let reward = (forward_reward + healthy_reward) - (ctrl_cost + contact_cost);
                RewardTerms {
                    x_velocity,
                    y_velocity,
                    forward_reward,
                    healthy_reward,
                    ctrl_cost,
                    contact_cost,
                    reward,
                }
            }
        }
    }

    /// The terms of the last step's reward (`None` before the first step of an episode).
    pub fn last_terms(&self) -> Option<RewardTerms> {
        match self.last {
            Last::Step { terms, .. } => Some(terms),
            _ => None,
        }
    }

    // ---- read-only views for renderers and tasks -----------------------------------------------

    /// The MuJoCo model (read-only).
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The MuJoCo data (read-only).
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// The torso's height, `qpos[2]` (what the healthy range tests).
    pub fn torso_height(&self) -> f64 {
        self.data.qpos()[2]
    }

    /// Body names, index = MuJoCo body id (0 is "world").
    pub fn body_names(&self) -> &[String] {
        &self.body_names
    }

    pub fn body_id(&self, name: &str) -> Option<usize> {
        self.body_names.iter().position(|n| n == name)
    }

    /// World positions of the body frames (`xpos`).
    pub fn body_xpos(&self) -> &[[f64; 3]] {
        self.data.xpos()
    }

    /// World orientations of the body frames (`xquat`, w x y z).
    pub fn body_xquat(&self) -> &[[f64; 4]] {
        self.data.xquat()
    }

    /// Geom names, index = MuJoCo geom id.
    pub fn geom_names(&self) -> &[String] {
        &self.geom_names
    }

    /// `mjtGeom` codes: 0 plane, 2 sphere, 3 capsule, 4 ellipsoid, 5 cylinder, 6 box, 7 mesh.
    pub fn geom_types(&self) -> &[i32] {
        &self.geom_types
    }

    /// `geom_size` (type-specific: sphere radius; capsule radius, half-length; plane half-sizes).
    pub fn geom_sizes(&self) -> &[[f64; 3]] {
        self.data.model().geom_size()
    }

    pub fn geom_rgba(&self) -> &[[f32; 4]] {
        self.data.model().geom_rgba()
    }

    pub fn geom_body_ids(&self) -> &[i32] {
        self.data.model().geom_bodyid()
    }

    /// World positions of the geoms (`geom_xpos`).
    pub fn geom_xpos(&self) -> &[[f64; 3]] {
        self.data.geom_xpos()
    }

    /// World orientations of the geoms (`geom_xmat`, row-major 3x3).
    pub fn geom_xmat(&self) -> &[[f64; 9]] {
        self.data.geom_xmat()
    }

    // ---- pictures ------------------------------------------------------------------------------

    /// A `size` x `size` picture of the geoms projected along `view`'s line of sight (no
    /// perspective), following the torso, nearer geoms drawn later and lighter. Side and front
    /// views stand on a floor band with a tick every 0.5 m; the top view shows the floor plane
    /// with a 0.5 m grid. `View::Side` at 400 px is [`Env::render`]'s picture.
    pub fn render_view(&self, view: View, size: usize) -> Canvas {
        let side = size as f64;
        let px_per_m = 140.0 * side / 400.0;
        let floor_px = 60.0 * side / 400.0;
        // (image-right axis, image-up axis, toward-the-viewer axis and its sign)
        let (right, up, toward, toward_sign) = match view {
            View::Side => (0, 2, 1, -1.0),
            View::Front => (1, 2, 0, 1.0),
            View::Top => (0, 1, 2, 1.0),
        };
        let torso = self.data.xpos()[1];
        let (centre_right, centre_up) = (torso[right], torso[up]);
        // Side: shade by absolute y (the walker moves along x); the others relative to the torso.
        let toward_origin = if view == View::Side { 0.0 } else { torso[toward] };
        let to_px = |r: f64, u: f64| match view {
            View::Top => ((r - centre_right) * px_per_m + side / 2.0, side / 2.0 - (u - centre_up) * px_per_m),
            _ => ((r - centre_right) * px_per_m + side / 2.0, side - floor_px - u * px_per_m),
        };
        let mut c = Canvas::new(size, size, if view == View::Top { [150, 170, 150] } else { [222, 230, 240] });
        let first_tick = |centre: f64| ((centre - side / 2.0 / px_per_m) / 0.5).floor() as i64;
        let ticks = (side / px_per_m / 0.5) as i64 + 2;
        if view == View::Top {
            for k in first_tick(centre_right)..first_tick(centre_right) + ticks {
                let (x, _) = to_px(k as f64 * 0.5, centre_up);
                c.line((x, 0.0), (x, side), [175, 192, 175], 1.0);
            }
            for k in first_tick(centre_up)..first_tick(centre_up) + ticks {
                let (_, y) = to_px(centre_right, k as f64 * 0.5);
                c.line((0.0, y), (side, y), [175, 192, 175], 1.0);
            }
        } else {
            c.fill_polygon(&[(0.0, side - floor_px), (side, side - floor_px), (side, side), (0.0, side)], [90, 110, 90]);
            for k in first_tick(centre_right)..first_tick(centre_right) + ticks {
                let (x, y) = to_px(k as f64 * 0.5, 0.0);
                c.line((x, y), (x, y + 10.0 * side / 400.0), [200, 210, 200], 2.0);
            }
        }
        let (xpos, xmat, sizes) = (self.geom_xpos(), self.geom_xmat(), self.geom_sizes());
        let nearness = |g: usize| toward_sign * (xpos[g][toward] - toward_origin);
        let mut order: Vec<usize> = (0..self.geom_types.len()).filter(|&g| self.geom_types[g] != 0).collect();
        order.sort_by(|&a, &b| nearness(a).total_cmp(&nearness(b)));
        for g in order {
            let rgba = self.geom_rgba()[g];
            let shade = (1.0 + 0.6 * nearness(g)).clamp(0.55, 1.15);
            let color = [0, 1, 2].map(|i| ((rgba[i] as f64 * 255.0 * shade).clamp(0.0, 255.0)) as u8);
            let p = to_px(xpos[g][right], xpos[g][up]);
            let radius = sizes[g][0] * px_per_m;
            if self.geom_types[g] == 3 {
                // The capsule's axis is the geom frame's z (column 2 of the row-major xmat).
                let axis = [xmat[g][2], xmat[g][5], xmat[g][8]].map(|v| v * sizes[g][1]);
                let a = to_px(xpos[g][right] + axis[right], xpos[g][up] + axis[up]);
                let b = to_px(xpos[g][right] - axis[right], xpos[g][up] - axis[up]);
                c.capsule(a, b, radius, color);
            } else {
                let r = sizes[g].iter().fold(0.0f64, |m, &v| m.max(v)) * px_per_m;
                c.fill_circle(p, if self.geom_types[g] == 2 { radius } else { r }, color);
            }
        }
        c
    }

    // ---- observation and state -----------------------------------------------------------------

    fn write_obs(&self, obs: &mut [f32]) {
        let c = &self.config;
        let d = &self.data;
        let mut k = 0;
        let mut put = |values: &[f64]| {
            for (o, &v) in obs[k..k + values.len()].iter_mut().zip(values) {
                *o = v as f32;
            }
            k += values.len();
        };
        let skip = if c.exclude_current_positions_from_observation { 2 } else { 0 };
        put(&d.qpos()[skip..]);
        put(d.qvel());
        match c.version {
            HumanoidVersion::V4 => {
                put(d.cinert().as_flattened());
                put(d.cvel().as_flattened());
                put(d.qfrc_actuator());
                put(d.cfrc_ext().as_flattened());
            }
            HumanoidVersion::V5 => {
                if c.include_cinert_in_observation {
                    put(d.cinert()[1..].as_flattened());
                }
                if c.include_cvel_in_observation {
                    put(d.cvel()[1..].as_flattened());
                }
                if c.include_qfrc_actuator_in_observation {
                    put(&d.qfrc_actuator()[6..]);
                }
                if c.include_cfrc_ext_in_observation {
                    put(d.cfrc_ext()[1..].as_flattened());
                }
            }
        }
        debug_assert_eq!(k, obs.len());
    }

    /// Lengths of the derived arrays `state()` saves after MuJoCo's own state, in order.
    fn derived_lens(&self) -> [usize; 11] {
        let m = self.data.model();
        let (nbody, ngeom, nv, nten) =
            (m.nbody() as usize, m.ngeom() as usize, m.nv() as usize, m.ntendon() as usize);
        [
            3 * nbody,
            10 * nbody,
            6 * nbody,
            nv,
            6 * nbody,
            nten,
            nten,
            3 * nbody,
            4 * nbody,
            3 * ngeom,
            9 * ngeom,
        ]
    }

    fn state_len(&self) -> usize {
        2 + self.mj_state_len + self.derived_lens().iter().sum::<usize>() + 9
    }
}

const LAST_NOTHING: f64 = 0.0;
const LAST_RESET: f64 = 1.0;
const LAST_STEP: f64 = 2.0;

impl Env for Humanoid {
    fn physics_clock(&mut self) -> Option<&mut crate::PhysicsClock> {
        Some(&mut self.physics_clock)
    }

    fn id(&self) -> &str {
        self.config.version.id()
    }

    /// A side view (camera on -y looking along +y, following the torso): each geom projected
    /// onto the x-z plane, far ones drawn first and darker, over a floor with 0.5 m ticks.
    /// [`Humanoid::render_view`] draws the other views.
    fn render(&self) -> Option<Canvas> {
        Some(self.render_view(View::Side, 400))
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        self.data.reset();
        let s = self.config.reset_noise_scale;
        for (q, &q0) in self.data.qpos_mut().iter_mut().zip(&self.init_qpos) {
            *q = q0 + self.rng.uniform(-s, s);
        }
        for (v, &v0) in self.data.qvel_mut().iter_mut().zip(&self.init_qvel) {
            *v = v0 + self.rng.uniform(-s, s);
        }
        self.data.forward();
        self.write_obs(obs);
        self.ready = true;
        self.last = Last::Reset;
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        if !self.ready {
            return Err(EnvError::NotReset);
        }
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        let Action::Continuous(action) = action else {
            unreachable!("check_action accepts only continuous actions for a Box space")
        };
        let xy_before = self.mass_center_xy();
        for (c, &a) in self.data.ctrl_mut().iter_mut().zip(action) {
            *c = a as f64;
        }
        self.step_physics_only();
        let xy_after = self.mass_center_xy();
        let terms = self.reward_terms(xy_before, xy_after);
        self.write_obs(obs);
        self.last = Last::Step { terms, xy_after };
        Ok(Step { reward: terms.reward, terminated: self.is_terminated(), truncated: false })
    }

    fn info(&self) -> Vec<(&'static str, f64)> {
        let v4 = self.config.version == HumanoidVersion::V4;
        let q = self.data.qpos();
        let (tl, tv) = (self.data.ten_length(), self.data.ten_velocity());
        let norm = |x: f64, y: f64| (x * x + y * y).sqrt();
        match (self.last, v4) {
            (Last::Nothing, _) | (Last::Reset, true) => Vec::new(),
            (Last::Reset, false) => vec![
                ("x_position", q[0]),
                ("y_position", q[1]),
                ("tendon_length[0]", tl[0]),
                ("tendon_length[1]", tl[1]),
                ("tendon_velocity[0]", tv[0]),
                ("tendon_velocity[1]", tv[1]),
                ("distance_from_origin", norm(q[0], q[1])),
            ],
            (Last::Step { terms: t, xy_after }, true) => vec![
                ("reward_linvel", t.forward_reward),
                ("reward_quadctrl", -t.ctrl_cost),
                ("reward_alive", t.healthy_reward),
                ("x_position", xy_after[0]),
                ("y_position", xy_after[1]),
                ("distance_from_origin", norm(xy_after[0], xy_after[1])),
                ("x_velocity", t.x_velocity),
                ("y_velocity", t.y_velocity),
                ("forward_reward", t.forward_reward),
            ],
            (Last::Step { terms: t, .. }, false) => vec![
                ("x_position", q[0]),
                ("y_position", q[1]),
                ("tendon_length[0]", tl[0]),
                ("tendon_length[1]", tl[1]),
                ("tendon_velocity[0]", tv[0]),
                ("tendon_velocity[1]", tv[1]),
                ("distance_from_origin", norm(q[0], q[1])),
                ("x_velocity", t.x_velocity),
                ("y_velocity", t.y_velocity),
                ("reward_survive", t.healthy_reward),
                ("reward_forward", t.forward_reward),
                ("reward_ctrl", -t.ctrl_cost),
                ("reward_contact", -t.contact_cost),
            ],
        }
    }

    /// The full state. `data` is, in order:
    /// - `[0]` 1 if an episode is running (reset was called), else 0;
    /// - `[1]` what `info()` describes: 0 nothing, 1 a reset, 2 a step;
    /// - MuJoCo's `mj_getState(mjSTATE_INTEGRATION)`: time, qpos (24), qvel (23), act (0),
    ///   history (0), qacc_warmstart (23; PGS is warm-started, so needed for exact continuation),
    ///   ctrl (17), qfrc_applied (23), xfrc_applied (14x6), eq_active (0), mocap (0), userdata (0),
    ///   plugin state (0): 195 values for humanoid.xml;
    /// - the arrays the last `mj_step`/`mj_rnePostConstraint` left that the observation, the next
    ///   step's COM-before, `info()` and the accessors read (with RK4 they are not functions of
    ///   the state above): xipos (14x3), cinert (14x10), cvel (14x6), qfrc_actuator (23),
    ///   cfrc_ext (14x6), ten_length (2), ten_velocity (2), xpos (14x3), xquat (14x4),
    ///   geom_xpos (18x3), geom_xmat (18x9);
    /// - the last step's terms: x_velocity, y_velocity, forward_reward, healthy_reward, ctrl_cost,
    ///   contact_cost, reward, COM x and y after the step.
    ///
    /// The configuration is not part of the state: restore into an environment built with the same.
    fn state(&self) -> SimState {
        let mut data = Vec::with_capacity(self.state_len());
        data.push(self.ready as u8 as f64);
        let (kind, terms, xy) = match self.last {
            Last::Nothing => (LAST_NOTHING, RewardTerms::default(), [0.0; 2]),
            Last::Reset => (LAST_RESET, RewardTerms::default(), [0.0; 2]),
            Last::Step { terms, xy_after } => (LAST_STEP, terms, xy_after),
        };
        data.push(kind);
        let start = data.len();
        data.resize(start + self.mj_state_len, 0.0);
        self.data.read_state_into(MJ_STATE_SPEC, &mut data[start..]);
        let d = &self.data;
        data.extend_from_slice(d.xipos().as_flattened());
        data.extend_from_slice(d.cinert().as_flattened());
        data.extend_from_slice(d.cvel().as_flattened());
        data.extend_from_slice(d.qfrc_actuator());
        data.extend_from_slice(d.cfrc_ext().as_flattened());
        data.extend_from_slice(d.ten_length());
        data.extend_from_slice(d.ten_velocity());
        data.extend_from_slice(d.xpos().as_flattened());
        data.extend_from_slice(d.xquat().as_flattened());
        data.extend_from_slice(d.geom_xpos().as_flattened());
        data.extend_from_slice(d.geom_xmat().as_flattened());
        let t = terms;
        data.extend_from_slice(&[
            t.x_velocity,
            t.y_velocity,
            t.forward_reward,
            t.healthy_reward,
            t.ctrl_cost,
            t.contact_cost,
            t.reward,
            xy[0],
            xy[1],
        ]);
        debug_assert_eq!(data.len(), self.state_len());
        SimState { env_id: self.id().to_string(), data, rng: self.rng.state(), elapsed_steps: 0 }
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        if state.env_id != self.id() {
            return Err(EnvError::State(format!("a {} state given to {}", state.env_id, self.id())));
        }
        let s = &state.data;
        if s.len() != self.state_len() {
            return Err(EnvError::State(format!(
                "{} state has {} values, expected {}",
                self.id(),
                s.len(),
                self.state_len()
            )));
        }
        if let Some(i) = s.iter().position(|v| !v.is_finite()) {
            return Err(EnvError::State(format!("state value {i} is {}, not finite", s[i])));
        }
        let ready = match s[0] {
            0.0 => false,
            1.0 => true,
            v => return Err(EnvError::State(format!("state value 0 (episode running) is {v}, not 0 or 1"))),
        };
        if ![LAST_NOTHING, LAST_RESET, LAST_STEP].contains(&s[1]) {
            return Err(EnvError::State(format!("state value 1 (last event) is {}, not 0, 1 or 2", s[1])));
        }
        let mut at = 2;
        let mj = &s[at..at + self.mj_state_len];
        at += self.mj_state_len;
        self.data
            .set_state(mj, MJ_STATE_SPEC)
            .map_err(|e| EnvError::State(format!("MuJoCo rejected the state: {e}")))?;
        // Makes the rest of mjData consistent with the state (contacts, frames); then put back
        // exactly what the last step left in the arrays that are read.
        self.data.forward();
        self.data
            .set_state(mj, MJ_STATE_SPEC)
            .map_err(|e| EnvError::State(format!("MuJoCo rejected the state: {e}")))?;
        let lens = self.derived_lens();
        let mut take = |n: usize| {
            let slice = &s[at..at + n];
            at += n;
            slice
        };
        let parts: Vec<&[f64]> = lens.iter().map(|&n| take(n)).collect();
        let d = &mut self.data;
        d.xipos_mut().as_flattened_mut().copy_from_slice(parts[0]);
        d.cinert_mut().as_flattened_mut().copy_from_slice(parts[1]);
        d.cvel_mut().as_flattened_mut().copy_from_slice(parts[2]);
        d.qfrc_actuator_mut().copy_from_slice(parts[3]);
        d.cfrc_ext_mut().as_flattened_mut().copy_from_slice(parts[4]);
        d.ten_length_mut().copy_from_slice(parts[5]);
        d.ten_velocity_mut().copy_from_slice(parts[6]);
        d.xpos_mut().as_flattened_mut().copy_from_slice(parts[7]);
        d.xquat_mut().as_flattened_mut().copy_from_slice(parts[8]);
        d.geom_xpos_mut().as_flattened_mut().copy_from_slice(parts[9]);
        d.geom_xmat_mut().as_flattened_mut().copy_from_slice(parts[10]);
        let t = take(9);
        self.last = match s[1] {
            LAST_STEP => Last::Step {
                terms: RewardTerms {
                    x_velocity: t[0],
                    y_velocity: t[1],
                    forward_reward: t[2],
                    healthy_reward: t[3],
                    ctrl_cost: t[4],
                    contact_cost: t[5],
                    reward: t[6],
                },
                xy_after: [t[7], t[8]],
            },
            LAST_RESET => Last::Reset,
            _ => Last::Nothing,
        };
        self.rng = NumpyRng::from_state(state.rng);
        self.ready = ready;
        self.write_obs(obs);
        Ok(())
    }
}
