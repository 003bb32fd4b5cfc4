//! The measurement datagram (MSR), KRC -> remote.

use nalgebra::{Isometry3, SMatrix};

use super::common::{Header, KrlData};
use super::convert::{
    frame_to_isometry, isometry_to_frame, jacobian_from_wire, jacobian_to_wire, matrix7_from_wire,
    matrix7_to_wire, natural6_to_wire, wire6_to_natural,
};
use super::error::{CodecError, DatagramKind};
use super::layout::msr as L;
use super::wire::{copy_out, Reader, Writer};

/// Size of the MSR datagram in bytes.
pub const MSR_SIZE: usize = L::SIZE;
/// `datagramId` of the MSR datagram.
pub const MSR_DATAGRAM_ID: u16 = L::DATAGRAM_ID;

const KIND: DatagramKind = DatagramKind::Msr;

/// FRI interface state. "Off" exists on the KRC but is never sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum InterfaceState {
    /// The KRC reports, but ignores commands.
    #[default]
    Monitor,
    /// The KRC executes the remote's commands.
    Command,
}

impl InterfaceState {
    /// Decodes the wire value, `None` if unknown.
    pub const fn from_wire(v: u16) -> Option<Self> {
        match v {
            1 => Some(InterfaceState::Monitor),
            2 => Some(InterfaceState::Command),
            _ => None,
        }
    }

    /// The wire value.
    pub const fn to_wire(self) -> u16 {
        match self {
            InterfaceState::Monitor => 1,
            InterfaceState::Command => 2,
        }
    }
}

/// Communication quality as judged by the KRC, ordered from worst to best.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Quality {
    /// Commanding is impossible.
    #[default]
    Unacceptable,
    /// Commanding is possible but degraded.
    Bad,
    /// Normal.
    Ok,
    /// Best.
    Perfect,
}

impl Quality {
    /// Decodes the wire value, `None` if unknown.
    pub const fn from_wire(v: u16) -> Option<Self> {
        match v {
            0 => Some(Quality::Unacceptable),
            1 => Some(Quality::Bad),
            2 => Some(Quality::Ok),
            3 => Some(Quality::Perfect),
            _ => None,
        }
    }

    /// The wire value.
    pub const fn to_wire(self) -> u16 {
        match self {
            Quality::Unacceptable => 0,
            Quality::Bad => 1,
            Quality::Ok => 2,
            Quality::Perfect => 3,
        }
    }

    /// Whether the KRC accepts commands at this quality (from `Bad` up).
    pub fn allows_command(self) -> bool {
        self >= Quality::Bad
    }
}

/// Control strategy reported in `robot.control`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControlMode {
    /// None of the FRI strategies.
    Other,
    /// Joint position control.
    JointPosition,
    /// Cartesian impedance control.
    CartesianImpedance,
    /// Joint impedance control.
    JointImpedance,
}

impl ControlMode {
    /// Decodes the wire value, `None` if unknown.
    pub const fn from_wire(v: u16) -> Option<Self> {
        match v {
            0 => Some(ControlMode::Other),
            1 => Some(ControlMode::JointPosition),
            2 => Some(ControlMode::CartesianImpedance),
            3 => Some(ControlMode::JointImpedance),
            _ => None,
        }
    }

    /// The wire value.
    pub const fn to_wire(self) -> u16 {
        match self {
            ControlMode::Other => 0,
            ControlMode::JointPosition => 1,
            ControlMode::CartesianImpedance => 2,
            ControlMode::JointImpedance => 3,
        }
    }

    /// The strategy number KRL programs use to select this mode (10, 20, 30).
    pub const fn krl_strategy(self) -> Option<i32> {
        match self {
            ControlMode::Other => None,
            ControlMode::JointPosition => Some(10),
            ControlMode::CartesianImpedance => Some(20),
            ControlMode::JointImpedance => Some(30),
        }
    }
}

/// Link statistics, averaged by the KRC over the last 100 packets.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Statistics {
    /// Fraction of packets answered.
    pub answer_rate: f32,
    /// Mean latency, s.
    pub latency: f32,
    /// Mean jitter, s.
    pub jitter: f32,
    /// Fraction of packets missed.
    pub miss_rate: f32,
    /// Missed packets since the interface opened (absolute, not averaged).
    pub miss_counter: u32,
}

/// State of the FRI link.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InterfaceInfo {
    /// KRC timestamp, s.
    pub timestamp: f32,
    /// Monitor or command mode.
    pub state: InterfaceState,
    /// Link quality.
    pub quality: Quality,
    /// Configured MSR period, s.
    pub desired_msr_sample_time: f32,
    /// Configured CMD period, s.
    pub desired_cmd_sample_time: f32,
    /// Safety limits value as reported by the KRC.
    pub safety_limits: f32,
    /// Link statistics.
    pub stat: Statistics,
}

/// State of the robot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotInfo {
    /// Drive power word; nonzero means drives are powered.
    pub power: u16,
    /// Active control strategy, raw (see [`RobotInfo::control_mode`]).
    pub control: u16,
    /// Error code, 0 if none.
    pub error: u16,
    /// Warning code, 0 if none.
    pub warning: u16,
    /// Drive temperatures per joint.
    pub temperature: [f32; 7],
}

impl RobotInfo {
    /// The control strategy, `None` for a value this codec does not know.
    pub fn control_mode(&self) -> Option<ControlMode> {
        ControlMode::from_wire(self.control)
    }

    /// Whether any drive is powered.
    pub fn drives_powered(&self) -> bool {
        self.power != 0
    }
}

/// One measurement datagram, field by field in wire units (f32, wire orders).
///
/// Arrays are indexed by joint in chain order. Frames are 3x4 row-major `[R | p]` in metres;
/// use the `*_frame` accessors for isometries and the `*_natural` accessors for the fields
/// whose wire order is reversed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Msr {
    /// Sequence counters.
    pub header: Header,
    /// KRL user data (`$FRI_TO_*`).
    pub krl: KrlData,
    /// Link state.
    pub intf: InterfaceInfo,
    /// Robot state.
    pub robot: RobotInfo,
    /// Measured joint positions, rad.
    pub msr_jnt_pos: [f32; 7],
    /// Measured flange frame.
    pub msr_cart_pos: [f32; 12],
    /// KRC interpolator's joint command before FRI's contribution, rad.
    pub cmd_jnt_pos: [f32; 7],
    /// FRI's contribution to the joint command; setpoint = `cmd_jnt_pos` + this, rad.
    pub cmd_jnt_pos_fri_offset: [f32; 7],
    /// KRC interpolator's Cartesian command frame.
    pub cmd_cart_pos: [f32; 12],
    /// FRI's contribution to the Cartesian command.
    pub cmd_cart_pos_fri_offset: [f32; 12],
    /// Measured joint torques, N·m.
    pub msr_jnt_trq: [f32; 7],
    /// Estimated external joint torques, N·m.
    pub est_ext_jnt_trq: [f32; 7],
    /// Estimated external TCP wrench in the task frame, wire order Fx Fy Fz Tz Ty Tx.
    pub est_ext_tcp_ft: [f32; 6],
    /// Jacobian, 6x7 row-major, wire row order X Y Z Rz Ry Rx.
    pub jacobian: [f32; 42],
    /// Joint-space mass matrix, 7x7 row-major.
    pub mass_matrix: [f32; 49],
    /// Gravity term per joint. Documented by KUKA as m/s², but it is the gravity torque in
    /// N·m by every known use; treat it as N·m.
    pub gravity: [f32; 7],
}

impl Default for Msr {
    // Arrays longer than 32 have no `Default`, so this cannot be derived.
    fn default() -> Self {
        Msr {
            header: Header::default(),
            krl: KrlData::default(),
            intf: InterfaceInfo::default(),
            robot: RobotInfo::default(),
            msr_jnt_pos: [0.0; 7],
            msr_cart_pos: [0.0; 12],
            cmd_jnt_pos: [0.0; 7],
            cmd_jnt_pos_fri_offset: [0.0; 7],
            cmd_cart_pos: [0.0; 12],
            cmd_cart_pos_fri_offset: [0.0; 12],
            msr_jnt_trq: [0.0; 7],
            est_ext_jnt_trq: [0.0; 7],
            est_ext_tcp_ft: [0.0; 6],
            jacobian: [0.0; 42],
            mass_matrix: [0.0; 49],
            gravity: [0.0; 7],
        }
    }
}

impl Msr {
    /// Decodes a received datagram.
    ///
    /// Rejects a wrong length, `datagramId` or `packetSize`, unknown interface state or
    /// quality values, and any non-finite float. The fill word after the KRL bools is ignored.
    pub fn decode(bytes: &[u8]) -> Result<Self, CodecError> {
        let r = Reader::<MSR_SIZE>::open(bytes, KIND, MSR_DATAGRAM_ID)?;
        let state = r.u16(L::STATE);
        let quality = r.u16(L::QUALITY);
        Ok(Msr {
            header: Header::read(&r),
            krl: KrlData::read(&r)?,
            intf: InterfaceInfo {
                timestamp: r.f32(L::TIMESTAMP)?,
                state: InterfaceState::from_wire(state).ok_or(CodecError::UnknownState(state))?,
                quality: Quality::from_wire(quality).ok_or(CodecError::UnknownQuality(quality))?,
                desired_msr_sample_time: r.f32(L::DESIRED_MSR_SAMPLE_TIME)?,
                desired_cmd_sample_time: r.f32(L::DESIRED_CMD_SAMPLE_TIME)?,
                safety_limits: r.f32(L::SAFETY_LIMITS)?,
                stat: Statistics {
                    answer_rate: r.f32(L::ANSWER_RATE)?,
                    latency: r.f32(L::LATENCY)?,
                    jitter: r.f32(L::JITTER)?,
                    miss_rate: r.f32(L::MISS_RATE)?,
                    miss_counter: r.u32(L::MISS_COUNTER),
                },
            },
            robot: RobotInfo {
                power: r.u16(L::POWER),
                control: r.u16(L::CONTROL),
                error: r.u16(L::ERROR),
                warning: r.u16(L::WARNING),
                temperature: r.f32s(L::TEMPERATURE)?,
            },
            msr_jnt_pos: r.f32s(L::MSR_JNT_POS)?,
            msr_cart_pos: r.f32s(L::MSR_CART_POS)?,
            cmd_jnt_pos: r.f32s(L::CMD_JNT_POS)?,
            cmd_jnt_pos_fri_offset: r.f32s(L::CMD_JNT_POS_FRI_OFFSET)?,
            cmd_cart_pos: r.f32s(L::CMD_CART_POS)?,
            cmd_cart_pos_fri_offset: r.f32s(L::CMD_CART_POS_FRI_OFFSET)?,
            msr_jnt_trq: r.f32s(L::MSR_JNT_TRQ)?,
            est_ext_jnt_trq: r.f32s(L::EST_EXT_JNT_TRQ)?,
            est_ext_tcp_ft: r.f32s(L::EST_EXT_TCP_FT)?,
            jacobian: r.f32s(L::JACOBIAN)?,
            mass_matrix: r.f32s(L::MASS_MATRIX)?,
            gravity: r.f32s(L::GRAVITY)?,
        })
    }

    /// Encodes into a datagram-sized buffer. On error the buffer is left untouched.
    pub fn encode(&self, out: &mut [u8; MSR_SIZE]) -> Result<(), CodecError> {
        *out = self.to_bytes()?;
        Ok(())
    }

    /// Encodes into the start of `out`, returning the number of bytes written.
    /// On error `out` is left untouched.
    pub fn encode_to_slice(&self, out: &mut [u8]) -> Result<usize, CodecError> {
        copy_out(KIND, &self.to_bytes()?, out)
    }

    /// Encodes into a new datagram array (on the stack).
    ///
    /// Rejects any non-finite float.
    pub fn to_bytes(&self) -> Result<[u8; MSR_SIZE], CodecError> {
        let mut w = Writer::<MSR_SIZE>::new(KIND, MSR_DATAGRAM_ID);
        self.header.write(&mut w);
        self.krl.write(&mut w)?;
        let intf = &self.intf;
        w.f32(L::TIMESTAMP, intf.timestamp)?;
        w.u16(L::STATE, intf.state.to_wire());
        w.u16(L::QUALITY, intf.quality.to_wire());
        w.f32(L::DESIRED_MSR_SAMPLE_TIME, intf.desired_msr_sample_time)?;
        w.f32(L::DESIRED_CMD_SAMPLE_TIME, intf.desired_cmd_sample_time)?;
        w.f32(L::SAFETY_LIMITS, intf.safety_limits)?;
        w.f32(L::ANSWER_RATE, intf.stat.answer_rate)?;
        w.f32(L::LATENCY, intf.stat.latency)?;
        w.f32(L::JITTER, intf.stat.jitter)?;
        w.f32(L::MISS_RATE, intf.stat.miss_rate)?;
        w.u32(L::MISS_COUNTER, intf.stat.miss_counter);
        let robot = &self.robot;
        w.u16(L::POWER, robot.power);
        w.u16(L::CONTROL, robot.control);
        w.u16(L::ERROR, robot.error);
        w.u16(L::WARNING, robot.warning);
        w.f32s(L::TEMPERATURE, &robot.temperature)?;
        w.f32s(L::MSR_JNT_POS, &self.msr_jnt_pos)?;
        w.f32s(L::MSR_CART_POS, &self.msr_cart_pos)?;
        w.f32s(L::CMD_JNT_POS, &self.cmd_jnt_pos)?;
        w.f32s(L::CMD_JNT_POS_FRI_OFFSET, &self.cmd_jnt_pos_fri_offset)?;
        w.f32s(L::CMD_CART_POS, &self.cmd_cart_pos)?;
        w.f32s(L::CMD_CART_POS_FRI_OFFSET, &self.cmd_cart_pos_fri_offset)?;
        w.f32s(L::MSR_JNT_TRQ, &self.msr_jnt_trq)?;
        w.f32s(L::EST_EXT_JNT_TRQ, &self.est_ext_jnt_trq)?;
        w.f32s(L::EST_EXT_TCP_FT, &self.est_ext_tcp_ft)?;
        w.f32s(L::JACOBIAN, &self.jacobian)?;
        w.f32s(L::MASS_MATRIX, &self.mass_matrix)?;
        w.f32s(L::GRAVITY, &self.gravity)?;
        Ok(w.finish())
    }

    /// The joint setpoint the KRC currently applies: `cmd_jnt_pos + cmd_jnt_pos_fri_offset`.
    ///
    /// A remote that is not commanding must echo this as its `jntPos`, or the KRC raises an
    /// interpolation error when command mode starts.
    pub fn joint_setpoint(&self) -> [f32; 7] {
        std::array::from_fn(|i| self.cmd_jnt_pos[i] + self.cmd_jnt_pos_fri_offset[i])
    }

    /// Estimated external TCP wrench in natural order `[Fx, Fy, Fz, Tx, Ty, Tz]`.
    pub fn est_ext_tcp_ft_natural(&self) -> [f64; 6] {
        wire6_to_natural(&self.est_ext_tcp_ft)
    }

    /// Sets the estimated external TCP wrench from natural order `[Fx, Fy, Fz, Tx, Ty, Tz]`.
    pub fn set_est_ext_tcp_ft_natural(&mut self, wrench: &[f64; 6]) {
        self.est_ext_tcp_ft = natural6_to_wire(wrench);
    }

    /// Jacobian with rows X Y Z Rx Ry Rz.
    pub fn jacobian_natural(&self) -> SMatrix<f64, 6, 7> {
        jacobian_from_wire(&self.jacobian)
    }

    /// Sets the Jacobian from a matrix with rows X Y Z Rx Ry Rz.
    pub fn set_jacobian_natural(&mut self, jacobian: &SMatrix<f64, 6, 7>) {
        self.jacobian = jacobian_to_wire(jacobian);
    }

    /// Joint-space mass matrix.
    pub fn mass_matrix_natural(&self) -> SMatrix<f64, 7, 7> {
        matrix7_from_wire(&self.mass_matrix)
    }

    /// Sets the joint-space mass matrix.
    pub fn set_mass_matrix_natural(&mut self, m: &SMatrix<f64, 7, 7>) {
        self.mass_matrix = matrix7_to_wire(m);
    }

    /// Measured flange frame.
    pub fn msr_cart_frame(&self) -> Isometry3<f64> {
        frame_to_isometry(&self.msr_cart_pos)
    }

    /// Sets the measured flange frame.
    pub fn set_msr_cart_frame(&mut self, frame: &Isometry3<f64>) {
        self.msr_cart_pos = isometry_to_frame(frame);
    }

    /// KRC interpolator's Cartesian command frame.
    pub fn cmd_cart_frame(&self) -> Isometry3<f64> {
        frame_to_isometry(&self.cmd_cart_pos)
    }

    /// Sets the KRC interpolator's Cartesian command frame.
    pub fn set_cmd_cart_frame(&mut self, frame: &Isometry3<f64>) {
        self.cmd_cart_pos = isometry_to_frame(frame);
    }
}
