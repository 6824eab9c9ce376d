//! The planner's DAG (selectors after their seed's skills, baselines on their own, order,
//! readiness, fingerprints) and `orchestrator submit FILE --dry-run` through the real binary.

use std::collections::HashSet;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use devvfs_orchestrator::plan::{Plan, RunKind, RunWork, SelectorLearner};
use devvfs_orchestrator::spec::parse_str;

const SPEC: &str = "name: dag
seeds: [1, 2]
tasks:
  cartpole:
    env: CartPole-v1
skills:
  second:
    task: cartpole
    steps: 2000
    after: [first]
  first:
    task: cartpole
    steps: 2000
selectors:
  vfs:
    task: cartpole
    skills: [first, second]
    algorithms: [ddqn, ppo]
    t_options: [10, 20]
    steps: 100
baselines:
  flat:
    kind: ppo
    task: cartpole
    steps: 3000
  rnd:
    kind: rnd
    task: cartpole
    steps: 3000
";

fn plan(text: &str) -> Plan {
    Plan::from_spec(&parse_str(text, "dag.yaml").unwrap_or_else(|e| panic!("{e}")))
}

#[test]
fn selectors_follow_their_seeds_skills_and_baselines_stand_alone() {
    let p = plan(SPEC);
    assert_eq!(p.job_name, "dag");
    assert_eq!(p.out_dir, std::path::PathBuf::from("out/jobs/dag"));
    // 2 skills x 2 seeds + 2 algorithms x 2 T_options x 2 seeds + 2 baselines x 2 seeds
    assert_eq!(p.runs.len(), 4 + 8 + 4);
    let pos = |id: &str| p.runs.iter().position(|r| r.id == id).unwrap_or_else(|| panic!("no run {id}"));
    for (i, r) in p.runs.iter().enumerate() {
        for d in &r.depends_on {
            assert!(pos(d) < i, "{} comes before its dependency {d}", r.id);
        }
    }
    // the `after` dependency puts `first` before `second` although the file lists it later
    assert!(pos("skill/first/seed-1") < pos("skill/second/seed-1"));
    assert_eq!(p.get("skill/second/seed-2").unwrap().depends_on, vec!["skill/first/seed-2"]);
    let sel = p.get("selector/vfs/ppo-t20/seed-2").unwrap();
    assert_eq!(sel.kind, RunKind::Selector);
    assert_eq!(sel.depends_on, vec!["skill/first/seed-2", "skill/second/seed-2"], "a selector needs its own seed's skills only");
    match &sel.work {
        RunWork::Selector { t_option, learner: SelectorLearner::Ppo(ppo), options, run, skills, .. } => {
            assert_eq!(*t_option, 20);
            assert_eq!(options.t_option, 20);
            assert_eq!(options.gamma, ppo.gamma, "the option layer discounts with the selector's gamma");
            assert_eq!(run.seed, 2);
            assert_eq!(run.total_timesteps, 100);
            assert_eq!(skills.iter().map(|s| s.run_id.as_str()).collect::<Vec<_>>(), vec!["skill/first/seed-2", "skill/second/seed-2"]);
        }
        other => panic!("{other:?}"),
    }
    for b in p.runs.iter().filter(|r| r.kind == RunKind::Baseline) {
        assert!(b.depends_on.is_empty(), "{}", b.id);
    }
    match &p.get("baseline/rnd/seed-1").unwrap().work {
        RunWork::Ppo { ppo, run, .. } => {
            assert!(ppo.rnd.is_some(), "kind rnd switches RND on");
            assert_eq!((run.seed, run.total_timesteps, run.num_envs), (1, 3000, 8));
        }
        other => panic!("{other:?}"),
    }
    let levels = p.levels();
    assert_eq!(levels["skill/first/seed-1"], 0);
    assert_eq!(levels["skill/second/seed-1"], 1);
    assert_eq!(levels["selector/vfs/ddqn-t10/seed-1"], 2);
    assert_eq!(levels["baseline/flat/seed-2"], 0);
}

/// `selector_seeds`: the thesis's 3 selector seeds over each skill set, each its own run on its
/// set's skills and evaluation starts, seeded by its selector seed.
#[test]
fn selector_seeds_train_several_selectors_per_skill_set() {
    let text = SPEC.replace("    t_options: [10, 20]\n", "    t_options: [10]\n    selector_seeds: [7, 8, 9]\n").replace("    algorithms: [ddqn, ppo]\n", "    algorithm: ddqn\n");
    let p = plan(&text);
    let ids: Vec<&str> = p.runs.iter().filter(|r| r.kind == RunKind::Selector).map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["selector/vfs/ddqn-t10/seed-1-sel-7", "selector/vfs/ddqn-t10/seed-1-sel-8", "selector/vfs/ddqn-t10/seed-1-sel-9", "selector/vfs/ddqn-t10/seed-2-sel-7", "selector/vfs/ddqn-t10/seed-2-sel-8", "selector/vfs/ddqn-t10/seed-2-sel-9"]);
    let r = p.get("selector/vfs/ddqn-t10/seed-2-sel-8").unwrap();
    assert_eq!((r.seed, r.condition(), r.depends_on.as_slice()), (2, "selector/vfs/ddqn-t10", &["skill/first/seed-2".to_string(), "skill/second/seed-2".to_string()][..]));
    match &r.work {
        RunWork::Selector { run, options, .. } => assert_eq!((run.seed, options.seed), (8, 8)),
        other => panic!("{other:?}"),
    }
    let fp: HashSet<&str> = p.runs.iter().map(|r| r.fingerprint.as_str()).collect();
    assert_eq!(fp.len(), p.runs.len(), "every run its own fingerprint");
    let e = parse_str(&SPEC.replace("    steps: 100\n", "    steps: 100\n    selector_seeds: [1, 1]\n"), "dag.yaml").unwrap_err().to_string();
    assert!(e.contains("selectors.vfs.selector_seeds[1]: seed 1 is listed twice"), "{e}");
}

#[test]
fn ready_runs_follow_what_is_done() {
    let p = plan(SPEC);
    let ids = |v: Vec<&devvfs_orchestrator::plan::RunPlan>| v.into_iter().map(|r| r.id.clone()).collect::<Vec<_>>();
    let mut done = HashSet::new();
    let first = ids(p.ready(&done));
    assert_eq!(first, vec!["skill/first/seed-1", "skill/first/seed-2", "baseline/flat/seed-1", "baseline/flat/seed-2", "baseline/rnd/seed-1", "baseline/rnd/seed-2"]);
    done.insert("skill/first/seed-1".to_string());
    done.insert("skill/second/seed-1".to_string());
    let now = ids(p.ready(&done));
    assert!(now.contains(&"selector/vfs/ddqn-t10/seed-1".to_string()), "{now:?}");
    assert!(!now.iter().any(|r| r.starts_with("selector/") && r.ends_with("seed-2")), "{now:?}");
    assert!(!now.contains(&"skill/first/seed-1".to_string()), "done runs are not ready again");
}

#[test]
fn fingerprints_are_stable_and_changes_reach_dependents() {
    let a = plan(SPEC);
    let b = plan(SPEC);
    for (x, y) in a.runs.iter().zip(&b.runs) {
        assert_eq!(x.fingerprint, y.fingerprint, "{}", x.id);
        assert_eq!(x.fingerprint.len(), 16);
    }
    let all: HashSet<&str> = a.runs.iter().map(|r| r.fingerprint.as_str()).collect();
    assert_eq!(all.len(), a.runs.len(), "every run has its own fingerprint");
    // a changed hyperparameter of `first` changes it, the skill after it and every selector,
    // but no baseline
    let changed = plan(&SPEC.replacen("  first:\n    task: cartpole\n    steps: 2000\n", "  first:\n    task: cartpole\n    steps: 2000\n    ppo: {gamma: 0.95}\n", 1));
    for (x, y) in a.runs.iter().zip(&changed.runs) {
        assert_eq!(x.id, y.id);
        let should_change = x.kind != RunKind::Baseline;
        assert_eq!(x.fingerprint != y.fingerprint, should_change, "{}", x.id);
    }
    // resources do not change what a run learns... unless the number of environments changes
    let cores = plan(&SPEC.replace("seeds: [1, 2]\n", "seeds: [1, 2]\nresources: {cores: 1}\n"));
    assert_eq!(a.runs.iter().map(|r| &r.fingerprint).collect::<Vec<_>>(), cores.runs.iter().map(|r| &r.fingerprint).collect::<Vec<_>>());
}

/// Runs the real binary with a bounded wait; the child is killed if it overstays.
fn orchestrator(args: &[&str]) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start orchestrator");
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("orchestrator {args:?} did not finish within 30 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn dry_run_prints_the_plan_and_a_bad_spec_exits_2_with_every_error() {
    let (code, out, err) = orchestrator(&["submit", "configs/cartpole-vfs.yaml", "--dry-run"]);
    assert_eq!(code, 0, "{out}\n{err}");
    for want in [
        "job cartpole-vfs: 4 runs",
        "skill/balance/seed-1",
        "skill/balance_myopic/seed-1",
        "selector/vfs/ddqn-t25/seed-1",
        "skill/balance/seed-1, skill/balance_myopic/seed-1",
        "baseline/flat_ppo/seed-1",
        "1500 decisions",
        "level 1 (1 runs, may run together): selector/vfs/ddqn-t25/seed-1",
    ] {
        assert!(out.contains(want), "missing {want:?} in:\n{out}");
    }
    // the table's rows come in plan order: the selector after both skills
    let at = |s: &str| out.find(s).unwrap();
    assert!(at("\n3  ") < at("selector/vfs/ddqn-t25/seed-1  "), "{out}");

    let dir = std::env::temp_dir().join(format!("devvfs-plan-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, SPEC.replace("seeds: [1, 2]", "seeds: []").replace("skills: [first, second]", "skills: [first, secnd]")).unwrap();
    let (code, out, err) = orchestrator(&["submit", bad.to_str().unwrap(), "--dry-run"]);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(code, 2, "{out}\n{err}");
    assert!(err.contains("bad.yaml:2:8: seeds: expected at least one seed"), "{err}");
    assert!(err.contains("bad.yaml:17:21: selectors.vfs.skills[1]: unknown skill `secnd`; did you mean `second`?"), "{err}");
    assert!(err.contains("2 errors in the job spec; nothing was started"), "{err}");
    assert!(out.is_empty(), "no plan is printed for a bad spec: {out}");
}

/// `submit --seeds --only`: a part of the plan, closed over its dependencies, with the whole
/// plan's fingerprints (so the whole spec later skips what the part finished).
#[test]
fn a_part_of_the_plan_keeps_its_dependencies_and_fingerprints() {
    let p = plan(SPEC);
    let part = p.select(Some(&[2]), Some(&["vfs".to_string()])).unwrap();
    let ids: Vec<&str> = part.runs.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["skill/first/seed-2", "skill/second/seed-2", "selector/vfs/ddqn-t10/seed-2", "selector/vfs/ddqn-t20/seed-2", "selector/vfs/ppo-t10/seed-2", "selector/vfs/ppo-t20/seed-2"]);
    for r in &part.runs {
        assert_eq!(r.fingerprint, p.get(&r.id).unwrap().fingerprint, "{}", r.id);
    }
    // `second` runs after `first`: naming it brings `first` along.
    let ids: Vec<String> = p.select(None, Some(&["second".to_string(), "flat".to_string()])).unwrap().runs.into_iter().map(|r| r.id).collect();
    assert_eq!(ids, ["skill/first/seed-1", "skill/second/seed-1", "skill/first/seed-2", "skill/second/seed-2", "baseline/flat/seed-1", "baseline/flat/seed-2"]);
    assert_eq!(p.select(None, None).unwrap(), p);
    assert_eq!(p.select(Some(&[7]), None).unwrap_err(), "seed 7 is not among the job's seeds [1, 2]");
    let e = p.select(None, Some(&["vf".to_string()])).unwrap_err();
    assert_eq!(e, "no entry named `vf`; did you mean `vfs`? (entries: first, second, vfs, flat, rnd)");
}

/// A `--seeds`/`--only` submission's plan.json keeps the runs an earlier submission planned
/// (after its own, in dependency order), so `orchestrator report` still sees them.
#[test]
fn a_part_submitted_after_another_keeps_the_earlier_runs_in_plan_json() {
    let p = plan(SPEC);
    let selectors = p.select(Some(&[2]), Some(&["vfs".to_string()])).unwrap();
    let baselines = p.select(None, Some(&["flat".to_string()])).unwrap();
    let merged = devvfs_orchestrator::job::with_earlier_runs(&baselines, Some(&selectors));
    let ids: Vec<&str> = merged.runs.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "baseline/flat/seed-1",
            "baseline/flat/seed-2",
            "skill/first/seed-2",
            "skill/second/seed-2",
            "selector/vfs/ddqn-t10/seed-2",
            "selector/vfs/ddqn-t20/seed-2",
            "selector/vfs/ppo-t10/seed-2",
            "selector/vfs/ppo-t20/seed-2"
        ]
    );
    // The same runs twice are listed once; another job's plan is not mixed in.
    assert_eq!(devvfs_orchestrator::job::with_earlier_runs(&selectors, Some(&selectors)), selectors);
    let other = Plan { job_name: "other".into(), ..baselines.clone() };
    assert_eq!(devvfs_orchestrator::job::with_earlier_runs(&selectors, Some(&other)), selectors);
}
