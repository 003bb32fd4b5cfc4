//! Behaviour of the KRC emulator, driven by a scripted remote with explicit time.

mod config;
mod environment;
mod faults;
mod handshake;
mod motion;
mod quality;
mod remote;
mod stats;
mod udp;
