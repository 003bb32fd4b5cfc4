//! The contract between the processes of the push-manipulation stack: the zero-copy messages
//! and topic names, and the task and scene file schema. No process logic lives here.

pub mod messages;
pub mod schema;

pub use messages::*;
