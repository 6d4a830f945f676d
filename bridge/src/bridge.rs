//! The bridge's main loop: WheelCommand → Twist, Odometry → RobotState, relayed pose
//! topics → ObjectState / RobotState ([`crate::pose_relay`]), heartbeat.
//!
//! One thread polls the iceoryx2 command service every `poll_period_s` (sleeping in
//! `Node::wait`, which also reports SIGINT/SIGTERM), forwards each fresh command at
//! once and re-sends the ramping Twist at `publish_rate_hz` in between; the ROS traffic
//! that can block (master calls, DDS discovery) lives in the link's own thread
//! ([`crate::base_link`]).
//!
//! Command rules:
//! - a command is used only when it validates (finite, known mode, plausible wheel
//!   speeds), its stamp is at most `command_timeout_s` old and at most
//!   `validation.max_future_s` ahead, it comes from the one publisher the bridge follows
//!   (the first to send; another is refused while that one is live, so a stray
//!   publisher cannot take over), and its `seq` increased. When the stream went
//!   stale the latch is reset, so a restarted daemon is accepted;
//! - wheel speeds become (v, ω), clamped into the velocity limits per axis
//!   ([`clamp_velocity`]) and ramped within the acceleration limits ([`AccelLimiter`]);
//!   a `Stop` command ramps to rest;
//! - no fresh command for `command_timeout_s` → `stop_repeats` zero Twists one
//!   publish period apart, a warning, then silence (twist_mux's other inputs are then
//!   free); SIGTERM/SIGINT → `stop_repeats` zero Twists, then exit.

use crate::base_link::BaseLink;
use crate::clock_map::ClockMap;
use crate::config::BridgeConfig;
use crate::kinematics::{AccelLimiter, BodyTwist, clamp_velocity, wheels_to_body};
use crate::odometry::{OdomSample, to_robot_state};
use crate::pose_relay::RELAY_QUEUE;
use crate::pose_relay::publish::Relays;
use anyhow::{Context, Result};
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcPublisher, Qos};
use basepush_ipc_types::{
    BridgeHeartbeat, CommandMode, InputBounds, RobotState, ServiceNames, SourceLatch, StampCheck,
    Validate, ValidationError, WheelCommand,
};
use iceoryx2::node::NodeWaitFailure;
use std::sync::mpsc::{Receiver, TryRecvError, sync_channel};
use std::time::Duration;

/// Capacity of the odometry hand-over from the ROS callback thread (≈ 1 s at 50 Hz).
const ODOM_QUEUE: usize = 64;

/// Logs the first few occurrences of a repeated event and then every 100th.
fn worth_logging(count: u64) -> bool {
    count <= 5 || count.is_multiple_of(100)
}

/// Whether a wheel command from publisher `origin` may drive the base: valid
/// content, a stamp within `stamps`, from the publisher `latch` follows (another is
/// refused while that one was heard within `live_ns`), with an increasing `seq`.
fn accept_command(
    cmd: &WheelCommand,
    origin: u128,
    limits: &InputBounds,
    stamps: &StampCheck,
    latch: &mut SourceLatch,
    live_ns: u64,
) -> Result<(), ValidationError> {
    cmd.validate(limits)?;
    stamps.check(cmd.stamp_ns)?;
    latch.accept(origin, cmd.seq, stamps.now_ns, live_ns)
}

/// The command path's state.
struct Commands {
    latch: SourceLatch,
    target: BodyTwist,
    limiter: AccelLimiter,
    last_rx_ns: u64,
    last_pub_ns: Option<u64>,
    commanding: bool,
    stops_left: u32,
}

/// Runs the bridge until SIGINT/SIGTERM. Returns after the base was sent zero Twists.
pub fn run(cfg: &BridgeConfig) -> Result<()> {
    let names = ServiceNames::new(cfg.ipc.prefix.clone());
    // The HAL's helpers give every service the same quality of service in every
    // process, whichever of them creates it first.
    let node = ipc::create_node("basepush-tiago-bridge", true)?;
    let cmd_name = names.tiago_wheel_command();
    let cmd_service = ipc::open_service::<WheelCommand>(&node, &cmd_name, Qos::Commands)?;
    let commands = ipc::subscriber(&cmd_service, &cmd_name)?;
    let odom_name = names.robot_odometry();
    let odom_service = ipc::open_service::<RobotState>(&node, &odom_name, Qos::Samples)?;
    let odom_pub = ipc::publisher(&odom_service, &odom_name)?;
    let hb_name = names.tiago_heartbeat();
    let hb_service = ipc::open_service::<BridgeHeartbeat>(&node, &hb_name, Qos::Samples)?;
    let hb_pub = ipc::publisher(&hb_service, &hb_name)?;

    let (odom_tx, odom_rx) = sync_channel::<OdomSample>(ODOM_QUEUE);
    let (relay_tx, relay_rx) = sync_channel(RELAY_QUEUE);
    let mut relays = Relays::open(&node, &names, cfg, relay_rx)?;
    let link =
        BaseLink::start_with_relay(cfg, odom_tx, relay_tx).context("cannot start the ROS link")?;
    tracing::info!(
        prefix = %cfg.ipc.prefix,
        ros = cfg.ros.version,
        master = %cfg.ros.master_uri,
        domain = cfg.ros2.domain_id,
        cmd_vel = %cfg.ros.cmd_vel_topic,
        odom = %cfg.ros.odom_topic,
        "bridge running"
    );

    let t = &cfg.timing;
    let timeout_ns = (t.command_timeout_s * 1e9) as u64;
    let period_ns = (1e9 / t.publish_rate_hz) as u64;
    let hb_period_ns = (1e9 / t.heartbeat_rate_hz) as u64;
    let poll = Duration::from_secs_f64(t.poll_period_s);
    let limits = cfg.validation.bounds();
    let mut hb = BridgeHeartbeat::default();
    let mut clock = ClockMap::new(&cfg.clock);
    let mut odom_seq: u64 = 0;
    let mut next_hb_ns = 0;
    let mut c = Commands {
        latch: SourceLatch::new(),
        target: BodyTwist::default(),
        limiter: AccelLimiter::new(),
        last_rx_ns: 0,
        last_pub_ns: None,
        commanding: false,
        stops_left: 0,
    };
    let mut was_up = false;

    loop {
        let now = monotonic_ns();
        let mut fresh = false;
        loop {
            let (sample, origin) = match commands.receive() {
                Ok(Some(s)) => (*s.payload(), s.header().publisher_id().value()),
                Ok(None) => break,
                Err(e) => {
                    tracing::error!(error = ?e, "receiving wheel commands failed");
                    break;
                }
            };
            let stamps = StampCheck {
                now_ns: now,
                max_age_ns: timeout_ns,
                max_future_ns: cfg.validation.max_future_ns(),
            };
            match accept_command(&sample, origin, &limits, &stamps, &mut c.latch, timeout_ns) {
                Ok(()) => {
                    hb.commands_received += 1;
                    let wanted = if sample.mode == CommandMode::Stop.code() {
                        BodyTwist::default()
                    } else {
                        wheels_to_body(&cfg.base, sample.left, sample.right)
                    };
                    let (target, clamped) = clamp_velocity(&cfg.base, wanted);
                    if clamped {
                        hb.commands_clamped += 1;
                    }
                    c.target = target;
                    c.last_rx_ns = now;
                    fresh = true;
                    if !c.commanding {
                        tracing::info!(seq = sample.seq, "commands arriving: driving the base");
                    }
                    c.commanding = true;
                    c.stops_left = 0;
                }
                Err(e) => {
                    hb.commands_rejected += 1;
                    if worth_logging(hb.commands_rejected) {
                        tracing::warn!(seq = sample.seq, error = %e,
                            rejected = hb.commands_rejected, "wheel command rejected");
                    }
                }
            }
        }

        let since_pub = c.last_pub_ns.map_or(u64::MAX, |p| now.saturating_sub(p));
        if c.commanding && now.saturating_sub(c.last_rx_ns) > timeout_ns {
            c.commanding = false;
            c.stops_left = t.stop_repeats;
            c.limiter.reset();
            c.latch = SourceLatch::new();
            hb.stale_stops += 1;
            tracing::warn!(
                timeout_s = t.command_timeout_s,
                "no fresh wheel command: stopping the base"
            );
        }
        if c.commanding && (fresh || since_pub >= period_ns) {
            let dt = since_pub.min(period_ns) as f64 * 1e-9;
            let (twist, _) = c.limiter.step(&cfg.base, c.target, dt);
            send(&link, &mut hb, twist);
            c.last_pub_ns = Some(now);
        } else if c.stops_left > 0 && since_pub >= period_ns {
            send(&link, &mut hb, BodyTwist::default());
            c.last_pub_ns = Some(now);
            c.stops_left -= 1;
            if c.stops_left == 0 {
                tracing::info!(
                    repeats = t.stop_repeats,
                    "zero Twist sent; quiet until commands return"
                );
            }
        }

        drain_odometry(
            cfg,
            &limits,
            &odom_rx,
            &mut clock,
            &mut odom_seq,
            &mut hb,
            &odom_pub,
        );

        relays.drain(&cfg.relay);

        let up = link.is_up();
        if up != was_up {
            was_up = up;
            // Always beat at once on a link change, so the HAL learns it without delay.
            next_hb_ns = now;
        }
        if now >= next_hb_ns {
            hb.stamp_ns = now;
            hb.seq += 1;
            hb.ros_link_up = u32::from(up);
            hb.commanding = u32::from(c.commanding);
            hb.ros_connects = link.connects();
            if let Err(e) = hb_pub.send_copy(hb) {
                tracing::error!(error = ?e, "heartbeat publish failed");
            }
            next_hb_ns = now + hb_period_ns;
        }

        match node.wait(poll) {
            Ok(()) | Err(NodeWaitFailure::Interrupt) => {}
            Err(NodeWaitFailure::TerminationRequest) => break,
        }
    }

    tracing::info!("termination requested: stopping the base");
    for i in 0..t.stop_repeats {
        if i > 0 {
            std::thread::sleep(Duration::from_nanos(period_ns));
        }
        send(&link, &mut hb, BodyTwist::default());
    }
    // Give rosrust's per-subscriber writer threads (ROS 1) or RustDDS's event loop
    // (ROS 2) time to put the zeros on the wire before the publisher is unregistered
    // and its connections close.
    std::thread::sleep(Duration::from_millis(100));
    hb.stamp_ns = monotonic_ns();
    hb.seq += 1;
    hb.ros_link_up = 0;
    hb.commanding = 0;
    let _ = hb_pub.send_copy(hb);
    relays.log_summary();
    if link.relay_dropped() > 0 {
        tracing::warn!(
            dropped = link.relay_dropped(),
            "relayed pose messages dropped"
        );
    }
    link.shutdown();
    tracing::info!(
        commands = hb.commands_received,
        rejected = hb.commands_rejected,
        twists = hb.twists_published,
        odometry = hb.odometry_received,
        "bridge stopped"
    );
    Ok(())
}

fn send(link: &BaseLink, hb: &mut BridgeHeartbeat, twist: BodyTwist) {
    if link.send(twist) {
        hb.twists_published += 1;
    }
    hb.last_v = twist.v;
    hb.last_omega = twist.omega;
}

fn drain_odometry(
    cfg: &BridgeConfig,
    limits: &InputBounds,
    rx: &Receiver<OdomSample>,
    clock: &mut ClockMap,
    seq: &mut u64,
    hb: &mut BridgeHeartbeat,
    publisher: &IpcPublisher<RobotState>,
) {
    loop {
        let s = match rx.try_recv() {
            Ok(s) => s,
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
        };
        let stamp = clock.map(s.stamp_ns, s.mono_rx, s.real_rx);
        match to_robot_state(&cfg.base, limits, &s, stamp, *seq + 1) {
            Ok(state) => {
                *seq += 1;
                hb.odometry_received += 1;
                hb.last_odometry_ns = stamp;
                if let Err(e) = publisher.send_copy(state) {
                    tracing::error!(error = ?e, "RobotState publish failed");
                }
            }
            Err(e) => {
                hb.odometry_rejected += 1;
                if worth_logging(hb.odometry_rejected) {
                    tracing::warn!(error = %e, rejected = hb.odometry_rejected,
                        "odometry rejected");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u64, stamp_ns: u64) -> WheelCommand {
        WheelCommand {
            stamp_ns,
            seq,
            left: 1.0,
            right: 1.0,
            mode: CommandMode::Drive.code(),
            reserved: 0,
        }
    }

    #[test]
    fn only_the_followed_publisher_drives_until_it_goes_quiet() {
        let live = 200;
        let limits = InputBounds::default();
        let at = |now_ns| StampCheck {
            now_ns,
            max_age_ns: live,
            max_future_ns: 10,
        };
        let mut latch = SourceLatch::new();
        let (daemon, stray) = (1, 2);
        let ok = |r: Result<(), ValidationError>| r.is_ok();
        assert!(ok(accept_command(
            &cmd(1, 1000),
            daemon,
            &limits,
            &at(1000),
            &mut latch,
            live
        )));
        // issue 17: a stray publisher with a higher seq used to be obeyed
        let r = accept_command(&cmd(99, 1050), stray, &limits, &at(1050), &mut latch, live);
        assert!(
            matches!(r, Err(ValidationError::OtherPublisher { .. })),
            "{r:?}"
        );
        assert!(ok(accept_command(
            &cmd(2, 1100),
            daemon,
            &limits,
            &at(1100),
            &mut latch,
            live
        )));
        // content and stamps are checked before the publisher
        let mut nan = cmd(3, 1150);
        nan.left = f64::NAN;
        assert!(!ok(accept_command(
            &nan,
            daemon,
            &limits,
            &at(1150),
            &mut latch,
            live
        )));
        let future = cmd(3, 1300);
        assert!(!ok(accept_command(
            &future,
            daemon,
            &limits,
            &at(1150),
            &mut latch,
            live
        )));
        // the daemon falls silent (killed): a restarted one is followed
        assert!(ok(accept_command(
            &cmd(1, 1400),
            stray,
            &limits,
            &at(1400),
            &mut latch,
            live
        )));
    }
}
