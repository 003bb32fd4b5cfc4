//! The bare FRI remote: the physical minimum of the FRI driver's UDP path. Per measurement it
//! waits as the driver does (the driver's own [`Link`]), decodes, mirrors the setpoint,
//! encodes and answers, and notes its two stamps; no iceoryx2, no controller, no handshake
//! (the KRC stays in monitor mode, where the driver's answer is the same mirror).

use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use fri_driver::codec::Cmd;
use fri_driver::driver::link::Link;
use fri_driver::driver::Mode;
use runtime::clock::now_ns;
use runtime::fri_timing::{Log, RemoteCycle};
use runtime::signals;

/// Answer every measurement until the KRC has been silent for `silence` after its first one,
/// or `startup` passed without any. Returns the log of the cycles answered.
pub fn bare_remote(
    link: &mut Link,
    capacity: usize,
    startup: Duration,
    silence: Duration,
) -> Result<Log<RemoteCycle>> {
    let mut log = Log::with_capacity(capacity);
    let started = Instant::now();
    let mut last_at: Option<Instant> = None;
    let mut cycle = 0usize;
    while !signals::stop_requested() {
        let Some(received) = link.receive()? else {
            match last_at {
                Some(at) if at.elapsed() > silence => break,
                None if started.elapsed() > startup => {
                    bail!("no FRI measurement within {:.0} s", startup.as_secs_f64())
                }
                _ => continue,
            }
        };
        last_at = Some(received.at);
        let msr = &received.msr;
        // The driver's mirror in its default (Cartesian) mode: the same flags and size.
        let mut cmd = Cmd {
            cmd_flags: Mode::Cartesian.flags(),
            jnt_pos: msr.joint_setpoint(),
            ..Cmd::default()
        };
        cmd.set_cart_frame(&msr.cmd_cart_frame());
        link.answer(msr, received.from, cmd)?;
        let answered_ns = now_ns();
        if let Some(record) = log.at(cycle) {
            *record = RemoteCycle {
                msr_seq: u64::from(msr.header.send_seq_count),
                received_ns: received.at_ns,
                answered_ns,
                ..RemoteCycle::default()
            };
        }
        cycle += 1;
    }
    Ok(log)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fri_driver::codec::{Msr, CMD_SIZE};
    use fri_driver::driver::link::Wait;
    use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};

    #[test]
    fn every_measurement_gets_its_mirror_and_the_silence_ends_the_loop() {
        let localhost = IpAddr::V4(Ipv4Addr::LOCALHOST);
        let mut link = Link::bind(SocketAddr::new(localhost, 0), Wait::Block, localhost).unwrap();
        let remote = link.local_addr().unwrap();
        let krc = UdpSocket::bind((localhost, 0)).unwrap();
        krc.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let sender = std::thread::spawn(move || {
            let mut answers = Vec::new();
            for seq in 1..=3u16 {
                let mut msr = Msr::default();
                msr.header.send_seq_count = seq;
                msr.cmd_jnt_pos = [0.25; 7];
                krc.send_to(&msr.to_bytes().unwrap(), remote).unwrap();
                let mut buf = [0u8; 2048];
                let (n, _) = krc.recv_from(&mut buf).unwrap();
                answers.push(Cmd::decode(&buf[..n]).unwrap());
            }
            answers
        });
        let log = bare_remote(
            &mut link,
            10,
            Duration::from_secs(5),
            Duration::from_millis(100),
        )
        .unwrap();
        let answers = sender.join().unwrap();
        assert_eq!(answers.len(), 3);
        assert!(answers.iter().all(|c| c.jnt_pos == [0.25; 7]));
        let refl: Vec<u16> = answers.iter().map(|c| c.header.refl_seq_count).collect();
        assert_eq!(refl, vec![1, 2, 3]);
        let seqs: Vec<u64> = log.records().iter().map(|r| r.msr_seq).collect();
        assert_eq!(seqs, vec![1, 2, 3]);
        assert!(log
            .records()
            .iter()
            .all(|r| r.answered_ns >= r.received_ns && r.received_ns > 0));
        assert_eq!(CMD_SIZE, 376);
    }

    #[test]
    fn a_remote_that_hears_nothing_gives_up() {
        let localhost = IpAddr::V4(Ipv4Addr::LOCALHOST);
        let mut link = Link::bind(SocketAddr::new(localhost, 0), Wait::Block, localhost).unwrap();
        let err = bare_remote(
            &mut link,
            1,
            Duration::from_millis(50),
            Duration::from_millis(50),
        )
        .unwrap_err();
        assert!(err.to_string().contains("no FRI measurement"), "{err}");
    }
}
