//! Proof of HIRO-PPO (thesis appendix A): on the 2-D point mass, the low level learns to
//! reach the goals it is given (final distance to random goals far below the untrained low
//! level's); a run resumes exactly from a checkpoint.

use devvfs_envs::{Env, EnvError};
use devvfs_algos::toy::{point_mass_hiro_config as toy_config, PointMass};
use devvfs_algos::{goal_reaching_distances, HiroConfig, HiroPpo};
use devvfs_sampling::RunConfig;
use devvfs_nets::Checkpoint;

fn point_mass() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(PointMass::make()))
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

#[test]
fn low_level_learns_to_reach_proposed_goals() {
    let t0 = std::time::Instant::now();
    let config = toy_config();
    let run = RunConfig { num_envs: 4, total_timesteps: 160_000, seed: 3, ..RunConfig::default() };
    let mut h = HiroPpo::new(point_mass, config.clone(), run).unwrap();
    let eval = |h: &HiroPpo| goal_reaching_distances(&h.low.policy(), h.obs_norm(), point_mass, &config, 10, 200, 50_000).unwrap();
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
        "HIRO-PPO point mass ({} updates, {} steps, {:.1}s): mean final distance to random goals {untrained:.3} untrained -> {trained:.3} trained; low-level reward per step {:.3} -> {:.3}; {} proposals in the last rollout",
        last.update,
        last.steps,
        t0.elapsed().as_secs_f64(),
        first_low_reward.unwrap(),
        last.mean_low_reward,
        last.proposals
    );
    // An untrained low level barely moves (policy head gain 0.01), so its final distance is
    // about |g| (~0.38 for g uniform in [-0.5, 0.5]^2); every goal is reachable in 5 of the
    // 10 steps. Reaching goals means closing at least 75% of that gap.
    assert!(trained < 0.25 * untrained, "final distance {trained} is not below a quarter of the untrained {untrained}");
    assert!(last.mean_low_reward > first_low_reward.unwrap(), "the low-level reward did not improve");
}

#[test]
fn hiro_resumes_exactly() {
    let mut config = toy_config();
    config.rollout_length = 32;
    config.low.ppo_epochs = 2;
    config.high.ppo_epochs = 2;
    let run = RunConfig { num_envs: 2, total_timesteps: 10_000, seed: 9, normalize_obs: true, ..RunConfig::default() };
    let mut a = HiroPpo::new(point_mass, config, run).unwrap();
    for _ in 0..2 {
        a.step().unwrap();
    }
    let dir = std::env::temp_dir().join(format!("devvfs-hiro-resume-{}", std::process::id()));
    a.checkpoint().unwrap().save(&dir).unwrap();
    let mut b = HiroPpo::resume(point_mass, &Checkpoint::load(&dir).unwrap()).unwrap();
    for _ in 0..2 {
        let (pa, pb) = (a.step().unwrap(), b.step().unwrap());
        assert_eq!((pa.low, pa.high, pa.steps, pa.proposals), (pb.low, pb.high, pb.steps, pb.proposals));
        assert_eq!(a.low.params(), b.low.params());
        assert_eq!(a.high.params(), b.high.params());
    }
    std::fs::remove_dir_all(&dir).ok();
    let e = HiroPpo::new(point_mass, HiroConfig { goal_dim: 3, goal_low: vec![-1.0; 3], goal_high: vec![1.0; 3], ..toy_config() }, RunConfig::default());
    assert!(e.is_err(), "a goal as wide as the observation must be refused");
}
