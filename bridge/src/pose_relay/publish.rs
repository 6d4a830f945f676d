//! The iceoryx2 end of the pose relay, the same for ROS 1 and ROS 2: the link's
//! thread hands each message over as a [`PoseInput`]; the bridge loop relays it into
//! an [`ObjectState`] or [`RobotState`] and publishes that.

use super::config::RelayConfig;
use super::{PoseInput, PoseRelay, RelayOutcome, Stream};
use crate::clock_map::ClockMap;
use crate::config::BridgeConfig;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, Qos};
use basepush_ipc_types::{InputBounds, ObjectState, RobotState, ServiceNames};
use std::sync::mpsc::{Receiver, TryRecvError};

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
