//! The ROS 2 link: a DDS participant (ros2-client on RustDDS, no ROS 2 installation)
//! with a Twist publisher and an Odometry subscription.
//!
//! A thread of its own ("ros2-link") creates the participant, the node and both
//! endpoints (retrying every `ros.reconnect_period_s` while that fails, e.g. when no
//! RTPS port is free), then takes the odometry as it arrives and hands each sample to
//! the main loop through a bounded channel, as the ROS 1 link does.
//!
//! DDS has no master whose presence could tell that the robot is there, and a
//! vanished peer is only forgotten when its participant lease runs out (tens of
//! seconds). So the link counts as up while the base controller is heard: while
//! odometry arrived within `ros2.link_timeout_s`. It goes down when the base
//! controller stops (process killed, robot restarting) and up again, counted in
//! `connects`, when the odometry returns; DDS discovery re-matches the endpoints of a
//! restarted peer by itself. Twists are sent whenever the participant exists.

use crate::config::{BridgeConfig, RosConfig};
use crate::kinematics::BodyTwist;
use crate::link::LinkError;
use crate::odometry::OdomSample;
use crate::pose_relay::RelayTx;
use crate::pose_relay::config::RelayConfig;
use crate::pose_relay::ros2 as relay_ros2;
use crate::realtime_ns;
use crate::ros2_config::{Durability, QosConfig, Reliability, Ros2Config};
use crate::ros2_msgs::{ODOMETRY_TYPE, Odometry, TWIST_TYPE, Twist, Vector3};
use basepush_ipc_types::clock::monotonic_ns;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{self as q, QosProfile};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Subscription,
};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the link thread looks for odometry (at most this much added delay).
const TAKE_PERIOD: Duration = Duration::from_millis(1);

/// State shared between the link thread and the command path.
#[derive(Default)]
struct Shared {
    publisher: Mutex<Option<Publisher<Twist>>>,
    up: AtomicBool,
    connects: AtomicU64,
    odom_dropped: AtomicU64,
    /// Relayed pose messages dropped because the main loop fell behind.
    relay_dropped: AtomicU64,
    stop: AtomicBool,
}

/// The DDS entities of a live link. Field order is drop order: endpoints first.
struct Endpoints {
    odom: Subscription<Odometry>,
    relay: relay_ros2::Subscriptions,
    _node: Node,
    _context: Context,
}

/// Handle to the ROS 2 link thread.
pub struct Ros2Link {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Ros2Link {
    /// Starts the link thread without pose relay. Odometry samples go to `odom_tx` (a
    /// full channel drops the sample and counts it).
    pub fn start(cfg: &BridgeConfig, odom_tx: SyncSender<OdomSample>) -> Result<Self, LinkError> {
        // No relayed topic: nothing is ever sent on the relay channel.
        let (relay_tx, _) = std::sync::mpsc::sync_channel(1);
        let cfg = BridgeConfig {
            relay: RelayConfig::default(),
            ..cfg.clone()
        };
        Self::start_with_relay(&cfg, odom_tx, relay_tx)
    }

    /// Starts the link thread. Odometry samples go to `odom_tx`, the pose relay's
    /// topics (`cfg.relay`, with `ros2.relay_qos`) to `relay_tx` (a full channel drops
    /// the message and counts it).
    pub fn start_with_relay(
        cfg: &BridgeConfig,
        odom_tx: SyncSender<OdomSample>,
        relay_tx: RelayTx,
    ) -> Result<Self, LinkError> {
        let shared = Arc::new(Shared::default());
        let thread = std::thread::Builder::new()
            .name("ros2-link".into())
            .spawn({
                let shared = Arc::clone(&shared);
                let (ros, ros2, relay) = (cfg.ros.clone(), cfg.ros2.clone(), cfg.relay.clone());
                move || {
                    let out = Outputs {
                        odom: odom_tx,
                        relay: relay_tx,
                    };
                    run(&ros, &ros2, &relay, &shared, &out)
                }
            })
            .map_err(LinkError::Spawn)?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Whether the base controller is heard (odometry within the link timeout).
    pub fn is_up(&self) -> bool {
        self.shared.up.load(Ordering::Acquire)
    }

    /// How often the link came up.
    pub fn connects(&self) -> u64 {
        self.shared.connects.load(Ordering::Relaxed)
    }

    /// Odometry samples dropped because the main loop fell behind.
    pub fn odom_dropped(&self) -> u64 {
        self.shared.odom_dropped.load(Ordering::Relaxed)
    }

    /// Relayed pose messages dropped because the main loop fell behind.
    pub fn relay_dropped(&self) -> u64 {
        self.shared.relay_dropped.load(Ordering::Relaxed)
    }

    /// Publishes one Twist; `false` when there is no participant or the write failed.
    pub fn send(&self, t: BodyTwist) -> bool {
        let guard = self
            .shared
            .publisher
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        match guard.as_ref() {
            Some(p) => p.publish(twist_msg(t)).is_ok(),
            None => false,
        }
    }

    /// Stops the thread and deletes the DDS entities (peers see them go).
    pub fn shutdown(mut self) {
        self.stop_thread();
    }

    fn stop_thread(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            // A panic in the link thread has been reported by the panic hook already.
            let _ = t.join();
        }
    }
}

impl Drop for Ros2Link {
    fn drop(&mut self) {
        self.stop_thread();
    }
}

/// The ROS 2 message of a body twist (everything but linear.x and angular.z zero).
pub fn twist_msg(t: BodyTwist) -> Twist {
    Twist {
        linear: Vector3 {
            x: t.v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: t.omega,
        },
    }
}

/// The parts of a ROS 2 Odometry the bridge uses, with the receipt times.
pub fn odom_sample(msg: &Odometry, mono_rx: u64, real_rx: u64) -> OdomSample {
    let p = &msg.pose.pose;
    let t = &msg.twist.twist;
    OdomSample {
        stamp_ns: msg.header.stamp.to_ns(),
        mono_rx,
        real_rx,
        x: p.position.x,
        y: p.position.y,
        q: [
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
            p.orientation.w,
        ],
        v: t.linear.x,
        omega: t.angular.z,
    }
}

/// The ROS 2 QoS profile of a configured one (history keep-last `depth`). A full
/// reliable send window fails the write at once instead of blocking the command
/// path (RustDDS's window is 8192 unacknowledged samples, so only a reader that
/// stopped acknowledging fills it, and then the Twist is lost anyway).
pub fn qos(c: &QosConfig) -> QosProfile {
    let reliability = match c.reliability {
        Reliability::Reliable => q::Reliability::Reliable {
            when_full: q::WhenFull::Fail,
        },
        Reliability::BestEffort => q::Reliability::BestEffort,
    };
    let durability = match c.durability {
        Durability::Volatile => q::Durability::Volatile,
        Durability::TransientLocal => q::Durability::TransientLocal,
    };
    QosProfile::subscription_default()
        .reliability(reliability)
        .durability(durability)
        .history(q::History::KeepLast {
            depth: c.depth as usize,
        })
}

/// A ROS 2 topic name (`/a/b/c`) as ros2-client's namespace + base name.
pub(crate) fn topic_name(full: &str) -> Result<Name, String> {
    let (ns, base) = full.rsplit_once('/').unwrap_or(("", full));
    let ns = if ns.is_empty() { "/" } else { ns };
    Name::new(ns, base).map_err(|e| format!("topic name {full}: {e}"))
}

/// Sleeps `d` in short slices; `false` when asked to stop meanwhile.
fn nap(shared: &Shared, d: Duration) -> bool {
    let end = Instant::now() + d;
    while Instant::now() < end {
        if shared.stop.load(Ordering::Acquire) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10).min(end - Instant::now()));
    }
    !shared.stop.load(Ordering::Acquire)
}

/// Where the link thread hands over what it takes.
struct Outputs {
    odom: SyncSender<OdomSample>,
    relay: RelayTx,
}

fn connect(
    ros: &RosConfig,
    ros2: &Ros2Config,
    relay: &RelayConfig,
) -> Result<(Endpoints, Publisher<Twist>), String> {
    let mut builder = DomainParticipantBuilder::new(ros2.domain_id);
    if !ros2.interfaces.is_empty() {
        builder = builder.with_only_networks(ros2.interfaces.iter().copied());
    }
    let participant = builder
        .build()
        .map_err(|e| format!("DDS participant on domain {}: {e}", ros2.domain_id))?;
    let context = Context::from_domain_participant(participant)
        .map_err(|e| format!("ROS 2 context on domain {}: {e}", ros2.domain_id))?;
    let mut node = context
        .new_node(
            NodeName::new("/", &ros.node_name).map_err(|e| format!("node name: {e}"))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| format!("node: {e}"))?;
    let cmd_topic = node
        .create_topic(
            &topic_name(&ros.cmd_vel_topic)?,
            MessageTypeName::new(TWIST_TYPE.0, TWIST_TYPE.1),
            &qos(&ros2.cmd_vel_qos),
        )
        .map_err(|e| format!("topic {}: {e}", ros.cmd_vel_topic))?;
    let odom_topic = node
        .create_topic(
            &topic_name(&ros.odom_topic)?,
            MessageTypeName::new(ODOMETRY_TYPE.0, ODOMETRY_TYPE.1),
            &qos(&ros2.odom_qos),
        )
        .map_err(|e| format!("topic {}: {e}", ros.odom_topic))?;
    let publisher = node
        .create_publisher::<Twist>(&cmd_topic, None)
        .map_err(|e| format!("publisher {}: {e}", ros.cmd_vel_topic))?;
    let odom = node
        .create_subscription::<Odometry>(&odom_topic, None)
        .map_err(|e| format!("subscription {}: {e}", ros.odom_topic))?;
    let relay = relay_ros2::Subscriptions::create(&mut node, relay, &qos(&ros2.relay_qos))?;
    Ok((
        Endpoints {
            odom,
            relay,
            _node: node,
            _context: context,
        },
        publisher,
    ))
}

/// Takes every waiting Odometry; returns how many arrived.
fn take_odometry(ep: &Endpoints, shared: &Shared, odom_tx: &SyncSender<OdomSample>) -> usize {
    let mut n = 0;
    loop {
        match ep.odom.take() {
            Ok(Some((msg, _info))) => {
                // Read both clocks first, back to back: the pair defines the offset.
                let mono_rx = monotonic_ns();
                let real_rx = realtime_ns();
                n += 1;
                if odom_tx
                    .try_send(odom_sample(&msg, mono_rx, real_rx))
                    .is_err()
                {
                    shared.odom_dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Ok(None) => return n,
            Err(e) => {
                tracing::warn!(error = %e, "taking odometry failed");
                return n;
            }
        }
    }
}

fn run(
    ros: &RosConfig,
    ros2: &Ros2Config,
    relay: &RelayConfig,
    shared: &Arc<Shared>,
    out: &Outputs,
) {
    let reconnect = Duration::from_secs_f64(ros.reconnect_period_s);
    let timeout_ns = (ros2.link_timeout_s * 1e9) as u64;
    let mut failures: u64 = 0;
    let endpoints = loop {
        match connect(ros, ros2, relay) {
            Ok((ep, publisher)) => {
                *shared
                    .publisher
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner) = Some(publisher);
                tracing::info!(
                    domain = ros2.domain_id,
                    topic = %ros.cmd_vel_topic,
                    odom = %ros.odom_topic,
                    "DDS participant up; waiting for the base controller's odometry"
                );
                break ep;
            }
            Err(e) => {
                if failures.is_multiple_of(60) {
                    tracing::warn!(error = %e, "cannot create the DDS participant; retrying every {:?}", reconnect);
                }
                failures += 1;
                if !nap(shared, reconnect) {
                    return;
                }
            }
        }
    };
    let mut last_odom: Option<u64> = None;
    while !shared.stop.load(Ordering::Acquire) {
        if take_odometry(&endpoints, shared, &out.odom) > 0 {
            last_odom = Some(monotonic_ns());
        }
        endpoints.relay.take(&out.relay, &shared.relay_dropped);
        let fresh = last_odom.is_some_and(|t| monotonic_ns().saturating_sub(t) <= timeout_ns);
        if fresh != shared.up.load(Ordering::Acquire) {
            shared.up.store(fresh, Ordering::Release);
            if fresh {
                let n = shared.connects.fetch_add(1, Ordering::Relaxed) + 1;
                tracing::info!(odom = %ros.odom_topic, connects = n, "ROS 2 link up (odometry arriving)");
            } else {
                tracing::warn!(
                    odom = %ros.odom_topic,
                    timeout_s = ros2.link_timeout_s,
                    "ROS 2 link down: no odometry from the base controller"
                );
            }
        }
        std::thread::sleep(TAKE_PERIOD);
    }
    // Shutdown: the publisher first, then the subscription, node and participant.
    shared.up.store(false, Ordering::Release);
    drop(
        shared
            .publisher
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take(),
    );
    drop(endpoints);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2_msgs::Time;

    #[test]
    fn topic_names_split_into_namespace_and_base() {
        assert!(topic_name("/nav_vel").is_ok());
        assert!(topic_name("/mobile_base_controller/odom").is_ok());
        assert!(topic_name("/mobile_base_controller/cmd_vel_unstamped").is_ok());
    }

    #[test]
    fn odometry_fields_are_copied_and_negative_stamps_are_unset() {
        let mut m = Odometry::default();
        m.header.stamp = Time {
            sec: 12,
            nanosec: 345,
        };
        m.pose.pose.position.x = 1.5;
        m.pose.pose.orientation.w = 1.0;
        m.twist.twist.linear.x = 0.25;
        m.twist.twist.angular.z = -0.5;
        let s = odom_sample(&m, 7, 8);
        assert_eq!(s.stamp_ns, 12_000_000_345);
        assert_eq!((s.mono_rx, s.real_rx), (7, 8));
        assert_eq!((s.x, s.v, s.omega), (1.5, 0.25, -0.5));
        assert_eq!(s.q, [0.0, 0.0, 0.0, 1.0]);
        m.header.stamp.sec = -1;
        assert_eq!(odom_sample(&m, 7, 8).stamp_ns, 0);
    }
}
