//! The ROS 1 side of the pose relay: rosrust subscribers that copy a
//! `geometry_msgs/PoseStamped` or `nav_msgs/Odometry` into a [`PoseInput`] in their
//! callback and hand it to the bridge loop ([`super::publish`]).

use super::config::{PoseMessage, RelayConfig};
use super::{PoseInput, RelayTx, Stream};
use crate::msgs::geometry_msgs::PoseStamped;
use crate::msgs::nav_msgs::Odometry;
use crate::msgs::std_msgs::Header;
use crate::realtime_ns;
use basepush_ipc_types::clock::monotonic_ns;
use rosrust::Subscriber;
use rosrust::api::Ros;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

fn stamp_ns(h: &Header) -> u64 {
    u64::from(h.stamp.sec) * 1_000_000_000 + u64::from(h.stamp.nsec)
}

/// A PoseStamped's fields with the receipt times.
pub fn from_pose_stamped(m: &PoseStamped, mono_rx: u64, real_rx: u64) -> PoseInput {
    pose_input!(
        stamp_ns(&m.header),
        m.header.frame_id,
        m.pose,
        mono_rx,
        real_rx,
        None
    )
}

/// An Odometry's fields (pose and child-frame twist) with the receipt times.
pub fn from_odometry(m: &Odometry, mono_rx: u64, real_rx: u64) -> PoseInput {
    let t = &m.twist.twist;
    let twist = Some([t.linear.x, t.linear.y, t.angular.z]);
    pose_input!(
        stamp_ns(&m.header),
        m.header.frame_id,
        m.pose.pose,
        mono_rx,
        real_rx,
        twist
    )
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
