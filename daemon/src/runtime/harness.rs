//! The daemon's control loop in-process, against a [`SimCore`](basepush_hal::sim::SimCore)
//! in lockstep: what `basepush eval` runs.
//!
//! [`SimHarness::cycle`] is one lockstep cycle of `basepushd --lockstep` with the
//! iceoryx2 transport taken out and nothing else: the same [`LoopCore`] built from
//! the same [`Config`] ([`CoreSettings::from_config`], [`law::build`]), so the same
//! validation, sequence guards, staleness checks, stop ramps and fallbacks; the same
//! [`HalSink`] over the `sim` backend's command path ([`SimLink`]: refusals, the
//! base's limits, the conversion to wheel speeds); and the samples the process would
//! have received at that tick, in the order it drains them (robot, object, goal).
//! A closed-loop run through the harness therefore gives the command stream, bit for
//! bit, of `basepush-sim --mode lockstep` + `basepushd --lockstep` with the same
//! scenario, seed, goal and configuration (`tests/tests/lockstep_equals_eval.rs`).
//!
//! What the transport does to the samples is reproduced: each input is a
//! latest-value subscription whose buffer keeps the newest
//! [`Qos::Samples.buffer_size()`](basepush_ipc_types::ipc::Qos::buffer_size)
//! samples of a tick, and the HAL's odometry subscription keeps only the newest.
//! The simulator publishes a tick's samples before the tick, so all of them are there
//! when the cycle runs.

use anyhow::{Context, Result};
use basepush_hal::HalStats;
use basepush_hal::sim::{SimLink, TickOutput};
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::Qos;
use basepush_ipc_types::{ObjectState, PushGoal, RobotState, WheelCommand};
use ringbuf::traits::{Consumer, Split};
use ringbuf::{HeapCons, HeapProd, HeapRb};

use super::clock::Tick;
use super::cycle::{CoreSettings, LoopCore};
use super::ports::{HalSink, hal_config};
use super::telemetry::Telemetry;
use super::{ControlLaw, Inputs, Origin, Sample, law};
use crate::config::{Config, RobotPoseSource};
use crate::controller::Controller;

/// What one harness cycle gave.
#[derive(Debug, Clone, Copy)]
pub struct HarnessCycle {
    /// The wheel command the HAL wrote (`None` if it refused the loop's command).
    pub command: Option<WheelCommand>,
    /// The cycle's telemetry record, as the daemon's telemetry thread receives it.
    pub telemetry: Telemetry,
}

/// One tick's samples as the daemon's subscriptions would hold them.
struct TickInputs<'a> {
    robot: &'a [RobotState],
    object: &'a [ObjectState],
    goal: Option<PushGoal>,
}

/// The newest `Qos::Samples` buffer's worth of `v`: iceoryx2's safe overflow
/// drops the oldest samples of a burst longer than the subscriber's buffer.
fn buffered<T>(v: &[T]) -> &[T] {
    &v[v.len().saturating_sub(Qos::Samples.buffer_size())..]
}

impl Inputs for TickInputs<'_> {
    fn drain(&mut self, f: &mut dyn FnMut(Origin, Sample)) {
        for s in buffered(self.robot) {
            f(Origin::LOCAL, Sample::Robot(*s));
        }
        for s in buffered(self.object) {
            f(Origin::LOCAL, Sample::Object(*s));
        }
        if let Some(g) = self.goal.take() {
            f(Origin::LOCAL, Sample::Goal(g));
        }
    }
}

/// The daemon's loop body over an in-process simulator. See the
/// [module documentation](self).
pub struct SimHarness<L: ControlLaw = Controller> {
    core: LoopCore<L>,
    sink: HalSink<SimLink>,
    tx: HeapProd<Telemetry>,
    rx: HeapCons<Telemetry>,
    pose_source: RobotPoseSource,
}

impl SimHarness<Controller> {
    /// The harness of a validated configuration, with the daemon's control law.
    pub fn from_config(config: &Config) -> Result<Self> {
        let law = law::build(config)?;
        Self::new(config, law)
    }
}

impl<L: ControlLaw> SimHarness<L> {
    /// The harness of a validated configuration running `law`.
    pub fn new(config: &Config, law: L) -> Result<Self> {
        let link = SimLink::new(&hal_config(config)).context("cannot build the HAL link")?;
        let (tx, rx) = HeapRb::<Telemetry>::new(2).split();
        Ok(Self {
            core: LoopCore::new(CoreSettings::from_config(config), law),
            sink: HalSink::new(Box::new(link)),
            tx,
            rx,
            pose_source: config.runtime.robot_pose_source,
        })
    }

    /// One lockstep cycle answering the simulator's tick `out` (its samples, stamp
    /// and tick number); `goal` is a PushGoal published before this tick. Submit the
    /// returned command to the simulator, then step it.
    pub fn cycle(&mut self, out: &TickOutput, goal: Option<&PushGoal>) -> HarnessCycle {
        let robot = match self.pose_source {
            RobotPoseSource::MotionCapture => &out.robot_mocap[..],
            RobotPoseSource::Odometry => &out.odometry[..],
        };
        let mut inputs = TickInputs {
            robot,
            object: &out.object_mocap,
            goal: goal.copied(),
        };
        self.sink.hal_mut().deliver_feedback(&out.odometry);
        let tick = Tick {
            seq: out.tick,
            now_ns: out.stamp_ns,
            wake_mono_ns: monotonic_ns(),
            deadline_mono_ns: None,
            lateness_ns: 0,
            missed: 0,
            last: false,
        };
        self.core.cycle(
            &tick,
            &mut inputs,
            &mut self.sink,
            &mut self.tx,
            false,
            true,
        );
        let telemetry = self.rx.try_pop().unwrap_or_default();
        HarnessCycle {
            command: self.sink.hal_mut().take_command(),
            telemetry,
        }
    }

    /// The loop state (counters, deadline monitor, the law).
    pub fn core(&self) -> &LoopCore<L> {
        &self.core
    }

    /// The control law.
    pub fn law(&self) -> &L {
        self.core.law()
    }

    /// The HAL's counters (limits hit, refusals).
    pub fn hal_stats(&self) -> HalStats {
        basepush_hal::Hal::stats(self.sink.hal())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_dynamics::scenario::Scenario;
    use basepush_hal::sim::{SimCore, SimOptions};
    use basepush_ipc_types::{CommandMode, Pose2, SafeStopReason};

    fn scenario() -> Scenario {
        let root = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/scenarios/tiago-box.toml"
        );
        Scenario::load(root).unwrap()
    }

    fn goal() -> PushGoal {
        PushGoal {
            stamp_ns: 0,
            seq: 1,
            id: 1,
            pose: Pose2::new(1.0, 0.0, 0.0),
            pos_tolerance: 0.03,
            yaw_tolerance: 0.05,
        }
    }

    fn run(ticks: u64) -> (Vec<WheelCommand>, Vec<Telemetry>) {
        let config = Config::default();
        let mut h = SimHarness::from_config(&config).unwrap();
        let mut sim =
            SimCore::new(&scenario(), SimOptions::lockstep(7, config.period_ns())).unwrap();
        let (mut cmds, mut recs) = (vec![], vec![]);
        for k in 0..ticks {
            let g = goal();
            let c = h.cycle(sim.output(), (k == 0).then_some(&g));
            cmds.push(c.command.unwrap());
            recs.push(c.telemetry);
            sim.tick(c.command.as_ref());
        }
        (cmds, recs)
    }

    #[test]
    fn the_runtime_stops_until_inputs_and_feedback_arrive_then_the_law_drives() {
        let (cmds, recs) = run(30);
        // Tick 0: nothing has arrived (every sensor has latency): the runtime's stop.
        assert_eq!(cmds[0].mode, CommandMode::Stop.code());
        assert_ne!(recs[0].override_reason, SafeStopReason::None);
        assert_eq!(recs[0].goal_id, 1);
        // Once mocap and odometry flow the law's commands go out, seq = tick.
        let driving = recs
            .iter()
            .position(|r| r.override_reason == SafeStopReason::None);
        assert!(driving.is_some_and(|k| k <= 2), "{driving:?}");
        assert!(cmds.iter().enumerate().all(|(k, c)| c.seq == k as u64));
        assert!(cmds.iter().any(|c| c.left != 0.0 || c.right != 0.0));
    }

    #[test]
    fn two_runs_give_the_same_bits() {
        let bits = |c: &[WheelCommand]| -> Vec<(u64, u64)> {
            c.iter()
                .map(|c| (c.left.to_bits(), c.right.to_bits()))
                .collect()
        };
        assert_eq!(bits(&run(25).0), bits(&run(25).0));
    }
}
