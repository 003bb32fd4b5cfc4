//! The bare loop over UDP on loopback: the stack's messages as datagrams, for the transport
//! baseline. A datagram is both the data and the wake-up, so there is nothing to drop after
//! busy-polling.

use std::io::ErrorKind;
use std::net::UdpSocket;
use std::os::fd::AsRawFd;

use anyhow::{Context, Result};
use runtime::wait::{poll_readable, Receive};
use shared_types::{RobotState, TwistCommand};

use crate::baseline::Transmit;

/// Messages that may be sent as their bytes.
///
/// # Safety
/// The type must be `#[repr(C)]`, without padding, and every bit pattern of its size must be
/// a valid value (plain integers and floats only).
pub unsafe trait Plain: Copy + Default {}

// SAFETY: both are `#[repr(C)]` structs of u64, f64 and paired u32 fields (no padding, no
// invalid bit patterns); their layout test in shared-types pins the sizes.
unsafe impl Plain for RobotState {}
// SAFETY: as above.
unsafe impl Plain for TwistCommand {}

/// One end of a loopback UDP link.
pub struct Udp {
    socket: UdpSocket,
    buffer: [u8; 512],
}

impl Udp {
    /// Bind `127.0.0.1:local` and send to `127.0.0.1:peer`.
    pub fn link(local: u16, peer: u16) -> Result<Self> {
        let socket = UdpSocket::bind(("127.0.0.1", local))
            .with_context(|| format!("cannot bind UDP port {local} on loopback"))?;
        socket
            .connect(("127.0.0.1", peer))
            .with_context(|| format!("cannot connect to UDP port {peer} on loopback"))?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            buffer: [0; 512],
        })
    }

    /// Two handles on this one socket: one to send through, one to receive from.
    pub fn split(self) -> Result<(Self, Self)> {
        let other = Self {
            socket: self.socket.try_clone()?,
            buffer: [0; 512],
        };
        Ok((other, self))
    }

    /// The local port.
    pub fn port(&self) -> Result<u16> {
        Ok(self.socket.local_addr()?.port())
    }
}

impl<T: Plain> Transmit<T> for Udp {
    fn transmit(&mut self, message: T) -> Result<()> {
        // SAFETY: `Plain` types are padding-free plain data: their bytes are initialised.
        let bytes = unsafe {
            std::slice::from_raw_parts((&message as *const T).cast::<u8>(), size_of::<T>())
        };
        match self.socket.send(bytes) {
            Ok(_) => Ok(()),
            // The peer is not up yet (or already gone): like a topic without a subscriber.
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::ConnectionRefused | ErrorKind::WouldBlock
                ) =>
            {
                Ok(())
            }
            Err(e) => Err(e).context("cannot send a datagram"),
        }
    }
}

impl<T: Plain> Receive<T> for Udp {
    fn try_next(&mut self) -> Result<Option<T>> {
        loop {
            match self.socket.recv(&mut self.buffer) {
                Ok(n) if n == size_of::<T>() => {
                    // SAFETY: the buffer holds `size_of::<T>()` bytes and every bit pattern is
                    // a valid `T` (`Plain`).
                    return Ok(Some(unsafe {
                        std::ptr::read_unaligned(self.buffer.as_ptr().cast::<T>())
                    }));
                }
                // Not one of ours: skip it.
                Ok(_) => continue,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => return Ok(None),
                Err(e) if e.kind() == ErrorKind::Interrupted => return Ok(None),
                Err(e) => return Err(e).context("cannot receive a datagram"),
            }
        }
    }

    fn wait_readable(&mut self, deadline_ns: u64) -> Result<bool> {
        Ok(poll_readable(self.socket.as_raw_fd(), deadline_ns))
    }

    fn drop_wake_ups(&mut self) -> Result<()> {
        Ok(())
    }
}

/// Two loopback ports free right now (bound and released; another process could take one in
/// between, which then shows as a bind error).
pub fn free_ports() -> Result<(u16, u16)> {
    let a = UdpSocket::bind(("127.0.0.1", 0))?;
    let b = UdpSocket::bind(("127.0.0.1", 0))?;
    Ok((a.local_addr()?.port(), b.local_addr()?.port()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::clock::now_ns;

    #[test]
    fn messages_cross_a_loopback_link_intact() {
        let (pa, pb) = free_ports().unwrap();
        let mut a = Udp::link(pa, pb).unwrap();
        let mut b = Udp::link(pb, pa).unwrap();
        assert_eq!(a.port().unwrap(), pa);
        let state = RobotState {
            seq: 42,
            sent_ns: 7,
            wrench_frame: 1,
            ..Default::default()
        };
        a.transmit(state).unwrap();
        assert!(Receive::<RobotState>::wait_readable(&mut b, now_ns() + 1_000_000_000).unwrap());
        let got: Option<RobotState> = b.try_next().unwrap();
        assert_eq!(got, Some(state));
        let none: Option<RobotState> = b.try_next().unwrap();
        assert_eq!(none, None);
        // A datagram of another size is skipped.
        b.transmit(state).unwrap();
        b.transmit(TwistCommand {
            seq: 3,
            ..Default::default()
        })
        .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(10));
        let got: Option<TwistCommand> = a.try_next().unwrap();
        assert_eq!(got.map(|c| c.seq), Some(3));
    }
}
