//! Byte-exact codec for the FRI 1.x datagrams.
//!
//! Both datagrams are fixed-size, little-endian and start with the same header and KRL user
//! data block. Decoding borrows the received bytes and fills a plain struct; encoding writes
//! a stack array. Nothing allocates, so both are safe to call in the 1 ms control loop.
//!
//! Field offsets live in [`layout`], the only place they are written down.

mod cmd;
mod common;
mod convert;
mod error;
pub mod layout;
mod msr;
mod wire;

pub use cmd::{Cmd, CmdFlags, CMD_DATAGRAM_ID, CMD_SIZE};
pub use common::{Header, KrlData};
pub use convert::{
    frame_to_isometry, isometry_to_frame, jacobian_from_wire, jacobian_to_wire, matrix7_from_wire,
    matrix7_to_wire, natural6_to_wire, wire6_to_natural,
};
pub use error::{CodecError, DatagramKind, FieldRef, KrlBoolIndexError};
pub use msr::{
    ControlMode, InterfaceInfo, InterfaceState, Msr, Quality, RobotInfo, Statistics,
    MSR_DATAGRAM_ID, MSR_SIZE,
};
