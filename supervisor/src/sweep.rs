//! `supervisor sweep SWEEP.toml`: how often each strategy succeeds over a space of tasks.
//!
//! The sweep file (see [`shared_types::sweep`]) names a base task, uniform distributions over
//! some of its parameters and the strategies to compare. N samples are drawn from a seeded
//! generator of this module's own ([`SplitMix`]), so that the same seed draws the same samples
//! on every machine; every strategy runs on every sample, each trial a lockstep run of its own
//! ([`crate::pool`]), so the same seed gives the same results. The report gives per strategy
//! the success rate with its 95 % Wilson interval and the failures by class, as Markdown, JSON
//! and a PNG map of success over two of the parameters.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};
use shared_types::schema::{
    default_task, load_task_file, parse_task, Action, FrictionCombine, PushMode, ResolvedTask,
    Shape, YawMode,
};
use shared_types::sweep::{load_sweep_file, Parameter, Range, Strategy, SweepFile};

use crate::pool::{jobs_or_cpus, run_parallel, run_task_file};
use crate::reproduce::Outcome;
use crate::summary::Summary;

/// A small deterministic generator (SplitMix64). Its output is fixed by its seed alone, on
/// every machine and whatever version of any crate is linked: a sweep's samples are part of
/// its result.
#[derive(Debug, Clone)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi].
    pub fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + self.uniform() * (hi - lo)
    }
}

/// One point of the parameter space: a value per swept parameter, by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Its number, from 0.
    pub index: usize,
    /// The drawn values.
    pub values: BTreeMap<String, f64>,
}

impl Sample {
    fn get(&self, parameter: Parameter) -> Option<f64> {
        self.values.get(parameter.name()).copied()
    }
}

/// Draw one value of `parameter` from `range`.
fn draw(parameter: Parameter, range: Range, rng: &mut SplitMix) -> f64 {
    match parameter {
        // A whole number, every one in the range equally likely.
        Parameter::NoiseSeed => (range.min + rng.uniform() * (range.max - range.min + 1.0))
            .floor()
            .min(range.max),
        _ => rng.between(range.min, range.max),
    }
}

/// The sweep's samples: drawn in order, each parameter in [`Parameter::ALL`] order, so that a
/// larger `samples` keeps the smaller sweep's samples as its first ones.
pub fn draw_samples(sweep: &SweepFile) -> Vec<Sample> {
    let mut rng = SplitMix::new(sweep.seed);
    let given = sweep.parameters.given();
    (0..sweep.samples)
        .map(|index| Sample {
            index,
            values: given
                .iter()
                .map(|(p, r)| (p.name().to_string(), draw(*p, *r, &mut rng)))
                .collect(),
        })
        .collect()
}

/// How the goal's (first) object of a task is found.
fn goal_object_index(task: &ResolvedTask) -> Result<usize> {
    let name = task
        .task
        .goal
        .targets()
        .first()
        .map(|s| s.to_string())
        .ok_or_else(|| anyhow!("the base task's goal names no object"))?;
    task.scene()
        .objects
        .iter()
        .position(|o| o.name == name)
        .ok_or_else(|| anyhow!("no goal object `{name}` in the base task's scene"))
}

/// Set the push strategy on every push (not drag) of the task.
pub fn apply_strategy(task: &mut ResolvedTask, strategy: Strategy) {
    let (align, yaw) = match strategy {
        Strategy::ClosedLoop => (true, YawMode::None),
        Strategy::OpenLoop => (false, YawMode::None),
        Strategy::Oscillate => (false, YawMode::Oscillate),
        Strategy::YawFeedback => (false, YawMode::Torque),
    };
    for action in &mut task.task.actions {
        if let Action::Push(p) = action {
            if p.mode == PushMode::Push {
                p.align = align;
                p.yaw = yaw;
            }
        }
    }
}

/// The base task with the sample's values set.
pub fn apply_sample(base: &ResolvedTask, sample: &Sample) -> Result<ResolvedTask> {
    let mut task = base.clone();
    let index = goal_object_index(&task)?;
    let scene = task
        .task
        .scene
        .as_mut()
        .expect("a resolved task holds its scene");
    let object = &mut scene.objects[index];
    if let Some(mass) = sample.get(Parameter::Mass) {
        object.mass = mass;
    }
    if let Some(scale) = sample.get(Parameter::WidthScale) {
        for shape in &mut object.shapes {
            match shape {
                Shape::Box { size, offset, .. } => {
                    size[0] *= scale;
                    offset[0] *= scale;
                }
                _ => bail!(
                    "width_scale scales box shapes only; `{}` has others",
                    object.name
                ),
            }
        }
    }
    if let Some(yaw) = sample.get(Parameter::YawDeg) {
        object.yaw_deg = yaw;
    }
    let object_position = object.position;
    if let Some(seed) = sample.get(Parameter::NoiseSeed) {
        scene.sensor.errors.seed = seed as u64;
    }
    let tool = &mut scene.end_effector;
    if let Some(offset) = sample.get(Parameter::Offset) {
        // Move the tool's start along its own x so that its centre sits `offset` from the
        // object's centre, keeping its distance along the push direction.
        let yaw = tool.start_yaw_deg.to_radians();
        let along = [yaw.cos(), yaw.sin()];
        let now = (tool.start_position[0] - object_position[0]) * along[0]
            + (tool.start_position[1] - object_position[1]) * along[1];
        tool.start_position[0] += (offset - now) * along[0];
        tool.start_position[1] += (offset - now) * along[1];
    }
    let table = sample.get(Parameter::TableFriction);
    let pusher = sample.get(Parameter::PusherFriction);
    if table.is_some() || pusher.is_some() {
        let object = &scene.objects[index];
        if object.friction_combine != FrictionCombine::Min
            || scene.end_effector.friction_combine != FrictionCombine::Min
        {
            bail!(
                "table_friction and pusher_friction set the coefficients under the `min` rule; \
                 the base task's object or tool uses `friction_combine = \"max\"`"
            );
        }
        if let Some(t) = table {
            scene.table.friction = t;
        }
        if let Some(p) = pusher {
            scene.end_effector.friction = p;
        }
        // Under `min` the lower coefficient governs: an object at least as rough as both
        // leaves the table's on the table and the tool's on the tool.
        scene.objects[index].friction = scene.table.friction.max(scene.end_effector.friction);
    }
    Ok(task)
}

/// The task as a file of its own, checked as any task file is: its text and its parsed form.
/// A relative robot file is made absolute, as the file is written elsewhere.
pub fn task_file_text(task: &ResolvedTask) -> Result<(String, ResolvedTask)> {
    let mut written = task.task.clone();
    if let Some(robot) = &written.robot_file {
        let dir = task.source.parent().unwrap_or_else(|| Path::new("."));
        written.robot_file = Some(dir.join(robot).display().to_string());
    }
    let text = toml::to_string(&written).context("cannot write the trial's task")?;
    let parsed = parse_task(&text, Path::new("<trial task>"), None)
        .map_err(|e| anyhow!("the sample makes an invalid task: {e}"))?;
    Ok((text, parsed))
}

/// Why a trial failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureClass {
    /// The approach never felt the object (the translate did not end on contact).
    NeverFelt,
    /// A push lost object contact.
    ContactLost,
    /// The object turned beyond the yaw tolerance.
    TurnedAway,
    /// The push completed but the object ended off the goal.
    OffGoal,
    /// An action or the task ran out of time.
    Timeout,
    /// Anything else (a fault, bad input).
    Other,
}

impl FailureClass {
    /// Every class, in the table's order.
    pub const ALL: [FailureClass; 6] = [
        FailureClass::NeverFelt,
        FailureClass::ContactLost,
        FailureClass::TurnedAway,
        FailureClass::OffGoal,
        FailureClass::Timeout,
        FailureClass::Other,
    ];

    /// The class of a run (None: it succeeded).
    pub fn of(summary: &Summary, task: &ResolvedTask) -> Option<Self> {
        if summary.success {
            return None;
        }
        let approached = summary
            .phases
            .iter()
            .any(|p| p.action == "translate" && p.outcome == "done");
        let approaches = task
            .task
            .actions
            .iter()
            .any(|a| matches!(a, Action::Translate(_)));
        if approaches && !approached {
            return Some(FailureClass::NeverFelt);
        }
        Some(match Outcome::of(summary, task) {
            Outcome::ContactLost { .. } => FailureClass::ContactLost,
            Outcome::TurnedAway { .. } => FailureClass::TurnedAway,
            Outcome::OffGoal { .. } | Outcome::PartlyDelivered { .. } => FailureClass::OffGoal,
            Outcome::Failed { reason } if reason.contains("timeout") => FailureClass::Timeout,
            Outcome::Failed { .. } | Outcome::Delivered => FailureClass::Other,
        })
    }

    /// The name in the table.
    pub fn label(&self) -> &'static str {
        match self {
            FailureClass::NeverFelt => "never felt",
            FailureClass::ContactLost => "contact lost",
            FailureClass::TurnedAway => "turned away",
            FailureClass::OffGoal => "off the goal",
            FailureClass::Timeout => "timeout",
            FailureClass::Other => "other",
        }
    }
}

/// The 95 % (z = 1.96) Wilson score interval of `successes` in `n` trials: unlike the normal
/// approximation it stays within [0, 1] and is meaningful at 0 or n successes.
pub fn wilson_interval(successes: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// z of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_964;

/// One strategy on one sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// The sample's number.
    pub sample: usize,
    /// The strategy.
    pub strategy: Strategy,
    /// The sample's values.
    pub values: BTreeMap<String, f64>,
    /// Whether the push succeeded.
    pub success: bool,
    /// Why not, as a class.
    pub class: Option<FailureClass>,
    /// Why not, in the supervisor's words.
    pub failure: Option<String>,
    /// The goal object's distance from the goal, m.
    pub position_error_m: f64,
    /// Its yaw change, degrees.
    pub yaw_change_deg: f64,
    /// Switches of the alignment between resting and sliding.
    pub align_switches: u32,
    /// Plant time of the run, s.
    pub simulated_s: f64,
}

/// One strategy over the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrategyStats {
    /// The strategy.
    pub strategy: Strategy,
    /// Trials run.
    pub trials: usize,
    /// Trials that succeeded.
    pub succeeded: usize,
    /// Their share.
    pub rate: f64,
    /// 95 % Wilson interval of the rate.
    pub wilson_95: [f64; 2],
    /// Failures by class (every class, zero included).
    pub failures: BTreeMap<FailureClass, usize>,
    /// Mean position error of its successes, mm.
    pub mean_error_mm: Option<f64>,
    /// Mean position error on the samples every strategy succeeded on, mm: the accuracy
    /// compared where all of them work.
    pub mean_error_mm_where_all_succeed: Option<f64>,
    /// Median and largest alignment switch count per trial.
    pub switches_median: u32,
    /// See `switches_median`.
    pub switches_max: u32,
}

/// How long the sweep took: the only part of the report that differs from run to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time of the whole sweep, s.
    pub wall_s: f64,
    /// Trials run at once.
    pub jobs: usize,
    /// Trials per wall minute.
    pub trials_per_minute: f64,
    /// Plant time simulated over all trials per wall second.
    pub simulated_per_wall_s: f64,
}

/// The whole sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepReport {
    /// The sweep's name.
    pub name: String,
    /// The sweep file.
    pub file: String,
    /// The seed of the draw.
    pub seed: u64,
    /// Samples drawn.
    pub samples: usize,
    /// The success map's axes.
    pub map: [Parameter; 2],
    /// Per strategy, in the file's order.
    pub strategies: Vec<StrategyStats>,
    /// Every trial, by sample then strategy.
    pub trials: Vec<Trial>,
    /// How long it took.
    pub timing: Timing,
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Per-strategy statistics of `trials`.
pub fn statistics(strategies: &[Strategy], trials: &[Trial]) -> Vec<StrategyStats> {
    let all_succeed = |sample: usize| {
        trials
            .iter()
            .filter(|t| t.sample == sample)
            .all(|t| t.success)
    };
    strategies
        .iter()
        .map(|&strategy| {
            let mine: Vec<&Trial> = trials.iter().filter(|t| t.strategy == strategy).collect();
            let succeeded = mine.iter().filter(|t| t.success).count();
            let (low, high) = wilson_interval(succeeded, mine.len(), Z_95);
            let mut failures: BTreeMap<FailureClass, usize> =
                FailureClass::ALL.into_iter().map(|c| (c, 0)).collect();
            for class in mine.iter().filter_map(|t| t.class) {
                *failures.entry(class).or_default() += 1;
            }
            let mut switches: Vec<u32> = mine.iter().map(|t| t.align_switches).collect();
            switches.sort_unstable();
            StrategyStats {
                strategy,
                trials: mine.len(),
                succeeded,
                rate: if mine.is_empty() {
                    0.0
                } else {
                    succeeded as f64 / mine.len() as f64
                },
                wilson_95: [low, high],
                failures,
                mean_error_mm: mean(
                    mine.iter()
                        .filter(|t| t.success)
                        .map(|t| t.position_error_m * 1e3),
                ),
                mean_error_mm_where_all_succeed: mean(
                    mine.iter()
                        .filter(|t| all_succeed(t.sample))
                        .map(|t| t.position_error_m * 1e3),
                ),
                switches_median: switches.get(switches.len() / 2).copied().unwrap_or(0),
                switches_max: switches.last().copied().unwrap_or(0),
            }
        })
        .collect()
}

/// Options of a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The sweep file.
    pub file: PathBuf,
    /// Trials run at once (default: one per allowed CPU).
    pub jobs: Option<usize>,
    /// The executable that runs one trial (default: this one).
    pub exe: Option<PathBuf>,
    /// Print a line per trial.
    pub progress: bool,
}

/// Load the sweep file and its base task.
pub fn load(file: &Path) -> Result<(SweepFile, ResolvedTask)> {
    let sweep = load_sweep_file(file).map_err(|e| anyhow!("{e}"))?;
    let base = match sweep.task_path(file) {
        Some(path) => load_task_file(&path).map_err(|e| anyhow!("{e}"))?,
        None => default_task(),
    };
    goal_object_index(&base)?;
    Ok((sweep, base))
}

/// Run a sweep.
pub fn sweep(options: &SweepOptions) -> Result<SweepReport> {
    let started = Instant::now();
    let (sweep, base) = load(&options.file)?;
    let exe = match &options.exe {
        Some(exe) => exe.clone(),
        None => crate::launch::own_executable()?,
    };
    let samples = draw_samples(&sweep);
    // Every trial's task is made and checked before any runs: a sample the task file refuses
    // is the sweep's error, not a failed trial.
    let mut trials = Vec::new();
    for sample in &samples {
        let task =
            apply_sample(&base, sample).with_context(|| format!("sample {}", sample.index))?;
        for &strategy in &sweep.strategies {
            let mut task = task.clone();
            apply_strategy(&mut task, strategy);
            let (text, parsed) = task_file_text(&task)
                .with_context(|| format!("sample {} ({})", sample.index, strategy.name()))?;
            trials.push((sample, strategy, text, parsed));
        }
    }
    let scratch = std::env::temp_dir().join(format!("pushstack-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .with_context(|| format!("cannot create {}", scratch.display()))?;
    let jobs = jobs_or_cpus(options.jobs).min(trials.len());
    let finished = Mutex::new(0usize);
    let total = trials.len();
    let results = run_parallel(
        &trials,
        jobs,
        |(sample, strategy, text, _), cpu| {
            let file = scratch.join(format!("trial-{}-{}.toml", sample.index, strategy.name()));
            std::fs::write(&file, text)
                .with_context(|| format!("cannot write {}", file.display()))?;
            let summary = run_task_file(&exe, &file, cpu, &scratch);
            std::fs::remove_file(&file).ok();
            summary
        },
        |_, (sample, strategy, _, task), result: &Result<Summary>, seconds| {
            if !options.progress {
                return;
            }
            let mut done = finished.lock().expect("progress lock");
            *done += 1;
            let verdict = match result {
                Ok(summary) => Outcome::of(summary, task).to_string(),
                Err(e) => format!("ERROR: {e:#}"),
            };
            eprintln!(
                "[{:>4}/{total}] sample {:>4} {:<12} {verdict} ({seconds:.1} s)",
                *done,
                sample.index,
                strategy.name()
            );
        },
    );
    std::fs::remove_dir_all(&scratch).ok();

    let mut done = Vec::new();
    let mut simulated = 0.0;
    for ((sample, strategy, _, task), result) in trials.iter().zip(results) {
        let summary = result?;
        simulated += summary.simulated_s;
        done.push(Trial {
            sample: sample.index,
            strategy: *strategy,
            values: sample.values.clone(),
            success: summary.success,
            class: FailureClass::of(&summary, task),
            failure: summary.failure.clone(),
            position_error_m: summary.position_error,
            yaw_change_deg: summary.yaw_change_deg,
            align_switches: summary.align_switches,
            simulated_s: summary.simulated_s,
        });
    }
    let wall_s = started.elapsed().as_secs_f64();
    Ok(SweepReport {
        name: sweep.name.clone(),
        file: options.file.display().to_string(),
        seed: sweep.seed,
        samples: sweep.samples,
        map: sweep.map_axes(),
        strategies: statistics(&sweep.strategies, &done),
        trials: done,
        timing: Timing {
            wall_s,
            jobs,
            trials_per_minute: total as f64 / wall_s * 60.0,
            simulated_per_wall_s: simulated / wall_s,
        },
    })
}

fn optional(value: Option<f64>) -> String {
    value.map_or_else(|| "–".to_string(), |v| format!("{v:.1}"))
}

impl SweepReport {
    /// The table as Markdown.
    pub fn markdown(&self) -> String {
        let mut text = format!(
            "Sweep `{}` ({}): {} samples, seed {}.\n\n\
             | strategy | succeeded | rate | 95 % Wilson | {} | mean error mm | mean error mm where all succeed | switches median / max |\n\
             |---|---:|---:|---|{}---:|---:|---|\n",
            self.name,
            self.file,
            self.samples,
            self.seed,
            FailureClass::ALL.map(|c| c.label()).join(" | "),
            "---:|".repeat(FailureClass::ALL.len()),
        );
        for s in &self.strategies {
            let failures: Vec<String> = FailureClass::ALL
                .iter()
                .map(|c| s.failures.get(c).copied().unwrap_or(0).to_string())
                .collect();
            text.push_str(&format!(
                "| {} | {}/{} | {:.1} % | {:.1}–{:.1} % | {} | {} | {} | {} / {} |\n",
                s.strategy.name(),
                s.succeeded,
                s.trials,
                s.rate * 100.0,
                s.wilson_95[0] * 100.0,
                s.wilson_95[1] * 100.0,
                failures.join(" | "),
                optional(s.mean_error_mm),
                optional(s.mean_error_mm_where_all_succeed),
                s.switches_median,
                s.switches_max,
            ));
        }
        text.push_str(&format!(
            "\n{} trials, {} at a time: {:.1} s wall, {:.1} trials per minute, {:.1} s simulated \
             per wall second.\n",
            self.trials.len(),
            self.timing.jobs,
            self.timing.wall_s,
            self.timing.trials_per_minute,
            self.timing.simulated_per_wall_s,
        ));
        text
    }

    /// Write `<stem>.md`, `<stem>.json` and `<stem>-map.png` into `dir`; their paths.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let md = dir.join(format!("{stem}.md"));
        let json = dir.join(format!("{stem}.json"));
        let png = dir.join(format!("{stem}-map.png"));
        std::fs::write(&md, self.markdown())
            .with_context(|| format!("cannot write {}", md.display()))?;
        std::fs::write(&json, serde_json::to_string_pretty(self)?)
            .with_context(|| format!("cannot write {}", json.display()))?;
        let [x, y] = self.map;
        let panels: Vec<plots::MapPanel> = self
            .strategies
            .iter()
            .map(|s| plots::MapPanel {
                title: format!(
                    "{}: {}/{} ({:.0} %)",
                    s.strategy.name(),
                    s.succeeded,
                    s.trials,
                    s.rate * 100.0
                ),
                points: self
                    .trials
                    .iter()
                    .filter(|t| t.strategy == s.strategy)
                    .map(|t| plots::MapPoint {
                        x: t.values.get(x.name()).copied().unwrap_or(f64::NAN),
                        y: t.values.get(y.name()).copied().unwrap_or(f64::NAN),
                        success: t.success,
                    })
                    .collect(),
            })
            .collect();
        plots::draw_success_map(
            &format!("{}: success (green) and failure (red)", self.name),
            x.name(),
            y.name(),
            &panels,
            &png,
        )
        .with_context(|| format!("cannot draw {}", png.display()))?;
        Ok(vec![md, json, png])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::sweep::parse_sweep;

    fn sweep(text: &str) -> SweepFile {
        parse_sweep(text, Path::new("s.toml")).unwrap()
    }

    const SWEEP: &str = r#"name = "t"
samples = 50
seed = 3
strategies = ["closed-loop", "open-loop"]
[parameters]
mass = { min = 0.3, max = 5.0 }
offset = { min = -0.075, max = 0.075 }
yaw_deg = { min = -15.0, max = 15.0 }
table_friction = { min = 0.2, max = 0.8 }
pusher_friction = { min = 0.1, max = 0.4 }
noise_seed = { min = 1, max = 3 }
"#;

    #[test]
    fn the_same_seed_draws_the_same_samples_within_their_ranges() {
        let s = sweep(SWEEP);
        let a = draw_samples(&s);
        assert_eq!(a, draw_samples(&s));
        let other = sweep(&SWEEP.replace("seed = 3", "seed = 4"));
        assert_ne!(a, draw_samples(&other));
        for sample in &a {
            let v = |name: &str| sample.values[name];
            assert!((0.3..=5.0).contains(&v("mass")));
            assert!((-0.075..=0.075).contains(&v("offset")));
            assert!([1.0, 2.0, 3.0].contains(&v("noise_seed")), "{sample:?}");
        }
        // More samples keep the first ones.
        let more = sweep(&SWEEP.replace("samples = 50", "samples = 60"));
        assert_eq!(&draw_samples(&more)[..50], &a[..]);
    }

    #[test]
    fn a_sample_sets_the_task_and_the_strategy_the_pushes() {
        let base = default_task();
        let mut values = BTreeMap::new();
        for (k, v) in [
            ("mass", 0.4),
            ("offset", -0.05),
            ("yaw_deg", 10.0),
            ("table_friction", 0.7),
            ("pusher_friction", 0.3),
            ("noise_seed", 9.0),
        ] {
            values.insert(k.to_string(), v);
        }
        let mut task = apply_sample(&base, &Sample { index: 0, values }).unwrap();
        apply_strategy(&mut task, Strategy::OpenLoop);
        let (_, task) = task_file_text(&task).unwrap();
        let scene = task.scene();
        let block = &scene.objects[0];
        assert_eq!((block.mass, block.yaw_deg), (0.4, 10.0));
        assert!((scene.end_effector.start_position[0] - (block.position[0] - 0.05)).abs() < 1e-12);
        assert_eq!(scene.end_effector.start_position[1], -0.125);
        // Under the min rule the table's and the tool's coefficients govern.
        assert_eq!(
            (scene.table.friction, scene.end_effector.friction),
            (0.7, 0.3)
        );
        assert_eq!(block.friction, 0.7);
        assert_eq!(scene.sensor.errors.seed, 9);
        let pushes: Vec<_> = task
            .task
            .actions
            .iter()
            .filter_map(|a| match a {
                Action::Push(p) => Some((p.align, p.yaw)),
                _ => None,
            })
            .collect();
        assert_eq!(pushes, vec![(false, YawMode::None)]);
    }

    #[test]
    fn the_wilson_interval_matches_known_values() {
        let close = |(a, b): (f64, f64), (x, y): (f64, f64)| {
            assert!((a - x).abs() < 5e-4 && (b - y).abs() < 5e-4, "({a}, {b})")
        };
        close(wilson_interval(5, 10, Z_95), (0.2366, 0.7634));
        close(wilson_interval(0, 10, Z_95), (0.0, 0.2775));
        close(wilson_interval(10, 10, Z_95), (0.7225, 1.0));
        close(wilson_interval(95, 100, Z_95), (0.8883, 0.9785));
        assert_eq!(wilson_interval(0, 0, Z_95), (0.0, 1.0));
    }

    fn trial(sample: usize, strategy: Strategy, success: bool, error_mm: f64) -> Trial {
        Trial {
            sample,
            strategy,
            values: BTreeMap::new(),
            success,
            class: (!success).then_some(FailureClass::OffGoal),
            failure: None,
            position_error_m: error_mm / 1e3,
            yaw_change_deg: 0.0,
            align_switches: sample as u32,
            simulated_s: 1.0,
        }
    }

    #[test]
    fn statistics_count_classes_and_compare_accuracy_where_all_succeed() {
        use Strategy::{ClosedLoop, OpenLoop};
        let trials = vec![
            trial(0, ClosedLoop, true, 2.0),
            trial(0, OpenLoop, true, 4.0),
            trial(1, ClosedLoop, true, 6.0),
            trial(1, OpenLoop, false, 40.0),
        ];
        let stats = statistics(&[ClosedLoop, OpenLoop], &trials);
        assert_eq!((stats[0].succeeded, stats[0].trials), (2, 2));
        assert_eq!(stats[0].mean_error_mm, Some(4.0));
        assert_eq!(stats[0].mean_error_mm_where_all_succeed, Some(2.0));
        assert_eq!(stats[1].failures[&FailureClass::OffGoal], 1);
        assert_eq!(stats[1].failures[&FailureClass::Timeout], 0);
        assert_eq!(stats[1].mean_error_mm_where_all_succeed, Some(4.0));
        assert_eq!((stats[0].switches_median, stats[0].switches_max), (1, 1));
    }
}
