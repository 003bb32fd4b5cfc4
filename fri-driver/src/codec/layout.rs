//! Byte layout of the FRI 1.x datagrams: the single table every read and write goes through.
//!
//! Offsets are absolute (from the first byte of the datagram), values little-endian, all
//! fields naturally aligned. Field names are the protocol's own, so error messages can be
//! matched against the KUKA documentation.

/// Primitive type of a wire field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WireType {
    /// Unsigned 16-bit integer.
    U16,
    /// Unsigned 32-bit integer.
    U32,
    /// Signed 32-bit integer.
    I32,
    /// IEEE 754 single-precision float.
    F32,
}

impl WireType {
    /// Size of one element in bytes.
    pub const fn size(self) -> usize {
        match self {
            WireType::U16 => 2,
            WireType::U32 | WireType::I32 | WireType::F32 => 4,
        }
    }
}

/// One field of a datagram: a scalar (`count == 1`) or a fixed array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// Protocol name of the field, used in error messages.
    pub name: &'static str,
    /// Absolute byte offset of the first element.
    pub offset: usize,
    /// Element type.
    pub ty: WireType,
    /// Number of elements.
    pub count: usize,
}

impl Field {
    const fn new(name: &'static str, offset: usize, ty: WireType, count: usize) -> Self {
        Field {
            name,
            offset,
            ty,
            count,
        }
    }

    /// Size of the whole field in bytes.
    pub const fn size(&self) -> usize {
        self.ty.size() * self.count
    }

    /// Offset of the first byte after the field.
    pub const fn end(&self) -> usize {
        self.offset + self.size()
    }
}

use WireType::{F32, I32, U16, U32};

// Header and KRL user data: identical at the start of both datagrams.

/// Sender's packet counter, +1 per packet, wraps.
pub const SEND_SEQ_COUNT: Field = Field::new("head.sendSeqCount", 0, U16, 1);
/// The `sendSeqCount` of the last packet received from the peer.
pub const REFL_SEQ_COUNT: Field = Field::new("head.reflSeqCount", 2, U16, 1);
/// Total datagram size in bytes, repeated inside the datagram.
pub const PACKET_SIZE: Field = Field::new("head.packetSize", 4, U16, 1);
/// Datagram type and protocol version tag.
pub const DATAGRAM_ID: Field = Field::new("head.datagramId", 6, U16, 1);
/// KRL `REAL` user variables.
pub const KRL_REAL: Field = Field::new("krl.realData", 8, F32, 16);
/// KRL `INT` user variables.
pub const KRL_INT: Field = Field::new("krl.intData", 72, I32, 16);
/// KRL `BOOL` user variables, KRL index i in bit i-1.
pub const KRL_BOOL: Field = Field::new("krl.boolData", 136, U16, 1);
/// Explicit padding after `boolData`.
pub const KRL_FILL: Field = Field::new("krl.fill", 138, U16, 1);

/// Measurement datagram (KRC -> remote).
pub mod msr {
    use super::{Field, F32, KRL_BOOL, KRL_FILL, KRL_INT, KRL_REAL, U16, U32};
    use super::{DATAGRAM_ID as ID_FIELD, PACKET_SIZE, REFL_SEQ_COUNT, SEND_SEQ_COUNT};

    /// Datagram size in bytes.
    pub const SIZE: usize = 916;
    /// Value of `head.datagramId`.
    pub const DATAGRAM_ID: u16 = 0x2006;

    /// Interface timestamp, s.
    pub const TIMESTAMP: Field = Field::new("intf.timestamp", 140, F32, 1);
    /// Interface state (monitor / command).
    pub const STATE: Field = Field::new("intf.state", 144, U16, 1);
    /// Communication quality.
    pub const QUALITY: Field = Field::new("intf.quality", 146, U16, 1);
    /// Configured MSR period, s.
    pub const DESIRED_MSR_SAMPLE_TIME: Field = Field::new("intf.desiredMsrSampleTime", 148, F32, 1);
    /// Configured CMD period, s.
    pub const DESIRED_CMD_SAMPLE_TIME: Field = Field::new("intf.desiredCmdSampleTime", 152, F32, 1);
    /// Safety limits value.
    pub const SAFETY_LIMITS: Field = Field::new("intf.safetyLimits", 156, F32, 1);
    /// Fraction of answered packets.
    pub const ANSWER_RATE: Field = Field::new("intf.stat.answerRate", 160, F32, 1);
    /// Mean latency, s.
    pub const LATENCY: Field = Field::new("intf.stat.latency", 164, F32, 1);
    /// Mean jitter, s.
    pub const JITTER: Field = Field::new("intf.stat.jitter", 168, F32, 1);
    /// Fraction of missed packets.
    pub const MISS_RATE: Field = Field::new("intf.stat.missRate", 172, F32, 1);
    /// Absolute count of missed packets.
    pub const MISS_COUNTER: Field = Field::new("intf.stat.missCounter", 176, U32, 1);
    /// Drive power state.
    pub const POWER: Field = Field::new("robot.power", 180, U16, 1);
    /// Active control strategy.
    pub const CONTROL: Field = Field::new("robot.control", 182, U16, 1);
    /// Robot error code.
    pub const ERROR: Field = Field::new("robot.error", 184, U16, 1);
    /// Robot warning code.
    pub const WARNING: Field = Field::new("robot.warning", 186, U16, 1);
    /// Drive temperatures.
    pub const TEMPERATURE: Field = Field::new("robot.temperature", 188, F32, 7);
    /// Measured joint positions, rad.
    pub const MSR_JNT_POS: Field = Field::new("msrJntPos", 216, F32, 7);
    /// Measured flange frame, 3x4 row-major.
    pub const MSR_CART_POS: Field = Field::new("msrCartPos", 244, F32, 12);
    /// KRC interpolator's joint command, before FRI.
    pub const CMD_JNT_POS: Field = Field::new("cmdJntPos", 292, F32, 7);
    /// FRI's contribution to the joint command.
    pub const CMD_JNT_POS_FRI_OFFSET: Field = Field::new("cmdJntPosFriOffset", 320, F32, 7);
    /// KRC interpolator's Cartesian command.
    pub const CMD_CART_POS: Field = Field::new("cmdCartPos", 348, F32, 12);
    /// FRI's contribution to the Cartesian command.
    pub const CMD_CART_POS_FRI_OFFSET: Field = Field::new("cmdCartPosFriOffset", 396, F32, 12);
    /// Measured joint torques, N·m.
    pub const MSR_JNT_TRQ: Field = Field::new("msrJntTrq", 444, F32, 7);
    /// Estimated external joint torques, N·m.
    pub const EST_EXT_JNT_TRQ: Field = Field::new("estExtJntTrq", 472, F32, 7);
    /// Estimated external TCP wrench, Fx Fy Fz Tz Ty Tx.
    pub const EST_EXT_TCP_FT: Field = Field::new("estExtTcpFT", 500, F32, 6);
    /// Jacobian, 6x7 row-major, rows X Y Z Rz Ry Rx.
    pub const JACOBIAN: Field = Field::new("jacobian", 524, F32, 42);
    /// Mass matrix, 7x7 row-major.
    pub const MASS_MATRIX: Field = Field::new("massMatrix", 692, F32, 49);
    /// Gravity term per joint.
    pub const GRAVITY: Field = Field::new("gravity", 888, F32, 7);

    /// Every field in offset order; consecutive fields must tile the datagram exactly.
    pub const FIELDS: &[Field] = &[
        SEND_SEQ_COUNT,
        REFL_SEQ_COUNT,
        PACKET_SIZE,
        ID_FIELD,
        KRL_REAL,
        KRL_INT,
        KRL_BOOL,
        KRL_FILL,
        TIMESTAMP,
        STATE,
        QUALITY,
        DESIRED_MSR_SAMPLE_TIME,
        DESIRED_CMD_SAMPLE_TIME,
        SAFETY_LIMITS,
        ANSWER_RATE,
        LATENCY,
        JITTER,
        MISS_RATE,
        MISS_COUNTER,
        POWER,
        CONTROL,
        ERROR,
        WARNING,
        TEMPERATURE,
        MSR_JNT_POS,
        MSR_CART_POS,
        CMD_JNT_POS,
        CMD_JNT_POS_FRI_OFFSET,
        CMD_CART_POS,
        CMD_CART_POS_FRI_OFFSET,
        MSR_JNT_TRQ,
        EST_EXT_JNT_TRQ,
        EST_EXT_TCP_FT,
        JACOBIAN,
        MASS_MATRIX,
        GRAVITY,
    ];
}

/// Command datagram (remote -> KRC).
pub mod cmd {
    use super::{Field, F32, KRL_BOOL, KRL_FILL, KRL_INT, KRL_REAL, U32};
    use super::{DATAGRAM_ID as ID_FIELD, PACKET_SIZE, REFL_SEQ_COUNT, SEND_SEQ_COUNT};

    /// Datagram size in bytes.
    pub const SIZE: usize = 376;
    /// Value of `head.datagramId`.
    pub const DATAGRAM_ID: u16 = 0x1005;

    /// Which command fields the KRC uses.
    pub const CMD_FLAGS: Field = Field::new("cmdFlags", 140, U32, 1);
    /// Joint position command, rad.
    pub const JNT_POS: Field = Field::new("jntPos", 144, F32, 7);
    /// Cartesian frame command, 3x4 row-major.
    pub const CART_POS: Field = Field::new("cartPos", 172, F32, 12);
    /// Additional joint torque, N·m.
    pub const ADD_JNT_TRQ: Field = Field::new("addJntTrq", 220, F32, 7);
    /// Additional TCP wrench, Fx Fy Fz Tz Ty Tx.
    pub const ADD_TCP_FT: Field = Field::new("addTcpFT", 248, F32, 6);
    /// Joint stiffness, N·m/rad.
    pub const JNT_STIFFNESS: Field = Field::new("jntStiffness", 272, F32, 7);
    /// Joint damping, normalised.
    pub const JNT_DAMPING: Field = Field::new("jntDamping", 300, F32, 7);
    /// Cartesian stiffness, x y z Rz Ry Rx.
    pub const CART_STIFFNESS: Field = Field::new("cartStiffness", 328, F32, 6);
    /// Cartesian damping, x y z Rz Ry Rx.
    pub const CART_DAMPING: Field = Field::new("cartDamping", 352, F32, 6);

    /// Every field in offset order; consecutive fields must tile the datagram exactly.
    pub const FIELDS: &[Field] = &[
        SEND_SEQ_COUNT,
        REFL_SEQ_COUNT,
        PACKET_SIZE,
        ID_FIELD,
        KRL_REAL,
        KRL_INT,
        KRL_BOOL,
        KRL_FILL,
        CMD_FLAGS,
        JNT_POS,
        CART_POS,
        ADD_JNT_TRQ,
        ADD_TCP_FT,
        JNT_STIFFNESS,
        JNT_DAMPING,
        CART_STIFFNESS,
        CART_DAMPING,
    ];
}
