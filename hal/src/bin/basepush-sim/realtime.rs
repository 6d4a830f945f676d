//! Realtime mode: the simulator ticks about every millisecond of simulated time,
//! paced on CLOCK_MONOTONIC with absolute-time sleeps at `--speed` times real time.
//!
//! Sample stamps are mapped to the monotonic clock (the wall instant of their
//! measurement), so the controller can judge their age as it would on the robot. The
//! base holds its last command while a new one is late (late ones are counted) and
//! brakes after the hold time. The schedule is absolute: after a host stall the
//! simulator catches up, as the real world would not have paused either. Its own
//! wake-up lateness goes into a histogram, reported periodically and at the end.

use std::time::Duration;

use anyhow::Context;
use basepush_hal::sim::SimCore;
use basepush_ipc_types::clock::monotonic_ns;
use hdrhistogram::Histogram;
use nix::errno::Errno;
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_nanosleep};

use crate::Config;
use crate::ports::Ports;
use crate::report::{self, CommandLog, TruthFile};

/// Truth is published every 10 ms of simulated time.
const TRUTH_EVERY_NS: u64 = 10_000_000;

/// Sleeps until `target_ns` on CLOCK_MONOTONIC; an interrupting signal ends it early.
fn sleep_until(target_ns: u64) -> anyhow::Result<()> {
    let ts = TimeSpec::from(Duration::from_nanos(target_ns));
    match clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &ts,
    ) {
        Ok(_) | Err(Errno::EINTR) => Ok(()),
        Err(e) => Err(e).context("clock_nanosleep"),
    }
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// `pacing lateness p50=…us p99=…us max=…us wakeups=…`.
fn lateness_line(h: &Histogram<u64>) -> String {
    format!(
        "pacing lateness p50={:.1}us p99={:.1}us max={:.1}us wakeups={}",
        us(h.value_at_quantile(0.5)),
        us(h.value_at_quantile(0.99)),
        us(h.max()),
        h.len()
    )
}

pub(crate) fn run(
    config: &Config,
    mut core: SimCore,
    ports: &Ports,
    mut truth: Option<TruthFile>,
    mut commands: Option<CommandLog>,
) -> anyhow::Result<()> {
    let tick_ns = core.period_ns();
    let speed = config.speed;
    let end_ns = config.ticks.map(|n| n * config.period_ns);
    let start = monotonic_ns() + 1_000_000;
    let wall = |sim_ns: u64| start + (sim_ns as f64 / speed).round() as u64;
    let mut hist = Histogram::<u64>::new_with_bounds(1, 3_600_000_000_000, 3)
        .context("creating the lateness histogram")?;
    let report_ns = (config.report_every * 1e9) as u64;
    let mut next_report = start + report_ns;
    let mut publisher = None;
    let mut log_error = None;
    // The goal is issued when the run starts, on the clock the samples are stamped on.
    ports.publish_goal(config.goal.map(|mut g| {
        g.stamp_ns = wall(0);
        g
    }))?;
    let reason = loop {
        let out = core.output();
        let publish_truth = out.stamp_ns % TRUTH_EVERY_NS < tick_ns;
        ports.publish(out, wall, publish_truth)?;
        report::write_truth(&mut truth, out)?;
        if end_ns.is_some_and(|e| core.now_ns() >= e) {
            break "duration";
        }
        let target = wall(core.now_ns() + tick_ns);
        let mut now = monotonic_ns();
        while now < target {
            if crate::signals::requested() {
                break;
            }
            sleep_until(target)?;
            now = monotonic_ns();
        }
        if crate::signals::requested() {
            break "signal";
        }
        // Lateness of 0 is recorded as 1 ns: the histogram's lowest bound.
        hist.saturating_record((now - target).max(1));
        let k = core.tick_index();
        ports.drain_commands(|cmd, origin| {
            if publisher.is_some_and(|p| p != origin) {
                core.reset_command_sequence();
            }
            publisher = Some(origin);
            if let Err(e) = report::log_command(&mut commands, &cmd) {
                log_error.get_or_insert(e);
            }
            let verdict = core.submit(&cmd);
            report::log_verdict(&verdict, &cmd, k, core.counters().commands.rejected);
        })?;
        if let Some(e) = log_error.take() {
            return Err(e);
        }
        core.step();
        if report_ns > 0 && now >= next_report {
            next_report += report_ns;
            eprintln!(
                "basepush-sim: t={:.1}s {} late_commands={}",
                core.now_ns() as f64 * 1e-9,
                lateness_line(&hist),
                core.counters().commands.late
            );
        }
    };
    if let Some(t) = truth {
        t.finish()?;
    }
    if let Some(c) = commands {
        c.finish()?;
    }
    eprintln!(
        "basepush-sim: {} speed={speed} late_commands={}",
        lateness_line(&hist),
        core.counters().commands.late
    );
    report::print_summary(&core, reason);
    Ok(())
}
