//! Lockstep mode: simulated time advances only when the controller has answered the
//! current tick, so a closed-loop run is the same however loaded the machine is.
//!
//! Before tick 0 the simulator waits (up to `--lockstep-timeout`) until a controller
//! is connected, so that tick 0's samples and the `--goal` reach it when they are
//! sent: the run then does not depend on which process started first.
//!
//! Each tick: publish the tick's sensor samples and truth (at tick 0 also the goal);
//! with a stream left to an external perception process (`--no-object-state`,
//! `--no-robot-state`), wait up to `--perception-wait` wall-clock seconds for that
//! process to publish a sample after this tick's truth (one that answers the truth), so
//! the controller sees it with the tick; then `LockstepTick { seq }`; feed every command that arrives to the simulator
//! (rejections are counted there); the tick is answered by the first command whose
//! `seq` is at least the tick's (a controller that runs ahead must not dead-lock the
//! run); then step.

use std::time::{Duration, Instant};

use anyhow::bail;
use basepush_hal::sim::SimCore;
use basepush_ipc_types::LockstepTick;
use basepush_ipc_types::ipc;

use crate::Config;
use crate::ports::Ports;
use crate::report::{self, CommandLog, TruthFile};

/// Waits until a controller is connected; false if a signal came first.
fn wait_for_controller(config: &Config, ports: &Ports) -> anyhow::Result<bool> {
    let started = Instant::now();
    while !ports.controller_connected() {
        if crate::signals::requested() {
            return Ok(false);
        }
        if started.elapsed() > config.lockstep_timeout {
            bail!(
                "lockstep: no controller connected within {:?} (nothing subscribes to \
                 the ticks or publishes on `{}`; is it running with prefix `{}`?)",
                config.lockstep_timeout,
                ports.command_service,
                config.prefix
            );
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(true)
}

/// Waits up to `--perception-wait` for the external perception publishers to answer
/// this tick's truth; false if a signal came first. A process that does not answer in
/// time (killed, stalled) leaves the tick to go out without its sample: the controller
/// then sees its input age, as it would on the robot.
fn wait_for_perception(config: &Config, ports: &Ports) -> anyhow::Result<bool> {
    if !config.external.any() || config.perception_wait.is_zero() {
        return Ok(true);
    }
    let started = Instant::now();
    let mut seen = (false, false);
    let mut polls = 0u32;
    while !ports.external_answered(&mut seen)? {
        if started.elapsed() > config.perception_wait {
            break;
        }
        polls = polls.wrapping_add(1);
        if polls.is_multiple_of(256) && crate::signals::requested() {
            return Ok(false);
        }
        if polls < SPIN_POLLS {
            std::thread::yield_now();
        } else {
            std::thread::sleep(POLL_SLEEP);
        }
    }
    Ok(true)
}

/// Polls before the waiting loop starts to sleep between polls.
const SPIN_POLLS: u32 = 200;
/// Sleep between polls once spinning is over.
const POLL_SLEEP: Duration = Duration::from_micros(20);

pub(crate) fn run(
    config: &Config,
    mut core: SimCore,
    ports: &Ports,
    mut truth: Option<TruthFile>,
    mut commands: Option<CommandLog>,
) -> anyhow::Result<()> {
    let mut publisher = None;
    if !wait_for_controller(config, ports)? {
        report::print_summary(&core, "signal");
        return Ok(());
    }
    let mut log_error = None;
    let end = loop {
        let k = core.tick_index();
        let out = core.output();
        ports.forget_external()?;
        ports.publish(out, |t| t, true)?;
        if k == 0 {
            ports.publish_goal(config.goal)?;
        }
        if !wait_for_perception(config, ports)? {
            break "signal";
        }
        report::write_truth(&mut truth, out)?;
        let last = config.ticks == Some(k);
        let tick = LockstepTick {
            stamp_ns: out.stamp_ns,
            seq: k,
            period_ns: core.period_ns(),
            last: u32::from(last),
            reserved: 0,
        };
        ipc::send(&ports.tick, tick).map_err(|e| anyhow::anyhow!("publishing sim/tick: {e:?}"))?;
        if last {
            break "duration";
        }
        let started = Instant::now();
        let mut polls = 0u32;
        let mut answered = false;
        while !answered {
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
                answered |= cmd.seq >= k;
            })?;
            if let Some(e) = log_error.take() {
                return Err(e);
            }
            if answered {
                break;
            }
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(256) {
                if crate::signals::requested() {
                    break;
                }
                ports.refresh();
                if started.elapsed() > config.lockstep_timeout {
                    report::print_summary(&core, "timeout");
                    bail!(
                        "lockstep: no command with seq ≥ {k} arrived on `{}` within {:?} \
                         (is the controller running with prefix `{}`?)",
                        ports.command_service,
                        config.lockstep_timeout,
                        config.prefix
                    );
                }
            }
            if polls < SPIN_POLLS {
                std::thread::yield_now();
            } else {
                std::thread::sleep(POLL_SLEEP);
            }
        }
        if !answered {
            break "signal";
        }
        core.step();
    };
    if let Some(t) = truth {
        t.finish()?;
    }
    if let Some(c) = commands {
        c.finish()?;
    }
    report::print_summary(&core, end);
    Ok(())
}
