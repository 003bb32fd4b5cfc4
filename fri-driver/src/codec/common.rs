//! Parts shared by both datagrams: the header and the KRL user data.

use super::error::{CodecError, KrlBoolIndexError};
use super::layout::{KRL_BOOL, KRL_INT, KRL_REAL, REFL_SEQ_COUNT, SEND_SEQ_COUNT};
use super::wire::{Reader, Writer};

/// Datagram header: the sequence counters.
///
/// `packetSize` and `datagramId` are fixed per datagram type, so they are checked on decode
/// and written on encode instead of being stored here.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Header {
    /// Sender's packet counter, +1 per packet, wraps.
    pub send_seq_count: u16,
    /// The `send_seq_count` of the last packet received from the peer.
    pub refl_seq_count: u16,
}

impl Header {
    pub(crate) fn read<const N: usize>(r: &Reader<'_, N>) -> Self {
        Header {
            send_seq_count: r.u16(SEND_SEQ_COUNT),
            refl_seq_count: r.u16(REFL_SEQ_COUNT),
        }
    }

    pub(crate) fn write<const N: usize>(&self, w: &mut Writer<N>) {
        w.u16(SEND_SEQ_COUNT, self.send_seq_count);
        w.u16(REFL_SEQ_COUNT, self.refl_seq_count);
    }
}

/// KRL user variables exchanged every cycle.
///
/// In the MSR these are `$FRI_TO_REA/INT/BOOL`, in the CMD `$FRI_FRM_REA/INT/BOOL`. The KRC
/// gives them no meaning; the KRL program and the remote agree on their use.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KrlData {
    /// `REAL` variables, KRL indices 1..=16 at array indices 0..=15.
    pub real: [f32; 16],
    /// `INT` variables, KRL indices 1..=16 at array indices 0..=15.
    pub int: [i32; 16],
    /// `BOOL` variables packed into one word: KRL index i is bit i-1.
    pub bools: u16,
}

impl KrlData {
    /// The `BOOL` variable with KRL index `n` (1..=16), `None` if out of range.
    pub fn krl_bool(&self, n: usize) -> Option<bool> {
        let bit = Self::bit(n)?;
        Some(self.bools & bit != 0)
    }

    /// Sets the `BOOL` variable with KRL index `n` (1..=16).
    pub fn set_krl_bool(&mut self, n: usize, value: bool) -> Result<(), KrlBoolIndexError> {
        let bit = Self::bit(n).ok_or(KrlBoolIndexError(n))?;
        if value {
            self.bools |= bit;
        } else {
            self.bools &= !bit;
        }
        Ok(())
    }

    // KRL arrays start at 1, the wire's bit numbering at 0.
    fn bit(n: usize) -> Option<u16> {
        (1..=16).contains(&n).then(|| 1u16 << (n - 1))
    }

    pub(crate) fn read<const N: usize>(r: &Reader<'_, N>) -> Result<Self, CodecError> {
        Ok(KrlData {
            real: r.f32s(KRL_REAL)?,
            int: r.i32s(KRL_INT),
            // The fill word after the bools carries nothing and is ignored.
            bools: r.u16(KRL_BOOL),
        })
    }

    pub(crate) fn write<const N: usize>(&self, w: &mut Writer<N>) -> Result<(), CodecError> {
        w.f32s(KRL_REAL, &self.real)?;
        w.i32s(KRL_INT, &self.int);
        w.u16(KRL_BOOL, self.bools);
        Ok(())
    }
}
