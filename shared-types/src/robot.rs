//! The robot file (TOML): what belongs to the lab's robot rather than to a task.
//!
//! The KRC's address, the local interface, the control mode, the tool, where the base stands,
//! the Cartesian impedance, the joint-limit margin, and the protective limits that the plant
//! enforces whatever the controller asks. A task may name its robot file (`robot_file`); the
//! supervisor's `--robot` names one for any task, and its flags override single fields.
//! Every section and field is optional: what is left out keeps the emulator's default.
//! Loading is as strict as for task files: unknown fields, wrong types, values out of range
//! and addresses that do not parse are errors naming the file, the line and the field.

use std::net::IpAddr;
use std::path::Path;

use serde::{Deserialize, Serialize};

pub use crate::schema::LoadError;
use crate::schema::{check, check_positive, check_range, deserialize, exact, read, Issue};

/// KUKA's default FRI port on the remote PC: where the KRC sends its measurements unless its
/// configuration says otherwise.
pub const DEFAULT_KRC_PORT: u16 = 49938;

/// Default robot base position in the world frame, m: at the side edge of the table, 0.6 m
/// from the middle. A push along world y then passes the base sideways, so the distance to
/// the TCP (0.51 m to 0.71 m over the default scenes) keeps the elbow between 55° and 100°,
/// away from its 120° limit and from the stretched singularity. A base on the push line
/// cannot cover a 0.3 m push with the flange pointing down at table height.
pub const DEFAULT_BASE_POSITION: [f64; 3] = [0.6, 0.0, 0.0];
/// Default yaw of the robot base about world z, degrees: the arm, bent toward base −x in its
/// usual elbow-up pose, reaches over the table.
pub const DEFAULT_BASE_YAW_DEG: f64 = 0.0;
/// Default TCP position in the flange frame, m: 12 cm out along the flange axis (sensor
/// plate and pusher).
pub const DEFAULT_TOOL_OFFSET: [f64; 3] = [0.0, 0.0, 0.12];
/// Default TCP orientation in the flange frame, roll-pitch-yaw degrees: half a turn about the
/// flange y axis, so that the tool z axis points up when the flange points down. (Half a turn
/// about x would do as well; about y it puts joint 7 near the middle of its range for the
/// default base.)
pub const DEFAULT_TOOL_RPY_DEG: [f64; 3] = [0.0, 180.0, 0.0];

/// Default Cartesian stiffness: N/m along x, y, z, then N·m/rad about x, y, z. Stiff enough
/// that the pusher tracks the commanded frame within millimetres at pushing forces, soft
/// enough to absorb a contact.
pub const DEFAULT_CART_STIFFNESS: [f64; 6] = [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0];
/// Default Cartesian damping (normalised).
pub const DEFAULT_CART_DAMPING: [f64; 6] = [0.7; 6];
/// Highest translational stiffness the LWR accepts (as public drivers use it), N/m.
pub const MAX_CART_STIFFNESS_LINEAR: f64 = 5000.0;
/// Highest rotational stiffness the LWR accepts (as public drivers use it), N·m/rad.
pub const MAX_CART_STIFFNESS_ANGULAR: f64 = 300.0;
/// Default distance kept from the joint position limits in joint mode, degrees.
pub const DEFAULT_JOINT_LIMIT_MARGIN_DEG: f64 = 2.0;

/// A robot file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotFile {
    /// The robot controller on the network. Absent: the KRC emulator on this machine.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub krc: Option<KrcLink>,
    /// How the arm is commanded.
    pub control: Control,
    /// The tool on the flange.
    pub tool: Tool,
    /// Where the robot's base stands in the table frame.
    pub base: Base,
    /// Limits the plant enforces.
    pub protective: ProtectiveLimits,
    /// What ROS 2 computers on the lab's network see of the stack.
    pub ros2: Ros2,
}

/// The ROS 2 bridge: the stack's topics over DDS, as ROS 2's default middleware speaks it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2 {
    /// Start the bridge with every run (the supervisor's `--ros2` does it for one run).
    pub enabled: bool,
    /// Bring the stack up, hold the robot, and wait for a start from ROS 2
    /// (`<namespace>/start`) before the first action. Off, nothing from ROS 2 can start a
    /// task (the bridge does not even listen for it).
    pub start_from_ros2: bool,
    /// The namespace of the stack's topics and the prefix of its tf frames: two stacks on one
    /// network need two namespaces.
    pub namespace: String,
    /// The DDS domain (ROS_DOMAIN_ID), 0 to 232.
    pub domain_id: u16,
    /// Rate of the per-cycle topics, Hz; 0 publishes every cycle (1 kHz on the robot).
    pub rate_hz: f64,
    /// The address of the interface DDS uses (its discovery and its data): the lab network's.
    /// Absent: every interface but loopback, as RustDDS picks them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interface: Option<IpAddr>,
}

/// Default rate of the bridge's per-cycle topics, Hz: what RViz and `ros2 topic echo` need,
/// at a tenth of the DDS traffic of every cycle.
pub const DEFAULT_ROS2_RATE_HZ: f64 = 100.0;
/// The highest domain id ROS 2 allows on Linux (its port arithmetic runs out above it).
pub const MAX_ROS2_DOMAIN_ID: u16 = 232;

impl Default for Ros2 {
    fn default() -> Self {
        Self {
            enabled: false,
            start_from_ros2: false,
            namespace: "/pushstack".into(),
            domain_id: 0,
            rate_hz: DEFAULT_ROS2_RATE_HZ,
            interface: None,
        }
    }
}

/// Why `namespace` is not a ROS 2 namespace, if it is not: `/`, then words of lower-case
/// letters, digits and `_` (not starting with a digit) joined by `/`.
pub fn ros2_namespace_issue(namespace: &str) -> Option<String> {
    let Some(rest) = namespace.strip_prefix('/') else {
        return Some(format!("`{namespace}` must start with `/`"));
    };
    if rest.is_empty() {
        return None;
    }
    for word in rest.split('/') {
        let first = word.chars().next();
        let valid = matches!(first, Some(c) if c.is_ascii_alphabetic() || c == '_')
            && word
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if !valid {
            return Some(format!(
                "`{namespace}`: `{word}` is not a ROS 2 name (lower-case letters, digits and `_`, not starting with a digit)"
            ));
        }
    }
    None
}

/// Where the KRC is and where this computer listens for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KrcLink {
    /// The KRC's IP address: only its datagrams are read and answered.
    pub address: IpAddr,
    /// The UDP port this computer listens on (the remote port in the KRC's FRI
    /// configuration).
    #[serde(default = "default_krc_port")]
    pub port: u16,
    /// The local address to bind (default: the one the routing table uses toward the KRC).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bind: Option<IpAddr>,
}

fn default_krc_port() -> u16 {
    DEFAULT_KRC_PORT
}

/// The control strategy.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControlMode {
    /// Cartesian impedance control (KRL strategy 20).
    #[default]
    Cartesian,
    /// Joint position control (KRL strategy 10).
    Joint,
}

/// Where the torque about the tool's z axis comes from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TauZSource {
    /// The KRC's estimated Cartesian wrench.
    Tcp,
    /// The last joint's estimated external torque, as in the paper.
    #[default]
    Joint7,
}

/// The frame in which the KRC reports its estimated Cartesian wrench.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KrcWrenchFrame {
    /// Flange coordinates.
    #[default]
    Flange,
    /// Robot base coordinates.
    Base,
}

/// How the arm is commanded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Control {
    /// `cartesian` or `joint`.
    pub mode: ControlMode,
    /// `joint7` or `tcp`.
    pub tau_z_source: TauZSource,
    /// `flange` or `base`.
    pub krc_wrench_frame: KrcWrenchFrame,
    /// Cartesian stiffness: N/m along x, y, z, then N·m/rad about x, y, z.
    #[serde(with = "exact")]
    pub cart_stiffness: [f64; 6],
    /// Cartesian damping, normalised (0..=1), same order.
    #[serde(with = "exact")]
    pub cart_damping: [f64; 6],
    /// Joint mode: distance kept from the joint position limits, degrees.
    pub joint_limit_margin_deg: f64,
}

impl Default for Control {
    fn default() -> Self {
        Self {
            mode: ControlMode::default(),
            tau_z_source: TauZSource::default(),
            krc_wrench_frame: KrcWrenchFrame::default(),
            cart_stiffness: DEFAULT_CART_STIFFNESS,
            cart_damping: DEFAULT_CART_DAMPING,
            joint_limit_margin_deg: DEFAULT_JOINT_LIMIT_MARGIN_DEG,
        }
    }
}

/// The tool on the flange.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tool {
    /// TCP position in the flange frame, m.
    #[serde(with = "exact")]
    pub offset: [f64; 3],
    /// TCP orientation in the flange frame, degrees: roll, pitch, yaw.
    #[serde(with = "exact")]
    pub rpy_deg: [f64; 3],
    /// The tool's mass, kg: the load data the KRC must carry for this tool. The stack does not
    /// send it (the KRC takes load data from its own tool table); `krc-check` and the docs ask
    /// for it to be entered there.
    pub mass_kg: f64,
}

impl Default for Tool {
    fn default() -> Self {
        Self {
            offset: DEFAULT_TOOL_OFFSET,
            rpy_deg: DEFAULT_TOOL_RPY_DEG,
            mass_kg: 0.5,
        }
    }
}

/// The robot's base in the table frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Base {
    /// Position of the base in the table frame, m.
    #[serde(with = "exact")]
    pub position: [f64; 3],
    /// Yaw of the base about the table's z axis, degrees.
    pub yaw_deg: f64,
}

impl Default for Base {
    fn default() -> Self {
        Self {
            position: DEFAULT_BASE_POSITION,
            yaw_deg: DEFAULT_BASE_YAW_DEG,
        }
    }
}

/// Limits that protect the arm, its tool and the table: the plant enforces them on every
/// cycle, whatever the controller commands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtectiveLimits {
    /// Largest |force| along each axis of the measured wrench's frame (normally the tool's),
    /// N. Exceeded: the plant holds still for the rest of the run (a protective stop).
    #[serde(with = "exact")]
    pub max_force: [f64; 3],
    /// Largest |torque| about each axis, N·m. Exceeded: a protective stop.
    #[serde(with = "exact")]
    pub max_torque: [f64; 3],
    /// Lower corner of the box, in the table frame, that the TCP may not leave, m.
    #[serde(with = "exact")]
    pub workspace_min: [f64; 3],
    /// Upper corner of that box, m. A command that would carry the TCP out of the box is
    /// clamped to its boundary, and counted.
    #[serde(with = "exact")]
    pub workspace_max: [f64; 3],
    /// Joint mode: the fastest any joint may turn, degrees per second.
    pub max_joint_speed_deg_s: f64,
}

/// The hard ceiling of a protective force limit: beyond it the LWR's own collision detection
/// is the only protection, and a limit above it protects nothing.
pub const CEILING_FORCE: f64 = 150.0;
/// The hard ceiling of a protective torque limit, N·m.
pub const CEILING_TORQUE: f64 = 30.0;
/// The joint speed ceiling, deg/s: the slowest of the LWR 4+'s published joint speed limits.
pub const CEILING_JOINT_SPEED_DEG_S: f64 = 110.0;

impl Default for ProtectiveLimits {
    fn default() -> Self {
        Self {
            max_force: [80.0, 80.0, 80.0],
            max_torque: [10.0, 10.0, 10.0],
            workspace_min: [-1.0, -1.0, -0.05],
            workspace_max: [1.0, 1.0, 1.0],
            max_joint_speed_deg_s: 60.0,
        }
    }
}

impl ProtectiveLimits {
    /// The field that is out of range, if any, with its path under `prefix`.
    pub(crate) fn validate(&self, prefix: &str) -> Result<(), Issue> {
        let p = |s: &str| format!("{prefix}{s}");
        for v in self.max_force {
            check_positive(v, CEILING_FORCE, p("max_force"), "N")?;
        }
        for v in self.max_torque {
            check_positive(v, CEILING_TORQUE, p("max_torque"), "N·m")?;
        }
        for (lo, hi) in self.workspace_min.iter().zip(self.workspace_max) {
            check_range(*lo, -5.0, 5.0, p("workspace_min"), "m")?;
            check_range(hi, -5.0, 5.0, p("workspace_max"), "m")?;
            check(
                *lo < hi,
                p("workspace_max"),
                format!("{hi} is not above workspace_min's {lo}: the box is empty"),
            )?;
        }
        check_positive(
            self.max_joint_speed_deg_s,
            CEILING_JOINT_SPEED_DEG_S,
            p("max_joint_speed_deg_s"),
            "deg/s",
        )
    }
}

/// Load and validate a robot file.
pub fn load_robot_file(path: &Path) -> Result<RobotFile, LoadError> {
    let text = read(path)?;
    parse_robot(&text, path)
}

/// Parse and validate robot-file text; `source` names it in errors.
pub fn parse_robot(text: &str, source: &Path) -> Result<RobotFile, LoadError> {
    let robot: RobotFile = deserialize(text, source)?;
    validate(&robot).map_err(|issue| issue.locate(text, source))?;
    Ok(robot)
}

/// Checks a robot file built or changed in code (e.g. by command-line overrides): the error
/// names the field, and `source` the file it came from.
pub fn check_robot(robot: &RobotFile, source: &Path) -> Result<(), LoadError> {
    validate(robot).map_err(|issue| LoadError {
        file: source.to_path_buf(),
        line: None,
        field: issue.path,
        message: issue.message,
    })
}

fn validate(robot: &RobotFile) -> Result<(), Issue> {
    let ros2 = &robot.ros2;
    if let Some(issue) = ros2_namespace_issue(&ros2.namespace) {
        check(false, "ros2.namespace", issue)?;
    }
    check(
        ros2.domain_id <= MAX_ROS2_DOMAIN_ID,
        "ros2.domain_id",
        format!(
            "{} is above {MAX_ROS2_DOMAIN_ID}, the highest domain ROS 2 can use",
            ros2.domain_id
        ),
    )?;
    check_range(ros2.rate_hz, 0.0, 1000.0, "ros2.rate_hz".into(), "Hz")?;
    if let Some(address) = ros2.interface {
        check(
            !address.is_unspecified() && !address.is_multicast() && !address.is_loopback(),
            "ros2.interface",
            format!(
                "{address} is not the address of a network interface DDS can use (not loopback)"
            ),
        )?;
    }
    if let Some(krc) = &robot.krc {
        check(
            krc.port != 0,
            "krc.port",
            "0 is not a port the KRC can send to",
        )?;
        check(
            !krc.address.is_unspecified() && !krc.address.is_multicast(),
            "krc.address",
            format!("{} is not the address of one host", krc.address),
        )?;
    }
    let c = &robot.control;
    for (i, v) in c.cart_stiffness.iter().enumerate() {
        let hi = if i < 3 {
            MAX_CART_STIFFNESS_LINEAR
        } else {
            MAX_CART_STIFFNESS_ANGULAR
        };
        let unit = if i < 3 { "N/m" } else { "N·m/rad" };
        check_range(*v, 0.01, hi, "control.cart_stiffness".into(), unit)?;
    }
    for v in c.cart_damping {
        check_range(v, 0.0, 1.0, "control.cart_damping".into(), "")?;
    }
    check_range(
        c.joint_limit_margin_deg,
        0.0,
        30.0,
        "control.joint_limit_margin_deg".into(),
        "°",
    )?;
    let t = &robot.tool;
    for v in t.offset {
        check_range(v, -0.5, 0.5, "tool.offset".into(), "m")?;
    }
    for v in t.rpy_deg {
        check_range(v, -360.0, 360.0, "tool.rpy_deg".into(), "°")?;
    }
    check_range(
        t.mass_kg,
        0.0,
        7.0,
        "tool.mass_kg".into(),
        "kg (the LWR 4+ carries 7)",
    )?;
    for v in robot.base.position {
        check_range(v, -5.0, 5.0, "base.position".into(), "m")?;
    }
    check_range(
        robot.base.yaw_deg,
        -360.0,
        360.0,
        "base.yaw_deg".into(),
        "°",
    )?;
    robot.protective.validate("protective.")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<RobotFile, LoadError> {
        parse_robot(text, Path::new("lab.toml"))
    }

    #[test]
    fn an_empty_section_list_is_the_emulator_default() {
        let robot = parse("[control]\nmode = \"cartesian\"\n").unwrap();
        assert_eq!(robot, RobotFile::default());
    }

    #[test]
    fn a_full_file_reads_back_what_it_says() {
        let robot = parse(
            "[krc]\naddress = \"192.168.0.20\"\nport = 49939\nbind = \"192.168.0.10\"\n\
             [control]\nmode = \"joint\"\ntau_z_source = \"tcp\"\n\
             [tool]\noffset = [0.0, 0.0, 0.15]\nmass_kg = 1.2\n\
             [protective]\nmax_force = [40.0, 40.0, 60.0]\n",
        )
        .unwrap();
        let krc = robot.krc.unwrap();
        assert_eq!(krc.address.to_string(), "192.168.0.20");
        assert_eq!(
            (krc.port, krc.bind.unwrap().to_string()),
            (49939, "192.168.0.10".into())
        );
        assert_eq!(robot.control.mode, ControlMode::Joint);
        assert_eq!(robot.control.tau_z_source, TauZSource::Tcp);
        assert_eq!(robot.tool.offset, [0.0, 0.0, 0.15]);
        assert_eq!(robot.protective.max_force, [40.0, 40.0, 60.0]);
        assert_eq!(
            robot.protective.max_torque,
            ProtectiveLimits::default().max_torque
        );
    }

    #[test]
    fn the_example_robot_file_reads_and_its_defaults_are_the_defaults() {
        let text = include_str!("../../robots/lwr4-lab.example.toml");
        let robot = parse(text).unwrap();
        let krc = robot.krc.clone().expect("the example names a KRC");
        assert_eq!((krc.port, krc.bind), (DEFAULT_KRC_PORT, None));
        // Everything else it writes out is the default, so that it documents them.
        assert_eq!(RobotFile { krc: None, ..robot }, RobotFile::default());
    }

    #[test]
    fn a_mistyped_field_names_its_line() {
        let e = parse("[protective]\nmax_force = [40.0, 40.0, 60.0]\nmax_torq = [1.0, 1.0, 1.0]\n")
            .unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(e.to_string().starts_with("lab.toml:3:"), "{e}");
        assert!(e.message.contains("max_torq"), "{e}");
    }

    #[test]
    fn an_address_that_does_not_parse_is_refused_with_its_line() {
        let e = parse("[krc]\naddress = \"192.168.0.300\"\n").unwrap_err();
        assert_eq!(e.line, Some(2), "{e}");
        assert!(e.to_string().contains("address"), "{e}");
        let e = parse("[krc]\naddress = \"0.0.0.0\"\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (Some(2), "krc.address"), "{e}");
    }

    #[test]
    fn limits_out_of_range_are_refused() {
        for (text, field, line) in [
            (
                "[protective]\nmax_force = [40.0, 40.0, 600.0]\n",
                "protective.max_force",
                2,
            ),
            (
                "[protective]\nmax_torque = [1.0, -1.0, 1.0]\n",
                "protective.max_torque",
                2,
            ),
            (
                "[protective]\nworkspace_min = [0.0, 0.5, 0.0]\nworkspace_max = [1.0, 0.2, 1.0]\n",
                "protective.workspace_max",
                3,
            ),
            (
                "[protective]\nmax_joint_speed_deg_s = 0.0\n",
                "protective.max_joint_speed_deg_s",
                2,
            ),
            (
                "[control]\ncart_stiffness = [2000, 2000, 9000, 200, 200, 200]\n",
                "control.cart_stiffness",
                2,
            ),
            ("[tool]\nmass_kg = 12.0\n", "tool.mass_kg", 2),
        ] {
            let e = parse(text).unwrap_err();
            assert_eq!(e.field, field, "{text}: {e}");
            assert_eq!(e.line, Some(line), "{text}: {e}");
        }
    }

    #[test]
    fn a_wrong_length_or_mode_is_refused() {
        let e = parse("[protective]\nmax_force = [40.0, 60.0]\n").unwrap_err();
        assert!(e.message.contains("exactly 3"), "{e}");
        let e = parse("[control]\nmode = \"velocity\"\n").unwrap_err();
        assert_eq!(e.line, Some(2), "{e}");
        assert!(e.message.contains("cartesian"), "{e}");
    }
}
