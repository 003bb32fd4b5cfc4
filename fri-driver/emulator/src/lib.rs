//! Emulator of the KUKA robot controller (KRC) side of FRI 1.x, for testing remotes
//! without a robot, and [`sim`], the `krc-sim` process that runs it on loopback UDP,
//! optionally with the simulated plant's physics world as its environment.
//!
//! The core, [`KrcEmulator`], has no networking and no clock: it is stepped once per cycle
//! with an explicit time, so every behaviour can be tested deterministically. [`udp`] runs it
//! over a loopback UDP socket in real time.
//!
//! What it emulates:
//! - the link: sequence counters, statistics over the last 100 packets, quality levels
//!   from configurable thresholds ([`QualityThresholds`]);
//! - the KRL program's start/stop handshake, defined in [`fri_driver::protocol`];
//! - the interface's rules: command mode only after the handshake at good quality, with a
//!   mirrored setpoint; fallback to monitor mode with the drives stopped when quality falls
//!   below BAD, a joint limit or speed cap is violated, or `cmdFlags` or the strategy change
//!   while commanding. Every fallback keeps a [`FallbackReason`];
//! - a stiff LWR 4+: in joint position control the joints follow the command, in Cartesian
//!   impedance control the flange follows the commanded frame (damped least squares on the
//!   [`lwr`](fri_driver::lwr) model), always within the joint speed caps;
//! - injected faults ([`FaultConfig`]): lost answers, added latency, damaged measurements.
//!
//! Not emulated: joint impedance control, dynamics (mass matrix and gravity are zero), tools,
//! and the null-space command `JNTPOS` carries in Cartesian impedance control (the flange is
//! infinitely stiff there: it goes where it is commanded, within the joint speed caps).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod config;
mod emulator;
mod fallback;
mod faults;
mod motion;
pub mod sim;
mod stats;
pub mod udp;

pub use config::{
    CartMirrorReference, ConfigError, Impedance, KrcConfig, QualityLevel, QualityThresholds,
    TcpWrenchFrame, MAX_CYCLE_MS, MIN_CYCLE_MS,
};
pub use emulator::{
    Counters, InvalidWrench, KrcEmulator, MsrDatagram, PowerOnStep, RejectedCommand,
    DRIVES_POWERED, DRIVE_TEMPERATURE_C, MAX_WRENCH,
};
pub use fallback::{Fallback, FallbackReason};
pub use faults::{
    Corruption, FaultConfig, PowerCut, Schedule, XorShift64, CORRUPT_DATAGRAM_ID,
    CORRUPT_PACKET_SIZE,
};
// The contract the emulator plays the robot's side of.
pub use fri_driver::protocol::{describe_fault_code, quality_name, Grant, Request, Strategy};
pub use stats::STATS_WINDOW;
