//! TEMPORARY (metrics/readability refactor): prints fingerprints of short seeded runs of every
//! in-process trainer, to compare before and after. Deleted when the refactor is done.

use devvfs_algos::ddqn_runner::DdqnTrainer;
use devvfs_algos::presets::{self, DomainPresets};
use devvfs_algos::runner::Trainer;
use devvfs_algos::selector::{DdqnSelector, Domain, PpoSelector};
use devvfs_algos::toy::{Corridor, PointMass};
use devvfs_algos::{DdqnStats, HiroConfig, HiroPpo, NetworkConfig, Ppo, PpoConfig, RndConfig, UpdateStats};
use devvfs_core::Space;
use devvfs_envs::classic_control::{CartPole, Pendulum};
use devvfs_envs::{Env, EnvError};
use devvfs_nets::{Activation, GoalConfig};
use devvfs_sampling::options::{OptionConfig, OptionEnv, Skill};
use devvfs_sampling::RunConfig;

struct H(u64);
impl H {
    fn f(&mut self, x: f64) {
        for b in x.to_bits().to_le_bytes() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
    fn params(&mut self, p: &[Vec<f32>]) {
        for v in p {
            for x in v {
                self.f(*x as f64);
            }
        }
    }
    fn ppo(&mut self, s: &UpdateStats) {
        for x in [s.policy_loss, s.value_loss, s.entropy, s.approx_kl, s.clip_fraction, s.explained_variance, s.grad_norm, s.grad_steps as f64, s.skipped_steps as f64, s.epochs_run as f64, s.intrinsic_reward, s.prediction_error, s.predictor_loss] {
            self.f(x);
        }
    }
    fn ddqn(&mut self, s: &DdqnStats) {
        for x in [s.loss, s.q_mean, s.target_mean, s.grad_norm, s.grad_steps as f64, s.skipped_steps as f64, s.epsilon] {
            self.f(x);
        }
    }
}

fn main() {
    // PPO: CartPole, Pendulum (normalisation), PointMass with RND and target_kl.
    let cases: Vec<(&str, PpoConfig, RunConfig, fn() -> Result<Box<dyn Env>, EnvError>)> = vec![
        ("cartpole", presets::cartpole(3).0, presets::cartpole(3).1, || Ok(Box::new(CartPole::make()))),
        ("pendulum", presets::pendulum(3).0, presets::pendulum(3).1, || Ok(Box::new(Pendulum::make()))),
        (
            "rnd",
            PpoConfig { rnd: Some(RndConfig { target_hidden: vec![16], predictor_hidden: vec![16], embedding_dim: 8, ..RndConfig::default() }), target_kl: Some(0.002), ..PpoConfig::default() },
            RunConfig { num_envs: 2, total_timesteps: 1 << 20, seed: 5, ..RunConfig::default() },
            || Ok(Box::new(PointMass::make())),
        ),
    ];
    for (name, mut ppo, mut run, make) in cases {
        ppo.rollout_length = 64;
        ppo.ppo_epochs = 3;
        ppo.minibatch_size = 32;
        run.total_timesteps = 64 * run.num_envs as u64 * 10;
        let mut t = Trainer::new(make, ppo, run).unwrap();
        let mut h = H(0xcbf2_9ce4_8422_2325);
        for _ in 0..4 {
            let p = t.step().unwrap();
            h.ppo(&p.stats);
            h.f(p.mean_return.unwrap_or(-1.0));
            h.f(p.episodes as f64);
            h.f(p.steps as f64);
        }
        h.params(t.ppo.params());
        println!("{name}: {:016x}", h.0);
    }
    // DDQN on CartPole.
    let (mut cfg, mut run) = presets::ddqn_cartpole(2);
    cfg.learning_starts = 100;
    cfg.train_frequency = 16;
    cfg.updates_per_option = 4;
    cfg.network.hidden = vec![32, 32];
    run.total_timesteps = 1000;
    run.num_envs = 2;
    let mut t = DdqnTrainer::new(|| Ok(Box::new(CartPole::make()) as Box<dyn Env>), cfg, run).unwrap();
    let mut h = H(0xcbf2_9ce4_8422_2325);
    while !t.done() {
        let p = t.step().unwrap();
        h.ddqn(&p.stats);
        h.f(p.mean_return.unwrap_or(-1.0));
        h.f(p.episodes as f64 + p.steps as f64 * 3.0 + p.epsilon);
    }
    h.params(t.ddqn.params());
    println!("ddqn: {:016x} {:?}", h.0, serde_json::to_string(&t.collector_state()).unwrap().len());
    // Selectors over two random skills on the corridor.
    let dir = std::env::temp_dir().join(format!("golden-skills-{}", std::process::id()));
    let mut skills = Vec::new();
    for (k, name) in ["a", "b"].iter().enumerate() {
        let cfg = PpoConfig { network: NetworkConfig { hidden: vec![4], critic_hidden: None, activation: Activation::Tanh, goal: None, log_std_init: 0.0 }, ..PpoConfig::default() };
        let ppo = Ppo::new(cfg, Space::uniform_box(1, -3.0, 3.0), Space::uniform_box(1, -1.0, 1.0), 10 + k as u64).unwrap();
        let ck = ppo.checkpoint(serde_json::json!({ "run": RunConfig::default() })).unwrap();
        ck.save(&dir.join(name)).unwrap();
        skills.push(Skill::from_checkpoint(name, &ck, None).unwrap());
    }
    let opts = OptionConfig::new(5, 0.999);
    let make = || -> Result<OptionEnv, EnvError> { OptionEnv::new(Box::new(Corridor::make()), skills.clone(), opts.clone()).map_err(|e| EnvError::State(e.to_string())) };
    let mut s = DdqnSelector::new(make, Domain::LunarLander.ddqn(), RunConfig { num_envs: 2, total_timesteps: 600, seed: 4, ..RunConfig::default() }).unwrap();
    let mut h = H(0xcbf2_9ce4_8422_2325);
    while !s.done() {
        let p = s.step().unwrap();
        h.ddqn(&p.stats);
        h.f(p.mean_return.unwrap_or(-1.0));
        h.f(p.episodes as f64 + p.steps as f64 * 3.0 + s.task_steps() as f64 * 7.0);
    }
    h.params(s.ddqn.params());
    println!("ddqn selector: {:016x}", h.0);
    let mut ppo = Domain::LunarLander.ppo();
    ppo.rollout_length = 32;
    let mut s = PpoSelector::new(make, ppo, RunConfig { num_envs: 2, total_timesteps: 32 * 2 * 4, seed: 4, ..RunConfig::default() }).unwrap();
    let mut h = H(0xcbf2_9ce4_8422_2325);
    while !s.done() {
        let p = s.step().unwrap();
        h.ppo(&p.stats);
        h.f(p.mean_return.unwrap_or(-1.0));
        h.f(p.episodes as f64 + p.steps as f64 * 3.0 + s.task_steps() as f64 * 7.0);
    }
    h.params(s.ppo.params());
    println!("ppo selector: {:016x}", h.0);
    let _ = std::fs::remove_dir_all(&dir);
    // HIRO on the point mass.
    let net = |hidden: &[usize], goal| NetworkConfig { hidden: hidden.to_vec(), critic_hidden: None, activation: Activation::Tanh, goal, log_std_init: 0.0 };
    let base = PpoConfig { ppo_epochs: 2, minibatch_size: 32, ..PpoConfig::default() };
    let config = HiroConfig {
        reproposal_period: 10,
        goal_dim: 2,
        goal_low: vec![-0.5; 2],
        goal_high: vec![0.5; 2],
        rollout_length: 64,
        low: PpoConfig { network: net(&[16], Some(GoalConfig { dim: 2, hidden: vec![8] })), ..base.clone() },
        high: PpoConfig { network: net(&[8], None), ..base },
    };
    let mut hp = HiroPpo::new(|| Ok(Box::new(PointMass::make()) as Box<dyn Env>), config, RunConfig { num_envs: 2, total_timesteps: 64 * 2 * 3, seed: 9, normalize_obs: true, ..RunConfig::default() }).unwrap();
    let mut h = H(0xcbf2_9ce4_8422_2325);
    while !hp.done() {
        let p = hp.step().unwrap();
        h.ppo(&p.low);
        h.ppo(&p.high);
        h.f(p.mean_return.unwrap_or(-1.0));
        h.f(p.mean_low_reward + p.proposals as f64 + p.episodes as f64 + p.steps as f64);
    }
    h.params(hp.low.params());
    h.params(hp.high.params());
    println!("hiro: {:016x}", h.0);
}
