//! Task and scene files (TOML).
//!
//! A *scene* describes the world: table, end-effector, compliant sensor, objects, physics.
//! A *task* names a scene (inline or as a file), a goal, the velocity limits and the action
//! sequence. Loading is strict: unknown fields, wrong types, missing fields, out-of-range
//! values, arrays of the wrong length, lists beyond their bound and empty files are errors
//! that name the file, the line and the field. Only regular files are read.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::actions::{ActionOrder, ActionSpec};
// The per-kind parameter types a task file holds, so that readers of the file need only this
// module.
pub use crate::actions::{
    DisconnectParams, PushMode, PushParams, RaiseParams, ReachParams, ReorientDegrees,
    TranslateParams, YawMode,
};

/// A file that could not be used, with the place and the reason.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadError {
    /// The file that holds the mistake.
    pub file: PathBuf,
    /// 1-based line, where it could be found.
    pub line: Option<usize>,
    /// Dotted path of the field, e.g. `objects[0].mass`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if !self.field.is_empty() {
            write!(f, ": field `{}`", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for LoadError {}

/// The most shapes one end-effector or object may have. The richest tool or object of the
/// scenarios has a dozen or so primitives; every shape is a collider the plant steps each
/// millisecond, and thousands of them stall it.
pub const MAX_SHAPES: usize = 64;

/// The most actions one task may have. The scenarios need four or five; a few hundred is
/// still a sequence a person wrote, more is a generated file gone wrong.
pub const MAX_ACTIONS: usize = 256;

/// The objects of a scene and of a goal are bounded by [`crate::messages::MAX_OBJECTS`], the
/// number of poses the plant's ground-truth message carries: an object beyond it could be
/// neither reported nor judged.
pub use crate::messages::MAX_OBJECTS;

/// The largest task or scene file read: the scenarios are a few kB, and reading an
/// unbounded file (a log given by mistake, a huge generated one) whole into memory is not
/// something a loader should do.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Fixed-size number arrays, used as `#[serde(with = "exact")]`, that must be written with
/// exactly their length. Serde's own arrays read the first N elements and the TOML
/// deserializer does not mind what is left unread, so `position = [0.0, 0.0, 0.3]` for a
/// position in the plane would run with the third number silently dropped.
pub(crate) mod exact {
    use std::fmt;

    use serde::de::{self, IgnoredAny, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};

    /// Written as serde writes an array (a tuple of N), so that output is unchanged.
    pub fn serialize<S: Serializer, const N: usize>(
        values: &[f64; N],
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        let mut tuple = serializer.serialize_tuple(N)?;
        for value in values {
            tuple.serialize_element(value)?;
        }
        tuple.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        deserializer: D,
    ) -> Result<[f64; N], D::Error> {
        // A sequence of any length, so that a wrong length is this module's error with the
        // length found rather than a generic one.
        deserializer.deserialize_seq(Exact::<N>)
    }

    struct Exact<const N: usize>;

    fn wrong_length<E: de::Error>(expected: usize, found: usize) -> E {
        E::custom(format!(
            "expected exactly {expected} numbers, found {found}"
        ))
    }

    impl<'de, const N: usize> Visitor<'de> for Exact<N> {
        type Value = [f64; N];

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "an array of exactly {N} numbers")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut values = [0.0; N];
            for (found, slot) in values.iter_mut().enumerate() {
                match seq.next_element::<f64>()? {
                    Some(value) => *slot = value,
                    None => return Err(wrong_length(N, found)),
                }
            }
            // The surplus is counted whatever its type, so that the message gives the length
            // as written: `[0.04, -0.125, 0.03, "x", nan]` is 5 elements, not a type error.
            let mut found = N;
            while seq.next_element::<IgnoredAny>()?.is_some() {
                found += 1;
            }
            if found == N {
                Ok(values)
            } else {
                Err(wrong_length(N, found))
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Scene
// ---------------------------------------------------------------------------------------------

/// The simulated world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Solver settings and the plant's cycle.
    #[serde(default)]
    pub physics: Physics,
    /// The support surface; its top face is the plane z = 0.
    pub table: Table,
    /// The tool mounted on the sensor.
    pub end_effector: EndEffector,
    /// The compliant wrist that doubles as the force/torque sensor.
    #[serde(default)]
    pub sensor: Sensor,
    /// The objects on the table.
    #[serde(default)]
    pub objects: Vec<Object>,
}

impl Scene {
    /// The objects' names, in scene order.
    pub fn object_names(&self) -> Vec<String> {
        self.objects.iter().map(|o| o.name.clone()).collect()
    }
}

/// Physics and cycle settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Physics {
    /// Plant cycle and physics step, s.
    pub dt: f64,
    /// Solver iterations per step.
    pub solver_iterations: u32,
    /// Gravity along world z, m/s².
    pub gravity: f64,
    /// Stiffness of contacts between moving bodies, as the natural frequency of the solver's
    /// contact spring, Hz. Rapier scales that spring by mass, so a light object under a press
    /// sinks in at the default; a stiffer setting holds light objects up.
    pub contact_frequency: f64,
    /// The same for contacts with the table, Hz.
    pub table_contact_frequency: f64,
    /// What solves the friction between the objects and the table.
    pub table_friction: TableFriction,
}

/// What solves the friction between the objects and the table.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TableFriction {
    /// The plant, exactly: Coulomb's law in the plane over the points the object rests on,
    /// with Rapier's normal forces. A freely sliding object decelerates at µg in every
    /// direction.
    #[default]
    Planar,
    /// Rapier's own contact friction, kept for comparison: its sliding friction comes out
    /// 6–12 % low depending on the direction of motion.
    Rapier,
}

impl Default for Physics {
    fn default() -> Self {
        Self {
            dt: 0.001,
            solver_iterations: 4,
            gravity: -9.81,
            // A pusher sinks about 0.3 mm into a 2 kg block at its push force (1 mm at 30 Hz,
            // 0.05 mm at 200 Hz, where the push regulation of some scenarios times out).
            contact_frequency: 60.0,
            table_contact_frequency: 60.0,
            table_friction: TableFriction::default(),
        }
    }
}

/// The support surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Full extents x, y, z, m. The top face lies at z = 0, centred on the origin.
    #[serde(with = "exact")]
    pub size: [f64; 3],
    /// Coulomb friction coefficient.
    pub friction: f64,
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
}

/// A primitive shape, placed relative to its owner's frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "shape", rename_all = "lowercase")]
pub enum Shape {
    /// A box of full extents `size`.
    Box {
        /// Full extents x, y, z, m.
        #[serde(with = "exact")]
        size: [f64; 3],
        /// Centre relative to the owner's frame, m.
        #[serde(default, with = "exact")]
        offset: [f64; 3],
        /// Turn about the owner's z axis, degrees (for walls of rings and arms of stars).
        #[serde(default, skip_serializing_if = "is_zero")]
        yaw_deg: f64,
    },
    /// A sphere.
    Sphere {
        /// m.
        radius: f64,
        /// Centre relative to the owner's frame, m.
        #[serde(default, with = "exact")]
        offset: [f64; 3],
    },
    /// An upright cylinder (axis along z).
    Cylinder {
        /// m.
        radius: f64,
        /// Full height, m.
        height: f64,
        /// Centre relative to the owner's frame, m.
        #[serde(default, with = "exact")]
        offset: [f64; 3],
    },
}

/// Which coefficient governs where two surfaces touch. When the two surfaces disagree, `max`
/// outranks `min`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionCombine {
    /// The lower coefficient governs: a slippery face (PTFE, a polished table) stays slippery
    /// on anything.
    #[default]
    Min,
    /// The higher coefficient governs: a grippy face (a sponge, rubber) grips anything.
    Max,
}

/// The tool: a rigid body made of shapes, carried by the sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndEffector {
    /// Label for logs and tables, e.g. `line`.
    pub name: String,
    /// kg.
    pub mass: f64,
    /// Coulomb friction coefficient of its surfaces.
    pub friction: f64,
    /// How its coefficient meets another surface's.
    #[serde(default)]
    pub friction_combine: FrictionCombine,
    /// Initial TCP position in the world, m.
    #[serde(with = "exact")]
    pub start_position: [f64; 3],
    /// Initial yaw of the tool frame about world z, degrees. At 0 the push direction
    /// (tool y) is world +y.
    #[serde(default)]
    pub start_yaw_deg: f64,
    /// Shapes relative to the TCP frame (tool x along the face, y push direction, z up).
    pub shapes: Vec<Shape>,
}

/// The compliant joint between the robot flange and the tool. Its deflection is what the
/// simulated force/torque sensor measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensor {
    /// N/m along tool x, y, z.
    #[serde(with = "exact")]
    pub linear_stiffness: [f64; 3],
    /// N·m/rad about tool x, y, z.
    #[serde(with = "exact")]
    pub angular_stiffness: [f64; 3],
    /// N·s/m along tool x, y, z.
    #[serde(with = "exact")]
    pub linear_damping: [f64; 3],
    /// N·m·s/rad about tool x, y, z.
    #[serde(with = "exact")]
    pub angular_damping: [f64; 3],
    /// Height of the sensor origin above the TCP, m.
    pub height_above_tcp: f64,
    /// Imperfections of the measurement, as a real F/T sensor has them (all zero: ideal).
    pub errors: SensorErrors,
}

/// Measurement errors of the simulated F/T sensor, per wrench component
/// (Fx, Fy, Fz in N; Tx, Ty, Tz in N·m).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorErrors {
    /// Constant offset.
    #[serde(with = "exact")]
    pub bias: [f64; 6],
    /// Offset growth per second (temperature drift).
    #[serde(with = "exact")]
    pub drift: [f64; 6],
    /// Standard deviation of white Gaussian noise.
    #[serde(with = "exact")]
    pub noise: [f64; 6],
    /// Seed of the noise, so that lockstep runs stay reproducible.
    pub seed: u64,
}

impl Default for Sensor {
    fn default() -> Self {
        Self {
            linear_stiffness: [2.0e4, 2.0e4, 2.0e3],
            angular_stiffness: [50.0, 50.0, 50.0],
            linear_damping: [200.0, 200.0, 60.0],
            angular_damping: [0.5, 0.5, 0.5],
            height_above_tcp: 0.05,
            errors: SensorErrors::default(),
        }
    }
}

/// A rigid object on the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    /// Unique label, used by the goal.
    pub name: String,
    /// kg.
    pub mass: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// How its coefficient meets another surface's.
    #[serde(default)]
    pub friction_combine: FrictionCombine,
    /// Initial position of the object's frame in the world (its shapes rest on the table
    /// when their lowest point is at z = 0), m.
    #[serde(with = "exact")]
    pub position: [f64; 3],
    /// Initial yaw, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Shapes relative to the object's frame.
    pub shapes: Vec<Shape>,
}

// ---------------------------------------------------------------------------------------------
// Task
// ---------------------------------------------------------------------------------------------

/// A push task: scene, goal, limits and the action sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Label for logs.
    pub name: String,
    /// A scene file, relative to the task file. Exactly one of `scene_file` and `scene`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_file: Option<String>,
    /// An inline scene.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<Scene>,
    /// The robot file of the lab (see [`crate::robot`]), relative to the task file; the
    /// supervisor's `--robot` overrides it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_file: Option<String>,
    /// Where the object should end up.
    pub goal: Goal,
    /// Velocity limits enforced by controller and plant.
    #[serde(default)]
    pub limits: Limits,
    /// Plant time after which the whole task fails, s.
    #[serde(default = "default_task_timeout")]
    pub timeout: f64,
    /// How the controller conditions the measured wrench.
    #[serde(default)]
    pub sensing: Sensing,
    /// For experiment scenarios: what the experiment is and what the paper reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub experiment: Option<Experiment>,
    /// The action sequence, executed in order.
    pub actions: Vec<Action>,
}

/// Signal conditioning in the controller.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensing {
    /// Cut-off of a first-order low-pass on the measured wrench, applied before contact
    /// detection and the control laws, Hz (0: unfiltered). A real sensor's noise needs it;
    /// it delays the wrench by about `1 / (2 pi f)`.
    pub wrench_filter_hz: f64,
}

/// The description of an experiment reproduced from the paper, for `supervisor reproduce`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Short identifier, e.g. `3.2a`.
    pub id: String,
    /// Section of the paper.
    pub section: String,
    /// What is pushed, with what, and how.
    pub title: String,
    /// The outcome the paper reports, in words.
    pub paper: String,
    /// Whether the paper reports the push as achieved (absent: the paper reports no outcome).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_success: Option<bool>,
    /// For several goal objects: how many the paper reports delivered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_delivered: Option<usize>,
    /// For an experiment the paper ran several times: how many of its runs achieved it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_runs: Option<PaperRuns>,
}

/// How many of the paper's runs of an experiment achieved it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperRuns {
    /// Runs that achieved the push.
    pub achieved: usize,
    /// Runs in all.
    pub of: usize,
}

fn default_task_timeout() -> f64 {
    120.0
}

/// The goal of a task, judged on the ground truth at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// Name of the object in the scene. Exactly one of `object` and `objects`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<String>,
    /// Names of several objects, each judged on its own (e.g. a pile of buttons).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objects: Vec<String>,
    /// How many of `objects` must arrive (default: all).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_delivered: Option<usize>,
    /// Target position of the object in the plane, m.
    #[serde(with = "exact")]
    pub position: [f64; 2],
    /// Allowed distance from the target, m.
    #[serde(default = "default_position_tolerance")]
    pub position_tolerance: f64,
    /// Target yaw of the object in the world, degrees (absent: the yaw is not judged, only
    /// reported as the change from the start). An object that starts turned and ends square
    /// to the world meets a goal yaw of 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
    /// Allowed |yaw - yaw_deg|, degrees (with `yaw_deg` only).
    #[serde(default = "default_yaw_tolerance")]
    pub yaw_tolerance_deg: f64,
}

impl Goal {
    /// The objects the goal is about, in the order given.
    pub fn targets(&self) -> Vec<&str> {
        match &self.object {
            Some(one) => vec![one.as_str()],
            None => self.objects.iter().map(String::as_str).collect(),
        }
    }

    /// How many targets must arrive for the goal to be met.
    pub fn required(&self) -> usize {
        self.min_delivered.unwrap_or(self.targets().len())
    }
}

fn default_position_tolerance() -> f64 {
    0.02
}
fn default_yaw_tolerance() -> f64 {
    5.0
}

/// Velocity limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Largest commanded |v| per axis, m/s.
    pub max_linear_speed: f64,
    /// Largest commanded |omega| per axis, rad/s.
    pub max_angular_speed: f64,
    /// Plant cycles a command stays valid; older means hold still.
    pub stale_command_cycles: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_linear_speed: 0.1,
            max_angular_speed: 0.5,
            stale_command_cycles: 3,
        }
    }
}

/// Hard ceilings no task may exceed: a tool pushing objects on a table has no business moving
/// faster.
pub const CEILING_LINEAR_SPEED: f64 = 0.5;
/// See [`CEILING_LINEAR_SPEED`].
pub const CEILING_ANGULAR_SPEED: f64 = 2.0;

/// One atomic action. The `kind` field selects the variant; each variant holds the typed
/// parameters of its kind (see [`crate::actions`], which also maps them to the wire).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Action {
    /// Move down until the support is felt.
    Reach(ReachParams),
    /// Slide along the support in the push direction until the object is felt.
    Translate(TranslateParams),
    /// Push by admittance along the push direction, aligning by torque, for a distance.
    Push(PushParams),
    /// Lift until every contact is released and the height is gained.
    Disconnect(DisconnectParams),
    /// Move straight up by a height.
    Raise(RaiseParams),
    /// Turn the tool about the vertical axis by an angle (positive: counter-clockwise seen
    /// from above).
    Reorient(ReorientDegrees),
}

impl Action {
    /// The action's name as written in task files.
    pub fn name(&self) -> &'static str {
        self.spec().kind().name()
    }

    /// The typed view of the action, in SI units.
    pub fn spec(&self) -> ActionSpec {
        match self {
            Action::Reach(p) => ActionSpec::Reach(*p),
            Action::Translate(p) => ActionSpec::Translate(*p),
            Action::Push(p) => ActionSpec::Push(*p),
            Action::Disconnect(p) => ActionSpec::Disconnect(*p),
            Action::Raise(p) => ActionSpec::Raise(*p),
            Action::Reorient(p) => ActionSpec::Reorient(p.params()),
        }
    }
}

impl Task {
    /// Action `index` as the supervisor orders it (sequence number `index + 1`), with the
    /// task-wide sensing settings.
    pub fn order(&self, index: usize) -> ActionOrder {
        ActionOrder {
            seq: index as u64 + 1,
            action: self.actions[index].spec(),
            wrench_filter_hz: self.sensing.wrench_filter_hz,
        }
    }

    /// [`Task::order`] in its wire form, as the supervisor sends it to the controller.
    pub fn command(&self, index: usize) -> crate::messages::ActionCommand {
        self.order(index).command()
    }
}

// ---------------------------------------------------------------------------------------------
// Loading and validation
// ---------------------------------------------------------------------------------------------

/// A task with its scene resolved, ready to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedTask {
    /// The task (its `scene` is always `Some` and `scene_file` `None`).
    pub task: Task,
    /// Where the task came from (for messages).
    pub source: PathBuf,
}

impl ResolvedTask {
    /// The scene.
    pub fn scene(&self) -> &Scene {
        self.task
            .scene
            .as_ref()
            .expect("a resolved task always holds its scene")
    }
}

/// Load a task file and the scene file it names, and validate both.
pub fn load_task_file(path: &Path) -> Result<ResolvedTask, LoadError> {
    let text = read(path)?;
    parse_task(&text, path, path.parent())
}

/// Parse and validate task text. `source` names it in errors; `base_dir` resolves
/// `scene_file` (none: scene files are not allowed).
pub fn parse_task(
    text: &str,
    source: &Path,
    base_dir: Option<&Path>,
) -> Result<ResolvedTask, LoadError> {
    let mut task: Task = deserialize(text, source)?;
    validate_task(&task).map_err(|issue| issue.locate(text, source))?;
    match (&task.scene, task.scene_file.take()) {
        (Some(_), None) => {}
        (None, Some(file)) => {
            let Some(dir) = base_dir else {
                return Err(
                    Issue::new("scene_file", "not allowed here; give the scene inline")
                        .locate(text, source),
                );
            };
            let scene_path = dir.join(&file);
            task.scene = Some(load_scene_file(&scene_path)?);
        }
        (Some(_), Some(_)) => {
            return Err(Issue::new(
                "scene_file",
                "give either `scene_file` or `[scene]`, not both",
            )
            .locate(text, source))
        }
        (None, None) => {
            return Err(Issue::new(
                "scene",
                "missing: give `scene_file = \"...\"` or a `[scene]` table",
            )
            .locate(text, source))
        }
    }
    let scene = task.scene.as_ref().expect("set above");
    if let Err(issue) = validate_against_scene(&task, scene) {
        return Err(issue.locate(text, source));
    }
    Ok(ResolvedTask {
        task,
        source: source.to_path_buf(),
    })
}

/// Load and validate a scene file.
pub fn load_scene_file(path: &Path) -> Result<Scene, LoadError> {
    let text = read(path)?;
    parse_scene(&text, path)
}

/// Parse and validate scene text.
pub fn parse_scene(text: &str, source: &Path) -> Result<Scene, LoadError> {
    let scene: Scene = deserialize(text, source)?;
    validate_scene(&scene, "").map_err(|issue| issue.locate(text, source))?;
    Ok(scene)
}

/// Read a task or scene file, refusing anything but a regular file of a sane size.
pub(crate) fn read(path: &Path) -> Result<String, LoadError> {
    use std::io::Read;

    let refuse = |message: String| LoadError {
        file: path.to_path_buf(),
        line: None,
        field: String::new(),
        message,
    };
    // Look before opening: opening a FIFO for reading blocks until a writer appears (for
    // ever, and deaf to SIGTERM, as the thread sits in open()), and a device such as
    // /dev/zero never ends. `metadata` follows symlinks, so a link to a file is fine.
    let metadata = std::fs::metadata(path).map_err(|e| refuse(format!("cannot read: {e}")))?;
    check_regular(&metadata).map_err(refuse)?;
    // The path may have been replaced since the look: open without blocking and check what
    // was opened. O_NONBLOCK changes nothing for the reads of a regular file.
    let mut file = open_nonblocking(path).map_err(|e| refuse(format!("cannot read: {e}")))?;
    let metadata = file
        .metadata()
        .map_err(|e| refuse(format!("cannot read: {e}")))?;
    check_regular(&metadata).map_err(refuse)?;
    check_size(metadata.len()).map_err(refuse)?;
    let mut bytes = Vec::new();
    // Bounded even if the file grows while it is read.
    file.by_ref()
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| refuse(format!("cannot read: {e}")))?;
    check_size(bytes.len() as u64).map_err(refuse)?;
    String::from_utf8(bytes).map_err(|e| refuse(format!("cannot read: not UTF-8 text: {e}")))
}

#[cfg(unix)]
fn open_nonblocking(path: &Path) -> std::io::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
}

#[cfg(not(unix))]
fn open_nonblocking(path: &Path) -> std::io::Result<std::fs::File> {
    std::fs::File::open(path)
}

/// Refuse what is not a regular file, naming what it is.
fn check_regular(metadata: &std::fs::Metadata) -> Result<(), String> {
    let kind = metadata.file_type();
    if kind.is_file() {
        return Ok(());
    }
    let what = if kind.is_dir() {
        "a directory"
    } else {
        special_kind(&kind)
    };
    Err(format!("is {what}, not a regular file"))
}

#[cfg(unix)]
fn special_kind(kind: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if kind.is_fifo() {
        "a FIFO"
    } else if kind.is_char_device() {
        "a character device"
    } else if kind.is_block_device() {
        "a block device"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "a special file"
}

fn check_size(bytes: u64) -> Result<(), String> {
    if bytes <= MAX_FILE_BYTES {
        Ok(())
    } else {
        Err(format!(
            "is larger than {MAX_FILE_BYTES} bytes, too large for a task or scene file"
        ))
    }
}

/// The field an empty file's error names: the file has no field to point at.
pub const WHOLE_FILE: &str = "(file)";

pub(crate) fn deserialize<T: serde::de::DeserializeOwned>(
    text: &str,
    source: &Path,
) -> Result<T, LoadError> {
    // Said plainly, rather than as the first missing field with no line (the error serde
    // would give): an empty file is usually a path mix-up or a write that did not happen.
    if is_blank(text) {
        return Err(LoadError {
            file: source.to_path_buf(),
            line: Some(1),
            field: WHOLE_FILE.to_string(),
            message: "the file is empty".to_string(),
        });
    }
    toml::from_str(text).map_err(|e| {
        let line = e.span().map(|span| line_of_offset(text, span.start));
        LoadError {
            file: source.to_path_buf(),
            line,
            field: field_of_span(text, e.span()),
            message: e.message().trim().to_string(),
        }
    })
}

/// Whether the text holds nothing but blank lines and comments.
fn is_blank(text: &str) -> bool {
    text.lines().all(|line| {
        let line = line.trim();
        line.is_empty() || line.starts_with('#')
    })
}

/// The key written at the start of the span's line, if any: the field that the error is about.
fn field_of_span(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    let Some(span) = span else {
        return String::new();
    };
    let start = text[..span.start.min(text.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("");
    match line.split_once('=') {
        Some((key, _)) => key.trim().to_string(),
        None => line.trim().trim_matches(['[', ']']).to_string(),
    }
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// A validation finding before it is placed in the file.
#[derive(Debug)]
pub(crate) struct Issue {
    pub(crate) path: String,
    pub(crate) message: String,
}

impl Issue {
    pub(crate) fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }

    pub(crate) fn locate(self, text: &str, source: &Path) -> LoadError {
        LoadError {
            file: source.to_path_buf(),
            line: line_of_path(text, &self.path),
            field: self.path,
            message: self.message,
        }
    }
}

/// Find the line of a dotted field path like `scene.objects[1].mass` in TOML text, falling
/// back to the nearest enclosing item that exists.
fn line_of_path(text: &str, path: &str) -> Option<usize> {
    let doc = toml_edit::Document::parse(text).ok()?;
    let mut item = doc.as_item();
    let mut best = None;
    for segment in path.split('.') {
        let (key, index) = match segment.split_once('[') {
            Some((key, rest)) => (key, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (segment, None),
        };
        let Some(next) = item.get(key) else { break };
        item = next;
        best = item.span().or(best);
        if let Some(i) = index {
            let Some(next) = item.get(i) else { break };
            item = next;
            best = item.span().or(best);
        }
    }
    best.map(|span| line_of_offset(text, span.start))
}

pub(crate) fn check(
    ok: bool,
    path: impl Into<String>,
    message: impl Into<String>,
) -> Result<(), Issue> {
    if ok {
        Ok(())
    } else {
        Err(Issue::new(path, message))
    }
}

pub(crate) fn check_range(
    value: f64,
    lo: f64,
    hi: f64,
    path: String,
    unit: &str,
) -> Result<(), Issue> {
    check(
        value.is_finite() && value >= lo && value <= hi,
        path,
        format!("{value} is out of range: must lie in [{lo}, {hi}] {unit}"),
    )
}

pub(crate) fn check_positive(value: f64, hi: f64, path: String, unit: &str) -> Result<(), Issue> {
    check(
        value.is_finite() && value > 0.0 && value <= hi,
        path,
        format!("{value} is out of range: must be > 0 and <= {hi} {unit}"),
    )
}

/// A list of at most `max` entries, `what` naming them in the message.
fn check_count(len: usize, max: usize, path: String, what: &str) -> Result<(), Issue> {
    check(
        len <= max,
        path,
        format!("at most {max} {what} are allowed, found {len}"),
    )
}

fn check_shape(shape: &Shape, path: &str) -> Result<(), Issue> {
    let (offset, dims): (&[f64; 3], Vec<(f64, &str)>) = match shape {
        Shape::Box {
            size,
            offset,
            yaw_deg,
        } => {
            check_range(*yaw_deg, -360.0, 360.0, format!("{path}.yaw_deg"), "°")?;
            (
                offset,
                vec![(size[0], "size"), (size[1], "size"), (size[2], "size")],
            )
        }
        Shape::Sphere { radius, offset } => (offset, vec![(*radius, "radius")]),
        Shape::Cylinder {
            radius,
            height,
            offset,
        } => (offset, vec![(*radius, "radius"), (*height, "height")]),
    };
    for (value, name) in dims {
        check_positive(value, 5.0, format!("{path}.{name}"), "m")?;
    }
    for v in offset {
        check_range(*v, -5.0, 5.0, format!("{path}.offset"), "m")?;
    }
    Ok(())
}

fn validate_scene(scene: &Scene, prefix: &str) -> Result<(), Issue> {
    let p = |s: &str| format!("{prefix}{s}");
    let ph = &scene.physics;
    check_range(ph.dt, 1e-4, 0.01, p("physics.dt"), "s")?;
    check(
        (1..=50).contains(&ph.solver_iterations),
        p("physics.solver_iterations"),
        format!(
            "{} is out of range: must lie in [1, 50]",
            ph.solver_iterations
        ),
    )?;
    check_range(ph.gravity, -20.0, 0.0, p("physics.gravity"), "m/s²")?;
    check_positive(
        ph.contact_frequency,
        1000.0,
        p("physics.contact_frequency"),
        "Hz",
    )?;
    check_positive(
        ph.table_contact_frequency,
        1000.0,
        p("physics.table_contact_frequency"),
        "Hz",
    )?;
    for v in scene.table.size {
        check_positive(v, 10.0, p("table.size"), "m")?;
    }
    check_range(scene.table.friction, 0.0, 2.0, p("table.friction"), "")?;
    let ee = &scene.end_effector;
    check_positive(ee.mass, 20.0, p("end_effector.mass"), "kg")?;
    check_range(ee.friction, 0.0, 2.0, p("end_effector.friction"), "")?;
    for v in ee.start_position {
        check_range(v, -5.0, 5.0, p("end_effector.start_position"), "m")?;
    }
    check_range(
        ee.start_yaw_deg,
        -360.0,
        360.0,
        p("end_effector.start_yaw_deg"),
        "°",
    )?;
    check(
        !ee.shapes.is_empty(),
        p("end_effector.shapes"),
        "needs at least one shape",
    )?;
    check_count(
        ee.shapes.len(),
        MAX_SHAPES,
        p("end_effector.shapes"),
        "shapes",
    )?;
    for (i, s) in ee.shapes.iter().enumerate() {
        check_shape(s, &p(&format!("end_effector.shapes[{i}]")))?;
    }
    let se = &scene.sensor;
    for (values, name, hi) in [
        (se.errors.bias, "errors.bias", 100.0),
        (se.errors.drift, "errors.drift", 10.0),
        (se.errors.noise, "errors.noise", 10.0),
    ] {
        for v in values {
            check_range(v, -hi, hi, p(&format!("sensor.{name}")), "")?;
        }
    }
    for v in se.errors.noise {
        check(
            v >= 0.0,
            p("sensor.errors.noise"),
            format!("{v}: a standard deviation cannot be negative"),
        )?;
    }
    for (values, name, hi) in [
        (se.linear_stiffness, "linear_stiffness", 1e7),
        (se.angular_stiffness, "angular_stiffness", 1e5),
        (se.linear_damping, "linear_damping", 1e5),
        (se.angular_damping, "angular_damping", 1e3),
    ] {
        for v in values {
            check_positive(v, hi, p(&format!("sensor.{name}")), "")?;
        }
    }
    check_range(
        se.height_above_tcp,
        0.0,
        1.0,
        p("sensor.height_above_tcp"),
        "m",
    )?;
    check_count(scene.objects.len(), MAX_OBJECTS, p("objects"), "objects")?;
    for (i, o) in scene.objects.iter().enumerate() {
        let q = |s: &str| p(&format!("objects[{i}].{s}"));
        check(!o.name.is_empty(), q("name"), "must not be empty")?;
        check(
            scene.objects[..i].iter().all(|other| other.name != o.name),
            q("name"),
            format!("`{}` is used by an earlier object", o.name),
        )?;
        check_positive(o.mass, 100.0, q("mass"), "kg")?;
        check_range(o.friction, 0.0, 2.0, q("friction"), "")?;
        for v in o.position {
            check_range(v, -5.0, 5.0, q("position"), "m")?;
        }
        check_range(o.yaw_deg, -360.0, 360.0, q("yaw_deg"), "°")?;
        check(
            !o.shapes.is_empty(),
            q("shapes"),
            "needs at least one shape",
        )?;
        check_count(o.shapes.len(), MAX_SHAPES, q("shapes"), "shapes")?;
        for (j, s) in o.shapes.iter().enumerate() {
            check_shape(s, &q(&format!("shapes[{j}]")))?;
        }
    }
    Ok(())
}

fn validate_task(task: &Task) -> Result<(), Issue> {
    if let Some(scene) = &task.scene {
        validate_scene(scene, "scene.")?;
    }
    let l = &task.limits;
    check_positive(
        l.max_linear_speed,
        CEILING_LINEAR_SPEED,
        "limits.max_linear_speed".into(),
        "m/s",
    )?;
    check_positive(
        l.max_angular_speed,
        CEILING_ANGULAR_SPEED,
        "limits.max_angular_speed".into(),
        "rad/s",
    )?;
    check(
        (1..=1000).contains(&l.stale_command_cycles),
        "limits.stale_command_cycles",
        format!(
            "{} is out of range: must lie in [1, 1000]",
            l.stale_command_cycles
        ),
    )?;
    check_positive(task.timeout, 3600.0, "timeout".into(), "s")?;
    let g = &task.goal;
    for v in g.position {
        check_range(v, -5.0, 5.0, "goal.position".into(), "m")?;
    }
    check_positive(
        g.position_tolerance,
        1.0,
        "goal.position_tolerance".into(),
        "m",
    )?;
    if let Some(yaw) = g.yaw_deg {
        check_range(yaw, -360.0, 360.0, "goal.yaw_deg".into(), "°")?;
    }
    check_positive(
        g.yaw_tolerance_deg,
        180.0,
        "goal.yaw_tolerance_deg".into(),
        "°",
    )?;
    check(
        g.object.is_some() == g.objects.is_empty(),
        "goal",
        "give either `object = \"...\"` or `objects = [...]`",
    )?;
    check_count(
        g.objects.len(),
        MAX_OBJECTS,
        "goal.objects".into(),
        "objects",
    )?;
    if let Some(n) = g.min_delivered {
        check(
            n >= 1 && n <= g.targets().len(),
            "goal.min_delivered",
            format!(
                "{n} is out of range: must lie in [1, {}] (the number of goal objects)",
                g.targets().len()
            ),
        )?;
    }
    check_range(
        task.sensing.wrench_filter_hz,
        0.0,
        500.0,
        "sensing.wrench_filter_hz".into(),
        "Hz (at most half the 1 kHz cycle)",
    )?;
    if let Some(e) = &task.experiment {
        check(!e.id.is_empty(), "experiment.id", "must not be empty")?;
        if let Some(runs) = e.paper_runs {
            check(
                runs.of >= 1 && runs.achieved <= runs.of,
                "experiment.paper_runs",
                format!(
                    "{} of {} runs: needs at least one run and no more achieved than run",
                    runs.achieved, runs.of
                ),
            )?;
        }
    }
    check(
        !task.actions.is_empty(),
        "actions",
        "needs at least one action",
    )?;
    check_count(task.actions.len(), MAX_ACTIONS, "actions".into(), "actions")?;
    let vmax = l.max_linear_speed;
    for (i, action) in task.actions.iter().enumerate() {
        let q = |s: &str| format!("actions[{i}].{s}");
        let speed_unit = "m/s (limits.max_linear_speed)";
        match action {
            Action::Reach(p) => {
                check_range(p.calibrate, 0.0, 10.0, q("calibrate"), "s")?;
                check_positive(p.speed, vmax, q("speed"), speed_unit)?;
                check_positive(p.contact_force, 100.0, q("contact_force"), "N")?;
                check_positive(p.timeout, 3600.0, q("timeout"), "s")?;
            }
            Action::Translate(p) => {
                check_range(p.calibrate, 0.0, 10.0, q("calibrate"), "s")?;
                check_positive(p.speed, vmax, q("speed"), speed_unit)?;
                check_positive(p.contact_force, 100.0, q("contact_force"), "N")?;
                check_range(p.support_force, 0.0, 50.0, q("support_force"), "N")?;
                check_positive(p.support_damping, 1e5, q("support_damping"), "N·s/m")?;
                check_positive(p.timeout, 3600.0, q("timeout"), "s")?;
            }
            Action::Push(p) => validate_push(p, l, &q)?,
            Action::Disconnect(p) => {
                check_positive(p.speed, vmax, q("speed"), speed_unit)?;
                check_positive(p.height, 2.0, q("height"), "m")?;
                check_positive(p.release_force, 100.0, q("release_force"), "N")?;
                check_positive(p.timeout, 3600.0, q("timeout"), "s")?;
            }
            Action::Raise(p) => {
                check_positive(p.speed, vmax, q("speed"), speed_unit)?;
                check_positive(p.height, 2.0, q("height"), "m")?;
                check_positive(p.timeout, 3600.0, q("timeout"), "s")?;
            }
            Action::Reorient(p) => {
                check_positive(
                    p.angular_speed,
                    l.max_angular_speed,
                    q("angular_speed"),
                    "rad/s (limits.max_angular_speed)",
                )?;
                check_range(p.angle_deg, -360.0, 360.0, q("angle_deg"), "°")?;
                check_positive(p.timeout, 3600.0, q("timeout"), "s")?;
            }
        }
    }
    Ok(())
}

/// The checks of one push, `q` giving a field's path.
fn validate_push(p: &PushParams, l: &Limits, q: &dyn Fn(&str) -> String) -> Result<(), Issue> {
    let vmax = l.max_linear_speed;
    let speed_unit = "m/s (limits.max_linear_speed)";
    check_range(
        p.yaw_amplitude,
        0.0,
        l.max_angular_speed,
        q("yaw_amplitude"),
        "rad/s (limits.max_angular_speed)",
    )?;
    check_range(p.yaw_frequency, 0.0, 10.0, q("yaw_frequency"), "Hz")?;
    check_range(p.yaw_gain, 0.0, 100.0, q("yaw_gain"), "(rad/s)/(N·m)")?;
    check_positive(p.distance, 5.0, q("distance"), "m")?;
    check_positive(p.push_force, 200.0, q("push_force"), "N")?;
    check_positive(p.push_damping, 1e5, q("push_damping"), "N·s/m")?;
    check_positive(p.max_speed, vmax, q("max_speed"), speed_unit)?;
    check_range(p.align_gain, 0.0, 10.0, q("align_gain"), "(m/s)/(N·m)")?;
    check_range(p.align_rate, 0.0, 100.0, q("align_rate"), "1/s")?;
    check_range(p.regulation_lever, 0.0, 1.0, q("regulation_lever"), "m")?;
    check_range(p.align_deadband, 0.0, 1.0, q("align_deadband"), "m")?;
    check_positive(
        p.align_speed_limit,
        vmax,
        q("align_speed_limit"),
        speed_unit,
    )?;
    check_range(p.support_force, 0.0, 50.0, q("support_force"), "N")?;
    check_positive(p.support_damping, 1e5, q("support_damping"), "N·s/m")?;
    check_range(p.lost_force, 0.0, 100.0, q("lost_force"), "N")?;
    check_positive(p.lost_time, 60.0, q("lost_time"), "s")?;
    check_positive(p.timeout, 3600.0, q("timeout"), "s")
}

fn validate_against_scene(task: &Task, scene: &Scene) -> Result<(), Issue> {
    let field = if task.goal.object.is_some() {
        "goal.object"
    } else {
        "goal.objects"
    };
    for (i, name) in task.goal.targets().into_iter().enumerate() {
        check(
            scene.objects.iter().any(|o| o.name == name),
            field,
            format!(
                "no object `{name}` in the scene (it has: {})",
                scene
                    .objects
                    .iter()
                    .map(|o| o.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )?;
        check(
            !task.goal.targets()[..i].contains(&name),
            field,
            format!("`{name}` is named twice"),
        )?;
    }
    Ok(())
}

/// The task that runs when none is given: the line pusher moves a 2 kg block 0.3 m, starting
/// 4 cm off the block's centre line.
pub const DEFAULT_TASK_TOML: &str = include_str!("default_task.toml");

/// Parse [`DEFAULT_TASK_TOML`].
pub fn default_task() -> ResolvedTask {
    parse_task(DEFAULT_TASK_TOML, Path::new("<default task>"), None)
        .expect("the embedded default task is valid (checked by a unit test)")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> LoadError {
        parse_task(text, Path::new("t.toml"), None).unwrap_err()
    }

    #[test]
    fn default_task_is_valid() {
        let t = default_task();
        assert_eq!(t.task.actions.len(), 4);
        assert_eq!(t.scene().objects[0].mass, 2.0);
    }

    #[test]
    fn unknown_field_names_file_line_and_field() {
        let text = DEFAULT_TASK_TOML.replace("[goal]\n", "[goal]\ncolour = \"red\"\n");
        let e = err(&text);
        let expected_line = text.lines().position(|l| l.starts_with("colour")).unwrap() + 1;
        assert_eq!(e.line, Some(expected_line), "{e}");
        assert_eq!(e.field, "colour");
        assert!(e.message.contains("unknown field `colour`"), "{e}");
        assert!(
            e.to_string()
                .starts_with(&format!("t.toml:{expected_line}:")),
            "{e}"
        );
    }

    #[test]
    fn wrong_type_is_an_error_with_its_line() {
        let text = DEFAULT_TASK_TOML.replace("mass = 2.0", "mass = \"heavy\"");
        let e = err(&text);
        let expected_line = text.lines().position(|l| l.contains("\"heavy\"")).unwrap() + 1;
        assert_eq!(e.line, Some(expected_line), "{e}");
        assert_eq!(e.field, "mass");
        assert!(e.message.contains("invalid type"), "{e}");
    }

    #[test]
    fn out_of_range_value_names_the_field_path() {
        let text = DEFAULT_TASK_TOML.replace("mass = 2.0", "mass = -2.0");
        let e = err(&text);
        assert_eq!(e.field, "scene.objects[0].mass");
        let expected_line = text
            .lines()
            .position(|l| l.contains("mass = -2.0"))
            .unwrap()
            + 1;
        assert_eq!(e.line, Some(expected_line), "{e}");
        assert!(e.message.contains("out of range"), "{e}");
    }

    #[test]
    fn friction_above_two_is_rejected() {
        let text = DEFAULT_TASK_TOML.replacen("friction = 0.5", "friction = 2.5", 1);
        let e = err(&text);
        assert_eq!(e.field, "scene.table.friction");
        assert!(e.line.is_some());
    }

    #[test]
    fn action_speed_above_the_limit_is_rejected() {
        let text = DEFAULT_TASK_TOML.replacen("speed = 0.02", "speed = 0.9", 1);
        let e = err(&text);
        assert_eq!(e.field, "actions[0].speed");
        assert!(e.message.contains("max_linear_speed"), "{e}");
        let expected_line = text
            .lines()
            .position(|l| l.contains("speed = 0.9"))
            .unwrap()
            + 1;
        assert_eq!(e.line, Some(expected_line), "{e}");
    }

    #[test]
    fn unknown_action_name_is_rejected() {
        let text = DEFAULT_TASK_TOML.replacen("kind = \"reach\"", "kind = \"teleport\"", 1);
        let e = err(&text);
        assert!(e.message.contains("unknown variant `teleport`"), "{e}");
        assert!(e.line.is_some(), "{e}");
    }

    #[test]
    fn missing_field_is_rejected() {
        let text = DEFAULT_TASK_TOML.replacen("distance = 0.3\n", "", 1);
        let e = err(&text);
        assert!(e.message.contains("missing field `distance`"), "{e}");
    }

    #[test]
    fn goal_must_name_a_scene_object() {
        let text = DEFAULT_TASK_TOML.replace("object = \"block\"", "object = \"ghost\"");
        let e = err(&text);
        assert_eq!(e.field, "goal.object");
        assert!(e.message.contains("no object `ghost`"), "{e}");
    }

    #[test]
    fn a_goal_of_several_objects_is_checked() {
        let both = DEFAULT_TASK_TOML.replace(
            "object = \"block\"",
            "object = \"block\"\nobjects = [\"block\"]",
        );
        assert_eq!(err(&both).field, "goal");
        let ghost =
            DEFAULT_TASK_TOML.replace("object = \"block\"", "objects = [\"block\", \"ghost\"]");
        let e = err(&ghost);
        assert_eq!(e.field, "goal.objects");
        assert!(e.message.contains("no object `ghost`"), "{e}");
        let twice =
            DEFAULT_TASK_TOML.replace("object = \"block\"", "objects = [\"block\", \"block\"]");
        assert!(err(&twice).message.contains("named twice"));
        let too_many = DEFAULT_TASK_TOML.replace(
            "object = \"block\"",
            "objects = [\"block\"]\nmin_delivered = 2",
        );
        let e = err(&too_many);
        assert_eq!(e.field, "goal.min_delivered");
        assert!(e.line.is_some(), "{e}");
        let fine = DEFAULT_TASK_TOML.replace("object = \"block\"", "objects = [\"block\"]");
        let task = parse_task(&fine, Path::new("t.toml"), None).unwrap();
        assert_eq!(task.task.goal.targets(), vec!["block"]);
        assert_eq!(task.task.goal.required(), 1);
    }

    #[test]
    fn sensing_friction_rule_and_shape_yaw_are_validated() {
        let filter =
            DEFAULT_TASK_TOML.replace("[limits]", "[sensing]\nwrench_filter_hz = -1.0\n\n[limits]");
        assert_eq!(err(&filter).field, "sensing.wrench_filter_hz");
        let rule = DEFAULT_TASK_TOML.replace(
            "friction = 0.1",
            "friction = 0.1\nfriction_combine = \"glue\"",
        );
        assert!(err(&rule).message.contains("unknown variant `glue`"));
        let yaw = DEFAULT_TASK_TOML.replace(
            "offset = [0.0, 0.0, 0.05] }",
            "offset = [0.0, 0.0, 0.05], yaw_deg = 400.0 }",
        );
        assert_eq!(err(&yaw).field, "scene.objects[0].shapes[0].yaw_deg");
        let max = DEFAULT_TASK_TOML.replace(
            "friction = 0.1",
            "friction = 0.1\nfriction_combine = \"max\"",
        );
        let task = parse_task(&max, Path::new("t.toml"), None).unwrap();
        assert_eq!(
            task.scene().end_effector.friction_combine,
            FrictionCombine::Max
        );
    }

    #[test]
    fn the_task_wide_filter_travels_with_every_action() {
        let text =
            DEFAULT_TASK_TOML.replace("[limits]", "[sensing]\nwrench_filter_hz = 25.0\n\n[limits]");
        let task = parse_task(&text, Path::new("t.toml"), None).unwrap();
        for i in 0..task.task.actions.len() {
            let command = task.task.command(i);
            assert_eq!(command.seq, i as u64 + 1);
            assert_eq!(command.params.wrench_filter_hz, 25.0);
        }
    }

    #[test]
    fn scene_file_is_resolved_relative_to_the_task() {
        let dir = std::env::temp_dir().join(format!("pushstack-schema-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let default = default_task();
        let scene_text = toml::to_string(default.scene()).unwrap();
        std::fs::write(dir.join("scene.toml"), &scene_text).unwrap();
        let mut task = default.task.clone();
        task.scene = None;
        task.scene_file = Some("scene.toml".into());
        std::fs::write(dir.join("task.toml"), toml::to_string(&task).unwrap()).unwrap();
        let loaded = load_task_file(&dir.join("task.toml")).unwrap();
        assert_eq!(loaded.scene(), default.scene());

        // An error inside the scene file names the scene file.
        std::fs::write(
            dir.join("scene.toml"),
            scene_text.replacen("mass = 0.5", "mass = 0.0", 1),
        )
        .unwrap();
        let e = load_task_file(&dir.join("task.toml")).unwrap_err();
        assert!(e.file.ends_with("scene.toml"), "{e}");
        assert_eq!(e.field, "end_effector.mass");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The 1-based line of the first line of `text` that contains `needle`.
    fn line_with(text: &str, needle: &str) -> usize {
        text.lines()
            .position(|l| l.contains(needle))
            .unwrap_or_else(|| panic!("no `{needle}` in the text"))
            + 1
    }

    fn replaced(from: &str, to: &str) -> String {
        assert!(
            DEFAULT_TASK_TOML.contains(from),
            "default task has no `{from}`"
        );
        DEFAULT_TASK_TOML.replacen(from, to, 1)
    }

    /// Every fixed-size array field, written one element too long (and one with a surplus of
    /// the wrong types): (text to replace, its valid replacement, the over-long one, the key
    /// the error names, the length, the length written).
    const OVER_LONG: &[(&str, &str, &str, &str, usize, usize)] = &[
        (
            "position = [0.0, 0.3]",
            "position = [0.0, 0.3]",
            "position = [0.0, 0.0, 0.3]",
            "position",
            2,
            3,
        ),
        (
            "size = [1.2, 1.2, 0.05]",
            "size = [1.2, 1.2, 0.05]",
            "size = [1.2, 1.2, 0.05, 1.0]",
            "size",
            3,
            4,
        ),
        (
            "start_position = [0.04, -0.125, 0.03]",
            "start_position = [0.04, -0.125, 0.03]",
            "start_position = [0.04, -0.125, 0.03, \"x\", nan]",
            "start_position",
            3,
            5,
        ),
        (
            "size = [0.15, 0.02, 0.04]",
            "size = [0.15, 0.02, 0.04]",
            "size = [0.15, 0.02, 0.04, 0.0]",
            "shapes",
            3,
            4,
        ),
        (
            "offset = [0.0, 0.0, 0.02]",
            "offset = [0.0, 0.0, 0.02]",
            "offset = [0.0, 0.0, 0.02, 0.0]",
            "shapes",
            3,
            4,
        ),
        (
            "{ shape = \"box\", size = [0.2, 0.15, 0.1], offset = [0.0, 0.0, 0.05] }",
            "{ shape = \"sphere\", radius = 0.05, offset = [0.0, 0.0, 0.05] }",
            "{ shape = \"sphere\", radius = 0.05, offset = [0.0, 0.0, 0.05, 0.0] }",
            "shapes",
            3,
            4,
        ),
        (
            "{ shape = \"box\", size = [0.2, 0.15, 0.1], offset = [0.0, 0.0, 0.05] }",
            "{ shape = \"cylinder\", radius = 0.05, height = 0.1, offset = [0.0, 0.0, 0.05] }",
            "{ shape = \"cylinder\", radius = 0.05, height = 0.1, offset = [0, 0, 0.05, 0, 0] }",
            "shapes",
            3,
            5,
        ),
        (
            "linear_stiffness = [2.0e4, 2.0e4, 2.0e3]",
            "linear_stiffness = [2.0e4, 2.0e4, 2.0e3]",
            "linear_stiffness = [2.0e4, 2.0e4, 2.0e3, 2.0e3]",
            "linear_stiffness",
            3,
            4,
        ),
        (
            "angular_stiffness = [50.0, 50.0, 50.0]",
            "angular_stiffness = [50.0, 50.0, 50.0]",
            "angular_stiffness = [50.0, 50.0, 50.0, 50.0]",
            "angular_stiffness",
            3,
            4,
        ),
        (
            "linear_damping = [200.0, 200.0, 60.0]",
            "linear_damping = [200.0, 200.0, 60.0]",
            "linear_damping = [200.0, 200.0, 60.0, 60.0]",
            "linear_damping",
            3,
            4,
        ),
        (
            "angular_damping = [0.5, 0.5, 0.5]",
            "angular_damping = [0.5, 0.5, 0.5]",
            "angular_damping = [0.5, 0.5, 0.5, 0.5]",
            "angular_damping",
            3,
            4,
        ),
        (
            "height_above_tcp = 0.05\n",
            "height_above_tcp = 0.05\n\n[scene.sensor.errors]\nbias = [0, 0, 0, 0, 0, 0]\n",
            "height_above_tcp = 0.05\n\n[scene.sensor.errors]\nbias = [0, 0, 0, 0, 0, 0, 0]\n",
            "bias",
            6,
            7,
        ),
        (
            "height_above_tcp = 0.05\n",
            "height_above_tcp = 0.05\n\n[scene.sensor.errors]\ndrift = [0, 0, 0, 0, 0, 0]\n",
            "height_above_tcp = 0.05\n\n[scene.sensor.errors]\ndrift = [0, 0, 0, 0, 0, 0, 0]\n",
            "drift",
            6,
            7,
        ),
        (
            "height_above_tcp = 0.05\n",
            "height_above_tcp = 0.05\n\n[scene.sensor.errors]\nnoise = [0, 0, 0, 0, 0, 0]\n",
            "height_above_tcp = 0.05\n\n[scene.sensor.errors]\nnoise = [0, 0, 0, 0, 0, 0, 0]\n",
            "noise",
            6,
            7,
        ),
        (
            "position = [0.0, 0.0, 0.0]",
            "position = [0.0, 0.0, 0.0]",
            "position = [0.0, 0.0, 0.0, 0.0]",
            "position",
            3,
            4,
        ),
    ];

    #[test]
    fn every_over_long_array_is_refused_with_file_line_field_and_length() {
        for &(from, good, bad, key, n, found) in OVER_LONG {
            // The valid form loads, so the refusal below is about the length alone.
            parse_task(&replaced(from, good), Path::new("t.toml"), None)
                .unwrap_or_else(|e| panic!("`{good}` should load: {e}"));
            let text = replaced(from, bad);
            let e = err(&text);
            let last = bad.trim_end().lines().last().unwrap();
            let line = line_with(&text, last);
            assert_eq!(e.line, Some(line), "`{bad}`: {e}");
            assert_eq!(e.field, key, "`{bad}`: {e}");
            assert!(
                e.message
                    .contains(&format!("expected exactly {n} numbers, found {found}")),
                "`{bad}`: {e}"
            );
            assert!(
                e.to_string()
                    .starts_with(&format!("t.toml:{line}: field `{key}`: ")),
                "{e}"
            );
        }
    }

    #[test]
    fn the_three_reported_over_long_arrays_are_refused() {
        let goal = err(&replaced(
            "position = [0.0, 0.3]",
            "position = [0.0, 0.0, 0.3]",
        ));
        assert_eq!(
            goal.message, "expected exactly 2 numbers, found 3",
            "{goal}"
        );
        let start = err(&replaced(
            "start_position = [0.04, -0.125, 0.03]",
            "start_position = [0.04, -0.125, 0.03, \"x\", nan]",
        ));
        assert_eq!(start.field, "start_position");
        assert_eq!(
            start.message, "expected exactly 3 numbers, found 5",
            "{start}"
        );
        let stiffness = err(&replaced(
            "linear_stiffness = [2.0e4, 2.0e4, 2.0e3]",
            "linear_stiffness = [2.0e4, 2.0e4, 2.0e3, 1.0]",
        ));
        assert_eq!(stiffness.field, "linear_stiffness");
        assert_eq!(
            stiffness.message, "expected exactly 3 numbers, found 4",
            "{stiffness}"
        );
    }

    #[test]
    fn a_short_array_is_still_refused_with_its_length() {
        let e = err(&replaced("position = [0.0, 0.3]", "position = [0.3]"));
        assert_eq!(e.field, "position");
        assert_eq!(e.message, "expected exactly 2 numbers, found 1", "{e}");
        let e = err(&replaced("position = [0.0, 0.3]", "position = []"));
        assert_eq!(e.message, "expected exactly 2 numbers, found 0", "{e}");
    }

    #[test]
    fn every_fixed_size_array_field_is_read_exactly_and_tested() {
        // A new array field must carry `with = "exact"` (serde's arrays would drop a
        // surplus) and a row in OVER_LONG.
        let source = include_str!("schema.rs");
        let lines: Vec<&str> = source.lines().collect();
        let mut fields = 0;
        for (i, line) in lines.iter().enumerate() {
            let field = line.trim_start().trim_start_matches("pub ");
            let is_field = field.split_once(": [f64; ").is_some_and(|(name, rest)| {
                name.chars().all(|c| c.is_ascii_lowercase() || c == '_') && rest.ends_with("],")
            });
            if is_field {
                fields += 1;
                assert!(
                    lines[i - 1].contains("with = \"exact\""),
                    "line {}: `{}` is not read with `exact`",
                    i + 1,
                    line.trim()
                );
            }
        }
        assert_eq!(fields, 15, "the array fields counted");
        assert_eq!(OVER_LONG.len(), fields, "one OVER_LONG row per array field");
    }

    #[test]
    fn arrays_are_written_as_before() {
        let text = toml::to_string(default_task().scene()).unwrap();
        assert!(text.contains("size = [1.2, 1.2, 0.05]"), "{text}");
        assert!(
            text.contains("bias = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"),
            "{text}"
        );
        assert_eq!(
            &parse_scene(&text, Path::new("s.toml")).unwrap(),
            default_task().scene()
        );
    }

    fn boxes(n: usize) -> String {
        let shape = "{ shape = \"box\", size = [0.01, 0.01, 0.01], offset = [0.0, 0.0, 0.005] }";
        format!("shapes = [{}]", vec![shape; n].join(", "))
    }

    const TOOL_SHAPES: &str =
        "shapes = [{ shape = \"box\", size = [0.15, 0.02, 0.04], offset = [0.0, 0.0, 0.02] }]";
    const BLOCK_SHAPES: &str =
        "shapes = [{ shape = \"box\", size = [0.2, 0.15, 0.1], offset = [0.0, 0.0, 0.05] }]";

    #[test]
    fn shapes_are_bounded_per_end_effector_and_per_object() {
        for (from, field) in [
            (TOOL_SHAPES, "scene.end_effector.shapes"),
            (BLOCK_SHAPES, "scene.objects[0].shapes"),
        ] {
            let most = replaced(from, &boxes(MAX_SHAPES));
            parse_task(&most, Path::new("t.toml"), None).unwrap_or_else(|e| panic!("{e}"));
            let text = replaced(from, &boxes(MAX_SHAPES + 1));
            let e = err(&text);
            assert_eq!(e.field, field, "{e}");
            assert_eq!(e.message, "at most 64 shapes are allowed, found 65", "{e}");
            assert_eq!(
                e.line,
                Some(line_with(&text, &boxes(MAX_SHAPES + 1))),
                "{e}"
            );
        }
    }

    /// The default task with `extra` more objects, named `o0`, `o1`, ...
    fn with_objects(extra: usize) -> String {
        let mut text = DEFAULT_TASK_TOML.to_string();
        for i in 0..extra {
            let x = -0.5 + 0.05 * i as f64;
            text.push_str(&format!(
                "\n[[scene.objects]]\nname = \"o{i}\"\nmass = 0.1\nfriction = 0.4\n\
                 position = [{x}, 0.4, 0.0]\n{BLOCK_SHAPES}\n"
            ));
        }
        text
    }

    #[test]
    fn objects_are_bounded_in_the_scene_and_in_the_goal() {
        parse_task(&with_objects(MAX_OBJECTS - 1), Path::new("t.toml"), None)
            .unwrap_or_else(|e| panic!("{e}"));
        let e = err(&with_objects(MAX_OBJECTS));
        assert_eq!(e.field, "scene.objects", "{e}");
        assert_eq!(e.message, "at most 16 objects are allowed, found 17", "{e}");
        assert!(e.line.is_some(), "{e}");

        let names = |n: usize| {
            (0..n)
                .map(|i| format!("\"o{i}\""))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let text = replaced(
            "object = \"block\"",
            &format!("objects = [{}]", names(MAX_OBJECTS + 1)),
        );
        let e = err(&text);
        assert_eq!(e.field, "goal.objects", "{e}");
        assert_eq!(e.message, "at most 16 objects are allowed, found 17", "{e}");
        assert_eq!(e.line, Some(line_with(&text, "objects = [")), "{e}");
    }

    /// The default task with raises appended up to `total` actions.
    fn with_actions(total: usize) -> String {
        let mut text = DEFAULT_TASK_TOML.to_string();
        for _ in default_task().task.actions.len()..total {
            text.push_str("\n[[actions]]\nkind = \"raise\"\nheight = 0.01\n");
        }
        text
    }

    #[test]
    fn actions_are_bounded() {
        let most = parse_task(&with_actions(MAX_ACTIONS), Path::new("t.toml"), None)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(most.task.actions.len(), MAX_ACTIONS);
        let e = err(&with_actions(MAX_ACTIONS + 1));
        assert_eq!(e.field, "actions", "{e}");
        assert_eq!(
            e.message, "at most 256 actions are allowed, found 257",
            "{e}"
        );
        assert!(e.line.is_some(), "{e}");
    }

    #[test]
    fn an_empty_file_is_an_error_at_line_one() {
        for text in ["", "   \n\t\n\n", "# only a comment\n\n  # and another\n"] {
            for e in [
                err(text),
                parse_scene(text, Path::new("t.toml")).unwrap_err(),
            ] {
                assert_eq!(e.line, Some(1), "{text:?}: {e}");
                assert_eq!(e.field, WHOLE_FILE, "{text:?}: {e}");
                assert_eq!(
                    e.to_string(),
                    "t.toml:1: field `(file)`: the file is empty",
                    "{text:?}"
                );
            }
        }
        // A file with a table header is not empty: its error is the missing field.
        assert!(err("[goal]\n").message.contains("missing field"));
    }

    /// A fresh directory of its own for one test.
    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("pushstack-schema-{name}-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn mkfifo(path: &Path) {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
        // SAFETY: `c` is a valid NUL-terminated path that outlives the call.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
    }

    /// Load `path` on a thread and give up after a few seconds: a loader that opens a FIFO
    /// blocks in open() until a writer appears.
    fn load_within_seconds(path: &Path) -> Result<ResolvedTask, LoadError> {
        let (tx, rx) = std::sync::mpsc::channel();
        let owned = path.to_path_buf();
        std::thread::spawn(move || tx.send(load_task_file(&owned)).ok());
        match rx.recv_timeout(std::time::Duration::from_secs(5)) {
            Ok(result) => result,
            Err(_) => panic!("loading {} blocked", path.display()),
        }
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = scratch("fifo");
        let fifo = dir.join("task.toml");
        mkfifo(&fifo);
        let start = std::time::Instant::now();
        let e = load_within_seconds(&fifo).unwrap_err();
        assert!(start.elapsed() < std::time::Duration::from_secs(1));
        assert_eq!(e.file, fifo);
        assert_eq!(e.message, "is a FIFO, not a regular file", "{e}");
        assert_eq!(
            e.to_string(),
            format!("{}: is a FIFO, not a regular file", fifo.display())
        );

        // The same for a scene file a task names.
        let scene = dir.join("scene.toml");
        mkfifo(&scene);
        let mut task = default_task().task;
        task.scene = None;
        task.scene_file = Some("scene.toml".into());
        let task_path = dir.join("named.toml");
        std::fs::write(&task_path, toml::to_string(&task).unwrap()).unwrap();
        let e = load_within_seconds(&task_path).unwrap_err();
        assert_eq!(e.file, scene, "{e}");
        assert_eq!(e.message, "is a FIFO, not a regular file", "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_directory_and_a_device_are_refused() {
        let dir = scratch("directory");
        let e = load_task_file(&dir).unwrap_err();
        assert_eq!(e.message, "is a directory, not a regular file", "{e}");
        let e = load_scene_file(&dir).unwrap_err();
        assert_eq!(e.message, "is a directory, not a regular file", "{e}");
        std::fs::remove_dir_all(&dir).ok();

        let e = load_within_seconds(Path::new("/dev/null")).unwrap_err();
        assert_eq!(
            e.message, "is a character device, not a regular file",
            "{e}"
        );
        assert_eq!(
            e.to_string(),
            "/dev/null: is a character device, not a regular file"
        );
    }

    #[test]
    fn a_link_to_a_task_file_loads_and_a_huge_file_is_refused() {
        let dir = scratch("link");
        let task = dir.join("task.toml");
        std::fs::write(&task, DEFAULT_TASK_TOML).unwrap();
        let link = dir.join("link.toml");
        std::os::unix::fs::symlink(&task, &link).unwrap();
        assert_eq!(load_task_file(&link).unwrap().task, default_task().task);

        let mut huge = DEFAULT_TASK_TOML.to_string();
        while huge.len() as u64 <= MAX_FILE_BYTES {
            huge.push_str("# padding padding padding padding padding padding padding\n");
        }
        std::fs::write(&task, huge).unwrap();
        let e = load_task_file(&task).unwrap_err();
        assert!(e.message.contains("too large"), "{e}");

        let e = load_task_file(&dir.join("missing.toml")).unwrap_err();
        assert!(e.message.starts_with("cannot read: "), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
