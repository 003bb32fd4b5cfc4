//! KUKA LWR 4+ Fast Research Interface (FRI 1.x): wire codec, robot model, the FRI contract
//! with the robot's KRL program, and the driver that puts the robot behind the push stack.
//!
//! - [`codec`]: byte-exact, allocation-free encoding and decoding of the measurement (MSR)
//!   and command (CMD) datagrams, with helpers that turn the wire's reversed axis orders
//!   into natural ones.
//! - [`protocol`]: the start/stop handshake with the KRL program, its strategies, fault
//!   codes and `$FRI_*` variables, defined once for the driver, the emulator and the KRL
//!   program (`krl/`).
//! - [`lwr`]: kinematic model of the 7-joint arm (forward kinematics, geometric Jacobian,
//!   damped least-squares inverse differential kinematics) and its joint limits.
//! - [`mounting`]: the robot base in the world and the tool on the flange.
//! - [`driver`]: the driver process, the stack's plant on the real robot.
//!
//! The emulator of the robot controller that the driver is tested against, and its `krc-sim`
//! process, are the `krc-emulator` crate (`emulator/`): the driver links no physics engine.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod codec;
pub mod driver;
pub mod lwr;
pub mod mounting;
pub mod protocol;
