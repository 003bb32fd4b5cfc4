//! The command of one cycle: a mirror of the KRC's setpoint while the KRC does not execute
//! commands, the admitted twist integrated into the commanded frame (Cartesian mode) or joint
//! positions (joint mode) while it does.

use nalgebra::{Isometry3, Vector3};
use runtime::gate::{Admitted, CommandGate};
use runtime::plant::{idle, GateReports};
use runtime::protect::{clamp_to_box, Protection};
use shared_types::robot::ProtectiveLimits;
use shared_types::TwistCommand;

use crate::codec::{Cmd, Msr};
use crate::lwr::JointVector;
use crate::mounting::Mounting;

use super::config::{CartImpedance, CartMirror, Mode, MotionLimits};
use super::handshake::Handshake;
use super::motion::{
    admitted_in_base, flange_twist, integrate, joint_speed_caps, joint_step, pose_correction,
    within_limits, TcpTwist, TwistLimiter,
};
use super::report::Measured;

/// Shortest and longest cycle the driver accepts from `desiredCmdSampleTime`, s (`friOpen`
/// accepts 1 to 100 ms).
const CYCLE_RANGE_S: std::ops::RangeInclusive<f64> = 0.0009..=0.101;

/// The cycle time a measurement announces, if it is plausible.
pub fn cycle_time(msr: &Msr) -> Option<f64> {
    let dt = f64::from(msr.intf.desired_cmd_sample_time);
    CYCLE_RANGE_S.contains(&dt).then_some(dt)
}

/// Builds the command of each cycle and keeps what is commanded between cycles.
#[derive(Debug, Clone)]
pub struct Commander {
    mode: Mode,
    mounting: Mounting,
    impedance: CartImpedance,
    motion: MotionLimits,
    cart_mirror: CartMirror,
    limiter: TwistLimiter,
    /// The commanded (Cartesian mode) or desired (joint mode) TCP in the base frame.
    tcp_command: Option<Isometry3<f64>>,
    /// Joint mode: the commanded joint positions.
    joint_command: Option<JointVector>,
    reports: GateReports,
    /// The protective limits, applied after the gate.
    protection: Protection,
    reported_joint_step: bool,
    reported_cycle_time: bool,
    /// The drives' power in the last measurement.
    powered: bool,
}

impl Commander {
    /// A commander at rest.
    pub fn new(
        mode: Mode,
        mounting: Mounting,
        impedance: CartImpedance,
        motion: MotionLimits,
        cart_mirror: CartMirror,
        protective: ProtectiveLimits,
    ) -> Self {
        Commander {
            mode,
            mounting,
            impedance,
            motion,
            cart_mirror,
            limiter: TwistLimiter::new(),
            tcp_command: None,
            joint_command: None,
            reports: GateReports::default(),
            protection: Protection::new(protective),
            reported_joint_step: false,
            reported_cycle_time: false,
            powered: true,
        }
    }

    /// The TCP twist commanded in the last cycle, base frame.
    pub fn twist(&self) -> TcpTwist {
        self.limiter.current()
    }

    /// The protective limits and what they did.
    pub fn protection(&self) -> &Protection {
        &self.protection
    }

    /// The same, to check a measured wrench against.
    pub fn protection_mut(&mut self) -> &mut Protection {
        &mut self.protection
    }

    /// Where the TCP is commanded to be in the world, else where it is measured: what the
    /// workspace box bounds. In Cartesian impedance the commanded frame is what the arm is
    /// pulled toward, so it is what must stay inside.
    fn tcp_position_in_world(&self, measured: &Measured) -> Vector3<f64> {
        match &self.tcp_command {
            Some(tcp) => (self.mounting.base_in_world * tcp).translation.vector,
            None => measured.tcp_in_world.translation.vector,
        }
    }

    /// The commanded TCP in the base frame (while commanding).
    pub fn tcp_command(&self) -> Option<Isometry3<f64>> {
        self.tcp_command
    }

    /// The mirror of the KRC's setpoint: what to send while not commanding, and where
    /// commanding starts from.
    fn mirror(&self, msr: &Msr, measured: &Measured) -> Cmd {
        let frame = match self.cart_mirror {
            CartMirror::Msr => measured.flange_in_base,
            CartMirror::Cmd => msr.cmd_cart_frame(),
        };
        let mut cmd = Cmd {
            cmd_flags: self.mode.flags(),
            jnt_pos: msr.joint_setpoint(),
            ..Cmd::default()
        };
        cmd.set_cart_frame(&frame);
        if self.mode == Mode::Cartesian {
            cmd.set_cart_stiffness_natural(&self.impedance.stiffness);
            cmd.set_cart_damping_natural(&self.impedance.damping);
        }
        cmd
    }

    /// The command answering `msr`, and the decision on the twist it carries.
    ///
    /// `newest` is the newest twist command from the controller; `seq` the robot state
    /// this cycle publishes, the gate's notion of time.
    pub fn next(
        &mut self,
        msr: &Msr,
        measured: &Measured,
        handshake: &Handshake,
        newest: Option<&TwistCommand>,
        seq: u64,
        gate: &mut CommandGate,
    ) -> (Cmd, Admitted) {
        let mut cmd = self.mirror(msr, measured);
        handshake.request().write(&mut cmd.krl);
        let powered = msr.robot.drives_powered();
        if handshake.commanding() && powered != self.powered {
            if powered {
                tracing::warn!("the drives are on again: commanding from the measured pose");
            } else {
                tracing::warn!("the drives are off in command mode: mirroring the setpoint");
            }
        }
        self.powered = powered;
        // As KUKA's own remote library does: the KRC executes nothing while the drives are
        // off, even in command mode, so a twist integrated meanwhile would be a jump at
        // power-on. Mirror instead, and start again from the measured pose.
        if !handshake.commanding() || !powered {
            // Nothing moves; commanding will start from the setpoint mirrored then.
            self.limiter.reset();
            self.tcp_command = None;
            self.joint_command = None;
            return (cmd, idle());
        }
        // The KRC not executing commands, or a stop pending: a hold that is no decision of
        // the gate.
        let admitted = if handshake.holding() {
            idle()
        } else {
            self.reports.admit(gate, newest, seq)
        };
        let Some(dt) = cycle_time(msr) else {
            if !self.reported_cycle_time {
                self.reported_cycle_time = true;
                tracing::error!(
                    "the KRC reports a cycle time of {} s; holding the last command",
                    msr.intf.desired_cmd_sample_time
                );
            }
            self.limiter.reset();
            self.keep_last(&mut cmd);
            return (cmd, idle());
        };
        let position = self.tcp_position_in_world(measured);
        let admitted =
            self.protection
                .admit(admitted, &position, &measured.tcp_in_world.rotation, dt);
        let target = admitted_in_base(
            &admitted,
            &measured.tcp_in_world.rotation,
            &self.mounting.base_in_world.rotation,
        );
        let mut twist = self.limiter.step(
            &target,
            self.motion.max_linear_accel,
            self.motion.max_angular_accel,
            dt,
        );
        // The acceleration limit may still carry the TCP on after the target was clamped:
        // the step itself stays inside the box too.
        let base = self.mounting.base_in_world.rotation;
        let mut linear = base * twist.linear;
        let limits = self.protection.limits();
        if clamp_to_box(
            &mut linear,
            &position,
            &limits.workspace_min,
            &limits.workspace_max,
            dt,
        ) {
            twist.linear = base.inverse() * linear;
            self.limiter.set_current(twist);
        }
        match self.mode {
            Mode::Cartesian => self.cartesian(&mut cmd, &twist, dt),
            Mode::Joint => self.joint(&mut cmd, msr, measured, &twist, dt),
        }
        (cmd, admitted)
    }

    /// Repeats the last command (the cmd holds the mirror, which is right before the first).
    fn keep_last(&self, cmd: &mut Cmd) {
        if let Some(tcp) = &self.tcp_command {
            cmd.set_cart_frame(&self.mounting.flange_from_tcp_in_base(tcp));
        }
        if let Some(q) = &self.joint_command {
            cmd.jnt_pos = std::array::from_fn(|i| q[i] as f32);
        }
    }

    fn cartesian(&mut self, cmd: &mut Cmd, twist: &TcpTwist, dt: f64) {
        let start = self.mounting.tcp_in_base(&cmd.cart_frame());
        let tcp = self.tcp_command.get_or_insert(start);
        *tcp = integrate(tcp, twist, dt);
        cmd.set_cart_frame(&self.mounting.flange_from_tcp_in_base(tcp));
    }

    /// Joint mode: the desired TCP is integrated as in Cartesian mode, and each joint step
    /// follows the twist plus a bounded correction toward the desired pose. Without the
    /// correction the joint integration drifts: the damped least squares trade a few percent
    /// of tracking for bounded steps, and the error would accumulate over a push.
    fn joint(&mut self, cmd: &mut Cmd, msr: &Msr, measured: &Measured, twist: &TcpTwist, dt: f64) {
        let start = JointVector::from(cmd.jnt_pos.map(f64::from));
        let q = *self.joint_command.get_or_insert(start);
        let tcp = self.mounting.tcp_in_base(&measured.flange_in_base);
        let desired = self.tcp_command.get_or_insert(tcp);
        *desired = integrate(desired, twist, dt);
        let correction = pose_correction(&tcp, desired, self.motion.pose_gain);
        let total = TcpTwist {
            linear: twist.linear + correction.linear,
            angular: twist.angular + correction.angular,
        };
        let flange = flange_twist(
            &total,
            &tcp.translation.vector,
            &measured.flange_in_base.translation.vector,
        );
        let protective_cap = self.protection.limits().max_joint_speed_deg_s.to_radians();
        let caps = joint_speed_caps(self.motion.joint_speed_scale).map(|c| c.min(protective_cap));
        let next = match joint_step(
            &msr.jacobian_natural(),
            &flange,
            self.motion.dls_damping,
            dt,
            &caps,
        ) {
            Ok(dq) => within_limits(&(q + dq), self.motion.joint_limit_margin_rad),
            Err(e) => {
                if !self.reported_joint_step {
                    self.reported_joint_step = true;
                    tracing::error!("no joint step for the measured Jacobian ({e}); holding");
                }
                self.limiter.reset();
                q
            }
        };
        self.joint_command = Some(next);
        cmd.jnt_pos = std::array::from_fn(|i| next[i] as f32);
    }
}
