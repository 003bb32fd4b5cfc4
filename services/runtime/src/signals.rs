//! Termination requests (SIGINT, SIGTERM, SIGHUP) as a flag the loops poll, and tying a child
//! process's life to its parent.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    // Only async-signal-safe work here: two atomic stores.
    SIGNAL.store(signal, Ordering::SeqCst);
    STOP.store(true, Ordering::SeqCst);
}

/// Route SIGINT, SIGTERM and SIGHUP to the stop flag. The loops check it every cycle and end
/// with the robot held still. iceoryx2's own handlers are disabled in every node we create, so
/// these are the only ones.
pub fn install() {
    for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: installing a handler that only touches atomics. No SA_RESTART, so a blocking
        // wait returns early with EINTR and the loop sees the flag promptly.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

/// Whether a termination signal arrived.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The signal that requested the stop (0 if none).
pub fn stop_signal() -> i32 {
    SIGNAL.load(Ordering::SeqCst)
}

/// Ask the kernel to send SIGTERM to this process when its parent dies, so that no service
/// outlives a dead supervisor. Returns false if the parent is already gone (then the caller
/// should stop at once).
pub fn die_with_parent(expected_parent: libc::pid_t) -> bool {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number; getppid cannot fail.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
        libc::getppid() == expected_parent
    }
}
