//! Record -> replay round trips on real environments with real PPO checkpoints: CartPole-v1
//! (briefly trained), LunarLander-v3 and Humanoid-v5 (freshly initialised policies), a
//! selector-style episode through `EpisodeRecorder`, a selector episode recorded inside the
//! option layer (`TaskRecording`), tampered and damaged recordings.

use std::path::{Path, PathBuf};

use devvfs_envs::registry;
use devvfs_sampling::options::Skill;
use devvfs_algos::presets;
use devvfs_algos::{NetworkConfig, PpoConfig, Trainer};
use devvfs_sampling::RunConfig;
use devvfs_nets::Rng;
use devvfs_telemetry::record::{read_recording, record_episode, write_recording, EpisodeRecorder, RecordEpisode, RecordingMeta, StepExtra};
use devvfs_telemetry::replay::{filmstrip_size, replay, ReplayOptions, ReplayStart};
use devvfs_telemetry::plot::COLORS;
use devvfs_telemetry::TelemetryError;
use devvfs_core::fixtures::assert_png;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("devvfs-replay-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A PPO checkpoint of `env_id` after `updates` updates.
fn checkpoint(env_id: &str, ppo: PpoConfig, run: RunConfig, updates: usize, dir: &Path) -> PathBuf {
    let id = env_id.to_string();
    let mut t = Trainer::new(move || registry::make(&id), ppo, run).unwrap();
    for _ in 0..updates {
        t.step().unwrap();
    }
    let ck = dir.join("ck");
    t.checkpoint().unwrap().save(&ck).unwrap();
    ck
}

/// A CartPole-v1 checkpoint of the zoo preset (seed `seed`) after `updates` updates.
fn cartpole_checkpoint(seed: u64, updates: usize, dir: &Path) -> PathBuf {
    let (ppo, run) = presets::cartpole(seed);
    checkpoint("CartPole-v1", ppo, run, updates, dir)
}

/// Two skills, "balance" and "copy", both the policy and critic of checkpoint `ck`.
fn two_skills(ck: &Path) -> Vec<Skill> {
    ["balance", "copy"].iter().map(|n| Skill::load_dir(n, ck, None).unwrap()).collect()
}

/// The filmstrip at `path`: `frames` frames of `w` x `h`, `per_row` to a row, with at least
/// `colours` colours and `known` pixels of the first frame (the episode's start) as given,
/// and the first frame's time label (dark text on a white box at the top left).
fn assert_filmstrip(path: &Path, (frames, per_row, w, h): (usize, usize, usize, usize), colours: usize, known: &[((usize, usize), [u8; 3])]) {
    let label = [((3, 3), [255; 3]), ((6, 6), [20; 3])];
    assert_png(path, filmstrip_size(frames, per_row, w, h), colours, &[&label[..], known].concat());
}

/// A replay's line plot: 800x450, white at the corner, grid, axes, labels and the first
/// series' colour on it.
fn assert_plot(path: &Path) {
    let p = assert_png(path, (800, 450), 4, &[((0, 0), [255; 3])]);
    assert!(p.count(COLORS[0]) > 0, "{}: {p:?}", path.display());
}

fn no_video() -> ReplayOptions {
    ReplayOptions { video: false, ..ReplayOptions::default() }
}

#[test]
fn cartpole_round_trip_and_tampering() {
    let dir = tmp("cartpole");
    let ck = cartpole_checkpoint(0, 3, &dir);
    let mcap = dir.join("ep.mcap");
    let s = record_episode(&RecordEpisode { checkpoint: ck.clone(), env_id: "CartPole-v1".into(), seed: 3, out: mcap.clone(), max_steps: None, goal: None }).unwrap();
    assert!(s.steps >= 8 && s.terminated != s.truncated, "{s:?}");
    let rec = read_recording(&mcap).unwrap();
    assert_eq!(rec.meta.env_id, "CartPole-v1");
    assert_eq!(rec.meta.reset_seed, Some(3));
    assert_eq!(rec.meta.policy.as_deref(), Some(ck.display().to_string().as_str()));
    assert_eq!(rec.steps.len() as u64, s.steps);
    assert_eq!(rec.summary.episode_return, rec.steps.iter().map(|x| x.reward).sum::<f64>());
    assert!(rec.steps.iter().all(|x| x.state.is_some() && x.value.is_some()));

    let out = dir.join("replay");
    let r = replay(&mcap, &out, no_video()).unwrap();
    assert!(r.matches, "{r:?}");
    assert_eq!((r.steps, r.max_obs_diff, r.max_reward_diff, r.max_state_diff), (s.steps, 0.0, 0.0, Some(0.0)));
    assert_eq!(r.start, ReplayStart::RecordedState);
    assert_eq!(r.replayed_return, s.episode_return);
    // CartPole: white sky, the black track along row 299, black cart, brown pole, blue axle.
    assert_filmstrip(&r.filmstrip, (8, 4, 600, 400), 4, &[((599, 0), [255; 3]), ((0, 299), [0; 3]), ((599, 299), [0; 3])]);
    for p in &r.plots {
        assert_plot(p);
    }
    let names: Vec<_> = r.plots.iter().map(|p| p.file_name().unwrap().to_str().unwrap().to_string()).collect();
    for want in ["reward.png", "return.png", "actions.png", "value.png"] {
        assert!(names.iter().any(|n| n == want), "{names:?}");
    }
    assert!(r.video.is_none());

    // A changed reward, then a changed observation, no longer match, at that step.
    let mut bad = rec.clone();
    bad.steps[4].reward += 0.5;
    let p = dir.join("reward.mcap");
    write_recording(&p, &bad).unwrap();
    let r = replay(&p, &dir.join("r1"), no_video()).unwrap();
    assert!(!r.matches);
    assert_eq!((r.first_mismatch, r.max_reward_diff, r.max_obs_diff), (Some(5), 0.5, 0.0));
    let mut bad = rec.clone();
    bad.steps[6].obs[2] += 1e-3;
    let p = dir.join("obs.mcap");
    write_recording(&p, &bad).unwrap();
    let r = replay(&p, &dir.join("r2"), no_video()).unwrap();
    assert!(!r.matches && r.first_mismatch == Some(7) && (r.max_obs_diff - 1e-3).abs() < 1e-6, "{r:?}");
    // A different recorded action changes what follows.
    let mut bad = rec.clone();
    bad.steps[0].action[0] = 1.0 - bad.steps[0].action[0];
    let p = dir.join("action.mcap");
    write_recording(&p, &bad).unwrap();
    assert!(!replay(&p, &dir.join("r3"), no_video()).unwrap().matches);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn lunar_lander_replays_from_its_seed() {
    let dir = tmp("lunar");
    let (ppo, run) = presets::lunar_lander(0);
    let ck = checkpoint("LunarLander-v3", ppo, run, 0, &dir);
    let mcap = dir.join("ep.mcap");
    let s = record_episode(&RecordEpisode { checkpoint: ck, env_id: "LunarLander-v3".into(), seed: 11, out: mcap.clone(), max_steps: Some(400), goal: None }).unwrap();
    assert!(s.steps > 20, "{s:?}");
    let r = replay(&mcap, &dir.join("replay"), ReplayOptions { filmstrip_frames: 6, per_row: 3, video: false, ..ReplayOptions::default() }).unwrap();
    assert!(r.matches, "{r:?}");
    assert_eq!(r.start, ReplayStart::ResetSeed(11));
    assert_eq!((r.max_obs_diff, r.max_reward_diff, r.max_state_diff), (0.0, 0.0, Some(0.0)));
    // LunarLander: black sky over the white moon, the purple lander, yellow flags.
    assert_filmstrip(&r.filmstrip, (6, 3, 600, 400), 5, &[((590, 10), [0; 3]), ((2, 399), [255; 3])]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn humanoid_replays_from_its_recorded_state() {
    let dir = tmp("humanoid");
    let ppo = PpoConfig {
        network: NetworkConfig { hidden: vec![64, 64], critic_hidden: None, activation: devvfs_nets::Activation::Tanh, goal: None, log_std_init: 0.0 },
        ..PpoConfig::default()
    };
    let ck = checkpoint("Humanoid-v5", ppo, RunConfig { num_envs: 1, seed: 2, ..RunConfig::default() }, 0, &dir);
    let mcap = dir.join("ep.mcap");
    let s = record_episode(&RecordEpisode { checkpoint: ck, env_id: "Humanoid-v5".into(), seed: 5, out: mcap.clone(), max_steps: Some(30), goal: None }).unwrap();
    assert!(s.steps > 5, "{s:?}");
    let rec = read_recording(&mcap).unwrap();
    assert!(rec.steps[0].info.contains_key("x_position"), "{:?}", rec.steps[0].info.keys());
    assert_eq!(rec.meta.action_space.flat_dim(), 17);
    let r = replay(&mcap, &dir.join("replay"), ReplayOptions { filmstrip_frames: 4, video: false, ..ReplayOptions::default() }).unwrap();
    assert!(r.matches, "{r:?}");
    assert_eq!(r.start, ReplayStart::RecordedState);
    assert_eq!((r.max_obs_diff, r.max_reward_diff, r.max_state_diff), (0.0, 0.0, Some(0.0)));
    // Humanoid: pale sky over a green floor, the body's geoms in between.
    assert_filmstrip(&r.filmstrip, (4, 4, 400, 400), 5, &[((1, 1), [222, 230, 240]), ((399, 1), [222, 230, 240]), ((1, 399), [90, 110, 90])]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A selector's loop (skills chosen on Z(s) every T_option steps) recorded per task step.
#[test]
fn selector_episode_through_the_recorder() {
    let dir = tmp("selector");
    let ck = cartpole_checkpoint(1, 2, &dir);
    let mut env = registry::make("CartPole-v1").unwrap();
    let mut skills = two_skills(&ck);
    for s in &mut skills {
        s.bind(env.as_ref()).unwrap();
    }
    let mut meta = RecordingMeta::new(env.as_ref(), Some(4), None);
    meta.kind = "selector".into();
    meta.skills = vec!["balance".into(), "copy".into()];
    meta.t_option = Some(5);
    meta.state_every = 3;
    let mcap = dir.join("sel.mcap");
    let mut rec = EpisodeRecorder::create(&mcap, meta).unwrap();
    let mut obs = vec![0.0f32; 4];
    env.reset(Some(4), &mut obs).unwrap();
    rec.reset(env.as_ref(), &obs).unwrap();
    let mut rng = Rng::new(0);
    let (mut t, mut k) = (0u32, 0usize);
    loop {
        let z: Vec<f32> = skills.iter_mut().map(|s| s.value(&obs).unwrap()).collect();
        if t % 5 == 0 {
            k = (t / 5 % 2) as usize; // alternate skills, as a selector might
        }
        let a = skills[k].act(&obs, &mut rng, true).unwrap();
        let step = env.step(a, &mut obs).unwrap();
        rec.step(env.as_ref(), a, step, &obs, StepExtra { skill: Some(k as u32), vfs: &z, value: None }).unwrap();
        t += 1;
        if step.terminated || step.truncated || t >= 60 {
            break;
        }
    }
    rec.finish().unwrap();
    let back = read_recording(&mcap).unwrap();
    assert_eq!(back.steps[0].vfs.len(), 2);
    assert_eq!(back.steps[5].skill, Some(1));
    assert!(back.steps[0].state.is_none() && back.steps[2].state.is_some());
    let r = replay(&mcap, &dir.join("replay"), no_video()).unwrap();
    assert!(r.matches, "{r:?}");
    let names: Vec<_> = r.plots.iter().map(|p| p.file_name().unwrap().to_str().unwrap().to_string()).collect();
    assert!(names.contains(&"vfs.png".to_string()) && names.contains(&"skill.png".to_string()), "{names:?}");
    for p in &r.plots {
        assert_plot(p);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `TaskRecording` inside an `OptionEnv`: the option layer's own loop (through the
/// learner's `evaluate_selector`) records every task step with the chosen skill and Z(s), and
/// recording changes nothing about the episode.
#[test]
fn selector_recording_inside_the_option_layer() {
    use devvfs_envs::EnvError;
    use devvfs_sampling::options::{OptionConfig, OptionEnv};
    use devvfs_algos::selector::evaluate_selector;
    use devvfs_telemetry::TaskRecording;
    let dir = tmp("selector-layer");
    let ck = cartpole_checkpoint(3, 2, &dir);
    let skills = two_skills(&ck);
    let options = OptionConfig::new(7, 0.99);
    let alternate = || {
        let mut n = 0u32;
        move |_z: &[f32]| {
            n += 1;
            Ok(n % 2)
        }
    };
    let plain = || -> Result<OptionEnv, EnvError> { Ok(OptionEnv::new(registry::make("CartPole-v1")?, skills.clone(), options.clone())?) };
    let want = evaluate_selector(plain, alternate(), 1, 11).unwrap();
    let mcap = dir.join("layer.mcap");
    let meta = RecordingMeta::new(registry::make("CartPole-v1").unwrap().as_ref(), Some(11), Some(&ck));
    let rec = TaskRecording::create_selector(&mcap, meta, &skills, 7).unwrap();
    let recorded = || -> Result<OptionEnv, EnvError> {
        let inner = rec.wrap(registry::make("CartPole-v1")?, &skills).map_err(|e| EnvError::State(e.to_string()))?;
        Ok(OptionEnv::new(inner, skills.clone(), options.clone())?)
    };
    let mut choose = alternate();
    let got = evaluate_selector(
        recorded,
        |z| {
            let k = choose(z)?;
            rec.choose(k);
            Ok(k)
        },
        1,
        11,
    )
    .unwrap();
    assert_eq!(got, want, "recording changes nothing");
    let summary = rec.finish().unwrap();
    let back = read_recording(&mcap).unwrap();
    assert_eq!((back.meta.kind.as_str(), back.meta.t_option), ("selector", Some(7)));
    assert_eq!(back.meta.skills, ["balance", "copy"]);
    assert_eq!(summary.steps, want[0].taus.iter().map(|&t| t as u64).sum::<u64>());
    let mut values = skills.clone();
    for v in &mut values {
        v.bind(registry::make("CartPole-v1").unwrap().as_ref()).unwrap();
    }
    let (mut t, mut prev) = (0usize, back.reset.obs.clone());
    for (k, tau) in want[0].skills.iter().zip(&want[0].taus) {
        for s in &back.steps[t..t + *tau as usize] {
            assert_eq!(s.skill, Some(*k), "step {}", s.t);
            let z: Vec<f32> = values.iter_mut().map(|v| v.value(&prev).unwrap()).collect();
            assert_eq!(s.vfs, z, "step {}: Z(s) before the step", s.t);
            prev = s.obs.clone();
        }
        t += *tau as usize;
    }
    let r = replay(&mcap, &dir.join("replay"), no_video()).unwrap();
    assert!(r.matches, "{r:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn damaged_recordings_are_clear_errors() {
    let dir = tmp("damaged");
    let ck = cartpole_checkpoint(2, 0, &dir);
    let mcap = dir.join("ep.mcap");
    record_episode(&RecordEpisode { checkpoint: ck, env_id: "CartPole-v1".into(), seed: 0, out: mcap.clone(), max_steps: Some(50), goal: None }).unwrap();
    let bytes = std::fs::read(&mcap).unwrap();
    let out = dir.join("out");
    let mut cases: Vec<(String, Vec<u8>)> = vec![
        ("empty".into(), vec![]),
        ("not mcap".into(), b"hello, this is not an MCAP file at all".to_vec()),
        ("first 20 bytes".into(), bytes[..20].to_vec()),
    ];
    for frac in [0.25, 0.5, 0.9] {
        cases.push((format!("truncated to {frac}"), bytes[..(bytes.len() as f64 * frac) as usize].to_vec()));
    }
    for at in [bytes.len() / 3, bytes.len() / 2] {
        let mut b = bytes.clone();
        b[at] ^= 0xff;
        b[at + 1] ^= 0x55;
        cases.push((format!("bytes flipped at {at}"), b));
    }
    for (what, b) in cases {
        let p = dir.join("bad.mcap");
        std::fs::write(&p, &b).unwrap();
        let e = replay(&p, &out, no_video()).expect_err(&what);
        assert!(matches!(e, TelemetryError::Mcap { .. } | TelemetryError::Recording { .. }), "{what}: {e}");
        assert!(e.to_string().contains("bad.mcap"), "{what}: the error names the file: {e}");
    }
    // Any flipped byte: an error or (where no CRC covers it) the same episode, never a panic.
    let mut errors = 0;
    for at in (0..bytes.len()).step_by((bytes.len() / 300).max(1)) {
        let mut b = bytes.clone();
        b[at] ^= 0xa5;
        let p = dir.join("flip.mcap");
        std::fs::write(&p, &b).unwrap();
        match read_recording(&p) {
            Err(_) => errors += 1,
            Ok(r) => assert_eq!(r.steps.len(), 50, "byte {at}"),
        }
    }
    assert!(errors > 200, "{errors} of ~300 flips were errors");
    // A valid MCAP that is not a finished devvfs recording.
    let mut r = EpisodeRecorder::create(&dir.join("open.mcap"), RecordingMeta::new(registry::make("CartPole-v1").unwrap().as_ref(), Some(0), None)).unwrap();
    let env = registry::make("CartPole-v1").unwrap();
    assert!(r.step(env.as_ref(), devvfs_envs::Action::Discrete(0), devvfs_envs::Step { reward: 1.0, terminated: false, truncated: false }, &[0.0; 4], StepExtra::default()).is_err());
    drop(r);
    let e = read_recording(&dir.join("open.mcap")).unwrap_err();
    assert!(matches!(e, TelemetryError::Recording { .. }) && e.to_string().contains("reset"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
