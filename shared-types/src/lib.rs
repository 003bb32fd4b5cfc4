//! The contract between the processes of the push-manipulation stack: the zero-copy messages
//! and topic names, the typed views of the actions and their one mapping to the wire, and the
//! task and scene file schema. No process logic lives here.

pub mod actions;
pub mod messages;
pub mod schema;

pub use actions::*;
pub use messages::*;
