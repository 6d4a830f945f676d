//! Mapping ROS stamps onto our `CLOCK_MONOTONIC`.
//!
//! ROS 1 stamps (`header.stamp`) are wall-clock time (`CLOCK_REALTIME` of the host that
//! stamped them; no `/use_sim_time` on the robot). basepush compares every stamp with
//! `CLOCK_MONOTONIC`, so each odometry stamp is shifted by an offset
//! `o = monotonic − realtime`:
//!
//! - [`ClockMapping::SameHost`](crate::config::ClockMapping::SameHost) (default; the
//!   bridge runs on the Tiago PC beside the base controller): both clocks of this host
//!   are read back to back at receipt, `o = mono_rx − real_rx`, exact to about a
//!   microsecond and following any wall-clock step (NTP) at once.
//! - [`ClockMapping::MinDelay`](crate::config::ClockMapping::MinDelay) (odometry
//!   stamped on another host): each sample gives `d_i = mono_rx,i − stamp_i = o + δ_i`
//!   with transport delay δ_i ≥ 0, and `o ≈ min_i d_i` over the last N samples (the
//!   sample with the least delay bounds the offset best; the estimate is late by the
//!   smallest delay, well under a millisecond on a LAN).
//!
//! Either way a mapped stamp is never later than the receipt time: a sample cannot be
//! measured after it arrived. A zero stamp (publishers that leave the header empty)
//! maps to the receipt time.

use crate::config::{ClockConfig, ClockMapping};

/// Largest window of [`ClockMapping::MinDelay`].
pub const MAX_WINDOW: usize = 1024;

/// The stamp mapper. Fixed size: no allocation per sample.
#[derive(Debug, Clone)]
pub struct ClockMap {
    mapping: ClockMapping,
    window: usize,
    ring: [i128; MAX_WINDOW],
    len: usize,
    next: usize,
}

impl ClockMap {
    /// A mapper for `cfg` (window clamped to 1..=[`MAX_WINDOW`]).
    pub fn new(cfg: &ClockConfig) -> Self {
        Self {
            mapping: cfg.mapping,
            window: (cfg.window as usize).clamp(1, MAX_WINDOW),
            ring: [0; MAX_WINDOW],
            len: 0,
            next: 0,
        }
    }

    /// Monotonic ns of a ROS stamp `ros_ns` (ns since the epoch) received at
    /// `mono_rx` (monotonic) / `real_rx` (realtime, read right beside it).
    pub fn map(&mut self, ros_ns: u64, mono_rx: u64, real_rx: u64) -> u64 {
        if ros_ns == 0 {
            return mono_rx;
        }
        let offset = match self.mapping {
            ClockMapping::SameHost => i128::from(mono_rx) - i128::from(real_rx),
            ClockMapping::MinDelay => {
                self.ring[self.next] = i128::from(mono_rx) - i128::from(ros_ns);
                self.next = (self.next + 1) % self.window;
                self.len = (self.len + 1).min(self.window);
                self.ring[..self.len]
                    .iter()
                    .copied()
                    .fold(i128::MAX, i128::min)
            }
        };
        let mapped = (i128::from(ros_ns) + offset).clamp(0, i128::from(mono_rx));
        // In range by the clamp above.
        mapped as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_host_mapping_is_exact() {
        let mut m = ClockMap::new(&ClockConfig::default());
        // Realtime 1_000_000 s, monotonic 5 s: offset −999_995 s. A stamp 3 ms before
        // receipt maps to 3 ms before the monotonic receipt time.
        let real_rx = 1_000_000_000_000_000u64;
        let mono_rx = 5_000_000_000u64;
        assert_eq!(
            m.map(real_rx - 3_000_000, mono_rx, real_rx),
            mono_rx - 3_000_000
        );
        // A stamp from the future is clamped to the receipt time; zero stamps too.
        assert_eq!(m.map(real_rx + 10, mono_rx, real_rx), mono_rx);
        assert_eq!(m.map(0, mono_rx, real_rx), mono_rx);
    }

    #[test]
    fn min_delay_recovers_the_offset_from_the_least_delayed_sample() {
        let cfg = ClockConfig {
            mapping: ClockMapping::MinDelay,
            window: 4,
        };
        let mut m = ClockMap::new(&cfg);
        let offset: i128 = -7_000_000_000; // remote clock 7 s ahead
        let delays = [5_000_000u64, 1_000_000, 9_000_000, 3_000_000];
        let mut out = Vec::new();
        for (i, d) in delays.iter().enumerate() {
            let stamp = 100_000_000_000u64 + i as u64 * 20_000_000;
            let mono_rx = (i128::from(stamp) + offset) as u64 + d;
            out.push((m.map(stamp, mono_rx, 0), stamp));
        }
        // After the 1 ms sample the estimate is offset + 1 ms.
        let (last, stamp) = out[3];
        assert_eq!(i128::from(last), i128::from(stamp) + offset + 1_000_000);
        // The window forgets: four slow samples later the minimum is 8 ms.
        let mut last = 0;
        let mut stamp = 0;
        for i in 4..8u64 {
            stamp = 100_000_000_000u64 + i * 20_000_000;
            last = m.map(stamp, (i128::from(stamp) + offset) as u64 + 8_000_000, 0);
        }
        assert_eq!(i128::from(last), i128::from(stamp) + offset + 8_000_000);
    }
}
