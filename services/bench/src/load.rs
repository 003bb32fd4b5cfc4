//! Background CPU load for the bench: ordinary (SCHED_OTHER) processes that keep a core busy
//! with arithmetic and memory traffic, the way a build or a browser on the same machine
//! would. The real-time processes must keep their cycle through it.

use runtime::signals;

/// Burn CPU until a stop is requested. `touch_bytes` of memory are cycled through, so that
/// caches are disturbed as well as the scheduler.
pub fn burn(touch_bytes: usize) -> u64 {
    let mut memory = vec![1u64; (touch_bytes / 8).max(1)];
    let mut acc = 0u64;
    let len = memory.len();
    let mut i = 0usize;
    while !signals::stop_requested() {
        for _ in 0..4096 {
            let slot = &mut memory[i % len];
            *slot = slot
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(acc);
            acc = acc.rotate_left(5) ^ *slot;
            i = i.wrapping_add(64 / 8 + 1);
        }
    }
    std::hint::black_box(acc)
}
