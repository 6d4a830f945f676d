//! The simulator's iceoryx2 node, services and ports.

use basepush_hal::sim::TickOutput;
use basepush_ipc_types::ipc::{
    self, IpcError, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos,
};
use basepush_ipc_types::{
    LockstepTick, ObjectState, PushGoal, RobotState, ServiceNames, SimTruth, WheelCommand,
};
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::service::port_factory::PortFactory;

/// Which of the perception streams the simulator leaves to an external process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct External {
    /// `--no-object-state`: the box's ObjectState comes from outside.
    pub object: bool,
    /// `--no-robot-state`: the robot's motion-capture RobotState comes from outside.
    pub robot: bool,
}

impl External {
    /// Whether any stream is left to an external process.
    pub(crate) fn any(self) -> bool {
        self.object || self.robot
    }
}

/// Publishers and the command subscriber. Fields drop in declaration order: ports,
/// then their services, then the node, which removes the node's resources.
///
/// A stream left to an external perception process has no publisher here (the input
/// services may admit only the publishers they need) but a subscriber, through which
/// lockstep sees when that process has answered a tick's truth.
pub(crate) struct Ports {
    pub mocap: Option<IpcPublisher<RobotState>>,
    pub odometry: IpcPublisher<RobotState>,
    pub object: Option<IpcPublisher<ObjectState>>,
    /// `--no-robot-state`: the external robot_state publisher's samples.
    pub external_mocap: Option<IpcSubscriber<RobotState>>,
    /// `--no-object-state`: the external object_state publisher's samples.
    pub external_object: Option<IpcSubscriber<ObjectState>>,
    pub truth: IpcPublisher<SimTruth>,
    pub tick: IpcPublisher<LockstepTick>,
    pub commands: IpcSubscriber<WheelCommand>,
    /// `--goal`: the goal publisher (history one: a late controller gets the goal).
    pub goal: Option<IpcPublisher<PushGoal>>,
    _goal_service: Option<IpcPubSub<PushGoal>>,
    _services: Services,
    _node: IpcNode,
    pub command_service: String,
}

struct Services {
    _mocap: IpcPubSub<RobotState>,
    _odometry: IpcPubSub<RobotState>,
    _object: IpcPubSub<ObjectState>,
    _truth: IpcPubSub<SimTruth>,
    _tick: IpcPubSub<LockstepTick>,
    _commands: IpcPubSub<WheelCommand>,
}

impl Ports {
    /// Creates the node and every service under `prefix` (and the goal publisher if
    /// `with_goal`); the streams in `external` get a subscriber instead of a publisher.
    pub(crate) fn open(
        prefix: &str,
        with_goal: bool,
        external: External,
    ) -> Result<Self, IpcError> {
        let names = ServiceNames::new(prefix);
        let node = ipc::create_node(&format!("basepush-sim-{prefix}"), false)?;
        let n = |s: String| s;
        let (mocap_n, odo_n, obj_n, truth_n, tick_n, cmd_n) = (
            n(names.robot_state()),
            n(names.robot_odometry()),
            n(names.object_state()),
            n(names.sim_truth()),
            n(names.sim_tick()),
            n(names.sim_wheel_command()),
        );
        let mocap_s = ipc::open_service::<RobotState>(&node, &mocap_n, Qos::Samples)?;
        let odo_s = ipc::open_service::<RobotState>(&node, &odo_n, Qos::Samples)?;
        let obj_s = ipc::open_service::<ObjectState>(&node, &obj_n, Qos::Samples)?;
        let truth_s = ipc::open_service::<SimTruth>(&node, &truth_n, Qos::Samples)?;
        let tick_s = ipc::open_service::<LockstepTick>(&node, &tick_n, Qos::Ticks)?;
        let cmd_s = ipc::open_service::<WheelCommand>(&node, &cmd_n, Qos::Commands)?;
        let (goal, goal_s) = if with_goal {
            let goal_n = names.push_goal();
            let s = ipc::open_service::<PushGoal>(&node, &goal_n, Qos::Goals)?;
            (Some(ipc::publisher(&s, &goal_n)?), Some(s))
        } else {
            (None, None)
        };
        let (mocap, external_mocap) = if external.robot {
            (None, Some(ipc::subscriber(&mocap_s, &mocap_n)?))
        } else {
            (Some(ipc::publisher(&mocap_s, &mocap_n)?), None)
        };
        let (object, external_object) = if external.object {
            (None, Some(ipc::subscriber(&obj_s, &obj_n)?))
        } else {
            (Some(ipc::publisher(&obj_s, &obj_n)?), None)
        };
        Ok(Self {
            mocap,
            odometry: ipc::publisher(&odo_s, &odo_n)?,
            object,
            external_mocap,
            external_object,
            truth: ipc::publisher(&truth_s, &truth_n)?,
            tick: ipc::publisher(&tick_s, &tick_n)?,
            commands: ipc::subscriber(&cmd_s, &cmd_n)?,
            goal,
            _goal_service: goal_s,
            _services: Services {
                _mocap: mocap_s,
                _odometry: odo_s,
                _object: obj_s,
                _truth: truth_s,
                _tick: tick_s,
                _commands: cmd_s,
            },
            _node: node,
            command_service: cmd_n,
        })
    }

    /// Publishes a tick's sensor samples, their stamps mapped by `stamp` (identity in
    /// lockstep, simulated → monotonic time in realtime), and the truth if `truth`.
    /// Streams left to an external process are not published.
    pub(crate) fn publish(
        &self,
        out: &TickOutput,
        stamp: impl Fn(u64) -> u64,
        truth: bool,
    ) -> anyhow::Result<()> {
        if let Some(mocap) = &self.mocap {
            for s in &out.robot_mocap {
                let mut s = *s;
                s.stamp_ns = stamp(s.stamp_ns);
                ipc::send(mocap, s)
                    .map_err(|e| anyhow::anyhow!("publishing robot_state: {e:?}"))?;
            }
        }
        for s in &out.odometry {
            let mut s = *s;
            s.stamp_ns = stamp(s.stamp_ns);
            ipc::send(&self.odometry, s)
                .map_err(|e| anyhow::anyhow!("publishing robot_odometry: {e:?}"))?;
        }
        if let Some(object) = &self.object {
            for s in &out.object_mocap {
                let mut s = *s;
                s.stamp_ns = stamp(s.stamp_ns);
                ipc::send(object, s)
                    .map_err(|e| anyhow::anyhow!("publishing object_state: {e:?}"))?;
            }
        }
        if truth {
            ipc::send(&self.truth, out.truth)
                .map_err(|e| anyhow::anyhow!("publishing sim/truth: {e:?}"))?;
        }
        Ok(())
    }

    /// Publishes the `--goal`, if there is one.
    pub(crate) fn publish_goal(&self, goal: Option<PushGoal>) -> anyhow::Result<()> {
        if let (Some(p), Some(g)) = (&self.goal, goal) {
            ipc::send(p, g).map_err(|e| anyhow::anyhow!("publishing push_goal: {e:?}"))?;
        }
        Ok(())
    }

    /// Whether a controller is connected: something subscribes to the ticks and
    /// something publishes commands. A controller opens its sample subscriptions
    /// before the later of the two (basepushd: inputs, HAL, then ticks), so from now
    /// on every sample reaches it when it is sent, not later through the history.
    pub(crate) fn controller_connected(&self) -> bool {
        self._services
            ._tick
            .dynamic_config()
            .number_of_subscribers()
            > 0
            && self
                ._services
                ._commands
                .dynamic_config()
                .number_of_publishers()
                > 0
    }

    /// Lets subscribers that joined since the last send receive the history (the
    /// newest samples, the goal, then the tick) while the simulator waits. The tick
    /// goes last so that a controller that receives it has the samples before it.
    pub(crate) fn refresh(&self) {
        // A failed refresh only delays a late joiner; the next send retries.
        if let Some(p) = &self.mocap {
            let _ = p.update_connections();
        }
        let _ = self.odometry.update_connections();
        if let Some(p) = &self.object {
            let _ = p.update_connections();
        }
        let _ = self.truth.update_connections();
        if let Some(g) = &self.goal {
            let _ = g.update_connections();
        }
        let _ = self.tick.update_connections();
    }

    /// Every pending command with the id of its publisher.
    pub(crate) fn drain_commands(
        &self,
        mut f: impl FnMut(WheelCommand, UniquePublisherId),
    ) -> anyhow::Result<()> {
        while let Some(sample) = self
            .commands
            .receive()
            .map_err(|e| anyhow::anyhow!("receiving from {}: {e:?}", self.command_service))?
        {
            f(*sample.payload(), sample.origin());
        }
        Ok(())
    }

    /// Discards what the external perception publishers sent so far, so that
    /// [`Ports::external_answered`] waits for samples sent after this call.
    pub(crate) fn forget_external(&self) -> anyhow::Result<()> {
        if let Some(s) = &self.external_mocap {
            ipc::receive_latest(s).map_err(|e| anyhow::anyhow!("receiving robot_state: {e:?}"))?;
        }
        if let Some(s) = &self.external_object {
            ipc::receive_latest(s).map_err(|e| anyhow::anyhow!("receiving object_state: {e:?}"))?;
        }
        Ok(())
    }

    /// Whether every external stream has delivered a sample since the last
    /// [`Ports::forget_external`]; `seen` keeps what was already seen across polls
    /// (robot, object).
    pub(crate) fn external_answered(&self, seen: &mut (bool, bool)) -> anyhow::Result<bool> {
        if let Some(s) = &self.external_mocap {
            seen.0 |= s
                .has_samples()
                .map_err(|e| anyhow::anyhow!("polling robot_state: {e:?}"))?;
        } else {
            seen.0 = true;
        }
        if let Some(s) = &self.external_object {
            seen.1 |= s
                .has_samples()
                .map_err(|e| anyhow::anyhow!("polling object_state: {e:?}"))?;
        } else {
            seen.1 = true;
        }
        Ok(seen.0 && seen.1)
    }
}
