//! What the driver publishes: the measurement turned into the stack's robot state (TCP in the
//! world, wrench in the tool frame about the TCP; the state itself is built as every plant
//! builds it, [`runtime::plant::robot_state`]), the link diagnostics, and the joints.

use nalgebra::{Isometry3, Vector3};
use runtime::plant::Reading;
use shared_types::{JointState, LinkDiagnostics};

use crate::codec::Msr;
use crate::mounting::Mounting;

use super::config::{KrcWrenchFrame, TauZSource};
use super::motion::TcpTwist;

/// The measurement in the stack's terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Measured flange in the base frame.
    pub flange_in_base: Isometry3<f64>,
    /// Measured TCP in the world frame.
    pub tcp_in_world: Isometry3<f64>,
    /// Force the environment applies to the tool, tool frame, N.
    pub force: Vector3<f64>,
    /// Torque about the TCP, tool frame, N·m.
    pub torque: Vector3<f64>,
}

/// How to read the wrench of a measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchReading {
    /// Frame of `estExtTcpFT`.
    pub frame: KrcWrenchFrame,
    /// Source of the torque about the tool z axis.
    pub tau_z: TauZSource,
}

/// The measurement's pose and wrench in the stack's frames.
///
/// The KRC's wrench is the one the environment exerts at the flange, torque about the flange
/// origin. With [`TauZSource::Joint7`] its torque about the flange axis is replaced by the
/// last joint's estimated external torque, which is that same component measured at the
/// joint: for a tool mounted along the flange axis it is exactly the torque about the tool's
/// z axis.
pub fn measure(msr: &Msr, mounting: &Mounting, reading: &WrenchReading) -> Measured {
    let flange_in_base = msr.msr_cart_frame();
    let [fx, fy, fz, tx, ty, tz] = msr.est_ext_tcp_ft_natural();
    let (force, torque) = (Vector3::new(fx, fy, fz), Vector3::new(tx, ty, tz));
    let (force, mut torque) = match reading.frame {
        KrcWrenchFrame::Flange => (force, torque),
        KrcWrenchFrame::Base => {
            let to_flange = flange_in_base.rotation.inverse();
            (to_flange * force, to_flange * torque)
        }
    };
    if reading.tau_z == TauZSource::Joint7 {
        torque.z = f64::from(msr.est_ext_jnt_trq[6]);
    }
    let (force, torque) = mounting.flange_wrench_to_tool(&force, &torque);
    Measured {
        flange_in_base,
        tcp_in_world: mounting.tcp_in_world(&flange_in_base),
        force,
        torque,
    }
}

impl Measured {
    /// The measurement as the robot state reports it. The KRC estimates no velocity:
    /// `twist_in_world` is what the driver commanded for the cycle that led to this
    /// measurement, as the simulated plant reports the velocity it applied.
    pub fn reading(&self, twist_in_world: &TcpTwist) -> Reading {
        Reading {
            tcp: self.tcp_in_world,
            linear: twist_in_world.linear,
            angular: twist_in_world.angular,
            force: self.force,
            torque: self.torque,
        }
    }
}

/// Counts the link diagnostics carry besides what the KRC reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounts {
    /// Datagrams that failed to decode.
    pub malformed: u64,
    /// Datagrams from other hosts than the KRC.
    pub foreign: u64,
    /// Cycles held for want of a fresh command.
    pub commands_missed: u64,
    /// Code of the last fallback, 0 if none.
    pub last_fallback: u32,
}

/// The link diagnostics of one cycle; `commanded_tcp` is the TCP the cycle's command asks
/// for, in the world frame.
pub fn link_diagnostics(
    seq: u64,
    stamp_ns: u64,
    msr: &Msr,
    counts: &LinkCounts,
    commanded_tcp: &Isometry3<f64>,
) -> LinkDiagnostics {
    let stat = &msr.intf.stat;
    LinkDiagnostics {
        seq,
        stamp_ns,
        state: u32::from(msr.intf.state.to_wire()),
        quality: u32::from(msr.intf.quality.to_wire()),
        answer_rate: f64::from(stat.answer_rate),
        latency: f64::from(stat.latency),
        jitter: f64::from(stat.jitter),
        misses: u64::from(stat.miss_counter),
        malformed: counts.malformed,
        foreign: counts.foreign,
        commands_missed: counts.commands_missed,
        commanded_tcp: runtime::plant::pose(commanded_tcp),
        last_fallback: counts.last_fallback,
        reserved: 0,
    }
}

/// Whether the KRC missed the previous answer: its absolute missed-answer counter rose since
/// the last measurement (`previous`, None for the first). The robot then kept its last
/// commanded position for a cycle, and the wrench it measures carries the jolt.
pub fn answer_missed(previous: Option<u32>, msr: &Msr) -> bool {
    previous.is_some_and(|count| msr.intf.stat.miss_counter > count)
}

/// The joints of one cycle's measurement, as the KRC reports them (f32 on the wire, widened
/// exactly): measured positions, the setpoint it applies (what the driver mirrors while not
/// commanding), measured and estimated external torques.
pub fn joint_state(seq: u64, stamp_ns: u64, msr: &Msr) -> JointState {
    let widen = |v: [f32; 7]| v.map(f64::from);
    JointState {
        seq,
        stamp_ns,
        position: widen(msr.msr_jnt_pos),
        commanded_position: widen(msr.joint_setpoint()),
        torque: widen(msr.msr_jnt_trq),
        external_torque: widen(msr.est_ext_jnt_trq),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn a_rise_of_the_miss_counter_is_a_missed_answer() {
        let mut msr = Msr::default();
        msr.intf.stat.miss_counter = 7;
        assert!(
            !answer_missed(None, &msr),
            "the first measurement has nothing to compare"
        );
        assert!(!answer_missed(Some(7), &msr));
        assert!(answer_missed(Some(6), &msr));
        // A counter that starts again (a new interface session) is no miss.
        assert!(!answer_missed(Some(9), &msr));
    }

    /// The flange that puts the TCP at `(x, y, z)` in the world, tool yaw 0.
    fn flange_for_tcp(mounting: &Mounting, x: f64, y: f64, z: f64) -> Isometry3<f64> {
        mounting.flange_in_base(&Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::identity(),
        ))
    }

    fn msr_with(flange: &Isometry3<f64>, wrench_flange: [f64; 6], joint7: f32) -> Msr {
        let mut m = Msr::default();
        m.set_msr_cart_frame(flange);
        m.set_est_ext_tcp_ft_natural(&wrench_flange);
        m.est_ext_jnt_trq[6] = joint7;
        m
    }

    #[test]
    fn the_tcp_is_published_in_the_world_with_z_up() {
        let mounting = Mounting::default();
        let flange = flange_for_tcp(&mounting, 0.04, -0.125, 0.03);
        // The flange points down, 12 cm above the TCP.
        assert!((flange.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
        let m = msr_with(&flange, [0.0; 6], 0.0);
        let reading = WrenchReading {
            frame: KrcWrenchFrame::Flange,
            tau_z: TauZSource::Tcp,
        };
        let got = measure(&m, &mounting, &reading);
        let p = got.tcp_in_world.translation.vector;
        assert!(
            (p - Vector3::new(0.04, -0.125, 0.03)).norm() < 1e-6,
            "{p:?}"
        );
        assert!((got.tcp_in_world.rotation * Vector3::z() - Vector3::z()).norm() < 1e-6);
        assert!((got.tcp_in_world.rotation * Vector3::y() - Vector3::y()).norm() < 1e-6);
    }

    #[test]
    fn the_wrench_is_turned_into_the_tool_frame_about_the_tcp() {
        let mounting = Mounting::default();
        let flange = flange_for_tcp(&mounting, 0.0, 0.0, 0.05);
        let reading = WrenchReading {
            frame: KrcWrenchFrame::Flange,
            tau_z: TauZSource::Tcp,
        };
        // The table pushes up on the tool: flange z points down, so the force is -z in the
        // flange frame; it acts at the TCP, on the flange axis, so about the flange origin it
        // has no torque.
        let m = msr_with(&flange, [0.0, 0.0, -8.0, 0.0, 0.0, 0.0], 0.0);
        let got = measure(&m, &mounting, &reading);
        assert!(
            (got.force - Vector3::new(0.0, 0.0, 8.0)).norm() < 1e-5,
            "{:?}",
            got.force
        );
        assert!(got.torque.norm() < 1e-6);
        // An object pushes back on the face (tool -y, also flange -y) 3 cm off the TCP along
        // tool x (flange -x): in the tool frame tau_z = 0.03 · (-10) = -0.3 N·m. In the
        // flange frame the contact is at (-0.03, 0, 0.12), the torque about its origin
        // (-0.03, 0, 0.12) × (0, -10, 0) = (1.2, 0, 0.3).
        let m = msr_with(&flange, [0.0, -10.0, 0.0, 1.2, 0.0, 0.3], 0.0);
        let got = measure(&m, &mounting, &reading);
        assert!((got.force - Vector3::new(0.0, -10.0, 0.0)).norm() < 1e-5);
        assert!(
            (got.torque - Vector3::new(0.0, 0.0, -0.3)).norm() < 1e-6,
            "{:?}",
            got.torque
        );
        // From the last joint instead: its torque replaces the flange-axis component.
        let m = msr_with(&flange, [0.0, -10.0, 0.0, 1.2, 0.0, 0.9], 0.3);
        let joint = WrenchReading {
            tau_z: TauZSource::Joint7,
            ..reading
        };
        let got = measure(&m, &mounting, &joint);
        assert!((got.torque.z + 0.3).abs() < 1e-6, "{:?}", got.torque);
    }

    #[test]
    fn a_base_frame_wrench_is_turned_into_the_flange_frame_first() {
        let mounting = Mounting::default();
        let flange = flange_for_tcp(&mounting, 0.0, 0.0, 0.05);
        // Upward force in the base frame.
        let m = msr_with(&flange, [0.0, 0.0, 8.0, 0.0, 0.0, 0.0], 0.0);
        let reading = WrenchReading {
            frame: KrcWrenchFrame::Base,
            tau_z: TauZSource::Tcp,
        };
        let got = measure(&m, &mounting, &reading);
        assert!(
            (got.force - Vector3::new(0.0, 0.0, 8.0)).norm() < 1e-5,
            "{:?}",
            got.force
        );
    }

    #[test]
    fn the_joints_come_from_the_measurement_joint_by_joint() {
        // A packet as it travels: encoded, then decoded by the driver's codec.
        let sent = Msr {
            msr_jnt_pos: [0.1, -0.2, 0.3, 1.4, -0.5, 0.6, -2.7],
            cmd_jnt_pos: [0.0, -0.25, 0.25, 1.5, -0.5, 0.5, -2.5],
            cmd_jnt_pos_fri_offset: [0.125, 0.0, 0.0625, -0.125, 0.0, 0.0, -0.25],
            msr_jnt_trq: [1.5, -30.25, 2.0, 12.5, -0.75, 0.5, 0.125],
            est_ext_jnt_trq: [0.25, -1.0, 0.0, 3.5, 0.0, -0.5, 0.3],
            ..Msr::default()
        };
        let msr = Msr::decode(&sent.to_bytes().unwrap()).unwrap();
        let joints = joint_state(42, 7_000_000, &msr);
        assert_eq!((joints.seq, joints.stamp_ns), (42, 7_000_000));
        // Widened from f32 exactly: 0.1f32 is not 0.1.
        assert_eq!(joints.position[0], f64::from(0.1f32));
        assert_eq!(joints.position[3], f64::from(1.4f32));
        assert_eq!(joints.position[6], f64::from(-2.7f32));
        assert_eq!(
            joints.commanded_position,
            [0.125, -0.25, 0.3125, 1.375, -0.5, 0.5, -2.75]
        );
        assert_eq!(joints.torque, [1.5, -30.25, 2.0, 12.5, -0.75, 0.5, 0.125]);
        assert_eq!(joints.external_torque[3], 3.5);
        assert_eq!(joints.external_torque[6], f64::from(0.3f32));
        assert_eq!(
            joints.external_torque[..6],
            [0.25, -1.0, 0.0, 3.5, 0.0, -0.5]
        );
    }
}
