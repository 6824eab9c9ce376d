//! `orchestrator report JOB_DIR`: the thesis's tables and figures from a job folder, finished or
//! not. `REPORT.md` holds one table per thesis table the spec's `reference`s name (our measured
//! steps, success rate or mean sequence progress over seeds x evaluation episodes, beside the
//! thesis's numbers; runs without a reference in tables of their own) and the figures, drawn as
//! PNGs from the evaluation recordings: per domain those of the thesis's chapter (LunarLander
//! 5.2-5.5, BipedalWalker 6.2-6.6), each captioned with the figure it corresponds to. What is
//! missing (runs not finished, recordings that do not read) is said where it would have been.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use devvfs_core::canvas::{Canvas, Rgb};
use devvfs_envs::spec::Domain;
use devvfs_telemetry::figures::{self, Band, Cell, Figure, Heatmap, Line, Panel};
use devvfs_telemetry::plot::COLORS;
use devvfs_telemetry::record::Recording;

use crate::job::{DoneMarker, JobFolder, JobStatus, RunState};
use crate::plan::{Plan, RunKind, RunPlan, RunWork};
use crate::spec::{Metric, Reference};
use crate::success::EpisodeEnd;

/// Why no report could be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{}: no plan.json: not a job folder (or the job never started)", path.display())]
    NotAJob { path: PathBuf },
    #[error("{}: {what}", path.display())]
    Read { path: PathBuf, what: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

/// What was written.
#[derive(Clone, Debug, Default)]
pub struct ReportSummary {
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
    /// Runs of the plan without a finished evaluation.
    pub missing: Vec<String>,
    /// Figures or recordings that could not be drawn or read.
    pub warnings: Vec<String>,
}

/// Frames per filmstrip row.
const FILM_FRAMES: usize = 6;
/// Filmstrip frames are shrunk by this factor (LunarLander's 600x400 to 300x200).
const FILM_SHRINK: usize = 2;

/// One evaluation episode, as the report needs it.
#[derive(Clone, Debug)]
struct Episode {
    path: PathBuf,
    seed: u64,
    reset_seed: Option<u64>,
    steps: usize,
    episode_return: f64,
    success: Option<bool>,
    /// The last step's `progress` info (BipedalWalker course tasks: final x / course length).
    progress: Option<f64>,
    /// The last step's `joint_error` and `joint_velocity_l1` info (Humanoid postural tasks).
    joint_error: Option<f64>,
    joint_velocity: Option<f64>,
    /// The last step's `forward_motion` info (Humanoid rise tasks).
    forward_motion: Option<f64>,
    /// Per step (Humanoid rise tasks): the torso's height, the COM stability margin (NaN in the
    /// air) and the energy sum u^2.
    torso: Vec<f64>,
    com_margin: Vec<f64>,
    energy: Vec<f64>,
    /// Per step (Humanoid postural tasks): the left and the right foot on the floor.
    feet: Vec<[bool; 2]>,
    truncated: bool,
    /// The lander's (x, y) from the observation (LunarLander), from the start on.
    xy: Vec<(f64, f64)>,
    /// The skill acting at each step (selector episodes).
    skills: Vec<Option<u32>>,
    /// Z(s) before each step (selector episodes).
    vfs: Vec<Vec<f32>>,
    /// Each step's `progress` info (BipedalWalker course tasks).
    progress_steps: Vec<f64>,
    skill_names: Vec<String>,
    t_option: Option<u32>,
}

impl Episode {
    fn value(&self, metric: Metric) -> Option<f64> {
        match metric {
            Metric::Success => self.success.map(|s| if s { 1.0 } else { 0.0 }),
            Metric::Progress => self.progress,
            Metric::JointError => self.joint_error,
            Metric::JointVelocity => self.joint_velocity,
            Metric::ForwardMotion => self.forward_motion,
            Metric::TorsoHeight => mean(&self.torso),
        }
    }

    /// Success, truncation (time limit) or termination (crash, leaving the bounds, a fall).
    fn outcome(&self) -> usize {
        if self.success == Some(true) {
            0
        } else if self.truncated {
            1
        } else {
            2
        }
    }
}

const OUTCOMES: [(&str, Rgb); 3] = [("success", [44, 160, 44]), ("truncation", [255, 127, 14]), ("termination", [214, 39, 40])];

/// One run and what it left.
struct RunData<'a> {
    plan: &'a RunPlan,
    state: Option<RunState>,
    message: String,
    done: Option<DoneMarker>,
    /// Environment steps: the run's own (selectors: their task steps).
    steps: Option<u64>,
    episodes: Vec<Episode>,
    /// Humanoid runs: (step, mean torso height) over training, from metrics.csv.
    torso_curve: Vec<(f64, f64)>,
}

/// The runs of one entry and condition across seeds (`RunPlan::condition`).
struct Group<'a> {
    key: String,
    runs: Vec<RunData<'a>>,
}

impl Group<'_> {
    fn first(&self) -> &RunPlan {
        self.runs[0].plan
    }
    fn kind(&self) -> RunKind {
        self.first().kind
    }
    fn episodes(&self) -> impl Iterator<Item = &Episode> {
        self.runs.iter().flat_map(|r| r.episodes.iter())
    }
    fn domain(&self) -> Option<Domain> {
        devvfs_envs::registry::spec(self.first().work.env_id()).ok().and_then(|s| s.domain)
    }
    /// `DDQN T=75` for a selector; the entry's name otherwise.
    fn label(&self) -> String {
        match &self.first().work {
            RunWork::Selector { t_option, .. } => {
                let algo = self.first().work.algorithm();
                let entry = self.first().entry();
                let cond = format!("{} T={t_option}", algo.to_uppercase());
                if entry == format!("{algo}_t{t_option}") {
                    cond
                } else {
                    format!("{cond} {entry}")
                }
            }
            _ => self.first().entry().to_string(),
        }
    }
}

fn read_err(path: &Path, what: impl std::fmt::Display) -> ReportError {
    ReportError::Read { path: path.to_path_buf(), what: what.to_string() }
}

/// The recordings of a finished run, in episode order.
fn recordings_of(done: &DoneMarker) -> Vec<PathBuf> {
    if done.recordings.is_empty() {
        done.recording.iter().cloned().collect()
    } else {
        done.recordings.clone()
    }
}

/// The last value of `column` in a run's metrics.csv.
fn last_metric(run_dir: &Path, column: &str) -> Option<f64> {
    let (cols, rows) = devvfs_telemetry::metrics::read_csv(&run_dir.join(devvfs_algos::metrics::METRICS_DIR).join(devvfs_telemetry::metrics::CSV_FILE)).ok()?;
    let k = cols.iter().position(|c| c == column)?;
    rows.iter().rev().find_map(|r| r.get(k).copied().flatten())
}

fn episode(path: &Path, run: &RunPlan, domain: Option<Domain>) -> Result<Episode, String> {
    let rec = devvfs_telemetry::record::read_recording(path).map_err(|e| e.to_string())?;
    let end: EpisodeEnd = crate::success::end_of(&rec);
    let success = crate::success::criterion(&rec.meta.env_id).and_then(|c| crate::success::judge(c, &end));
    let info = |s: &devvfs_telemetry::record::StepRecord, key: &str| s.info.get(key).copied();
    let xy = if domain == Some(Domain::LunarLander) {
        std::iter::once(&rec.reset.obs).chain(rec.steps.iter().map(|s| &s.obs)).filter(|o| o.len() >= 2).map(|o| (o[0] as f64, o[1] as f64)).collect()
    } else {
        Vec::new()
    };
    Ok(Episode {
        path: path.to_path_buf(),
        seed: run.seed,
        reset_seed: rec.meta.reset_seed,
        steps: rec.steps.len(),
        episode_return: rec.summary.episode_return,
        success,
        progress: rec.steps.last().and_then(|s| info(s, "progress")),
        joint_error: rec.steps.last().and_then(|s| info(s, "joint_error")),
        joint_velocity: rec.steps.last().and_then(|s| info(s, "joint_velocity_l1")),
        forward_motion: rec.steps.last().and_then(|s| info(s, "forward_motion")),
        torso: rec.steps.iter().filter_map(|s| info(s, "torso_height")).collect(),
        com_margin: rec.steps.iter().filter_map(|s| Some(if info(s, "airborne")? == 1.0 { f64::NAN } else { info(s, "com_margin")? })).collect(),
        energy: rec.steps.iter().filter_map(|s| info(s, "energy")).collect(),
        feet: rec.steps.iter().filter_map(|s| Some([info(s, "left_foot_contact")? == 1.0, info(s, "right_foot_contact")? == 1.0])).collect(),
        truncated: rec.summary.truncated && !rec.summary.terminated,
        xy,
        skills: rec.steps.iter().map(|s| s.skill).collect(),
        vfs: rec.steps.iter().map(|s| s.vfs.clone()).collect(),
        progress_steps: rec.steps.iter().filter_map(|s| info(s, "progress")).collect(),
        skill_names: rec.meta.skills.clone(),
        t_option: rec.meta.t_option,
    })
}

/// Reads the job folder: its plan, status, and every run's done marker, steps and recordings.
fn load<'a>(job: &Path, plan: &'a Plan, warnings: &mut Vec<String>) -> Vec<Group<'a>> {
    let folder = JobFolder::new(job.to_path_buf());
    let status: Option<JobStatus> = folder.read_status();
    let mut groups: Vec<Group<'a>> = Vec::new();
    for r in &plan.runs {
        let st = status.as_ref().and_then(|s| s.runs.iter().find(|x| x.id == r.id));
        let done = folder.done_marker(r);
        let dir = folder.run_dir(&r.id);
        let steps = done.as_ref().map(|d| match r.kind {
            RunKind::Selector => last_metric(&dir, devvfs_algos::metrics::names::TASK_STEPS).map_or(0, |s| s as u64),
            _ => d.steps,
        });
        let domain = devvfs_envs::registry::spec(r.work.env_id()).ok().and_then(|s| s.domain);
        let mut episodes = Vec::new();
        for p in done.as_ref().map(recordings_of).unwrap_or_default() {
            match episode(&p, r, domain) {
                Ok(e) => episodes.push(e),
                Err(e) => warnings.push(format!("{}: {e}", r.id)),
            }
        }
        let csv = dir.join(devvfs_algos::metrics::METRICS_DIR).join(devvfs_telemetry::metrics::CSV_FILE);
        let torso_curve = if domain == Some(Domain::Humanoid) && csv.is_file() {
            devvfs_telemetry::metrics::metric_series(&csv, devvfs_algos::metrics::names::TORSO_HEIGHT).unwrap_or_default()
        } else {
            Vec::new()
        };
        let data = RunData { plan: r, state: st.map(|s| s.state), message: st.map(|s| s.message.clone()).unwrap_or_default(), done, steps, episodes, torso_curve };
        match groups.iter_mut().find(|g| g.key == r.condition()) {
            Some(g) => g.runs.push(data),
            None => groups.push(Group { key: r.condition().to_string(), runs: vec![data] }),
        }
    }
    groups
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Standard deviation with `ddof` delta degrees of freedom (`None` with too few values).
fn sd(v: &[f64], ddof: usize) -> Option<f64> {
    let m = mean(v)?;
    (v.len() > ddof).then(|| (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - ddof) as f64).sqrt())
}

fn fmt_steps(s: f64) -> String {
    if s >= 1e6 {
        format!("{:.2}M", s / 1e6)
    } else if s >= 1e3 {
        format!("{:.0}k", s / 1e3)
    } else {
        format!("{s:.0}")
    }
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or_else(|| "-".into(), f)
}

/// The thesis's tables by id: what each is of.
fn table_title(id: &str) -> &'static str {
    match id {
        "5.1" => "LunarLander skills",
        "5.2" => "LunarLander selectors",
        "5.3" => "LunarLander: our approach against the baselines",
        "6.1" => "BipedalWalker skills",
        "6.2" => "BipedalWalker selectors",
        "6.3" => "BipedalWalker: our approach against the baselines (mean sequence progress)",
        "7.1" => "Humanoid prone-family skills",
        "7.2" => "Humanoid chain skills",
        _ => "",
    }
}

/// Table 7.3 (stand-to-walk's gait) when no recording carries foot contacts.
const GAIT_MISSING: &str = "Not computed: no evaluation recording carries foot contacts (`left_foot_contact` and \
    `right_foot_contact` in the task's info, written since 2026-12-24; older recordings lack them).";

/// The thesis's Table 7.3: (metric, left foot, right foot), each mean and sd.
const GAIT_THESIS: [(&str, (f64, f64), (f64, f64)); 3] =
    [("contact fraction", (0.49, 0.03), (0.44, 0.02)), ("contact duration (ours: steps; the thesis gives no unit)", (3.45, 0.06), (3.04, 0.11)), ("number of strides", (25.6, 0.5), (26.0, 0.6))];

/// One foot's gait over an episode: the share of steps in contact, the mean length (steps) of
/// its contact spells, and its touchdowns (a step in contact after one without).
fn gait(contacts: impl Iterator<Item = bool>) -> [f64; 3] {
    let (mut steps, mut touching, mut spells, mut strides, mut previous) = (0usize, 0usize, 0usize, 0usize, None);
    for c in contacts {
        steps += 1;
        if c {
            touching += 1;
            if previous != Some(true) {
                spells += 1;
            }
            if previous == Some(false) {
                strides += 1;
            }
        }
        previous = Some(c);
    }
    [touching as f64 / steps.max(1) as f64, if spells > 0 { touching as f64 / spells as f64 } else { 0.0 }, strides as f64]
}

/// Table 7.3 from the stand-to-walk groups' evaluation episodes (mean ± sd over episodes).
fn gait_table(out: &mut String, walkers: &[&Group]) {
    let _ = writeln!(out, "### Table 7.3: stand-to-walk gait\n");
    let episodes: Vec<&Episode> = walkers.iter().flat_map(|g| g.episodes()).filter(|e| !e.feet.is_empty()).collect();
    if episodes.is_empty() {
        let _ = writeln!(out, "{GAIT_MISSING}\n");
        return;
    }
    let stats: Vec<[[f64; 3]; 2]> = episodes.iter().map(|e| [0, 1].map(|k| gait(e.feet.iter().map(|f| f[k])))).collect();
    let _ = writeln!(out, "| metric | left foot (ours) | right foot (ours) | left foot (thesis) | right foot (thesis) |\n|---|---|---|---|---|");
    for (m, (name, left, right)) in GAIT_THESIS.iter().enumerate() {
        let ours = |k: usize| {
            let v: Vec<f64> = stats.iter().map(|s| s[k][m]).collect();
            format!("{:.2} ± {:.2} (n={})", mean(&v).unwrap_or(f64::NAN), sd(&v, 0).unwrap_or(f64::NAN), v.len())
        };
        let _ = writeln!(out, "| {name} | {} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} |", ours(0), ours(1), left.0, left.1, right.0, right.1);
    }
    out.push('\n');
}

/// A metric in words, for table headings.
fn metric_title(m: Metric) -> &'static str {
    match m {
        Metric::Success => "success rate",
        Metric::Progress => "mean sequence progress",
        Metric::JointError => "terminal joint error: distance to the target over torso height and the 11 leg and abdomen hinges",
        Metric::JointVelocity => "terminal joint velocity: L1 of the 17 hinge velocities",
        Metric::ForwardMotion => "forward-motion rate: episodes that moved 1 m forward after reaching 1.2 m, over all episodes",
        Metric::TorsoHeight => "average torso height per episode (m)",
    }
}

/// The metric of rows without a reference: success where the task has a rule, else progress.
fn default_metric(g: &Group) -> Metric {
    if crate::success::criterion(g.first().work.env_id()).is_some() {
        Metric::Success
    } else {
        Metric::Progress
    }
}

/// One table row's cells (see the header in [`table`]).
fn row(groups: &[Group], g: &Group, reference: Option<&Reference>, metric: Metric) -> (Vec<String>, Vec<String>) {
    let mut notes = Vec::new();
    let planned = g.runs.len();
    let finished: Vec<&RunData> = g.runs.iter().filter(|r| r.done.is_some()).collect();
    // steps per finished seed: the run's own, plus its skills' for the thesis's totals
    let with_skills = reference.is_some_and(|r| r.total_steps) && g.kind() == RunKind::Selector;
    let mut steps = Vec::new();
    for r in &finished {
        let mut s = r.steps.unwrap_or(0) as f64;
        if with_skills {
            for dep in &r.plan.depends_on {
                match groups.iter().flat_map(|g| g.runs.iter()).find(|x| &x.plan.id == dep).and_then(|x| x.steps) {
                    Some(d) => s += d as f64,
                    None => notes.push(format!("{}: skill run {dep} has not finished, its steps are not counted", r.plan.id)),
                }
            }
        }
        steps.push(s);
    }
    let values: Vec<f64> = g.episodes().filter_map(|e| e.value(metric)).collect();
    // Means per training seed: a selector's seed is its skill set's, so the selector seeds of
    // one skill set are averaged together first (the thesis's protocol, L692-694).
    let mut by_seed: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for r in &g.runs {
        by_seed.entry(r.plan.seed).or_default().extend(r.episodes.iter().filter_map(|e| e.value(metric)));
    }
    let seed_means: Vec<f64> = by_seed.values().filter_map(|v| mean(v)).collect();
    let returns: Vec<f64> = g.episodes().map(|e| e.episode_return).collect();
    let lengths: Vec<f64> = g.episodes().map(|e| e.steps as f64).collect();
    let ours = match (mean(&values), sd(&values, 0)) {
        (Some(m), Some(s)) => format!("{m:.2} ± {s:.2} (n={})", values.len()),
        _ => "-".into(),
    };
    let seed_sd = format!("{} / {}", opt(sd(&seed_means, 0), |s| format!("{s:.2}")), opt(sd(&seed_means, 1), |s| format!("{s:.2}")));
    let theirs = match reference.map(|r| (r.value, r.sd)) {
        Some((Some(v), Some(s))) => format!("{v:.2} ± {s:.2}"),
        Some((Some(v), None)) => format!("{v:.2}"),
        _ => "-".into(),
    };
    let cells = vec![
        reference.map_or_else(|| g.label(), |r| r.row.clone()),
        format!("`{}`", g.key),
        format!("{}/{planned}", finished.len()),
        opt(mean(&steps), fmt_steps),
        reference.and_then(|r| r.steps).map_or_else(|| "-".into(), |s| fmt_steps(s as f64)),
        ours,
        seed_sd,
        theirs,
        opt(mean(&returns), |m| format!("{m:.1}")),
        opt(mean(&lengths), |m| format!("{m:.0}")),
    ];
    if let Some(n) = reference.and_then(|r| r.note.clone()) {
        notes.push(format!("{}: {n}", cells[0]));
    }
    for r in g.runs.iter().filter(|r| r.done.is_some() && r.episodes.is_empty()) {
        let why = if matches!(r.plan.work, RunWork::Hiro { .. }) { " (HIRO-PPO runs are not evaluated yet)" } else { "" };
        notes.push(format!("`{}` finished without evaluation recordings{why}", r.plan.id));
    }
    for r in g.runs.iter().filter(|r| r.done.is_none()) {
        let state = r.state.map_or("not started".to_string(), |s| format!("{s:?}").to_lowercase());
        notes.push(format!("`{}` has no evaluation yet ({state}{})", r.plan.id, if r.message.is_empty() { String::new() } else { format!(": {}", r.message) }));
    }
    (cells, notes)
}

/// A Markdown table of `rows` (each a group and its reference) under `title`.
fn table(out: &mut String, groups: &[Group], title: &str, rows: &[(&Group, Option<&Reference>)], metric: Metric) {
    let what = match metric {
        Metric::Success => "success rate",
        Metric::Progress => "mean sequence progress",
        Metric::JointError => "terminal joint error",
        Metric::JointVelocity => "terminal joint velocity (L1)",
        Metric::ForwardMotion => "forward-motion rate",
        Metric::TorsoHeight => "average torso height (m)",
    };
    let _ = writeln!(out, "### {title}\n");
    let _ = writeln!(out, "| row | our runs | seeds done | steps (ours) | steps (thesis) | ours: {what}, mean ± sd (n) | sd of seed means (ddof 0 / 1) | thesis | mean return | mean length |");
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    let mut notes = Vec::new();
    for (g, r) in rows {
        let (cells, n) = row(groups, g, *r, metric);
        let _ = writeln!(out, "| {} |", cells.join(" | "));
        notes.extend(n);
    }
    out.push('\n');
    for n in notes {
        let _ = writeln!(out, "- {n}");
    }
    out.push('\n');
}

/// Writes `REPORT.md` and the figures into `out_dir` (created) from the job folder `job`.
pub fn write_report(job: &Path, out_dir: &Path) -> Result<ReportSummary, ReportError> {
    let plan_path = job.join("plan.json");
    let bytes = std::fs::read(&plan_path).map_err(|_| ReportError::NotAJob { path: job.to_path_buf() })?;
    let plan: Plan = serde_json::from_slice(&bytes).map_err(|e| read_err(&plan_path, e))?;
    std::fs::create_dir_all(out_dir).map_err(|source| ReportError::Io { path: out_dir.to_path_buf(), source })?;
    let mut summary = ReportSummary { markdown: out_dir.join("REPORT.md"), ..ReportSummary::default() };
    let groups = load(job, &plan, &mut summary.warnings);
    summary.missing = groups.iter().flat_map(|g| g.runs.iter()).filter(|r| r.done.is_none()).map(|r| r.plan.id.clone()).collect();
    let status = JobFolder::new(job.to_path_buf()).read_status();
    let mut md = String::new();
    let _ = writeln!(md, "# Report: job `{}`\n", plan.job_name);
    let finished = plan.runs.len() - summary.missing.len();
    let _ = writeln!(
        md,
        "Job folder `{}`; {}; {finished} of {} runs finished with their evaluation.\n",
        job.display(),
        status.as_ref().map_or("no status.json".to_string(), |s| format!("job {:?} ({})", s.state, s.message).to_lowercase()),
        plan.runs.len()
    );
    let _ = writeln!(
        md,
        "Ours: steps are measured (environment steps of the run; a selector's are its task steps, the options' lengths summed; rows marked as the thesis's totals add the selector's skills' steps). \
         The value is over every finished seed's evaluation episodes together (deterministic, distinct seeds): mean ± population sd, n episodes; \
         the sd of the seeds' means is given with ddof 0 and 1 (the thesis's Table 5.3 stds fit ddof 0, Table 6.2's ddof 1). \
         Success follows each task's rule (docs/spec.md), sequence progress is the last step's `progress` (final x / course length).\n"
    );
    if !summary.missing.is_empty() {
        let _ = writeln!(md, "Not finished yet ({}): {}.\n", summary.missing.len(), summary.missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", "));
    }
    // Tables: one per thesis table the references name (in table order), then the rest by kind.
    let _ = writeln!(md, "## Tables\n");
    // A table whose references measure two things (Tables 7.1-7.2: joint error and velocity)
    // is shown once per metric.
    let mut tables: BTreeMap<(String, Metric), Vec<(&Group, Option<&Reference>)>> = BTreeMap::new();
    for g in &groups {
        for r in &g.first().reference {
            tables.entry((r.table.clone(), r.metric)).or_default().push((g, Some(r)));
        }
    }
    for ((id, metric), rows) in &tables {
        let t = table_title(id);
        let several = tables.keys().filter(|(other, _)| other == id).count() > 1;
        let part = if several { format!(" ({})", metric_title(*metric)) } else { String::new() };
        table(&mut md, &groups, &format!("Table {id}{}{t}{part}", if t.is_empty() { "" } else { ": " }), rows, *metric);
    }
    let walkers: Vec<&Group> = groups.iter().filter(|g| g.first().work.env_id() == devvfs_envs::mujoco::humanoid_tasks::PosturalSkill::StandToWalk.id()).collect();
    if !walkers.is_empty() {
        gait_table(&mut md, &walkers);
    }
    for (kind, name) in [(RunKind::Skill, "Skills"), (RunKind::Selector, "Selectors"), (RunKind::Baseline, "Baselines")] {
        let rows: Vec<(&Group, Option<&Reference>)> = groups.iter().filter(|g| g.kind() == kind && g.first().reference.is_empty()).map(|g| (g, None)).collect();
        for metric in [Metric::Success, Metric::Progress] {
            let part: Vec<(&Group, Option<&Reference>)> = rows.iter().copied().filter(|(g, _)| default_metric(g) == metric).collect();
            if !part.is_empty() {
                table(&mut md, &groups, &format!("{name} without a thesis reference"), &part, metric);
            }
        }
    }
    // Figures, per thesis domain present.
    let _ = writeln!(md, "## Figures\n");
    let mut domains: Vec<Option<Domain>> = Vec::new();
    for g in &groups {
        if !domains.contains(&g.domain()) {
            domains.push(g.domain());
        }
    }
    for domain in domains {
        let mine: Vec<&Group> = groups.iter().filter(|g| g.domain() == domain).collect();
        for fig in figures_for(domain, &mine) {
            let path = out_dir.join(&fig.file);
            match fig.canvas {
                Ok(c) => match c.save_png(&path) {
                    Ok(()) => {
                        let _ = writeln!(md, "### {}\n\n![{}]({})\n\n{}\n", fig.heading, fig.heading, fig.file, fig.caption);
                        summary.figures.push(path);
                    }
                    Err(e) => summary.warnings.push(format!("{}: {e}", path.display())),
                },
                Err(why) => {
                    let _ = writeln!(md, "### {}\n\nNot drawn: {why}.\n", fig.heading);
                }
            }
        }
    }
    if !summary.warnings.is_empty() {
        let _ = writeln!(md, "## Warnings\n");
        for w in &summary.warnings {
            let _ = writeln!(md, "- {w}");
        }
    }
    std::fs::write(&summary.markdown, md).map_err(|source| ReportError::Io { path: summary.markdown.clone(), source })?;
    Ok(summary)
}

/// One figure of the report: its file, heading, caption, and picture (or why there is none).
struct Fig {
    file: String,
    heading: String,
    caption: String,
    canvas: Result<Canvas, String>,
}

/// The thesis's figure number in `domain`'s chapter for figure `kind`, if it has one.
fn thesis_figure(domain: Option<Domain>, kind: &str) -> Option<&'static str> {
    Some(match (domain?, kind) {
        (Domain::LunarLander, "skills") => "5.2",
        (Domain::LunarLander, "trajectories") => "5.3",
        (Domain::LunarLander, "vfs") => "5.4",
        (Domain::LunarLander, "outcomes") => "5.5",
        (Domain::BipedalWalker, "skills") => "6.2",
        (Domain::BipedalWalker, "terrain") => "6.3",
        (Domain::BipedalWalker, "vfs") => "6.4",
        (Domain::BipedalWalker, "handover") => "6.5",
        (Domain::BipedalWalker, "comparison") => "6.6",
        (Domain::Humanoid, "heights") => "7.5",
        (Domain::Humanoid, "curves") => "7.7",
        (Domain::Humanoid, "filmstrips") => "7.6",
        (Domain::Humanoid, "energy") => "B.1",
        _ => return None,
    })
}

fn fig(domain: Option<Domain>, kind: &str, what: &str, caption: String, canvas: Result<Canvas, String>) -> Fig {
    let domain_name = match domain {
        Some(Domain::LunarLander) => "lunarlander",
        Some(Domain::BipedalWalker) => "bipedalwalker",
        Some(Domain::Humanoid) => "humanoid",
        None => "other",
    };
    match thesis_figure(domain, kind) {
        Some(n) => Fig { file: format!("figure-{n}.png"), heading: format!("Figure {n} (ours): {what}"), caption: format!("Our counterpart of the thesis's Figure {n}. {caption}"), canvas },
        None => Fig { file: format!("{domain_name}-{kind}.png"), heading: what.to_string(), caption, canvas },
    }
}

/// The figures of one domain's groups.
fn figures_for(domain: Option<Domain>, groups: &[&Group]) -> Vec<Fig> {
    let skills: Vec<&Group> = groups.iter().copied().filter(|g| g.kind() == RunKind::Skill).collect();
    let selectors: Vec<&Group> = groups.iter().copied().filter(|g| g.kind() == RunKind::Selector).collect();
    let baselines: Vec<&Group> = groups.iter().copied().filter(|g| g.kind() == RunKind::Baseline).collect();
    let mut out = Vec::new();
    if !skills.is_empty() {
        out.push(fig(
            domain,
            "skills",
            "skill filmstrips",
            format!("One evaluation episode per skill (the first seed's first successful episode, else its first), {FILM_FRAMES} frames from start to end; one row per skill."),
            filmstrip_rows("skills: one evaluation episode each", &skills, evenly),
        ));
    }
    if !selectors.is_empty() && domain == Some(Domain::LunarLander) {
        out.push(fig(
            domain,
            "trajectories",
            "selector trajectories coloured by the active skill",
            "The lander's (x, y) in observation units (the pad's landing point at (0, 0); grey: the ground and the platform) per selector condition; colour = the active skill (first skill blue, second green, third red). Bold: the mean over all seeds' evaluation episodes; faint: each seed's mean. An episode that ended early holds its last position in the means.".into(),
            Ok(trajectories(&selectors)),
        ));
    }
    if !selectors.is_empty() {
        out.push(fig(
            domain,
            "vfs",
            "normalised VFS values over an episode",
            "Each skill's value V_k(s), normalised to [0, 1] over each evaluation episode, mean ± sd over the first finished seed's evaluation episodes, per selector condition (the selector sees the raw values).".into(),
            Ok(vfs_figure(&selectors)),
        ));
    }
    if !baselines.is_empty() && domain == Some(Domain::LunarLander) {
        out.push(fig(
            domain,
            "outcomes",
            "baseline trajectories by outcome",
            "Every evaluation episode of every seed of each baseline (rows), split by how it ended (columns): success (green), truncation at the time limit (orange), termination by a crash or leaving the bounds (red); n = episodes in the panel.".into(),
            Ok(outcomes(&baselines)),
        ));
    }
    if domain == Some(Domain::BipedalWalker) {
        if !selectors.is_empty() {
            out.push(fig(domain, "terrain", "skill choice by terrain segment", "Per selector condition (rows) and terrain segment (columns, from the course's layout): the share of task steps each skill acted on it, over every seed's evaluation episodes; the cell's colour mixes the skills' colours by share.".into(), terrain_heatmap(&selectors)));
            out.push(fig(domain, "handover", "a skill hand-over", "Frames around the first change of skill in the first selector condition's first evaluation episode, each with the normalised value of the skill taking over.".into(), handover(selectors[0])));
        }
        let mut rows: Vec<&Group> = selectors.iter().copied().filter(|g| g.first().reference.iter().any(|r| r.table == "6.3")).take(1).collect();
        if rows.is_empty() {
            rows.extend(selectors.first());
        }
        rows.extend(baselines.iter().copied());
        if !rows.is_empty() {
            out.push(fig(domain, "comparison", "our approach and the baselines", format!("One evaluation episode per row (our selector, then each baseline), {FILM_FRAMES} frames from start to end."), filmstrip_rows("our approach and the baselines", &rows, evenly)));
        }
    }
    let rise = |g: &&Group| g.episodes().any(|e| !e.torso.is_empty());
    if domain == Some(Domain::Humanoid) && selectors.iter().chain(&baselines).any(rise) {
        let heights: Vec<&Group> = selectors.iter().copied().filter(rise).collect();
        if !heights.is_empty() {
            out.push(fig(domain, "heights", "torso height coloured by the active skill", "Per selector condition: left, the mean torso height (m) over the evaluation episodes that reached 1.2 m (every seed's), coloured by the skill most of them run at that step, with a band of one sd; right, each episode that did not, coloured by its skills (crawl-to-kneel red, kneel-to-lunge orange, lunge-to-stand green, stand-to-walk blue). Dashed grey: the 1.2 m target.".into(), Ok(skill_heights(&heights))));
            out.push(fig(domain, "filmstrips", "selector episodes framed by the active skill", format!("Per selector condition, a successful evaluation episode (one that reached 1.2 m) if there is one, else the first, and the first failure: {FILM_FRAMES} frames from start to end, each framed in the colour of the skill acting (crawl-to-kneel red, kneel-to-lunge orange, lunge-to-stand green, stand-to-walk blue)."), selector_films(&heights)));
        }
        let methods: Vec<&Group> = selectors.iter().take(1).chain(&baselines).copied().filter(rise).collect();
        if baselines.iter().any(|g| g.runs.iter().any(|r| !r.torso_curve.is_empty())) {
            out.push(fig(domain, "curves", "average torso height over training", "Each baseline's mean torso height (m) over its training steps (`charts/torso_height`, the mean over each update's steps), faint per seed and bold the mean over seeds; each selector as a cross at its pretraining cost (its skills' steps plus its own task steps) and its evaluation episodes' mean torso height. Dashed grey: the 1.2 m target.".into(), Ok(torso_curves(groups, &baselines, &selectors))));
        }
        let series = [
            ("torso", "torso height in evaluation episodes", "torso height (m) per step of every evaluation episode (faint) and their mean (bold), one panel per method (our first selector, then each baseline); the thesis shows these per baseline in Figures 7.8-7.12. Dashed grey: the 1.2 m target.", Series::Torso),
            ("com-margin", "COM stability margin in evaluation episodes", "the signed distance (m) from the COM's ground projection to the nearest edge of the ground contacts' convex hull (positive: inside the support), per step, faint per episode and bold their mean; steps in the air are left out. The thesis shows it per baseline in Figures 7.8-7.12.", Series::ComMargin),
            ("energy", "energy per step", "sum u_i^2 of the action per step, faint per evaluation episode and bold their mean, one panel per method.", Series::Energy),
        ];
        for (kind, what, caption, which) in series {
            out.push(fig(domain, kind, what, caption.to_string(), Ok(series_figure(what, &methods, which))));
        }
    }
    // in the thesis's order (figure-5.2.png, figure-5.3.png, ...)
    out.sort_by(|a, b| a.file.cmp(&b.file));
    out
}

/// A per-step series of a Humanoid rise episode.
#[derive(Clone, Copy)]
enum Series {
    Torso,
    ComMargin,
    Energy,
}

impl Series {
    fn of(self, e: &Episode) -> &[f64] {
        match self {
            Series::Torso => &e.torso,
            Series::ComMargin => &e.com_margin,
            Series::Energy => &e.energy,
        }
    }
}

/// The mean and sd over `episodes` of `series` at each step (steps numbered from 1; NaN values
/// and ended episodes left out).
fn mean_series(episodes: &[&Episode], series: Series) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let len = episodes.iter().map(|e| series.of(e).len()).max().unwrap_or(0);
    let (mut xs, mut m, mut s) = (Vec::new(), Vec::new(), Vec::new());
    for t in 0..len {
        let v: Vec<f64> = episodes.iter().filter_map(|e| series.of(e).get(t).copied()).filter(|x| x.is_finite()).collect();
        if let (Some(mu), Some(sigma)) = (mean(&v), sd(&v, 0)) {
            xs.push((t + 1) as f64);
            m.push(mu);
            s.push(sigma);
        }
    }
    (xs, m, s)
}

/// A horizontal dashed grey line at `y` over `[0, len]` (the 1.2 m target), in 25 dashes.
fn target_line(y: f64, len: f64) -> Vec<Line> {
    let dash = len / 50.0;
    (0..25).map(|i| Line::new(vec![(2.0 * dash * i as f64, y), (2.0 * dash * i as f64 + dash, y)], [150, 150, 150], 1.5)).collect()
}

/// Figure 7.5: per selector condition, the successes' mean torso height and the failures.
fn skill_heights(selectors: &[&Group]) -> Canvas {
    let mut names = Vec::new();
    let mut panels = Vec::new();
    for g in selectors {
        let n = skill_names(g);
        if names.is_empty() {
            names = n.clone();
        }
        let (wins, losses): (Vec<&Episode>, Vec<&Episode>) = g.episodes().partition(|e| e.success == Some(true));
        let len = g.episodes().map(|e| e.torso.len()).max().unwrap_or(0);
        let (xs, m, sd) = mean_series(&wins, Series::Torso);
        let skills: Vec<Option<u32>> = (0..xs.len()).map(|t| mode(wins.iter().filter_map(|e| e.skills.get(t).copied().flatten()))).collect();
        let mut lines = target_line(1.2, len as f64);
        lines.push(skill_line(xs.iter().copied().zip(m.iter().copied()).collect(), &skills, n.len(), 1.0, 3.0));
        let band = Band { x: xs.clone(), lo: m.iter().zip(&sd).map(|(a, b)| a - b).collect(), hi: m.iter().zip(&sd).map(|(a, b)| a + b).collect(), color: [220, 220, 220] };
        panels.push(Panel { title: format!("{}: {} reached 1.2 m", g.label(), wins.len()), y_range: Some((0.0, 1.6)), bands: vec![band], lines, empty_text: Some("none reached 1.2 m".into()), ..Panel::default() });
        let mut lines = target_line(1.2, len as f64);
        for e in &losses {
            let pts = e.torso.iter().enumerate().map(|(t, &z)| ((t + 1) as f64, z)).collect();
            lines.push(skill_line(pts, &e.skills, n.len(), 0.8, 1.5));
        }
        panels.push(Panel { title: format!("{}: {} did not", g.label(), losses.len()), y_range: Some((0.0, 1.6)), lines, empty_text: Some("every episode reached 1.2 m".into()), ..Panel::default() });
    }
    figures::draw_figure(&Figure { title: "torso height (m) over the episode (task steps), coloured by the active skill".into(), panels, cols: 2, panel_size: (440, 300), legend: skill_legend(&names) })
}

/// Figure 7.7: the baselines' torso height over training and the selectors at their cost.
fn torso_curves(groups: &[&Group], baselines: &[&Group], selectors: &[&Group]) -> Canvas {
    let mut lines = Vec::new();
    let mut legend = Vec::new();
    let mut x_max: f64 = 1.0;
    for (i, g) in baselines.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let curves: Vec<&Vec<(f64, f64)>> = g.runs.iter().map(|r| &r.torso_curve).filter(|c| !c.is_empty()).collect();
        for c in &curves {
            lines.push(Line::new(c.to_vec(), figures::faint(color, 0.3), 1.0));
            x_max = x_max.max(c.last().map_or(0.0, |p| p.0));
        }
        // The mean over seeds at each row (the runs update on the same schedule).
        let len = curves.iter().map(|c| c.len()).min().unwrap_or(0);
        let mean_curve: Vec<(f64, f64)> = (0..len).map(|t| (curves[0][t].0, curves.iter().map(|c| c[t].1).sum::<f64>() / curves.len() as f64)).collect();
        lines.push(Line::new(mean_curve, color, 2.5));
        legend.push((g.label(), color));
    }
    let mut points = Vec::new();
    for (i, g) in selectors.iter().enumerate() {
        let color = COLORS[(baselines.len() + i) % COLORS.len()];
        let z = mean(&g.episodes().filter_map(|e| mean(&e.torso)).collect::<Vec<_>>());
        let cost = mean(&g.runs.iter().filter(|r| r.done.is_some()).map(|r| {
            let skills: u64 = r.plan.depends_on.iter().filter_map(|d| groups.iter().flat_map(|h| h.runs.iter()).find(|x| &x.plan.id == d).and_then(|x| x.steps)).sum();
            (skills + r.steps.unwrap_or(0)) as f64
        }).collect::<Vec<_>>());
        if let (Some(z), Some(x)) = (z, cost) {
            points.push((x, z, color));
            x_max = x_max.max(x);
            legend.push((g.label(), color));
        }
    }
    for (x, z, color) in points {
        let (dx, dz) = (0.015 * x_max, 0.04);
        lines.push(Line::new(vec![(x - dx, z - dz), (x + dx, z + dz)], color, 3.0));
        lines.push(Line::new(vec![(x - dx, z + dz), (x + dx, z - dz)], color, 3.0));
    }
    lines.splice(0..0, target_line(1.2, x_max));
    let panel = Panel { title: "average torso height (m) over training steps".into(), x_range: Some((0.0, x_max * 1.05)), y_range: Some((0.0, 1.6)), lines, empty_text: Some("no training metrics yet".into()), ..Panel::default() };
    figures::draw_figure(&Figure { title: "learning curves: average torso height per update".into(), panels: vec![panel], cols: 1, panel_size: (760, 380), legend })
}

/// The most frequent value (the smallest among ties).
fn mode(values: impl Iterator<Item = u32>) -> Option<u32> {
    let mut votes: BTreeMap<u32, usize> = BTreeMap::new();
    for v in values {
        *votes.entry(v).or_default() += 1;
    }
    votes.into_iter().max_by_key(|&(k, n)| (n, std::cmp::Reverse(k))).map(|(k, _)| k)
}

/// One panel per method: `series` of every evaluation episode (faint) and their mean (bold).
fn series_figure(title: &str, methods: &[&Group], series: Series) -> Canvas {
    let mut panels = Vec::new();
    for (i, g) in methods.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let eps: Vec<&Episode> = g.episodes().collect();
        let len = eps.iter().map(|e| series.of(e).len()).max().unwrap_or(0);
        let mut lines = if matches!(series, Series::Torso) { target_line(1.2, len as f64) } else { Vec::new() };
        for e in &eps {
            let pts = series.of(e).iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(t, &v)| ((t + 1) as f64, v)).collect();
            lines.push(Line::new(pts, figures::faint(color, 0.3), 1.0));
        }
        let (xs, m, _) = mean_series(&eps, series);
        lines.push(Line::new(xs.into_iter().zip(m).collect(), color, 2.5));
        let y_range = matches!(series, Series::Torso).then_some((0.0, 1.6));
        panels.push(Panel { title: g.label(), y_range, lines, note: Some(format!("{} episodes", eps.len())), empty_text: Some("no evaluation yet".into()), ..Panel::default() });
    }
    let cols = methods.len().clamp(1, 3);
    figures::draw_figure(&Figure { title: format!("{title} (task steps)"), panels, cols, panel_size: (440, 280), legend: Vec::new() })
}

/// The colour of skill `k` of `n`: the thesis's LunarLander takeoff blue, center green, land
/// red; BipedalWalker's grass blue, stairs orange; the Humanoid chain's (4 skills, L781)
/// crawl-to-kneel red, kneel-to-lunge orange, lunge-to-stand green, stand-to-walk blue;
/// matplotlib's cycle beyond.
fn skill_color(k: usize, n: usize) -> Rgb {
    match (n, k) {
        (2, 0) | (3, 0) | (4, 3) => COLORS[0],
        (2, 1) | (4, 1) => COLORS[1],
        (3, 1) | (4, 2) => COLORS[2],
        (3, 2) | (4, 0) => COLORS[3],
        _ => COLORS[k % COLORS.len()],
    }
}

fn skill_legend(names: &[String]) -> Vec<(String, Rgb)> {
    names.iter().enumerate().map(|(k, n)| (n.clone(), skill_color(k, names.len()))).collect()
}

/// Panels in rows of one per option length (selectors ordered by algorithm, then T).
fn selector_grid(selectors: &[&Group]) -> (Vec<usize>, usize) {
    let mut order: Vec<usize> = (0..selectors.len()).collect();
    let t = |g: &Group| match &g.first().work {
        RunWork::Selector { t_option, .. } => *t_option,
        _ => 0,
    };
    order.sort_by_key(|&i| (selectors[i].first().work.algorithm(), t(selectors[i])));
    let mut ts: Vec<u32> = selectors.iter().map(|g| t(g)).collect();
    ts.sort_unstable();
    ts.dedup();
    (order, ts.len().max(1))
}

/// The skill names of a group's recordings.
fn skill_names(g: &Group) -> Vec<String> {
    g.episodes().map(|e| e.skill_names.clone()).find(|n| !n.is_empty()).unwrap_or_default()
}

/// The mean path of `episodes` (each holding its last point once ended) and, per step, the
/// skill most of them run.
fn mean_path(episodes: &[&Episode]) -> (Vec<(f64, f64)>, Vec<Option<u32>>) {
    let len = episodes.iter().map(|e| e.xy.len()).max().unwrap_or(0);
    let mut path = Vec::with_capacity(len);
    let mut skills = Vec::with_capacity(len);
    for t in 0..len {
        let pts: Vec<(f64, f64)> = episodes.iter().filter_map(|e| e.xy.get(t.min(e.xy.len().saturating_sub(1))).copied()).collect();
        let n = pts.len().max(1) as f64;
        path.push((pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n));
        // xy[t] is the position after step t (xy[0] the start): the skill of step t acts into it
        skills.push(mode(episodes.iter().filter_map(|e| e.skills.get(t.min(e.skills.len().saturating_sub(1))).copied().flatten())));
    }
    (path, skills)
}

fn skill_line(path: Vec<(f64, f64)>, skills: &[Option<u32>], n: usize, strength: f64, width: f64) -> Line {
    let colors = skills.iter().map(|k| k.map_or([120, 120, 120], |k| figures::faint(skill_color(k as usize, n), strength))).collect();
    Line { points: path, colors, width }
}

/// A filled polygon of a panel (data coordinates) and its colour.
type Shape = (Vec<(f64, f64)>, Rgb);
/// A data range (from, to).
type Range = (f64, f64);

/// The hard LunarLander's ground and platform in observation units (grey), from the task's
/// configuration; nothing for other environments.
fn lander_scene(env_id: &str, env_config: &serde_json::Value) -> Vec<Shape> {
    use devvfs_envs::box2d::lunar_lander_hard::{HardLanderConfig, WORLD_H, WORLD_W};
    if !env_id.starts_with("LunarLanderHard") {
        return Vec::new();
    }
    let cfg: HardLanderConfig = serde_json::from_value(env_config.clone()).unwrap_or_default();
    let Ok(env) = cfg.build() else { return Vec::new() };
    let origin_y = env.scene().observation_origin().1;
    let ox = |x: f64| (x - WORLD_W / 2.0) / (WORLD_W / 2.0);
    let oy = |y: f64| (y - origin_y) / (WORLD_H / 2.0);
    let rect = |x0: f64, x1: f64, y0: f64, y1: f64| vec![(ox(x0), oy(y0)), (ox(x1), oy(y0)), (ox(x1), oy(y1)), (ox(x0), oy(y1))];
    let half = cfg.platform_width / 2.0;
    vec![
        (rect(0.0, WORLD_W, cfg.ground_y - 0.4, cfg.ground_y), [200, 200, 200]),
        (rect(cfg.platform_x - half, cfg.platform_x + half, cfg.ground_y, cfg.pad_y()), [200, 200, 200]),
    ]
}

/// The task's picture ranges for trajectories: x over the viewport, y from below the ground
/// to the top (observation units).
fn lander_ranges(shapes: &[Shape]) -> (Option<Range>, Option<Range>) {
    let lo = shapes.iter().flat_map(|(s, _)| s.iter().map(|p| p.1)).fold(f64::INFINITY, f64::min);
    if lo.is_finite() {
        (Some((-1.0, 1.0)), Some((lo, 1.0)))
    } else {
        (None, None)
    }
}

/// Figure 5.3: per selector condition, the mean trajectory (bold) and each seed's (faint),
/// coloured by the active skill.
fn trajectories(selectors: &[&Group]) -> Canvas {
    let (order, cols) = selector_grid(selectors);
    let mut names = Vec::new();
    let mut panels = Vec::new();
    for &i in &order {
        let g = selectors[i];
        let n = skill_names(g);
        if names.is_empty() {
            names = n.clone();
        }
        let first = g.first();
        let (env_id, env_config) = match &first.work {
            RunWork::Selector { env_id, env_config, .. } => (env_id.as_str(), env_config),
            _ => continue,
        };
        let shapes = lander_scene(env_id, env_config);
        let (x_range, y_range) = lander_ranges(&shapes);
        let mut lines = Vec::new();
        for r in &g.runs {
            let eps: Vec<&Episode> = r.episodes.iter().collect();
            if !eps.is_empty() {
                let (p, s) = mean_path(&eps);
                lines.push(skill_line(p, &s, n.len(), 0.35, 1.5));
            }
        }
        let all: Vec<&Episode> = g.episodes().collect();
        if !all.is_empty() {
            let (p, s) = mean_path(&all);
            lines.push(skill_line(p, &s, n.len(), 1.0, 3.5));
        }
        let seeds = g.runs.iter().filter(|r| !r.episodes.is_empty()).count();
        panels.push(Panel {
            title: g.label(),
            x_range,
            y_range,
            shapes,
            lines,
            note: Some(format!("{} episodes, {seeds} seeds", all.len())),
            empty_text: Some("no evaluation yet".into()),
            ..Panel::default()
        });
    }
    figures::draw_figure(&Figure { title: "selector trajectories (x, y) coloured by the active skill".into(), panels, cols, panel_size: (440, 330), legend: skill_legend(&names) })
}

/// Each skill's value over one episode, normalised to [0, 1] by its own range there.
fn normalised_values(e: &Episode) -> Vec<Vec<f64>> {
    let k = e.vfs.iter().map(Vec::len).max().unwrap_or(0);
    (0..k)
        .map(|j| {
            let v: Vec<f64> = e.vfs.iter().map(|z| z.get(j).map_or(f64::NAN, |&x| x as f64)).collect();
            let lo = v.iter().copied().filter(|x| x.is_finite()).fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().filter(|x| x.is_finite()).fold(f64::NEG_INFINITY, f64::max);
            v.iter().map(|x| if hi - lo > 1e-12 { (x - lo) / (hi - lo) } else { 0.5 }).collect()
        })
        .collect()
}

/// Figures 5.4 / 6.4: per selector condition, mean ± sd of each normalised V_k over the first
/// finished seed's evaluation episodes.
fn vfs_figure(selectors: &[&Group]) -> Canvas {
    let (order, cols) = selector_grid(selectors);
    let mut names = Vec::new();
    let mut panels = Vec::new();
    for &i in &order {
        let g = selectors[i];
        let n = skill_names(g);
        if names.is_empty() {
            names = n.clone();
        }
        let Some(run) = g.runs.iter().find(|r| !r.episodes.is_empty()) else {
            panels.push(Panel { title: g.label(), empty_text: Some("no evaluation yet".into()), ..Panel::default() });
            continue;
        };
        let norm: Vec<Vec<Vec<f64>>> = run.episodes.iter().map(normalised_values).collect();
        let k = norm.iter().map(Vec::len).max().unwrap_or(0);
        let len = norm.iter().flat_map(|e| e.iter().map(Vec::len)).max().unwrap_or(0);
        let (mut lines, mut bands) = (Vec::new(), Vec::new());
        for j in 0..k {
            let (mut xs, mut m, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for t in 0..len {
                let v: Vec<f64> = norm.iter().filter_map(|e| e.get(j).and_then(|s| s.get(t)).copied()).filter(|x| x.is_finite()).collect();
                let (Some(mu), Some(s)) = (mean(&v), sd(&v, 0)) else { continue };
                xs.push((t + 1) as f64);
                m.push(mu);
                lo.push(mu - s);
                hi.push(mu + s);
            }
            let color = skill_color(j, k);
            let clamp = |v: Vec<f64>| v.into_iter().map(|x| x.clamp(0.0, 1.0)).collect();
            bands.push(Band { x: xs.clone(), lo: clamp(lo), hi: clamp(hi), color: figures::faint(color, 0.2) });
            lines.push(Line::new(xs.into_iter().zip(m).collect(), color, 2.5));
        }
        panels.push(Panel {
            title: format!("{} seed {}", g.label(), run.plan.seed),
            y_range: Some((0.0, 1.0)),
            bands,
            lines,
            note: Some(format!("{} episodes", run.episodes.len())),
            ..Panel::default()
        });
    }
    figures::draw_figure(&Figure { title: "normalised VFS values V_k over the episode (task steps), mean +- sd".into(), panels, cols, panel_size: (440, 300), legend: skill_legend(&names) })
}

/// Figure 5.5: baseline episodes by outcome.
fn outcomes(baselines: &[&Group]) -> Canvas {
    let mut panels = Vec::new();
    for g in baselines {
        let (env_id, env_config) = match &g.first().work {
            RunWork::Ppo { env_id, env_config, .. } | RunWork::Hiro { env_id, env_config, .. } | RunWork::Selector { env_id, env_config, .. } => (env_id.as_str(), env_config),
        };
        let shapes = lander_scene(env_id, env_config);
        let (x_range, y_range) = lander_ranges(&shapes);
        for (k, (name, color)) in OUTCOMES.iter().enumerate() {
            let eps: Vec<&Episode> = g.episodes().filter(|e| e.outcome() == k).collect();
            panels.push(Panel {
                title: format!("{}: {name}", g.label()),
                x_range,
                y_range,
                shapes: shapes.clone(),
                lines: eps.iter().map(|e| Line::new(e.xy.clone(), *color, 1.5)).collect(),
                note: Some(format!("n = {}", eps.len())),
                ..Panel::default()
            });
        }
    }
    let legend = OUTCOMES.iter().map(|(n, c)| (n.to_string(), *c)).collect();
    figures::draw_figure(&Figure { title: "baseline evaluation episodes by outcome".into(), panels, cols: 3, panel_size: (400, 300), legend })
}

/// The BipedalWalker course's segments along x (name, from, to) from a task's configuration.
fn walker_segments(env_config: &serde_json::Value) -> (Vec<(String, f64, f64)>, f64) {
    use devvfs_envs::box2d::bipedal_walker_course::{CourseConfig, Terrain};
    let cfg: CourseConfig = serde_json::from_value(env_config.clone()).unwrap_or_default();
    let l = cfg.layout(Terrain::Course);
    let mut edges: Vec<(String, f64)> = vec![("start".into(), f64::NEG_INFINITY)];
    if let Some((a, b)) = l.overhang {
        edges.extend([("overhang".into(), a), ("gap".into(), b)]);
    }
    if let Some((a, b)) = l.stairs {
        edges.extend([("stairs".into(), a), ("finish".into(), b)]);
    }
    let segments = edges.iter().enumerate().map(|(i, (n, a))| (n.clone(), *a, edges.get(i + 1).map_or(f64::INFINITY, |e| e.1))).collect();
    (segments, l.finish_x)
}

/// Figure 6.3: per selector condition and terrain segment, the share of steps of each skill.
fn terrain_heatmap(selectors: &[&Group]) -> Result<Canvas, String> {
    let (order, _) = selector_grid(selectors);
    let first = selectors.first().ok_or("no selectors")?;
    let env_config = match &first.first().work {
        RunWork::Selector { env_config, .. } => env_config.clone(),
        _ => serde_json::Value::Null,
    };
    if !first.episodes().any(|e| !e.progress_steps.is_empty()) {
        return Err("the selector episodes carry no `progress` info (not a BipedalWalker course task, or no evaluation yet)".into());
    }
    let (segments, finish_x) = walker_segments(&env_config);
    let names = skill_names(first);
    let n = names.len().max(1);
    let mut rows = Vec::new();
    let mut cells = Vec::new();
    for &i in &order {
        let g = selectors[i];
        rows.push(g.label());
        let mut counts = vec![vec![0usize; n]; segments.len()];
        for e in g.episodes() {
            for (p, k) in e.progress_steps.iter().zip(&e.skills) {
                let x = p * finish_x;
                if let (Some(s), Some(k)) = (segments.iter().position(|(_, a, b)| x >= *a && x < *b), k) {
                    if (*k as usize) < n {
                        counts[s][*k as usize] += 1;
                    }
                }
            }
        }
        cells.push(
            counts
                .iter()
                .map(|c| {
                    let total: usize = c.iter().sum();
                    (total > 0).then(|| {
                        let share: Vec<f64> = c.iter().map(|&x| x as f64 / total as f64).collect();
                        let best = (0..n).max_by(|&a, &b| share[a].total_cmp(&share[b])).unwrap_or(0);
                        let color = (0..n).fold([0.0; 3], |acc, k| {
                            let col = skill_color(k, n);
                            [0, 1, 2].map(|i| acc[i] + share[k] * col[i] as f64)
                        });
                        Cell { color: color.map(|v| v.round() as u8), text: format!("{} {:.0}%", names.get(best).cloned().unwrap_or_default(), 100.0 * share[best]) }
                    })
                })
                .collect(),
        );
    }
    Ok(figures::draw_heatmap(&Heatmap {
        title: "share of task steps per skill on each terrain segment".into(),
        rows,
        cols: segments.iter().map(|s| s.0.clone()).collect(),
        cells,
        legend: skill_legend(&names),
        cell_size: (150, 40),
    }))
}

/// Steps spread evenly over the whole episode.
fn evenly(e: &Episode) -> Vec<(u64, String)> {
    let n = e.steps as u64;
    (0..FILM_FRAMES as u64).map(|k| k * n / (FILM_FRAMES as u64 - 1).max(1)).map(|t| (t, format!("T={t}"))).collect()
}

/// The group's representative episode: the first seed's first successful one, else its first.
fn representative<'a>(g: &'a Group) -> Option<&'a Episode> {
    let run = g.runs.iter().find(|r| !r.episodes.is_empty())?;
    run.episodes.iter().find(|e| e.success == Some(true)).or(run.episodes.first())
}

/// The pictures of `e` at its `steps`, each labelled, shrunk for a filmstrip.
/// `film`, each frame framed in the colour of the skill acting at its step (selector episodes;
/// Figure 7.6's borders).
fn film_by_skill(e: &Episode, steps: &[(u64, String)]) -> Result<Vec<Canvas>, String> {
    let frames = film(e, steps)?;
    let n = e.skill_names.len();
    Ok(frames
        .into_iter()
        .zip(steps)
        .map(|(mut c, (t, _))| {
            // Frame t shows the state after step t: the skill of step t acted into it.
            let skill = e.skills.get((*t as usize).saturating_sub(1).min(e.skills.len().saturating_sub(1))).copied().flatten();
            if let Some(k) = skill {
                let (w, h) = (c.width as f64 - 1.0, c.height as f64 - 1.0);
                c.stroke_polygon(&[(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)], skill_color(k as usize, n), 6.0);
            }
            c
        })
        .collect())
}

fn film(e: &Episode, steps: &[(u64, String)]) -> Result<Vec<Canvas>, String> {
    // read again here: only the few filmstrip episodes' recordings are held, one at a time
    let rec: Recording = devvfs_telemetry::record::read_recording(&e.path).map_err(|x| x.to_string())?;
    let env = devvfs_envs::registry::make_with(&rec.meta.env_id, &rec.meta.env_config).map_err(|x| x.to_string())?;
    let at: Vec<u64> = steps.iter().map(|s| s.0).collect();
    let frames = devvfs_telemetry::replay::frames_at(&rec, env, &at).map_err(|x| x.to_string())?;
    Ok(frames
        .into_iter()
        .filter_map(|(t, c)| {
            let label = steps.iter().find(|s| s.0 == t)?.1.clone();
            let mut c = figures::shrink(&c, FILM_SHRINK);
            figures::label_box(&mut c, &label, 2, 2);
            Some(c)
        })
        .collect())
}

/// Figure 7.6: per selector condition, a success and a failure, framed by the active skill.
fn selector_films(selectors: &[&Group]) -> Result<Canvas, String> {
    let mut rows = Vec::new();
    for g in selectors {
        let success = g.episodes().find(|e| e.success == Some(true));
        let failure = g.episodes().find(|e| e.success != Some(true));
        for (what, e) in [("reached 1.2 m", success), ("did not", failure)] {
            let Some(e) = e else { continue };
            let label = format!("{}: {what} (seed {}, eval seed {})", g.label(), e.seed, e.reset_seed.map_or("-".into(), |s| s.to_string()));
            rows.push((label, film_by_skill(e, &evenly(e)).map_err(|x| format!("{}: {x}", e.path.display()))?));
        }
    }
    if rows.is_empty() {
        return Err("no selector evaluation recordings yet".into());
    }
    Ok(figures::labelled_rows("selector episodes, frames framed by the active skill", &rows))
}

/// A filmstrip row per group (its representative episode at `steps`).
fn filmstrip_rows(title: &str, groups: &[&Group], steps: fn(&Episode) -> Vec<(u64, String)>) -> Result<Canvas, String> {
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for g in groups {
        match representative(g) {
            Some(e) => {
                let outcome = OUTCOMES[e.outcome()].0;
                let label = format!("{} (seed {}, eval seed {}, {outcome}, {} steps)", g.label(), e.seed, e.reset_seed.map_or("-".into(), |s| s.to_string()), e.steps);
                rows.push((label, film(e, &steps(e)).map_err(|x| format!("{}: {x}", e.path.display()))?));
            }
            None => missing.push(g.key.clone()),
        }
    }
    if rows.is_empty() {
        return Err(format!("no evaluation recordings yet ({})", missing.join(", ")));
    }
    Ok(figures::labelled_rows(title, &rows))
}

/// Figure 6.5: frames around the first change of skill of the group's representative episode,
/// with the normalised value of the skill taking over.
fn handover(g: &Group) -> Result<Canvas, String> {
    let e = representative(g).ok_or("no evaluation recordings yet")?;
    let switch = e.skills.windows(2).position(|w| w[0] != w[1]).map(|i| i + 1).ok_or("the episode never changes skill")?;
    let new = e.skills[switch].unwrap_or(0) as usize;
    let norm = normalised_values(e);
    let t = e.t_option.unwrap_or(100) as i64;
    let steps: Vec<(u64, String)> = [-t / 4, 0, t / 4, t / 2, 3 * t / 4, t]
        .iter()
        .map(|d| (switch as i64 + d).clamp(0, e.steps as i64) as u64)
        .map(|s| {
            let v = norm.get(new).and_then(|v| v.get((s as usize).saturating_sub(1))).copied().unwrap_or(f64::NAN);
            (s, format!("T={s} V={v:.2}"))
        })
        .collect();
    let name = e.skill_names.get(new).cloned().unwrap_or_else(|| format!("skill {new}"));
    let frames = film(e, &steps)?;
    Ok(figures::labelled_rows("a skill hand-over", &[(format!("{}: {name} takes over at step {switch} (V = its normalised value)", g.label()), frames)]))
}

#[cfg(test)]
mod tests {
    use super::gait;

    #[test]
    fn gait_counts_contact_share_spells_and_touchdowns() {
        let c = [true, true, false, false, true, true, true, false, true];
        let [fraction, duration, strides] = gait(c.into_iter());
        assert_eq!((fraction, duration, strides), (6.0 / 9.0, 2.0, 2.0));
        assert_eq!(gait([false, false].into_iter()), [0.0, 0.0, 0.0]);
        assert_eq!(gait(std::iter::empty()), [0.0, 0.0, 0.0]);
    }
}
