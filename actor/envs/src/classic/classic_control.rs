//! Gymnasium's CartPole-v1 and Pendulum-v1: the standard tasks the learning algorithms are
//! proven on before the thesis's. Same arithmetic, in the same order and precision, as
//! gymnasium/envs/classic_control (including numpy 2's float32 promotion in Pendulum's cost).

use crate::rng::NumpyRng;
use devvfs_core::canvas::Canvas;
use crate::{begin_reset, check_action, check_obs_buffer, state_values, Action, Env, EnvError, SimState, Space, Step, TimeLimit};

/// CartPole-v1 (Barto, Sutton & Anderson's cart-pole, Euler integration).
///
/// `SimState::data` layout: `[x, x_dot, theta, theta_dot, steps_beyond_terminated (-1 = none)]`.
pub struct CartPole {
    rng: NumpyRng,
    state: Option<[f64; 4]>,
    steps_beyond_terminated: Option<u64>,
    observation_space: Space,
    action_space: Space,
}

const CARTPOLE_GRAVITY: f64 = 9.8;
const CARTPOLE_MASS_CART: f64 = 1.0;
const CARTPOLE_MASS_POLE: f64 = 0.1;
const CARTPOLE_HALF_LENGTH: f64 = 0.5;
const CARTPOLE_FORCE: f64 = 10.0;
const CARTPOLE_TAU: f64 = 0.02;
const CARTPOLE_X_THRESHOLD: f64 = 2.4;

fn cartpole_theta_threshold() -> f64 {
    12.0 * 2.0 * std::f64::consts::PI / 360.0
}

impl CartPole {
    pub fn new() -> Self {
        let theta = cartpole_theta_threshold();
        let high = [(CARTPOLE_X_THRESHOLD * 2.0) as f32, f32::INFINITY, (theta * 2.0) as f32, f32::INFINITY];
        CartPole {
            rng: NumpyRng::from_seed(0),
            state: None,
            steps_beyond_terminated: None,
            observation_space: Space::Box { low: high.iter().map(|h| -h).collect(), high: high.to_vec() },
            action_space: Space::Discrete { n: 2 },
        }
    }

    /// gym.make("CartPole-v1"): truncated after 500 steps.
    pub fn make() -> TimeLimit<CartPole> {
        TimeLimit::new(CartPole::new(), 500)
    }

    fn write_obs(&self, obs: &mut [f32]) {
        if let Some(s) = self.state {
            for (o, v) in obs.iter_mut().zip(s) {
                *o = v as f32;
            }
        }
    }
}

impl Default for CartPole {
    fn default() -> Self {
        Self::new()
    }
}

impl Env for CartPole {
    fn id(&self) -> &str {
        "CartPole-v1"
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        let mut s = [0.0; 4];
        for v in &mut s {
            *v = self.rng.uniform(-0.05, 0.05);
        }
        self.state = Some(s);
        self.steps_beyond_terminated = None;
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        let [x, x_dot, theta, theta_dot] = self.state.ok_or(EnvError::NotReset)?;
        let force = if action == Action::Discrete(1) { CARTPOLE_FORCE } else { -CARTPOLE_FORCE };
        let total_mass = CARTPOLE_MASS_POLE + CARTPOLE_MASS_CART;
        let polemass_length = CARTPOLE_MASS_POLE * CARTPOLE_HALF_LENGTH;
        let (sintheta, costheta) = (theta.sin(), theta.cos());
        let temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass;
        let thetaacc = (CARTPOLE_GRAVITY * sintheta - costheta * temp)
            / (CARTPOLE_HALF_LENGTH * (4.0 / 3.0 - CARTPOLE_MASS_POLE * (costheta * costheta) / total_mass));
        let xacc = temp - polemass_length * thetaacc * costheta / total_mass;
        let s = [
            x + CARTPOLE_TAU * x_dot,
            x_dot + CARTPOLE_TAU * xacc,
            theta + CARTPOLE_TAU * theta_dot,
            theta_dot + CARTPOLE_TAU * thetaacc,
        ];
        self.state = Some(s);
        let threshold = cartpole_theta_threshold();
        let terminated = s[0] < -CARTPOLE_X_THRESHOLD
            || s[0] > CARTPOLE_X_THRESHOLD
            || s[2] < -threshold
            || s[2] > threshold;
        let reward = if !terminated {
            1.0
        } else if self.steps_beyond_terminated.is_none() {
            self.steps_beyond_terminated = Some(0);
            1.0
        } else {
            *self.steps_beyond_terminated.as_mut().unwrap() += 1;
            0.0
        };
        self.write_obs(obs);
        Ok(Step { reward, terminated, truncated: false })
    }

    /// Gymnasium's 600x400 picture: black cart on a track, brown pole, blue axle.
    fn render(&self) -> Option<Canvas> {
        let [x, _, theta, _] = self.state?;
        let (width, height) = (600.0, 400.0);
        let scale = width / (CARTPOLE_X_THRESHOLD * 2.0);
        let (pole_width, pole_len) = (10.0, scale * (2.0 * CARTPOLE_HALF_LENGTH));
        let (cart_w, cart_h) = (50.0, 30.0);
        let axle_offset = cart_h / 4.0;
        let cart_x = x * scale + width / 2.0;
        let cart_y = 100.0;
        // Gymnasium draws with y up and flips; we draw with y down directly.
        let flip = |(px, py): (f64, f64)| (px, height - py);
        let mut c = Canvas::new(width as usize, height as usize, [255, 255, 255]);
        c.line(flip((0.0, cart_y)), flip((width, cart_y)), [0, 0, 0], 1.0);
        let cart: Vec<_> = [(-cart_w / 2.0, -cart_h / 2.0), (-cart_w / 2.0, cart_h / 2.0), (cart_w / 2.0, cart_h / 2.0), (cart_w / 2.0, -cart_h / 2.0)]
            .iter()
            .map(|&(px, py)| flip((px + cart_x, py + cart_y)))
            .collect();
        c.fill_polygon(&cart, [0, 0, 0]);
        let (l, r, t, b) = (-pole_width / 2.0, pole_width / 2.0, pole_len - pole_width / 2.0, -pole_width / 2.0);
        let (sin, cos) = (-theta).sin_cos();
        let pole: Vec<_> = [(l, b), (l, t), (r, t), (r, b)]
            .iter()
            .map(|&(px, py)| flip((px * cos - py * sin + cart_x, px * sin + py * cos + cart_y + axle_offset)))
            .collect();
        c.fill_polygon(&pole, [202, 152, 101]);
        c.fill_circle(flip((cart_x, cart_y + axle_offset)), pole_width / 2.0, [129, 132, 203]);
        Some(c)
    }

    fn state(&self) -> SimState {
        let mut data = self.state.map(|s| s.to_vec()).unwrap_or_default();
        if self.state.is_some() {
            data.push(self.steps_beyond_terminated.map_or(-1.0, |n| n as f64));
        }
        SimState { env_id: self.id().into(), data, rng: self.rng.state(), elapsed_steps: 0 }
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        let d = state_values(state, self.id(), 5)?;
        self.state = Some([d[0], d[1], d[2], d[3]]);
        self.steps_beyond_terminated = (d[4] >= 0.0).then(|| d[4] as u64);
        self.rng = NumpyRng::from_state(state.rng);
        self.write_obs(obs);
        Ok(())
    }
}

/// Pendulum-v1 (swing-up of a frictionless pendulum, continuous torque).
///
/// `SimState::data` layout: `[theta, theta_dot]`.
pub struct Pendulum {
    rng: NumpyRng,
    state: Option<[f64; 2]>,
    g: f64,
    observation_space: Space,
    action_space: Space,
}

const PENDULUM_MAX_SPEED: f64 = 8.0;
const PENDULUM_MAX_TORQUE: f32 = 2.0;
const PENDULUM_DT: f64 = 0.05;

impl Pendulum {
    /// `g` is Gymnasium's gravity argument (default 10.0).
    pub fn new(g: f64) -> Result<Self, EnvError> {
        if !g.is_finite() {
            return Err(EnvError::Config(format!("pendulum g must be a finite number, got {g}")));
        }
        Ok(Pendulum {
            rng: NumpyRng::from_seed(0),
            state: None,
            g,
            observation_space: Space::Box { low: vec![-1.0, -1.0, -8.0], high: vec![1.0, 1.0, 8.0] },
            action_space: Space::uniform_box(1, -PENDULUM_MAX_TORQUE, PENDULUM_MAX_TORQUE),
        })
    }

    /// gym.make("Pendulum-v1"): truncated after 200 steps.
    pub fn make() -> TimeLimit<Pendulum> {
        TimeLimit::new(Pendulum::new(10.0).expect("default gravity is valid"), 200)
    }

    fn write_obs(&self, obs: &mut [f32]) {
        if let Some([theta, theta_dot]) = self.state {
            obs[0] = theta.cos() as f32;
            obs[1] = theta.sin() as f32;
            obs[2] = theta_dot as f32;
        }
    }
}

fn angle_normalize(x: f64) -> f64 {
    let pi = std::f64::consts::PI;
    // Python's % takes the sign of the divisor.
    (x + pi).rem_euclid(2.0 * pi) - pi
}

impl Env for Pendulum {
    fn id(&self) -> &str {
        "Pendulum-v1"
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        let pi = std::f64::consts::PI;
        let theta = self.rng.uniform(-pi, pi);
        let theta_dot = self.rng.uniform(-1.0, 1.0);
        self.state = Some([theta, theta_dot]);
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        let [th, thdot] = self.state.ok_or(EnvError::NotReset)?;
        let Action::Continuous(a) = action else { unreachable!("checked above") };
        // numpy 2 keeps the float32 action in float32 where it meets Python floats.
        let u: f32 = a[0].clamp(-PENDULUM_MAX_TORQUE, PENDULUM_MAX_TORQUE);
        let costs = angle_normalize(th).powi(2) + 0.1 * thdot.powi(2) + (0.001f32 * (u * u)) as f64;
        let torque_term = (3.0f32 * u) as f64;
        let newthdot = thdot + (3.0 * self.g / 2.0 * th.sin() + torque_term) * PENDULUM_DT;
        let newthdot = newthdot.clamp(-PENDULUM_MAX_SPEED, PENDULUM_MAX_SPEED);
        let newth = th + newthdot * PENDULUM_DT;
        self.state = Some([newth, newthdot]);
        self.write_obs(obs);
        Ok(Step { reward: -costs, terminated: false, truncated: false })
    }

    /// Gymnasium's 500x500 picture: a red rod swinging about a black axle.
    fn render(&self) -> Option<Canvas> {
        let [theta, _] = self.state?;
        let size = 500.0;
        let scale = size / 4.4;
        let centre = (size / 2.0, size / 2.0);
        let (rod_len, rod_width) = (scale, 0.2 * scale);
        // Gymnasium rotates by theta + pi/2 with y up: the rod points up at theta = 0.
        let angle = theta + std::f64::consts::FRAC_PI_2;
        let tip = (centre.0 + rod_len * angle.cos(), centre.1 - rod_len * angle.sin());
        let mut c = Canvas::new(size as usize, size as usize, [255, 255, 255]);
        c.capsule(centre, tip, rod_width / 2.0, [204, 77, 77]);
        c.fill_circle(centre, 0.05 * scale, [0, 0, 0]);
        Some(c)
    }

    fn state(&self) -> SimState {
        SimState {
            env_id: self.id().into(),
            data: self.state.map(|s| s.to_vec()).unwrap_or_default(),
            rng: self.rng.state(),
            elapsed_steps: 0,
        }
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        let d = state_values(state, self.id(), 2)?;
        self.state = Some([d[0], d[1]]);
        self.rng = NumpyRng::from_state(state.rng);
        self.write_obs(obs);
        Ok(())
    }
}
