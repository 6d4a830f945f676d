//! The ROS 2 side of the pose relay: DDS subscriptions (ros2-client) of the configured
//! `geometry_msgs/msg/PoseStamped` or `nav_msgs/msg/Odometry` topics, created and
//! taken by the ROS 2 link's thread, each message copied into a [`PoseInput`] and
//! handed to the bridge loop ([`super::publish`]).

use super::config::{PoseMessage, RelayConfig};
use super::{PoseInput, RelayTx, Stream};
use crate::realtime_ns;
use crate::ros2_link::topic_name;
use crate::ros2_msgs::{ODOMETRY_TYPE, Odometry, POSE_STAMPED_TYPE, PoseStamped};
use basepush_ipc_types::clock::monotonic_ns;
use ros2_client::qos::QosProfile;
use ros2_client::{MessageTypeName, Node, Subscription};
use std::sync::atomic::{AtomicU64, Ordering};

/// A PoseStamped's fields with the receipt times.
pub fn from_pose_stamped(m: &PoseStamped, mono_rx: u64, real_rx: u64) -> PoseInput {
    pose_input!(
        m.header.stamp.to_ns(),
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
        m.header.stamp.to_ns(),
        m.header.frame_id,
        m.pose.pose,
        mono_rx,
        real_rx,
        twist
    )
}

/// One relayed topic's subscription.
enum Sub {
    Pose(Subscription<PoseStamped>),
    Odometry(Subscription<Odometry>),
}

/// The relay's subscriptions on the link's node.
pub struct Subscriptions {
    subs: Vec<(Stream, Sub)>,
}

impl Subscriptions {
    /// Subscribes the configured topics (none when no topic is set) with `qos`.
    pub fn create(node: &mut Node, cfg: &RelayConfig, qos: &QosProfile) -> Result<Self, String> {
        let mut subs = Vec::new();
        for (stream, topic, kind) in [
            (Stream::Object, &cfg.object_topic, cfg.object_type),
            (Stream::Robot, &cfg.robot_topic, cfg.robot_type),
        ] {
            if topic.is_empty() {
                continue;
            }
            let (pkg, ty) = match kind {
                PoseMessage::PoseStamped => POSE_STAMPED_TYPE,
                PoseMessage::Odometry => ODOMETRY_TYPE,
            };
            let t = node
                .create_topic(&topic_name(topic)?, MessageTypeName::new(pkg, ty), qos)
                .map_err(|e| format!("relay topic {topic}: {e}"))?;
            let sub = match kind {
                PoseMessage::PoseStamped => node
                    .create_subscription::<PoseStamped>(&t, None)
                    .map(Sub::Pose),
                PoseMessage::Odometry => node
                    .create_subscription::<Odometry>(&t, None)
                    .map(Sub::Odometry),
            }
            .map_err(|e| format!("relay subscription {topic}: {e}"))?;
            subs.push((stream, sub));
        }
        Ok(Self { subs })
    }

    /// Takes every waiting message and hands it to `tx` (a full channel drops it and
    /// counts it in `dropped`); returns how many arrived.
    pub fn take(&self, tx: &RelayTx, dropped: &AtomicU64) -> usize {
        let mut n = 0;
        for (stream, sub) in &self.subs {
            loop {
                let input = match sub {
                    Sub::Pose(s) => take_one(s, from_pose_stamped),
                    Sub::Odometry(s) => take_one(s, from_odometry),
                };
                let Some(input) = input else { break };
                n += 1;
                if tx.try_send((*stream, input)).is_err() {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        n
    }
}

/// The next waiting message of `s` as a [`PoseInput`]; `None` when there is none (a
/// failed take is logged and ends this round).
fn take_one<M: ros2_client::Message + 'static>(
    s: &Subscription<M>,
    copy: fn(&M, u64, u64) -> PoseInput,
) -> Option<PoseInput> {
    match s.take() {
        Ok(Some((msg, _info))) => {
            // Both clocks first, back to back: the pair defines the offset.
            let (mono, real) = (monotonic_ns(), realtime_ns());
            Some(copy(&msg, mono, real))
        }
        Ok(None) => None,
        Err(e) => {
            tracing::warn!(error = %e, "taking a relayed pose failed");
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2_msgs::Time;

    #[test]
    fn pose_stamped_fields_are_copied_without_a_twist() {
        let mut m = PoseStamped::default();
        m.header.stamp = Time { sec: 3, nanosec: 7 };
        m.header.frame_id = "map".into();
        m.pose.position.x = 1.25;
        m.pose.position.y = -0.5;
        m.pose.orientation.w = 1.0;
        let p = from_pose_stamped(&m, 11, 12);
        assert_eq!(p.stamp_ns, 3_000_000_007);
        assert_eq!((p.mono_rx, p.real_rx), (11, 12));
        assert_eq!((p.frame_id.as_str(), p.x, p.y), ("map", 1.25, -0.5));
        assert_eq!(p.q, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(p.body_twist, None);
    }

    #[test]
    fn odometry_keeps_its_child_frame_twist() {
        let mut m = Odometry::default();
        m.header.frame_id = "world".into();
        m.twist.twist.linear.x = 0.3;
        m.twist.twist.linear.y = -0.1;
        m.twist.twist.angular.z = 0.2;
        let p = from_odometry(&m, 1, 2);
        assert_eq!(p.body_twist, Some([0.3, -0.1, 0.2]));
        assert_eq!(p.frame_id, "world");
    }
}
