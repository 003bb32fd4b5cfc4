//! The measurement datagram the emulated KRC reports each cycle.

use nalgebra::{Isometry3, Vector3};

use fri_driver::codec::{isometry_to_frame, Header, InterfaceInfo, InterfaceState, Msr, RobotInfo};
use fri_driver::lwr::{forward_kinematics, jacobian, JointVector, Twist, N_JOINTS};
use fri_driver::protocol::Grant;

use super::{KrcEmulator, DRIVES_POWERED, DRIVE_TEMPERATURE_C};
use crate::config::TcpWrenchFrame;

impl KrcEmulator {
    pub(super) fn build_measurement(&mut self, now_s: f64) -> Msr {
        self.send_seq = self.send_seq.wrapping_add(1);
        let cycle_s = self.config.cycle_time_s() as f32;
        let fault_code = self.fault.map_or(0, |f| f.reason.code());

        let mut krl = self.krl_out;
        let commanding = self.state == InterfaceState::Command;
        Grant {
            strategy: self
                .granted
                .filter(|_| commanding)
                .map_or(0, |s| s.strategy.krl_number()),
            started: commanding,
            fault_code,
        }
        .write(&mut krl);

        let mut msr = Msr {
            header: Header {
                send_seq_count: self.send_seq,
                refl_seq_count: self.refl_seq,
            },
            krl,
            intf: InterfaceInfo {
                timestamp: now_s as f32,
                state: self.state,
                quality: self.quality,
                desired_msr_sample_time: cycle_s,
                desired_cmd_sample_time: cycle_s,
                safety_limits: 0.0,
                stat: self.stats.statistics(),
            },
            robot: RobotInfo {
                power: if self.fault.is_some() || self.drives_cut {
                    0
                } else {
                    DRIVES_POWERED
                },
                control: self.strategy.control_mode().to_wire(),
                error: fault_code,
                warning: 0,
                temperature: [DRIVE_TEMPERATURE_C; N_JOINTS],
            },
            msr_jnt_pos: to_f32(&self.q),
            cmd_jnt_pos: to_f32(&self.base),
            cmd_jnt_pos_fri_offset: to_f32(&(self.setpoint - self.base)),
            ..Msr::default()
        };
        let flange = forward_kinematics(&self.q);
        msr.set_msr_cart_frame(&flange);
        // The whole Cartesian setpoint is reported as the interpolator's frame; FRI's
        // Cartesian offset is the identity frame, since the KRL program never moves.
        msr.set_cmd_cart_frame(&forward_kinematics(&self.setpoint));
        msr.cmd_cart_pos_fri_offset = isometry_to_frame(&Isometry3::identity());

        let j = jacobian(&self.q);
        msr.set_jacobian_natural(&j);
        let wrench = Twist::from(self.wrench);
        let torques = j.transpose() * wrench;
        // Without a dynamics model the external load is the only measured torque; gravity
        // and the mass matrix are reported as zero.
        msr.est_ext_jnt_trq = to_f32(&torques);
        msr.msr_jnt_trq = msr.est_ext_jnt_trq;
        msr.set_est_ext_tcp_ft_natural(&self.reported_wrench(&flange));
        msr
    }

    fn reported_wrench(&self, flange: &Isometry3<f64>) -> [f64; 6] {
        match self.config.tcp_wrench_frame {
            TcpWrenchFrame::Base => self.wrench,
            TcpWrenchFrame::Flange => {
                let w = &self.wrench;
                let to_flange = flange.rotation.inverse();
                let f = to_flange * Vector3::new(w[0], w[1], w[2]);
                let t = to_flange * Vector3::new(w[3], w[4], w[5]);
                [f.x, f.y, f.z, t.x, t.y, t.z]
            }
        }
    }
}

fn to_f32(v: &JointVector) -> [f32; N_JOINTS] {
    std::array::from_fn(|i| v[i] as f32)
}
