//! The KRC side of FRI 1.x as a state machine stepped once per cycle.
//!
//! Each cycle the owner calls [`KrcEmulator::make_measurement`] (or
//! [`KrcEmulator::make_datagram`]) at the cycle's start and sends the result, then passes
//! every datagram received before the next cycle to [`KrcEmulator::receive_command`].
//! Time is an argument of both, so the machine runs as fast as a test likes and always the
//! same way.
//!
//! An answer counts for the measurement it names in `reflSeqCount`, and only if it arrives
//! before the next measurement: that is when the KRC needs it. The command it carries is
//! applied at the start of the next cycle; the arm then moves towards it during that cycle.

use nalgebra::Isometry3;
use thiserror::Error;

use fri_driver::codec::{
    Cmd, CmdFlags, CodecError, InterfaceState, KrlData, Msr, Quality, Statistics, MSR_SIZE,
};
use fri_driver::lwr::{JointVector, N_JOINTS};
use fri_driver::protocol::Strategy;

use super::config::{ConfigError, Impedance, KrcConfig};
use super::fallback::Fallback;
use super::faults::XorShift64;
use super::motion::{follow, speed_caps};
use super::stats::LinkStats;

mod measurement;
mod modes;

/// `robot.power` with all seven drives powered, one bit per drive.
pub const DRIVES_POWERED: u16 = 0x7F;
/// Drive temperature reported for every joint, °C. The emulator has no thermal model.
pub const DRIVE_TEMPERATURE_C: f32 = 35.0;
/// Largest magnitude accepted for an injected wrench component, N or N·m: far beyond
/// anything the arm survives, and small enough to stay finite on the f32 wire.
pub const MAX_WRENCH: f64 = 1e6;

/// Why a received datagram was not used as an answer. Each is counted in [`Counters`].
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum RejectedCommand {
    /// Not a valid command datagram.
    #[error("malformed command datagram: {0}")]
    Malformed(CodecError),
    /// Lost by fault injection, as if it had never arrived.
    #[error("command datagram dropped by fault injection")]
    DroppedByFault,
    /// Names no measurement that is waiting for an answer: an old one, one already
    /// answered, or none sent yet.
    #[error("command answers measurement {refl_seq_count}, which is not awaiting an answer")]
    NotAwaited {
        /// The command's `reflSeqCount`.
        refl_seq_count: u16,
    },
    /// Arrived (with injected latency) after the cycle it answers had ended.
    #[error("command arrived {latency_s} s after its measurement, later than one cycle")]
    TooLate {
        /// Latency including injected latency, s.
        latency_s: f64,
    },
}

/// An injected wrench that cannot be reported.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
#[error("external wrench components must be finite and within ±{MAX_WRENCH}, got {0:?}")]
pub struct InvalidWrench(pub [f64; 6]);

/// Event counts since the emulator was built.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Measurements made.
    pub measurements: u64,
    /// Answers accepted in time.
    pub answers: u64,
    /// Datagrams that failed to decode.
    pub malformed: u64,
    /// Datagrams dropped by fault injection.
    pub dropped_by_fault: u64,
    /// Valid commands that answered no waiting measurement.
    pub not_awaited: u64,
    /// Valid commands that came too late.
    pub too_late: u64,
    /// Measurements damaged on the way out.
    pub corrupted_sent: u64,
    /// Measurements cut short on the way out.
    pub truncated_sent: u64,
    /// Times command mode was entered.
    pub command_entries: u64,
    /// Answers not executed because the drives were off.
    pub unpowered_answers: u64,
    /// Times the drives came back on.
    pub power_returns: u64,
}

/// How far the first command executed after the drives came back on asked the arm to go from
/// where it stood: what a remote that kept commanding while the power was off makes it jump.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PowerOnStep {
    /// The cycle it was executed in.
    pub cycle: u64,
    /// Distance of the commanded flange from the measured one, m.
    pub position_m: f64,
    /// Rotation between them, rad.
    pub rotation_rad: f64,
}

/// An encoded measurement ready to send, possibly damaged by fault injection.
#[derive(Clone, Copy, Debug)]
pub struct MsrDatagram {
    bytes: [u8; MSR_SIZE],
    len: usize,
    corrupted: bool,
    /// The measurement before any damage.
    pub msr: Msr,
}

impl MsrDatagram {
    /// The bytes to send.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }

    /// Whether fault injection damaged or shortened it.
    pub fn is_damaged(&self) -> bool {
        self.corrupted || self.len < MSR_SIZE
    }
}

/// The last measurement sent, until the next one closes its cycle.
#[derive(Clone, Copy, Debug)]
struct Awaiting {
    seq: u16,
    sent_at_s: f64,
    cycle: u64,
    /// Latency of the answer, once one has arrived in time.
    answered_after_s: Option<f64>,
}

/// What the start granted: the strategy and the flags it must keep.
#[derive(Clone, Copy, Debug)]
struct Granted {
    strategy: Strategy,
    flags: CmdFlags,
}

/// Emulated KRC with its KRL program and a stiff LWR 4+.
#[derive(Clone, Debug)]
pub struct KrcEmulator {
    config: KrcConfig,
    rng: XorShift64,
    caps: JointVector,
    cycle: u64,
    last_time_s: Option<f64>,

    send_seq: u16,
    refl_seq: u16,
    awaiting: Option<Awaiting>,
    last_latency_s: Option<f64>,
    answer: Option<Cmd>,
    stats: LinkStats,
    quality: Quality,
    good_streak: u32,

    state: InterfaceState,
    strategy: Strategy,
    granted: Option<Granted>,
    fault: Option<Fallback>,
    fallbacks: Vec<Fallback>,

    q: JointVector,
    /// `cmdJntPos`: the KRL interpolator's command. The emulated program never moves the
    /// arm itself, so this stays at the power-on pose and FRI's offset carries all motion.
    base: JointVector,
    /// `cmdJntPos + cmdJntPosFriOffset`.
    setpoint: JointVector,
    /// The setpoint one cycle earlier, to extrapolate over a missed answer.
    prev_setpoint: JointVector,
    cart_target: Option<Isometry3<f64>>,
    impedance: Impedance,
    wrench: [f64; 6],
    krl_out: KrlData,
    counters: Counters,
    /// The drives are off by fault injection this cycle.
    drives_cut: bool,
    /// The drives came back on and no command has been executed since.
    power_returned: bool,
    power_on_steps: Vec<PowerOnStep>,
}

impl KrcEmulator {
    /// An emulator in monitor mode with powered drives, at `config.initial_joints`.
    pub fn new(config: KrcConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let q = JointVector::from(config.initial_joints);
        Ok(KrcEmulator {
            rng: XorShift64::new(config.faults.seed),
            caps: speed_caps(config.speed_cap_scale),
            cycle: 0,
            last_time_s: None,
            send_seq: 0,
            refl_seq: 0,
            awaiting: None,
            last_latency_s: None,
            answer: None,
            stats: LinkStats::new(),
            quality: Quality::Unacceptable,
            good_streak: 0,
            state: InterfaceState::Monitor,
            strategy: config.strategy,
            granted: None,
            fault: None,
            fallbacks: Vec::new(),
            q,
            base: q,
            setpoint: q,
            prev_setpoint: q,
            cart_target: None,
            impedance: config.impedance,
            wrench: [0.0; 6],
            krl_out: KrlData::default(),
            counters: Counters::default(),
            drives_cut: false,
            power_returned: false,
            power_on_steps: Vec::new(),
            config,
        })
    }

    /// Starts a cycle at `now_s`: judges the previous cycle's answer, steps the state machine
    /// and the arm, and returns the measurement to send.
    ///
    /// Call once per cycle with non-decreasing times; a time that goes backwards (or is not
    /// finite) is treated as no time having passed.
    pub fn make_measurement(&mut self, now_s: f64) -> Msr {
        self.make_measurement_in(now_s, |_| None)
    }

    /// [`make_measurement`](Self::make_measurement) in an environment: once the arm has
    /// moved, `environment` gets its joint positions and may return the external wrench for
    /// that pose (as for [`set_external_wrench`](Self::set_external_wrench)). So the
    /// measurement reports pose and wrench of the same instant, as the KRC's torque sensors
    /// do. A wrench that `set_external_wrench` would refuse is ignored and the previous one
    /// kept.
    pub fn make_measurement_in<E>(&mut self, now_s: f64, environment: E) -> Msr
    where
        E: FnOnce(&[f64; N_JOINTS]) -> Option<[f64; 6]>,
    {
        let now_s = match self.last_time_s {
            Some(last) if !(now_s.is_finite() && now_s >= last) => last,
            None if !now_s.is_finite() => 0.0,
            _ => now_s,
        };
        let dt_s = self.last_time_s.map_or(0.0, |last| now_s - last);
        self.last_time_s = Some(now_s);

        self.close_previous_cycle();
        let was_cut = self.drives_cut;
        self.drives_cut = self
            .config
            .faults
            .drives_off
            .is_some_and(|cut| cut.covers(self.cycle));
        if was_cut && !self.drives_cut {
            self.counters.power_returns += 1;
            self.power_returned = true;
        }
        let answer = self.answer.take();
        match self.state {
            InterfaceState::Monitor => self.monitor_cycle(answer, now_s),
            InterfaceState::Command => self.command_cycle(answer, now_s),
        }
        // Without power the arm stands on its brakes.
        if self.fault.is_none() && !self.drives_cut {
            self.q = follow(&self.q, &self.setpoint, &self.caps, dt_s);
        }
        if let Some(wrench) = environment(&self.q.into()) {
            // Refused wrenches keep the previous one; the caller validates and reports.
            let _ = self.set_external_wrench(wrench);
        }

        let msr = self.build_measurement(now_s);
        self.awaiting = Some(Awaiting {
            seq: msr.header.send_seq_count,
            sent_at_s: now_s,
            cycle: self.cycle,
            answered_after_s: None,
        });
        self.cycle += 1;
        self.counters.measurements += 1;
        msr
    }

    /// [`make_measurement`](Self::make_measurement), encoded, with the configured damage to
    /// outgoing datagrams applied.
    pub fn make_datagram(&mut self, now_s: f64) -> Result<MsrDatagram, CodecError> {
        self.make_datagram_in(now_s, |_| None)
    }

    /// [`make_datagram`](Self::make_datagram) in an environment, as
    /// [`make_measurement_in`](Self::make_measurement_in).
    pub fn make_datagram_in<E>(
        &mut self,
        now_s: f64,
        environment: E,
    ) -> Result<MsrDatagram, CodecError>
    where
        E: FnOnce(&[f64; N_JOINTS]) -> Option<[f64; 6]>,
    {
        let cycle = self.cycle;
        let msr = self.make_measurement_in(now_s, environment);
        let mut bytes = msr.to_bytes()?;
        let faults = &self.config.faults;
        let corrupted = faults.corrupt_msr.fires(cycle, &mut self.rng);
        if corrupted {
            faults.corruption.apply(&mut bytes);
            self.counters.corrupted_sent += 1;
        }
        let len = if faults.truncate_msr.fires(cycle, &mut self.rng) {
            self.counters.truncated_sent += 1;
            faults.truncated_len
        } else {
            MSR_SIZE
        };
        Ok(MsrDatagram {
            bytes,
            len,
            corrupted,
            msr,
        })
    }

    /// Takes in a datagram received at `now_s`.
    ///
    /// A valid command that answers the last measurement in time becomes the command for
    /// the next cycle. Everything else is counted and ignored; the error says why.
    pub fn receive_command(&mut self, bytes: &[u8], now_s: f64) -> Result<(), RejectedCommand> {
        // The network loses the datagram before anything looks at it.
        let cycle = self.awaiting.map_or(self.cycle, |a| a.cycle);
        if self.config.faults.drop_answers.fires(cycle, &mut self.rng) {
            self.counters.dropped_by_fault += 1;
            return Err(RejectedCommand::DroppedByFault);
        }
        let cmd = Cmd::decode(bytes).map_err(|e| {
            self.counters.malformed += 1;
            RejectedCommand::Malformed(e)
        })?;
        self.refl_seq = cmd.header.send_seq_count;

        let refl_seq_count = cmd.header.refl_seq_count;
        let awaiting = match self.awaiting.as_mut() {
            Some(a) if a.seq == refl_seq_count && a.answered_after_s.is_none() => a,
            _ => {
                self.counters.not_awaited += 1;
                return Err(RejectedCommand::NotAwaited { refl_seq_count });
            }
        };
        let faults = &self.config.faults;
        let jitter_s = if faults.latency_jitter_s > 0.0 {
            faults.latency_jitter_s * self.rng.next_f64()
        } else {
            0.0
        };
        let latency_s = (now_s - awaiting.sent_at_s).max(0.0) + faults.added_latency_s + jitter_s;
        // NaN (from a non-finite time) counts as too late as well.
        if latency_s.is_nan() || latency_s >= self.config.cycle_time_s() {
            self.counters.too_late += 1;
            return Err(RejectedCommand::TooLate { latency_s });
        }
        awaiting.answered_after_s = Some(latency_s);
        self.answer = Some(cmd);
        self.counters.answers += 1;
        Ok(())
    }

    /// Sets the wrench the environment exerts on the flange: natural order
    /// `[Fx, Fy, Fz, Tx, Ty, Tz]` in the base frame, torques about the flange origin.
    ///
    /// It is reported as `estExtTcpFT` (in the configured frame) and, mapped through the
    /// transposed Jacobian, as `estExtJntTrq`. The stiff arm does not yield to it.
    pub fn set_external_wrench(&mut self, wrench: [f64; 6]) -> Result<(), InvalidWrench> {
        if wrench
            .iter()
            .all(|w| w.is_finite() && w.abs() <= MAX_WRENCH)
        {
            self.wrench = wrench;
            Ok(())
        } else {
            Err(InvalidWrench(wrench))
        }
    }

    /// The KRL variables `$FRI_TO_*` sent with every measurement. The handshake's own
    /// variables (see [`protocol`](fri_driver::protocol)) are overwritten each cycle.
    pub fn krl_out_mut(&mut self) -> &mut KrlData {
        &mut self.krl_out
    }

    /// The configuration.
    pub fn config(&self) -> &KrcConfig {
        &self.config
    }

    /// Monitor or command mode.
    pub fn state(&self) -> InterfaceState {
        self.state
    }

    /// Quality reported in the last measurement.
    pub fn quality(&self) -> Quality {
        self.quality
    }

    /// Statistics reported in the last measurement.
    pub fn statistics(&self) -> Statistics {
        self.stats.statistics()
    }

    /// Measurements made so far; the next one has this cycle number.
    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// Selected control strategy.
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    /// The first command executed after each return of the drives' power.
    pub fn power_on_steps(&self) -> &[PowerOnStep] {
        &self.power_on_steps
    }

    /// Whether the drives are powered (no fault pending, no power cut).
    pub fn drives_powered(&self) -> bool {
        self.fault.is_none() && !self.drives_cut
    }

    /// The fault pending acknowledgement, if any.
    pub fn pending_fault(&self) -> Option<&Fallback> {
        self.fault.as_ref()
    }

    /// Every fallback so far, oldest first.
    pub fn fallbacks(&self) -> &[Fallback] {
        &self.fallbacks
    }

    /// The most recent fallback.
    pub fn last_fallback(&self) -> Option<&Fallback> {
        self.fallbacks.last()
    }

    /// Records when the last measurement actually left, if later than the time it was made
    /// with: latencies then count from the send, not from the work done before it.
    pub fn mark_sent(&mut self, at_s: f64) {
        if let Some(a) = self.awaiting.as_mut() {
            if at_s.is_finite() && at_s > a.sent_at_s {
                a.sent_at_s = at_s;
            }
        }
    }

    /// When the last measurement left, s (as [`mark_sent`](Self::mark_sent) set it).
    pub fn last_sent_at_s(&self) -> Option<f64> {
        self.awaiting.map(|a| a.sent_at_s)
    }

    /// Latency of the answer to the measurement before the last one, the cycle the last
    /// [`make_measurement`](Self::make_measurement) closed (`None` if it was missed).
    pub fn last_answer_latency_s(&self) -> Option<f64> {
        self.last_latency_s
    }

    /// Event counts.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Measured joint positions, rad.
    pub fn joint_positions(&self) -> [f64; N_JOINTS] {
        self.q.into()
    }

    /// Joint setpoint `cmdJntPos + cmdJntPosFriOffset`, rad.
    pub fn joint_setpoint(&self) -> [f64; N_JOINTS] {
        self.setpoint.into()
    }

    /// Impedance in effect: commanded values while commanding with the matching flags,
    /// the configured defaults otherwise.
    pub fn active_impedance(&self) -> Impedance {
        self.impedance
    }

    fn close_previous_cycle(&mut self) {
        self.last_latency_s = self.awaiting.and_then(|a| a.answered_after_s);
        if let Some(done) = self.awaiting.take() {
            match done.answered_after_s {
                Some(latency_s) => self.stats.record_answer(latency_s),
                None => self.stats.record_miss(),
            }
        }
        self.quality = self
            .stats
            .quality(&self.config.quality, self.config.cycle_time_s());
        self.good_streak = if self.quality >= Quality::Ok {
            self.good_streak.saturating_add(1)
        } else {
            0
        };
    }
}
