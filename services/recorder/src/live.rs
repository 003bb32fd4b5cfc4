//! The live view: Foxglove's WebSocket server, with the very channels and messages of a
//! recording.
//!
//! It runs in the recorder's process, which only subscribes to the stack, on one thread of
//! its own (a single-worker tokio runtime); messages reach it from the recorder's writing
//! thread, never from the reading one. A slow or stalled viewer costs only its own queue
//! (Foxglove's server drops the oldest messages of a client that falls behind), so neither the
//! loop nor the recording waits for it.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::Arc;

use anyhow::{anyhow, Context as _, Result};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, WebSocketServer};

use crate::out::{Declaration, Out, Stamp};

/// Messages a viewer may fall behind by before its oldest are dropped: two seconds of every
/// topic at 1 kHz.
const BACKLOG: usize = 16_384;

/// A running live server.
pub(crate) struct LiveServer {
    channels: BTreeMap<Out, Arc<RawChannel>>,
    // The channels live as long as their context: it is held here.
    _context: Arc<Context>,
    address: SocketAddr,
    server: Option<foxglove::WebSocketServerHandle>,
    // Dropped last: the server's tasks run on it.
    runtime: Option<tokio::runtime::Runtime>,
}

impl LiveServer {
    /// Serve `declarations` on `address` (port 0: any free port).
    pub(crate) fn start(address: SocketAddr, declarations: &[(Out, Declaration)]) -> Result<Self> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("foxglove-live")
            .enable_all()
            .build()
            .context("cannot start the live view's thread")?;
        // A context of its own: nothing else in the process logs to these channels.
        let context = Context::new();
        let mut channels = BTreeMap::new();
        for (out, declaration) in declarations {
            let channel = ChannelBuilder::new(&declaration.topic)
                .context(&context)
                .schema(declaration.schema.clone())
                .message_encoding(&declaration.message_encoding)
                .metadata(declaration.metadata.clone())
                .build_raw()
                .map_err(|e| anyhow!("cannot declare {} live: {e}", declaration.topic))?;
            channels.insert(*out, channel);
        }
        let server = WebSocketServer::new()
            .name(format!("pushstack {}", env!("CARGO_PKG_VERSION")))
            .bind(address.ip().to_string(), address.port())
            .context(&context)
            .tokio_runtime(runtime.handle())
            .message_backlog_size(BACKLOG);
        let handle = runtime
            .block_on(server.start())
            .map_err(|e| anyhow!("cannot serve the live view on {address}: {e}"))?;
        let address = SocketAddr::new(address.ip(), handle.port());
        Ok(Self {
            channels,
            _context: context,
            address,
            server: Some(handle),
            runtime: Some(runtime),
        })
    }

    /// Where it listens.
    pub(crate) fn address(&self) -> SocketAddr {
        self.address
    }

    /// Send one message of channel `out` to the viewers that subscribed to it.
    pub(crate) fn write(&self, out: Out, stamp: Stamp, data: &[u8]) {
        if let Some(channel) = self.channels.get(&out) {
            channel.log_with_meta(
                data,
                PartialMetadata {
                    log_time: Some(stamp.log_time),
                },
            );
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let (Some(server), Some(runtime)) = (self.server.take(), self.runtime.take()) {
            // Close the viewers' connections properly, then end the thread.
            runtime.block_on(server.stop().wait());
            runtime.shutdown_background();
        }
    }
}
