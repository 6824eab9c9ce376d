//! VFS selectors learn the right skill order on a toy corridor: two hand-made PPO skills (A:
//! start -> waypoint, B: waypoint -> goal, goal-conditioned), written as real PPO checkpoints
//! and loaded back through the option layer; the greedy DDQN and PPO selectors must run A then
//! B and reach the goal, and Z(s) must be the frozen critics' outputs.

use devvfs_core::Space;
use std::path::{Path, PathBuf};
use std::time::Instant;

use devvfs_envs::{Action, Env, EnvError, TimeLimit};
use devvfs_sampling::options::{option_tau, OptionConfig, OptionEnv, SelectorObservation, Skill};
use devvfs_sampling::RunConfig;
use devvfs_algos::presets::DomainPresets;
use devvfs_algos::selector::{evaluate_selector, greedy_q, ppo_mode, DdqnSelector, Domain, PpoSelector, SelectorEpisode};
use devvfs_sampling::q_values;
use devvfs_algos::toy::Corridor;
use devvfs_algos::{NetworkConfig, Ppo, PpoConfig};
use devvfs_nets::fixtures::set_weights;
use devvfs_nets::{Activation, Checkpoint, GoalConfig, RunningMeanStd};

// ---- the toy task --------------------------------------------------------------------------

// `Corridor`: x from ~0 to the waypoint x = 1 (skill A), then to the goal x >= 1.9 (skill B);
// reward only at the goal; a pit at x <= -1 and a 40-step deadline end the episode as failures.
// With T_option = 20 the only way to the goal is A (20 steps to the waypoint) then B (9 steps);
// B first falls into the pit, A twice misses the deadline.
const T_OPTION: u32 = 20;
const GOAL_B: f32 = 2.0;

fn make_task() -> Box<dyn Env> {
    Box::new(Corridor::make())
}

fn make_task_limited(limit: u64) -> Box<dyn Env> {
    Box::new(TimeLimit::new(Corridor::new(), limit))
}

// ---- hand-made skills, written as PPO checkpoints ------------------------------------------

fn boxed(d: usize, lo: f32, hi: f32) -> Space {
    Space::Box { low: vec![lo; d], high: vec![hi; d] }
}

/// The skills' checkpoints, hand-made but in the exact format `Ppo::checkpoint` /
/// `Trainer::checkpoint` write.
///
/// Skill A (observation normalised with mean 0.5, var 0.25, so z = 2x - 1):
/// actor mean tanh(5(1 - x)) = tanh(2.5 - 2.5z): drives x to the waypoint and stays;
/// critic 0.5 tanh(3(x + 0.9)) - 0.5 tanh(3(x - 0.9)): high left of the waypoint.
///
/// Skill B (goal-conditioned, goal g = 2 appended, no normalisation):
/// actor mean tanh(10(x - 0.6)) + 0.5 tanh(g - 2): to the goal from beyond x = 0.6, into the
/// pit from before it; critic 0.5 tanh(4x - 2.8) + 0.3 tanh(0.5 g) + 0.5: high near the waypoint.
fn write_skills(dir: &Path) -> (PathBuf, PathBuf) {
    let net = |hidden: &[usize], critic: &[usize], goal| NetworkConfig { hidden: hidden.to_vec(), critic_hidden: Some(critic.to_vec()), activation: Activation::Tanh, goal, log_std_init: 0.0 };
    // Skill A.
    let cfg = PpoConfig { network: net(&[1], &[2], None), ..PpoConfig::default() };
    let ppo = Ppo::new(cfg, boxed(1, -3.0, 3.0), boxed(1, -1.0, 1.0), 1).unwrap();
    let mut ck = ppo.checkpoint(serde_json::json!({ "run": RunConfig { normalize_obs: true, ..RunConfig::default() } })).unwrap();
    set_weights(
        &mut ck,
        &[
            ("actor.base.0.weight", vec![-2.5]),
            ("actor.base.0.bias", vec![2.5]),
            ("actor.head.weight", vec![1.0]),
            ("actor.head.bias", vec![0.0]),
            ("log_std", vec![-1.0]),
            ("critic.base.0.weight", vec![1.5, 1.5]),
            ("critic.base.0.bias", vec![4.2, -1.2]),
            ("critic.head.weight", vec![0.5, -0.5]),
            ("critic.head.bias", vec![0.0]),
        ],
    );
    let norm = RunningMeanStd { mean: vec![0.5], var: vec![0.25], count: 1000.0, clip: 10.0, eps: 1e-8 };
    ck.add_normalizer("obs_norm.", &norm);
    ck.meta["obs_norm"] = serde_json::json!({ "clip": 10.0, "eps": 1e-8 });
    let a = dir.join("skill-a");
    ck.save(&a).unwrap();
    // Skill B.
    let cfg = PpoConfig { network: net(&[1], &[1], Some(GoalConfig { dim: 1, hidden: vec![1] })), ..PpoConfig::default() };
    let ppo = Ppo::new(cfg, boxed(2, -3.0, 3.0), boxed(1, -1.0, 1.0), 2).unwrap();
    let mut ck = ppo.checkpoint(serde_json::json!({})).unwrap();
    set_weights(
        &mut ck,
        &[
            ("actor.base.0.weight", vec![10.0]),
            ("actor.base.0.bias", vec![-6.0]),
            ("actor.goal.0.weight", vec![1.0]),
            ("actor.goal.0.bias", vec![-2.0]),
            ("actor.head.weight", vec![1.0, 0.5]),
            ("actor.head.bias", vec![0.0]),
            ("log_std", vec![-1.0]),
            ("critic.base.0.weight", vec![4.0]),
            ("critic.base.0.bias", vec![-2.8]),
            ("critic.goal.0.weight", vec![0.5]),
            ("critic.goal.0.bias", vec![0.0]),
            ("critic.head.weight", vec![0.5, 0.3]),
            ("critic.head.bias", vec![0.5]),
        ],
    );
    let b = dir.join("skill-b");
    ck.save(&b).unwrap();
    (a, b)
}

struct Fixture {
    dir: PathBuf,
    skills: Vec<Skill>,
}

impl Fixture {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("devvfs-selector-{tag}-{}", std::process::id()));
        let (a, b) = write_skills(&dir);
        let skills = vec![Skill::load_dir("A", &a, None).unwrap(), Skill::load_dir("B", &b, Some(vec![GOAL_B])).unwrap()];
        Fixture { dir, skills }
    }
    fn env(&self, config: &OptionConfig) -> Result<OptionEnv, EnvError> {
        Ok(OptionEnv::new(make_task(), self.skills.clone(), config.clone())?)
    }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.dir).ok();
    }
}

/// The selector tables' discount (per task step; an option is discounted by GAMMA^tau).
const GAMMA: f64 = 0.999;

fn options() -> OptionConfig {
    OptionConfig::new(T_OPTION, GAMMA)
}

/// Z at the two decision points of a successful episode: the start (seed 1000) and the
/// waypoint after skill A.
fn decision_points(fx: &Fixture) -> [Vec<f32>; 2] {
    let mut env = fx.env(&options()).unwrap();
    let mut z = vec![0.0f32; 2];
    env.reset(Some(1000), &mut z).unwrap();
    let start = z.clone();
    env.step(Action::Discrete(0), &mut z).unwrap();
    [start, z]
}

/// The selector policy's action probabilities at Z.
fn probs(policy: &devvfs_nets::ActorCritic, z: &[f32]) -> Vec<f32> {
    use devvfs_nets::burn::tensor::{activation::softmax, Tensor, TensorData};
    let x = Tensor::<2>::from_data(TensorData::new(z.to_vec(), [1, z.len()]), &devvfs_nets::inference_device());
    softmax(policy.actor.forward(x), 1).into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
}

/// The training seed (`DEVVFS_SELECTOR_SEED` overrides it, to check other seeds by hand).
fn seed(default: u64) -> u64 {
    std::env::var("DEVVFS_SELECTOR_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

fn success(eps: &[SelectorEpisode]) -> (usize, usize) {
    let reached = eps.iter().filter(|e| e.terminated && e.task_return > 0.5).count();
    let in_order = eps.iter().filter(|e| e.skills == [0, 1] && e.task_return > 0.5).count();
    (reached, in_order)
}

// ---- tests ---------------------------------------------------------------------------------

/// Z(s) equals each frozen critic evaluated directly (the checkpoint loaded as a PPO learner,
/// its normaliser applied by hand, the goal appended by hand), and the hand-made closed forms.
#[test]
fn z_is_the_frozen_critics_values() {
    let fx = Fixture::new("z");
    let direct: Vec<(Ppo, Option<RunningMeanStd>)> = ["skill-a", "skill-b"]
        .iter()
        .map(|name| {
            let ck = Checkpoint::load(&fx.dir.join(name)).unwrap();
            let norm = ck.tensors.iter().any(|t| t.name == "obs_norm.mean").then(|| {
                let mut n = RunningMeanStd::new(1);
                ck.load_normalizer("obs_norm.", &mut n).unwrap();
                n
            });
            (Ppo::from_checkpoint(&ck).unwrap().0, norm)
        })
        .collect();
    let device = devvfs_nets::inference_device();
    let direct_z = |x: f32| -> [f32; 2] {
        let (a, na) = &direct[0];
        let mut xa = vec![x];
        na.as_ref().unwrap().normalize(&mut xa);
        let va = a.policy().values(&xa, &device).unwrap()[0];
        let vb = direct[1].0.policy().values(&[x, GOAL_B], &device).unwrap()[0];
        [va, vb]
    };
    let closed = |x: f64| -> [f64; 2] {
        let t = f64::tanh;
        [0.5 * t(3.0 * (x + 0.9)) - 0.5 * t(3.0 * (x - 0.9)), 0.5 * t(4.0 * x - 2.8) + 0.3 * t(0.5 * GOAL_B as f64) + 0.5]
    };
    let mut env = fx.env(&options()).unwrap();
    let mut z = [0.0f32; 2];
    let mut checked = 0;
    for seed in 0..3u64 {
        env.reset(Some(seed), &mut z).unwrap();
        for &k in &[0u32, 0, 1] {
            let x = env.task_obs()[0];
            let d = direct_z(x);
            let c = closed(x as f64);
            for j in 0..2 {
                assert!((z[j] - d[j]).abs() < 1e-6, "Z[{j}]({x}) = {} but the critic gives {}", z[j], d[j]);
                assert!((z[j] as f64 - c[j]).abs() < 1e-4, "Z[{j}]({x}) = {} but the closed form is {}", z[j], c[j]);
            }
            checked += 1;
            let step = env.step(Action::Discrete(k), &mut z).unwrap();
            assert!(env.last_tau() >= 1 && env.last_tau() <= T_OPTION);
            assert_eq!(option_tau(&env), env.last_tau());
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    assert!(checked >= 6);
    // Z(s) for arbitrary observations through `values`.
    for x in [-0.5f32, 0.0, 0.7, 1.0, 1.5] {
        env.values(&[x], &mut z).unwrap();
        let d = direct_z(x);
        assert!((z[0] - d[0]).abs() < 1e-6 && (z[1] - d[1]).abs() < 1e-6);
    }
}

/// The option layer's semantics: A then B reaches the goal with a discounted reward of
/// gamma^(tau - 1); B first falls into the pit; A twice misses the deadline; a time limit
/// inside an option cuts it short as a truncation.
#[test]
fn options_run_the_skills_for_t_option_steps() {
    let fx = Fixture::new("semantics");
    let mut env = fx.env(&options()).unwrap();
    let mut z = [0.0f32; 2];
    env.reset(Some(5), &mut z).unwrap();
    let s = env.step(Action::Discrete(0), &mut z).unwrap();
    assert_eq!((env.last_tau(), s.reward, s.terminated, s.truncated), (T_OPTION, 0.0, false, false));
    assert!((env.task_obs()[0] - 1.0).abs() < 0.01, "A stops at the waypoint: {}", env.task_obs()[0]);
    let s = env.step(Action::Discrete(1), &mut z).unwrap();
    let tau = env.last_tau();
    assert!(s.terminated && tau < T_OPTION, "B reaches the goal within an option (tau {tau})");
    assert!((s.reward - GAMMA.powi(tau as i32 - 1)).abs() < 1e-9, "reward {} for tau {tau}", s.reward);
    assert_eq!(env.last_option().task_return, 1.0);
    env.reset(Some(5), &mut z).unwrap();
    let s = env.step(Action::Discrete(1), &mut z).unwrap();
    assert!(s.terminated && s.reward == 0.0 && env.task_obs()[0] <= -1.0, "B from the start falls into the pit");
    env.reset(Some(5), &mut z).unwrap();
    env.step(Action::Discrete(0), &mut z).unwrap();
    let s = env.step(Action::Discrete(0), &mut z).unwrap();
    assert!(s.terminated && !s.truncated && s.reward == 0.0 && env.last_tau() == T_OPTION);
    let mut env = OptionEnv::new(make_task_limited(25), fx.skills.clone(), options()).unwrap();
    env.reset(Some(5), &mut z).unwrap();
    env.step(Action::Discrete(0), &mut z).unwrap();
    let s = env.step(Action::Discrete(1), &mut z).unwrap();
    assert!(s.truncated && !s.terminated && s.reward == 0.0 && env.last_tau() == 5, "{s:?} tau {}", env.last_tau());
    assert!(env.step(Action::Discrete(2), &mut z).is_err(), "action outside Discrete(2)");

    // Stochastic skills: state() / set_state() continue exactly.
    let mut env = fx.env(&OptionConfig { deterministic: false, seed: 3, ..options() }).unwrap();
    env.reset(Some(1), &mut z).unwrap();
    env.step(Action::Discrete(0), &mut z).unwrap();
    let st = env.state();
    let run = |env: &mut OptionEnv| {
        let mut z = [0.0f32; 2];
        let s = env.step(Action::Discrete(0), &mut z).unwrap();
        (z, s, env.task_obs()[0])
    };
    let first = run(&mut env);
    let mut other = fx.env(&OptionConfig { deterministic: false, seed: 99, ..options() }).unwrap();
    other.reset(Some(7), &mut z).unwrap();
    other.set_state(&st, &mut z).unwrap();
    assert_eq!(run(&mut other), first);
}

/// The ablation's selector observes the task's state instead of Z(s); the options themselves
/// are the same.
#[test]
fn a_state_observing_selector_sees_the_task_state() {
    let fx = Fixture::new("state-obs");
    let state = OptionConfig { observation: SelectorObservation::State, ..options() };
    let (mut vfs, mut raw) = (fx.env(&options()).unwrap(), fx.env(&state).unwrap());
    assert_eq!(raw.observation_space(), make_task().observation_space());
    assert_eq!(vfs.observation_space().flat_dim(), 2);
    let (mut z, mut s) = (vec![0.0f32; 2], vec![0.0f32; raw.observation_space().flat_dim()]);
    vfs.reset(Some(1000), &mut z).unwrap();
    raw.reset(Some(1000), &mut s).unwrap();
    assert_eq!(s, raw.task_obs());
    let mut expected = vec![0.0f32; 2];
    raw.values(&s, &mut expected).unwrap();
    assert_eq!(z, expected, "Z(s) is still there for the recordings");
    let (a, b) = (vfs.step(Action::Discrete(0), &mut z).unwrap(), raw.step(Action::Discrete(0), &mut s).unwrap());
    assert_eq!((a.reward, a.terminated, vfs.last_tau()), (b.reward, b.terminated, raw.last_tau()));
    assert_eq!(s, raw.task_obs());
    // JSON without the field is the thesis's VFS; `state` names the ablation.
    let parsed: OptionConfig = serde_json::from_str(&serde_json::to_string(&options()).unwrap()).unwrap();
    assert_eq!(parsed.observation, SelectorObservation::Vfs);
    assert!(!serde_json::to_string(&options()).unwrap().contains("observation"));
    assert!(serde_json::to_string(&state).unwrap().contains("\"observation\":\"state\""));
}

/// Skills that do not fit the task, and bad checkpoints, are errors naming both sides.
#[test]
fn mismatched_skills_are_errors() {
    let fx = Fixture::new("errors");
    let cartpole = devvfs_envs::registry::make("CartPole-v1").unwrap();
    let e = OptionEnv::new(cartpole, fx.skills.clone(), options()).err().unwrap().to_string();
    assert!(e.contains("\"A\"") && e.contains("CartPole-v1") && e.contains("Box(1)") && e.contains("Box(4)"), "{e}");
    let e = Skill::load_dir("B", &fx.dir.join("skill-b"), Some(vec![1.0, 2.0])).unwrap_err().to_string();
    assert!(e.contains("goal has 2 values") && e.contains("takes 1"), "{e}");
    let e = Skill::load_dir("B", &fx.dir.join("skill-b"), None).map(|mut s| s.bind(make_task().as_ref()).map(|_| ())).unwrap().unwrap_err().to_string();
    assert!(e.contains("Box(2)") && e.contains("Box(1)") && e.contains("Corridor1D-v0"), "{e}");
    assert!(Skill::load_dir("X", &fx.dir.join("missing"), None).is_err());
    let ck = Checkpoint::load(&fx.dir.join("skill-a")).unwrap();
    let mut other = ck.clone();
    other.meta["algorithm"] = "ddqn".into();
    assert!(Skill::from_checkpoint("A", &other, None).unwrap_err().to_string().contains("algorithm"));
    let mut huge = ck.clone();
    huge.meta["net"]["actor_hidden"] = serde_json::json!([1_000_000_000usize, 1_000_000_000usize]);
    let e = Skill::from_checkpoint("A", &huge, None).unwrap_err().to_string();
    assert!(e.contains("parameters"), "{e}");
    let mut cut = ck.clone();
    cut.tensors.retain(|t| t.name != "critic.head.bias");
    assert!(Skill::from_checkpoint("A", &cut, None).unwrap_err().to_string().contains("critic.head.bias"));
    let e = OptionEnv::new(make_task(), Vec::new(), options()).err().unwrap().to_string();
    assert!(e.contains("skills"), "{e}");
    assert!(OptionEnv::new(make_task(), fx.skills.clone(), OptionConfig::new(0, 0.99)).err().unwrap().to_string().contains("t_option"));
    // A selector whose gamma differs from the option layer's.
    let e = DdqnSelector::new(|| fx.env(&OptionConfig::new(T_OPTION, 0.99)), Domain::LunarLander.ddqn(), RunConfig { total_timesteps: 10, ..RunConfig::default() }).err().unwrap().to_string();
    assert!(e.contains("gamma"), "{e}");
}

/// The DDQN selector (Table C.3) learns A then B; untrained, it does not.
#[test]
fn ddqn_selector_learns_the_skill_order() {
    let fx = Fixture::new("ddqn");
    let started = Instant::now();
    let run = RunConfig { num_envs: 1, total_timesteps: 2000, seed: seed(11), ..RunConfig::default() };
    let mut sel = DdqnSelector::new(|| fx.env(&options()), Domain::LunarLander.ddqn(), run).unwrap();
    let untrained = sel.ddqn.policy();
    let before = success(&evaluate_selector(|| fx.env(&options()), greedy_q(&untrained), 20, 1000).unwrap());
    let [z_start, z_way] = decision_points(&fx);
    sel.run(0, |_| {}).unwrap();
    let train_s = started.elapsed().as_secs_f64();
    let policy = sel.ddqn.policy();
    let eps = evaluate_selector(|| fx.env(&options()), greedy_q(&policy), 20, 1000).unwrap();
    let (reached, in_order) = success(&eps);
    let device = devvfs_nets::inference_device();
    let (qs, qw) = (q_values(&policy, &z_start, &device).unwrap(), q_values(&policy, &z_way, &device).unwrap());
    eprintln!("ddqn selector: Q(start) = {qs:?}, Q(waypoint) = {qw:?}");
    eprintln!(
        "ddqn selector: {} options, {} task steps, {} episodes, train {train_s:.1}s; eval: goal {reached}/20, A-then-B {in_order}/20 (untrained {before:?})",
        sel.options(),
        sel.task_steps(),
        sel.episodes()
    );
    assert!(reached >= 19 && in_order >= 19, "{eps:?}");
    // Learnt values, not a lucky argmax: A-then-B is worth about gamma^28 ~ 0.97 from the
    // start and B about gamma^8 ~ 0.99 from the waypoint; the wrong skills about 0.
    assert!(qs[0] > 0.8 && qs[1] < 0.3 && qw[1] > 0.8 && qw[0] < 0.3, "Q(start) {qs:?}, Q(waypoint) {qw:?}");
}

/// The PPO selector (Table C.2) with SMDP GAE learns A then B; untrained, it does not.
#[test]
fn ppo_selector_learns_the_skill_order() {
    let fx = Fixture::new("ppo");
    let started = Instant::now();
    let run = RunConfig { num_envs: 4, total_timesteps: 128 * 4 * 12, seed: seed(12), ..RunConfig::default() };
    let mut sel = PpoSelector::new(|| fx.env(&options()), Domain::LunarLander.ppo(), run).unwrap();
    let untrained = sel.ppo.policy();
    let before = success(&evaluate_selector(|| fx.env(&options()), ppo_mode(&untrained, None), 20, 1000).unwrap());
    let [z_start, z_way] = decision_points(&fx);
    let p0 = (probs(&untrained, &z_start), probs(&untrained, &z_way));
    sel.run(0, |_| {}).unwrap();
    let train_s = started.elapsed().as_secs_f64();
    let policy = sel.ppo.policy();
    let eps = evaluate_selector(|| fx.env(&options()), ppo_mode(&policy, None), 20, 1000).unwrap();
    let (reached, in_order) = success(&eps);
    let (ps, pw) = (probs(&policy, &z_start), probs(&policy, &z_way));
    eprintln!("ppo selector: pi(.|start) = {ps:?}, pi(.|waypoint) = {pw:?} (untrained {p0:?})");
    eprintln!(
        "ppo selector: {} updates, {} options, {} task steps, train {train_s:.1}s; eval: goal {reached}/20, A-then-B {in_order}/20 (untrained {before:?})",
        sel.ppo.state().updates,
        sel.collector.steps(),
        sel.task_steps()
    );
    assert!(reached >= 19 && in_order >= 19, "{eps:?}");
    // A learnt preference, not a lucky argmax of near-uniform initial logits.
    assert!((p0.0[0] - 0.5).abs() < 0.1 && (p0.1[1] - 0.5).abs() < 0.1, "untrained {p0:?}");
    assert!(ps[0] > 0.8 && pw[1] > 0.8, "pi(.|start) {ps:?}, pi(.|waypoint) {pw:?}");
}
