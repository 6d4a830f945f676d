//! The ROS 1 link, kept alive across master restarts.
//!
//! rosrust's node (`rosrust::api::Ros`) registers its publishers and subscribers with
//! the master once, when they are created; a restarted master knows nothing of them and
//! rosrust does not re-register. So a thread of its own ("ros-link") owns the node:
//! while the link is down it tries to create the node, the Twist publisher and the
//! Odometry subscriber every `reconnect_period_s`; while it is up it asks the master
//! every `health_period_s` for the system state and checks that this node is still
//! listed as a publisher of the command topic. A failed call means the master is gone,
//! a missing entry means it was restarted: either way the node is dropped and created
//! anew. All of this blocking XML-RPC traffic stays off the command path, which only
//! takes the publisher out of a mutex the link thread holds for a swap.
//!
//! Known limit: rosrust never stops a dropped node's XML-RPC server thread, so each
//! reconnection leaves one idle thread and one listening port behind. A node is only
//! created once the master's port accepts a TCP connection ([`master_reachable`]):
//! while the master is away nothing is created, so nothing piles up (a node created
//! per retry used to leave its threads behind every `reconnect_period_s`).

use crate::config::RosConfig;
use crate::kinematics::BodyTwist;
use crate::msgs::geometry_msgs::{Twist, Vector3};
use crate::msgs::nav_msgs::Odometry;
use crate::odometry::OdomSample;
use crate::pose_relay::RelayTx;
use crate::pose_relay::config::RelayConfig;
use crate::pose_relay::ros1 as relay_ros;
use crate::realtime_ns;
use basepush_ipc_types::clock::monotonic_ns;
use rosrust::api::Ros;
use rosrust::{Publisher, Subscriber};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Why the link could not be started.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The link thread could not be spawned.
    #[error("cannot spawn the ROS link thread: {0}")]
    Spawn(std::io::Error),
}

/// State shared between the link thread and the command path.
#[derive(Default)]
struct Shared {
    publisher: Mutex<Option<Publisher<Twist>>>,
    up: AtomicBool,
    connects: AtomicU64,
    odom_dropped: AtomicU64,
    /// Relayed pose messages dropped because the main loop fell behind.
    relay_dropped: Arc<AtomicU64>,
    stop: AtomicBool,
}

/// A live registration with the master.
struct Node {
    ros: Ros,
    _odom: Subscriber,
    _relay: Vec<Subscriber>,
}

/// Handle to the ROS link thread.
pub struct RosLink {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl RosLink {
    /// Starts the link thread without pose relay. Odometry samples go to `odom_tx` (a
    /// full channel drops the sample and counts it). `ROS_MASTER_URI` / `ROS_IP` must
    /// already be set.
    pub fn start(cfg: &RosConfig, odom_tx: SyncSender<OdomSample>) -> Result<Self, LinkError> {
        // No relayed topic: nothing is ever sent on the relay channel.
        let (relay_tx, _) = std::sync::mpsc::sync_channel(1);
        Self::start_with_relay(cfg, &RelayConfig::default(), odom_tx, relay_tx)
    }

    /// Starts the link thread. Odometry samples go to `odom_tx`, the relayed pose
    /// topics of `relay` to `relay_tx` (a full channel drops the sample and counts
    /// it). `ROS_MASTER_URI` / `ROS_IP` must already be set.
    pub fn start_with_relay(
        cfg: &RosConfig,
        relay: &RelayConfig,
        odom_tx: SyncSender<OdomSample>,
        relay_tx: RelayTx,
    ) -> Result<Self, LinkError> {
        let shared = Arc::new(Shared::default());
        let thread = std::thread::Builder::new()
            .name("ros-link".into())
            .spawn({
                let shared = Arc::clone(&shared);
                let (cfg, relay) = (cfg.clone(), relay.clone());
                move || run(&cfg, &relay, &shared, &odom_tx, &relay_tx)
            })
            .map_err(LinkError::Spawn)?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Whether this node is registered with a live master.
    pub fn is_up(&self) -> bool {
        self.shared.up.load(Ordering::Acquire)
    }

    /// How often the link was (re)established.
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

    /// Publishes one Twist; `false` when the link is down or the send failed.
    pub fn send(&self, t: BodyTwist) -> bool {
        let guard = self
            .shared
            .publisher
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        match guard.as_ref() {
            Some(p) => p.send(twist_msg(t)).is_ok(),
            None => false,
        }
    }

    /// Stops the thread and unregisters from the master.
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

impl Drop for RosLink {
    fn drop(&mut self) {
        self.stop_thread();
    }
}

/// The ROS message of a body twist (everything but linear.x and angular.z zero).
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

/// Whether the master's XML-RPC port (`http://host:port` of `uri`) accepts a TCP
/// connection within `timeout`: a cheap probe that starts no thread, made before a
/// node (whose threads rosrust never stops) is created.
pub fn master_reachable(uri: &str, timeout: Duration) -> bool {
    use std::net::{TcpStream, ToSocketAddrs};
    let Some(rest) = uri.strip_prefix("http://") else {
        return false;
    };
    let authority = rest.split('/').next().unwrap_or_default();
    let Ok(addrs) = authority.to_socket_addrs() else {
        return false;
    };
    addrs
        .into_iter()
        .any(|a| TcpStream::connect_timeout(&a, timeout).is_ok())
}

fn connect(
    cfg: &RosConfig,
    relay: &RelayConfig,
    shared: &Arc<Shared>,
    odom_tx: &SyncSender<OdomSample>,
    relay_tx: &RelayTx,
) -> Result<(Node, Publisher<Twist>), String> {
    // the probe is bounded by the retry period: a slow network answer must not
    // stretch the retries
    let probe = Duration::from_secs_f64(cfg.reconnect_period_s.clamp(0.01, 1.0));
    if !master_reachable(&cfg.master_uri, probe) {
        return Err(format!("nothing listens at {}", cfg.master_uri));
    }
    let ros = Ros::new(&cfg.node_name).map_err(|e| e.to_string())?;
    let publisher = ros
        .publish::<Twist>(&cfg.cmd_vel_topic, 4)
        .map_err(|e| format!("advertise {}: {e}", cfg.cmd_vel_topic))?;
    let tx = odom_tx.clone();
    let counters = Arc::clone(shared);
    let odom = ros
        .subscribe::<Odometry, _>(&cfg.odom_topic, 8, move |msg: Odometry| {
            // Read both clocks first, back to back: the pair defines the offset.
            let mono_rx = monotonic_ns();
            let real_rx = realtime_ns();
            if tx
                .try_send(OdomSample::from_msg(&msg, mono_rx, real_rx))
                .is_err()
            {
                counters.odom_dropped.fetch_add(1, Ordering::Relaxed);
            }
        })
        .map_err(|e| format!("subscribe {}: {e}", cfg.odom_topic))?;
    let relayed = relay_ros::subscribe(&ros, relay, relay_tx, &shared.relay_dropped)?;
    Ok((
        Node {
            ros,
            _odom: odom,
            _relay: relayed,
        },
        publisher,
    ))
}

/// `Ok(())` while the master lists this node as a publisher of the command topic.
fn healthy(cfg: &RosConfig, node: &Node) -> Result<(), String> {
    let state = node
        .ros
        .state()
        .map_err(|e| format!("master unreachable: {e}"))?;
    let me = node.ros.name();
    let listed = state
        .publishers
        .iter()
        .any(|t| t.name == cfg.cmd_vel_topic && t.connections.iter().any(|c| c == me));
    if listed {
        Ok(())
    } else {
        Err("the master no longer knows this node (restarted?)".into())
    }
}

fn run(
    cfg: &RosConfig,
    relay: &RelayConfig,
    shared: &Arc<Shared>,
    odom_tx: &SyncSender<OdomSample>,
    relay_tx: &RelayTx,
) {
    let reconnect = Duration::from_secs_f64(cfg.reconnect_period_s);
    let health = Duration::from_secs_f64(cfg.health_period_s);
    let mut node: Option<Node> = None;
    let mut failures: u64 = 0;
    loop {
        match &node {
            None => match connect(cfg, relay, shared, odom_tx, relay_tx) {
                Ok((n, publisher)) => {
                    *shared
                        .publisher
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner) = Some(publisher);
                    node = Some(n);
                    shared.up.store(true, Ordering::Release);
                    let n = shared.connects.fetch_add(1, Ordering::Relaxed) + 1;
                    tracing::info!(
                        master = %cfg.master_uri,
                        topic = %cfg.cmd_vel_topic,
                        odom = %cfg.odom_topic,
                        connects = n,
                        "ROS link up"
                    );
                    failures = 0;
                }
                Err(e) => {
                    // Say it on the first failure and then every minute or so, not at
                    // every retry.
                    if failures.is_multiple_of(60) {
                        tracing::warn!(master = %cfg.master_uri, error = %e,
                            "ROS master not reachable; retrying every {:?}", reconnect);
                    }
                    failures += 1;
                    if !nap(shared, reconnect) {
                        break;
                    }
                }
            },
            Some(n) => {
                if !nap(shared, health) {
                    break;
                }
                if let Err(e) = healthy(cfg, n) {
                    shared.up.store(false, Ordering::Release);
                    let publisher = shared
                        .publisher
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .take();
                    drop(publisher);
                    node = None;
                    tracing::warn!(error = %e, "ROS link down; reconnecting");
                }
            }
        }
    }
    // Shutdown: unregister (the publisher first, then the node).
    shared.up.store(false, Ordering::Release);
    drop(
        shared
            .publisher
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take(),
    );
    drop(node);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;

    #[test]
    fn the_probe_tells_a_listening_master_from_a_closed_port() {
        let live = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = live.local_addr().unwrap().port();
        let t = Duration::from_millis(200);
        assert!(master_reachable(&format!("http://127.0.0.1:{port}"), t));
        assert!(master_reachable(&format!("http://127.0.0.1:{port}/"), t));
        drop(live);
        assert!(!master_reachable(&format!("http://127.0.0.1:{port}"), t));
        assert!(!master_reachable(&format!("https://127.0.0.1:{port}"), t));
        assert!(!master_reachable("http://no-such-host.invalid:11311", t));
    }
}
