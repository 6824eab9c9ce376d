//! End to end over the real binaries on 127.0.0.1: a DDQN selector run over the carriers
//! (`learner --algo ddqn --skill ...` and two `actor --transport grpc` processes) on CartPole-v1
//! with two hand-made PPO skills (always push left / always push right, their critics reading
//! the pole), written as real PPO checkpoints on this filesystem. The actors step option
//! environments and push SMDP transitions (tau = t_option steps per option); the greedy
//! selector must balance the pole far longer than a random choice of skills.

use std::path::{Path, PathBuf};

use devvfs_algos::selector::evaluate_selector;
use devvfs_algos::{NetworkConfig, Ppo, PpoConfig};
use devvfs_core::Space;
use devvfs_e2e::{test_dir, Carrier, Cluster, LearnerArgs, S};
use devvfs_nets::fixtures::set_weights;
use devvfs_nets::{Activation, Rng};
use devvfs_sampling::SelectorSpec;

const T_OPTION: u32 = 2;
/// Pole feature the critics read: `4 theta + theta_dot` (positive: the pole falls right).
const POLE: [f32; 4] = [0.0, 0.0, 4.0, 1.0];

/// A CartPole skill that always pushes `action` (logits +-5, deterministic), with the critic
/// `sign * tanh(4 theta + theta_dot)`: "right" values a pole falling right, "left" the opposite.
fn write_skill(dir: &Path, name: &str, action: usize, sign: f32) -> PathBuf {
    let network = NetworkConfig { hidden: vec![1], critic_hidden: Some(vec![1]), activation: Activation::Tanh, goal: None, log_std_init: 0.0 };
    let obs = Space::Box { low: vec![-5.0; 4], high: vec![5.0; 4] };
    let ppo = Ppo::new(PpoConfig { network, ..PpoConfig::default() }, obs, Space::Discrete { n: 2 }, 1).unwrap();
    let mut ck = ppo.checkpoint(serde_json::json!({})).unwrap();
    let mut logits = vec![-5.0, -5.0];
    logits[action] = 5.0;
    set_weights(
        &mut ck,
        &[
            ("actor.base.0.weight", vec![0.0; 4]),
            ("actor.base.0.bias", vec![0.0]),
            ("actor.head.weight", vec![0.0, 0.0]),
            ("actor.head.bias", logits),
            ("critic.base.0.weight", POLE.to_vec()),
            ("critic.base.0.bias", vec![0.0]),
            ("critic.head.weight", vec![sign]),
            ("critic.head.bias", vec![0.0]),
        ],
    );
    let path = dir.join(name);
    ck.save(&path).unwrap();
    path
}

fn per_actor(line: &serde_json::Value, key: &str) -> Vec<(String, u64)> {
    line[key].as_object().map(|m| m.iter().map(|(k, v)| (k.clone(), v.as_u64().unwrap_or(0))).collect()).unwrap_or_default()
}

#[test]
fn ddqn_selector_trains_over_grpc_with_option_transitions() {
    let t0 = std::time::Instant::now();
    let out = test_dir("selector-runtime");
    let (left, right) = (write_skill(&out, "skill-left", 0, -1.0), write_skill(&out, "skill-right", 1, 1.0));
    let seed = std::env::var("DEVVFS_SEED").unwrap_or_else(|_| "1".into());
    let (l, r) = (format!("left={}", left.display()), format!("right={}", right.display()));
    let args = ["--algo", "ddqn", "--env", "CartPole-v1", "--skill", &l, "--skill", &r, "--t-option", &T_OPTION.to_string(), "--domain", "lunar_lander", "--seed", &seed, "--steps", "4000", "--eval-episodes", "10", "--checkpoint-every", "100000"];
    let mut c = Cluster::start(&out, LearnerArgs::new(&args), &["a", "b"], Carrier::Grpc);
    c.learner_finishes(120 * S);
    c.actors_finish(20 * S);
    let lines = c.progress();
    let last = lines.last().expect("progress lines");
    // The budget counts decisions (transitions), as devvfs-train-selector's --steps does; the
    // task steps they span are about T_OPTION times as many.
    let (transitions, steps) = (last["transitions"].as_u64().unwrap(), last["steps"].as_u64().unwrap());
    assert!(transitions <= 4000 && transitions > 3900, "{last}");
    assert!(steps > transitions * 3 / 2, "options of {T_OPTION} task steps: {steps} steps over {transitions} transitions");
    // Both actors' transitions went into replay, each spanning more than one task step.
    let (n, taus) = (per_actor(last, "ingested"), per_actor(last, "ingested_steps"));
    assert_eq!(n.len(), 2, "two actors ingested: {n:?}");
    for ((id, k), (id2, s)) in n.iter().zip(&taus) {
        assert_eq!(id, id2);
        assert!(*k > 200 && *s > k * 3 / 2, "actor {id}: {k} transitions over {s} task steps");
    }

    // Greedy selector (the learner's evaluation) against a uniformly random choice of skills
    // over the same option environments and seeds.
    let eval: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    let greedy = eval["greedy_mean_return"].as_f64().unwrap();
    let spec = SelectorSpec::from_json(&format!(
        r#"{{"skills":[{{"name":"left","checkpoint":{:?}}},{{"name":"right","checkpoint":{:?}}}],"options":{{"t_option":{T_OPTION},"gamma":0.999}}}}"#,
        left.display().to_string(),
        right.display().to_string()
    ))
    .unwrap();
    let mut rng = Rng::new(7);
    let random = evaluate_selector(spec.maker("CartPole-v1").unwrap(), |_| Ok(rng.below(2) as u32), 50, 1_000_000).unwrap();
    let mean = |eps: &[devvfs_algos::selector::SelectorEpisode]| eps.iter().map(|e| e.task_return).sum::<f64>() / eps.len() as f64;
    let random_mean = mean(&random);
    let always: Vec<f64> = (0..2).map(|k| mean(&evaluate_selector(spec.maker("CartPole-v1").unwrap(), |_| Ok(k), 10, 1_000_000).unwrap())).collect();
    eprintln!(
        "selector over gRPC (seed {seed}): greedy mean {greedy:.1} ({}), random skills {random_mean:.1}, always left/right {always:?}, ingested {n:?} / steps {taus:?}, {:.1}s",
        eval["returns"],
        t0.elapsed().as_secs_f64()
    );
    // Measured: random skills (each option pushes one way for 2 steps) drop the pole after
    // about 17 task steps (50 episodes), always-left / always-right after about 9; holding it
    // up needs the pole-reading choice the selector must learn from Z. Greedy means measured
    // for learner seeds 1-6 (DEVVFS_SEED): 500, 105.3, 156.8, 177.6, 186.8, 124.2 (Z reads only
    // the pole, so a learned selector still lets the cart drift off the track after 100-200
    // steps). 4x random (about 69) leaves room below the worst of those while failing any
    // selector that ignores Z.
    assert!(always.iter().all(|&a| a < 30.0), "a single skill cannot balance the pole: {always:?}");
    assert!(greedy > 4.0 * random_mean, "greedy {greedy} vs random {random_mean}");
    let _ = std::fs::remove_dir_all(&out);
}

/// SIGTERM checkpoints a selector run with its skills and options; `--resume` (no `--skill`)
/// serves option environments again: the resumed run's transitions still span T_OPTION steps.
#[test]
fn selector_run_resumes_with_its_skills() {
    let out = test_dir("selector-resume");
    let (left, right) = (write_skill(&out, "skill-left", 0, -1.0), write_skill(&out, "skill-right", 1, 1.0));
    let (l, r) = (format!("left={}", left.display()), format!("right={}", right.display()));
    let args = ["--algo", "ddqn", "--env", "CartPole-v1", "--skill", &l, "--skill", &r, "--t-option", "2", "--seed", "3", "--steps", "10000000", "--checkpoint-every", "100000"];
    let mut c = Cluster::start(&out, LearnerArgs::new(&args), &["a"], Carrier::Grpc);
    let before = c.stop_when(60 * S, "3 updates", |s| s.updates >= 3).last().expect("progress lines")["transitions"].as_u64().unwrap();
    let budget = (before + 500).to_string();
    c.resume(LearnerArgs::new(&["--steps", &budget, "--eval-episodes", "2"]), &["resumed"], Carrier::Grpc);
    c.learner_finishes(60 * S);
    c.actors_finish(20 * S);
    let last = c.progress().last().cloned().unwrap();
    let (n, taus) = (per_actor(&last, "ingested"), per_actor(&last, "ingested_steps"));
    assert!(last["transitions"].as_u64().unwrap() > before, "{last}");
    // The resumed process counts only its own ingestion: options of 2 steps again.
    let (k, s): (u64, u64) = (n.iter().map(|x| x.1).sum(), taus.iter().map(|x| x.1).sum());
    assert!(k > 0 && s > k * 3 / 2, "{k} transitions over {s} task steps after the resume");
    let eval: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    assert_eq!(eval["episodes"].as_array().map(|e| e.len()), Some(2), "{eval}");
    let _ = std::fs::remove_dir_all(&out);
}
