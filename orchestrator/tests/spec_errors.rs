//! Bad job specs and the exact messages they get (file:line:column, field path, what was
//! expected, a suggestion for a misspelling), several per spec; the shipped configs check.

use devvfs_orchestrator::spec::{parse_str, SpecErrors};

/// A valid spec that the cases below alter.
const GOOD: &str = "name: t
seeds: [1, 2]
launcher:
  max_cores: 2
tasks:
  cartpole:
    env: CartPole-v1
skills:
  balance:
    task: cartpole
    steps: 2000
selectors:
  vfs:
    task: cartpole
    skills: [balance]
    algorithm: ddqn
    t_option: 10
    steps: 100
";

fn errors(text: &str) -> Vec<String> {
    match parse_str(text, "bad.yaml") {
        Ok(_) => panic!("spec was accepted:\n{text}"),
        Err(SpecErrors(v)) => v.iter().map(|e| e.to_string()).collect(),
    }
}

fn replace(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from:?}");
    GOOD.replacen(from, to, 1)
}

#[test]
fn the_base_spec_and_the_shipped_cartpole_config_are_valid() {
    let s = parse_str(GOOD, "good.yaml").unwrap();
    assert_eq!(s.seeds, vec![1, 2]);
    assert_eq!(s.skills[0].ppo.gamma, 0.98, "CartPole's default preset is the Zoo's");
    assert_eq!(s.selectors[0].ddqn.batch_size, 256, "Table C.3");
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cartpole-vfs.yaml");
    let s = devvfs_orchestrator::spec::load(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.name, "cartpole-vfs");
    assert_eq!(s.skills.len(), 2);
    assert_eq!(s.skills[1].ppo.gamma, 0.9);
}

#[test]
fn each_bad_spec_gets_its_message() {
    // (the altered spec, the expected error lines: each must appear among the errors)
    let cases: Vec<(String, Vec<&str>)> = vec![
        // misspelt keys, with a suggestion
        (replace("seeds: [1, 2]", "seed: [1, 2]"), vec!["bad.yaml:2:1: seed: unknown field `seed`; did you mean `seeds`?", "bad.yaml:1:1: seeds: missing field `seeds`"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    ppo:\n      gama: 0.9\n"), vec!["bad.yaml:13:7: skills.balance.ppo.gama: unknown field `gama`; did you mean `gamma`?"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    ppo:\n      network:\n        hiden: [8]\n"), vec!["bad.yaml:14:9: skills.balance.ppo.network.hiden: unknown field `hiden`; did you mean `hidden`?"]),
        (replace("    algorithm: ddqn\n", "    algoritm: ddqn\n"), vec!["bad.yaml:16:5: selectors.vfs.algoritm: unknown field `algoritm`; did you mean `algorithm`?"]),
        // wrong types
        (replace("steps: 2000", "steps: lots"), vec!["bad.yaml:11:12: skills.balance.steps: expected an integer in 1..=1000000000000 (got string \"lots\")"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    ppo:\n      gamma: high\n"), vec!["bad.yaml:13:14: skills.balance.ppo.gamma: expected f64 (got string \"high\")"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    ppo:\n      network:\n        activation: tanhh\n"), vec!["bad.yaml:14:21: skills.balance.ppo.network.activation: unknown variant `tanhh`"]),
        (replace("  cartpole:\n    env: CartPole-v1\n", "  cartpole: CartPole-v1\n"), vec!["bad.yaml:6:13: tasks.cartpole: expected a mapping (got string \"CartPole-v1\")"]),
        // out of range (the learner's own validation, at the override's line)
        (replace("    steps: 2000\n", "    steps: 2000\n    ppo:\n      gamma: 1.5\n"), vec!["bad.yaml:13:14: skills.balance.ppo.gamma: expected 0 < value <= 1 (got 1.5)"]),
        (replace("    steps: 100\n", "    steps: 100\n    ddqn:\n      epsilon_end: 2\n"), vec!["bad.yaml:20:20: selectors.vfs.ddqn.epsilon_end: expected 0 <= value <= 1 (got 2)"]),
        (replace("t_option: 10", "t_option: 0"), vec!["bad.yaml:17:15: selectors.vfs.t_option: expected an integer in 1..=1000000 (got integer 0)"]),
        // unknown names
        (replace("    task: cartpole\n    steps", "    task: cartpol\n    steps"), vec!["bad.yaml:10:11: skills.balance.task: unknown task `cartpol`; did you mean `cartpole`? (tasks: `cartpole`)"]),
        (replace("env: CartPole-v1", "env: CartPole-v0"), vec!["bad.yaml:7:10: tasks.cartpole.env: expected one of `CartPole-v1`, `Pendulum-v1`", "did you mean `CartPole-v1`?"]),
        (replace("skills: [balance]", "skills: [balanse]"), vec!["bad.yaml:15:14: selectors.vfs.skills[0]: unknown skill `balanse`; did you mean `balance`? (skills: balance)"]),
        (replace("algorithm: ddqn", "algorithm: dqn"), vec!["bad.yaml:16:16: selectors.vfs.algorithm: expected one of `ddqn`, `ppo` (got \"dqn\"); did you mean `ddqn`?"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    preset: fast\n"), vec!["bad.yaml:12:13: skills.balance.preset: expected one of `zoo`, `C.1`"]),
        // dependencies: missing and cyclic
        (replace("    steps: 2000\n", "    steps: 2000\n    after: [ghost]\n"), vec!["bad.yaml:12:13: skills.balance.after[0]: unknown skill `ghost` (missing dependency)"]),
        (
            replace("    steps: 2000\n", "    steps: 2000\n    after: [b]\n  b:\n    task: cartpole\n    steps: 2000\n    after: [balance]\n"),
            vec!["bad.yaml:16:12: skills.b.after: dependency cycle: balance -> b -> balance"],
        ),
        (replace("    steps: 2000\n", "    steps: 2000\n    after: [balance]\n"), vec!["bad.yaml:12:12: skills.balance.after: dependency cycle: balance -> balance"]),
        // seeds and resources
        (replace("seeds: [1, 2]", "seeds: []"), vec!["bad.yaml:2:8: seeds: expected at least one seed (got an empty list)"]),
        (replace("seeds: [1, 2]", "seeds: [1, 1]"), vec!["bad.yaml:2:12: seeds[1]: seed 1 is listed twice"]),
        (replace("seeds: [1, 2]", "seeds: [-1]"), vec!["bad.yaml:2:9: seeds[0]: expected an integer in 0..=4294967295 (got integer -1)"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    resources:\n      actors: 0\n"), vec!["bad.yaml:13:15: skills.balance.resources.actors: expected an integer in 1..=256 (got integer 0)"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    resources: {cores: 4}\n"), vec!["bad.yaml:10:5: skills.balance.resources.cores: expected at most launcher.max_cores = 2 cores (got 4)"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    run: {seed: 3}\n"), vec!["bad.yaml:12:11: skills.balance.run.seed: `seed` is set by the job's `seeds`, not here"]),
        // launchers
        (replace("  max_cores: 2\n", "  max_cores: 2\n  kind: kubernetes\n"), vec!["bad.yaml:5:9: launcher.kind: the `kubernetes` launcher does not exist yet (`local` and `slurm` are built)"]),
        (replace("  max_cores: 2\n", "  max_cores: 2\n  kind: slurn\n"), vec!["bad.yaml:5:9: launcher.kind: expected `local` or `slurm` (got \"slurn\"); did you mean `slurm`?"]),
        (replace("  max_cores: 2\n", "  max_cores: 2\n  partition: gpu\n"), vec!["bad.yaml:5:14: launcher.partition: `partition` is an option of the `slurm` launcher (this one is `local`)"]),
        (replace("  max_cores: 2\n", "  max_cores: 2\n  kind: slurm\n  partiton: gpu\n"), vec!["bad.yaml:6:3: launcher.partiton: unknown field `partiton`; did you mean `partition`?"]),
        (replace("  max_cores: 2\n", "  max_cores: 2\n  kind: slurm\n  time_limit: two hours\n"), vec!["bad.yaml:6:15: launcher.time_limit: expected a Slurm time limit: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS or UNLIMITED"]),
        (replace("  max_cores: 2\n", "  max_cores: 2\n  kind: slurm\n  partition: \"gpu a\"\n"), vec!["bad.yaml:6:14: launcher.partition: expected a Slurm partition name (no whitespace or quotes) (got \"gpu a\")"]),
        (
            replace("  max_cores: 2\n", "  max_cores: 2\n  kind: slurm\n  sbatch_args: [--mem=4G, --output=x.log, mem=4G, \"--comment=a b\"]\n"),
            vec![
                "bad.yaml:6:27: launcher.sbatch_args[1]: `--output` is set by the Slurm launcher itself",
                "bad.yaml:6:43: launcher.sbatch_args[2]: expected one sbatch option without whitespace or quotes, e.g. --mem=4G (got \"mem=4G\")",
                "bad.yaml:6:51: launcher.sbatch_args[3]: expected one sbatch option without whitespace or quotes",
            ],
        ),
        (replace("  max_cores: 2\n", "  max_cores: 2\n  kind: slurm\n  max_requeues: -1\n"), vec!["bad.yaml:6:17: launcher.max_requeues: expected an integer in 0..=100 (got integer -1)"]),
        // environment kwargs
        (replace("    env: CartPole-v1\n", "    env: CartPole-v1\n    config: {length: 2}\n"), vec!["bad.yaml:8:14: tasks.cartpole.config.length: CartPole-v1 takes no keyword arguments"]),
        (
            replace("    env: CartPole-v1\n", "    env: CartPole-v1\n  lander:\n    env: LunarLander-v3\n    config:\n      gravty: -5\n      wind_power: fast\n"),
            vec![
                "bad.yaml:11:7: tasks.lander.config.gravty: unknown field `gravty`; did you mean `gravity`?",
                "bad.yaml:12:19: tasks.lander.config.wind_power: expected f64 (got string \"fast\")",
            ],
        ),
        (replace("    env: CartPole-v1\n", "    env: CartPole-v1\n  lander:\n    env: LunarLander-v3\n    config: {gravity: 3}\n"), vec!["bad.yaml:10:23: tasks.lander.config.gravity:"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    reward_weights: {forward_reward_weight: 1}\n"), vec!["bad.yaml:12:21: skills.balance.reward_weights: CartPole-v1's reward has no weights to set"]),
        // what does not exist yet is named
        (replace("    env: CartPole-v1\n", "    env: CartPole-v1\n    initial_state: upside_down\n"), vec!["bad.yaml:8:20: tasks.cartpole.initial_state: task `cartpole`: initial_state `upside_down` does not exist yet"]),
        (replace("skills:\n", "baselines:\n  b:\n    kind: ppo\n    task: cartpole\n    preset: zoo\n    hiro: {}\nskills:\n"), vec!["bad.yaml:13:11: baselines.b.hiro: `hiro` settings belong to a baseline of kind `hiro`"]),
        // YAML itself
        ("name: t\nseeds: [1, 2\n".to_string(), vec!["bad.yaml:3:1: (file): YAML syntax:"]),
        ("name: t\nname: u\n".to_string(), vec!["bad.yaml:2:1: (file): YAML syntax: duplicate key `name` (first at line 1 column 1)"]),
    ];
    let mut failures = Vec::new();
    for (text, expected) in &cases {
        let got = errors(text);
        for want in expected {
            if !got.iter().any(|g| g.starts_with(want) || g.contains(want)) {
                failures.push(format!("expected {want:?}\n  among {got:#?}\n  for spec:\n{text}"));
            }
        }
    }
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

#[test]
fn several_errors_are_reported_together_in_file_order() {
    let text = replace("seeds: [1, 2]", "seeds: []").replacen("task: cartpole\n    steps", "task: nope\n    steps", 1).replacen("skills: [balance]", "skills: [balance, ghost]", 1);
    let got = errors(&text);
    assert_eq!(got.len(), 3, "{got:#?}");
    assert!(got[0].starts_with("bad.yaml:2:8: seeds:"), "{got:#?}");
    assert!(got[1].starts_with("bad.yaml:10:11: skills.balance.task: unknown task `nope`"), "{got:#?}");
    assert!(got[2].starts_with("bad.yaml:15:23: selectors.vfs.skills[1]: unknown skill `ghost`"), "{got:#?}");
    let all = parse_str(&text, "bad.yaml").unwrap_err().to_string();
    assert!(all.ends_with("3 errors in the job spec; nothing was started"), "{all}");
}

#[test]
fn humanoid_kwargs_reward_weights_and_noise_resolve() {
    let text = "name: h
seeds: [0]
tasks:
  walk:
    env: Humanoid-v5
    config: {healthy_z_range: [0.8, 2.0]}
skills:
  s:
    task: walk
    preset: E.4
    steps: 1000
    reward_weights: {forward_reward_weight: 0, healthy_reward: 2}
    init_noise: 0.1
";
    let s = parse_str(text, "h.yaml").unwrap_or_else(|e| panic!("{e}"));
    let c = &s.skills[0].env_config;
    assert_eq!(c["forward_reward_weight"], 0.0);
    assert_eq!(c["healthy_reward"], 2.0);
    assert_eq!(c["reset_noise_scale"], 0.1);
    assert_eq!(c["healthy_z_range"], serde_json::json!([0.8, 2.0]));
    assert_eq!(s.skills[0].ppo.network.hidden, vec![256, 256], "Table E.4");
    let bad = text.replace("healthy_reward: 2", "helthy_reward: 2").replace("init_noise: 0.1", "init_noise: -1");
    let got = errors(&bad);
    assert!(got.iter().any(|g| g.starts_with("bad.yaml:12:48: skills.s.reward_weights.helthy_reward: unknown field `helthy_reward`; did you mean `healthy_reward`?")), "{got:#?}");
    assert!(got.iter().any(|g| g.starts_with("bad.yaml:13:17: skills.s.init_noise: expected a finite number >= 0 (got integer -1)")), "{got:#?}");
}

#[test]
fn a_skills_train_config_changes_training_only_and_is_checked() {
    let text = "name: t
seeds: [1]
tasks:
  takeoff: {env: LunarLanderHard-Takeoff-v0}
skills:
  takeoff:
    task: takeoff
    preset: C.1
    steps: 2048
    train_config: {start_lift: 5.0}
";
    let s = parse_str(text, "t.yaml").unwrap_or_else(|e| panic!("{e}"));
    let k = &s.skills[0];
    assert_eq!(k.env_config["start_lift"], 0.0, "evaluation keeps the task's start");
    assert_eq!(k.train_env_config.as_ref().unwrap()["start_lift"], 5.0);
    assert_eq!(k.train_env_config.as_ref().unwrap()["rest_fraction"], k.env_config["rest_fraction"], "the rest of the task's kwargs carry over");
    let plan = devvfs_orchestrator::plan::Plan::from_spec(&s);
    match &plan.runs[0].work {
        devvfs_orchestrator::plan::RunWork::Ppo { train_env_config, env_config, .. } => {
            assert_eq!(train_env_config.as_ref().unwrap()["start_lift"], 5.0);
            assert_eq!(env_config["start_lift"], 0.0);
        }
        w => panic!("{w:?}"),
    }
    let got = errors(&text.replace("start_lift: 5.0", "start_lfit: 5.0"));
    assert!(got.iter().any(|g| g.contains("skills.takeoff.train_config.start_lfit") && g.contains("did you mean `start_lift`")), "{got:#?}");
    let got = errors(&text.replace("start_lift: 5.0", "rest_fraction: 1.5"));
    assert!(got.iter().any(|g| g.contains("rest_fraction is 1.5")), "{got:#?}");
}

/// The thesis's Humanoid skills (Tables 7.1-7.2, E.1) validate at both budgets: E.1's goal
/// branch takes the postural tasks' own goal vector, runs normalise, each chain skill starts
/// from its predecessor's calibrated hand-off.
#[test]
fn the_thesis_humanoid_curriculum_validates_at_both_budgets() {
    for (file, chain, prone) in [("humanoid-devvfs.yaml", 10_000_000, 8_000_000), ("humanoid-devvfs-small.yaml", 200_000, 160_000)] {
        let path = format!("{}/../configs/{file}", env!("CARGO_MANIFEST_DIR"));
        let s = devvfs_orchestrator::spec::load(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let names: Vec<&str> = s.skills.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(names, ["prone_to_crawl", "prone_to_pushup", "pushup_to_crawl", "crawl_to_kneel", "kneel_to_lunge", "lunge_to_stand", "stand_to_walk"]);
        assert_eq!((s.seeds.len(), s.eval_episodes), (3, 5));
        for k in &s.skills {
            assert_eq!(k.ppo.network.goal.as_ref().map(|g| (g.dim, g.hidden.clone())), Some((12, vec![32])), "{}: Table E.1", k.name);
            assert!(k.run.normalize_obs && k.run.normalize_reward, "{}", k.name);
            // As an option, each skill gets its target posture's goal vector appended.
            let goal = devvfs_envs::registry::goal_vector(&k.env_id).unwrap();
            assert!(goal.as_ref().is_some_and(|g| g.len() == 12) && k.goal == goal, "{}", k.name);
            assert_eq!(k.steps, if k.name.starts_with("p") { prone } else { chain }, "{}", k.name);
            assert_eq!(k.reference.len(), 2, "{}: joint error and velocity", k.name);
        }
        for (skill, from) in [("pushup_to_crawl", "prone_to_pushup"), ("kneel_to_lunge", "crawl_to_kneel"), ("lunge_to_stand", "kneel_to_lunge"), ("stand_to_walk", "lunge_to_stand")] {
            let k = s.skill(skill).unwrap();
            assert_eq!((k.after.as_slice(), k.handoff_from.as_deref()), (&[from.to_string()][..], Some(from)));
        }
        let r = &s.skill("crawl_to_kneel").unwrap().reference;
        assert_eq!((r[0].table.as_str(), r[0].metric, r[0].value, r[1].metric, r[1].value), ("7.2", devvfs_orchestrator::spec::Metric::JointError, Some(0.43), devvfs_orchestrator::spec::Metric::JointVelocity, Some(0.99)));
        // The selectors (Table 7.4 and the Z(s) ablation) and the five baselines on the rise tasks.
        let selectors: Vec<(&str, &str)> = s.selectors.iter().map(|x| (x.name.as_str(), x.env_id.as_str())).collect();
        assert_eq!(selectors, [("vfs_ddqn", "Humanoid-Rise-Selector-v0"), ("vfs_ppo", "Humanoid-Rise-Selector-v0"), ("state_ddqn", "Humanoid-Rise-Selector-v0")]);
        assert_eq!(s.selectors[2].observation, devvfs_sampling::options::SelectorObservation::State);
        assert_eq!(s.baselines.len(), 5);
        let plan = devvfs_orchestrator::plan::Plan::from_spec(&s);
        assert!(s.selectors.iter().all(|x| x.selector_seeds.as_deref() == Some(&[1, 2, 3][..])), "3 selector seeds per skill set");
        assert_eq!(plan.runs.len(), 21 + 3 * 3 * 3 + 5 * 3);
    }
}

#[test]
fn goals_and_hand_offs_are_checked() {
    let text = "name: h
seeds: [1]
tasks:
  crawl: {env: Humanoid-CrawlToKneel-v0}
  kneel: {env: Humanoid-KneelToLunge-v0}
  walk: {env: Humanoid-v5}
skills:
  a:
    task: crawl
    steps: 2048
  b:
    task: kneel
    steps: 2048
    after: [a]
    handoff_from: a
";
    let s = parse_str(text, "h.yaml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.skills[1].handoff_from.as_deref(), Some("a"));
    match &devvfs_orchestrator::plan::Plan::from_spec(&s).runs[1].work {
        devvfs_orchestrator::plan::RunWork::Ppo { handoff: Some(h), .. } => assert_eq!((h.run_id.as_str(), h.env_id.as_str()), ("skill/a/seed-1", "Humanoid-CrawlToKneel-v0")),
        w => panic!("{w:?}"),
    }
    let got = errors(&text.replace("    after: [a]\n", ""));
    assert!(got.iter().any(|g| g.contains("skills.b.handoff_from: `a` must also be in this skill's `after`")), "{got:#?}");
    let got = errors(&text.replace("task: crawl\n", "task: walk\n    preset: E.4\n"));
    assert!(got.iter().any(|g| g.contains("`a`'s task is Humanoid-v5, not a Humanoid postural task")), "{got:#?}");
    let got = errors(&text.replace("steps: 2048\n    after", "steps: 2048\n    goal: [0.0]\n    after"));
    assert!(got.iter().any(|g| g.contains("skills.b.goal: Humanoid-KneelToLunge-v0's observation already ends in its 12-value goal vector")), "{got:#?}");
    let got = errors(&text.replace("task: crawl\n", "task: walk\n    preset: E.1\n").replace("    after: [a]\n    handoff_from: a\n", ""));
    assert!(got.iter().any(|g| g.contains("skills.a.preset: preset E.1 is the goal-conditioned Humanoid skill: Humanoid-v5's observation has no goal vector")), "{got:#?}");
    let got = errors(&replace("    steps: 2000\n", "    steps: 2000\n    goal: [1.0]\n"));
    assert!(got.iter().any(|g| g.contains("skills.balance.goal: CartPole-v1's observation has no goal vector")), "{got:#?}");
    // A pretrained seed: a checkpoint directory instead of training; no dependency, no hand-off.
    let ck = format!("{}/../results/humanoid/kneel_to_lunge_bridge_s1/checkpoints/update-00002097", env!("CARGO_MANIFEST_DIR"));
    let pre = text.replace("    handoff_from: a\n", &format!("    handoff_from: a\n    pretrained: {{1: {ck}}}\n"));
    let s = parse_str(&pre, "h.yaml").unwrap_or_else(|e| panic!("{e}"));
    let b = &devvfs_orchestrator::plan::Plan::from_spec(&s).runs[1];
    assert!(b.depends_on.is_empty(), "{:?}", b.depends_on);
    match &b.work {
        devvfs_orchestrator::plan::RunWork::Ppo { handoff: None, pretrained: Some(p), .. } => assert_eq!(p, &std::fs::canonicalize(&ck).unwrap()),
        w => panic!("{w:?}"),
    }
    let got = errors(&text.replace("    handoff_from: a\n", "    handoff_from: a\n    pretrained: {one: /tmp}\n"));
    assert!(got.iter().any(|g| g.contains("skills.b.pretrained.one: expected a seed (an integer)")), "{got:#?}");
    let got = errors(&text.replace("    handoff_from: a\n", "    handoff_from: a\n    pretrained: {1: /nowhere/at/all}\n"));
    assert!(got.iter().any(|g| g.contains("skills.b.pretrained.1: /nowhere/at/all holds no checkpoint (missing model.safetensors, meta.json)")), "{got:#?}");
}

/// The LunarLander programme: skills on their own hard tasks feed selectors on the selector
/// task (same spaces), each entry carries the thesis's numbers, 5 evaluation episodes a run.
#[test]
fn the_shipped_lunarlander_programme_is_valid() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/lunarlander-devvfs.yaml");
    let s = devvfs_orchestrator::spec::load(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.seeds.len(), s.eval_episodes), (5, 5));
    let names = |v: Vec<&str>| v.join(",");
    assert_eq!(names(s.skills.iter().map(|x| x.name.as_str()).collect()), "takeoff,center,land,takeoff_long,center_long");
    assert_eq!(names(s.selectors.iter().map(|x| x.name.as_str()).collect()), "ddqn_t50,ddqn_t75,ddqn_t100,ppo_t50,ppo_t75,ppo_t100");
    assert_eq!(names(s.baselines.iter().map(|x| x.name.as_str()).collect()), "sparse,goals,distance,rnd,hiro");
    assert_eq!((s.skills[0].env_id.as_str(), s.selectors[0].env_id.as_str()), ("LunarLanderHard-Takeoff-v0", "LunarLanderHard-Selector-v0"));
    assert_eq!((s.skills[0].steps, s.skills[2].steps, s.baselines[0].steps), (800_000, 400_000, 5_000_000));
    let r = &s.skills[0].reference[0];
    assert_eq!((r.table.as_str(), r.row.as_str(), r.steps, r.value), ("5.1", "Takeoff", Some(800_000), Some(1.0)));
    let t100 = &s.selectors[2].reference;
    assert!(t100.len() == 2 && t100[1].table == "5.3" && t100[1].total_steps, "{t100:?}");
    assert_eq!((s.baselines[1].reference[0].value, s.baselines[1].reference[0].sd), (Some(0.4), Some(0.49)));
    assert_eq!((s.baselines[4].env_id.as_str(), s.baselines[4].steps, s.baselines[4].reference[0].value), ("LunarLanderHard-Distance-v0", 5_000_000, Some(0.44)));
    assert!(matches!(&s.baselines[4].algo, devvfs_orchestrator::spec::BaselineAlgo::Hiro(h) if !h.low_terminal_on_termination));
    assert_eq!(s.selectors[3].skills, ["takeoff_long", "center_long", "land"]);
    let plan = devvfs_orchestrator::plan::Plan::from_spec(&s);
    assert_eq!(plan.runs.len(), 5 * (5 + 6 + 5));
    assert!(plan.runs.iter().all(|r| r.eval_episodes == 5));
}

#[test]
fn selector_skill_spaces_references_evaluation_and_hiro_are_checked() {
    let cases: Vec<(String, Vec<&str>)> = vec![
        // a skill on another task: only with the selector's observation and action spaces
        (
            replace("tasks:\n", "tasks:\n  swing:\n    env: Pendulum-v1\n").replace("    task: cartpole\n    steps: 2000\n", "    task: swing\n    steps: 2000\n"),
            vec!["selectors.vfs.skills[0]: skill `balance` trains on Pendulum-v1 but this selector's task is CartPole-v1: their observation spaces differ (Box(3) vs Box(4))"],
        ),
        (replace("    steps: 2000\n", "    steps: 2000\n    reference: {table: \"5.1\"}\n"), vec!["bad.yaml:12:16: skills.balance.reference: missing field `row` (the row's name in the thesis's table)"]),
        (replace("    steps: 2000\n", "    steps: 2000\n    reference: {table: 5.1, row: a}\n"), vec!["skills.balance.reference.table: expected a string (got"]),
        (replace("    steps: 100\n", "    steps: 100\n    reference: [{table: \"5.2\", row: a, metric: sucess}, {table: \"5.3\", row: b, sd: -1}]\n"), vec![
            "selectors.vfs.reference[0].metric: expected one of `success`, `progress`, `joint_error`, `joint_velocity`, `forward_motion`, `torso_height` (got \"sucess\"); did you mean `success`?",
            "selectors.vfs.reference[1].sd: expected a finite number >= 0",
        ]),
        (replace("seeds: [1, 2]\n", "seeds: [1, 2]\neval_episodes: 5000\n"), vec!["bad.yaml:3:16: eval_episodes: expected an integer in 0..=1000 (got"]),
    ];
    for (text, want) in cases {
        let got = errors(&text);
        for w in &want {
            assert!(got.iter().any(|g| g.contains(w)), "expected {w:?} among {got:#?}\nin\n{text}");
        }
    }
    // HIRO-PPO on a Discrete action space: its low level is categorical there.
    let hiro = replace("tasks:\n", "tasks:\n  dist:\n    env: LunarLanderHard-Distance-v0\n") + "baselines:\n  hiro:\n    kind: hiro\n    task: dist\n    steps: 5000\n";
    parse_str(&hiro, "hiro.yaml").expect("a HIRO-PPO baseline on the hard LunarLander's 4 actions is accepted");
}
