//! Makes, checks and draws the Humanoid's developmental postures (configs/postures/NAME.json,
//! docs/img/postures/NAME.png). `generate` settles each hand-made design on the floor while the
//! motors hold its joint targets with a PD controller (plus, while it lands, a virtual PD on the
//! root orientation; for the stand, Newton steps that balance it on its feet), then checks it
//! stays put for 2 s without control and under that controller. `check` re-runs the checks on
//! the files and compares them with what the files say; `draw` redraws the pictures.
//!
//! usage: devvfs-postures generate [--out DIR] [--pictures DIR] [NAME ...]
//!        devvfs-postures check [--dir DIR]
//!        devvfs-postures draw [--dir DIR] [--pictures DIR]

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use devvfs_envs::humanoid::{Humanoid, HumanoidConfig};
use devvfs_envs::mujoco::postures::{
    self, check_rest, Design, GeneratorRecord, GeneratorSettings, HoldController, Posture, RestCheck, Support,
    FORMAT_VERSION, NAMES, NV, PICTURE_PANEL, REST_TOLERANCE,
};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

// ---- the designs -------------------------------------------------------------------------------

/// A hand-made posture: the root orientation and the joint targets the motors hold while it
/// settles. Angles in degrees; joints not named are 0. Signs (humanoid.xml's axes): `hip_y` < 0
/// swings the thigh forward (flexion), `knee` < 0 bends the knee (range -160..-2),
/// `abdomen_y` > 0 arches the trunk back (range -75..30), `hip_x` < 0 spreads the leg
/// sideways (abduction, range -25..5), `hip_z` turns the thigh about its own axis; the arm
/// angles were found by a search for the upper-arm and forearm directions each posture wants.
struct DesignSpec {
    name: &'static str,
    description: &'static str,
    /// Intrinsic x-y-z Euler angles (roll, pitch, yaw) of the root; pitch 90 = face down.
    root_euler_deg: [f64; 3],
    /// Trunk and leg joints.
    body: &'static [(&'static str, f64)],
    /// The right arm's shoulder1, shoulder2, elbow; the left arm mirrors it (shoulders negated,
    /// the same elbow), as the two arms' axes in humanoid.xml mirror each other.
    right_arm: [f64; 3],
    /// Newton steps balancing the root on two feet (only the stand needs them).
    balance_iterations: u32,
    /// Seconds held by the motors alone before the state is taken: long enough for the
    /// postures on three or more supports to settle, none for the balanced stand (which
    /// starts to tip, slowly, once the root PD is gone).
    motor_settle_s: f64,
}

impl DesignSpec {
    /// Every named joint angle (degrees): the body's, then both arms'.
    fn joints(&self) -> Vec<(&'static str, f64)> {
        let [s1, s2, elbow] = self.right_arm;
        let arms = [
            ("right_shoulder1", s1),
            ("right_shoulder2", s2),
            ("right_elbow", elbow),
            ("left_shoulder1", -s1),
            ("left_shoulder2", -s2),
            ("left_elbow", elbow),
        ];
        self.body.iter().copied().chain(arms).collect()
    }
}

/// Arms hanging at the sides, elbows bent a little (upright postures).
const ARMS_DOWN: [f64; 3] = [45.0, -30.0, -85.0];

const DESIGNS: [DesignSpec; 6] = [
    DesignSpec {
        name: "prone",
        description: "Lying face down on the floor, legs straight, arms stretched forward and out \
                      on the floor (where they come to rest without control).",
        root_euler_deg: [0.0, 90.0, 0.0],
        body: &[],
        // Upper arms out and a little forward, elbows bent so the forearms point forward.
        right_arm: [-80.0, -10.0, -65.0],
        balance_iterations: 0,
        motor_settle_s: 3.0,
    },
    DesignSpec {
        name: "pushup",
        description: "Head and upper torso lifted, propped on the forearms (upper arms about \
                      vertical under the shoulders, forearms forward on the floor); legs straight \
                      back on the feet, pelvis just clear of the floor.",
        root_euler_deg: [0.0, 50.0, 0.0],
        // The trunk arched back 25 deg and the hips extended 15 deg: legs flat, chest up.
        body: &[("abdomen_y", 25.0), ("right_hip_y", 15.0), ("left_hip_y", 15.0)],
        // Upper arms down to the floor, elbows bent ~90 deg, forearms forward.
        right_arm: [25.0, 20.0, -20.0],
        balance_iterations: 0,
        motor_settle_s: 3.0,
    },
    DesignSpec {
        name: "crawl",
        description: "On hands and knees: thighs about vertical under the hips, shins on the \
                      floor behind, arms nearly straight down to the hands, torso tilted 15 deg \
                      head-up from horizontal.",
        root_euler_deg: [0.0, 75.0, 0.0],
        body: &[
            // Thighs 72 deg forward of the trunk: about vertical, hips a little behind the knees
            // so the knees carry most of the weight; knees at 96 deg, so that the shins slope
            // down to the knees (the foot spheres are larger than the shins).
            ("right_hip_y", -72.0),
            ("left_hip_y", -72.0),
            ("right_knee", -96.0),
            ("left_knee", -96.0),
        ],
        // Arms down to the floor, elbows near their straightest (-90 is the limit).
        right_arm: [10.0, 35.0, -85.0],
        balance_iterations: 0,
        motor_settle_s: 3.0,
    },
    DesignSpec {
        name: "kneel",
        description: "Upright kneel on both knees: thighs and trunk about vertical (leaning back \
                      8 deg so the weight is over the shins), shins and feet on the floor behind, \
                      arms at the sides.",
        root_euler_deg: [0.0, -8.0, 0.0],
        body: &[
            ("abdomen_y", -5.0),
            ("right_hip_y", 3.0),
            ("left_hip_y", 3.0),
            // 100 deg knees: the shins lie on the floor (the foot spheres are larger than the shins).
            ("right_knee", -100.0),
            ("left_knee", -100.0),
        ],
        // Arms down (shoulder2 turned 10 deg further than ARMS_DOWN for the backward lean).
        right_arm: [45.0, -40.0, -85.0],
        balance_iterations: 0,
        motor_settle_s: 3.0,
    },
    DesignSpec {
        name: "lunge",
        description: "Half-kneel: right knee down with the right shin on the floor behind, left \
                      foot planted in front with the left thigh horizontal and the left shin \
                      vertical (both knees at about 90 deg), trunk upright, arms at the sides.",
        root_euler_deg: [0.0, 0.0, 0.0],
        body: &[
            // Front (left) leg: thigh forward to horizontal, knee 90 deg, foot out 15 deg.
            ("left_hip_y", -90.0),
            ("left_knee", -90.0),
            ("left_hip_x", -15.0),
            // Back (right) leg: thigh about vertical, shin on the floor, foot turned in
            // (hip_z -25) so the three supports make a wide triangle under the body.
            ("right_hip_y", -6.0),
            ("right_knee", -97.0),
            ("right_hip_x", 5.0),
            ("right_hip_z", -25.0),
        ],
        right_arm: ARMS_DOWN,
        balance_iterations: 0,
        motor_settle_s: 3.0,
    },
    DesignSpec {
        name: "stand",
        description: "Standing upright in a slight split stance, left foot forward (left thigh \
                      10 deg forward, right 6 deg back), knees almost straight, arms at the sides.",
        root_euler_deg: [0.0, 0.0, 0.0],
        body: &[("left_hip_y", -10.0), ("left_knee", -4.0), ("right_hip_y", 6.0), ("right_knee", -4.0)],
        right_arm: ARMS_DOWN,
        balance_iterations: 30,
        motor_settle_s: 0.0,
    },
];

/// The tool's settings (the same for every posture; the balance steps come from the design).
fn settings(design: &DesignSpec) -> GeneratorSettings {
    GeneratorSettings {
        pd_omega: 80.0,
        pd_damping_ratio: 1.0,
        landing_s: 2.0,
        balance_iterations: design.balance_iterations,
        motor_settle_s: design.motor_settle_s,
        passive_settle_s: 3.0,
    }
}

/// Simulated seconds of each evaluation in the balance search.
const BALANCE_EVAL_S: f64 = 3.0;
/// Finite-difference step (rad) and largest step (rad) of the balance search.
const BALANCE_FD: f64 = 1e-4;
const BALANCE_MAX_STEP: f64 = 0.05;
/// Fraction of the Newton step taken (the evaluations are not quite at rest, so full steps overshoot).
const BALANCE_RELAXATION: f64 = 0.5;
/// The balance search stops once the root PD's roll and pitch torques are below this (N m).
const BALANCE_TOL_NM: f64 = 1e-4;

// ---- quaternions (w, x, y, z) and the tangent space of qpos ------------------------------------

type Quat = [f64; 4];

fn quat_mul(a: Quat, b: Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn quat_conj(q: Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

/// The rotation by `|v|` radians about `v`.
fn quat_exp(v: [f64; 3]) -> Quat {
    let angle = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if angle < 1e-15 {
        return [1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]];
    }
    let s = (0.5 * angle).sin() / angle;
    [(0.5 * angle).cos(), v[0] * s, v[1] * s, v[2] * s]
}

/// The rotation vector of `q` (the inverse of [`quat_exp`], shortest way round).
fn quat_log(q: Quat) -> [f64; 3] {
    let q = if q[0] < 0.0 { q.map(|v| -v) } else { q };
    let s = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if s < 1e-15 {
        return [2.0 * q[1], 2.0 * q[2], 2.0 * q[3]];
    }
    let k = 2.0 * s.atan2(q[0]) / s;
    [q[1] * k, q[2] * k, q[3] * k]
}

fn quat_normalized(q: Quat) -> Quat {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// Intrinsic x-y-z Euler angles (degrees) as a quaternion.
fn euler_quat(deg: [f64; 3]) -> Quat {
    let axis = |i: usize| {
        let mut v = [0.0; 3];
        v[i] = deg[i].to_radians();
        quat_exp(v)
    };
    quat_mul(quat_mul(axis(0), axis(1)), axis(2))
}

fn root_quat(qpos: &[f64]) -> Quat {
    [qpos[3], qpos[4], qpos[5], qpos[6]]
}

// ---- the simulation the tool drives ------------------------------------------------------------

/// One actuator: its `ctrl` index, its joint's `qpos` and `qvel` indices, its gear.
#[derive(Clone, Copy)]
struct Motor {
    ctrl: usize,
    qpos: usize,
    dof: usize,
    gear: f64,
}

/// Gymnasium's humanoid.xml in the tool's own MuJoCo data, where it can also apply a virtual
/// torque on the root (`qfrc_applied`), with the PD gains of one design.
struct Sim {
    data: MjData<Box<MjModel>>,
    motors: Vec<Motor>,
    actuator_names: Vec<String>,
    /// Per velocity coordinate: PD stiffness and damping.
    kp: Vec<f64>,
    kd: Vec<f64>,
}

/// A saved simulation state (everything a continuation depends on here).
struct Saved {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    warmstart: Vec<f64>,
}

impl Sim {
    fn new(model: &MjModel, design_qpos: &[f64], settings: &GeneratorSettings) -> Result<Sim> {
        let mut data = MjData::try_new(Box::new(model.clone())).context("allocating MuJoCo data")?;
        let m = data.model();
        let nu = m.actuator_gear().len();
        let mut motors = Vec::with_capacity(nu);
        let mut actuator_names = Vec::with_capacity(nu);
        for a in 0..nu {
            let joint = m.actuator_trnid()[a][0] as usize;
            motors.push(Motor {
                ctrl: a,
                qpos: m.jnt_qposadr()[joint] as usize,
                dof: m.jnt_dofadr()[joint] as usize,
                gear: m.actuator_gear()[a][0],
            });
            actuator_names.push(m.id_to_name(MjtObjBase::mjOBJ_ACTUATOR, a).unwrap_or("").to_string());
        }
        data.qpos_mut().copy_from_slice(design_qpos);
        data.forward();
        let inertia = effective_inertia(&data)?;
        let w = settings.pd_omega;
        let kp = inertia.iter().map(|i| i * w * w).collect();
        let kd = inertia.iter().map(|i| 2.0 * settings.pd_damping_ratio * w * i).collect();
        Ok(Sim { data, motors, actuator_names, kp, kd })
    }

    fn save(&self) -> Saved {
        Saved {
            qpos: self.data.qpos().to_vec(),
            qvel: self.data.qvel().to_vec(),
            warmstart: self.data.qacc_warmstart().to_vec(),
        }
    }

    fn restore(&mut self, s: &Saved) {
        self.data.qpos_mut().copy_from_slice(&s.qpos);
        self.data.qvel_mut().copy_from_slice(&s.qvel);
        self.data.qacc_warmstart_mut().copy_from_slice(&s.warmstart);
    }

    /// Puts the root so that the lowest geom just touches the floor.
    fn place_on_floor(&mut self) {
        self.data.forward();
        let m = self.data.model();
        let (types, sizes) = (m.geom_type(), m.geom_size());
        let (xpos, xmat) = (self.data.geom_xpos(), self.data.geom_xmat());
        let mut lowest = f64::INFINITY;
        for g in 0..types.len() {
            let kind = types[g] as i32;
            if kind == 0 {
                continue; // the floor plane
            }
            let half_axis = if kind == 3 { xmat[g][8].abs() * sizes[g][1] } else { 0.0 };
            lowest = lowest.min(xpos[g][2] - half_axis - sizes[g][0]);
        }
        self.data.qpos_mut()[2] -= lowest;
        self.data.forward();
    }

    /// `seconds` of physics with the motors holding `targets` (a full qpos; its joints count)
    /// and, if `root` is given, a virtual PD holding the root orientation there. Returns the
    /// root PD's mean torque (local frame) over the last fifth of the run.
    fn run_held(&mut self, targets: &[f64], root: Option<Quat>, seconds: f64) -> [f64; 3] {
        let steps = (seconds / self.data.model().opt().timestep).round() as usize;
        let tail = (steps / 5).max(1);
        let mut torque_sum = [0.0; 3];
        for step in 0..steps {
            let (q, v) = (self.data.qpos().to_vec(), self.data.qvel().to_vec());
            let ctrl = self.data.ctrl_mut();
            for m in &self.motors {
                ctrl[m.ctrl] = (self.kp[m.dof] * (targets[m.qpos] - q[m.qpos]) - self.kd[m.dof] * v[m.dof]) / m.gear;
            }
            let mut torque = [0.0; 3];
            if let Some(r) = root {
                let error = quat_log(quat_mul(quat_conj(root_quat(&q)), r));
                for i in 0..3 {
                    torque[i] = self.kp[3 + i] * error[i] - self.kd[3 + i] * v[3 + i];
                }
            }
            let applied = self.data.qfrc_applied_mut();
            applied.fill(0.0);
            applied[3..6].copy_from_slice(&torque);
            self.data.step();
            if step >= steps - tail {
                for i in 0..3 {
                    torque_sum[i] += torque[i];
                }
            }
        }
        torque_sum.map(|t| t / tail as f64)
    }

    /// `seconds` of physics with no control and no virtual torque.
    fn run_passive(&mut self, seconds: f64) {
        self.data.ctrl_mut().fill(0.0);
        self.data.qfrc_applied_mut().fill(0.0);
        let steps = (seconds / self.data.model().opt().timestep).round() as usize;
        for _ in 0..steps {
            self.data.step();
        }
    }

    /// This simulation's motor PD as a stored controller holding the joints of `targets`, with
    /// the largest `|ctrl|` it commands at `qpos` and zero velocity (clamped to the range).
    fn hold_controller(&self, targets: &[f64], qpos: &[f64]) -> HoldController {
        let range = self.data.model().actuator_ctrlrange();
        let max_ctrl_at_rest = self
            .motors
            .iter()
            .map(|m| {
                let ctrl = self.kp[m.dof] * (targets[m.qpos] - qpos[m.qpos]) / m.gear;
                ctrl.clamp(range[m.ctrl][0], range[m.ctrl][1]).abs()
            })
            .fold(0.0, f64::max);
        HoldController {
            actuators: self.actuator_names.clone(),
            targets_rad: self.motors.iter().map(|m| targets[m.qpos]).collect(),
            kp: self.motors.iter().map(|m| self.kp[m.dof]).collect(),
            kd: self.motors.iter().map(|m| self.kd[m.dof]).collect(),
            max_ctrl_at_rest,
        }
    }
}

/// `1 / (M^-1)_ii` for each velocity coordinate: the inertia a torque on that coordinate alone
/// meets, the rest of the body (root included) free.
fn effective_inertia(data: &MjData<Box<MjModel>>) -> Result<Vec<f64>> {
    let n = data.qvel().len();
    let mut m = vec![0.0; n * n];
    data.full_m(&mut m).context("reading the mass matrix")?;
    // Gauss-Jordan inversion (M is symmetric positive definite, so no pivoting is needed).
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    for col in 0..n {
        let p = m[col * n + col];
        if !(p > 0.0) {
            bail!("the mass matrix is not positive definite");
        }
        for j in 0..n {
            m[col * n + j] /= p;
            inv[col * n + j] /= p;
        }
        for row in 0..n {
            if row != col {
                let f = m[row * n + col];
                if f != 0.0 {
                    for j in 0..n {
                        m[row * n + j] -= f * m[col * n + j];
                        inv[row * n + j] -= f * inv[col * n + j];
                    }
                }
            }
        }
    }
    Ok((0..n).map(|i| 1.0 / inv[i * n + i]).collect())
}

/// Solves the 2x2 system `a x = b`.
fn solve2(a: [[f64; 2]; 2], b: [f64; 2]) -> Option<[f64; 2]> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if det.abs() < 1e-300 {
        return None;
    }
    Some([(b[0] * a[1][1] - a[0][1] * b[1]) / det, (a[0][0] * b[1] - b[0] * a[1][0]) / det])
}

/// The design's qpos: root at the origin, the Euler angles, the named joints.
fn design_qpos(model: &MjModel, spec: &DesignSpec, base: &[f64]) -> Result<Vec<f64>> {
    let mut q = base.to_vec();
    q[0] = 0.0;
    q[1] = 0.0;
    q[3..7].copy_from_slice(&euler_quat(spec.root_euler_deg));
    for (joint, deg) in spec.joints() {
        let id = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, joint)
            .with_context(|| format!("{}: humanoid.xml has no joint {joint:?}", spec.name))?;
        q[model.jnt_qposadr()[id] as usize] = deg.to_radians();
    }
    Ok(q)
}

/// Makes one posture from its design (prints its progress).
fn generate(spec: &DesignSpec) -> Result<Posture> {
    let settings = settings(spec);
    let humanoid = Humanoid::new(HumanoidConfig::v4())?;
    let model = humanoid.model();
    let design = design_qpos(model, spec, humanoid.qpos())?;
    let mut sim = Sim::new(model, &design, &settings)?;
    sim.data.qpos_mut().copy_from_slice(&design);
    sim.place_on_floor();
    let mut root = root_quat(&design);

    let torque = sim.run_held(&design, Some(root), settings.landing_s);
    println!(
        "{}: landed, torso height {:.3} m, root PD torque [{:.3}, {:.3}, {:.3}] N m",
        spec.name,
        sim.data.qpos()[2],
        torque[0],
        torque[1],
        torque[2]
    );
    for iteration in 0..settings.balance_iterations {
        let start = sim.save();
        let roll_pitch_torque = |sim: &mut Sim, r: Quat| {
            sim.restore(&start);
            let t = sim.run_held(&design, Some(r), BALANCE_EVAL_S);
            [t[0], t[1]]
        };
        let t0 = roll_pitch_torque(&mut sim, root);
        println!("{}: balance step {iteration}: root roll/pitch torque [{:.5}, {:.5}] N m", spec.name, t0[0], t0[1]);
        if t0[0].abs().max(t0[1].abs()) < BALANCE_TOL_NM {
            sim.restore(&start);
            break;
        }
        let mut jacobian = [[0.0; 2]; 2];
        for k in 0..2 {
            let mut v = [0.0; 3];
            v[k] = BALANCE_FD;
            let t = roll_pitch_torque(&mut sim, quat_mul(root, quat_exp(v)));
            for i in 0..2 {
                jacobian[i][k] = (t[i] - t0[i]) / BALANCE_FD;
            }
        }
        sim.restore(&start);
        let Some(step) = solve2(jacobian, [-t0[0], -t0[1]]) else { break };
        let scale = BALANCE_RELAXATION * (BALANCE_MAX_STEP / step[0].abs().max(step[1].abs())).min(1.0);
        root = quat_normalized(quat_mul(root, quat_exp([step[0] * scale, step[1] * scale, 0.0])));
        sim.run_held(&design, Some(root), BALANCE_EVAL_S);
    }
    sim.run_held(&design, None, settings.motor_settle_s);
    let held_qpos = sim.data.qpos().to_vec();
    let zero_qvel = vec![0.0; NV];
    println!("{}: held by the motors, torso height {:.3} m", spec.name, held_qpos[2]);

    // Passive if, left alone a while, it comes to rest and then stays put without control.
    sim.restore(&Saved { qpos: held_qpos.clone(), qvel: zero_qvel.clone(), warmstart: vec![0.0; NV] });
    sim.run_passive(settings.passive_settle_s);
    let rested = sim.data.qpos().to_vec();
    let (support, mut qpos) = if check_rest(&rested, &zero_qvel, None, &REST_TOLERANCE)?.passed {
        (Support::Passive, rested)
    } else {
        (Support::Held, held_qpos.clone())
    };
    let quat = quat_normalized(root_quat(&qpos));
    qpos[3..7].copy_from_slice(&quat);
    // A held posture keeps the targets that hold it; a passive one is held where it lies.
    let hold = sim.hold_controller(if support == Support::Passive { &qpos } else { &design }, &qpos);
    println!("{}: {support:?}, largest |ctrl| holding it {:.3}", spec.name, hold.max_ctrl_at_rest);
    let rest_check = check_rest(&qpos, &zero_qvel, None, &REST_TOLERANCE)?;
    let held_check = check_rest(&qpos, &zero_qvel, Some(&hold), &REST_TOLERANCE)?;
    print_check(spec.name, "no control", &rest_check);
    print_check(spec.name, "held", &held_check);
    let joint_targets_deg: BTreeMap<String, f64> = spec.joints().into_iter().map(|(j, d)| (j.to_string(), d)).collect();
    Ok(Posture {
        name: spec.name.to_string(),
        description: spec.description.to_string(),
        support,
        qpos,
        qvel: zero_qvel,
        design: Design { root_euler_deg: spec.root_euler_deg, joint_targets_deg },
        hold,
        generator: GeneratorRecord { tool: "devvfs-postures".to_string(), version: FORMAT_VERSION, settings },
        rest_check,
        held_check,
    })
}

fn print_check(name: &str, what: &str, c: &RestCheck) {
    println!(
        "{name}: {what:>10}: root {:.5} m, joints {:.5} rad, torso height {:.5} m over {:.3} s; within tolerance {:.3} s: {}",
        c.max_root_displacement_m,
        c.max_joint_drift_rad,
        c.max_torso_height_change_m,
        c.steps as f64 * 0.003,
        c.within_tolerance_s,
        if c.passed { "stays put" } else { "MOVES" }
    );
}

// ---- pictures ----------------------------------------------------------------------------------

fn draw_all(postures: &[Posture], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for p in postures {
        let path = dir.join(format!("{}.png", p.name));
        p.picture(PICTURE_PANEL)?.save_png(&path).with_context(|| format!("writing {}", path.display()))?;
        println!("{}: picture {}", p.name, path.display());
    }
    Ok(())
}

// ---- command line ------------------------------------------------------------------------------

/// Makes, checks and draws the Humanoid's developmental postures.
#[derive(Parser)]
#[command(name = "devvfs-postures", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Settles each design, checks it and writes NAME.json and its picture
    Generate {
        /// Folder for the posture files (default: configs/postures, or $DEVVFS_POSTURES_DIR)
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Folder for the pictures (default: docs/img/postures)
        #[arg(long, value_name = "DIR")]
        pictures: Option<PathBuf>,
        /// The postures to make (default: all)
        #[arg(value_name = "NAME")]
        names: Vec<String>,
    },
    /// Re-runs both checks of every posture file and compares them with the file
    Check {
        #[arg(long, value_name = "DIR")]
        dir: Option<PathBuf>,
    },
    /// Redraws the pictures of the posture files
    Draw {
        #[arg(long, value_name = "DIR")]
        dir: Option<PathBuf>,
        #[arg(long, value_name = "DIR")]
        pictures: Option<PathBuf>,
    },
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Generate { out, pictures, names } => {
            let out = out.unwrap_or_else(postures::postures_dir);
            for name in &names {
                if !NAMES.contains(&name.as_str()) {
                    bail!("unknown posture {name:?}; known: {}", NAMES.join(", "));
                }
            }
            let mut made = Vec::new();
            for spec in DESIGNS.iter().filter(|d| names.is_empty() || names.iter().any(|n| n == d.name)) {
                let posture = generate(spec)?;
                let path = posture.save_to(&out)?;
                println!("{}: {:?}, written to {}", posture.name, posture.support, path.display());
                made.push(posture);
            }
            draw_all(&made, &pictures.unwrap_or_else(postures::pictures_dir))?;
            let moving: Vec<&str> = made.iter().filter(|p| !p.stays_put()).map(|p| p.name.as_str()).collect();
            if !moving.is_empty() {
                bail!("written, but these move in the check their support calls for: {}", moving.join(", "));
            }
            Ok(())
        }
        Command::Check { dir } => {
            let dir = dir.unwrap_or_else(postures::postures_dir);
            let mut failures = Vec::new();
            for posture in postures::all_from(&dir)? {
                let (rest, held) = posture.check()?;
                print_check(&posture.name, "no control", &rest);
                print_check(&posture.name, "held", &held);
                if rest != posture.rest_check || held != posture.held_check {
                    failures.push(format!("{}: the checks differ from the file's", posture.name));
                }
                if !posture.stays_put() {
                    failures.push(format!("{}: {:?} but its check moves", posture.name, posture.support));
                }
            }
            if !failures.is_empty() {
                bail!("{}", failures.join("; "));
            }
            println!("all {} postures reproduce their checks", NAMES.len());
            Ok(())
        }
        Command::Draw { dir, pictures } => {
            let postures = postures::all_from(&dir.unwrap_or_else(postures::postures_dir))?;
            draw_all(&postures, &pictures.unwrap_or_else(postures::pictures_dir))
        }
    }
}
