//! Errors of the datagram codec.

use std::fmt;

use thiserror::Error;

/// Which of the two FRI datagrams an error concerns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DatagramKind {
    /// Measurement datagram, KRC -> remote.
    Msr,
    /// Command datagram, remote -> KRC.
    Cmd,
}

impl fmt::Display for DatagramKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DatagramKind::Msr => "measurement (MSR)",
            DatagramKind::Cmd => "command (CMD)",
        })
    }
}

/// A field element, as named in error messages: `intf.timestamp` or `msrJntPos[3]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FieldRef {
    /// Protocol name of the field.
    pub name: &'static str,
    /// Element index for array fields, `None` for scalars.
    pub index: Option<usize>,
}

impl fmt::Display for FieldRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.index {
            Some(i) => write!(f, "{}[{i}]", self.name),
            None => f.write_str(self.name),
        }
    }
}

/// Why a datagram could not be decoded or encoded.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum CodecError {
    /// The received datagram does not have the datagram's fixed size.
    #[error("{kind} datagram is {actual} bytes long, expected {expected}")]
    WrongLength {
        /// Datagram being decoded.
        kind: DatagramKind,
        /// Required size.
        expected: usize,
        /// Size received.
        actual: usize,
    },
    /// `head.datagramId` is not the one of this datagram (or of this protocol version).
    #[error("{kind} datagram has datagramId {actual:#06x}, expected {expected:#06x}")]
    WrongDatagramId {
        /// Datagram being decoded.
        kind: DatagramKind,
        /// Required id.
        expected: u16,
        /// Id received.
        actual: u16,
    },
    /// `head.packetSize` disagrees with the datagram's fixed size.
    #[error("{kind} datagram has packetSize field {actual}, expected {expected}")]
    WrongPacketSize {
        /// Datagram being decoded.
        kind: DatagramKind,
        /// Required value.
        expected: u16,
        /// Value received.
        actual: u16,
    },
    /// A float field holds NaN or an infinity.
    #[error("{kind} datagram field {field} is not finite ({value})")]
    NonFinite {
        /// Datagram being decoded or encoded.
        kind: DatagramKind,
        /// Offending field element.
        field: FieldRef,
        /// Offending value.
        value: f32,
    },
    /// `intf.state` holds a value that is neither monitor (1) nor command (2).
    #[error("unknown interface state {0} in intf.state (expected 1 = monitor or 2 = command)")]
    UnknownState(u16),
    /// `intf.quality` holds a value outside 0..=3.
    #[error("unknown interface quality {0} in intf.quality (expected 0..=3)")]
    UnknownQuality(u16),
    /// The output buffer given to an encoder is too small.
    #[error("{kind} datagram needs a {expected}-byte buffer, got {actual} bytes")]
    BufferTooSmall {
        /// Datagram being encoded.
        kind: DatagramKind,
        /// Required size.
        expected: usize,
        /// Size given.
        actual: usize,
    },
}

/// A KRL boolean index outside `1..=16`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
#[error("KRL boolean index {0} is out of range 1..=16")]
pub struct KrlBoolIndexError(pub usize);
