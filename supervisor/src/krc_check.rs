//! `supervisor krc-check`: a look at a KUKA controller's FRI link before a run, in monitor mode
//! only.
//!
//! It binds the FRI port on the local address that routes to the KRC (the driver's own link
//! code: only the KRC's datagrams are read, others are counted), and answers every
//! measurement as KUKA's remote library does in monitor mode: the setpoint mirrored, the
//! start request low, no strategy requested. It never asks for command mode, so nothing it
//! sends can move the arm. A lowered start request is also how the KRL program's protocol
//! acknowledges a pending fault ([`fri_driver::protocol`]).
//!
//! Listening ([`listen`]) gathers an [`Observation`]; judging it ([`judge`]) is pure and gives
//! the [`Report`] with its problems, each with what to fix.

use std::fmt;
use std::net::{IpAddr, SocketAddr};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use fri_driver::codec::{Cmd, CmdFlags, ControlMode, InterfaceState, Msr, Quality};
use fri_driver::driver::commander::cycle_time;
use fri_driver::driver::config::local_address_toward;
use fri_driver::driver::link::{Link, Wait};
use fri_driver::driver::MotionLimits;
use fri_driver::lwr::{JOINT_LIMITS_DEG, N_JOINTS};
use fri_driver::protocol::{
    describe_fault_code, fault, quality_name, Grant, Request, DEFAULT_REMOTE_PORT,
};
use serde::Serialize;

/// Exit code of a healthy link.
pub const EXIT_HEALTHY: u8 = 0;
/// Exit code when a problem was found.
pub const EXIT_PROBLEM: u8 = crate::EXIT_TASK_FAILED;
/// Exit code when no measurement was heard (or the port could not be listened on).
pub const EXIT_NOTHING_HEARD: u8 = crate::EXIT_STARTUP;

/// How long the first measurement is waited for.
pub const FIRST_MEASUREMENT: Duration = Duration::from_secs(1);
/// A silence this long once measurements flow is a problem (the driver's link timeout).
const SILENCE: Duration = Duration::from_millis(500);
/// Measurements before the KRC's statistics (averaged over 100 packets) reflect the answers
/// of this check rather than the silence before it.
pub const WARM_UP: usize = 150;
/// Fraction of the cycles after the warm-up that may be below quality OK.
const BELOW_OK_ALLOWED: f64 = 0.05;
/// The estimated force at rest beyond which the load data are suspect, N.
const FORCE_AT_REST: f64 = 30.0;
/// Measured inter-arrival median against the announced cycle: beyond this ratio the
/// measurements do not arrive at the KRC's rate.
const ARRIVAL_RATIO: f64 = 1.5;
/// All seven drives powered, one bit per drive.
const ALL_DRIVES: u16 = 0x7F;

/// Command line of `supervisor krc-check`.
#[derive(Debug, Clone, clap::Args)]
pub struct KrcCheckArgs {
    /// The robot controller: ADDR or ADDR:PORT, PORT being where its FRI configuration sends
    /// the measurements on this computer (default 49938), e.g. 192.168.0.20:49938.
    #[arg(long, value_parser = parse_krc)]
    pub krc: SocketAddr,
    /// Local address to listen on (default: the one the routing table picks toward the KRC).
    #[arg(long)]
    pub bind: Option<IpAddr>,
    /// How long to watch the link once measurements flow, s.
    #[arg(long, default_value_t = 3.0, value_parser = crate::parse_seconds)]
    pub seconds: f64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `ADDR` or `ADDR:PORT` (IPv6 as `[ADDR]:PORT`), the port defaulting to FRI's.
pub fn parse_krc(text: &str) -> Result<SocketAddr, String> {
    if let Ok(ip) = text.parse::<IpAddr>() {
        return Ok(SocketAddr::new(ip, DEFAULT_REMOTE_PORT));
    }
    let (host, port) = text.rsplit_once(':').ok_or_else(|| {
        format!("`{text}` is not an address: give ADDR or ADDR:PORT, e.g. 192.168.0.20:49938")
    })?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let ip: IpAddr = host
        .parse()
        .map_err(|_| format!("`{host}` is not an IP address (give ADDR or ADDR:PORT)"))?;
    let port: u16 = port
        .parse()
        .ok()
        .filter(|p| *p != 0)
        .ok_or_else(|| format!("`{port}` is not a UDP port: must be a number in 1..=65535"))?;
    Ok(SocketAddr::new(ip, port))
}

/// What one measurement said, as far as the judgement needs it over time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Arrival, s after the first measurement.
    pub at_s: f64,
    /// The KRC's `sendSeqCount`.
    pub seq: u16,
    /// Interface state.
    pub state: InterfaceState,
    /// Link quality.
    pub quality: Quality,
}

impl Sample {
    fn of(msr: &Msr, at_s: f64) -> Self {
        Sample {
            at_s,
            seq: msr.header.send_seq_count,
            state: msr.intf.state,
            quality: msr.intf.quality,
        }
    }
}

/// Datagrams that came and were not measurements of the KRC.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Refused {
    /// Refused as malformed.
    pub malformed: u64,
    /// The newest malformed one's sender and why it was refused.
    pub last_malformed: Option<(SocketAddr, String)>,
    /// From other hosts than the KRC.
    pub foreign: u64,
    /// Those hosts.
    pub foreign_hosts: Vec<IpAddr>,
}

/// What listening to the KRC gathered.
#[derive(Debug, Clone)]
pub struct Observation {
    /// The KRC listened to.
    pub krc: IpAddr,
    /// The local address and port listened on.
    pub listened_on: SocketAddr,
    /// How long the first measurement was waited for, s.
    pub first_wait_s: f64,
    /// Every measurement answered, in arrival order.
    pub samples: Vec<Sample>,
    /// The first and the last measurement.
    pub first: Option<Msr>,
    /// The last measurement.
    pub last: Option<Msr>,
    /// Measurements passed over unanswered because a newer one was already waiting.
    pub skipped: u64,
    /// The longest gap between measurements, s.
    pub longest_silence_s: f64,
    /// What came and was refused.
    pub refused: Refused,
}

/// The answer to a measurement in monitor mode: the setpoint mirrored (joints, and the
/// measured frame), no strategy, the start request low.
pub fn monitor_answer(msr: &Msr) -> Cmd {
    let mut cmd = Cmd {
        cmd_flags: CmdFlags::JOINT_POSITION,
        jnt_pos: msr.joint_setpoint(),
        ..Cmd::default()
    };
    cmd.set_cart_frame(&msr.msr_cart_frame());
    Request {
        strategy: 0,
        start: false,
    }
    .write(&mut cmd.krl);
    cmd
}

/// Listens to the KRC: up to [`FIRST_MEASUREMENT`] for the first measurement, then for
/// `args.seconds`, answering each in monitor mode. Stops early when `stop` says so. `Err`
/// when the port cannot be bound.
pub fn listen(args: &KrcCheckArgs, stop: &dyn Fn() -> bool) -> Result<Observation> {
    let krc = args.krc.ip();
    let bind = match args.bind {
        Some(ip) => ip,
        None => local_address_toward(krc)?,
    };
    let mut link = Link::bind(SocketAddr::new(bind, args.krc.port()), Wait::Block, krc)?;
    let listened_on = link.local_addr()?;
    tracing::info!(
        "krc-check: listening on {listened_on} for the KRC at {krc} (monitor mode only)"
    );
    let started = Instant::now();
    let watch = Duration::from_secs_f64(args.seconds);
    let mut samples = Vec::new();
    let (mut first, mut last) = (None::<(Instant, Msr)>, None::<(Instant, Msr)>);
    let mut longest_silence = Duration::ZERO;
    while !stop() {
        let now = Instant::now();
        match first {
            None if now.duration_since(started) > FIRST_MEASUREMENT => break,
            Some((at, _)) if now.duration_since(at) > watch => break,
            _ => {}
        }
        let Some(received) = link.receive()? else {
            continue;
        };
        let (first_at, _) = *first.get_or_insert((received.at, received.msr));
        if let Some((previous, _)) = last {
            longest_silence = longest_silence.max(received.at.duration_since(previous));
        }
        link.answer(&received.msr, received.from, monitor_answer(&received.msr))
            .context("cannot answer the KRC")?;
        let at_s = received.at.duration_since(first_at).as_secs_f64();
        samples.push(Sample::of(&received.msr, at_s));
        last = Some((received.at, received.msr));
    }
    // A KRC that fell silent for good before the end.
    if let Some((at, _)) = last {
        longest_silence = longest_silence.max(at.elapsed().min(watch));
    }
    Ok(Observation {
        krc,
        listened_on,
        first_wait_s: FIRST_MEASUREMENT.as_secs_f64(),
        samples,
        first: first.map(|(_, m)| m),
        last: last.map(|(_, m)| m),
        skipped: link.skipped(),
        longest_silence_s: longest_silence.as_secs_f64(),
        refused: Refused {
            malformed: link.malformed(),
            last_malformed: link.last_refused().cloned(),
            foreign: link.foreign(),
            foreign_hosts: link.foreign_hosts(),
        },
    })
}

/// A problem found, and what to do about it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Problem {
    /// What is wrong.
    pub what: String,
    /// What to fix.
    pub fix: String,
}

fn problem(what: impl Into<String>, fix: impl Into<String>) -> Problem {
    Problem {
        what: what.into(),
        fix: fix.into(),
    }
}

/// The link as the KRC reports it and as it arrived.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkReport {
    /// `monitor` or `command`, at the end.
    pub state: String,
    /// Quality at the end.
    pub quality: String,
    /// Worst quality after the warm-up.
    pub worst_quality: String,
    /// Fraction of the cycles after the warm-up below OK.
    pub below_ok_fraction: f64,
    /// The command cycle the KRC announces (`desiredCmdSampleTime`), ms.
    pub cycle_ms: f64,
    /// The measurement cycle it announces (`desiredMsrSampleTime`), ms.
    pub msr_cycle_ms: f64,
    /// Measured inter-arrival median, ms.
    pub arrival_p50_ms: f64,
    /// Measured inter-arrival 99th percentile, ms.
    pub arrival_p99_ms: f64,
    /// Longest gap between measurements, ms.
    pub longest_gap_ms: f64,
    /// Measurements the KRC sent in the check that never arrived, by its sequence numbers.
    pub lost: u64,
    /// Answer rate (`intf.stat.answerRate`) at the end.
    pub answer_rate: f64,
    /// Mean answer latency as the KRC measures it, ms.
    pub latency_ms: f64,
    /// Answer jitter as the KRC measures it, ms.
    pub jitter_ms: f64,
    /// Miss rate (`intf.stat.missRate`) at the end.
    pub miss_rate: f64,
    /// Answers the KRC counted as missed during the check.
    pub missed_during_check: u64,
}

/// One joint against its limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointReport {
    /// 1..=7 (A1..A7).
    pub joint: usize,
    /// Measured position, degrees.
    pub position_deg: f64,
    /// The limit, ± degrees.
    pub limit_deg: f64,
    /// Distance left to the limit, degrees (negative beyond it).
    pub left_deg: f64,
    /// Within the driver's joint-limit margin (or beyond the limit).
    pub near_limit: bool,
}

/// The KRL handshake variables and what they mean.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandshakeReport {
    /// `$FRI_TO_BOOL[1]`: command mode granted.
    pub granted: bool,
    /// `$FRI_TO_INT[1]`: the strategy granted.
    pub granted_strategy: i32,
    /// `$FRI_TO_INT[2]` at the end.
    pub fault_code: u16,
    /// `$FRI_TO_INT[2]` in the first measurement.
    pub first_fault_code: u16,
    /// What it means.
    pub meaning: String,
}

/// The drives.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DrivesReport {
    /// `robot.power`, one bit per drive.
    pub power_word: u16,
    /// Drives powered.
    pub powered: u32,
    /// `robot.control`, as a name.
    pub control: String,
    /// `robot.error`.
    pub error: u16,
}

/// The KRC's estimated external wrench at the flange (`estExtTcpFT`), natural order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WrenchReport {
    /// Fx, Fy, Fz (N), then Tx, Ty, Tz (N·m).
    pub wrench: [f64; 6],
    /// |F|, N.
    pub force_n: f64,
    /// |T|, N·m.
    pub torque_nm: f64,
}

/// The judgement of a check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The KRC listened to.
    pub krc: String,
    /// Where.
    pub listened_on: String,
    /// Whether any measurement came.
    pub heard: bool,
    /// Measurements answered.
    pub measurements: usize,
    /// Passed over unanswered (this computer fell behind).
    pub skipped: u64,
    /// Seconds watched.
    pub seconds: f64,
    /// Datagrams refused as malformed.
    pub malformed: u64,
    /// The newest refused datagram: sender and why.
    pub last_malformed: Option<String>,
    /// Datagrams from other hosts.
    pub foreign: u64,
    /// Those hosts.
    pub foreign_hosts: Vec<String>,
    /// The link, if measurements came.
    pub link: Option<LinkReport>,
    /// The joints, if measurements came.
    pub joints: Vec<JointReport>,
    /// The wrench, if measurements came.
    pub wrench: Option<WrenchReport>,
    /// The drives, if measurements came.
    pub drives: Option<DrivesReport>,
    /// The KRL handshake, if measurements came.
    pub handshake: Option<HandshakeReport>,
    /// What is wrong, with what to fix.
    pub problems: Vec<Problem>,
    /// The verdict line.
    pub verdict: String,
}

impl Report {
    /// The process exit code: 0 healthy, 1 a problem, 3 nothing heard.
    pub fn exit_code(&self) -> u8 {
        if !self.heard {
            EXIT_NOTHING_HEARD
        } else if self.problems.is_empty() {
            EXIT_HEALTHY
        } else {
            EXIT_PROBLEM
        }
    }
}

/// The value at quantile `q` (0..=1) of `values`, 0 when empty.
pub fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let index = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[index.min(sorted.len() - 1)]
}

/// Judges an observation.
pub fn judge(obs: &Observation) -> Report {
    let mut problems = Vec::new();
    let refused = &obs.refused;
    let mut report = Report {
        krc: obs.krc.to_string(),
        listened_on: obs.listened_on.to_string(),
        heard: false,
        measurements: obs.samples.len(),
        skipped: obs.skipped,
        seconds: obs.samples.last().map_or(0.0, |s| s.at_s),
        malformed: refused.malformed,
        last_malformed: refused
            .last_malformed
            .as_ref()
            .map(|(from, why)| format!("{from}: {why}")),
        foreign: refused.foreign,
        foreign_hosts: refused
            .foreign_hosts
            .iter()
            .map(|h| h.to_string())
            .collect(),
        link: None,
        joints: Vec::new(),
        wrench: None,
        drives: None,
        handshake: None,
        problems: Vec::new(),
        verdict: String::new(),
    };
    let (Some(first), Some(last)) = (&obs.first, &obs.last) else {
        report.problems = vec![nothing_heard(obs)];
        report.verdict = format!(
            "NOTHING HEARD: no FRI measurement from the KRC at {} within {:.1} s",
            obs.krc, obs.first_wait_s
        );
        return report;
    };
    report.heard = true;
    let (link, link_problems) = judge_link(obs, first, last);
    problems.extend(link_problems);
    report.link = Some(link);
    let margin_deg = MotionLimits::DEFAULT.joint_limit_margin_rad.to_degrees();
    let (joints, joint_problems) = judge_joints(&last.msr_jnt_pos.map(f64::from), margin_deg);
    problems.extend(joint_problems);
    report.joints = joints;
    let (wrench, wrench_problem) = judge_wrench(&last.est_ext_tcp_ft_natural());
    problems.extend(wrench_problem);
    report.wrench = Some(wrench);
    let (drives, drives_problem) = judge_drives(last);
    problems.extend(drives_problem);
    report.drives = Some(drives);
    let (handshake, handshake_problems) = judge_handshake(first, last, report.seconds);
    problems.extend(handshake_problems);
    report.handshake = Some(handshake);
    report.verdict = match problems.len() {
        0 => "HEALTHY: the link and the arm are ready for `supervisor run --plant fri`".into(),
        1 => "1 PROBLEM: fix it before a run".into(),
        n => format!("{n} PROBLEMS: fix them before a run"),
    };
    report.problems = problems;
    report
}

/// What to check when nothing was heard.
pub fn nothing_heard(obs: &Observation) -> Problem {
    let port = obs.listened_on.port();
    let local = obs.listened_on.ip();
    let mut what = format!(
        "no FRI measurement from the KRC at {} reached {} within {:.1} s",
        obs.krc, obs.listened_on, obs.first_wait_s
    );
    let refused = &obs.refused;
    if let Some((from, why)) = &refused.last_malformed {
        what.push_str(&format!(
            "; {} datagram(s) came and were refused as malformed, the latest from {from}: {why} \
             (is the sender a KRC running FRI 1.x?)",
            refused.malformed
        ));
    }
    if refused.foreign > 0 {
        let hosts: Vec<String> = refused
            .foreign_hosts
            .iter()
            .map(|h| h.to_string())
            .collect();
        what.push_str(&format!(
            "; {} datagram(s) came from other hosts ({}) and were ignored: only the KRC at {} \
             is listened to (is --krc the KRC's address?)",
            refused.foreign,
            hosts.join(", "),
            obs.krc
        ));
    }
    if refused.malformed == 0 && refused.foreign == 0 {
        what.push_str("; no datagram arrived at all");
    }
    problem(
        what,
        format!(
            "check the KRC's FRI configuration: its remote address must be this computer's \
             {local} and its port {port}; that the KRL program has opened FRI (friOpen, \
             pushstack_fri running); the network interface toward {} (cable, link up, an \
             address on the KRC's subnet, `ip route get {}`); and that no firewall on this \
             computer drops UDP port {port} (`sudo nft list ruleset`, `sudo iptables -L`)",
            obs.krc, obs.krc
        ),
    )
}

fn judge_link(obs: &Observation, first: &Msr, last: &Msr) -> (LinkReport, Vec<Problem>) {
    let mut problems = Vec::new();
    let samples = &obs.samples;
    let after = if samples.len() > WARM_UP {
        &samples[WARM_UP..]
    } else {
        &samples[samples.len() - 1..]
    };
    let below_ok = after.iter().filter(|s| s.quality < Quality::Ok).count();
    let below_ok_fraction = below_ok as f64 / after.len() as f64;
    let worst = after
        .iter()
        .map(|s| s.quality)
        .min()
        .unwrap_or(last.intf.quality);
    let intervals: Vec<f64> = samples.windows(2).map(|w| w[1].at_s - w[0].at_s).collect();
    let sent: u64 = samples
        .windows(2)
        .map(|w| u64::from(w[1].seq.wrapping_sub(w[0].seq)))
        .sum::<u64>()
        + 1;
    let lost = sent.saturating_sub(samples.len() as u64 + obs.skipped);
    let stat = &last.intf.stat;
    let link = LinkReport {
        state: state_name(last.intf.state).into(),
        quality: quality_name(last.intf.quality).into(),
        worst_quality: quality_name(worst).into(),
        below_ok_fraction,
        cycle_ms: f64::from(last.intf.desired_cmd_sample_time) * 1e3,
        msr_cycle_ms: f64::from(last.intf.desired_msr_sample_time) * 1e3,
        arrival_p50_ms: percentile(&intervals, 0.5) * 1e3,
        arrival_p99_ms: percentile(&intervals, 0.99) * 1e3,
        longest_gap_ms: obs.longest_silence_s * 1e3,
        lost,
        answer_rate: f64::from(stat.answer_rate),
        latency_ms: f64::from(stat.latency) * 1e3,
        jitter_ms: f64::from(stat.jitter) * 1e3,
        miss_rate: f64::from(stat.miss_rate),
        missed_during_check: u64::from(
            stat.miss_counter
                .saturating_sub(first.intf.stat.miss_counter),
        ),
    };
    if last.intf.quality < Quality::Ok || below_ok_fraction > BELOW_OK_ALLOWED {
        problems.push(problem(
            format!(
                "communication quality {} at the end, below OK in {:.1}% of the cycles after the \
                 first {WARM_UP} (answer rate {:.2}, latency {:.3} ms, jitter {:.3} ms as the KRC \
                 measures them): the KRC would refuse or drop command mode",
                link.quality,
                below_ok_fraction * 100.0,
                link.answer_rate,
                link.latency_ms,
                link.jitter_ms
            ),
            "give the robot a network interface of its own (a direct cable, no switch, no other \
             traffic), run this computer on a real-time kernel (PREEMPT_RT) with CPU power \
             saving off, keep other load off it, then check again",
        ));
    }
    match cycle_time(last) {
        None => problems.push(problem(
            format!(
                "the KRC announces a cycle time of {:.3} ms, outside 1..100 ms",
                link.cycle_ms
            ),
            "check the cycle time given to friOpen in the KRL program (pushstack_fri.dat, CYCLE_MS)",
        )),
        Some(cycle_s) if intervals.len() >= 10 => {
            let ratio = link.arrival_p50_ms / (cycle_s * 1e3);
            if !(1.0 / ARRIVAL_RATIO..=ARRIVAL_RATIO).contains(&ratio) {
                problems.push(problem(
                    format!(
                        "measurements arrive every {:.3} ms (median), but the KRC announces a \
                         cycle of {:.3} ms",
                        link.arrival_p50_ms,
                        cycle_s * 1e3
                    ),
                    "datagrams are lost or held up on the way: connect the robot by a direct \
                     cable to an interface of its own, and check its link speed and errors \
                     (`ip -s link`)",
                ));
            }
        }
        Some(_) => {}
    }
    if obs.longest_silence_s > SILENCE.as_secs_f64() {
        problems.push(problem(
            format!(
                "the KRC fell silent for {:.0} ms during the check",
                obs.longest_silence_s * 1e3
            ),
            "the KRL program closed FRI, the KRC stopped, or the network dropped out: check the \
             pendant's messages and the cable",
        ));
    }
    (link, problems)
}

fn state_name(state: InterfaceState) -> &'static str {
    match state {
        InterfaceState::Monitor => "monitor",
        InterfaceState::Command => "command",
    }
}

/// Each joint against the LWR 4+ limits; those within `margin_deg` of theirs are flagged.
pub fn judge_joints(q_rad: &[f64; N_JOINTS], margin_deg: f64) -> (Vec<JointReport>, Vec<Problem>) {
    let joints: Vec<JointReport> = q_rad
        .iter()
        .zip(JOINT_LIMITS_DEG)
        .enumerate()
        .map(|(i, (&q, limit))| {
            let position_deg = q.to_degrees();
            let left_deg = limit - position_deg.abs();
            JointReport {
                joint: i + 1,
                position_deg,
                limit_deg: limit,
                left_deg,
                near_limit: left_deg <= margin_deg || !q.is_finite(),
            }
        })
        .collect();
    let problems = joints
        .iter()
        .filter(|j| j.near_limit)
        .map(|j| {
            problem(
                format!(
                    "joint A{} at {:.1}° is {} its limit of ±{:.0}° ({:.1}° left, the driver \
                     keeps {margin_deg:.1}°)",
                    j.joint,
                    j.position_deg,
                    if j.left_deg < 0.0 { "beyond" } else { "near" },
                    j.limit_deg,
                    j.left_deg
                ),
                format!(
                    "jog A{} toward the middle of its range before a run (the driver stops \
                     short of the margin, the KRC stops the arm at the limit)",
                    j.joint
                ),
            )
        })
        .collect();
    (joints, problems)
}

/// The estimated wrench; a large force with the arm at rest means wrong load data or a
/// touching tool.
pub fn judge_wrench(wrench: &[f64; 6]) -> (WrenchReport, Option<Problem>) {
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let report = WrenchReport {
        wrench: *wrench,
        force_n: norm(&wrench[..3]),
        torque_nm: norm(&wrench[3..]),
    };
    let bad = !(report.force_n.is_finite() && report.force_n <= FORCE_AT_REST);
    let found = bad.then(|| {
        problem(
            format!(
                "the KRC estimates an external force of {:.1} N at the flange with the arm held \
                 still",
                report.force_n
            ),
            "check that nothing touches the tool and that the KRC's load data for the tool \
             (mass, centre of mass) are right, then check again",
        )
    });
    (report, found)
}

/// The drives' power and the KRC's error word.
pub fn judge_drives(msr: &Msr) -> (DrivesReport, Option<Problem>) {
    let power = msr.robot.power;
    let control = match msr.robot.control_mode() {
        Some(ControlMode::JointPosition) => "joint position (10)".to_string(),
        Some(ControlMode::CartesianImpedance) => "Cartesian impedance (20)".to_string(),
        Some(ControlMode::JointImpedance) => "joint impedance (30)".to_string(),
        Some(ControlMode::Other) => "none of FRI's".to_string(),
        None => format!("unknown ({})", msr.robot.control),
    };
    let report = DrivesReport {
        power_word: power,
        powered: (power & ALL_DRIVES).count_ones(),
        control,
        error: msr.robot.error,
    };
    let found = (power & ALL_DRIVES != ALL_DRIVES).then(|| {
        let fault = Grant::read(&msr.krl).fault_code;
        let why = if fault != fault::NONE {
            format!(
                "; the KRL program reports fault {fault} ({}), which switches them off until \
                 it is acknowledged",
                describe_fault_code(fault)
            )
        } else {
            String::new()
        };
        problem(
            format!(
                "drives off: {} of 7 powered (robot.power 0x{power:04x}){why}",
                report.powered
            ),
            "switch the drives on at the KRC (T1: hold the enabling switch; AUT: drives on), \
             acknowledge the messages on the pendant, then check again",
        )
    });
    (report, found)
}

/// The KRL handshake, from the first and the last measurement's `$FRI_TO_*` variables.
pub fn judge_handshake(first: &Msr, last: &Msr, watched_s: f64) -> (HandshakeReport, Vec<Problem>) {
    let grant = Grant::read(&last.krl);
    let first_fault = Grant::read(&first.krl).fault_code;
    let mut problems = Vec::new();
    let commanding = last.intf.state == InterfaceState::Command;
    let meaning = if commanding {
        problems.push(problem(
            format!(
                "the KRC is in command mode (strategy {} granted): another remote commands the \
                 robot",
                grant.strategy
            ),
            "stop the other remote before a run; krc-check never requests command mode",
        ));
        "command mode: another remote is commanding".to_string()
    } else if grant.started || grant.strategy != 0 {
        problems.push(problem(
            format!(
                "the KRL program reports command mode granted ($FRI_TO_BOOL[1] {}, \
                 $FRI_TO_INT[1] {}) while FRI is in monitor mode",
                krl_bool(grant.started),
                grant.strategy
            ),
            "restart pushstack_fri on the KRC: another program, or one stopped in the middle of \
             a run, left these variables set",
        ));
        "inconsistent: a grant reported in monitor mode".to_string()
    } else if grant.fault_code != fault::NONE {
        problems.push(problem(
            format!(
                "fault {} ({}) still pending after {watched_s:.1} s of a lowered start request",
                grant.fault_code,
                describe_fault_code(grant.fault_code)
            ),
            "the KRL program does not acknowledge it: is pushstack_fri running its loop? Check \
             the pendant's messages, and restart the program",
        ));
        "a fault is pending and not acknowledged".to_string()
    } else {
        let acknowledged = if first_fault != fault::NONE {
            format!(
                " (fault {first_fault}, {}, was pending and was acknowledged by the lowered start \
                 request)",
                describe_fault_code(first_fault)
            )
        } else {
            String::new()
        };
        format!(
            "FRI open in monitor mode, nothing granted, no fault: the KRL program is ready for a \
             start request{acknowledged}; a measurement cannot show that its loop runs, \
             `supervisor run --plant fri --dry-run` goes through the whole handshake"
        )
    };
    let report = HandshakeReport {
        granted: grant.started,
        granted_strategy: grant.strategy,
        fault_code: grant.fault_code,
        first_fault_code: first_fault,
        meaning,
    };
    (report, problems)
}

fn krl_bool(b: bool) -> &'static str {
    if b {
        "TRUE"
    } else {
        "FALSE"
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "krc-check: the KRC at {}, listened to on {} (monitor mode only)",
            self.krc, self.listened_on
        )?;
        let refused = match (self.malformed, self.foreign) {
            (0, 0) => "none refused".to_string(),
            (m, n) => format!(
                "{m} refused as malformed{}, {n} from other hosts{}",
                self.last_malformed
                    .as_ref()
                    .map_or(String::new(), |l| format!(" (latest {l})")),
                if self.foreign_hosts.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", self.foreign_hosts.join(", "))
                }
            ),
        };
        writeln!(
            f,
            "  measurements:  {} in {:.1} s ({} passed over), {refused}",
            self.measurements, self.seconds, self.skipped
        )?;
        if let Some(l) = &self.link {
            writeln!(
                f,
                "  FRI interface: {} mode, quality {} (worst {} after the first {WARM_UP} \
                 cycles, below OK in {:.1}% of them)",
                l.state,
                l.quality,
                l.worst_quality,
                l.below_ok_fraction * 100.0
            )?;
            writeln!(
                f,
                "  cycle time:    {:.3} ms (measurement header; msr {:.3} ms); arrivals p50 \
                 {:.3} ms, p99 {:.3} ms, longest gap {:.1} ms, {} lost",
                l.cycle_ms,
                l.msr_cycle_ms,
                l.arrival_p50_ms,
                l.arrival_p99_ms,
                l.longest_gap_ms,
                l.lost
            )?;
            writeln!(
                f,
                "  answers (KRC): rate {:.2}, latency {:.3} ms, jitter {:.3} ms, miss rate {:.3}, \
                 {} missed during the check",
                l.answer_rate, l.latency_ms, l.jitter_ms, l.miss_rate, l.missed_during_check
            )?;
        }
        if let Some(d) = &self.drives {
            writeln!(
                f,
                "  drives:        {} of 7 powered (robot.power 0x{:04x}), control {}, robot.error {}",
                d.powered, d.power_word, d.control, d.error
            )?;
        }
        if let Some(w) = &self.wrench {
            let [fx, fy, fz, tx, ty, tz] = w.wrench;
            writeln!(
                f,
                "  wrench:        estExtTcpFT F ({fx:.2}, {fy:.2}, {fz:.2}) N, |F| {:.2} N; \
                 T ({tx:.3}, {ty:.3}, {tz:.3}) N·m",
                w.force_n
            )?;
        }
        if !self.joints.is_empty() {
            writeln!(f, "  joints:        position, limit, left")?;
            for j in &self.joints {
                writeln!(
                    f,
                    "    A{} {:8.2}°  ±{:.0}°  {:6.2}°{}",
                    j.joint,
                    j.position_deg,
                    j.limit_deg,
                    j.left_deg,
                    if j.near_limit { "  NEAR LIMIT" } else { "" }
                )?;
            }
        }
        if let Some(h) = &self.handshake {
            writeln!(
                f,
                "  KRL handshake: $FRI_TO_BOOL[1] {}, $FRI_TO_INT[1] {}, $FRI_TO_INT[2] {}: {}",
                krl_bool(h.granted),
                h.granted_strategy,
                h.fault_code,
                h.meaning
            )?;
        }
        write!(f, "verdict: {}", self.verdict)?;
        for p in &self.problems {
            write!(f, "\n  - {}\n    fix: {}", p.what, p.fix)?;
        }
        Ok(())
    }
}

/// `supervisor krc-check`: listen, judge, print; the exit code.
pub fn main_with(args: KrcCheckArgs) -> std::process::ExitCode {
    runtime::logging::init("supervisor");
    runtime::signals::install();
    let observation = match listen(&args, &runtime::signals::stop_requested) {
        Ok(observation) => observation,
        Err(e) => {
            eprintln!("error: {e:#}");
            return std::process::ExitCode::from(EXIT_NOTHING_HEARD);
        }
    };
    let report = judge(&observation);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
    } else {
        println!("{report}");
    }
    std::process::ExitCode::from(report.exit_code())
}

#[cfg(test)]
mod tests {
    use super::*;
    use fri_driver::codec::Statistics;

    fn healthy_msr(seq: u16) -> Msr {
        let mut msr = Msr::default();
        msr.header.send_seq_count = seq;
        msr.intf.state = InterfaceState::Monitor;
        msr.intf.quality = Quality::Perfect;
        msr.intf.desired_cmd_sample_time = 0.001;
        msr.intf.desired_msr_sample_time = 0.001;
        msr.intf.stat = Statistics {
            answer_rate: 1.0,
            latency: 0.0001,
            jitter: 0.00001,
            miss_rate: 0.0,
            miss_counter: 3,
        };
        msr.robot.power = ALL_DRIVES;
        msr.robot.control = ControlMode::JointPosition.to_wire();
        msr.msr_jnt_pos = [0.1, 0.5, 0.0, -1.5, 0.0, 1.0, 0.0];
        msr
    }

    fn observation(last: Msr, cycles: usize) -> Observation {
        let samples = (0..cycles)
            .map(|i| Sample {
                at_s: i as f64 * 0.001,
                seq: i as u16,
                ..Sample::of(&last, 0.0)
            })
            .collect();
        Observation {
            krc: "192.168.0.20".parse().unwrap(),
            listened_on: "192.168.0.7:49938".parse().unwrap(),
            first_wait_s: 1.0,
            samples,
            first: Some(healthy_msr(0)),
            last: Some(last),
            skipped: 0,
            longest_silence_s: 0.001,
            refused: Refused::default(),
        }
    }

    #[test]
    fn a_krc_address_takes_an_optional_port() {
        assert_eq!(
            parse_krc("192.168.0.20"),
            Ok("192.168.0.20:49938".parse().unwrap())
        );
        assert_eq!(
            parse_krc("10.0.0.1:50001"),
            Ok("10.0.0.1:50001".parse().unwrap())
        );
        assert_eq!(parse_krc("[::1]:50001"), Ok("[::1]:50001".parse().unwrap()));
        assert_eq!(parse_krc("::1"), Ok("[::1]:49938".parse().unwrap()));
        let bad_port = parse_krc("10.0.0.1:99999").unwrap_err();
        assert!(bad_port.contains("`99999` is not a UDP port"), "{bad_port}");
        assert!(parse_krc("10.0.0.1:0").is_err());
        assert!(parse_krc("robot:1")
            .unwrap_err()
            .contains("not an IP address"));
        assert!(parse_krc("robot")
            .unwrap_err()
            .contains("ADDR or ADDR:PORT"));
    }

    #[test]
    fn a_healthy_link_has_no_problem_and_says_what_the_krl_program_waits_for() {
        let report = judge(&observation(healthy_msr(2999), 3000));
        assert_eq!(report.problems, vec![], "{report}");
        assert_eq!(report.exit_code(), EXIT_HEALTHY);
        let text = report.to_string();
        assert!(text.contains("quality PERFECT"), "{text}");
        assert!(text.contains("ready for a start request"), "{text}");
        assert!(text.contains("verdict: HEALTHY"), "{text}");
        let link = report.link.unwrap();
        assert!((link.arrival_p50_ms - 1.0).abs() < 1e-6);
        assert_eq!((link.lost, link.missed_during_check), (0, 0));
    }

    #[test]
    fn a_bad_quality_names_the_network_and_the_kernel() {
        let mut msr = healthy_msr(2999);
        msr.intf.quality = Quality::Bad;
        let report = judge(&observation(msr, 3000));
        assert_eq!(report.exit_code(), EXIT_PROBLEM);
        assert_eq!(report.problems.len(), 1, "{report}");
        assert!(report.problems[0].fix.contains("real-time kernel"));
        assert!(report.problems[0]
            .fix
            .contains("network interface of its own"));
    }

    #[test]
    fn drives_off_and_a_pending_fault_are_named() {
        let mut msr = healthy_msr(2999);
        msr.robot.power = 0;
        Grant {
            fault_code: fault::QUALITY_TOO_LOW,
            ..Grant::default()
        }
        .write(&mut msr.krl);
        let report = judge(&observation(msr, 3000));
        let text = report.to_string();
        assert_eq!(report.problems.len(), 2, "{text}");
        assert!(text.contains("drives off: 0 of 7 powered"), "{text}");
        assert!(text.contains("switch the drives on"), "{text}");
        assert!(text.contains("fault 1 (communication quality fell below BAD) still pending"));
    }

    #[test]
    fn a_joint_within_the_margin_of_its_limit_is_flagged() {
        let mut q = [0.0; N_JOINTS];
        q[3] = (-119.0f64).to_radians();
        q[5] = 121.0f64.to_radians();
        let (joints, problems) = judge_joints(&q, 2.0);
        assert!(joints[3].near_limit && joints[5].near_limit && !joints[0].near_limit);
        assert_eq!(problems.len(), 2);
        assert!(
            problems[0].what.contains("A4 at -119.0° is near"),
            "{:?}",
            problems[0]
        );
        assert!(problems[1].what.contains("beyond"), "{:?}", problems[1]);
        assert!(problems[0].fix.contains("jog A4"));
    }

    #[test]
    fn command_mode_or_a_stale_grant_is_a_problem() {
        let mut msr = healthy_msr(1);
        msr.intf.state = InterfaceState::Command;
        let (_, problems) = judge_handshake(&healthy_msr(0), &msr, 3.0);
        assert!(problems[0].what.contains("another remote"));
        let mut msr = healthy_msr(1);
        Grant {
            started: true,
            strategy: 20,
            fault_code: 0,
        }
        .write(&mut msr.krl);
        let (_, problems) = judge_handshake(&healthy_msr(0), &msr, 3.0);
        assert!(problems[0].fix.contains("restart pushstack_fri"));
    }

    #[test]
    fn measurements_at_another_rate_than_announced_are_named() {
        let mut obs = observation(healthy_msr(2999), 3000);
        for (i, s) in obs.samples.iter_mut().enumerate() {
            s.at_s = i as f64 * 0.004;
        }
        let report = judge(&obs);
        assert!(
            report.problems[0].what.contains("arrive every 4.000 ms"),
            "{report}"
        );
    }

    #[test]
    fn silence_names_what_to_check_and_what_was_refused() {
        let obs = Observation {
            first: None,
            last: None,
            samples: Vec::new(),
            refused: Refused {
                malformed: 0,
                last_malformed: None,
                foreign: 12,
                foreign_hosts: vec!["127.0.0.1".parse().unwrap()],
            },
            ..observation(healthy_msr(0), 0)
        };
        let report = judge(&obs);
        assert_eq!(report.exit_code(), EXIT_NOTHING_HEARD);
        let text = report.to_string();
        assert!(text.contains("NOTHING HEARD"), "{text}");
        assert!(
            text.contains("12 datagram(s) came from other hosts (127.0.0.1)"),
            "{text}"
        );
        assert!(
            text.contains("FRI configuration") && text.contains("firewall"),
            "{text}"
        );
    }

    #[test]
    fn the_monitor_answer_mirrors_and_never_requests_the_start() {
        let mut msr = healthy_msr(5);
        msr.cmd_jnt_pos = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7];
        msr.cmd_jnt_pos_fri_offset = [0.01; 7];
        let cmd = monitor_answer(&msr);
        assert_eq!(cmd.jnt_pos, msr.joint_setpoint());
        assert_eq!(
            Request::read(&cmd.krl),
            Request {
                strategy: 0,
                start: false
            }
        );
    }
}
