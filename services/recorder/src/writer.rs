//! The writing thread, and the hand-over of samples to it.
//!
//! The reading thread must never stall: not on the disk, not on compression, and not on the
//! memory allocator either (a large allocation maps fresh pages, and page faults contend with
//! the other thread's for the process's memory map). So batches are buffers allocated and
//! touched once, up front, that travel to the writer full and come back empty.

use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};
use runtime::ipc::MAX_BUFFER;
use shared_types::RobotState;

use crate::channel::Sample;
use crate::live::LiveServer;
use crate::out::Deriver;
use crate::priority;
use crate::sink::{McapSink, RecordingStats};

/// How often the file is brought to a readable state while recording.
const FLUSH_INTERVAL: Duration = Duration::from_secs(2);
/// Room in each batch for full buffers on the three busiest topics and then some.
const BATCH_CAPACITY: usize = 4 * MAX_BUFFER;
/// Batches allocated before recording starts. More are allocated only if the writer falls
/// this many polls behind.
const POOLED_BATCHES: usize = 4;

/// The reading thread's end of the hand-over.
pub(crate) struct Handoff {
    full: Sender<Vec<Sample>>,
    empty: Receiver<Vec<Sample>>,
    current: Vec<Sample>,
}

impl Handoff {
    /// The batch being filled.
    pub(crate) fn batch(&mut self) -> &mut Vec<Sample> {
        &mut self.current
    }

    /// Send the batch being filled, if it holds anything, and start another.
    pub(crate) fn send(&mut self) -> Result<()> {
        if self.current.is_empty() {
            return Ok(());
        }
        let next = self
            .empty
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(BATCH_CAPACITY));
        let full = std::mem::replace(&mut self.current, next);
        self.full
            .send(full)
            .map_err(|_| anyhow!("the recorder's writer stopped"))
    }
}

/// A batch whose pages are already mapped.
fn touched_batch() -> Vec<Sample> {
    let mut batch = vec![Sample::State(RobotState::default()); BATCH_CAPACITY];
    batch.clear();
    batch
}

/// Where the samples go: each is derived into its outgoing messages once, and those go to the
/// file and to the live view alike.
pub(crate) struct Outputs {
    pub(crate) deriver: Deriver,
    pub(crate) file: Option<McapSink>,
    pub(crate) live: Option<LiveServer>,
}

impl Outputs {
    fn write(&mut self, sample: &Sample) -> Result<()> {
        let Outputs {
            deriver,
            file,
            live,
        } = self;
        deriver.derive(sample, &mut |out, stamp, data| {
            if let Some(live) = live {
                live.write(out, stamp, data);
            }
            match file {
                Some(file) => file.write(out, stamp, data),
                None => Ok(()),
            }
        })
    }

    fn flush(&mut self) -> Result<()> {
        self.file.as_mut().map_or(Ok(()), McapSink::flush)
    }

    /// Finish the file and stop the live view.
    fn finish(self) -> Result<RecordingStats> {
        let tally = self.deriver.tally().clone();
        let path = self.file.as_ref().map(|f| f.path().to_path_buf());
        let bytes = self.file.map_or(Ok(0), McapSink::finish)?;
        drop(self.live);
        Ok(RecordingStats {
            path,
            counts: tally.counts,
            views: tally.views,
            states_lost: tally.states_lost,
            plant_time_ns: tally.plant_time_ns,
            bytes,
        })
    }
}

/// Start the writing thread on `outputs`. It ends, finishing the file, when the [`Handoff`] is
/// dropped.
pub(crate) fn spawn(mut outputs: Outputs) -> Result<(Handoff, JoinHandle<Result<RecordingStats>>)> {
    let (full, batches) = mpsc::channel::<Vec<Sample>>();
    let (give_back, empty) = mpsc::channel::<Vec<Sample>>();
    for _ in 1..POOLED_BATCHES {
        // Cannot fail: the receiver is right here.
        let _ = give_back.send(touched_batch());
    }
    let handle = thread::Builder::new()
        .name("recorder-writer".to_string())
        .spawn(move || {
            priority::lower_writer();
            let mut last_flush = Instant::now();
            for mut batch in batches {
                for sample in &batch {
                    outputs.write(sample)?;
                }
                batch.clear();
                // The reader may be gone already; then the buffer is simply dropped.
                let _ = give_back.send(batch);
                if last_flush.elapsed() >= FLUSH_INTERVAL {
                    outputs.flush()?;
                    last_flush = Instant::now();
                }
            }
            outputs.finish()
        })
        .context("cannot start the recorder's writer thread")?;
    let handoff = Handoff {
        full,
        empty,
        current: touched_batch(),
    };
    Ok((handoff, handle))
}
