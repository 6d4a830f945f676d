//! Shared parts of the daemon's integration tests. Each test binary declares
//! `mod support;` and uses only some of it.
#![allow(dead_code)]

pub mod world_input;

/// Cycles a zero-allocation test counts: `BASEPUSH_NO_ALLOC_CYCLES` if set to a
/// number of at least `default` (`100000` for the long count), else `default`.
pub fn no_alloc_cycles(default: u64) -> u64 {
    std::env::var("BASEPUSH_NO_ALLOC_CYCLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .map_or(default, |n: u64| n.max(default))
}
