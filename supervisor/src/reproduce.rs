//! `supervisor reproduce`: run every experiment scenario of the paper, in parallel where the
//! cores allow, and tabulate the paper's outcome next to ours with the measures behind ours.
//!
//! Each scenario runs as its own `supervisor run` process in lockstep, with its own instance and
//! CPU, so the experiments cannot disturb each other and each row is what a user gets by running
//! that file alone.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use shared_types::schema::{load_task_file, Experiment, ResolvedTask};

use crate::perturb::perturb;
use crate::pool::{jobs_or_cpus, run_parallel, run_task_file};
use crate::summary::Summary;
use crate::sweep::{task_file_text, wilson_interval, Z_95};

/// Options of a reproduction.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// Folder of the scenario files (every `*.toml` with an `[experiment]` table).
    pub scenarios: PathBuf,
    /// Where `reproduce.md` and `reproduce.json` go (created if missing).
    pub out: PathBuf,
    /// Scenarios run at once (default: one per allowed CPU).
    pub jobs: Option<usize>,
    /// Run only experiments whose id starts with one of these (all when empty).
    pub only: Vec<String>,
    /// Perturbed runs of each scenario besides the nominal one (0: the nominal run only).
    pub runs: usize,
    /// The executable that runs one scenario (default: this one).
    pub exe: Option<PathBuf>,
    /// Print progress lines.
    pub progress: bool,
}

/// How our run ended, in the words of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Outcome {
    /// Every required object reached the goal.
    Delivered,
    /// Some of several objects reached the goal, too few.
    PartlyDelivered {
        /// Objects that arrived.
        delivered: usize,
        /// Objects in the goal.
        of: usize,
    },
    /// A push ended because object contact was lost.
    ContactLost {
        /// Plant time, s.
        at_s: f64,
    },
    /// The object turned beyond the yaw tolerance.
    TurnedAway {
        /// Yaw change, degrees.
        yaw_deg: f64,
    },
    /// The actions completed, the object moved, but it ended off the goal.
    OffGoal {
        /// Distance from the goal, m.
        error_m: f64,
    },
    /// The run failed otherwise (an action timed out, a fault).
    Failed {
        /// The supervisor's reason.
        reason: String,
    },
}

impl Outcome {
    /// Judge a run's summary.
    pub fn of(summary: &Summary, task: &ResolvedTask) -> Self {
        let goal = &task.task.goal;
        if summary.success {
            return Outcome::Delivered;
        }
        if let Some(at_s) = summary.contact_lost_s {
            return Outcome::ContactLost { at_s };
        }
        let failure = summary.failure.clone().unwrap_or_default();
        if !failure.starts_with("goal missed") {
            return Outcome::Failed { reason: failure };
        }
        if let Some(yaw_error) = summary
            .yaw_error_deg
            .filter(|e| e.abs() > goal.yaw_tolerance_deg)
        {
            return Outcome::TurnedAway { yaw_deg: yaw_error };
        }
        if summary.objects.len() > 1 {
            return Outcome::PartlyDelivered {
                delivered: summary.delivered,
                of: summary.objects.len(),
            };
        }
        Outcome::OffGoal {
            error_m: summary.position_error,
        }
    }

    /// Whether the push achieved what it was for.
    pub fn achieved(&self) -> bool {
        matches!(self, Outcome::Delivered)
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Outcome::Delivered => write!(f, "delivered"),
            Outcome::PartlyDelivered { delivered, of } => {
                write!(f, "{delivered} of {of} delivered")
            }
            Outcome::ContactLost { at_s } => write!(f, "contact lost at {at_s:.1} s"),
            Outcome::TurnedAway { yaw_deg } => write!(f, "turned away by {yaw_deg:.0}°"),
            Outcome::OffGoal { error_m } => {
                write!(f, "pushed, ended {:.0} mm off the goal", error_m * 1000.0)
            }
            Outcome::Failed { reason } => write!(f, "failed: {reason}"),
        }
    }
}

/// How our outcome compares with the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Agreement {
    /// Same verdict.
    Agrees,
    /// The paper reports a success; ours pushed the object but did not bring it within the
    /// tolerance.
    Partly,
    /// Opposite verdicts.
    Differs,
    /// The paper reports no outcome for this case.
    NotReported,
}

impl Agreement {
    /// Compare the paper's verdict (if any) with our outcome. Where the paper counts delivered
    /// objects, the counts must match.
    pub fn of(experiment: &Experiment, ours: &Outcome, delivered: usize) -> Self {
        if let Some(count) = experiment.paper_delivered {
            return if count == delivered {
                Agreement::Agrees
            } else {
                Agreement::Differs
            };
        }
        match (experiment.paper_success, ours) {
            (None, _) => Agreement::NotReported,
            (Some(true), Outcome::Delivered) => Agreement::Agrees,
            (Some(true), Outcome::OffGoal { .. } | Outcome::PartlyDelivered { .. }) => {
                Agreement::Partly
            }
            (Some(true), _) => Agreement::Differs,
            (Some(false), Outcome::Delivered) => Agreement::Differs,
            (Some(false), _) => Agreement::Agrees,
        }
    }

    fn mark(self) -> &'static str {
        match self {
            Agreement::Agrees => "yes",
            Agreement::Partly => "partly",
            Agreement::Differs => "**no**",
            Agreement::NotReported => "n/a",
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The scenario file.
    pub file: String,
    /// The experiment as the scenario describes it.
    pub experiment: Experiment,
    /// End-effector name.
    pub end_effector: String,
    /// Our outcome.
    pub outcome: Outcome,
    /// Ours against the paper's.
    pub agreement: Agreement,
    /// Our run's summary.
    pub summary: Summary,
    /// The perturbed runs, if asked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<RunRate>,
}

/// How often the perturbed runs of a scenario achieved it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRate {
    /// Perturbed runs.
    pub runs: usize,
    /// Runs whose objects were delivered.
    pub achieved: usize,
    /// 95 % Wilson interval of the rate.
    pub wilson_95: [f64; 2],
    /// Each run's outcome, in run order.
    pub outcomes: Vec<String>,
}

impl RunRate {
    fn of(outcomes: &[Outcome]) -> Self {
        let achieved = outcomes.iter().filter(|o| o.achieved()).count();
        let (low, high) = wilson_interval(achieved, outcomes.len(), Z_95);
        Self {
            runs: outcomes.len(),
            achieved,
            wilson_95: [low, high],
            outcomes: outcomes.iter().map(|o| o.to_string()).collect(),
        }
    }
}

/// One run of the reproduction: a scenario's nominal run, or one of its perturbed ones.
struct Job {
    scenario: usize,
    /// None: the scenario file as it is.
    run: Option<usize>,
    file: PathBuf,
}

/// The seed of perturbed run `run` of the experiment `id`: fixed by both, so that the rates
/// are the same from one reproduction to the next.
fn perturbation_seed(id: &str, run: usize) -> u64 {
    let name = id.bytes().fold(0xCBF2_9CE4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01B3)
    });
    name ^ (run as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The whole reproduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Rows in scenario order.
    pub rows: Vec<Row>,
    /// Wall time of the whole reproduction, s.
    pub wall_s: f64,
    /// Scenarios run at once.
    pub jobs: usize,
}

/// The experiment scenarios in `dir`, sorted by file name, filtered by `only`.
pub fn find_scenarios(dir: &Path, only: &[String]) -> Result<Vec<(PathBuf, ResolvedTask)>> {
    let entries = std::fs::read_dir(dir).with_context(|| {
        format!(
            "cannot read the scenario folder {} (run from the repository root, or give --scenarios)",
            dir.display()
        )
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut found = Vec::new();
    for file in files {
        let task = load_task_file(&file).map_err(|e| anyhow::anyhow!("{e}"))?;
        let Some(experiment) = &task.task.experiment else {
            continue;
        };
        if only.is_empty() || only.iter().any(|p| experiment.id.starts_with(p.as_str())) {
            found.push((file, task));
        }
    }
    if found.is_empty() {
        bail!("no experiment scenarios in {}", dir.display());
    }
    Ok(found)
}

/// Run every scenario and build the report.
pub fn reproduce(options: &ReproduceOptions) -> Result<Report> {
    let started = Instant::now();
    let scenarios = find_scenarios(&options.scenarios, &options.only)?;
    let exe = match &options.exe {
        Some(exe) => exe.clone(),
        None => crate::launch::own_executable()?,
    };
    let scratch = std::env::temp_dir().join(format!("pushstack-reproduce-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .with_context(|| format!("cannot create {}", scratch.display()))?;
    let mut queue = Vec::new();
    for (scenario, (file, task)) in scenarios.iter().enumerate() {
        queue.push(Job {
            scenario,
            run: None,
            file: file.clone(),
        });
        let id = task.task.experiment.as_ref().map_or("", |e| e.id.as_str());
        for run in 0..options.runs {
            let (text, _) = task_file_text(&perturb(task, perturbation_seed(id, run)))
                .with_context(|| format!("{} perturbed", file.display()))?;
            let path = scratch.join(format!("{id}-run{run}.toml"));
            std::fs::write(&path, text)
                .with_context(|| format!("cannot write {}", path.display()))?;
            queue.push(Job {
                scenario,
                run: Some(run),
                file: path,
            });
        }
    }
    let jobs = jobs_or_cpus(options.jobs).min(queue.len());
    let finished = Mutex::new(0usize);
    let total = queue.len();
    let results = run_parallel(
        &queue,
        jobs,
        |job, cpu| run_task_file(&exe, &job.file, cpu, &scratch),
        |_, job, result, seconds| {
            let (_, task) = &scenarios[job.scenario];
            if !options.progress {
                return;
            }
            let mut done = finished.lock().expect("progress lock");
            *done += 1;
            let id = task.task.experiment.as_ref().map_or("", |e| e.id.as_str());
            let verdict = match result {
                Ok(summary) => Outcome::of(summary, task).to_string(),
                Err(e) => format!("ERROR: {e:#}"),
            };
            let run = job
                .run
                .map_or_else(String::new, |r| format!(" run {}", r + 1));
            let width = total.to_string().len().max(2);
            eprintln!(
                "[{:>width$}/{total}] {id:<6}{run:<7} {:<60} {verdict} ({seconds:.1} s)",
                *done, task.task.name,
            );
        },
    );
    std::fs::remove_dir_all(&scratch).ok();

    let mut nominal: Vec<Option<Summary>> = scenarios.iter().map(|_| None).collect();
    let mut perturbed: Vec<Vec<Outcome>> = scenarios.iter().map(|_| Vec::new()).collect();
    for (job, result) in queue.iter().zip(results) {
        let summary = result?;
        match job.run {
            None => nominal[job.scenario] = Some(summary),
            Some(_) => {
                perturbed[job.scenario].push(Outcome::of(&summary, &scenarios[job.scenario].1))
            }
        }
    }
    let mut rows = Vec::new();
    for (((file, task), summary), outcomes) in scenarios.iter().zip(nominal).zip(perturbed) {
        let summary = summary.expect("every scenario ran nominally");
        let experiment = task
            .task
            .experiment
            .clone()
            .expect("filtered on experiments");
        let outcome = Outcome::of(&summary, task);
        rows.push(Row {
            file: file.display().to_string(),
            agreement: Agreement::of(&experiment, &outcome, summary.delivered),
            end_effector: task.scene().end_effector.name.clone(),
            experiment,
            outcome,
            summary,
            rate: (!outcomes.is_empty()).then(|| RunRate::of(&outcomes)),
        });
    }
    Ok(Report {
        rows,
        wall_s: started.elapsed().as_secs_f64(),
        jobs,
    })
}

fn optional(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "–".to_string(), |v| format!("{v:.digits$}"))
}

impl Report {
    /// The table as Markdown.
    pub fn markdown(&self) -> String {
        let rates = self.rows.iter().any(|r| r.rate.is_some());
        let mut text = String::from(
            "| exp. | § | setup | paper | ours | agrees | max \\|F\\| N | max \\|τz\\| N·m | error mm | yaw ° | contact lost s | delivered |",
        );
        text.push_str(if rates {
            " paper's runs | perturbed runs achieved | 95 % Wilson |\n|---|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n"
        } else {
            "\n|---|---|---|---|---|---|---:|---:|---:|---:|---:|---:|\n"
        });
        for row in &self.rows {
            let s = &row.summary;
            let e = &row.experiment;
            text.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {:.1} | {:.3} | {:.0} | {:.1} | {} | {}/{} |",
                e.id,
                e.section,
                e.title,
                e.paper,
                row.outcome,
                row.agreement.mark(),
                s.max_force,
                s.max_torque_z,
                s.position_error * 1000.0,
                s.yaw_change_deg,
                optional(s.contact_lost_s, 1),
                s.delivered,
                s.objects.len(),
            ));
            if let Some(rate) = row.rate.as_ref().filter(|_| rates) {
                text.push_str(&format!(
                    " {} | {}/{} | {:.0}–{:.0} % |",
                    e.paper_runs
                        .map_or_else(|| "–".to_string(), |p| format!("{}/{}", p.achieved, p.of)),
                    rate.achieved,
                    rate.runs,
                    rate.wilson_95[0] * 100.0,
                    rate.wilson_95[1] * 100.0
                ));
            } else if rates {
                text.push_str(" – | – | – |");
            }
            text.push('\n');
        }
        let agree = |a: Agreement| self.rows.iter().filter(|r| r.agreement == a).count();
        text.push_str(&format!(
            "\n{} experiments: {} agree with the paper, {} partly, {} differ, {} not reported by it. \
             {} scenarios at a time, {:.1} s wall in all.\n",
            self.rows.len(),
            agree(Agreement::Agrees),
            agree(Agreement::Partly),
            agree(Agreement::Differs),
            agree(Agreement::NotReported),
            self.jobs,
            self.wall_s
        ));
        text
    }

    /// Write `reproduce.md` and `reproduce.json` into `dir`; their paths.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let md = dir.join("reproduce.md");
        let json = dir.join("reproduce.json");
        std::fs::write(&md, self.markdown())
            .with_context(|| format!("cannot write {}", md.display()))?;
        std::fs::write(&json, serde_json::to_string_pretty(self)?)
            .with_context(|| format!("cannot write {}", json.display()))?;
        Ok(vec![md, json])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn experiment(paper_success: Option<bool>, paper_delivered: Option<usize>) -> Experiment {
        Experiment {
            id: "x".into(),
            section: "3".into(),
            title: "t".into(),
            paper: "p".into(),
            paper_success,
            paper_delivered,
            paper_runs: None,
        }
    }

    #[test]
    fn agreement_compares_verdicts() {
        let off = Outcome::OffGoal { error_m: 0.04 };
        let lost = Outcome::ContactLost { at_s: 12.0 };
        let done = Outcome::Delivered;
        let yes = experiment(Some(true), None);
        let no = experiment(Some(false), None);
        assert_eq!(Agreement::of(&yes, &done, 1), Agreement::Agrees);
        assert_eq!(Agreement::of(&yes, &off, 0), Agreement::Partly);
        assert_eq!(Agreement::of(&yes, &lost, 0), Agreement::Differs);
        assert_eq!(Agreement::of(&no, &lost, 0), Agreement::Agrees);
        assert_eq!(Agreement::of(&no, &done, 1), Agreement::Differs);
        assert_eq!(
            Agreement::of(&experiment(None, None), &lost, 0),
            Agreement::NotReported
        );
    }

    #[test]
    fn delivered_counts_must_match_where_the_paper_counts() {
        let two = experiment(Some(false), Some(2));
        let partly = Outcome::PartlyDelivered {
            delivered: 2,
            of: 3,
        };
        assert_eq!(Agreement::of(&two, &partly, 2), Agreement::Agrees);
        let none = Outcome::PartlyDelivered {
            delivered: 0,
            of: 3,
        };
        assert_eq!(Agreement::of(&two, &none, 0), Agreement::Differs);
    }

    #[test]
    fn outcomes_read_as_table_cells() {
        assert_eq!(
            Outcome::ContactLost { at_s: 15.91 }.to_string(),
            "contact lost at 15.9 s"
        );
        assert_eq!(
            Outcome::OffGoal { error_m: 0.0374 }.to_string(),
            "pushed, ended 37 mm off the goal"
        );
        assert_eq!(
            Outcome::PartlyDelivered {
                delivered: 2,
                of: 3
            }
            .to_string(),
            "2 of 3 delivered"
        );
    }

    #[test]
    fn a_folder_without_scenarios_is_an_error() {
        let dir = std::env::temp_dir().join(format!("pushstack-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = find_scenarios(&dir, &[]).unwrap_err();
        assert!(e.to_string().contains("no experiment scenarios"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
        let e = find_scenarios(Path::new("/nonexistent/scenarios"), &[]).unwrap_err();
        assert!(
            e.to_string().contains("cannot read the scenario folder"),
            "{e}"
        );
    }
}
