//! The FRI driver against the KRC emulator over real UDP on loopback, with the stack's topics
//! played by a probe. Each test runs a few hundred milliseconds of 1 ms cycles.

mod harness;
mod link;
mod motion;
mod processes;
