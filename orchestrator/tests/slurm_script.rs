//! The Slurm launcher without a cluster: a `launcher: {kind: slurm, ...}` spec parses into its
//! options, and the batch scripts it writes carry them as `#SBATCH` lines and run, under plain
//! bash (where `#SBATCH` lines are comments), exactly the command lines of the local launcher:
//! a distributed CartPole skill with normalisation (learner + actors, the actors started once
//! the learner wrote its address), a distributed hard-LunarLander takeoff (its skill table) and
//! a distributed RND baseline train to their checkpoints. The live test on
//! a real cluster is slurm_live.rs.

mod common;

use std::collections::BTreeMap;
use std::process::Command;

use common::*;
use devvfs_orchestrator::launcher::{main_argv, LocalLauncher, RunContext};
use devvfs_orchestrator::service::plan_from_text;
use devvfs_orchestrator::slurm::{sh_quote, SlurmLauncher};
use devvfs_orchestrator::spec::LauncherKind;

#[test]
fn slurm_spec_options_and_batch_scripts_that_run_the_local_command_lines() {
    let dir = test_dir("slurm-script");
    let yaml = "name: s\nseeds: [1]\nlauncher:\n  kind: slurm\n  partition: cpu\n  account: rl\n  time_limit: \"1-02:00:00\"\n  sbatch_args: [--mem=2G, --qos=short]\n\
                tasks:\n  cartpole: { env: CartPole-v1 }\n  takeoff: { env: LunarLanderHard-Takeoff-v0 }\n\
                skills:\n  dist:\n    task: cartpole\n    steps: 4096\n    resources: { actors: 2, envs_per_actor: 4, cores: 2 }\n    run: { normalize_obs: true, normalize_reward: true }\n  \
                takeoff:\n    task: takeoff\n    steps: 4096\n\
                baselines:\n  rnd: { kind: rnd, task: cartpole, preset: zoo, steps: 4096 }\n";
    let (plan, launcher) = plan_from_text(yaml, "s.yaml", &dir).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(launcher.kind, LauncherKind::Slurm);
    assert_eq!(launcher.max_cores, 256, "kind slurm's default max_cores");
    let opts = launcher.slurm.clone().expect("slurm options");
    assert_eq!(opts.partition.as_deref(), Some("cpu"));
    assert_eq!(opts.account.as_deref(), Some("rl"));
    assert_eq!(opts.time_limit.as_deref(), Some("1-02:00:00"));
    assert_eq!(opts.sbatch_args, ["--mem=2G", "--qos=short"]);
    assert_eq!(opts.max_requeues, 3);

    let local = LocalLauncher::beside_current_exe();
    let slurm = SlurmLauncher::new(local.clone(), opts);
    let mut routes: Vec<(String, &str)> = Vec::new();
    for run in &plan.runs {
        let run_dir = plan.out_dir.join("runs").join(&run.id);
        std::fs::create_dir_all(&run_dir).unwrap();
        let ctx = RunContext { run_dir: run_dir.clone(), dep_dirs: BTreeMap::new() };
        let (script_path, _note, label) = slurm.write_script(run, &ctx).unwrap();
        let script = std::fs::read_to_string(&script_path).unwrap();
        let id = &run.id;
        for line in ["#SBATCH --partition=cpu", "#SBATCH --account=rl", "#SBATCH --time=1-02:00:00", "#SBATCH --mem=2G", "#SBATCH --qos=short", "#SBATCH --nodes=1", "#SBATCH --no-requeue"] {
            assert!(script.lines().any(|l| l == line), "{id}: no {line:?} in\n{script}");
        }
        assert!(script.contains(&format!("#SBATCH --cpus-per-task={}", run.resources.cores)), "{id}: {script}");
        assert!(script.contains(&format!("#SBATCH --output={}/logs/slurm-%j.out", run_dir.display())), "{id}: {script}");
        // The very command line the local launcher builds.
        let (cx, _) = local.prepare(run, &ctx).unwrap();
        let main = main_argv(run, &cx).unwrap();
        assert_eq!(label, main.label);
        let line: Vec<String> = main.args.iter().map(|a| sh_quote(a)).collect();
        assert!(script.contains(&line.join(" ")), "{id}: the script does not run {line:?}:\n{script}");
        let st = Command::new("bash").arg(&script_path).output().unwrap();
        let logs_dir = run_dir.join("logs");
        assert!(st.status.success(), "{id}: bash {}: {:?}\n{}{}\n{}", script_path.display(), st.status, String::from_utf8_lossy(&st.stdout), String::from_utf8_lossy(&st.stderr), logs(&logs_dir, label));
        let ck = devvfs_orchestrator::launcher::final_checkpoint(&run_dir).unwrap_or_else(|| panic!("{id}: no checkpoint\n{}", logs(&logs_dir, label)));
        assert!(ck.join("model.safetensors").exists(), "{id}: {}", ck.display());
        match main.label {
            "learner" => {
                assert!(script.contains("learner_url=\"http://$(cat learner.addr)\""), "{script}");
                for a in (0..run.resources.actors.max(1)).map(|i| format!("actor-{i}")) {
                    assert!(logs_dir.join(format!("{a}.out")).exists(), "{id}: {a} did not run:\n{script}");
                }
            }
            other => panic!("{id}: unexpected main process {other}"),
        }
        routes.push((run.id.clone(), main.label));
    }
    let count = |label: &str| routes.iter().filter(|(_, l)| *l == label).count();
    assert_eq!(count("learner"), 3, "{routes:?}: the skills and the RND baseline go distributed");
    // Submitting again resumes: the learner's command line is built anew with --resume.
    let run = plan.runs.iter().find(|r| r.id.contains("dist")).unwrap();
    let ctx = RunContext { run_dir: plan.out_dir.join("runs").join(&run.id), dep_dirs: BTreeMap::new() };
    let (path, note, _) = slurm.write_script(run, &ctx).unwrap();
    assert!(note.starts_with("resumed from update-"), "{note}");
    assert!(std::fs::read_to_string(path).unwrap().contains(" --resume "));
}
