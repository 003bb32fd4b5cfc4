//! The command datagram (CMD), remote -> KRC.

use std::ops::{BitAnd, BitOr, BitOrAssign};

use nalgebra::Isometry3;

use super::common::{Header, KrlData};
use super::convert::{frame_to_isometry, isometry_to_frame, natural6_to_wire, wire6_to_natural};
use super::error::{CodecError, DatagramKind};
use super::layout::cmd as L;
use super::msr::ControlMode;
use super::wire::{copy_out, Reader, Writer};

/// Size of the CMD datagram in bytes.
pub const CMD_SIZE: usize = L::SIZE;
/// `datagramId` of the CMD datagram.
pub const CMD_DATAGRAM_ID: u16 = L::DATAGRAM_ID;

const KIND: DatagramKind = DatagramKind::Cmd;

/// The `cmdFlags` word: which command fields the KRC should use.
///
/// The flags may only change while the interface is in monitor mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct CmdFlags(pub u32);

impl CmdFlags {
    /// No field in use.
    pub const NONE: CmdFlags = CmdFlags(0);
    /// `jntPos`.
    pub const JNTPOS: CmdFlags = CmdFlags(0x0001);
    /// Joint velocity; defined by the protocol but not supported by the KRC.
    pub const JNTVEL: CmdFlags = CmdFlags(0x0002);
    /// `addJntTrq`.
    pub const JNTTRQ: CmdFlags = CmdFlags(0x0004);
    /// `jntStiffness`.
    pub const JNTSTIFF: CmdFlags = CmdFlags(0x0010);
    /// `jntDamping`.
    pub const JNTDAMP: CmdFlags = CmdFlags(0x0020);
    /// `cartPos`.
    pub const CARTPOS: CmdFlags = CmdFlags(0x0100);
    /// Cartesian velocity; defined by the protocol but not supported by the KRC.
    pub const CARTVEL: CmdFlags = CmdFlags(0x0200);
    /// `addTcpFT`.
    pub const TCPFT: CmdFlags = CmdFlags(0x0400);
    /// `cartStiffness`.
    pub const CARTSTIFF: CmdFlags = CmdFlags(0x1000);
    /// `cartDamping`.
    pub const CARTDAMP: CmdFlags = CmdFlags(0x2000);

    /// Every flag the KRC accepts.
    pub const SUPPORTED: CmdFlags = CmdFlags(
        Self::JNTPOS.0
            | Self::JNTTRQ.0
            | Self::JNTSTIFF.0
            | Self::JNTDAMP.0
            | Self::CARTPOS.0
            | Self::TCPFT.0
            | Self::CARTSTIFF.0
            | Self::CARTDAMP.0,
    );

    /// Flags for joint position control.
    pub const JOINT_POSITION: CmdFlags = Self::JNTPOS;
    /// Flags for joint impedance control.
    pub const JOINT_IMPEDANCE: CmdFlags =
        CmdFlags(Self::JNTPOS.0 | Self::JNTTRQ.0 | Self::JNTSTIFF.0 | Self::JNTDAMP.0);
    /// Flags for Cartesian impedance control (add [`CmdFlags::JNTPOS`] to command the null
    /// space as well).
    pub const CARTESIAN_IMPEDANCE: CmdFlags =
        CmdFlags(Self::CARTPOS.0 | Self::TCPFT.0 | Self::CARTSTIFF.0 | Self::CARTDAMP.0);

    /// The flag set a control strategy needs, `None` for [`ControlMode::Other`].
    pub const fn for_mode(mode: ControlMode) -> Option<CmdFlags> {
        match mode {
            ControlMode::Other => None,
            ControlMode::JointPosition => Some(Self::JOINT_POSITION),
            ControlMode::CartesianImpedance => Some(Self::CARTESIAN_IMPEDANCE),
            ControlMode::JointImpedance => Some(Self::JOINT_IMPEDANCE),
        }
    }

    /// Whether every flag in `other` is set.
    pub const fn contains(self, other: CmdFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Whether only flags the KRC accepts are set.
    pub const fn is_supported(self) -> bool {
        self.0 & !Self::SUPPORTED.0 == 0
    }
}

impl BitOr for CmdFlags {
    type Output = CmdFlags;
    fn bitor(self, rhs: CmdFlags) -> CmdFlags {
        CmdFlags(self.0 | rhs.0)
    }
}

impl BitOrAssign for CmdFlags {
    fn bitor_assign(&mut self, rhs: CmdFlags) {
        self.0 |= rhs.0;
    }
}

impl BitAnd for CmdFlags {
    type Output = CmdFlags;
    fn bitand(self, rhs: CmdFlags) -> CmdFlags {
        CmdFlags(self.0 & rhs.0)
    }
}

/// One command datagram, field by field in wire units (f32, wire orders).
///
/// Use the `*_natural` accessors for the fields whose rotational part is stored reversed
/// (Rz Ry Rx) on the wire, and [`Cmd::cart_frame`] / [`Cmd::set_cart_frame`] for the frame.
/// `Default` is all zeros, including `cart_pos`, which is not a valid frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cmd {
    /// Sequence counters.
    pub header: Header,
    /// KRL user data (`$FRI_FRM_*`).
    pub krl: KrlData,
    /// Which of the fields below the KRC uses.
    pub cmd_flags: CmdFlags,
    /// Joint position command, rad.
    pub jnt_pos: [f32; 7],
    /// Cartesian frame command, 3x4 row-major `[R | p]`, m.
    pub cart_pos: [f32; 12],
    /// Additional joint torque, N·m.
    pub add_jnt_trq: [f32; 7],
    /// Additional TCP wrench, wire order Fx Fy Fz Tz Ty Tx.
    pub add_tcp_ft: [f32; 6],
    /// Joint stiffness, N·m/rad.
    pub jnt_stiffness: [f32; 7],
    /// Joint damping, normalised.
    pub jnt_damping: [f32; 7],
    /// Cartesian stiffness, wire order x y z Rz Ry Rx.
    pub cart_stiffness: [f32; 6],
    /// Cartesian damping, wire order x y z Rz Ry Rx.
    pub cart_damping: [f32; 6],
}

impl Cmd {
    /// Decodes a received datagram.
    ///
    /// Rejects a wrong length, `datagramId` or `packetSize` and any non-finite float.
    /// Unsupported `cmdFlags` bits are kept, not rejected: see [`CmdFlags::is_supported`].
    pub fn decode(bytes: &[u8]) -> Result<Self, CodecError> {
        let r = Reader::<CMD_SIZE>::open(bytes, KIND, CMD_DATAGRAM_ID)?;
        Ok(Cmd {
            header: Header::read(&r),
            krl: KrlData::read(&r)?,
            cmd_flags: CmdFlags(r.u32(L::CMD_FLAGS)),
            jnt_pos: r.f32s(L::JNT_POS)?,
            cart_pos: r.f32s(L::CART_POS)?,
            add_jnt_trq: r.f32s(L::ADD_JNT_TRQ)?,
            add_tcp_ft: r.f32s(L::ADD_TCP_FT)?,
            jnt_stiffness: r.f32s(L::JNT_STIFFNESS)?,
            jnt_damping: r.f32s(L::JNT_DAMPING)?,
            cart_stiffness: r.f32s(L::CART_STIFFNESS)?,
            cart_damping: r.f32s(L::CART_DAMPING)?,
        })
    }

    /// Encodes into a datagram-sized buffer. On error the buffer is left untouched.
    pub fn encode(&self, out: &mut [u8; CMD_SIZE]) -> Result<(), CodecError> {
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
    pub fn to_bytes(&self) -> Result<[u8; CMD_SIZE], CodecError> {
        let mut w = Writer::<CMD_SIZE>::new(KIND, CMD_DATAGRAM_ID);
        self.header.write(&mut w);
        self.krl.write(&mut w)?;
        w.u32(L::CMD_FLAGS, self.cmd_flags.0);
        w.f32s(L::JNT_POS, &self.jnt_pos)?;
        w.f32s(L::CART_POS, &self.cart_pos)?;
        w.f32s(L::ADD_JNT_TRQ, &self.add_jnt_trq)?;
        w.f32s(L::ADD_TCP_FT, &self.add_tcp_ft)?;
        w.f32s(L::JNT_STIFFNESS, &self.jnt_stiffness)?;
        w.f32s(L::JNT_DAMPING, &self.jnt_damping)?;
        w.f32s(L::CART_STIFFNESS, &self.cart_stiffness)?;
        w.f32s(L::CART_DAMPING, &self.cart_damping)?;
        Ok(w.finish())
    }

    /// Additional TCP wrench in natural order `[Fx, Fy, Fz, Tx, Ty, Tz]`.
    pub fn add_tcp_ft_natural(&self) -> [f64; 6] {
        wire6_to_natural(&self.add_tcp_ft)
    }

    /// Sets the additional TCP wrench from natural order `[Fx, Fy, Fz, Tx, Ty, Tz]`.
    pub fn set_add_tcp_ft_natural(&mut self, wrench: &[f64; 6]) {
        self.add_tcp_ft = natural6_to_wire(wrench);
    }

    /// Cartesian stiffness in natural order `[x, y, z, Rx, Ry, Rz]`.
    pub fn cart_stiffness_natural(&self) -> [f64; 6] {
        wire6_to_natural(&self.cart_stiffness)
    }

    /// Sets the Cartesian stiffness from natural order `[x, y, z, Rx, Ry, Rz]`.
    pub fn set_cart_stiffness_natural(&mut self, stiffness: &[f64; 6]) {
        self.cart_stiffness = natural6_to_wire(stiffness);
    }

    /// Cartesian damping in natural order `[x, y, z, Rx, Ry, Rz]`.
    pub fn cart_damping_natural(&self) -> [f64; 6] {
        wire6_to_natural(&self.cart_damping)
    }

    /// Sets the Cartesian damping from natural order `[x, y, z, Rx, Ry, Rz]`.
    pub fn set_cart_damping_natural(&mut self, damping: &[f64; 6]) {
        self.cart_damping = natural6_to_wire(damping);
    }

    /// Cartesian frame command.
    pub fn cart_frame(&self) -> Isometry3<f64> {
        frame_to_isometry(&self.cart_pos)
    }

    /// Sets the Cartesian frame command.
    pub fn set_cart_frame(&mut self, frame: &Isometry3<f64>) {
        self.cart_pos = isometry_to_frame(frame);
    }
}
