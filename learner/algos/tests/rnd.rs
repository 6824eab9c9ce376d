//! Proof of RND (thesis appendix A): the intrinsic reward falls on states the predictor has
//! been trained on and stays high on novel ones; PPO with RND trains both value heads and
//! resumes exactly from a checkpoint.

use devvfs_envs::{Env, EnvError};
use devvfs_algos::runner::Trainer;
use devvfs_algos::toy::PointMass;
use devvfs_algos::{NetworkConfig, PpoConfig, Rnd, RndConfig};
use devvfs_sampling::RunConfig;
use devvfs_nets::{Activation, Checkpoint, Rng};

fn point_mass() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(PointMass::make()))
}

/// `n` points uniform in [x0, x1] x [-1, 1].
fn region(rng: &mut Rng, n: usize, x0: f64, x1: f64) -> Vec<f32> {
    (0..n).flat_map(|_| [(x0 + rng.uniform() * (x1 - x0)) as f32, (rng.uniform() * 2.0 - 1.0) as f32]).collect()
}

fn mean(xs: &[f32]) -> f64 {
    xs.iter().map(|&x| x as f64).sum::<f64>() / xs.len() as f64
}

#[test]
fn intrinsic_reward_falls_on_visited_states_and_stays_high_on_novel_ones() {
    let t0 = std::time::Instant::now();
    // The thesis's LunarLander RND (Table C.5): embedding 256, target [256, 256], predictor
    // [32, 32], Adam 1e-4. States: the point mass's left half (visited) against its right
    // edge (never visited).
    let mut rnd = Rnd::new(RndConfig::lunar_lander(), 2, 7).unwrap();
    let mut rng = Rng::new(11);
    let visited = region(&mut rng, 4096, -1.0, -0.2);
    let held_out_visited = region(&mut rng, 1024, -1.0, -0.2);
    let novel = region(&mut rng, 1024, 0.6, 1.0);
    // Observation statistics of the whole square (as Burda et al. initialise them from a
    // random agent), so that before training both regions look alike to the networks.
    rnd.update_obs_norm(&region(&mut rng, 4096, -1.0, 1.0)).unwrap();
    let before_visited = mean(&rnd.errors_of_raw(&held_out_visited).unwrap());
    let before_novel = mean(&rnd.errors_of_raw(&novel).unwrap());
    // 25% of each minibatch of 64, as PPO's loop feeds it: 16 rows per step.
    let normalized = rnd.normalize(&visited).unwrap();
    let mut order: Vec<usize> = (0..4096).collect();
    let steps = 3000;
    let mut k = 0;
    for _ in 0..steps {
        if k == 0 {
            rng.shuffle(&mut order);
        }
        let rows: Vec<f32> = order[k..k + 16].iter().flat_map(|&i| normalized[2 * i..2 * i + 2].iter().copied()).collect();
        k = (k + 16) % 4096;
        rnd.train_step(&rows, 1.0).unwrap().expect("finite predictor step");
    }
    let after_visited = mean(&rnd.errors_of_raw(&held_out_visited).unwrap());
    let after_novel = mean(&rnd.errors_of_raw(&novel).unwrap());
    eprintln!(
        "RND prediction error ({steps} predictor steps of 16, {:.1}s): visited {before_visited:.4} -> {after_visited:.4} ({:.1}x lower), novel {before_novel:.4} -> {after_novel:.4}, novel/visited {:.2} -> {:.1}",
        t0.elapsed().as_secs_f64(),
        before_visited / after_visited,
        before_novel / before_visited,
        after_novel / after_visited
    );
    // Trained-on states: the error must fall by at least 10x.
    assert!(after_visited < before_visited / 10.0, "visited error {before_visited} -> {after_visited}: less than a 10x drop");
    // Novel states: the bonus there is now at least 10x that of visited states, and the
    // novel/visited ratio grew at least 5x through training (so it is the predictor's
    // training, not the normalisation, that tells the regions apart).
    let (ratio_before, ratio_after) = (before_novel / before_visited, after_novel / after_visited);
    assert!(ratio_after > 10.0, "novel {after_novel} is not 10x visited {after_visited}");
    assert!(ratio_after > 5.0 * ratio_before, "novel/visited ratio {ratio_before:.2} -> {ratio_after:.2}: grew less than 5x");
    // And the novel states' own bonus stays high: above a third of where it began.
    assert!(after_novel > before_novel / 3.0, "novel error {before_novel} -> {after_novel}: fell below a third");
}

fn rnd_ppo() -> (PpoConfig, RunConfig) {
    let ppo = PpoConfig {
        network: NetworkConfig { hidden: vec![32, 32], critic_hidden: None, activation: Activation::Tanh, goal: None, log_std_init: 0.0 },
        rollout_length: 64,
        ppo_epochs: 2,
        minibatch_size: 32,
        gamma: 0.99,
        rnd: Some(RndConfig { embedding_dim: 32, target_hidden: vec![32, 32], predictor_hidden: vec![16, 16], ..RndConfig::lunar_lander() }),
        ..PpoConfig::default()
    };
    (ppo, RunConfig { num_envs: 2, total_timesteps: 64 * 2 * 10, seed: 5, ..RunConfig::default() })
}

#[test]
fn ppo_with_rnd_trains_both_heads_and_resumes_exactly() {
    let (ppo, run) = rnd_ppo();
    let mut a = Trainer::new(point_mass, ppo, run).unwrap();
    assert_eq!(a.ppo.net_config().value_heads, 2);
    let first = a.step().unwrap().stats;
    assert!(first.intrinsic_reward > 0.0 && first.intrinsic_reward.is_finite(), "{first:?}");
    assert!(first.predictor_loss > 0.0 && first.prediction_error > 0.0, "{first:?}");
    let pred0 = a.ppo.rnd().unwrap().predictor_params().to_vec();
    a.step().unwrap();
    assert_ne!(a.ppo.rnd().unwrap().predictor_params(), &pred0[..], "the predictor did not train");
    let dir = std::env::temp_dir().join(format!("devvfs-rnd-resume-{}", std::process::id()));
    a.checkpoint().unwrap().save(&dir).unwrap();
    let ck = Checkpoint::load(&dir).unwrap();
    for name in ["rnd.target.head.weight", "rnd.predictor.head.weight", "rnd.obs_norm.mean", "rnd.return_norm.var", "rnd.optim.m.predictor.head.weight"] {
        ck.tensor(name).unwrap();
    }
    let mut b = Trainer::resume(point_mass, &ck).unwrap();
    assert_eq!(a.ppo.params(), b.ppo.params());
    assert_eq!(a.ppo.rnd().unwrap().target_params(), b.ppo.rnd().unwrap().target_params());
    for _ in 0..2 {
        let (pa, pb) = (a.step().unwrap(), b.step().unwrap());
        assert_eq!(pa.stats, pb.stats);
        assert_eq!(a.ppo.params(), b.ppo.params(), "parameters differ after resuming");
        assert_eq!(a.ppo.rnd().unwrap().predictor_params(), b.ppo.rnd().unwrap().predictor_params());
        assert_eq!(a.ppo.rnd().unwrap().obs_norm, b.ppo.rnd().unwrap().obs_norm);
    }
    std::fs::remove_dir_all(&dir).ok();
    // A rollout without its intrinsic stream is refused by an RND learner, not silently
    // half-trained; the collector fills the stream for a two-headed critic.
    let policy = a.ppo.policy();
    let mut r = a.collector.collect(&policy, 8, a.ppo.state().policy_version).unwrap();
    assert!(r.intrinsic.is_some());
    r.intrinsic = None;
    assert!(a.ppo.update(&r).is_err());
}
