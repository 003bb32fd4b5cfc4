//! The stack's messages in ROS 2's forms, derived from their one description: the standard
//! types they map onto ([`standard`], [`convert`]), the stack's own `pushstack_msgs` types
//! ([`own`]), their definitions and schemas ([`schema`]), the topic table ([`topics`]) and
//! the CDR encoding every ROS 2 middleware speaks ([`encode`]), and what goes out to ROS 2
//! for each message of the stack ([`relay`]).
//!
//! Nothing here talks to a network: the ROS 2 bridge publishes these over DDS, the rosbag2
//! export writes them to a file.

pub mod convert;
pub mod own;
pub mod relay;
pub mod schema;
pub mod standard;
pub mod topics;

pub use convert::{Frames, StampClock};
pub use own::Stamped;
pub use standard::RosMessage;
pub use topics::RosTopic;

/// The CDR encapsulation header of a little-endian plain CDR payload, as ROS 2 writes it.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A message that CDR could not encode or decode.
#[derive(Debug, thiserror::Error)]
#[error("CDR: {0}")]
pub struct CdrError(String);

/// A message as ROS 2 serialises it: the encapsulation header, then little-endian CDR.
pub fn encode<T: serde::Serialize>(message: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(message)
        .map_err(|e| CdrError(e.to_string()))?;
    let mut out = Vec::with_capacity(CDR_LE.len() + body.len());
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A message back from its serialised form (the encapsulation header first; only
/// little-endian plain CDR, the encoding of every ROS 2 middleware on x86 and ARM).
pub fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    let body = match bytes {
        [0x00, 0x01, _, _, body @ ..] => body,
        [a, b, ..] => {
            return Err(CdrError(format!(
                "encapsulation {a:#04x} {b:#04x} is not little-endian plain CDR"
            )))
        }
        _ => return Err(CdrError("shorter than its encapsulation header".into())),
    };
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body)
        .map(|(value, _)| value)
        .map_err(|e| CdrError(e.to_string()))
}
