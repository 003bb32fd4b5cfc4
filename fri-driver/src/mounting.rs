//! Where the arm stands and what it holds: the robot base in the world (table) frame and the
//! tool centre point (TCP) on the flange.
//!
//! The KRC reports the flange in the robot base frame (the KRL program selects no tool and no
//! base, see `krl/pushstack_fri.src`). The stack works with the TCP in the world frame, in the
//! tool frame of the push task: x along the pushing face, y the push direction, z up. The
//! flange's z axis points down at the table, so the default tool turns the flange frame half
//! a turn about its y axis.
//!
//! The driver and the emulator (`krc-sim --task`) must be given the same mounting: the
//! emulator places the simulated tool with it, the driver reports the TCP with it.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

// The defaults are the robot file's, defined once with it.
pub use shared_types::robot::{
    DEFAULT_BASE_POSITION, DEFAULT_BASE_YAW_DEG, DEFAULT_TOOL_OFFSET, DEFAULT_TOOL_RPY_DEG,
};

/// Three comma-separated numbers on a command line, e.g. `0,-0.45,0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triple(pub [f64; 3]);

impl FromStr for Triple {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_numbers::<3>(s).map(Triple)
    }
}

impl fmt::Display for Triple {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [a, b, c] = self.0;
        write!(f, "{a},{b},{c}")
    }
}

/// Parses `N` comma-separated finite numbers.
pub fn parse_numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!(
            "expected {N} comma-separated numbers, got {} in `{s}`",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (slot, part) in out.iter_mut().zip(&parts) {
        let v: f64 = part
            .parse()
            .map_err(|e| format!("`{part}` is not a number: {e}"))?;
        if !v.is_finite() {
            return Err(format!("`{part}` is not finite"));
        }
        *slot = v;
    }
    Ok(out)
}

/// Command-line options of the mounting, shared by the driver and the emulator.
#[derive(Debug, Clone, clap::Args)]
pub struct MountingArgs {
    /// Robot base position in the world (table) frame, m: X,Y,Z.
    #[arg(long, default_value_t = Triple(DEFAULT_BASE_POSITION), allow_hyphen_values = true)]
    pub base_position: Triple,
    /// Robot base yaw about the world z axis, degrees.
    #[arg(long, default_value_t = DEFAULT_BASE_YAW_DEG, allow_hyphen_values = true)]
    pub base_yaw_deg: f64,
    /// TCP position in the flange frame, m: X,Y,Z.
    #[arg(long, default_value_t = Triple(DEFAULT_TOOL_OFFSET), allow_hyphen_values = true)]
    pub tool_offset: Triple,
    /// TCP orientation in the flange frame, degrees: ROLL,PITCH,YAW (rotation
    /// Rz(yaw)·Ry(pitch)·Rx(roll)).
    #[arg(long, default_value_t = Triple(DEFAULT_TOOL_RPY_DEG), allow_hyphen_values = true)]
    pub tool_rpy_deg: Triple,
}

impl MountingArgs {
    /// The command line these options are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        runtime::service::CommandLine::default()
            .value("base-position", self.base_position)
            .value("base-yaw-deg", self.base_yaw_deg)
            .value("tool-offset", self.tool_offset)
            .value("tool-rpy-deg", self.tool_rpy_deg)
            .into_args()
    }

    /// The mounting these options describe.
    pub fn mounting(&self) -> Result<Mounting, String> {
        if !self.base_yaw_deg.is_finite() {
            return Err(format!(
                "--base-yaw-deg {} is not finite",
                self.base_yaw_deg
            ));
        }
        Ok(Mounting::new(
            self.base_position.0,
            self.base_yaw_deg,
            self.tool_offset.0,
            self.tool_rpy_deg.0,
        ))
    }
}

/// The robot base in the world and the TCP on the flange.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mounting {
    /// Robot base frame in the world frame.
    pub base_in_world: Isometry3<f64>,
    /// TCP frame in the flange frame.
    pub tool_in_flange: Isometry3<f64>,
}

impl Default for Mounting {
    fn default() -> Self {
        Mounting::new(
            DEFAULT_BASE_POSITION,
            DEFAULT_BASE_YAW_DEG,
            DEFAULT_TOOL_OFFSET,
            DEFAULT_TOOL_RPY_DEG,
        )
    }
}

impl Mounting {
    /// A base at `base_position` yawed by `base_yaw_deg`, and a tool at `tool_offset` turned
    /// by `tool_rpy_deg` (roll, pitch, yaw) in the flange frame.
    pub fn new(
        base_position: [f64; 3],
        base_yaw_deg: f64,
        tool_offset: [f64; 3],
        tool_rpy_deg: [f64; 3],
    ) -> Self {
        let [x, y, z] = base_position;
        let [roll, pitch, yaw] = tool_rpy_deg.map(f64::to_radians);
        let [tx, ty, tz] = tool_offset;
        Mounting {
            base_in_world: Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), base_yaw_deg.to_radians()),
            ),
            tool_in_flange: Isometry3::from_parts(
                Translation3::new(tx, ty, tz),
                UnitQuaternion::from_euler_angles(roll, pitch, yaw),
            ),
        }
    }

    /// The TCP in the base frame, for a flange in the base frame.
    pub fn tcp_in_base(&self, flange_in_base: &Isometry3<f64>) -> Isometry3<f64> {
        flange_in_base * self.tool_in_flange
    }

    /// The flange in the base frame, for a TCP in the base frame.
    pub fn flange_from_tcp_in_base(&self, tcp_in_base: &Isometry3<f64>) -> Isometry3<f64> {
        tcp_in_base * self.tool_in_flange.inverse()
    }

    /// The TCP in the world frame, for a flange in the base frame.
    pub fn tcp_in_world(&self, flange_in_base: &Isometry3<f64>) -> Isometry3<f64> {
        self.base_in_world * flange_in_base * self.tool_in_flange
    }

    /// The flange in the base frame that puts the TCP at `tcp_in_world`.
    pub fn flange_in_base(&self, tcp_in_world: &Isometry3<f64>) -> Isometry3<f64> {
        self.base_in_world.inverse() * tcp_in_world * self.tool_in_flange.inverse()
    }

    /// A wrench on the flange (flange coordinates, torque about the flange origin) as the
    /// stack reports it: tool coordinates, torque about the TCP.
    pub fn flange_wrench_to_tool(
        &self,
        force: &Vector3<f64>,
        torque: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        shift_wrench(&self.tool_in_flange, force, torque)
    }
}

/// Re-expresses a wrench given in frame A (torque about A's origin) in frame B, with the
/// torque about B's origin; `b_in_a` is frame B in A's coordinates.
///
/// Moving the reference point from A to B changes the torque by `(A − B) × F`; the force
/// itself is the same vector, only its coordinates change.
pub fn shift_wrench(
    b_in_a: &Isometry3<f64>,
    force: &Vector3<f64>,
    torque: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let r = b_in_a.translation.vector;
    let torque_about_b = torque - r.cross(force);
    let to_b = b_in_a.rotation.inverse();
    (to_b * force, to_b * torque_about_b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_parse_with_hyphens_and_spaces() {
        assert_eq!(parse_numbers::<3>("0, -0.45,1e-3"), Ok([0.0, -0.45, 0.001]));
        assert!(parse_numbers::<3>("1,2").is_err());
        assert!(parse_numbers::<3>("1,x,2").is_err());
        assert!(parse_numbers::<3>("1,inf,2").is_err());
        assert_eq!("1,2,3".parse::<Triple>().map(|t| t.0), Ok([1.0, 2.0, 3.0]));
        assert_eq!(Triple([1.0, -2.5, 0.0]).to_string(), "1,-2.5,0");
    }

    fn flange_down(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
        )
    }

    #[test]
    fn default_tool_points_the_tool_z_up_when_the_flange_points_down() {
        let m = Mounting::default();
        let flange = flange_down(-0.5, 0.0, 0.3);
        let tcp = m.tcp_in_base(&flange);
        assert!((tcp.rotation * Vector3::z() - Vector3::z()).norm() < 1e-12);
        // Both half turns about y cancel: the tool frame is the base frame's orientation.
        assert!(tcp.rotation.angle() < 1e-12);
        // 12 cm along the flange axis, i.e. down.
        assert!((tcp.translation.vector - Vector3::new(-0.5, 0.0, 0.18)).norm() < 1e-12);
        // The inverse maps back.
        let back = m.flange_from_tcp_in_base(&tcp);
        assert!((back.translation.vector - flange.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&flange.rotation) < 1e-12);
    }

    #[test]
    fn world_and_base_round_trip() {
        let m = Mounting::new(
            [0.6, 0.0, 0.0],
            90.0,
            DEFAULT_TOOL_OFFSET,
            DEFAULT_TOOL_RPY_DEG,
        );
        let tcp = Isometry3::from_parts(
            Translation3::new(0.04, -0.125, 0.03),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3),
        );
        let flange = m.flange_in_base(&tcp);
        let again = m.tcp_in_world(&flange);
        assert!((again.translation.vector - tcp.translation.vector).norm() < 1e-12);
        assert!(again.rotation.angle_to(&tcp.rotation) < 1e-12);
        // A base yawed 90° has its x axis along world +y: the TCP 0.56 m toward world -x of
        // the base is at base y = 0.56.
        let tcp_base = m.tcp_in_base(&flange);
        assert!(
            (tcp_base.translation.x + 0.125).abs() < 1e-12,
            "{tcp_base:?}"
        );
        assert!((tcp_base.translation.y - 0.56).abs() < 1e-12);
    }

    #[test]
    fn shifting_a_wrench_moves_the_torque_reference_point() {
        // A pure force of 10 N along flange x through the flange origin, seen from the TCP
        // 0.12 m down the flange axis, turned half about y.
        let m = Mounting::default();
        let (f, t) = m.flange_wrench_to_tool(&Vector3::new(10.0, 0.0, 0.0), &Vector3::zeros());
        // In tool coordinates: y stays, x and z flip.
        assert!((f - Vector3::new(-10.0, 0.0, 0.0)).norm() < 1e-12);
        // About the TCP: lever (0,0,-0.12) × (10,0,0) = (0,-1.2,0) in flange coordinates,
        // the same in tool coordinates (y is kept).
        assert!((t - Vector3::new(0.0, -1.2, 0.0)).norm() < 1e-12, "{t:?}");
    }

    #[test]
    fn a_torque_about_the_tool_axis_is_the_same_about_any_point_on_it() {
        let m = Mounting::default();
        let (_, t) = m.flange_wrench_to_tool(&Vector3::new(3.0, -4.0, 5.0), &(Vector3::z() * 0.7));
        // Tool z is minus flange z; the force's lever along the axis adds nothing about it.
        assert!((t.z + 0.7).abs() < 1e-12, "{t:?}");
    }
}
