//! The operating-system side of real time: absolute-time sleeps on `CLOCK_MONOTONIC`
//! (the clock of [`basepush_ipc_types::clock::monotonic_ns`]), memory locking, CPU
//! affinity, SCHED_FIFO and termination signals.
//!
//! Each request that the system may refuse returns a [`Refused`] instead of failing:
//! the daemon warns once and runs on (docs/design.md §6).

use std::sync::atomic::{AtomicBool, Ordering};

/// Why the system refused a real-time request.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} refused: {reason}")]
pub struct Refused {
    /// What was requested.
    pub what: &'static str,
    /// The system's reason.
    pub reason: String,
}

fn refused(what: &'static str) -> Refused {
    Refused {
        what,
        reason: std::io::Error::last_os_error().to_string(),
    }
}

/// Sleeps until `CLOCK_MONOTONIC` reaches `deadline_ns` (`TIMER_ABSTIME`), resuming
/// after signal interruptions unless `stop` is set. Returns at once for a past deadline.
pub fn sleep_until_ns(deadline_ns: u64, stop: &AtomicBool) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with
        // TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR || stop.load(Ordering::Relaxed) {
            return;
        }
    }
}

/// Locks current and future memory so that page faults cannot stall the loop.
pub fn lock_memory() -> Result<(), Refused> {
    // SAFETY: plain system call without pointers.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        Err(refused("mlockall"))
    }
}

/// Pins the calling thread to `cpu`.
pub fn pin_current_thread(cpu: usize) -> Result<(), Refused> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(Refused {
            what: "CPU affinity",
            reason: format!("CPU {cpu} is beyond CPU_SETSIZE"),
        });
    }
    // SAFETY: `set` is a zeroed cpu_set_t, filled by the libc macros, and passed with
    // its size; pid 0 is the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            Ok(())
        } else {
            Err(refused("CPU affinity"))
        }
    }
}

/// Switches the calling thread to SCHED_FIFO at `priority` (1–99).
pub fn set_fifo_priority(priority: i32) -> Result<(), Refused> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param; pthread_self() is the calling thread.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(Refused {
            what: "SCHED_FIFO",
            reason: std::io::Error::from_raw_os_error(rc).to_string(),
        })
    }
}

static TERMINATE: AtomicBool = AtomicBool::new(false);

/// Blocks SIGTERM and SIGINT in the calling thread (and every thread it spawns
/// afterwards) and starts a thread that takes them with `sigwait` and sets
/// [`termination_flag`]. Call it before any other thread exists.
///
/// Blocking instead of a handler: iceoryx2 installs handlers of its own for these
/// signals when it first needs them, which would replace ours; a blocked signal
/// never reaches any handler.
pub fn install_termination_handlers() -> std::io::Result<()> {
    // SAFETY: a zeroed sigset_t initialised by sigemptyset/sigaddset, then passed by
    // pointer to pthread_sigmask; the old mask is not needed (null).
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGTERM);
        libc::sigaddset(&mut set, libc::SIGINT);
        let rc = libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
        if rc != 0 {
            return Err(std::io::Error::from_raw_os_error(rc));
        }
        set
    };
    std::thread::Builder::new()
        .name("basepushd-signals".into())
        .spawn(move || {
            loop {
                let mut signal: libc::c_int = 0;
                // SAFETY: `set` is a valid, initialised signal set; `signal` is writable.
                let rc = unsafe { libc::sigwait(&set, &mut signal) };
                if rc == 0 {
                    TERMINATE.store(true, Ordering::SeqCst);
                }
            }
        })?;
    Ok(())
}

/// Set once SIGTERM or SIGINT arrived.
pub fn termination_flag() -> &'static AtomicBool {
    &TERMINATE
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_ipc_types::clock::monotonic_ns;

    #[test]
    fn absolute_sleep_does_not_return_early() {
        let stop = AtomicBool::new(false);
        let t0 = monotonic_ns();
        let target = t0 + 2_000_000;
        sleep_until_ns(target, &stop);
        assert!(monotonic_ns() >= target);
        // A past deadline returns at once (no assertion on how fast: machine noise).
        sleep_until_ns(t0, &stop);
    }

    #[test]
    fn an_impossible_cpu_is_refused_not_fatal() {
        let e = pin_current_thread(100_000).unwrap_err();
        assert_eq!(e.what, "CPU affinity");
    }
}
