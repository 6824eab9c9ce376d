//! The scale of RND's normalised intrinsic reward over training (issue 10, item 9): once the
//! predictor has learnt the visited states, a novel state's bonus must stay a sizeable
//! fraction of a unit extrinsic reward (MountainCar's -1 per step), not be shrunk to nothing
//! by the untrained predictor's large errors of the first rollout.

use devvfs_algos::{Rnd, RndConfig};
use devvfs_nets::Rng;

/// `n` points uniform in [x0, x1] x [-1, 1].
fn region(rng: &mut Rng, n: usize, x0: f64, x1: f64) -> Vec<f32> {
    (0..n).flat_map(|_| [(x0 + rng.uniform() * (x1 - x0)) as f32, (rng.uniform() * 2.0 - 1.0) as f32]).collect()
}

fn mean(xs: &[f32]) -> f64 {
    xs.iter().map(|&x| x as f64).sum::<f64>() / xs.len() as f64
}

const ROLLOUT: usize = 1024;
const NOVEL_ROWS: usize = 8;

/// Table C.5's RND with the given `return_norm_memory`, fed like one PPO environment: a
/// first rollout of visited states under the untrained predictor, predictor training on
/// them, `rollouts` more rollouts of visited states, and a last one ending in a few novel
/// states. Returns the mean normalised intrinsic reward of the last rollout's visited and
/// novel states.
fn bonuses_after_training(return_norm_memory: f64, rollouts: usize) -> (f64, f64) {
    let mut rnd = Rnd::new(RndConfig { return_norm_memory, ..RndConfig::lunar_lander() }, 2, 7).unwrap();
    let mut rng = Rng::new(11);
    let visited = region(&mut rng, ROLLOUT, -1.0, -0.2);
    let first = rnd.intrinsic_rewards(&visited, 1).unwrap();
    // The predictor learns the visited states (16 rows a step, as 25% of PPO's minibatch of 64).
    let mut order: Vec<usize> = (0..ROLLOUT).collect();
    for step in 0..1500 {
        if step % (ROLLOUT / 16) == 0 {
            rng.shuffle(&mut order);
        }
        let k = (step % (ROLLOUT / 16)) * 16;
        let rows: Vec<f32> = order[k..k + 16].iter().flat_map(|&i| first.normalized_obs[2 * i..2 * i + 2].iter().copied()).collect();
        rnd.train_step(&rows, 1.0).unwrap().expect("finite predictor step");
    }
    for _ in 0..rollouts {
        rnd.intrinsic_rewards(&region(&mut rng, ROLLOUT, -1.0, -0.2), 1).unwrap();
    }
    let mut last = region(&mut rng, ROLLOUT - NOVEL_ROWS, -1.0, -0.2);
    last.extend(region(&mut rng, NOVEL_ROWS, 0.6, 1.0));
    let r = rnd.intrinsic_rewards(&last, 1).unwrap();
    let split = ROLLOUT - NOVEL_ROWS;
    (mean(&r.rewards[..split]), mean(&r.rewards[split..]))
}

#[test]
fn novel_states_keep_a_sizeable_bonus_after_the_predictor_has_learnt() {
    // 100 rollouts of 1024 steps (0.1M steps): where MountainCar's prediction error had
    // fallen 1000x (3.9 -> 0.005).
    let rollouts = 100;
    let (visited, novel) = bonuses_after_training(RndConfig::default().return_norm_memory, rollouts);
    eprintln!("remembering {} rollouts: bonus visited {visited:.4}, novel {novel:.4}", RndConfig::default().return_norm_memory);
    assert!(novel > 0.1, "a novel state's bonus {novel} fell below a tenth of a unit extrinsic reward");
    assert!(novel > 10.0 * visited, "novel bonus {novel} is not 10x the visited one {visited}");
    // The cause it fixes: with all history (CleanRL's statistics, and this crate's before
    // issue 10), the first rollout's errors set the std for good and the same novel state
    // earns a bonus that a -1 per step extrinsic reward drowns.
    let (_, novel_all_history) = bonuses_after_training(0.0, rollouts);
    eprintln!("all history: bonus novel {novel_all_history:.5}");
    assert!(novel_all_history < novel / 10.0, "all-history bonus {novel_all_history} vs windowed {novel}");
}
