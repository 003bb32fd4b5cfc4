//! The recording loop: drain every topic every few milliseconds, hand the samples to a writer
//! thread, stop on request or at the plant's last state.
//!
//! The recorder is only ever a subscriber. The publishers use safe overflow and never wait for
//! it, so however slow it is, the 1 kHz loop is not. What it must avoid is losing samples:
//! the cyclic topics are opened with the deepest buffer ([`MAX_BUFFER`]), and the thread that
//! reads them does nothing else (JSON, compression and disk writes happen on another) and
//! runs ahead of ordinary threads where the system allows (see `priority`), so it comes back
//! within the buffer's depth even for a lockstep plant running many times faster than real
//! time.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::thread;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use runtime::ipc::MAX_BUFFER;
use shared_types::schema::{parse_task, ResolvedTask};
use shared_types::{status, Topics};

use crate::channel::Sample;
use crate::live::LiveServer;
use crate::out::{declarations, Deriver};
use crate::ports::Ports;
use crate::priority::ReaderPriority;
use crate::sink::{McapSink, RecordingStats};
use crate::writer::{self, Handoff, Outputs};

/// The role under which the recorder's ports live (`recorder@<instance>`).
pub const ROLE: &str = "recorder";
/// A second node, created only once every subscriber is open: its presence
/// (`runtime::ipc::liveness(READY_ROLE, instance)`) tells a launcher that it may start the
/// plant without the recording missing its first cycles.
pub const READY_ROLE: &str = "recorder-ready";

/// How often the inboxes are drained. At 1 kHz that is two samples per topic against a buffer
/// of [`MAX_BUFFER`].
const POLL_INTERVAL: Duration = Duration::from_millis(2);
/// The interval while a poll finds the states' buffer a quarter full or more: a lockstep
/// plant many times faster than real time fills it in a few milliseconds.
const FAST_POLL_INTERVAL: Duration = Duration::from_micros(250);
/// After the plant's last state, how long to keep draining for the reports and commands sent
/// just before it.
const SETTLE: Duration = Duration::from_millis(50);
/// After a stop request, how long to wait for the plant's last state (it is normally stopped
/// by the same signal and sends it within milliseconds)...
const STOP_GRACE: Duration = Duration::from_millis(500);
/// ...and how long a silence on every topic ends that wait early.
const STOP_QUIET: Duration = Duration::from_millis(50);

fn is_last_state(sample: &Sample) -> bool {
    matches!(sample, Sample::State(s) if s.status & status::SHUTTING_DOWN != 0)
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    PlantShutDown,
    Stopped,
}

/// What to record, and where to.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The stack instance whose topics are recorded.
    pub instance: String,
    /// The MCAP file to write, if any.
    pub out: Option<PathBuf>,
    /// The task of the run: attached to the file, and the scene of the 3D view.
    pub task: Option<PathBuf>,
    /// Serve the run live to Foxglove on this address.
    pub live: Option<SocketAddr>,
}

/// Record every topic of `instance` to `out` until `stop()` returns true or the plant's last
/// state arrives (see [`record_with`]).
pub fn record(instance: &str, out: &Path, stop: impl Fn() -> bool) -> Result<RecordingStats> {
    let recording = Recording {
        instance: instance.to_string(),
        out: Some(out.to_path_buf()),
        ..Default::default()
    };
    record_with(&recording, stop)
}

/// The task file's text and what it holds.
fn load_task(path: &Path) -> Result<(String, ResolvedTask)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the task {}", path.display()))?;
    let task = parse_task(&text, path, path.parent())
        .map_err(|e| anyhow!("the task {} is not valid: {e}", path.display()))?;
    Ok((text, task))
}

/// Record the topics of `recording.instance` to its file and serve them live, as asked, until
/// `stop()` returns true or the plant's last state arrives. The file is finished properly
/// either way. While it records, the node [`READY_ROLE`]`@instance` exists (see
/// [`crate::wait_until_ready`]).
pub fn record_with(recording: &Recording, stop: impl Fn() -> bool) -> Result<RecordingStats> {
    let instance = recording.instance.as_str();
    if recording.out.is_none() && recording.live.is_none() {
        bail!("nothing to do: neither a file to record to nor a live view to serve");
    }
    let (task_text, task) = match &recording.task {
        Some(path) => {
            let (text, task) = load_task(path)?;
            (Some(text), Some(task))
        }
        None => (None, None),
    };
    let topics = Topics::new(instance);
    let node = runtime::ipc::node(ROLE, instance)?;
    let mut ports = Ports::open(&node, &topics)?;
    let declared = declarations(instance)?;
    let file = match &recording.out {
        Some(path) => Some(McapSink::create(
            path,
            instance,
            &declared,
            task_text.as_deref(),
        )?),
        None => None,
    };
    let live = match recording.live {
        Some(address) => {
            let server = LiveServer::start(address, &declared)?;
            tracing::info!(
                "serving the run live to Foxglove on ws://{}",
                server.address()
            );
            Some(server)
        }
        None => None,
    };
    let outputs = Outputs {
        deriver: Deriver::new(task),
        file,
        live,
    };
    let (mut handoff, writer) = writer::spawn(outputs)?;
    let ready = runtime::ipc::node(READY_ROLE, instance)?;
    tracing::info!(instance, out = ?recording.out, live = ?recording.live, "recording");

    let end = {
        let _raised = ReaderPriority::raise();
        poll(&mut ports, &mut handoff, &stop)
    };
    // Dropping the hand-over lets the writer finish the file, also after a failed poll.
    drop(handoff);
    drop(ready);
    let written = writer
        .join()
        .map_err(|_| anyhow!("the recorder's writer thread panicked"))?;
    // A failed writer is the cause of a failed hand-over: report it first.
    let stats = written?;
    let end = end?;
    tracing::info!(
        ?end,
        messages = stats.total(),
        states_lost = stats.states_lost,
        bytes = stats.bytes,
        "recording finished"
    );
    if stats.states_lost > 0 {
        tracing::warn!(
            lost = stats.states_lost,
            "the recording misses robot states (the recorder fell behind)"
        );
    }
    Ok(stats)
}

/// The reading loop.
fn poll(ports: &mut Ports, handoff: &mut Handoff, stop: &impl Fn() -> bool) -> Result<End> {
    let mut last_state_at: Option<Instant> = None;
    let mut stop_at: Option<Instant> = None;
    let mut last_activity = Instant::now();
    loop {
        let states = ports.drain(handoff.batch())?;
        let batch = handoff.batch();
        if !batch.is_empty() {
            last_activity = Instant::now();
            if last_state_at.is_none() && batch.iter().any(is_last_state) {
                tracing::debug!("the plant sent its last state");
                last_state_at = Some(Instant::now());
            }
            handoff.send()?;
        }
        if last_state_at.is_some_and(|at| at.elapsed() >= SETTLE) {
            return Ok(End::PlantShutDown);
        }
        if stop_at.is_none() && stop() {
            stop_at = Some(Instant::now());
        }
        if let Some(at) = stop_at {
            if last_state_at.is_none()
                && (at.elapsed() >= STOP_GRACE || last_activity.elapsed() >= STOP_QUIET)
            {
                return Ok(End::Stopped);
            }
        }
        thread::sleep(if states >= MAX_BUFFER / 4 {
            FAST_POLL_INTERVAL
        } else {
            POLL_INTERVAL
        });
    }
}
