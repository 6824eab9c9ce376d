//! Gymnasium's MountainCar-v0 (Moore's under-powered car in a valley, discrete push left / none /
//! right): the same float64 arithmetic, in the same order, as
//! gymnasium/envs/classic_control/mountain_car.py.

use serde::{Deserialize, Serialize};

use crate::rng::NumpyRng;
use crate::{begin_reset, check_action, check_obs_buffer, state_values, Action, Env, EnvError, SimState, Space, Step};
use devvfs_core::canvas::Canvas;

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.5;
const FORCE: f64 = 0.001;
const GRAVITY: f64 = 0.0025;

/// `gym.make("MountainCar-v0", ...)`'s keyword arguments.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MountainCarConfig {
    /// The episode ends once the car is at the flag with at least this velocity.
    pub goal_velocity: f64,
}

impl Default for MountainCarConfig {
    fn default() -> Self {
        MountainCarConfig { goal_velocity: 0.0 }
    }
}

impl MountainCarConfig {
    pub fn validate(&self) -> Result<(), EnvError> {
        if !self.goal_velocity.is_finite() {
            return Err(EnvError::Config(format!("goal_velocity is {}; it must be a finite number", self.goal_velocity)));
        }
        Ok(())
    }
}

/// MountainCar-v0. `SimState::data` layout: `[position, velocity]`.
pub struct MountainCar {
    config: MountainCarConfig,
    rng: NumpyRng,
    state: Option<[f64; 2]>,
    observation_space: Space,
    action_space: Space,
}

impl MountainCar {
    pub fn new(config: MountainCarConfig) -> Result<Self, EnvError> {
        config.validate()?;
        Ok(MountainCar {
            config,
            rng: NumpyRng::from_seed(0),
            state: None,
            observation_space: Space::Box { low: vec![MIN_POSITION as f32, -MAX_SPEED as f32], high: vec![MAX_POSITION as f32, MAX_SPEED as f32] },
            action_space: Space::Discrete { n: 3 },
        })
    }

    fn write_obs(&self, obs: &mut [f32]) {
        if let Some([position, velocity]) = self.state {
            obs[0] = position as f32;
            obs[1] = velocity as f32;
        }
    }
}

/// The valley's height at `x` (Gymnasium's `_height`).
fn height(x: f64) -> f64 {
    (3.0 * x).sin() * 0.45 + 0.55
}

impl Env for MountainCar {
    fn id(&self) -> &str {
        "MountainCar-v0"
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        self.state = Some([self.rng.uniform(-0.6, -0.4), 0.0]);
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        let [position, velocity] = self.state.ok_or(EnvError::NotReset)?;
        let Action::Discrete(a) = action else { unreachable!("checked above") };
        let velocity = (velocity + ((a as f64 - 1.0) * FORCE + (3.0 * position).cos() * -GRAVITY)).clamp(-MAX_SPEED, MAX_SPEED);
        let position = (position + velocity).clamp(MIN_POSITION, MAX_POSITION);
        let velocity = if position == MIN_POSITION && velocity < 0.0 { 0.0 } else { velocity };
        let terminated = position >= GOAL_POSITION && velocity >= self.config.goal_velocity;
        self.state = Some([position, velocity]);
        self.write_obs(obs);
        Ok(Step { reward: -1.0, terminated, truncated: false })
    }

    /// Gymnasium's 600x400 picture: the valley's curve, a black car with grey wheels tilted
    /// with the slope, the yellow flag at the goal.
    fn render(&self) -> Option<Canvas> {
        let [pos, _] = self.state?;
        let (width, height_px) = (600.0, 400.0);
        let scale = width / (MAX_POSITION - MIN_POSITION);
        let (car_width, car_height, clearance) = (40.0, 20.0, 10.0);
        // Gymnasium draws with y up and flips; we draw with y down directly.
        let flip = |(px, py): (f64, f64)| (px, height_px - py);
        let mut c = Canvas::new(width as usize, height_px as usize, [255, 255, 255]);
        let track: Vec<(f64, f64)> = (0..100)
            .map(|i| MIN_POSITION + (MAX_POSITION - MIN_POSITION) * i as f64 / 99.0)
            .map(|x| flip(((x - MIN_POSITION) * scale, height(x) * scale)))
            .collect();
        for pair in track.windows(2) {
            c.line(pair[0], pair[1], [0, 0, 0], 1.0);
        }
        let (sin, cos) = (3.0 * pos).cos().sin_cos();
        let on_car = |(px, py): (f64, f64)| (px * cos - py * sin + (pos - MIN_POSITION) * scale, px * sin + py * cos + clearance + height(pos) * scale);
        let (l, r, t, b) = (-car_width / 2.0, car_width / 2.0, car_height, 0.0);
        let body: Vec<_> = [(l, b), (l, t), (r, t), (r, b)].into_iter().map(|p| flip(on_car(p))).collect();
        c.fill_polygon(&body, [0, 0, 0]);
        for wheel in [(car_width / 4.0, 0.0), (-car_width / 4.0, 0.0)] {
            let (wx, wy) = on_car(wheel);
            c.fill_circle(flip((wx.trunc(), wy.trunc())), (car_height / 2.5).trunc(), [128, 128, 128]);
        }
        let flag_x = ((GOAL_POSITION - MIN_POSITION) * scale).trunc();
        let flag_y1 = (height(GOAL_POSITION) * scale).trunc();
        let flag_y2 = flag_y1 + 50.0;
        c.line(flip((flag_x, flag_y1)), flip((flag_x, flag_y2)), [0, 0, 0], 1.0);
        c.fill_polygon(&[flip((flag_x, flag_y2)), flip((flag_x, flag_y2 - 10.0)), flip((flag_x + 25.0, flag_y2 - 5.0))], [204, 204, 0]);
        Some(c)
    }

    fn state(&self) -> SimState {
        SimState { env_id: self.id().into(), data: self.state.map(|s| s.to_vec()).unwrap_or_default(), rng: self.rng.state(), elapsed_steps: 0 }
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
