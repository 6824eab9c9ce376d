//! Proof of HIRO-PPO's categorical low level (a Discrete action space, e.g. the hard
//! LunarLander's 4 actions): on LunarLanderHard-Distance-v0 it acts only valid actions and
//! resumes exactly from a checkpoint; on a 9-action point mass the low level learns to reach
//! the goals it is given (final distance to random goals far below the untrained low level's).

use std::sync::{Arc, Mutex};

use devvfs_algos::toy::{point_mass_hiro_config, PointMass};
use devvfs_algos::{goal_reaching_distances, HiroConfig, HiroPpo};
use devvfs_envs::{registry, Action, Env, EnvError, SimState, Space, Step, TimeLimit};
use devvfs_nets::Checkpoint;
use devvfs_sampling::RunConfig;

/// The point mass with 9 discrete actions: k moves by one step of (k % 3 - 1, k / 3 - 1),
/// so every goal the continuous point mass reaches in 5 steps stays reachable in 5.
struct DiscretePointMass {
    inner: TimeLimit<PointMass>,
    action_space: Space,
}

impl Env for DiscretePointMass {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner.reset(seed, obs)
    }
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        devvfs_envs::check_action(&self.action_space, action)?;
        let Action::Discrete(k) = action else { unreachable!("checked above") };
        let a = [(k % 3) as f32 - 1.0, (k / 3) as f32 - 1.0];
        self.inner.step(Action::Continuous(&a), obs)
    }
    fn state(&self) -> SimState {
        self.inner.state()
    }
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner.set_state(state, obs)
    }
}

fn discrete_point_mass() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(DiscretePointMass { inner: PointMass::make(), action_space: Space::Discrete { n: 9 } }))
}

/// An environment that records every action it is given before passing it on.
struct Recording {
    inner: Box<dyn Env>,
    actions: Arc<Mutex<Vec<u32>>>,
}

impl Env for Recording {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner.reset(seed, obs)
    }
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        match action {
            Action::Discrete(k) => self.actions.lock().unwrap().push(k),
            Action::Continuous(_) => panic!("a continuous action reached a Discrete environment"),
        }
        self.inner.step(action, obs)
    }
    fn state(&self) -> SimState {
        self.inner.state()
    }
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        self.inner.set_state(state, obs)
    }
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

#[test]
fn categorical_low_level_acts_valid_actions_on_the_hard_lunar_lander_and_resumes_exactly() {
    const ENV: &str = "LunarLanderHard-Distance-v0";
    let actions = Arc::new(Mutex::new(Vec::new()));
    let recorded = actions.clone();
    let make = move || -> Result<Box<dyn Env>, EnvError> { Ok(Box::new(Recording { inner: registry::make(ENV)?, actions: recorded.clone() })) };
    // Table C.6 (the baseline's preset), with a short rollout and few epochs to stay quick.
    let mut config = HiroConfig::lunar_lander();
    config.rollout_length = 256;
    config.low.ppo_epochs = 2;
    config.high.ppo_epochs = 2;
    // As configs/lunarlander-devvfs.yaml runs it: a crash is not terminal for the low level.
    config.low_terminal_on_termination = false;
    let run = RunConfig { num_envs: 2, total_timesteps: 100_000, seed: 4, normalize_obs: true, ..RunConfig::default() };
    let mut a = HiroPpo::new(make.clone(), config, run).unwrap();
    assert_eq!(a.low.net_config().action, devvfs_core::ActionSpec::Discrete { n: 4 }, "the low level is categorical over the 4 actions");
    assert_eq!(a.high.net_config().action, devvfs_core::ActionSpec::Gaussian { dim: 2 }, "the high level stays Gaussian over goals");
    let mut proposals = 0;
    for _ in 0..6 {
        proposals += a.step().unwrap().proposals;
    }
    let acted = std::mem::take(&mut *actions.lock().unwrap());
    assert_eq!((a.steps(), acted.len()), (3072, 3072), "one action per environment step");
    assert!(acted.iter().all(|&k| k < 4), "every low-level action is one of the 4");
    let mut counts = [0usize; 4];
    acted.iter().for_each(|&k| counts[k as usize] += 1);
    assert!(counts.iter().all(|&c| c > 0), "the categorical policy samples every action: {counts:?}");
    assert!(proposals >= 3072 / 100, "a goal at least every C = 100 steps: {proposals} proposals");

    // Deterministic evaluation of both levels plays whole episodes with valid actions.
    let episodes = a.evaluate(|| registry::make(ENV), 2, 77).unwrap();
    assert!(episodes.len() == 2 && episodes.iter().all(|e| e.length > 0 && (e.end.terminated || e.end.truncated)));
    assert!(actions.lock().unwrap().is_empty(), "evaluation acts on its own environments");

    let dir = std::env::temp_dir().join(format!("devvfs-hiro-discrete-resume-{}", std::process::id()));
    a.checkpoint().unwrap().save(&dir).unwrap();
    let mut b = HiroPpo::resume(make, &Checkpoint::load(&dir).unwrap()).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!((a.low.params(), a.high.params()), (b.low.params(), b.high.params()));
    for _ in 0..2 {
        let (pa, pb) = (a.step().unwrap(), b.step().unwrap());
        assert_eq!((pa.low, pa.high, pa.steps, pa.proposals, pa.mean_return), (pb.low, pb.high, pb.steps, pb.proposals, pb.mean_return));
        assert_eq!(a.low.params(), b.low.params());
        assert_eq!(a.high.params(), b.high.params());
    }
    // The rollouts alternate, original then resumed, 256 steps x 2 environments each.
    let acted = actions.lock().unwrap();
    let rollouts: Vec<&[u32]> = acted.chunks_exact(512).collect();
    assert_eq!(rollouts.len(), 4);
    assert!(rollouts[0] == rollouts[1] && rollouts[2] == rollouts[3], "the resumed run acts exactly as the original");
}

#[test]
fn categorical_low_level_learns_to_reach_proposed_goals() {
    let config = point_mass_hiro_config();
    for seed in [3, 5] {
        let t0 = std::time::Instant::now();
        let run = RunConfig { num_envs: 4, total_timesteps: 160_000, seed, ..RunConfig::default() };
        let mut h = HiroPpo::new(discrete_point_mass, config.clone(), run).unwrap();
        let eval = |h: &HiroPpo| goal_reaching_distances(&h.low.policy(), h.obs_norm(), discrete_point_mass, &config, 10, 200, 50_000).unwrap();
        let untrained = mean(&eval(&h));
        let mut first_low_reward = None;
        let mut last = None;
        h.run(1, |p| {
            first_low_reward.get_or_insert(p.mean_low_reward);
            last = Some(p.clone());
        })
        .unwrap();
        let last = last.unwrap();
        let trained = mean(&eval(&h));
        eprintln!(
            "HIRO-PPO discrete point mass, seed {seed} ({} updates, {} steps, {:.1}s): mean final distance to random goals {untrained:.3} untrained -> {trained:.3} trained; low-level reward per step {:.3} -> {:.3}",
            last.update,
            last.steps,
            t0.elapsed().as_secs_f64(),
            first_low_reward.unwrap(),
            last.mean_low_reward,
        );
        // Standing still leaves E|g| ~ 0.38 (g uniform in [-0.5, 0.5]^2); the untrained low
        // level's most likely action is one fixed move (measured 0.81 and 0.89); trained it
        // closes to 0.09 and 0.10 (seeds 3, 5). Reaching goals means ending within 0.2.
        assert!(trained < 0.2 && trained < 0.5 * untrained, "seed {seed}: final distance {trained} (untrained {untrained}) is not below 0.2");
        assert!(last.mean_low_reward > first_low_reward.unwrap(), "seed {seed}: the low-level reward did not improve");
    }
}
