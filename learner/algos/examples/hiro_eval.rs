//! Evaluates a HIRO-PPO checkpoint (as `devvfs-train-hiro` leaves in DIR/checkpoint/) with
//! [`HiroPpo::evaluate`]: deterministic episodes, their mean return and the task's success.
//!
//! ```text
//! cargo run --release -p devvfs-algos --example hiro_eval -- ENV CHECKPOINT_DIR [EPISODES] [SEED]
//! ```

use anyhow::Context;
use devvfs_algos::HiroPpo;
use devvfs_envs::registry;
use devvfs_nets::Checkpoint;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [env, dir, rest @ ..] = args.as_slice() else {
        anyhow::bail!("usage: hiro_eval ENV CHECKPOINT_DIR [EPISODES] [SEED]");
    };
    let episodes: usize = rest.first().map_or(Ok(5), |s| s.parse()).context("EPISODES")?;
    let seed: u64 = rest.get(1).map_or(Ok(1_000_000), |s| s.parse()).context("SEED")?;
    let ck = Checkpoint::load(std::path::Path::new(dir)).with_context(|| format!("loading {dir}"))?;
    let h = HiroPpo::resume(|| registry::make(env), &ck)?;
    let eps = h.evaluate(|| registry::make(env), episodes, seed)?;
    let rule = registry::spec(env).ok().and_then(|s| s.success);
    for (i, e) in eps.iter().enumerate() {
        let ok = rule.and_then(|r| r.judge(&e.end));
        println!("episode {i} (seed {}): return {:.1}, length {}, terminated {}, truncated {}, success {ok:?}", seed + i as u64, e.total_reward, e.length, e.end.terminated, e.end.truncated);
    }
    let mean = eps.iter().map(|e| e.total_reward).sum::<f64>() / eps.len().max(1) as f64;
    let success = rule.map(|r| eps.iter().filter(|e| r.judge(&e.end) == Some(true)).count());
    println!("{env}: {} episodes, mean return {mean:.1}, success {success:?} of {}", eps.len(), eps.len());
    Ok(())
}
