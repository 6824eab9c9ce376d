//! End to end over the real binaries on 127.0.0.1: a DDQN selector run over the carriers
//! (`learner --algo ddqn --skill ...` and two `actor --transport grpc` processes) on CartPole-v1
//! with two hand-made PPO skills (always push left / always push right, their critics reading
//! the pole), written as real PPO checkpoints on this filesystem. The actors step option
//! environments and push SMDP transitions (tau = t_option steps per option); the greedy
//! selector must balance the pole far longer than a random choice of skills. The skills'
//! files travel as run artifacts: an actor that cannot see the learner's skill directory (its
//! own mount namespace, a tmpfs over it) trains from its verified cache.

use std::path::{Path, PathBuf};
use std::process::Command;

use devvfs_algos::selector::evaluate_selector;
use devvfs_algos::{NetworkConfig, Ppo, PpoConfig};
use devvfs_core::Space;
use devvfs_e2e::{bin, test_dir, Carrier, Cluster, LearnerArgs, Proc, S};
use devvfs_proto::v1::learner_client::LearnerClient;
use devvfs_proto::v1::{ArtifactRequest, RegisterRequest};
use devvfs_transport::artifacts::{file_sha256, sha256_hex};
use tonic::Code;
use devvfs_nets::fixtures::set_weights;
use devvfs_nets::{Activation, Rng};
use devvfs_sampling::SelectorSpec;

const T_OPTION: u32 = 2;
/// The selector's discount per task step (option layer and DDQN alike).
const GAMMA: f64 = 0.9;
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
    // Table C.3 but for three fields, as a test of the runtime needs a selector that learns
    // whatever the actors' timing: C.3's replay of 2000 transitions forgets the skill it
    // stopped choosing once epsilon reaches its end (0), and the greedy selector collapsed to
    // one skill (mean 9-30) in 2-3 of 6-8 runs at any gamma tried (0.999, 0.99, 0.95); a replay
    // holding the whole run with gamma 0.99 still failed 1-2 of 6-10 runs beside two busy
    // loops (learning slower under staler actors). This one (gamma 0.9, replay 10000, epsilon
    // to 0.05) passed 25 of 25 (20 beside two busy loops, greedy means 100.7-500).
    let discount = format!(r#"{{"gamma": {GAMMA}}}"#);
    let ddqn = format!(r#"{{"gamma": {GAMMA}, "replay_buffer_size": 10000, "epsilon_end": 0.05}}"#);
    let args = ["--algo", "ddqn", "--env", "CartPole-v1", "--skill", &l, "--skill", &r, "--t-option", &T_OPTION.to_string(), "--options-json", &discount, "--ddqn-json", &ddqn, "--domain", "lunar_lander", "--seed", &seed, "--steps", "4000", "--eval-episodes", "10", "--checkpoint-every", "100000"];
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
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let greedy = summary["eval_mean"].as_f64().unwrap();
    // Each evaluation episode recorded, seeded as devvfs-train-selector seeds them.
    let recordings: Vec<&str> = summary["recordings"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
    assert_eq!(recordings.len(), 10, "{summary}");
    assert!(recordings[0].ends_with("recordings/eval-seed-1000000.mcap") && recordings.iter().all(|r| Path::new(r).is_file()), "{recordings:?}");
    let spec = SelectorSpec::from_json(&format!(
        r#"{{"skills":[{{"name":"left","checkpoint":{:?}}},{{"name":"right","checkpoint":{:?}}}],"options":{{"t_option":{T_OPTION},"gamma":{GAMMA}}}}}"#,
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
        summary["eval_returns"],
        t0.elapsed().as_secs_f64()
    );
    // Measured: random skills (each option pushes one way for 2 steps) drop the pole after
    // about 17 task steps (50 episodes), always-left / always-right after about 9; holding it
    // up needs the pole-reading choice the selector must learn from Z. Greedy means measured
    // for learner seeds 1-20 (DEVVFS_SEED; the runs are not deterministic): 100.7-500 (Z reads
    // only the pole, so a learned selector still lets the cart drift off the track after
    // 100-200 steps). 4x random (about 69) leaves room below the worst of those while failing
    // any selector that ignores Z.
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
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["eval_episodes"].as_array().map(|e| e.len()), Some(2), "{summary}");
    let _ = std::fs::remove_dir_all(&out);
}

/// `sh -c` script run under `unshare -m`: an empty tmpfs over `$1` (in this mount namespace
/// only), then `$2...`.
const HIDE_THEN_EXEC: &str = r#"mount -t tmpfs none "$1" || exit 97; shift; exec "$@""#;

/// Raw gRPC calls on a fresh connection: Register, then GetArtifact for the names given (with
/// the registered actor id, or `actor` when given); each a status or the artifact's bytes.
fn raw_calls(url: &str, actor: Option<u64>, names: &[&str]) -> (devvfs_proto::v1::RunAssignment, Vec<Result<Vec<u8>, tonic::Status>>) {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let mut client = LearnerClient::connect(url.to_string()).await.unwrap();
        let reg = RegisterRequest { actor_name: "raw".into(), protocol_version: devvfs_proto::PROTOCOL_VERSION, ..Default::default() };
        let a = client.register(reg).await.unwrap().into_inner();
        let mut out = Vec::new();
        for name in names {
            let req = ArtifactRequest { run_id: a.run_id.clone(), actor_id: actor.unwrap_or(a.actor_id), name: name.to_string() };
            let r = async {
                let mut stream = client.get_artifact(req).await?.into_inner();
                let mut data = Vec::new();
                while let Some(c) = stream.message().await? {
                    assert_eq!(c.offset, data.len() as u64, "chunks in order");
                    data.extend_from_slice(&c.data);
                }
                Ok(data)
            };
            out.push(r.await);
        }
        (a, out)
    })
}

#[test]
fn skills_travel_to_an_actor_that_cannot_see_them() {
    let t0 = std::time::Instant::now();
    let out = test_dir("selector-artifacts");
    let skills = out.join("skills");
    std::fs::create_dir_all(&skills).unwrap();
    let (left, right) = (write_skill(&skills, "skill-left", 0, -1.0), write_skill(&skills, "skill-right", 1, 1.0));
    // The actor's view: is the skill directory hidden from a process in its own mount namespace?
    let probe = Command::new("unshare").args(["-m", "sh", "-c", HIDE_THEN_EXEC, "sh"]).arg(&skills).args(["test", "!", "-e"]).arg(left.join("meta.json")).output();
    match probe {
        Err(e) => return eprintln!("SKIPPED: cannot run unshare: {e}"),
        Ok(o) if o.status.code() == Some(1) => panic!("a tmpfs over {} still shows the skills", skills.display()),
        Ok(o) if !o.status.success() => return eprintln!("SKIPPED: unshare -m with a tmpfs mount is not permitted here ({:?}: {})", o.status, String::from_utf8_lossy(&o.stderr).trim()),
        Ok(_) => {}
    }
    let (l, r) = (format!("left={}", left.display()), format!("right={}", right.display()));
    let args = ["--algo", "ddqn", "--env", "CartPole-v1", "--skill", &l, "--skill", &r, "--t-option", "2", "--seed", "1", "--steps", "1200", "--ddqn-json", r#"{"learning_starts": 200}"#, "--checkpoint-every", "100000"];
    let mut c = Cluster::start(&out, LearnerArgs::new(&args), &[], Carrier::Grpc);

    // The manifest: both files of both skills, with their sizes and SHA-256.
    let files = |dir: &Path| -> Vec<(String, Vec<u8>)> { ["model.safetensors", "meta.json"].iter().map(|f| (f.to_string(), std::fs::read(dir.join(f)).unwrap())).collect() };
    let want: Vec<(String, String, u64)> = [("left", &left), ("right", &right)]
        .iter()
        .flat_map(|(k, dir)| files(dir).into_iter().map(move |(f, d)| (format!("skills/{k}/{f}"), sha256_hex(&d), d.len() as u64)))
        .collect();
    let (a, got) = raw_calls(&c.url, None, &["skills/left/model.safetensors", "skills/nope/meta.json"]);
    let mut manifest: Vec<(String, String, u64)> = a.artifacts.iter().map(|i| (i.name.clone(), i.sha256.clone(), i.size)).collect();
    manifest.sort();
    let mut sorted = want.clone();
    sorted.sort();
    assert_eq!(manifest, sorted);
    assert_eq!(got[0].as_ref().expect("the weights"), &std::fs::read(left.join("model.safetensors")).unwrap());
    let unknown = got[1].as_ref().expect_err("an unknown name is refused");
    assert!(unknown.code() == Code::InvalidArgument && unknown.message().contains("no artifact named \"skills/nope/meta.json\""), "{unknown:?}");
    let (_, got) = raw_calls(&c.url, Some(999_999), &["skills/left/meta.json"]);
    let stranger = got[0].as_ref().expect_err("an unregistered actor is refused");
    assert!(stranger.code() == Code::NotFound && stranger.message().contains("not registered"), "{stranger:?}");

    // The actor, with the skill directory hidden: it can only train on the served copies.
    let cache = out.join("cache");
    let actor = bin("actor");
    let mut argv: Vec<&str> = vec!["-m", "sh", "-c", HIDE_THEN_EXEC, "sh", skills.to_str().unwrap(), actor.to_str().unwrap()];
    argv.extend(["--learner", c.url.as_str(), "--name", "hidden", "--transport", "grpc", "--cache-dir", cache.to_str().unwrap()]);
    c.actors.push(Proc::spawn_cmd(Path::new("unshare"), "actor-hidden", &argv, &out));
    c.learner_finishes(90 * S);
    c.actors_finish(20 * S);
    let lines = c.progress();
    let last = lines.last().expect("progress lines");
    assert!(lines.len() > 3 && last["update"].as_u64().unwrap() > lines[0]["update"].as_u64().unwrap(), "updates advance: {last}");
    let (n, taus) = (per_actor(last, "ingested"), per_actor(last, "ingested_steps"));
    assert_eq!(n.len(), 1, "the hidden actor's transitions were ingested: {n:?}");
    assert!(n[0].1 > 500 && taus[0].1 > n[0].1 * 3 / 2, "option transitions (tau 2): {n:?} over {taus:?}");

    // The cache: one directory per skill, holding exactly its two files with the served hashes.
    let mut cached: Vec<(String, String, u64)> = Vec::new();
    for d in std::fs::read_dir(&cache).unwrap() {
        let d = d.unwrap().path();
        let mut names: Vec<String> = std::fs::read_dir(&d).unwrap().map(|f| f.unwrap().file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        assert_eq!(names, ["meta.json", "model.safetensors"], "{}", d.display());
        for f in names {
            let (sha, size) = file_sha256(&d.join(&f)).unwrap();
            cached.push((f, sha, size));
        }
    }
    cached.sort();
    let mut served: Vec<(String, String, u64)> = want.iter().map(|(name, sha, size)| (name.rsplit('/').next().unwrap().to_string(), sha.clone(), *size)).collect();
    served.sort();
    assert_eq!(cached, served, "the cache holds the served files");
    let err = c.stderr("actor-hidden");
    assert!(err.matches("artifact fetched into the cache").count() == 4, "{err}");
    eprintln!("skills over artifacts: {} updates, ingested {n:?} / steps {taus:?}, {:.1}s", last["update"], t0.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&out);
}
