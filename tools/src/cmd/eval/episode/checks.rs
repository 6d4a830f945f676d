//! The success checks that run on every simulator step: the Eq. 1 constraints in
//! contact and the touches during the approach (see the module docs of
//! [`episode`](super)).

use basepush_dynamics::geometry::{Footprint, disk_contact};
use basepush_dynamics::scenario::Scenario;
use basepush_dynamics::world::WorldState;
use basepush_dynamics::wrap_angle;
use basepush_ipc_types::TaskState;

use super::EpisodeResult;

/// The Eq. 1 checks and the approach-touch count on every simulator step (module
/// docs), with what they need of the previous step.
pub(super) struct ContactChecks {
    footprint: Footprint,
    radius: f64,
    /// The controller's Eq. 1 acceleration bound, m/s².
    a_max: f64,
    /// The simulator's step, s.
    dt: f64,
    prev_contact: bool,
    prev_v: f64,
    /// The controller's task state of the previous tick.
    state_before: TaskState,
}

impl ContactChecks {
    /// Checks on `scenario`'s box and robot; `v0` is the robot's speed at the start.
    pub(super) fn new(scenario: &Scenario, a_max: f64, v0: f64) -> Self {
        Self {
            footprint: scenario.footprint.clone(),
            radius: scenario.robot.radius,
            a_max,
            dt: scenario.dt,
            prev_contact: false,
            prev_v: v0,
            state_before: TaskState::Idle,
        }
    }

    /// Checks the steps of one tick, the controller in `state`, into `res`.
    pub(super) fn tick(&mut self, steps: &[WorldState], state: TaskState, res: &mut EpisodeResult) {
        let pushing = matches!(state, TaskState::Engage | TaskState::Push | TaskState::Done);
        for s in steps {
            if s.in_contact {
                let bad = self.violations(s);
                if pushing {
                    res.violations += bad;
                } else {
                    res.release_violations += bad;
                }
                if !self.prev_contact
                    && matches!(state, TaskState::Approach | TaskState::Idle)
                    && matches!(self.state_before, TaskState::Approach | TaskState::Idle)
                {
                    res.approach_touches += 1;
                }
            }
            self.prev_contact = s.in_contact;
            self.prev_v = s.v;
        }
        self.state_before = state;
    }

    /// How many of the three Eq. 1 constraints the step `s`, in contact, breaks.
    fn violations(&self, s: &WorldState) -> u64 {
        let c = disk_contact(
            &self.footprint,
            s.object,
            [s.robot[0], s.robot[1]],
            self.radius,
        );
        let push_dir = (-c.normal[1]).atan2(-c.normal[0]);
        u64::from(s.v < -1e-3)
            + u64::from(wrap_angle(s.robot[2] - push_dir).abs() >= std::f64::consts::FRAC_PI_2)
            + u64::from(((s.v - self.prev_v) / self.dt).abs() > self.a_max + 1e-6)
    }
}
