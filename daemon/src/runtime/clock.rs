//! The injected clock (docs/design.md §6): the monotonic clock for real runs, the
//! simulator's [`LockstepTick`] in lockstep.
//!
//! A clock hands the loop one [`Tick`] per cycle: the cycle's time, the sequence
//! number its command carries, and, in real time, its deadline and wake-up lateness.

use basepush_ipc_types::clock::monotonic_ns;
use std::sync::atomic::{AtomicBool, Ordering};

use basepush_ipc_types::LockstepTick;

use super::os;

/// One control cycle as the clock sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Tick {
    /// Sequence number of the command this cycle sends (the tick's seq in lockstep).
    pub seq: u64,
    /// The cycle's time on the injected clock, ns.
    pub now_ns: u64,
    /// `CLOCK_MONOTONIC` when the thread woke, ns: compute time is measured from here.
    pub wake_mono_ns: u64,
    /// `CLOCK_MONOTONIC` by which the command must be out; `None` in lockstep.
    pub deadline_mono_ns: Option<u64>,
    /// How late the thread woke after its scheduled time, ns (0 in lockstep).
    pub lateness_ns: u64,
    /// Whole periods skipped before this cycle because the wake-up was that late.
    pub missed: u64,
    /// The simulator announced this as the last tick of its run.
    pub last: bool,
}

/// What waiting for the next cycle produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    /// Run a cycle.
    Tick(Tick),
    /// Stop was requested and no cycle is coming.
    Stopped,
}

/// The loop's time source.
pub trait Clock {
    /// Blocks until the next cycle is due. `stop` interrupts waits that could last
    /// long (lockstep); a periodic clock keeps ticking so that a stop ramp can run.
    fn next_tick(&mut self, stop: &AtomicBool) -> Wait;

    /// Whether cycles carry wall-clock deadlines (false in lockstep).
    fn has_deadlines(&self) -> bool;
}

/// Periodic absolute-time wake-ups on `CLOCK_MONOTONIC`.
///
/// Overruns are handled as ros2_control does: a wake-up more than one period late
/// counts the periods it skipped and re-bases onto the current period instead of
/// bursting through the missed ones.
#[derive(Debug, Clone)]
pub struct MonotonicClock {
    period_ns: u64,
    next_ns: Option<u64>,
    origin_ns: u64,
}

impl MonotonicClock {
    /// A clock with the given period; the first tick is due at once.
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            next_ns: None,
            origin_ns: 0,
        }
    }

    /// Pure scheduling step: given the scheduled time and the actual wake-up, the
    /// tick and the next scheduled time. Periods are numbered from `origin_ns`.
    pub fn schedule(&self, scheduled_ns: u64, woke_ns: u64) -> (Tick, u64) {
        let p = self.period_ns;
        let late = woke_ns.saturating_sub(scheduled_ns);
        let missed = late / p;
        let start = scheduled_ns + missed * p;
        let tick = Tick {
            seq: (start - self.origin_ns) / p,
            now_ns: woke_ns,
            wake_mono_ns: woke_ns,
            deadline_mono_ns: Some(start + p),
            lateness_ns: late,
            missed,
            last: false,
        };
        (tick, start + p)
    }
}

impl Clock for MonotonicClock {
    fn next_tick(&mut self, stop: &AtomicBool) -> Wait {
        let scheduled = match self.next_ns {
            Some(t) => {
                os::sleep_until_ns(t, stop);
                t
            }
            None => {
                let t = monotonic_ns();
                self.origin_ns = t;
                t
            }
        };
        let woke = monotonic_ns();
        let (tick, next) = self.schedule(scheduled, woke);
        self.next_ns = Some(next);
        Wait::Tick(tick)
    }

    fn has_deadlines(&self) -> bool {
        true
    }
}

/// Where lockstep ticks come from (the simulator's tick service).
pub trait TickSource {
    /// The next unread tick, if one has arrived. Must not block.
    fn try_next(&mut self) -> Option<LockstepTick>;
}

/// Time advanced by the simulator: each tick is one cycle, answered with its seq.
#[derive(Debug)]
pub struct LockstepClock<S> {
    source: S,
    poll_ns: u64,
    last_seq: Option<u64>,
    stop_grace_ns: u64,
}

impl<S: TickSource> LockstepClock<S> {
    /// Polls `source` every `poll_ns`; after a stop request it waits `stop_grace_ns`
    /// more for a tick (so that the stop command can answer one) before giving up.
    pub fn new(source: S, poll_ns: u64, stop_grace_ns: u64) -> Self {
        Self {
            source,
            poll_ns: poll_ns.max(1_000),
            last_seq: None,
            stop_grace_ns,
        }
    }

    fn accept(&mut self, t: &LockstepTick) -> bool {
        // seq 0 is a new simulator run (restart); anything else must move forward.
        let fresh = match self.last_seq {
            None => true,
            Some(last) => t.seq > last || t.seq == 0,
        };
        if fresh {
            self.last_seq = Some(t.seq);
        }
        fresh
    }
}

impl<S: TickSource> Clock for LockstepClock<S> {
    fn next_tick(&mut self, stop: &AtomicBool) -> Wait {
        let never = AtomicBool::new(false);
        let mut give_up_at: Option<u64> = None;
        loop {
            while let Some(t) = self.source.try_next() {
                if self.accept(&t) {
                    let woke = monotonic_ns();
                    return Wait::Tick(Tick {
                        seq: t.seq,
                        now_ns: t.stamp_ns,
                        wake_mono_ns: woke,
                        deadline_mono_ns: None,
                        lateness_ns: 0,
                        missed: 0,
                        last: t.last != 0,
                    });
                }
            }
            let now = monotonic_ns();
            if stop.load(Ordering::Relaxed) {
                let limit = *give_up_at.get_or_insert(now + self.stop_grace_ns);
                if now >= limit {
                    return Wait::Stopped;
                }
            }
            os::sleep_until_ns(now + self.poll_ns, &never);
        }
    }

    fn has_deadlines(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_time_wake_ups_keep_the_grid() {
        let c = MonotonicClock::new(10);
        let (t, next) = c.schedule(100, 103);
        assert_eq!((t.seq, t.lateness_ns, t.missed), (10, 3, 0));
        assert_eq!(t.deadline_mono_ns, Some(110));
        assert_eq!(next, 110);
    }

    #[test]
    fn a_late_wake_up_skips_ahead_instead_of_bursting() {
        let c = MonotonicClock::new(10);
        // Scheduled for 100, woke at 137: periods 100 and 110, 120 are gone.
        let (t, next) = c.schedule(100, 137);
        assert_eq!(t.missed, 3);
        assert_eq!(t.seq, 13);
        assert_eq!(t.deadline_mono_ns, Some(140));
        assert_eq!(next, 140);
        assert_eq!(t.lateness_ns, 37);
    }

    struct Script(Vec<LockstepTick>);
    impl TickSource for Script {
        fn try_next(&mut self) -> Option<LockstepTick> {
            if self.0.is_empty() {
                None
            } else {
                Some(self.0.remove(0))
            }
        }
    }

    fn tick(seq: u64) -> LockstepTick {
        LockstepTick {
            stamp_ns: seq * 100,
            seq,
            period_ns: 100,
            last: 0,
            reserved: 0,
        }
    }

    #[test]
    fn lockstep_answers_ticks_in_order_and_drops_repeats() {
        let src = Script(vec![tick(0), tick(1), tick(1), tick(2), tick(0)]);
        let mut c = LockstepClock::new(src, 1_000, 0);
        let stop = AtomicBool::new(false);
        let mut seen = vec![];
        for _ in 0..4 {
            match c.next_tick(&stop) {
                Wait::Tick(t) => seen.push((t.seq, t.now_ns)),
                Wait::Stopped => unreachable!(),
            }
        }
        assert_eq!(seen, vec![(0, 0), (1, 100), (2, 200), (0, 0)]);
        stop.store(true, Ordering::Relaxed);
        assert_eq!(c.next_tick(&stop), Wait::Stopped);
        assert!(!c.has_deadlines());
    }
}
