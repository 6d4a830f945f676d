//! A recording whose writes start failing in mid-run (the disk fills up): the
//! recorder logs once, counts, stops recording and keeps accepting records, so that
//! the telemetry thread, and with it the control loop, runs on; what was written
//! before the failure stays readable.
//!
//! The failure is real: `RLIMIT_FSIZE` caps the size of files this process writes
//! (with SIGXFSZ ignored, a write past it fails with EFBIG). The limit applies to the
//! whole process, which is why this test has a file (a test process) of its own.

use basepush_daemon::config::Config;
use basepush_daemon::runtime::Telemetry;
use basepush_daemon::runtime::telemetry::record::RunRecorder;
use basepush_ipc_types::{ObjectState, Pose2};
use basepush_recording::{CycleRecord, Recording, Stamped, cycle_topic};

const LIMIT_BYTES: u64 = 96 * 1024;

fn limit_file_size(bytes: u64) -> bool {
    // SAFETY: plain libc calls with valid arguments; no memory is shared.
    unsafe {
        if libc::signal(libc::SIGXFSZ, libc::SIG_IGN) == libc::SIG_ERR {
            return false;
        }
        let lim = libc::rlimit {
            rlim_cur: bytes,
            rlim_max: libc::RLIM_INFINITY,
        };
        libc::setrlimit(libc::RLIMIT_FSIZE, &lim) == 0
    }
}

fn telemetry(cycle: u64) -> Telemetry {
    let mut t = Telemetry {
        cycle,
        ..Telemetry::default()
    };
    t.input.now_ns = cycle * 10_000_000;
    t.input.object = Some(ObjectState {
        stamp_ns: t.input.now_ns,
        seq: cycle,
        // Values that do not compress away, so that the file grows.
        pose: Pose2::new((cycle as f64).sin(), (cycle as f64 * 0.7).cos(), 0.1),
        ..ObjectState::default()
    });
    t.output.v = (cycle as f64 * 0.3).sin();
    t.output.cost = (cycle as f64).sqrt();
    for (k, p) in t.output.plan.object.iter_mut().enumerate() {
        p.x = (cycle as f64 + k as f64).cos();
    }
    t.output.plan.len = t.output.plan.object.len() as u32;
    t
}

#[test]
fn a_write_error_in_mid_run_stops_the_recording_is_counted_and_keeps_what_was_written() {
    let dir = std::env::temp_dir().join(format!("basepushd-write-error-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut config = Config::default();
    config.runtime.service_prefix = "wetest".into();
    let mut rec = RunRecorder::create(&path, &config, 1).unwrap();
    assert!(
        limit_file_size(LIMIT_BYTES),
        "setrlimit(RLIMIT_FSIZE) refused"
    );

    let n = 20_000;
    for c in 1..=n {
        rec.cycle(&telemetry(c));
        // Chunks reach the file once a second; flush sooner so that the limit is met.
        if c % 500 == 0 {
            rec.flush();
        }
    }
    assert!(!rec.is_recording(), "the limit was never reached");
    let stats = rec.finish();
    assert_eq!(stats.errors, 1, "{stats:?}");
    assert!(stats.cycles > 0 && stats.lost_after_error > 0, "{stats:?}");
    assert_eq!(stats.cycles + stats.lost_after_error, n, "{stats:?}");

    // What reached the file before the failure is readable (the file is damaged at its
    // end, not unreadable), and it is the first cycles in order.
    let file = Recording::open(&path).unwrap();
    assert!(file.damage().is_some(), "a file cut short must say so");
    let cycles: Vec<Stamped<CycleRecord>> = file.decode(&cycle_topic("wetest")).unwrap();
    assert!(!cycles.is_empty());
    for (i, c) in cycles.iter().enumerate() {
        assert_eq!(c.msg.cycle, i as u64 + 1);
    }
    println!(
        "limit {LIMIT_BYTES} B: {} cycles written, {} readable, {} lost after the error",
        stats.cycles,
        cycles.len(),
        stats.lost_after_error
    );
    let _ = std::fs::remove_dir_all(&dir);
}
