//! The deadline monitor: wake-up lateness, compute time and solve time of every
//! cycle in histograms that are allocated once at start-up, plus the overrun counters.
//!
//! Recording is a bucket increment (`saturating_record` clamps to the pre-sized
//! range and never resizes), so it is safe on the real-time thread;
//! `daemon/tests/no_alloc.rs` checks that it does not allocate.

use basepush_ipc_types::LatencyStats;
use hdrhistogram::Histogram;

/// Largest value the histograms resolve, ns (60 s); longer values are clamped.
pub const HIGHEST_NS: u64 = 60_000_000_000;

/// Significant decimal digits the histograms keep.
pub const SIGFIG: u8 = 3;

/// Counters of deadline trouble, since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeadlineCounters {
    /// Whole periods skipped because a wake-up came that late.
    pub missed_cycles: u64,
    /// Cycles whose command went out after their deadline.
    pub overruns: u64,
    /// Cycles that sent the fallback command because the control law ran too long.
    pub fallbacks: u64,
}

impl DeadlineCounters {
    /// What ControllerStatus reports as deadline misses: periods lost plus late cycles.
    pub fn deadline_misses(&self) -> u64 {
        self.missed_cycles + self.overruns
    }
}

/// p50/p99/max of the three timing histograms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TimingStats {
    /// Wake-up lateness.
    pub lateness: LatencyStats,
    /// Compute time per cycle (wake-up to command written and telemetry pushed).
    pub compute: LatencyStats,
    /// MPC solve time, as the controller reports it.
    pub solve: LatencyStats,
}

/// Histograms and counters of one control loop.
#[derive(Debug, Clone)]
pub struct DeadlineMonitor {
    lateness: Histogram<u64>,
    compute: Histogram<u64>,
    solve: Histogram<u64>,
    /// The counters.
    pub counters: DeadlineCounters,
}

fn stats(h: &Histogram<u64>) -> LatencyStats {
    if h.is_empty() {
        return LatencyStats::default();
    }
    LatencyStats {
        p50_ns: h.value_at_quantile(0.5),
        p99_ns: h.value_at_quantile(0.99),
        max_ns: h.max(),
    }
}

impl DeadlineMonitor {
    /// Allocates the histograms (the only allocation the monitor ever makes).
    pub fn new() -> Self {
        let make = || {
            let mut h = Histogram::<u64>::new_with_bounds(1, HIGHEST_NS, SIGFIG)
                .unwrap_or_else(|_| unreachable!("constant, valid histogram bounds"));
            h.auto(false);
            h
        };
        Self {
            lateness: make(),
            compute: make(),
            solve: make(),
            counters: DeadlineCounters::default(),
        }
    }

    /// Records one wake-up lateness, ns.
    pub fn record_lateness(&mut self, ns: u64) {
        self.lateness.saturating_record(ns);
    }

    /// Records one cycle's compute time, ns.
    pub fn record_compute(&mut self, ns: u64) {
        self.compute.saturating_record(ns);
    }

    /// Records one MPC solve time, ns.
    pub fn record_solve(&mut self, ns: u64) {
        self.solve.saturating_record(ns);
    }

    /// Current percentiles; a scan over the buckets, so call it at status rate.
    pub fn stats(&self) -> TimingStats {
        TimingStats {
            lateness: stats(&self.lateness),
            compute: stats(&self.compute),
            solve: stats(&self.solve),
        }
    }

    /// Number of cycles recorded.
    pub fn cycles(&self) -> u64 {
        self.compute.len()
    }
}

impl Default for DeadlineMonitor {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut m = DeadlineMonitor::new();
        for v in 1..=1000u64 {
            m.record_compute(v * 1000);
        }
        m.record_lateness(HIGHEST_NS * 10);
        let s = m.stats();
        // 3 significant digits: values are exact to 0.1 %.
        assert!(
            (s.compute.p50_ns as f64 - 500_000.0).abs() <= 500.0,
            "{s:?}"
        );
        assert!(
            (s.compute.p99_ns as f64 - 990_000.0).abs() <= 990.0,
            "{s:?}"
        );
        assert!(
            (s.compute.max_ns as f64 - 1_000_000.0).abs() <= 1000.0,
            "{s:?}"
        );
        // Clamped, not lost, not resized.
        assert!(s.lateness.max_ns >= HIGHEST_NS - HIGHEST_NS / 1000);
        assert_eq!(s.solve, LatencyStats::default());
        assert_eq!(m.cycles(), 1000);
    }

    #[test]
    fn misses_are_skipped_periods_plus_late_cycles() {
        let c = DeadlineCounters {
            missed_cycles: 3,
            overruns: 2,
            fallbacks: 1,
        };
        assert_eq!(c.deadline_misses(), 5);
    }
}
