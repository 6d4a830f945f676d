//! The clock every basepush stamp is on.
//!
//! Stamps are compared across processes (the daemon ages the simulator's, the
//! bridge's and perception's samples against its own clock), so they must all come
//! from one clock read one way: `CLOCK_MONOTONIC`, in nanoseconds. Lockstep runs stamp
//! with the simulator's clock instead; nothing here applies to them.

/// `CLOCK_MONOTONIC` now, ns.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on
    // Linux, so the call cannot fail and leaves `ts` filled in.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_ns_counts_a_sleep() {
        let t0 = monotonic_ns();
        // nanosleep measures on CLOCK_MONOTONIC: at least this much passes on it.
        std::thread::sleep(std::time::Duration::from_millis(2));
        let t1 = monotonic_ns();
        assert!(t1 >= t0 + 2_000_000, "{t0} → {t1}");
    }
}
