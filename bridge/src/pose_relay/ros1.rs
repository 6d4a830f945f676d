//! The ROS 1 side of the pose relay: rosrust subscribers that copy a
//! `geometry_msgs/PoseStamped` or `nav_msgs/Odometry` into a [`PoseInput`] in their
//! callback, and the bridge loop's end that relays them into iceoryx2.

use super::config::{PoseMessage, RelayConfig};
use super::{PoseInput, PoseRelay, RelayOutcome};
use crate::clock_map::ClockMap;
use crate::config::BridgeConfig;
use crate::msgs::geometry_msgs::PoseStamped;
use crate::msgs::nav_msgs::Odometry;
use crate::msgs::std_msgs::Header;
use crate::realtime_ns;
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, Qos};
use basepush_ipc_types::{InputBounds, ObjectState, RobotState, ServiceNames};
use rosrust::Subscriber;
use rosrust::api::Ros;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError};

/// Which relayed stream a message belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The box.
    Object,
    /// The robot (motion capture).
    Robot,
}

/// The hand-over from the ROS callbacks to the bridge loop.
pub type RelayTx = SyncSender<(Stream, PoseInput)>;

/// Capacity of the hand-over (≈ 1 s at 60 Hz).
pub const RELAY_QUEUE: usize = 64;

fn stamp_ns(h: &Header) -> u64 {
    u64::from(h.stamp.sec) * 1_000_000_000 + u64::from(h.stamp.nsec)
}

/// A PoseStamped's fields with the receipt times.
pub fn from_pose_stamped(m: &PoseStamped, mono_rx: u64, real_rx: u64) -> PoseInput {
    let p = &m.pose;
    PoseInput {
        stamp_ns: stamp_ns(&m.header),
        mono_rx,
        real_rx,
        frame_id: m.header.frame_id.clone(),
        x: p.position.x,
        y: p.position.y,
        q: [
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
            p.orientation.w,
        ],
        body_twist: None,
    }
}

/// An Odometry's fields (pose and child-frame twist) with the receipt times.
pub fn from_odometry(m: &Odometry, mono_rx: u64, real_rx: u64) -> PoseInput {
    let p = &m.pose.pose;
    let t = &m.twist.twist;
    PoseInput {
        stamp_ns: stamp_ns(&m.header),
        mono_rx,
        real_rx,
        frame_id: m.header.frame_id.clone(),
        x: p.position.x,
        y: p.position.y,
        q: [
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
            p.orientation.w,
        ],
        body_twist: Some([t.linear.x, t.linear.y, t.angular.z]),
    }
}

fn subscribe_one(
    ros: &Ros,
    topic: &str,
    kind: PoseMessage,
    stream: Stream,
    tx: &RelayTx,
    dropped: &Arc<AtomicU64>,
) -> Result<Subscriber, String> {
    let (tx, dropped) = (tx.clone(), Arc::clone(dropped));
    let hand_over = move |input: PoseInput| {
        if tx.try_send((stream, input)).is_err() {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    };
    let r = match kind {
        PoseMessage::PoseStamped => ros.subscribe::<PoseStamped, _>(topic, 8, move |m| {
            // Both clocks first, back to back: the pair defines the offset.
            let (mono, real) = (monotonic_ns(), realtime_ns());
            hand_over(from_pose_stamped(&m, mono, real));
        }),
        PoseMessage::Odometry => ros.subscribe::<Odometry, _>(topic, 8, move |m| {
            let (mono, real) = (monotonic_ns(), realtime_ns());
            hand_over(from_odometry(&m, mono, real));
        }),
    };
    r.map_err(|e| format!("subscribe {topic}: {e}"))
}

/// The configured relay subscribers on `ros`.
pub fn subscribe(
    ros: &Ros,
    cfg: &RelayConfig,
    tx: &RelayTx,
    dropped: &Arc<AtomicU64>,
) -> Result<Vec<Subscriber>, String> {
    let mut subs = Vec::new();
    if !cfg.object_topic.is_empty() {
        subs.push(subscribe_one(
            ros,
            &cfg.object_topic,
            cfg.object_type,
            Stream::Object,
            tx,
            dropped,
        )?);
    }
    if !cfg.robot_topic.is_empty() {
        subs.push(subscribe_one(
            ros,
            &cfg.robot_topic,
            cfg.robot_type,
            Stream::Robot,
            tx,
            dropped,
        )?);
    }
    Ok(subs)
}

/// A relayed stream's relay and its iceoryx2 publisher.
struct Out<T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static> {
    relay: PoseRelay,
    publisher: IpcPublisher<T>,
    _service: IpcPubSub<T>,
    name: String,
}

/// The bridge loop's end of the relay.
pub struct Relays {
    object: Option<Out<ObjectState>>,
    robot: Option<Out<RobotState>>,
    rx: Receiver<(Stream, PoseInput)>,
    limits: InputBounds,
}

fn out<T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    node: &IpcNode,
    name: String,
    cfg: &BridgeConfig,
) -> anyhow::Result<Out<T>> {
    let service = ipc::open_service::<T>(node, &name, Qos::Samples)?;
    let publisher = ipc::publisher(&service, &name)?;
    Ok(Out {
        relay: PoseRelay::new(cfg.relay.settings(), ClockMap::new(&cfg.clock)),
        publisher,
        _service: service,
        name,
    })
}

fn log<T>(stream: &str, topic: &str, o: &RelayOutcome<T>) {
    if let (Err(e), true) = (&o.result, o.first_of_its_kind) {
        tracing::warn!(stream, topic, error = %e,
            "pose message rejected (logged once per kind; counted in the relay summary)");
    }
}

impl Relays {
    /// Publishers for the configured streams (none when no topic is set).
    pub fn open(
        node: &IpcNode,
        names: &ServiceNames,
        cfg: &BridgeConfig,
        rx: Receiver<(Stream, PoseInput)>,
    ) -> anyhow::Result<Self> {
        let object = if cfg.relay.object_topic.is_empty() {
            None
        } else {
            Some(out::<ObjectState>(node, names.object_state(), cfg)?)
        };
        let robot = if cfg.relay.robot_topic.is_empty() {
            None
        } else {
            Some(out::<RobotState>(node, names.robot_state(), cfg)?)
        };
        Ok(Self {
            object,
            robot,
            rx,
            limits: cfg.validation.bounds(),
        })
    }

    /// Relays every message received since the last call.
    pub fn drain(&mut self, cfg: &RelayConfig) {
        loop {
            let (stream, input) = match self.rx.try_recv() {
                Ok(m) => m,
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
            };
            match stream {
                Stream::Object => {
                    if let Some(o) = &mut self.object {
                        let r = o.relay.object(&input, &self.limits);
                        log("object", &cfg.object_topic, &r);
                        if let Ok(s) = r.result
                            && let Err(e) = o.publisher.send_copy(s)
                        {
                            tracing::error!(error = ?e, service = %o.name, "publish failed");
                        }
                    }
                }
                Stream::Robot => {
                    if let Some(o) = &mut self.robot {
                        let r = o.relay.robot(&input, &self.limits);
                        log("robot", &cfg.robot_topic, &r);
                        if let Ok(s) = r.result
                            && let Err(e) = o.publisher.send_copy(s)
                        {
                            tracing::error!(error = ?e, service = %o.name, "publish failed");
                        }
                    }
                }
            }
        }
    }

    /// Logs each stream's counters (at shutdown).
    pub fn log_summary(&self) {
        for (stream, c) in [
            ("object", self.object.as_ref().map(|o| o.relay.counters())),
            ("robot", self.robot.as_ref().map(|o| o.relay.counters())),
        ] {
            if let Some(c) = c {
                tracing::info!(
                    stream,
                    relayed = c.relayed,
                    wrong_frame = c.wrong_frame,
                    rejected = c.rejected,
                    warming_up = c.warming_up,
                    "pose relay"
                );
            }
        }
    }
}
