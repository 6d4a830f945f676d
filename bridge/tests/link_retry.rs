//! While the ROS master is away the link retries without creating nodes: the bridge's
//! thread count stays flat (it used to grow by a node's threads at every retry).
//! Its own test binary: the thread count of the process is the measurement.

use basepush_tiago_bridge::config::RosConfig;
use basepush_tiago_bridge::link::RosLink;
use std::time::Duration;

/// The process's thread count, from /proc/self/status.
fn threads() -> usize {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find_map(|l| l.strip_prefix("Threads:"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap()
}

#[test]
fn retries_while_the_master_is_away_leave_no_threads_behind() {
    // a port nobody listens on
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let cfg = RosConfig {
        master_uri: format!("http://127.0.0.1:{port}"),
        reconnect_period_s: 0.02,
        ..RosConfig::default()
    };
    let before = threads();
    let (tx, _rx) = std::sync::mpsc::sync_channel(8);
    let link = RosLink::start(&cfg, tx).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let early = threads();
    // about 50 more retries
    std::thread::sleep(Duration::from_secs(1));
    let late = threads();
    assert!(!link.is_up());
    assert_eq!(link.connects(), 0);
    println!("threads: {before} before, {early} after 0.3 s, {late} after 1.3 s of retries");
    assert!(
        late <= early && early <= before + 1,
        "threads grew while retrying: {before} -> {early} -> {late}"
    );
    link.shutdown();
}
