//! [`SimCore`]: the deterministic simulator — a [`World`], the base's command rules
//! and the sensor model — advanced one control period (a *tick*) at a time.
//!
//! Everything that affects a run's outcome lives here, so that `basepush-sim` (which
//! only moves these values over iceoryx2) and an in-process episode (`basepush eval`)
//! produce the same bits from the same scenario, seed and commands.
//!
//! # Timeline
//!
//! Time is counted in integer nanoseconds of simulated time from 0. Tick `k` is the
//! instant `t_k = k · period`. [`SimCore::output`] holds what the world looks like at
//! the current tick: the sensor samples that became available in `(t_{k−1}, t_k]`
//! (stamped with their measurement instants), the truth at `t_k`, and the world
//! states after each step of the period that ended at `t_k` (at tick 0: the initial
//! state). The controller answers tick `k` with a command ([`SimCore::submit`]);
//! [`SimCore::step`] then runs `period / dt` world steps under the base's command
//! rules and makes tick `k + 1` current.
//!
//! ```no_run
//! # use basepush_hal::sim::{SimCore, SimOptions};
//! # fn controller(_: &basepush_hal::sim::TickOutput) -> basepush_ipc_types::WheelCommand { todo!() }
//! let scenario = basepush_dynamics::scenario::Scenario::load("config/scenarios/tiago-box.toml")?;
//! let mut sim = SimCore::new(&scenario, SimOptions::lockstep(1, 100_000_000))?;
//! for _ in 0..100 {
//!     let cmd = controller(sim.output());
//!     sim.tick(Some(&cmd));
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! After construction nothing allocates: every buffer is sized for the worst tick.
//!
//! [`SimLink`] is the `sim` HAL backend for a `SimCore` in the same process: the
//! command path of `SimHal` (the shared [`CommandShaper`]) without the shared memory,
//! which `basepushd`'s loop body runs against in `basepush eval`.

pub mod command_log;
mod gate;
mod link;
mod ring;
mod sensors;

use basepush_dynamics::RobotParams;
use basepush_dynamics::scenario::{Scenario, Sensors};
use basepush_dynamics::world::{World, WorldError, WorldState};
use basepush_ipc_types::{
    InputBounds, ObjectState, Pose2, RobotSource, RobotState, SimTruth, Twist2, ValidationError,
    WheelCommand,
};

pub use crate::command_port::CommandShaper;
pub use command_log::{COMMAND_LOG_HEADER, CommandLine};
pub use gate::{BaseMode, CommandCounters, CommandRules, Verdict};
pub use link::SimLink;
pub use sensors::StreamCounters;

use gate::Gate;
use sensors::{Kind, Stream, object_sample, robot_sample, to_ns};

/// Options of a run besides the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Seed of the sensor noise and dropout.
    pub seed: u64,
    /// Length of one tick, ns: a whole number of world steps.
    pub period_ns: u64,
    /// False: the sensors deliver the truth, without noise or dropout (latency stays).
    pub noise: bool,
    /// The base's command rules (hold time, lateness, what is absurd).
    pub rules: CommandRules,
}

impl SimOptions {
    /// Lockstep defaults for a control period of `period_ns`: noise on, commands held
    /// 0.25 s, late after 1.5 periods, the default plausibility limits.
    pub fn lockstep(seed: u64, period_ns: u64) -> Self {
        Self {
            seed,
            period_ns,
            noise: true,
            rules: CommandRules {
                hold_ns: 250_000_000,
                late_ns: period_ns + period_ns / 2,
                limits: InputBounds::default(),
            },
        }
    }
}

/// Why a simulator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The scenario does not make a valid world.
    #[error("the scenario does not make a valid world: {0}")]
    World(#[from] WorldError),
    /// An option is out of range.
    #[error("`{key}` = {value} is invalid: {allowed}")]
    BadOption {
        /// The option.
        key: &'static str,
        /// Its value, printed.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

/// Everything the simulator has to say at one tick. Its buffers are allocated once and
/// refilled in place.
#[derive(Debug, Clone)]
pub struct TickOutput {
    /// The tick number.
    pub tick: u64,
    /// The tick's simulated time, ns.
    pub stamp_ns: u64,
    /// Robot states from motion capture that became available during the period.
    pub robot_mocap: Vec<RobotState>,
    /// Robot states from wheel odometry that became available during the period.
    pub odometry: Vec<RobotState>,
    /// Box states from motion capture that became available during the period.
    pub object_mocap: Vec<ObjectState>,
    /// The ground truth at the tick.
    pub truth: SimTruth,
    /// The world after each step of the period (at tick 0: the initial state), the
    /// rows of the truth file.
    pub steps: Vec<WorldState>,
    /// What the base did in the period's last step.
    pub base: BaseMode,
    /// Wheel targets (left, right) in force in the period's last step, rad/s.
    pub wheel_targets: (f64, f64),
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimCounters {
    /// Ticks stepped.
    pub ticks: u64,
    /// The command stream.
    pub commands: CommandCounters,
    /// Robot motion capture.
    pub robot_mocap: StreamCounters,
    /// Wheel odometry.
    pub odometry: StreamCounters,
    /// Box motion capture.
    pub object_mocap: StreamCounters,
}

/// The simulator. See the [module documentation](self).
#[derive(Debug, Clone)]
pub struct SimCore {
    world: World,
    robot: RobotParams,
    dt: f64,
    dt_ns: u64,
    steps_per_tick: u64,
    period_ns: u64,
    now_ns: u64,
    gate: Gate,
    robot_mocap: Stream<RobotState>,
    odometry: Stream<RobotState>,
    object_mocap: Stream<ObjectState>,
    out: TickOutput,
}

fn bad(key: &'static str, value: impl ToString, allowed: impl Into<String>) -> SimError {
    SimError::BadOption {
        key,
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

impl SimCore {
    /// A simulator of `scenario` (world, initial poses, `[sensors]`) with `options`.
    pub fn new(scenario: &Scenario, options: SimOptions) -> Result<Self, SimError> {
        Self::with_sensors(scenario, &scenario.sensors, options)
    }

    /// As [`SimCore::new`] with other sensor streams than the scenario's.
    pub fn with_sensors(
        scenario: &Scenario,
        sensors: &Sensors,
        options: SimOptions,
    ) -> Result<Self, SimError> {
        let dt = scenario.dt;
        let dt_ns = to_ns(dt);
        if dt_ns == 0 || ((dt_ns as f64) * 1e-9 - dt).abs() > 1e-6 * dt {
            return Err(bad("sim.dt", dt, "a whole number of nanoseconds ≥ 1 ns"));
        }
        let period_ns = options.period_ns;
        if period_ns == 0 || !period_ns.is_multiple_of(dt_ns) {
            return Err(bad(
                "period",
                format!("{} s", period_ns as f64 * 1e-9),
                format!("a positive multiple of sim.dt = {dt} s"),
            ));
        }
        if options.rules.late_ns == 0 {
            return Err(bad("late", "0 s", "a positive time"));
        }
        let world = World::new(
            scenario.world_config(),
            scenario.robot_pose,
            scenario.box_pose,
        )?;
        let seed = options.seed;
        let noise = options.noise;
        let robot_mocap = Stream::new(
            Kind::RobotMocap,
            sensors.robot_mocap,
            noise,
            seed,
            period_ns,
        );
        let odometry = Stream::new(Kind::Odometry, sensors.odometry, noise, seed, period_ns);
        let object_mocap = Stream::new(
            Kind::ObjectMocap,
            sensors.object_mocap,
            noise,
            seed,
            period_ns,
        );
        let steps_per_tick = period_ns / dt_ns;
        let out = TickOutput {
            tick: 0,
            stamp_ns: 0,
            robot_mocap: Vec::with_capacity(robot_mocap.max_burst()),
            odometry: Vec::with_capacity(odometry.max_burst()),
            object_mocap: Vec::with_capacity(object_mocap.max_burst()),
            truth: SimTruth::default(),
            steps: Vec::with_capacity(steps_per_tick as usize),
            base: BaseMode::Rest,
            wheel_targets: (0.0, 0.0),
        };
        let mut sim = Self {
            robot: scenario.robot,
            dt,
            dt_ns,
            steps_per_tick,
            period_ns,
            now_ns: 0,
            gate: Gate::new(scenario.robot, options.rules),
            world,
            robot_mocap,
            odometry,
            object_mocap,
            out,
        };
        let s = sim.world.state();
        sim.out.steps.push(s);
        sim.measure(&s, 0);
        sim.deliver();
        sim.out.truth = truth(&s, 0, 0);
        Ok(sim)
    }

    /// The current tick's output.
    pub fn output(&self) -> &TickOutput {
        &self.out
    }

    /// The current tick.
    pub fn tick_index(&self) -> u64 {
        self.out.tick
    }

    /// The current tick's simulated time, ns.
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Length of a tick, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// World steps per tick.
    pub fn steps_per_tick(&self) -> u64 {
        self.steps_per_tick
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Submits a command at the current tick. Rejected commands are counted and
    /// ignored: the base goes on under its rules (hold, then brake).
    pub fn submit(&mut self, cmd: &WheelCommand) -> Verdict {
        self.gate.submit(cmd, self.now_ns)
    }

    /// Forgets the command stream's sequence history: call when its publisher was
    /// replaced (a restarted controller numbers from 0 again).
    pub fn reset_command_sequence(&mut self) {
        self.gate.reset_sequence();
    }

    /// Advances one tick under the commands submitted so far and returns the new
    /// tick's output.
    pub fn step(&mut self) -> &TickOutput {
        self.out.steps.clear();
        let mut last = self.world.state();
        for i in 0..self.steps_per_tick {
            let start_ns = self.now_ns + i * self.dt_ns;
            let (left, right) = self.gate.setpoint(start_ns, self.dt);
            self.world.set_wheel_command(left, right);
            self.world.step();
            last = self.world.state();
            self.out.steps.push(last);
            self.out.wheel_targets = (left, right);
            self.measure(&last, start_ns + self.dt_ns);
        }
        self.now_ns += self.period_ns;
        self.out.tick += 1;
        self.out.stamp_ns = self.now_ns;
        self.out.base = self.gate.mode();
        self.deliver();
        self.out.truth = truth(&last, self.now_ns, self.out.tick);
        &self.out
    }

    /// [`SimCore::submit`] `cmd` (if any), then [`SimCore::step`].
    pub fn tick(&mut self, cmd: Option<&WheelCommand>) -> &TickOutput {
        if let Some(c) = cmd {
            self.submit(c);
        }
        self.step()
    }

    /// Counters since start.
    pub fn counters(&self) -> SimCounters {
        SimCounters {
            ticks: self.out.tick,
            commands: self.gate.counters(),
            robot_mocap: self.robot_mocap.counters(),
            odometry: self.odometry.counters(),
            object_mocap: self.object_mocap.counters(),
        }
    }

    /// The reason of the most recent rejected command.
    pub fn last_rejection(&self) -> Option<ValidationError> {
        self.gate.last_rejection()
    }

    fn measure(&mut self, s: &WorldState, end_ns: u64) {
        let robot = self.robot;
        if self.robot_mocap.due(end_ns) {
            self.robot_mocap.measure(end_ns, |n, seq| {
                robot_sample(n, &robot, s, end_ns, seq, RobotSource::MotionCapture)
            });
        }
        if self.odometry.due(end_ns) {
            self.odometry.measure(end_ns, |n, seq| {
                robot_sample(n, &robot, s, end_ns, seq, RobotSource::Odometry)
            });
        }
        if self.object_mocap.due(end_ns) {
            self.object_mocap
                .measure(end_ns, |n, seq| object_sample(n, s, end_ns, seq));
        }
    }

    fn deliver(&mut self) {
        let now = self.now_ns;
        self.out.robot_mocap.clear();
        self.out.odometry.clear();
        self.out.object_mocap.clear();
        self.robot_mocap.deliver(now, &mut self.out.robot_mocap);
        self.odometry.deliver(now, &mut self.out.odometry);
        self.object_mocap.deliver(now, &mut self.out.object_mocap);
    }
}

/// The truth payload of state `s` at tick `tick`.
fn truth(s: &WorldState, stamp_ns: u64, tick: u64) -> SimTruth {
    SimTruth {
        stamp_ns,
        seq: tick,
        robot: Pose2::new(s.robot[0], s.robot[1], s.robot[2]),
        v: s.v,
        omega: s.omega,
        object: Pose2::new(s.object[0], s.object[1], s.object[2]),
        object_twist: Twist2 {
            vx: s.object_twist[0],
            vy: s.object_twist[1],
            omega: s.object_twist[2],
        },
        push_force: s.push_force,
        in_contact: u32::from(s.in_contact),
        reserved: 0,
    }
}

#[cfg(test)]
mod tests;
