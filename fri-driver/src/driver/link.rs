//! The UDP side: receive measurements, answer each with one command to its sender.
//!
//! Only the configured KRC is listened to: a datagram from any other host is counted, named
//! once in the log, and never answered, so that no other machine on the robot's network can
//! feed the driver measurements or receive its commands.
//!
//! The socket blocks with a short timeout, so the loop wakes for a measurement at once and
//! otherwise often enough to see a stop request or a silent robot. Datagrams that are not
//! valid measurements are counted and never answered.
//!
//! When the driver falls behind (a stall of the machine), several measurements wait in the
//! socket. Only the newest is answered: the KRC has already closed the cycles of the older
//! ones, so their answers would be discarded, and answering them first would make the
//! newest one late too.

use std::collections::BTreeSet;
use std::io::ErrorKind;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::codec::{Cmd, CodecError, Header, Msr};

/// Longest a receive blocks before the loop checks for stop requests and timeouts.
const RECEIVE_SLICE: Duration = Duration::from_millis(20);
/// Larger than any FRI datagram, so an oversized one is seen whole and refused for its size.
const RECEIVE_BUFFER: usize = 2048;
/// How often the malformed-datagram count is logged while they keep coming.
const MALFORMED_LOG_INTERVAL: Duration = Duration::from_secs(1);

/// A bound FRI socket.
#[derive(Debug)]
pub struct Link {
    wait: Wait,
    socket: UdpSocket,
    /// The only host whose datagrams are read.
    krc: IpAddr,
    /// Datagrams from other hosts, dropped.
    foreign: u64,
    /// The other hosts named in the log so far (each once).
    named_foreign: BTreeSet<IpAddr>,
    send_seq: u16,
    malformed: u64,
    skipped: u64,
    logged_malformed: u64,
    last_malformed_log: Option<Instant>,
    /// The newest refused datagram's sender and why it was refused.
    last_refused: Option<(SocketAddr, String)>,
    peer: Option<SocketAddr>,
    buf: Box<[u8; RECEIVE_BUFFER]>,
}

/// One valid measurement and where it came from.
#[derive(Debug, Clone, Copy)]
pub struct Received {
    /// The measurement.
    pub msr: Msr,
    /// Its sender, where the answer goes.
    pub from: SocketAddr,
    /// When it was received.
    pub at: Instant,
    /// The same moment on `CLOCK_MONOTONIC`, ns: the clock every process's timing log uses.
    pub at_ns: u64,
}

/// How the driver waits for the next measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Wait {
    /// Sleep in the kernel until a datagram arrives. Costs a wake-up per cycle (tens of µs;
    /// on a virtual machine a sleeping vCPU can take milliseconds to be woken).
    Block,
    /// Spin on the socket. Answers within microseconds and never lets the CPU sleep, so it
    /// takes a whole CPU: only for a core dedicated to the driver (`--cpu`).
    Spin,
}

impl Link {
    /// Binds the FRI port, to hear the KRC at `krc` and nobody else.
    pub fn bind(addr: SocketAddr, wait: Wait, krc: IpAddr) -> Result<Self> {
        let socket = UdpSocket::bind(addr).with_context(|| {
            format!("cannot bind the FRI port {addr} (is another driver running?)")
        })?;
        match wait {
            Wait::Block => socket.set_read_timeout(Some(RECEIVE_SLICE)),
            Wait::Spin => socket.set_nonblocking(true),
        }
        .context("cannot set up the FRI socket")?;
        Ok(Link {
            wait,
            socket,
            krc,
            foreign: 0,
            named_foreign: BTreeSet::new(),
            send_seq: 0,
            malformed: 0,
            skipped: 0,
            logged_malformed: 0,
            last_malformed_log: None,
            last_refused: None,
            peer: None,
            buf: Box::new([0; RECEIVE_BUFFER]),
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> Result<SocketAddr> {
        self.socket
            .local_addr()
            .context("cannot read the FRI socket's address")
    }

    /// Datagrams from hosts other than the KRC, dropped so far.
    pub fn foreign(&self) -> u64 {
        self.foreign
    }

    /// The other hosts whose datagrams were dropped, in address order.
    pub fn foreign_hosts(&self) -> Vec<IpAddr> {
        self.named_foreign.iter().copied().collect()
    }

    /// Datagrams refused so far.
    pub fn malformed(&self) -> u64 {
        self.malformed
    }

    /// The newest refused datagram's sender and the reason, if any was refused.
    pub fn last_refused(&self) -> Option<&(SocketAddr, String)> {
        self.last_refused.as_ref()
    }

    /// Measurements passed over because a newer one was already waiting.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The newest valid measurement, or `None` if none came within a short slice of time (or
    /// a signal interrupted the wait). Invalid datagrams are counted and skipped; a steady
    /// stream of them ends the wait after the slice too, so that the caller's timeouts still
    /// run.
    pub fn receive(&mut self) -> Result<Option<Received>> {
        let since = Instant::now();
        let mut newest = loop {
            match self.next_datagram()? {
                Some(Some(received)) => break received,
                Some(None) if since.elapsed() < RECEIVE_SLICE => continue,
                Some(None) => return Ok(None),
                None if self.wait == Wait::Spin && since.elapsed() < RECEIVE_SLICE => {
                    std::hint::spin_loop();
                }
                None => return Ok(None),
            }
        };
        if self.wait == Wait::Spin {
            self.drain(&mut newest)?;
        } else {
            self.socket
                .set_nonblocking(true)
                .context("cannot poll the FRI socket")?;
            let drained = self.drain(&mut newest);
            self.socket
                .set_nonblocking(false)
                .context("cannot restore the FRI socket's blocking mode")?;
            drained?;
        }
        if self.peer != Some(newest.from) {
            match self.peer {
                None => tracing::info!("FRI measurements from {}", newest.from),
                Some(old) => tracing::warn!(
                    "FRI measurements now come from {} (were from {old})",
                    newest.from
                ),
            }
            self.peer = Some(newest.from);
        }
        Ok(Some(newest))
    }

    /// Reads what else is waiting (the socket must not block), keeping the newest measurement.
    fn drain(&mut self, newest: &mut Received) -> Result<()> {
        loop {
            match self.next_datagram()? {
                Some(Some(newer)) => {
                    self.skipped += 1;
                    *newest = newer;
                }
                Some(None) => {}
                None => return Ok(()),
            }
        }
    }

    /// One datagram: `Some(Some(_))` a measurement, `Some(None)` a malformed datagram or one
    /// from another host (counted), `None` when nothing came in time.
    fn next_datagram(&mut self) -> Result<Option<Option<Received>>> {
        let (len, from) = match self.socket.recv_from(&mut self.buf[..]) {
            Ok(got) => got,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                return Ok(None)
            }
            // An ICMP error for an earlier answer (the KRC's port closed): not ours to fix.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => return Ok(None),
            Err(e) => return Err(e).context("cannot receive on the FRI socket"),
        };
        let at = Instant::now();
        let at_ns = runtime::clock::now_ns();
        if from.ip() != self.krc {
            self.count_foreign(from);
            return Ok(Some(None));
        }
        match Msr::decode(&self.buf[..len]) {
            Ok(msr) => Ok(Some(Some(Received {
                msr,
                from,
                at,
                at_ns,
            }))),
            Err(e) => {
                self.count_malformed(from, &e);
                Ok(Some(None))
            }
        }
    }

    fn count_foreign(&mut self, from: SocketAddr) {
        self.foreign += 1;
        if self.named_foreign.insert(from.ip()) {
            tracing::warn!(
                "ignoring datagrams from {from}: only the KRC at {} is listened to (those of \
                 this host are counted from now on, not logged)",
                self.krc
            );
        }
    }

    fn count_malformed(&mut self, from: SocketAddr, error: &CodecError) {
        self.malformed += 1;
        self.last_refused = Some((from, error.to_string()));
        let due = self
            .last_malformed_log
            .is_none_or(|t| t.elapsed() >= MALFORMED_LOG_INTERVAL);
        if due {
            let since = self.malformed - self.logged_malformed;
            tracing::warn!(
                total = self.malformed,
                "ignored {since} malformed datagram(s); latest from {from}: {error}"
            );
            self.logged_malformed = self.malformed;
            self.last_malformed_log = Some(Instant::now());
        }
    }

    /// Sends `cmd` as the answer to `msr`, with the header counters set: `sendSeqCount` +1
    /// per packet, `reflSeqCount` the measurement's `sendSeqCount`.
    pub fn answer(&mut self, msr: &Msr, to: SocketAddr, mut cmd: Cmd) -> Result<()> {
        self.send_seq = self.send_seq.wrapping_add(1);
        cmd.header = Header {
            send_seq_count: self.send_seq,
            refl_seq_count: msr.header.send_seq_count,
        };
        let bytes = cmd.to_bytes().context("cannot encode the FRI command")?;
        match self.socket.send_to(&bytes, to) {
            Ok(_) => Ok(()),
            // The KRC's side went away between its measurement and our answer; the next
            // silence shows it.
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::ConnectionRefused | ErrorKind::Interrupted
                ) =>
            {
                tracing::debug!("answer to {to} not sent: {e}");
                Ok(())
            }
            Err(e) => Err(e).with_context(|| format!("cannot send the FRI command to {to}")),
        }
    }
}
