//! The daemon's iceoryx2 ports, opened through `basepush_ipc_types::ipc` so that every
//! service has the quality of service the simulator and the tools expect:
//! latest-value subscriptions for the inputs, the lockstep tick subscription, the
//! status/plan publishers, and the HAL as the loop's [`CommandSink`].

use std::fmt::Debug;

use anyhow::{Context, Result};
use basepush_hal::{BaseCommand, Hal, HalConfig, SendError, StopError};
use basepush_ipc_types::ipc::{self, IpcNode, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{
    CommandMode, ControllerStatus, LockstepTick, ObjectState, Plan, PushGoal, RobotState,
    ServiceNames,
};
use iceoryx2::prelude::ZeroCopySend;

use super::{CommandSink, Inputs, Origin, Sample, SinkError, TickSource};
use crate::config::{Config, RobotPoseSource};

/// Creates a node named `name` that leaves signal handling to the daemon.
pub fn node(name: &str) -> Result<IpcNode> {
    ipc::create_node(name, false).with_context(|| format!("cannot create the node {name:?}"))
}

fn subscriber<T: Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    name: &str,
    qos: Qos,
) -> Result<IpcSubscriber<T>> {
    let service = ipc::open_service::<T>(node, name, qos)?;
    Ok(ipc::subscriber(&service, name)?)
}

fn publisher<T: Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    name: &str,
) -> Result<IpcPublisher<T>> {
    let service = ipc::open_service::<T>(node, name, Qos::Samples)?;
    Ok(ipc::publisher(&service, name)?)
}

/// The three input subscriptions of the control loop.
pub struct IoxInputs {
    robot: IpcSubscriber<RobotState>,
    object: IpcSubscriber<ObjectState>,
    goal: IpcSubscriber<PushGoal>,
    /// Receive calls that failed (a broken connection), since start.
    receive_errors: u64,
}

impl IoxInputs {
    /// Subscribes to RobotState (from `pose_source`), ObjectState and PushGoal under
    /// `names`.
    pub fn open(
        node: &IpcNode,
        names: &ServiceNames,
        pose_source: RobotPoseSource,
    ) -> Result<Self> {
        let robot = match pose_source {
            RobotPoseSource::MotionCapture => names.robot_state(),
            RobotPoseSource::Odometry => names.robot_odometry(),
        };
        Ok(Self {
            robot: subscriber(node, &robot, Qos::Samples)?,
            object: subscriber(node, &names.object_state(), Qos::Samples)?,
            goal: subscriber(node, &names.push_goal(), Qos::Goals)?,
            receive_errors: 0,
        })
    }
}

/// Most samples taken from one stream per cycle: a publisher faster than the loop
/// cannot keep it here (the service buffer overwrites the oldest anyway).
const MAX_DRAIN: usize = 2 * Qos::Samples.buffer_size();

fn drain_one<T: Debug + ZeroCopySend + Copy>(
    sub: &IpcSubscriber<T>,
    errors: &mut u64,
    wrap: fn(T) -> Sample,
    f: &mut dyn FnMut(Origin, Sample),
) {
    for _ in 0..MAX_DRAIN {
        match sub.receive() {
            Ok(Some(sample)) => {
                let origin = Origin(sample.header().publisher_id().value());
                f(origin, wrap(*sample.payload()))
            }
            Ok(None) => return,
            Err(_) => {
                *errors += 1;
                return;
            }
        }
    }
}

impl Inputs for IoxInputs {
    fn drain(&mut self, f: &mut dyn FnMut(Origin, Sample)) {
        drain_one(&self.robot, &mut self.receive_errors, Sample::Robot, f);
        drain_one(&self.object, &mut self.receive_errors, Sample::Object, f);
        drain_one(&self.goal, &mut self.receive_errors, Sample::Goal, f);
    }

    fn receive_errors(&self) -> u64 {
        self.receive_errors
    }
}

/// The HAL configuration that matches the daemon's.
pub fn hal_config(config: &Config) -> HalConfig {
    HalConfig {
        backend: config.runtime.hal,
        prefix: config.runtime.service_prefix.clone(),
        robot: config.base.robot_params(),
        period: config.runtime.period_s,
        feedback_timeout_ns: (config.runtime.hal_feedback_timeout_s * 1e9) as u64,
        node_name: "basepushd-hal".to_owned(),
    }
}

/// The HAL as the loop's command sink. Feedback is drained every health check so
/// that the HAL's freshness is current.
///
/// `H` is the backend: `dyn Hal` as [`basepush_hal::open`] builds it in the daemon,
/// or a concrete one such as the in-process [`SimLink`](basepush_hal::sim::SimLink)
/// of the [harness](super::harness), which runs this very sink.
pub struct HalSink<H: Hal + ?Sized = dyn Hal> {
    hal: Box<H>,
    /// Feedback receive failures, since start.
    feedback_errors: u64,
}

impl HalSink {
    /// Opens the configured backend (on the thread that will use it).
    pub fn open(config: &Config) -> Result<Self> {
        let hal = basepush_hal::open(&hal_config(config)).context("cannot open the HAL")?;
        Ok(Self::new(hal))
    }
}

impl<H: Hal + ?Sized> HalSink<H> {
    /// A sink writing through `hal`.
    pub fn new(hal: Box<H>) -> Self {
        Self {
            hal,
            feedback_errors: 0,
        }
    }

    /// The HAL.
    pub fn hal(&self) -> &H {
        self.hal.as_ref()
    }

    /// The HAL, mutably (between cycles).
    pub fn hal_mut(&mut self) -> &mut H {
        self.hal.as_mut()
    }
}

fn send_error(e: SendError) -> SinkError {
    SinkError(match e {
        SendError::NonFinite { .. } => "HAL refused a non-finite command",
        SendError::SeqNotIncreasing { .. } => "HAL refused a command whose seq did not increase",
        SendError::Transport(_) => "HAL could not publish the command",
    })
}

fn stop_error(e: StopError) -> SinkError {
    SinkError(match e {
        StopError::SeqNotIncreasing { .. } => "HAL refused a stop whose seq did not increase",
        StopError::Transport(_) => "HAL could not publish the stop command",
    })
}

impl<H: Hal + ?Sized> CommandSink for HalSink<H> {
    fn send(&mut self, cmd: &BaseCommand) -> Result<(), SinkError> {
        match cmd.mode {
            CommandMode::Stop => self
                .hal
                .stop(cmd.stamp_ns, cmd.seq)
                .map(|_| ())
                .map_err(stop_error),
            CommandMode::Drive => self.hal.send(cmd).map(|_| ()).map_err(send_error),
        }
    }

    fn healthy(&mut self, now_ns: u64) -> bool {
        loop {
            match self.hal.feedback() {
                Ok(Some(_)) => {}
                Ok(None) => break,
                Err(_) => {
                    self.feedback_errors += 1;
                    break;
                }
            }
        }
        !self.hal.health(now_ns).is_fault()
    }

    fn feedback_errors(&self) -> u64 {
        self.feedback_errors
    }

    fn clamped_commands(&self) -> u64 {
        self.hal.stats().clamps.clamped
    }
}

/// The simulator's lockstep ticks.
pub struct IoxTicks {
    sub: IpcSubscriber<LockstepTick>,
}

impl IoxTicks {
    /// Subscribes to the tick service under `names`.
    pub fn open(node: &IpcNode, names: &ServiceNames) -> Result<Self> {
        Ok(Self {
            sub: subscriber(node, &names.sim_tick(), Qos::Ticks)?,
        })
    }
}

impl TickSource for IoxTicks {
    fn try_next(&mut self) -> Option<LockstepTick> {
        match self.sub.receive() {
            Ok(Some(s)) => Some(*s.payload()),
            _ => None,
        }
    }
}

/// The telemetry thread's publishers.
pub struct IoxStatus {
    /// ControllerStatus.
    pub status: IpcPublisher<ControllerStatus>,
    /// Plan.
    pub plan: IpcPublisher<Plan>,
}

impl IoxStatus {
    /// Opens both publishers under `names`.
    pub fn open(node: &IpcNode, names: &ServiceNames) -> Result<Self> {
        Ok(Self {
            status: publisher(node, &names.controller_status())?,
            plan: publisher(node, &names.plan())?,
        })
    }
}
