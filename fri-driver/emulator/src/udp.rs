//! Real-time loopback runner: the emulator behind a UDP socket on this machine.
//!
//! Every cycle it sends one measurement to the remote and then, until the next cycle's
//! absolute deadline, polls the socket without blocking and hands each datagram to the
//! emulator. Deadlines are `start + k * cycle`, so sleep overshoot does not accumulate.
//! Polling with short sleeps instead of a socket read timeout keeps the timing at
//! sleep resolution; socket timeouts are rounded to the kernel tick on some systems.
//!
//! An answer's latency counts to when the kernel received it (`SO_TIMESTAMPNS`), not to when
//! this process next polled: a real KRC times answers at its network interface, and on a
//! loaded machine without real-time scheduling the emulator's own late wake-ups would
//! otherwise read as a late remote.

use std::io::{ErrorKind, IoSliceMut};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant, SystemTime};

use nix::sys::socket::{recvmsg, setsockopt, sockopt, ControlMessageOwned, MsgFlags};
use nix::sys::time::TimeSpec;

use thiserror::Error;

use fri_driver::codec::CodecError;
use fri_driver::lwr::N_JOINTS;
use fri_driver::protocol::DEFAULT_REMOTE_PORT;

use crate::emulator::{KrcEmulator, MsrDatagram};

/// Receive buffer size: larger than any FRI datagram, so an oversized one is seen whole
/// and rejected for its length instead of being cut to size.
const RECEIVE_BUFFER: usize = 2048;

/// Where and how long to run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UdpConfig {
    /// Local address to bind (loopback or test network only; port 0 picks a free one).
    pub bind: SocketAddr,
    /// The remote's address (loopback or test network only).
    pub remote: SocketAddr,
    /// Stop after this many cycles; `None` runs until the stop flag is set.
    pub max_cycles: Option<u64>,
    /// Sleep between polls of the socket.
    pub poll_interval: Duration,
}

impl Default for UdpConfig {
    fn default() -> Self {
        let localhost = IpAddr::V4(Ipv4Addr::LOCALHOST);
        UdpConfig {
            bind: SocketAddr::new(localhost, 0),
            remote: SocketAddr::new(localhost, DEFAULT_REMOTE_PORT),
            max_cycles: None,
            poll_interval: Duration::from_micros(100),
        }
    }
}

/// Why the runner could not run or stopped early.
#[derive(Debug, Error)]
pub enum UdpError {
    /// Only loopback and test-network addresses are allowed: the emulator is a test tool,
    /// not a robot.
    #[error("{role} address {addr} is neither loopback nor in the test network 198.18.0.0/15")]
    NotLoopback {
        /// `"bind"` or `"remote"`.
        role: &'static str,
        /// The address given.
        addr: SocketAddr,
    },
    /// The socket failed.
    #[error("UDP socket error: {0}")]
    Io(#[from] std::io::Error),
    /// A measurement could not be encoded.
    #[error("cannot encode measurement: {0}")]
    Encode(#[from] CodecError),
}

/// What a run did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunSummary {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that started late because the previous one overran its deadline.
    pub overruns: u64,
    /// Sends that failed transiently (e.g. no listener yet).
    pub send_errors: u64,
    /// Receives that failed transiently.
    pub receive_errors: u64,
}

/// A bound socket ready to run an emulator.
#[derive(Debug)]
pub struct LoopbackRunner {
    socket: UdpSocket,
    config: UdpConfig,
}

/// Loopback, or the benchmarking network 198.18.0.0/15 (RFC 2544), which no production
/// network uses: there a test builds its own hosts in network namespaces, so that the emulator
/// can play a KRC on another host without ever reaching a real one.
pub fn is_test_address(ip: IpAddr) -> bool {
    match ip {
        IpAddr::V4(v4) => {
            let [a, b, ..] = v4.octets();
            v4.is_loopback() || (a == 198 && b & 0xfe == 18)
        }
        IpAddr::V6(v6) => v6.is_loopback(),
    }
}

fn require_loopback(role: &'static str, addr: SocketAddr) -> Result<(), UdpError> {
    if is_test_address(addr.ip()) {
        Ok(())
    } else {
        Err(UdpError::NotLoopback { role, addr })
    }
}

// Errors a peer that is not (yet) listening produces on loopback; they do not end a run.
fn is_transient(kind: ErrorKind) -> bool {
    matches!(
        kind,
        ErrorKind::ConnectionRefused | ErrorKind::ConnectionReset | ErrorKind::Interrupted
    )
}

impl LoopbackRunner {
    /// Checks the addresses and binds the socket.
    pub fn bind(config: UdpConfig) -> Result<Self, UdpError> {
        require_loopback("bind", config.bind)?;
        require_loopback("remote", config.remote)?;
        let socket = UdpSocket::bind(config.bind)?;
        socket.set_nonblocking(true)?;
        setsockopt(&socket, sockopt::ReceiveTimestampns, &true).map_err(std::io::Error::from)?;
        Ok(LoopbackRunner { socket, config })
    }

    /// The bound local address, the source of every measurement.
    pub fn local_addr(&self) -> Result<SocketAddr, UdpError> {
        Ok(self.socket.local_addr()?)
    }

    /// Runs until `max_cycles` or until `stop` is set, calling `observe` after each
    /// measurement is sent. Time 0 of the emulator is the start of the run.
    pub fn run<F>(
        &self,
        emulator: &mut KrcEmulator,
        stop: &AtomicBool,
        observe: F,
    ) -> Result<RunSummary, UdpError>
    where
        F: FnMut(&KrcEmulator, &MsrDatagram),
    {
        self.run_with(
            emulator,
            &|| stop.load(Ordering::Relaxed),
            |_| None,
            observe,
        )
    }

    /// [`run`](Self::run) with a stop condition polled once per cycle, and an environment:
    /// each cycle, once the arm has moved, `environment` gets the joint positions and may
    /// return the external wrench for that pose (see
    /// [`KrcEmulator::make_measurement_in`]). Latencies count from the actual send, so the
    /// environment's time does not count against the remote.
    pub fn run_with<E, F>(
        &self,
        emulator: &mut KrcEmulator,
        should_stop: &dyn Fn() -> bool,
        environment: E,
        observe: F,
    ) -> Result<RunSummary, UdpError>
    where
        E: FnMut(&[f64; N_JOINTS]) -> Option<[f64; 6]>,
        F: FnMut(&KrcEmulator, &MsrDatagram),
    {
        self.run_from(Instant::now(), emulator, should_stop, environment, observe)
    }

    /// [`run_with`](Self::run_with) with time 0 of the emulator at `start`, so that a caller
    /// can place the emulator's times on its own clock.
    pub fn run_from<E, F>(
        &self,
        start: Instant,
        emulator: &mut KrcEmulator,
        should_stop: &dyn Fn() -> bool,
        mut environment: E,
        mut observe: F,
    ) -> Result<RunSummary, UdpError>
    where
        E: FnMut(&[f64; N_JOINTS]) -> Option<[f64; 6]>,
        F: FnMut(&KrcEmulator, &MsrDatagram),
    {
        let cycle = Duration::from_millis(u64::from(emulator.config().cycle_time_ms));
        let mut deadline = start;
        let mut summary = RunSummary::default();
        let mut buf = [0u8; RECEIVE_BUFFER];
        while self
            .config
            .max_cycles
            .is_none_or(|max| summary.cycles < max)
            && !should_stop()
        {
            let datagram =
                emulator.make_datagram_in(start.elapsed().as_secs_f64(), &mut environment)?;
            // Stamped before the send: a remote on the same CPU can be scheduled, and answer,
            // before send_to returns, and a stamp taken after it would read that answer as
            // taking no time at all.
            emulator.mark_sent(start.elapsed().as_secs_f64());
            match self.socket.send_to(datagram.as_bytes(), self.config.remote) {
                Ok(_) => {}
                Err(e) if is_transient(e.kind()) => summary.send_errors += 1,
                Err(e) => return Err(e.into()),
            }
            observe(emulator, &datagram);
            summary.cycles += 1;

            deadline += cycle;
            let now = Instant::now();
            if now > deadline {
                // Start the next cycle at once, and measure later ones from here: bursting
                // to catch up would hand the remote several packets in one period.
                summary.overruns += 1;
                deadline = now;
            }
            self.receive_until(emulator, start, deadline, &mut buf, &mut summary)?;
        }
        Ok(summary)
    }

    fn receive_until(
        &self,
        emulator: &mut KrcEmulator,
        start: Instant,
        deadline: Instant,
        buf: &mut [u8; RECEIVE_BUFFER],
        summary: &mut RunSummary,
    ) -> Result<(), UdpError> {
        loop {
            loop {
                match self.receive_stamped(buf, start) {
                    Ok((len, arrived_s)) => {
                        // Rejected datagrams are counted by the emulator; the run goes on.
                        let _ = emulator.receive_command(&buf[..len], arrived_s);
                    }
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    Err(e) if is_transient(e.kind()) => {
                        summary.receive_errors += 1;
                        break;
                    }
                    Err(e) => return Err(e.into()),
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(());
            }
            thread::sleep((deadline - now).min(self.config.poll_interval));
        }
    }

    /// Reads one waiting datagram without blocking: its length, and when the kernel received
    /// it in seconds since `start` (the time of this read if the kernel gave no stamp).
    fn receive_stamped(&self, buf: &mut [u8], start: Instant) -> std::io::Result<(usize, f64)> {
        let mut iov = [IoSliceMut::new(buf)];
        let mut control = nix::cmsg_space!(TimeSpec);
        let message = recvmsg::<()>(
            self.socket.as_raw_fd(),
            &mut iov,
            Some(&mut control),
            MsgFlags::MSG_DONTWAIT,
        )
        .map_err(std::io::Error::from)?;
        let read_s = start.elapsed().as_secs_f64();
        // The kernel stamps on the wall clock; how long ago that was carries over to the
        // monotonic clock of the run.
        let wall_now = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .unwrap_or_default();
        let mut arrived_s = read_s;
        for control in message.cmsgs().map_err(std::io::Error::from)? {
            if let ControlMessageOwned::ScmTimestampns(stamp) = control {
                let stamp = Duration::from(stamp);
                arrived_s = read_s - wall_now.saturating_sub(stamp).as_secs_f64();
            }
        }
        Ok((message.bytes, arrived_s.max(0.0)))
    }
}

/// Binds per `config` and runs `emulator` until `max_cycles` or `stop`.
pub fn run_loopback(
    emulator: &mut KrcEmulator,
    config: UdpConfig,
    stop: &AtomicBool,
) -> Result<RunSummary, UdpError> {
    LoopbackRunner::bind(config)?.run(emulator, stop, |_, _| {})
}
