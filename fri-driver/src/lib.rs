//! KUKA LWR 4+ Fast Research Interface (FRI 1.x): wire codec, robot model, the driver that
//! puts the robot behind the push stack, and an emulator of the robot controller to test it.
//!
//! - [`codec`]: byte-exact, allocation-free encoding and decoding of the measurement (MSR)
//!   and command (CMD) datagrams, with helpers that turn the wire's reversed axis orders
//!   into natural ones.
//! - [`lwr`]: kinematic model of the 7-joint arm (forward kinematics, geometric Jacobian,
//!   damped least-squares inverse differential kinematics) and its joint limits.
//! - [`mounting`]: the robot base in the world and the tool on the flange.
//! - [`driver`]: the driver process, the stack's plant on the real robot.
//! - [`krc`]: emulator of the robot controller's side of the interface, deterministic at its
//!   core, with a loopback UDP runner.
//! - [`krc_sim`]: the emulator process, optionally with the simulated plant's physics world
//!   as its environment.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod codec;
pub mod driver;
pub mod krc;
pub mod krc_sim;
pub mod lwr;
pub mod mounting;
