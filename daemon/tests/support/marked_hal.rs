//! The real HAL with its publish call measured apart (the zero-allocation tests).

use basepush_daemon::runtime::ports::HalSink;
use basepush_daemon::runtime::{CommandSink, SinkError};
use basepush_hal::BaseCommand;

/// The real HAL, with its publish call measured on its own so that iceoryx2's
/// per-sample allocation is counted apart from everything else: iceoryx2 0.10's
/// `Publisher::loan_uninit` boxes an `Rc` of 48 bytes per sample
/// (`ChunkMutSharedState::new`) and frees it when the sample is sent; no public API
/// avoids it.
pub struct MarkedHal {
    inner: HalSink,
    sends: u64,
    allocations: u64,
    held: i64,
}

/// What the publish calls allocated since the last [`MarkedHal::take`].
#[derive(Debug, Clone, Copy, Default)]
pub struct PublishAllocations {
    /// Commands sent.
    pub sends: u64,
    /// Allocations inside the publish calls (also counted by an enclosing measurement).
    pub allocations: u64,
    /// Of those, still held when a call returned (a leak if not 0).
    pub held: i64,
}

impl std::ops::AddAssign for PublishAllocations {
    fn add_assign(&mut self, o: Self) {
        self.sends += o.sends;
        self.allocations += o.allocations;
        self.held += o.held;
    }
}

impl MarkedHal {
    /// Wraps the HAL.
    pub fn new(inner: HalSink) -> Self {
        Self {
            inner,
            sends: 0,
            allocations: 0,
            held: 0,
        }
    }

    /// The publish calls' allocations since the last call, and resets them.
    pub fn take(&mut self) -> PublishAllocations {
        let t = PublishAllocations {
            sends: self.sends,
            allocations: self.allocations,
            held: self.held,
        };
        (self.sends, self.allocations, self.held) = (0, 0, 0);
        t
    }
}

impl CommandSink for MarkedHal {
    fn send(&mut self, cmd: &BaseCommand) -> Result<(), SinkError> {
        let mut r = Ok(());
        // nested in the cycle's measurement: counted there too, and subtracted there
        let info = allocation_counter::measure(|| r = self.inner.send(cmd));
        self.sends += 1;
        self.allocations += info.count_total;
        self.held += info.count_current;
        r
    }
    fn healthy(&mut self, now_ns: u64) -> bool {
        self.inner.healthy(now_ns)
    }
}
