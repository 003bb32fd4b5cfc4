//! What every process of the stack shares: typed iceoryx2 topics with their wake-up events,
//! the cyclic timer, the shape of a plant's loop, real-time setup, signal handling and
//! logging.
//!
//! Nothing here knows about pushing; it is the plumbing the plant, the controller and the
//! supervisor are built on.

pub mod clock;
pub mod fri_timing;
pub mod gate;
pub mod ipc;
pub mod logging;
pub mod paths;
pub mod plant;
pub mod protect;
pub mod rt;
pub mod service;
pub mod signals;
pub mod timing;
pub mod wait;

pub use clock::ClockMode;
