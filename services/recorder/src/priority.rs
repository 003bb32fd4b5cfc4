//! Thread priorities: the reading thread must come back before the subscriber buffers
//! overflow, however busy the machine is; the writing thread can always catch up later.

/// SCHED_FIFO priority of the reading thread: the lowest real-time priority. It runs ahead of
/// every ordinary thread (a compiler busy on the same machine cannot delay it past the
/// buffers' depth) and behind every real-time service of the stack (plant 80, controller 70),
/// which it therefore never delays. It sleeps between polls and each poll is a bounded
/// drain of the buffers, so it cannot monopolise a core.
const READER_FIFO_PRIORITY: i32 = 1;

/// Nice value of the writing thread.
const WRITER_NICE: i32 = 10;

/// The calling thread raised to [`READER_FIFO_PRIORITY`] while this lives; back to the
/// ordinary policy when dropped. Without the privilege (CAP_SYS_NICE or an rtprio limit) the
/// thread just stays as it was.
pub(crate) struct ReaderPriority {
    raised: bool,
}

impl ReaderPriority {
    pub(crate) fn raise() -> Self {
        let param = libc::sched_param {
            sched_priority: READER_FIFO_PRIORITY,
        };
        // SAFETY: plain system call; pid 0 is the calling thread on Linux.
        let raised = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0;
        if raised {
            tracing::debug!("reading thread at SCHED_FIFO {READER_FIFO_PRIORITY}");
        } else {
            tracing::debug!(
                "reading thread stays at the ordinary priority: {}",
                std::io::Error::last_os_error()
            );
        }
        Self { raised }
    }
}

impl Drop for ReaderPriority {
    fn drop(&mut self) {
        if self.raised {
            let param = libc::sched_param { sched_priority: 0 };
            // SAFETY: as above.
            unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
        }
    }
}

/// Lower the calling thread to nice [`WRITER_NICE`]. On Linux nice is per thread, so this
/// leaves the rest of the process alone. Where the reading thread could not be raised, this
/// still lets it win a contended core.
pub(crate) fn lower_writer() {
    // SAFETY: plain system calls on this thread's own id; failure only leaves the priority.
    let refused = unsafe {
        let tid = libc::gettid();
        libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, WRITER_NICE) != 0
    };
    if refused {
        tracing::debug!("could not lower the writing thread's priority");
    }
}
