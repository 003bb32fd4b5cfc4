//! The latency bench of the stack.
//!
//! `supervisor bench` runs the real stack in realtime mode with per-cycle timestamps, then the
//! same loop shape without the stack, to tell the stack's cost from the machine's:
//!
//! - [`baseline::timer_loop`]: a bare 1 kHz timer loop with the plant's real-time settings,
//!   the platform's limit for the plant's wake-up;
//! - [`baseline::initiator`] / [`baseline::responder`] over iceoryx2: two processes
//!   exchanging the stack's messages through the stack's ports with the same wait strategy,
//!   two bare hops per cycle;
//! - the same over UDP on loopback ([`udp::Udp`]), the transport the stack does not use.
//!
//! With a service beside the loop (`--foxglove`, `--ros2`), [`beside`] compares the stack
//! with it against the stack alone, in alternate runs.
//!
//! [`analysis`] turns the timestamps into [`stats::Histogram`]s, [`report`] into the table,
//! the ratios and the targets.

pub mod analysis;
pub mod baseline;
pub mod beside;
pub mod fri;
pub mod fri_remote;
pub mod fri_report;
pub mod load;
pub mod report;
pub mod spread;
pub mod stats;
pub mod udp;
