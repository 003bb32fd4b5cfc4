//! The driver's command line and the validated options built from it and the task.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use runtime::gate::GateLimits;
use runtime::service::ServiceArgs;
use shared_types::robot::{load_robot_file, ProtectiveLimits};
use shared_types::schema::Limits;

use crate::codec::CmdFlags;
use crate::mounting::{parse_numbers, Mounting, MountingArgs};
use crate::protocol::{Strategy, DEFAULT_REMOTE_PORT};

use super::link::Wait;

/// How the driver commands the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Cartesian impedance control (KRL strategy 20): the driver commands the flange frame,
    /// the arm is compliant around it.
    Cartesian,
    /// Joint position control (KRL strategy 10): the driver turns the twist into joint
    /// steps with the Jacobian the KRC measures.
    Joint,
}

impl Mode {
    /// The KRL strategy the handshake requests.
    pub fn strategy(self) -> Strategy {
        match self {
            Mode::Cartesian => Strategy::CartesianImpedance,
            Mode::Joint => Strategy::JointPosition,
        }
    }

    /// The `cmdFlags` sent in every command, in monitor and command mode alike: the KRC
    /// refuses a change of flags while commanding, so they never change.
    pub fn flags(self) -> CmdFlags {
        match self {
            Mode::Cartesian => CmdFlags::CARTESIAN_IMPEDANCE,
            Mode::Joint => CmdFlags::JOINT_POSITION,
        }
    }

    /// Name for log lines.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Cartesian => "Cartesian impedance",
            Mode::Joint => "joint position",
        }
    }
}

/// Where the published torque about the tool z axis comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TauZSource {
    /// The KRC's estimated Cartesian wrench (`estExtTcpFT`).
    Tcp,
    /// The last joint's estimated external torque (`estExtJntTrq[6]`), as in the paper: the
    /// KRC's Cartesian torque estimate is unreliable for forces far from the flange, the
    /// torque about the last axis is measured directly.
    Joint7,
}

/// The frame in which the KRC reports `estExtTcpFT` (not settled by the public sources).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum KrcWrenchFrame {
    /// Flange coordinates (the KRL program selects no tool, so the KRC's TCP is the flange).
    Flange,
    /// Robot base coordinates.
    Base,
}

/// Which reported frame the driver mirrors in `cartPos` while not commanding (public drivers
/// disagree).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CartMirror {
    /// `msrCartPos`, the measured frame.
    Msr,
    /// `cmdCartPos`, the interpolator's frame.
    Cmd,
}

/// Six comma-separated numbers: x, y, z, then about x, y, z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Six(pub [f64; 6]);

impl std::str::FromStr for Six {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_numbers::<6>(s).map(Six)
    }
}

impl std::fmt::Display for Six {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self.0.iter().map(f64::to_string).collect();
        f.write_str(&parts.join(","))
    }
}

// The defaults and ceilings are the robot file's, defined once with it.
pub use shared_types::robot::{
    DEFAULT_CART_DAMPING, DEFAULT_CART_STIFFNESS, MAX_CART_STIFFNESS_ANGULAR,
    MAX_CART_STIFFNESS_LINEAR,
};

/// Command line of the driver process.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "fri-driver",
    about = "FRI 1.x driver of the KUKA LWR 4+: the push stack's plant on the real robot"
)]
pub struct DriverArgs {
    /// The options every service takes (instance, task, clock, CPU, priority).
    #[command(flatten)]
    pub service: ServiceArgs,
    /// UDP port the KRC sends its measurements to.
    #[arg(long, default_value_t = DEFAULT_REMOTE_PORT)]
    pub port: u16,
    /// Address of the robot controller (KRC): only its datagrams are read and answered;
    /// those of any other host are counted and dropped.
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    pub krc: IpAddr,
    /// Local address to bind (default: the one this computer reaches the KRC from, as the
    /// routing table picks it).
    #[arg(long)]
    pub bind: Option<IpAddr>,
    /// Control strategy.
    #[arg(long, value_enum, default_value_t = Mode::Cartesian)]
    pub mode: Mode,
    /// Source of the published torque about the tool z axis.
    #[arg(long, value_enum, default_value_t = TauZSource::Joint7)]
    pub tau_z_source: TauZSource,
    /// Frame of the KRC's `estExtTcpFT`.
    #[arg(long, value_enum, default_value_t = KrcWrenchFrame::Flange)]
    pub krc_wrench_frame: KrcWrenchFrame,
    /// Frame mirrored in `cartPos` before commanding.
    #[arg(long, value_enum, default_value_t = CartMirror::Msr)]
    pub cart_mirror: CartMirror,
    /// Base and tool placement.
    #[command(flatten)]
    pub mounting: MountingArgs,
    /// Cartesian stiffness: X,Y,Z in N/m, then A,B,C about x, y, z in N·m/rad.
    #[arg(long, default_value_t = Six(DEFAULT_CART_STIFFNESS))]
    pub cart_stiffness: Six,
    /// Cartesian damping, normalised (0..=1), same order.
    #[arg(long, default_value_t = Six(DEFAULT_CART_DAMPING))]
    pub cart_damping: Six,
    /// Acceleration limit on the commanded TCP motion, m/s².
    #[arg(long, default_value_t = MotionLimits::DEFAULT.max_linear_accel)]
    pub max_linear_accel: f64,
    /// Angular acceleration limit on the commanded TCP motion, rad/s².
    #[arg(long, default_value_t = MotionLimits::DEFAULT.max_angular_accel)]
    pub max_angular_accel: f64,
    /// Joint mode: fraction of the published joint speed caps the driver stays within.
    #[arg(long, default_value_t = MotionLimits::DEFAULT.joint_speed_scale)]
    pub joint_speed_scale: f64,
    /// Joint mode: distance kept from the joint position limits, degrees.
    #[arg(long, default_value_t = MotionLimits::DEFAULT.joint_limit_margin_rad.to_degrees())]
    pub joint_limit_margin_deg: f64,
    /// Joint mode: damping of the least-squares inverse kinematics.
    #[arg(long, default_value_t = MotionLimits::DEFAULT.dls_damping)]
    pub dls_damping: f64,
    /// Joint mode: gain of the correction toward the desired pose, 1/s (0: none).
    #[arg(long, default_value_t = MotionLimits::DEFAULT.pose_gain)]
    pub pose_gain: f64,
    /// How long to wait for the first measurement, s.
    #[arg(long, default_value_t = Timeouts::DEFAULT.first_measurement.as_secs_f64())]
    pub first_msr_timeout_s: f64,
    /// How long the KRC may take to grant command mode, s.
    #[arg(long, default_value_t = Timeouts::DEFAULT.command.as_secs_f64())]
    pub command_timeout_s: f64,
    /// On a stop request, how long to wait for the KRC to return to monitor mode, s.
    #[arg(long, default_value_t = Timeouts::DEFAULT.stop.as_secs_f64())]
    pub stop_timeout_s: f64,
    /// How to wait for measurements: `block` in the kernel, or `spin` on a dedicated core
    /// (with --cpu) for the lowest latency.
    #[arg(long, value_enum, default_value_t = Wait::Block)]
    pub wait: Wait,
    /// Longest silence of the KRC once measurements flow, ms.
    #[arg(long, default_value_t = Timeouts::DEFAULT.link.as_secs_f64() * 1e3)]
    pub link_timeout_ms: f64,
    /// The robot file whose protective limits the driver enforces (default: the defaults of
    /// a robot file). Its other settings reach the driver as the options above.
    #[arg(long)]
    pub robot: Option<std::path::PathBuf>,
    /// Write every cycle's timestamps here at the exit (for `supervisor bench`): when each
    /// measurement came, was answered and published, and when the controller's command for
    /// it was read. Kept in memory meanwhile, nothing written per cycle.
    #[arg(long)]
    pub timing: Option<std::path::PathBuf>,
    /// Cycles the `--timing` log holds (later ones are not recorded).
    #[arg(long, default_value_t = 120_000, requires = "timing")]
    pub timing_cycles: usize,
}

impl DriverArgs {
    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        runtime::service::CommandLine::default()
            .with(self.service.to_args())
            .value("port", self.port)
            .value("krc", self.krc)
            .option("bind", self.bind)
            .choice("mode", self.mode)
            .choice("tau-z-source", self.tau_z_source)
            .choice("krc-wrench-frame", self.krc_wrench_frame)
            .choice("cart-mirror", self.cart_mirror)
            .with(self.mounting.to_args())
            .value("cart-stiffness", self.cart_stiffness)
            .value("cart-damping", self.cart_damping)
            .value("max-linear-accel", self.max_linear_accel)
            .value("max-angular-accel", self.max_angular_accel)
            .value("joint-speed-scale", self.joint_speed_scale)
            .value("joint-limit-margin-deg", self.joint_limit_margin_deg)
            .value("dls-damping", self.dls_damping)
            .value("pose-gain", self.pose_gain)
            .value("first-msr-timeout-s", self.first_msr_timeout_s)
            .value("command-timeout-s", self.command_timeout_s)
            .value("stop-timeout-s", self.stop_timeout_s)
            .choice("wait", self.wait)
            .value("link-timeout-ms", self.link_timeout_ms)
            .option("robot", self.robot.as_ref().map(|p| p.display()))
            .option("timing", self.timing.as_ref().map(|p| p.display()))
            .option(
                "timing-cycles",
                self.timing.as_ref().map(|_| self.timing_cycles),
            )
            .into_args()
    }
}

/// Limits on the commanded motion beyond the task's velocity limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// m/s².
    pub max_linear_accel: f64,
    /// rad/s².
    pub max_angular_accel: f64,
    /// Fraction of the published joint speed caps (joint mode), (0, 1].
    pub joint_speed_scale: f64,
    /// Distance kept from the joint position limits (joint mode), rad.
    pub joint_limit_margin_rad: f64,
    /// Damping of the least-squares inverse kinematics (joint mode).
    pub dls_damping: f64,
    /// Gain of the correction toward the desired pose (joint mode), 1/s.
    pub pose_gain: f64,
}

impl MotionLimits {
    /// The defaults: reach the task's top speeds (0.1 m/s, 0.5 rad/s) within 10 ms; stay at
    /// half the joint speed caps and 2° inside the position limits, where the KRC's own
    /// checks trip.
    ///
    /// The acceleration limits guard against jumps, not against the controller's normal
    /// steps: its alignment law switches 5 cm/s on and off from one state to the next, and a
    /// slower ramp changes what that law does. With 1 m/s² the default push through the
    /// emulator ended 21 mm from its goal (alignment kept overshooting the deadband) against
    /// 2 to 4 mm with 10 m/s².
    pub const DEFAULT: MotionLimits = MotionLimits {
        max_linear_accel: 10.0,
        max_angular_accel: 50.0,
        joint_speed_scale: 0.5,
        joint_limit_margin_rad: shared_types::robot::DEFAULT_JOINT_LIMIT_MARGIN_DEG
            * std::f64::consts::PI
            / 180.0,
        dls_damping: 0.05,
        pose_gain: 5.0,
    };

    fn validate(&self) -> Result<()> {
        positive("--max-linear-accel", self.max_linear_accel)?;
        positive("--max-angular-accel", self.max_angular_accel)?;
        if !(self.joint_speed_scale > 0.0 && self.joint_speed_scale <= 1.0) {
            bail!(
                "--joint-speed-scale {} is out of range: must be in (0, 1]",
                self.joint_speed_scale
            );
        }
        if !(self.joint_limit_margin_rad >= 0.0 && self.joint_limit_margin_rad < 0.5) {
            bail!(
                "--joint-limit-margin-deg {:.2} is out of range: must be in [0, 28.6)",
                self.joint_limit_margin_rad.to_degrees()
            );
        }
        positive("--dls-damping", self.dls_damping)?;
        if !(self.pose_gain >= 0.0 && self.pose_gain <= 100.0) {
            bail!(
                "--pose-gain {} is out of range: must be in [0, 100] per second",
                self.pose_gain
            );
        }
        Ok(())
    }
}

/// Every wait of the driver is bounded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeouts {
    /// For the first measurement.
    pub first_measurement: Duration,
    /// For the grant of command mode.
    pub command: Duration,
    /// For the return to monitor mode after a stop request.
    pub stop: Duration,
    /// Longest silence once measurements flow.
    pub link: Duration,
}

impl Timeouts {
    /// The defaults.
    pub const DEFAULT: Timeouts = Timeouts {
        first_measurement: Duration::from_secs(10),
        command: Duration::from_secs(10),
        stop: Duration::from_secs(2),
        link: Duration::from_millis(500),
    };
}

/// Cartesian impedance commanded in Cartesian mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartImpedance {
    /// Natural order x y z (N/m), Rx Ry Rz (N·m/rad).
    pub stiffness: [f64; 6],
    /// Normalised, natural order.
    pub damping: [f64; 6],
}

impl Default for CartImpedance {
    fn default() -> Self {
        CartImpedance {
            stiffness: DEFAULT_CART_STIFFNESS,
            damping: DEFAULT_CART_DAMPING,
        }
    }
}

impl CartImpedance {
    fn validate(&self) -> Result<()> {
        for (i, &k) in self.stiffness.iter().enumerate() {
            let max = if i < 3 {
                MAX_CART_STIFFNESS_LINEAR
            } else {
                MAX_CART_STIFFNESS_ANGULAR
            };
            if !(0.0..=max).contains(&k) {
                bail!(
                    "--cart-stiffness component {} is {k}: must be in [0, {max}]",
                    i + 1
                );
            }
        }
        for (i, &d) in self.damping.iter().enumerate() {
            if !(0.0..=1.0).contains(&d) {
                bail!(
                    "--cart-damping component {} is {d}: must be in [0, 1]",
                    i + 1
                );
            }
        }
        Ok(())
    }
}

/// Everything the driver runs with, validated.
#[derive(Debug, Clone)]
pub struct DriverOptions {
    /// Instance name (topic prefix).
    pub instance: String,
    /// Local UDP address.
    pub bind: SocketAddr,
    /// The robot controller: the only host listened to.
    pub krc: IpAddr,
    /// Control strategy.
    pub mode: Mode,
    /// Source of the published tau_z.
    pub tau_z_source: TauZSource,
    /// Frame of `estExtTcpFT`.
    pub krc_wrench_frame: KrcWrenchFrame,
    /// Frame mirrored before commanding.
    pub cart_mirror: CartMirror,
    /// Base in the world, tool on the flange.
    pub mounting: Mounting,
    /// Cartesian mode impedance.
    pub impedance: CartImpedance,
    /// Limits on the commanded motion.
    pub motion: MotionLimits,
    /// The plant gate's limits (from the task).
    pub gate: GateLimits,
    /// Bounded waits.
    pub timeouts: Timeouts,
    /// How to wait for measurements.
    pub wait: Wait,
    /// The limits that protect the arm, from the robot file.
    pub protective: ProtectiveLimits,
    /// Where to write the per-cycle timestamps at the exit, and how many cycles to keep.
    pub timing: Option<(std::path::PathBuf, usize)>,
}

fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        bail!("{name} {v} is out of range: must be finite and > 0")
    }
}

fn seconds(name: &str, s: f64) -> Result<Duration> {
    positive(name, s)?;
    Duration::try_from_secs_f64(s).map_err(|e| anyhow::anyhow!("{name} {s}: {e}"))
}

/// The gate limits a task asks for.
pub fn gate_limits(limits: &Limits) -> GateLimits {
    GateLimits {
        stale_cycles: u64::from(limits.stale_command_cycles),
        max_linear: limits.max_linear_speed,
        max_angular: limits.max_angular_speed,
    }
}

/// The local address this computer reaches `krc` from, as the routing table picks it: that of
/// a UDP socket connected to it (connecting a UDP socket sends nothing).
pub fn local_address_toward(krc: IpAddr) -> Result<IpAddr> {
    let any: SocketAddr = match krc {
        IpAddr::V4(_) => (Ipv4Addr::UNSPECIFIED, 0).into(),
        IpAddr::V6(_) => (std::net::Ipv6Addr::UNSPECIFIED, 0).into(),
    };
    let no_route = || {
        format!(
            "no route to the KRC at {krc}: is the robot's network interface up, with an \
             address on the KRC's subnet? (or give --bind)"
        )
    };
    let probe = std::net::UdpSocket::bind(any).with_context(no_route)?;
    probe
        .connect((krc, DEFAULT_REMOTE_PORT))
        .with_context(no_route)?;
    Ok(probe.local_addr().with_context(no_route)?.ip())
}

impl DriverOptions {
    /// Defaults for an instance, a local address and a task's limits.
    pub fn new(instance: &str, bind: SocketAddr, limits: &Limits) -> Self {
        DriverOptions {
            instance: instance.to_string(),
            bind,
            // A driver bound to one address hears a KRC there (the emulator on loopback); one
            // bound to every interface needs to be told, and hears loopback until then.
            krc: if bind.ip().is_unspecified() {
                IpAddr::V4(Ipv4Addr::LOCALHOST)
            } else {
                bind.ip()
            },
            mode: Mode::Cartesian,
            tau_z_source: TauZSource::Joint7,
            krc_wrench_frame: KrcWrenchFrame::Flange,
            cart_mirror: CartMirror::Msr,
            mounting: Mounting::default(),
            impedance: CartImpedance::default(),
            motion: MotionLimits::DEFAULT,
            gate: gate_limits(limits),
            timeouts: Timeouts::DEFAULT,
            wait: Wait::Block,
            protective: ProtectiveLimits::default(),
            timing: None,
        }
    }

    /// The options of a command line, with the task's limits.
    pub fn from_args(args: &DriverArgs, limits: &Limits) -> Result<Self> {
        let mounting = args.mounting.mounting().map_err(anyhow::Error::msg)?;
        let bind = match args.bind {
            Some(bind) => bind,
            None => local_address_toward(args.krc)?,
        };
        let options = DriverOptions {
            mode: args.mode,
            tau_z_source: args.tau_z_source,
            krc_wrench_frame: args.krc_wrench_frame,
            cart_mirror: args.cart_mirror,
            mounting,
            impedance: CartImpedance {
                stiffness: args.cart_stiffness.0,
                damping: args.cart_damping.0,
            },
            motion: MotionLimits {
                max_linear_accel: args.max_linear_accel,
                max_angular_accel: args.max_angular_accel,
                joint_speed_scale: args.joint_speed_scale,
                joint_limit_margin_rad: args.joint_limit_margin_deg.to_radians(),
                dls_damping: args.dls_damping,
                pose_gain: args.pose_gain,
            },
            timeouts: Timeouts {
                first_measurement: seconds("--first-msr-timeout-s", args.first_msr_timeout_s)?,
                command: seconds("--command-timeout-s", args.command_timeout_s)?,
                stop: seconds("--stop-timeout-s", args.stop_timeout_s)?,
                link: seconds("--link-timeout-ms", args.link_timeout_ms * 1e-3)?,
            },
            wait: args.wait,
            krc: args.krc,
            protective: match &args.robot {
                Some(path) => load_robot_file(path)?.protective,
                None => ProtectiveLimits::default(),
            },
            timing: args.timing.clone().map(|path| (path, args.timing_cycles)),
            ..DriverOptions::new(
                &args.service.instance,
                SocketAddr::new(bind, args.port),
                limits,
            )
        };
        options.validate()?;
        Ok(options)
    }

    /// Checks the options that do not come from validated sources.
    pub fn validate(&self) -> Result<()> {
        self.impedance.validate()?;
        self.motion.validate()?;
        if self.gate.stale_cycles == 0 {
            bail!("the task's limits.stale_command_cycles must be at least 1");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn the_local_address_toward_a_krc_is_the_routed_one() {
        let loopback = IpAddr::V4(Ipv4Addr::LOCALHOST);
        assert_eq!(local_address_toward(loopback).unwrap(), loopback);
    }

    #[test]
    fn driver_arguments_survive_their_command_line() {
        let own = [
            "--port=50001",
            "--krc=192.168.0.20",
            "--bind=192.168.0.7",
            "--mode=joint",
            "--tau-z-source=tcp",
            "--krc-wrench-frame=base",
            "--cart-mirror=cmd",
            "--base-position=-0.45,0.1,0.02",
            "--base-yaw-deg=-12.5",
            "--tool-offset=0,0.01,0.1",
            "--tool-rpy-deg=180,0,-90",
            "--cart-stiffness=1000,1500,2500,100,150,250",
            "--cart-damping=0.5,0.6,0.7,0.8,0.9,1",
            "--max-linear-accel=0.75",
            "--max-angular-accel=1.25",
            "--joint-speed-scale=0.3",
            "--joint-limit-margin-deg=4.5",
            "--dls-damping=0.02",
            "--pose-gain=1.5",
            "--first-msr-timeout-s=7",
            "--command-timeout-s=0.1",
            "--stop-timeout-s=2.5",
            "--wait=spin",
            "--link-timeout-ms=33.3",
            "--robot=/tmp/robot.toml",
            "--timing=/tmp/fri-timing.csv",
            "--timing-cycles=5000",
        ];
        let line = ["fri-driver"]
            .into_iter()
            .chain(runtime::service::EVERY_SERVICE_FLAG);
        let every_flag = DriverArgs::parse_from(line.chain(own));
        runtime::service::check_round_trip(&[every_flag], DriverArgs::to_args).unwrap();
    }
}
