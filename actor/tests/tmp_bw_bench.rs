use devvfs_actor::envs::bipedal_walker::{BipedalWalker, BipedalWalkerConfig};
use devvfs_actor::envs::rng::NumpyRng;
use devvfs_actor::envs::{Action, Env};
use std::time::Instant;
#[test]
fn bench() {
    for hardcore in [false, true] {
        let mut best = 0f64;
        for _rep in 0..5 {
            let mut env = BipedalWalker::make(BipedalWalkerConfig { hardcore }).unwrap();
            let mut obs = vec![0f32; 24];
            let mut rng = NumpyRng::from_seed(1);
            let n = 10000;
            let acts: Vec<[f32; 4]> = (0..n).map(|_| [0; 4].map(|_: i32| rng.uniform(-1.0, 1.0) as f32)).collect();
            env.reset(Some(0), &mut obs).unwrap();
            let t = Instant::now();
            for a in &acts {
                let s = env.step(Action::Continuous(a), &mut obs).unwrap();
                if s.terminated || s.truncated { env.reset(None, &mut obs).unwrap(); }
            }
            best = best.max(n as f64 / t.elapsed().as_secs_f64());
        }
        eprintln!("hardcore={hardcore} step (random actions, auto-reset): best of 5: {best:.0} steps/s");
    }
}
