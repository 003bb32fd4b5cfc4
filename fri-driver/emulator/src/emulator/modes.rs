//! The interface's rules: the start handshake, what a command may do while commanding, and
//! the fallback to monitor mode.

use nalgebra::Isometry3;

use fri_driver::codec::{Cmd, CmdFlags, InterfaceState};
use fri_driver::lwr::{forward_kinematics, JointVector, JOINT_LIMITS_RAD};
use fri_driver::protocol::{Request, Strategy};

use super::{Granted, KrcEmulator};
use crate::config::CartMirrorReference;
use crate::fallback::{Fallback, FallbackReason};
use crate::motion::{cartesian_setpoint, check_joint_command, check_limits, pose_error};

impl KrcEmulator {
    pub(super) fn monitor_cycle(&mut self, answer: Option<Cmd>, now_s: f64) {
        let Some(cmd) = answer else { return };
        let request = Request::read(&cmd.krl);
        if self.fault.is_some() {
            // A lowered start flag acknowledges the fault; the drives come back on.
            if !request.start {
                self.fault = None;
            }
            return;
        }
        // The strategy may change only here, in monitor mode.
        if let Some(s) = Strategy::from_krl_number(request.strategy) {
            self.strategy = s;
        }
        if !request.start || self.good_streak < self.config.good_cycles_to_command {
            return;
        }
        match self.check_start(&cmd, request) {
            Ok(granted) => self.enter(granted, &cmd),
            Err(reason) => self.fall_back(reason, now_s),
        }
    }

    fn check_start(&self, cmd: &Cmd, request: Request) -> Result<Granted, FallbackReason> {
        let strategy = Strategy::from_krl_number(request.strategy).ok_or(
            FallbackReason::UnsupportedStrategy {
                requested: request.strategy,
            },
        )?;
        let flags = cmd.cmd_flags;
        let allowed = match strategy {
            Strategy::JointPosition => CmdFlags::JOINT_POSITION,
            Strategy::CartesianImpedance => CmdFlags::CARTESIAN_IMPEDANCE | CmdFlags::JNTPOS,
        };
        if !(flags.contains(strategy.required_flag()) && allowed.contains(flags)) {
            return Err(FallbackReason::UnsuitableCmdFlags { strategy, flags });
        }
        if strategy == Strategy::JointPosition || flags.contains(CmdFlags::JNTPOS) {
            self.check_joint_mirror(cmd)?;
        }
        if strategy == Strategy::CartesianImpedance {
            self.check_frame_mirror(cmd)?;
        }
        Ok(Granted { strategy, flags })
    }

    fn check_joint_mirror(&self, cmd: &Cmd) -> Result<(), FallbackReason> {
        let tolerance = self.config.joint_mirror_tolerance_rad;
        for (i, (&commanded, &setpoint)) in cmd.jnt_pos.iter().zip(self.setpoint.iter()).enumerate()
        {
            let commanded = f64::from(commanded);
            if (commanded - setpoint).abs() > tolerance {
                return Err(FallbackReason::UnmirroredJointSetpoint {
                    joint: i + 1,
                    commanded_rad: commanded,
                    setpoint_rad: setpoint,
                });
            }
        }
        Ok(())
    }

    fn check_frame_mirror(&self, cmd: &Cmd) -> Result<(), FallbackReason> {
        let frame = cmd.cart_frame();
        let measured = forward_kinematics(&self.q);
        let commanded = forward_kinematics(&self.setpoint);
        let references = match self.config.cart_mirror_reference {
            CartMirrorReference::Measured => [Some(measured), None],
            CartMirrorReference::Commanded => [Some(commanded), None],
            CartMirrorReference::Either => [Some(measured), Some(commanded)],
        };
        // (position error m, rotation error rad) against each accepted reference.
        let errors = references.into_iter().flatten().map(|reference| {
            let e = pose_error(&reference, &frame);
            (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
        });
        let within = |&(p, r): &(f64, f64)| {
            p <= self.config.cart_mirror_tolerance_m && r <= self.config.cart_mirror_tolerance_rad
        };
        let mut closest: Option<(f64, f64)> = None;
        for error in errors {
            if within(&error) {
                return Ok(());
            }
            if closest.is_none_or(|c| error.0 < c.0) {
                closest = Some(error);
            }
        }
        let (position_error_m, rotation_error_rad) = closest.unwrap_or((f64::INFINITY, 0.0));
        Err(FallbackReason::UnmirroredCartesianFrame {
            position_error_m,
            rotation_error_rad,
        })
    }

    fn enter(&mut self, granted: Granted, cmd: &Cmd) {
        self.state = InterfaceState::Command;
        self.strategy = granted.strategy;
        self.granted = Some(granted);
        self.prev_setpoint = self.setpoint;
        self.cart_target =
            (granted.strategy == Strategy::CartesianImpedance).then(|| cmd.cart_frame());
        self.take_impedance(cmd, granted.flags);
        self.counters.command_entries += 1;
    }

    pub(super) fn command_cycle(&mut self, answer: Option<Cmd>, now_s: f64) {
        let Some(granted) = self.granted else {
            // Command mode is never entered without a grant; should that break, leave it.
            self.leave();
            return;
        };
        if !self.quality.allows_command() {
            let quality = self.quality;
            self.fall_back(FallbackReason::QualityTooLow { quality }, now_s);
            return;
        }
        if self.drives_cut {
            // The arm is on its brakes: nothing is executed, and the setpoint stays where the
            // arm stopped.
            if answer.is_some() {
                self.counters.unpowered_answers += 1;
            }
            self.setpoint = self.q;
            self.prev_setpoint = self.q;
            return;
        }
        let Some(cmd) = answer else {
            self.bridge_missed_answer(granted);
            return;
        };
        let request = Request::read(&cmd.krl);
        if !request.start {
            self.leave();
            return;
        }
        if self.power_returned {
            self.power_returned = false;
            self.record_power_on_step(&cmd, granted);
        }
        match self.next_setpoint(&cmd, request, granted) {
            Ok(next) => {
                self.prev_setpoint = self.setpoint;
                self.setpoint = next;
                self.take_impedance(&cmd, granted.flags);
            }
            Err(reason) => self.fall_back(reason, now_s),
        }
    }

    /// How far the first command after the power's return asks the arm to go.
    fn record_power_on_step(&mut self, cmd: &Cmd, granted: Granted) {
        let measured = forward_kinematics(&self.q);
        let commanded = match granted.strategy {
            Strategy::CartesianImpedance => cmd.cart_frame(),
            Strategy::JointPosition => {
                forward_kinematics(&JointVector::from(cmd.jnt_pos.map(f64::from)))
            }
        };
        let e = pose_error(&measured, &commanded);
        self.power_on_steps.push(super::PowerOnStep {
            cycle: self.cycle,
            position_m: e.fixed_rows::<3>(0).norm(),
            rotation_rad: e.fixed_rows::<3>(3).norm(),
        });
    }

    /// The next setpoint a command asks for, or why it must not be executed.
    fn next_setpoint(
        &mut self,
        cmd: &Cmd,
        request: Request,
        granted: Granted,
    ) -> Result<JointVector, FallbackReason> {
        if cmd.cmd_flags != granted.flags {
            return Err(FallbackReason::CmdFlagsChanged {
                from: granted.flags,
                to: cmd.cmd_flags,
            });
        }
        let in_use = granted.strategy.krl_number();
        if request.strategy != in_use {
            return Err(FallbackReason::StrategyChanged {
                from: in_use,
                to: request.strategy,
            });
        }
        let cycle_s = self.config.cycle_time_s();
        match granted.strategy {
            Strategy::JointPosition => {
                let target = JointVector::from(cmd.jnt_pos.map(f64::from));
                check_joint_command(&target, &self.setpoint, &self.caps, cycle_s)?;
                Ok(target)
            }
            Strategy::CartesianImpedance => {
                let target = cmd.cart_frame();
                self.cart_target = Some(target);
                self.cartesian_step(&target)
            }
        }
    }

    fn cartesian_step(&self, target: &Isometry3<f64>) -> Result<JointVector, FallbackReason> {
        let max_step = self.caps * self.config.cycle_time_s();
        let next = cartesian_setpoint(&self.setpoint, target, self.config.dls_damping, &max_step)
            .map_err(FallbackReason::InverseKinematics)?;
        check_limits(&next)?;
        Ok(next)
    }

    /// A single missed answer is bridged: joint commands continue at their last velocity,
    /// a Cartesian target is kept. Quality decides how many misses are tolerated.
    fn bridge_missed_answer(&mut self, granted: Granted) {
        let next = match granted.strategy {
            Strategy::JointPosition => {
                let extrapolated = self.setpoint * 2.0 - self.prev_setpoint;
                let limits = JointVector::from(JOINT_LIMITS_RAD);
                extrapolated.zip_map(&limits, |q, lim| q.clamp(-lim, lim))
            }
            Strategy::CartesianImpedance => match self.cart_target {
                // An unreachable target keeps the arm where it is until quality decides.
                Some(target) => self.cartesian_step(&target).unwrap_or(self.setpoint),
                None => self.setpoint,
            },
        };
        self.prev_setpoint = self.setpoint;
        self.setpoint = next;
    }

    fn take_impedance(&mut self, cmd: &Cmd, flags: CmdFlags) {
        if flags.contains(CmdFlags::CARTSTIFF) {
            self.impedance.cart_stiffness = cmd.cart_stiffness_natural();
        }
        if flags.contains(CmdFlags::CARTDAMP) {
            self.impedance.cart_damping = cmd.cart_damping_natural();
        }
    }

    /// Normal end of command mode at the remote's request: drives stay on.
    fn leave(&mut self) {
        self.state = InterfaceState::Monitor;
        self.granted = None;
        self.cart_target = None;
        self.prev_setpoint = self.setpoint;
        self.impedance = self.config.impedance;
    }

    /// Fault: back to monitor mode, drives stopped where the arm is.
    fn fall_back(&mut self, reason: FallbackReason, now_s: f64) {
        let fallback = Fallback {
            reason,
            cycle: self.cycle,
            time_s: now_s,
        };
        self.leave();
        self.setpoint = self.q;
        self.prev_setpoint = self.q;
        self.fault = Some(fallback);
        self.fallbacks.push(fallback);
    }
}
