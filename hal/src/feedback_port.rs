//! The feedback path of the iceoryx2 backends, validated like the daemon's own
//! inputs: odometry must be plausible, come from the one publisher the backend
//! follows (the simulator or the bridge; a stray publisher is refused while that one
//! is live, see [`SourceLatch`]) with increasing sequence numbers, and it is fresh
//! only while its stamp is neither older than the feedback timeout nor further ahead
//! of the reader's clock than that (a future-stamped sample must not keep a dead
//! link looking healthy).

use basepush_ipc_types::{InputBounds, RobotState, SourceLatch, Validate};

use crate::api::{FeedbackError, HalHealth, HalStats};
use basepush_ipc_types::ipc::IpcSubscriber;

/// `CLOCK_MONOTONIC`, ns: when a backend heard a publisher (liveness of the source
/// followed), independent of the stamps' clock (the simulator's time in lockstep).
pub(crate) fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec and CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

/// An odometry subscription with its validation state.
pub(crate) struct FeedbackPort {
    sub: IpcSubscriber<RobotState>,
    latch: SourceLatch,
    limits: InputBounds,
    last_ns: Option<u64>,
    timeout_ns: u64,
    clock: fn() -> u64,
}

impl FeedbackPort {
    /// Reads `sub`; `timeout_ns` bounds both the age and the lead of a fresh stamp,
    /// and how long the followed publisher may be silent before another is taken;
    /// `clock` times receipts.
    pub(crate) fn new(sub: IpcSubscriber<RobotState>, timeout_ns: u64, clock: fn() -> u64) -> Self {
        Self {
            sub,
            latch: SourceLatch::new(),
            limits: InputBounds::default(),
            last_ns: None,
            timeout_ns,
            clock,
        }
    }

    /// Takes every pending sample and returns the newest accepted one; the others
    /// are counted in `stats.feedback_rejected`. Does not allocate.
    pub(crate) fn read(
        &mut self,
        stats: &mut HalStats,
    ) -> Result<Option<RobotState>, FeedbackError> {
        let mut latest = None;
        while let Some(sample) = self.sub.receive().map_err(FeedbackError::Transport)? {
            let s = *sample.payload();
            let origin = sample.header().publisher_id().value();
            let verdict = s.validate(&self.limits).and_then(|()| {
                self.latch
                    .accept(origin, s.seq, (self.clock)(), self.timeout_ns)
            });
            match verdict {
                Ok(()) => {
                    stats.feedback_samples += 1;
                    self.last_ns = Some(s.stamp_ns);
                    latest = Some(s);
                }
                Err(_) => stats.feedback_rejected += 1,
            }
        }
        Ok(latest)
    }

    /// Health from the newest accepted stamp at `now_ns`.
    pub(crate) fn health(&self, now_ns: u64) -> HalHealth {
        feedback_health(self.last_ns, now_ns, self.timeout_ns)
    }
}

/// Health from the stamp of the newest feedback sample: none yet, too old, too far
/// ahead of `now_ns` (more than `timeout_ns`: a clock that is off, or a forged
/// stamp), or fine.
pub(crate) fn feedback_health(last_ns: Option<u64>, now_ns: u64, timeout_ns: u64) -> HalHealth {
    match last_ns {
        None => HalHealth::NoFeedback,
        Some(t) if t > now_ns.saturating_add(timeout_ns) => HalHealth::FutureFeedback {
            ahead_ns: t - now_ns,
        },
        Some(t) => {
            let age_ns = now_ns.saturating_sub(t);
            if age_ns > timeout_ns {
                HalHealth::StaleFeedback { age_ns }
            } else {
                HalHealth::Ok
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feedback_is_fresh_only_within_the_timeout_either_way() {
        let t = 100;
        assert_eq!(feedback_health(None, 1_000, t), HalHealth::NoFeedback);
        assert_eq!(feedback_health(Some(950), 1_000, t), HalHealth::Ok);
        assert_eq!(feedback_health(Some(1_100), 1_000, t), HalHealth::Ok);
        assert_eq!(
            feedback_health(Some(899), 1_000, t),
            HalHealth::StaleFeedback { age_ns: 101 }
        );
        // issue 17: a future stamp used to count as fresh for ever
        assert_eq!(
            feedback_health(Some(u64::MAX), 1_000, t),
            HalHealth::FutureFeedback {
                ahead_ns: u64::MAX - 1_000
            }
        );
        assert!(feedback_health(Some(1_101), 1_000, t).is_fault());
    }
}
