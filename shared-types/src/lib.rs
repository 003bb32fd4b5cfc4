//! The contract between the processes of the push-manipulation stack: the zero-copy messages
//! and topic names, their one description (from which every other form of a message is
//! derived), the typed views of the actions and their one mapping to the wire, and the task
//! and scene file schema, the sweep file, and the robot file. No process logic lives here.

// The derive names this crate by its path, inside it as everywhere else.
extern crate self as shared_types;

pub mod actions;
pub mod describe;
pub mod messages;
pub mod robot;
pub mod schema;
pub mod sweep;

pub use actions::*;
pub use messages::*;
