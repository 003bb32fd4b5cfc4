//! KUKA LWR 4+ Fast Research Interface (FRI 1.x): wire codec and robot model.
//!
//! - [`codec`]: byte-exact, allocation-free encoding and decoding of the measurement (MSR)
//!   and command (CMD) datagrams, with helpers that turn the wire's reversed axis orders
//!   into natural ones.
//! - [`lwr`]: kinematic model of the 7-joint arm (forward kinematics, geometric Jacobian,
//!   damped least-squares inverse differential kinematics) and its joint limits.
//! - [`krc`]: emulator of the robot controller's side of the interface, deterministic at its
//!   core, with a loopback UDP runner.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod codec;
pub mod krc;
pub mod lwr;
