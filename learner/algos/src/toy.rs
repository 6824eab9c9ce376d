//! Small deterministic toy environments for the learner's own proofs (HIRO-PPO's goal
//! reaching, RND's novelty): a kinematic 2-D point mass with Gymnasium semantics and HIRO-PPO's
//! config for it; and for the
//! VFS selectors' skill ordering, a 1-D corridor with a waypoint, a goal and a pit.

use devvfs_envs::rng::NumpyRng;
use devvfs_envs::{begin_reset, check_action, check_obs_buffer, Action, Env, EnvError, SimState, Space, Step, TimeLimit};

/// A point in the square [-1, 1]^2 that moves by `speed * clip(action, -1, 1)` per step
/// (clamped to the square). Observation: its position (x, y). Reward: minus the distance to
/// `target`; the episode never terminates (wrap it in a [`TimeLimit`], see
/// [`PointMass::make`]). `reset` draws the start uniformly from [-start, start]^2.
pub struct PointMass {
    rng: NumpyRng,
    pos: Option<[f64; 2]>,
    /// Per-step displacement at full action.
    pub speed: f64,
    /// Half-width of the square the start is drawn from.
    pub start: f64,
    /// Where the extrinsic reward points.
    pub target: [f64; 2],
    observation_space: Space,
    action_space: Space,
}

impl PointMass {
    pub const ID: &'static str = "PointMass2D-v0";

    pub fn new(speed: f64, start: f64, target: [f64; 2]) -> Result<Self, EnvError> {
        if !(speed.is_finite() && speed > 0.0 && speed <= 2.0) {
            return Err(EnvError::Config(format!("point-mass speed must be in (0, 2], got {speed}")));
        }
        if !(start.is_finite() && (0.0..=1.0).contains(&start)) {
            return Err(EnvError::Config(format!("point-mass start half-width must be in [0, 1], got {start}")));
        }
        if target.iter().any(|t| !t.is_finite()) {
            return Err(EnvError::Config("point-mass target must be finite".into()));
        }
        Ok(PointMass {
            rng: NumpyRng::from_seed(0),
            pos: None,
            speed,
            start,
            target,
            observation_space: Space::uniform_box(2, -1.0, 1.0),
            action_space: Space::uniform_box(2, -1.0, 1.0),
        })
    }

    /// Speed 0.1, starts in [-0.5, 0.5]^2, target (0.7, 0.7), 50 steps per episode.
    pub fn make() -> TimeLimit<PointMass> {
        TimeLimit::new(PointMass::new(0.1, 0.5, [0.7, 0.7]).expect("default point mass is valid"), 50)
    }

    fn write_obs(&self, obs: &mut [f32]) {
        if let Some([x, y]) = self.pos {
            obs[0] = x as f32;
            obs[1] = y as f32;
        }
    }
}

impl Env for PointMass {
    fn id(&self) -> &str {
        Self::ID
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        let x = self.rng.uniform(-self.start, self.start);
        let y = self.rng.uniform(-self.start, self.start);
        self.pos = Some([x, y]);
        self.write_obs(obs);
        Ok(())
    }
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        let [mut x, mut y] = self.pos.ok_or(EnvError::NotReset)?;
        let Action::Continuous(a) = action else {
            return Err(EnvError::ActionKind { expected: "continuous", got: "discrete" });
        };
        x = (x + self.speed * (a[0] as f64).clamp(-1.0, 1.0)).clamp(-1.0, 1.0);
        y = (y + self.speed * (a[1] as f64).clamp(-1.0, 1.0)).clamp(-1.0, 1.0);
        self.pos = Some([x, y]);
        self.write_obs(obs);
        let reward = -((x - self.target[0]).powi(2) + (y - self.target[1]).powi(2)).sqrt();
        Ok(Step { reward, terminated: false, truncated: false })
    }
    fn state(&self) -> SimState {
        SimState { env_id: Self::ID.into(), data: self.pos.map(|p| p.to_vec()).unwrap_or_default(), rng: self.rng.state(), elapsed_steps: 0 }
    }
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        if state.env_id != Self::ID || state.data.len() != 2 || state.data.iter().any(|v| !v.is_finite() || v.abs() > 1.0) {
            return Err(EnvError::State(format!("expected a {} state of 2 values in [-1, 1], got {} with {:?}", Self::ID, state.env_id, state.data)));
        }
        self.pos = Some([state.data[0], state.data[1]]);
        self.rng = NumpyRng::from_state(state.rng);
        self.write_obs(obs);
        Ok(())
    }
}

/// HIRO-PPO's config for the point mass (tests/hiro.rs, tests/hiro_discrete.rs): Table C.6's
/// shape (low [32, 32], high [16, 16], tanh, entropy 1e-4 low) scaled to the toy: C = 10 steps
/// (a goal within ±0.5 per axis takes at most 5 steps at speed 0.1), a rollout of 256 steps
/// per environment, discounts for a 10-step horizon.
pub fn point_mass_hiro_config() -> crate::HiroConfig {
    use crate::{NetworkConfig, PpoConfig};
    use devvfs_nets::{Activation, GoalConfig};
    let net = |hidden: &[usize], goal| NetworkConfig { hidden: hidden.to_vec(), critic_hidden: None, activation: Activation::Tanh, goal, log_std_init: 0.0 };
    let base = PpoConfig { actor_learning_rate: 1e-3, critic_learning_rate: 1e-3, ppo_epochs: 5, minibatch_size: 64, gae_lambda: 0.95, ..PpoConfig::default() };
    crate::HiroConfig {
        reproposal_period: 10,
        goal_dim: 2,
        goal_low: vec![-0.5; 2],
        goal_high: vec![0.5; 2],
        rollout_length: 256,
        low_terminal_on_termination: true,
        low: PpoConfig { network: net(&[32, 32], Some(GoalConfig { dim: 2, hidden: vec![32] })), gamma: 0.9, entropy_coef: 1e-4, ..base.clone() },
        high: PpoConfig { network: net(&[16, 16], None), gamma: 0.99, entropy_coef: 1e-2, minibatch_size: 32, ..base },
    }
}

/// A 1-D corridor for the VFS selector proof: x starts uniformly in [-0.1, 0.1] and an action
/// a in [-1, 1] moves it by `0.1 * clip(a)`. Reaching [`Corridor::GOAL`] gives reward 1 and
/// ends the episode; falling to [`Corridor::PIT`] ends it with 0, and so does the deadline,
/// [`Corridor::DEADLINE`] steps without reaching the goal. The waypoint between start and goal
/// is x = [`Corridor::WAYPOINT`]. The deadline is a failure (terminated), not a time limit:
/// a wrong skill order fails outright instead of merely costing discount (bootstrapping
/// through a truncation would value a wasted option at gamma^T_option of the right one).
/// Observation: `[x]`. `SimState::data` layout: `[x, steps]`.
pub struct Corridor {
    rng: NumpyRng,
    x: Option<f64>,
    steps: u32,
    observation_space: Space,
    action_space: Space,
}

impl Corridor {
    pub const ID: &'static str = "Corridor1D-v0";
    pub const GOAL: f64 = 1.9;
    pub const WAYPOINT: f64 = 1.0;
    pub const PIT: f64 = -1.0;
    pub const DEADLINE: u32 = 40;
    pub const SPEED: f64 = 0.1;

    pub fn new() -> Self {
        Corridor { rng: NumpyRng::from_seed(0), x: None, steps: 0, observation_space: Space::uniform_box(1, -3.0, 3.0), action_space: Space::uniform_box(1, -1.0, 1.0) }
    }

    /// With Gymnasium's `TimeLimit` at 100 steps, as any task has (the deadline comes first).
    pub fn make() -> TimeLimit<Corridor> {
        TimeLimit::new(Corridor::new(), 100)
    }
}

impl Default for Corridor {
    fn default() -> Self {
        Self::new()
    }
}

impl Env for Corridor {
    fn id(&self) -> &str {
        Self::ID
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        let x = self.rng.uniform(-0.1, 0.1);
        self.x = Some(x);
        self.steps = 0;
        obs[0] = x as f32;
        Ok(())
    }
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        let x = self.x.ok_or(EnvError::NotReset)?;
        let Action::Continuous(a) = action else {
            return Err(EnvError::ActionKind { expected: "continuous", got: "discrete" });
        };
        let x = x + Self::SPEED * (a[0] as f64).clamp(-1.0, 1.0);
        self.x = Some(x);
        self.steps += 1;
        obs[0] = x as f32;
        let (reward, terminated) = if x >= Self::GOAL { (1.0, true) } else { (0.0, x <= Self::PIT || self.steps >= Self::DEADLINE) };
        Ok(Step { reward, terminated, truncated: false })
    }
    fn state(&self) -> SimState {
        let data = self.x.map(|x| vec![x, self.steps as f64]).unwrap_or_default();
        SimState { env_id: Self::ID.into(), data, rng: self.rng.state(), elapsed_steps: 0 }
    }
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        let ok = state.env_id == Self::ID
            && state.data.len() == 2
            && state.data[0].is_finite()
            && (0.0..=Self::DEADLINE as f64).contains(&state.data[1])
            && state.data[1].fract() == 0.0;
        if !ok {
            return Err(EnvError::State(format!("expected a {} state [x, steps], got {} with {:?}", Self::ID, state.env_id, state.data)));
        }
        self.x = Some(state.data[0]);
        self.steps = state.data[1] as u32;
        self.rng = NumpyRng::from_state(state.rng);
        obs[0] = state.data[0] as f32;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_clamps_and_restores() {
        let mut env = PointMass::make();
        let mut obs = [0.0f32; 2];
        env.reset(Some(3), &mut obs).unwrap();
        assert!(obs.iter().all(|v| v.abs() <= 0.5));
        let s = env.state();
        let before = obs;
        let st = env.step(Action::Continuous(&[5.0, -1.0]), &mut obs).unwrap();
        assert!((obs[0] - (before[0] + 0.1)).abs() < 1e-6 && (obs[1] - (before[1] - 0.1)).abs() < 1e-6);
        assert!(st.reward < 0.0);
        let mut obs2 = [0.0f32; 2];
        env.set_state(&s, &mut obs2).unwrap();
        assert_eq!(obs2, before);
        assert!(env.step(Action::Continuous(&[f32::NAN, 0.0]), &mut obs).is_err());
        assert!(env.step(Action::Discrete(0), &mut obs).is_err());
        for _ in 0..60 {
            if env.step(Action::Continuous(&[1.0, 1.0]), &mut obs).unwrap().truncated {
                break;
            }
        }
        assert_eq!(obs, [1.0, 1.0]);
    }

    #[test]
    fn corridor_goal_pit_deadline_and_state() {
        let mut env = Corridor::make();
        let mut obs = [0.0f32; 1];
        assert_eq!(env.step(Action::Continuous(&[1.0]), &mut obs), Err(EnvError::NotReset));
        env.reset(Some(1), &mut obs).unwrap();
        assert!(obs[0].abs() <= 0.1);
        let s = env.state();
        let mut steps = 0;
        let last = loop {
            steps += 1;
            let st = env.step(Action::Continuous(&[3.0]), &mut obs).unwrap();
            if st.terminated || st.truncated {
                break st;
            }
        };
        assert!(last.terminated && last.reward == 1.0 && steps <= 21 && obs[0] >= 1.9);
        let mut o2 = [0.0f32; 1];
        env.set_state(&s, &mut o2).unwrap();
        let pit = (0..).map(|_| env.step(Action::Continuous(&[-1.0]), &mut o2).unwrap()).find(|st| st.terminated).unwrap();
        assert!(pit.reward == 0.0 && o2[0] <= -1.0);
        env.reset(Some(1), &mut obs).unwrap();
        let stuck = (1..).map(|k| (k, env.step(Action::Continuous(&[0.0]), &mut obs).unwrap())).find(|(_, st)| st.terminated).unwrap();
        assert_eq!((stuck.0, stuck.1.reward, stuck.1.truncated), (Corridor::DEADLINE, 0.0, false));
        assert!(env.set_state(&SimState { data: vec![0.0], ..s.clone() }, &mut obs).is_err());
        assert!(env.step(Action::Discrete(0), &mut obs).is_err());
    }
}
