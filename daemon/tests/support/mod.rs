//! Shared parts of the daemon's integration tests. Each test binary declares
//! `mod support;` and uses only some of it.
#![allow(dead_code)]

pub mod marked_hal;
pub mod world_input;
