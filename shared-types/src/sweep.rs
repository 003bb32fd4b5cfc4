//! Sweep files (TOML): a base task, uniform distributions over some of its parameters, and the
//! strategies to compare on every sample. Loaded as strictly as a task file: an unknown
//! parameter, an empty range or zero samples is an error that names the file, the line and the
//! field.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::schema::{check, check_range, deserialize, read, Issue, LoadError};

/// The most samples one sweep may draw: each is a run per strategy, and a million runs is a
/// typing mistake, not an experiment.
pub const MAX_SAMPLES: usize = 100_000;

/// A robustness sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Label for the report.
    pub name: String,
    /// The base task, relative to the sweep file (absent: the built-in default task).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<String>,
    /// Samples to draw; every strategy runs on every sample.
    pub samples: usize,
    /// Seed of the draw: the same seed draws the same samples.
    #[serde(default)]
    pub seed: u64,
    /// The strategies to compare.
    pub strategies: Vec<Strategy>,
    /// The two parameters of the success map (default: the first two given, in the order of
    /// [`Parameter::ALL`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub map: Vec<Parameter>,
    /// The distributions.
    pub parameters: Parameters,
}

/// How a push is controlled in one arm of the sweep. Applied to every push (not drag) of the
/// base task; the gains stay the task's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Torque alignment with push-speed regulation, no yaw motion.
    ClosedLoop,
    /// Straight push: no alignment, no yaw motion.
    OpenLoop,
    /// Curved-gripper emulation, open loop: the timed yaw oscillation, no alignment.
    Oscillate,
    /// Curved-gripper emulation, closed loop: yaw by torque, no alignment.
    YawFeedback,
}

impl Strategy {
    /// The name as a sweep file writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Strategy::ClosedLoop => "closed-loop",
            Strategy::OpenLoop => "open-loop",
            Strategy::Oscillate => "oscillate",
            Strategy::YawFeedback => "yaw-feedback",
        }
    }
}

/// A uniform distribution over `[min, max]` (`min = max`: a fixed value).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// Lowest value.
    pub min: f64,
    /// Highest value.
    pub max: f64,
}

/// The parameters a sweep can vary, each optional (absent: as in the base task). They apply to
/// the goal's first object and to the task's tool.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameters {
    /// Object mass, kg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<Range>,
    /// Object width along the pusher's face, as a factor on its box shapes (depth and height
    /// unchanged, so the approach stays as the task has it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width_scale: Option<Range>,
    /// Offset of the contact along the face: where the tool centre starts along its own x,
    /// relative to the object's centre, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<Range>,
    /// The object's initial yaw in the world, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<Range>,
    /// Object–table friction coefficient (the table's; the object's is raised to at least it,
    /// so that under the `min` rule the table's governs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table_friction: Option<Range>,
    /// Object–pusher friction coefficient (the tool's, likewise; it is also the tool's on the
    /// table).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pusher_friction: Option<Range>,
    /// Seed of the sensor noise, drawn as a whole number.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_seed: Option<Range>,
}

/// One parameter of [`Parameters`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// See [`Parameters::mass`].
    Mass,
    /// See [`Parameters::width_scale`].
    WidthScale,
    /// See [`Parameters::offset`].
    Offset,
    /// See [`Parameters::yaw_deg`].
    YawDeg,
    /// See [`Parameters::table_friction`].
    TableFriction,
    /// See [`Parameters::pusher_friction`].
    PusherFriction,
    /// See [`Parameters::noise_seed`].
    NoiseSeed,
}

impl Parameter {
    /// Every parameter, in the order samples are drawn.
    pub const ALL: [Parameter; 7] = [
        Parameter::Mass,
        Parameter::WidthScale,
        Parameter::Offset,
        Parameter::YawDeg,
        Parameter::TableFriction,
        Parameter::PusherFriction,
        Parameter::NoiseSeed,
    ];

    /// The name as a sweep file writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Parameter::Mass => "mass",
            Parameter::WidthScale => "width_scale",
            Parameter::Offset => "offset",
            Parameter::YawDeg => "yaw_deg",
            Parameter::TableFriction => "table_friction",
            Parameter::PusherFriction => "pusher_friction",
            Parameter::NoiseSeed => "noise_seed",
        }
    }

    /// The values a task can take, with their unit: the task file's own bounds.
    fn bounds(&self) -> (f64, f64, &'static str) {
        match self {
            Parameter::Mass => (1e-3, 100.0, "kg"),
            Parameter::WidthScale => (0.05, 10.0, "(factor)"),
            Parameter::Offset => (-1.0, 1.0, "m"),
            Parameter::YawDeg => (-180.0, 180.0, "°"),
            Parameter::TableFriction | Parameter::PusherFriction => (0.0, 2.0, ""),
            Parameter::NoiseSeed => (0.0, u32::MAX as f64, "(a whole number)"),
        }
    }
}

impl Parameters {
    /// The distribution of `parameter`, if the sweep varies it.
    pub fn get(&self, parameter: Parameter) -> Option<Range> {
        match parameter {
            Parameter::Mass => self.mass,
            Parameter::WidthScale => self.width_scale,
            Parameter::Offset => self.offset,
            Parameter::YawDeg => self.yaw_deg,
            Parameter::TableFriction => self.table_friction,
            Parameter::PusherFriction => self.pusher_friction,
            Parameter::NoiseSeed => self.noise_seed,
        }
    }

    /// The parameters the sweep varies, in [`Parameter::ALL`] order.
    pub fn given(&self) -> Vec<(Parameter, Range)> {
        Parameter::ALL
            .into_iter()
            .filter_map(|p| self.get(p).map(|r| (p, r)))
            .collect()
    }
}

impl SweepFile {
    /// The two parameters of the success map.
    pub fn map_axes(&self) -> [Parameter; 2] {
        let given: Vec<Parameter> = self.parameters.given().into_iter().map(|g| g.0).collect();
        match (self.map.as_slice(), given.as_slice()) {
            ([x, y], _) => [*x, *y],
            (_, [x, y, ..]) => [*x, *y],
            (_, [x]) => [*x, *x],
            _ => [Parameter::Mass, Parameter::Mass],
        }
    }

    /// The base task's path for a sweep file at `source` (None: the built-in default task).
    pub fn task_path(&self, source: &Path) -> Option<PathBuf> {
        self.task
            .as_ref()
            .map(|task| source.parent().unwrap_or_else(|| Path::new(".")).join(task))
    }
}

/// Load and validate a sweep file.
pub fn load_sweep_file(path: &Path) -> Result<SweepFile, LoadError> {
    let text = read(path)?;
    parse_sweep(&text, path)
}

/// Parse and validate sweep text; `source` names it in errors.
pub fn parse_sweep(text: &str, source: &Path) -> Result<SweepFile, LoadError> {
    let sweep: SweepFile = deserialize(text, source)?;
    validate(&sweep).map_err(|issue| issue.locate(text, source))?;
    Ok(sweep)
}

fn validate(sweep: &SweepFile) -> Result<(), Issue> {
    check(!sweep.name.is_empty(), "name", "must not be empty")?;
    check(
        (1..=MAX_SAMPLES).contains(&sweep.samples),
        "samples",
        format!(
            "{} is out of range: a sweep draws at least 1 sample and at most {MAX_SAMPLES}",
            sweep.samples
        ),
    )?;
    check(
        !sweep.strategies.is_empty(),
        "strategies",
        "name at least one strategy (closed-loop, open-loop, oscillate, yaw-feedback)",
    )?;
    for (i, s) in sweep.strategies.iter().enumerate() {
        check(
            !sweep.strategies[..i].contains(s),
            "strategies",
            format!("`{}` is named twice", s.name()),
        )?;
    }
    let given = sweep.parameters.given();
    check(
        !given.is_empty(),
        "parameters",
        format!(
            "vary at least one parameter ({})",
            Parameter::ALL.map(|p| p.name()).join(", ")
        ),
    )?;
    for (parameter, range) in given {
        let path = |end: &str| format!("parameters.{}.{end}", parameter.name());
        let (lo, hi, unit) = parameter.bounds();
        check_range(range.min, lo, hi, path("min"), unit)?;
        check_range(range.max, lo, hi, path("max"), unit)?;
        check(
            range.min <= range.max,
            path("max"),
            format!(
                "the range is empty: max {} is below min {}",
                range.max, range.min
            ),
        )?;
    }
    check(
        sweep.map.is_empty() || sweep.map.len() == 2,
        "map",
        format!("name two parameters, found {}", sweep.map.len()),
    )?;
    for p in &sweep.map {
        check(
            sweep.parameters.get(*p).is_some(),
            "map",
            format!("`{}` is not among the swept parameters", p.name()),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"name = "line pusher"
samples = 4
seed = 7
strategies = ["closed-loop", "open-loop"]
map = ["offset", "mass"]

[parameters]
mass = { min = 0.3, max = 5.0 }
offset = { min = -0.075, max = 0.075 }
"#;

    fn error(text: &str) -> String {
        parse_sweep(text, Path::new("s.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_good_sweep_loads() {
        let sweep = parse_sweep(GOOD, Path::new("sweeps/s.toml")).unwrap();
        assert_eq!(sweep.samples, 4);
        assert_eq!(
            sweep.strategies,
            vec![Strategy::ClosedLoop, Strategy::OpenLoop]
        );
        assert_eq!(sweep.map_axes(), [Parameter::Offset, Parameter::Mass]);
        let given: Vec<_> = sweep.parameters.given().into_iter().map(|g| g.0).collect();
        assert_eq!(given, vec![Parameter::Mass, Parameter::Offset]);
        assert!(sweep.task_path(Path::new("sweeps/s.toml")).is_none());
    }

    #[test]
    fn bad_sweeps_are_refused_with_file_line_and_field() {
        let unknown = GOOD.replace("mass = {", "masss = {");
        let e = error(&unknown);
        assert!(
            e.starts_with("s.toml:8: field `masss`") && e.contains("unknown field"),
            "{e}"
        );
        let empty = GOOD.replace("max = 5.0", "max = 0.2");
        assert_eq!(
            error(&empty),
            "s.toml:8: field `parameters.mass.max`: the range is empty: max 0.2 is below min 0.3"
        );
        let zero = GOOD.replace("samples = 4", "samples = 0");
        let e = error(&zero);
        assert!(
            e.starts_with("s.toml:2: field `samples`: 0 is out of range"),
            "{e}"
        );
        let strategy = GOOD.replace("\"open-loop\"", "\"open loop\"");
        let e = error(&strategy);
        assert!(e.starts_with("s.toml:4: field `strategies`"), "{e}");
        let map = GOOD.replace("[\"offset\", \"mass\"]", "[\"offset\", \"yaw_deg\"]");
        assert_eq!(
            error(&map),
            "s.toml:5: field `map`: `yaw_deg` is not among the swept parameters"
        );
        let range = GOOD.replace("min = 0.3", "min = -1.0");
        let e = error(&range);
        assert!(
            e.starts_with("s.toml:8: field `parameters.mass.min`"),
            "{e}"
        );
    }
}
