//! The task state machine (docs/design.md §5):
//!
//! ```text
//!  idle ──goal──▶ approach ──at pre-push pose──▶ engage ──contact seen──▶ push ──in tolerance──▶ done
//!                    ▲                                                    │                      │
//!                    ├──────────── contact lost (counted) / stalled ──────┘                      │
//!                    └──────────── knocked out of tolerance ─────────────────────────────────────┘
//!  approach (once more than max_reapproaches) ──▶ failed (reason GaveUp) ──new goal──▶ idle
//!  any ──stale / bad input / HAL fault / solver failure / shutdown──▶ safe-stop ──inputs healthy──▶ idle
//! ```
//!
//! * **approach** drives without contact to the pre-push pose behind the face chosen by
//!   [`face::choose_face`], braking to rest there ([`approach::steer`]); a robot that starts it closer than
//!   `touch_margin` to the box (after a push or an engage given up) first retreats
//!   straight, turning only in place ([`approach::release`]); a touch seen here is
//!   counted (`approach_touches`);
//! * a push that starts within `turn_distance` of the goal with the box's heading off
//!   by more than the goal's heading tolerance is a **turning push**: its pre-push pose
//!   and contact lie off the face's centre ([`TaskMachine::contact_offset`]), on the
//!   side that turns the box towards the goal's heading (a frictionless push at y_c
//!   turns the box by −y_c F), and the MPC's contact reference is that offset;
//! * **engage** runs on into contact, slowing to `v_engage` at the face
//!   ([`approach::engage_speed`]), until contact is seen: the measured gap is at most
//!   `contact_gap`, or the box moves faster than `moving_speed` while the gap is
//!   within `lost_gap` (a box moving on its own, or velocity noise, is not contact);
//! * **push** hands the cycle to the MPC; contact is lost when the gap exceeds
//!   `lost_gap` for `lost_cycles` cycles in a row (counted, back to approach); a push
//!   whose commanded speed stays below `stall_speed` for `stall_cycles`, whose
//!   progress towards the goal stalls for `progress_cycles`, or (a centred push) whose
//!   box stays put (within `rest_distance` and `rest_angle`) for `rest_cycles` or has
//!   passed the goal (the goal behind the box's centre along the pushed heading), goes
//!   back to approach (re-choosing the face);
//! * **done** holds zero velocity while the box stays within the goal's tolerances
//!   widened by `knocked_out` (a box pushed out of those restarts the push; a new
//!   goal id restarts the task);
//! * every return to approach from engage, push or done is a re-approach; the one
//!   after `max_reapproaches` of them gives the goal up instead: **failed**, reason
//!   [`SafeStopReason::GaveUp`], commands a stop until a new goal id arrives (a safe
//!   stop in between does not retry it);
//! * **safe-stop** commands a stop; once no input is stale, rejected or faulted (and
//!   no shutdown is pending) the machine returns to idle, which restarts the goal.
//!
//! The machine is pure logic over the validated inputs, so its transitions are tested
//! without a simulator; the controller runs the MPC when it answers [`Action::Push`].

pub mod approach;
pub mod face;

use basepush_dynamics::geometry::{Footprint, disk_contact, to_frame};
use basepush_ipc_types::{ContactState, SafeStopReason, TaskState, Twist2};

use crate::cycle_input::CycleInput;
use crate::safe_stop::Hazards;
use approach::{ApproachConfig, BoxView};
use basepush_dynamics::wrap_angle;
pub use face::{Face, choose_face};

/// Thresholds of the state machine.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    /// Approach and engage settings.
    #[serde(with = "crate::config::approach_table")]
    pub approach: ApproachConfig,
    /// Gap at or below which contact is seen, m (covers the sensor noise).
    pub contact_gap: f64,
    /// Box speed above which contact is seen, m/s.
    pub moving_speed: f64,
    /// Gap above which contact counts as lost, m.
    pub lost_gap: f64,
    /// Cycles the gap must stay above `lost_gap`.
    pub lost_cycles: u32,
    /// Engage gives up (back to approach) after this many cycles.
    pub engage_cycles: u32,
    /// Commanded speed below which a push counts as stalled, m/s.
    pub stall_speed: f64,
    /// Stalled cycles before re-approaching.
    pub stall_cycles: u32,
    /// Consecutive MPC failures (no plan left) before safe-stop.
    pub solver_failures: u32,
    /// A push whose progress metric (distance + 0.3 m/rad · |heading error|) has not
    /// improved by `progress_step` for this many cycles re-approaches.
    pub progress_cycles: u32,
    /// Improvement that counts as progress, m.
    pub progress_step: f64,
    /// A centred push whose box has moved less than `rest_distance` and turned less
    /// than `rest_angle` for this many cycles re-approaches: pushed to the end of its
    /// path beside the goal, or wedged, the box stays where it is and the MPC holds it
    /// there, so waiting for `progress_cycles` only loses time. 0: never.
    pub rest_cycles: u32,
    /// Box displacement that ends a rest, m.
    pub rest_distance: f64,
    /// Box rotation that ends a rest, rad.
    pub rest_angle: f64,
    /// Re-approaches (engage, push or done back to approach) allowed per goal; the
    /// next one gives the goal up (state failed, reason `GaveUp`).
    pub max_reapproaches: u32,
    /// Done restarts the push once the box is outside this multiple of the goal's
    /// tolerances (> 1: sensor noise at the tolerance's edge does not restart it).
    pub knocked_out: f64,
    /// A push chosen within this distance of the goal, m, with the heading outside the
    /// goal's tolerance, is a turning push (module docs).
    pub turn_distance: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            approach: ApproachConfig::default(),
            contact_gap: 0.012,
            moving_speed: 0.04,
            lost_gap: 0.05,
            lost_cycles: 3,
            engage_cycles: 150,
            stall_speed: 0.01,
            stall_cycles: 40,
            solver_failures: 5,
            progress_cycles: 80,
            progress_step: 0.02,
            rest_cycles: 20,
            rest_distance: 0.01,
            rest_angle: 0.01,
            max_reapproaches: 8,
            knocked_out: 1.5,
            turn_distance: 0.15,
        }
    }
}

/// What the controller should do this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Command a stop (mode Stop).
    Stop,
    /// Drive at (v, ω).
    Drive {
        /// m/s.
        v: f64,
        /// rad/s.
        omega: f64,
    },
    /// Run the MPC on the box re-labelled for `face`.
    Push {
        /// The pushed face.
        face: Face,
        /// Where along the face the contact should be, m (box frame y; the MPC's
        /// contact reference): 0, or off the centre for a turning push.
        contact: f64,
    },
}

/// The task state machine.
#[derive(Debug, Clone)]
pub struct TaskMachine {
    cfg: TaskConfig,
    footprint: Footprint,
    depth: f64,
    width: f64,
    radius: f64,
    state: TaskState,
    reason: SafeStopReason,
    face: Face,
    /// The contact offset of the current approach and push (see [`Action::Push`]).
    offset: f64,
    /// The current push is a turning push (module docs).
    turning: bool,
    goal_id: Option<u64>,
    lost_count: u32,
    stall_count: u32,
    engage_count: u32,
    /// The leg the last approach cycle drove (see [`approach::steer`]).
    leg: approach::Leg,
    solver_failures: u32,
    best_progress: f64,
    progress_count: u32,
    /// Where the box came to rest in this push and for how many cycles it has stayed
    /// within `rest_distance` / `rest_angle` of it.
    rest: Option<([f64; 3], u32)>,
    touching: bool,
    contact: ContactState,
    gap: f64,
    contact_losses: u64,
    approach_touches: u64,
    distance: f64,
    yaw_error: f64,
    /// Re-approaches of the current goal.
    reapproaches: u32,
    /// The current goal was given up.
    gave_up: bool,
}

impl TaskMachine {
    /// A machine for a box of `depth` × `width` and a robot of `radius`.
    pub fn new(
        cfg: TaskConfig,
        depth: f64,
        width: f64,
        radius: f64,
    ) -> Result<Self, basepush_dynamics::geometry::GeometryError> {
        Ok(Self {
            cfg,
            footprint: Footprint::rectangle(depth, width)?,
            depth,
            width,
            radius,
            state: TaskState::Idle,
            reason: SafeStopReason::None,
            face: Face::PAPER,
            offset: 0.0,
            turning: false,
            goal_id: None,
            lost_count: 0,
            stall_count: 0,
            engage_count: 0,
            leg: approach::Leg::Travel,
            solver_failures: 0,
            best_progress: f64::INFINITY,
            progress_count: 0,
            rest: None,
            touching: false,
            contact: ContactState::Unknown,
            gap: f64::NAN,
            contact_losses: 0,
            approach_touches: 0,
            distance: f64::NAN,
            yaw_error: f64::NAN,
            reapproaches: 0,
            gave_up: false,
        })
    }

    /// The current state.
    pub fn state(&self) -> TaskState {
        self.state
    }

    /// Why the machine is in safe stop.
    pub fn safe_stop_reason(&self) -> SafeStopReason {
        self.reason
    }

    /// The face being approached or pushed.
    pub fn face(&self) -> Face {
        self.face
    }

    /// Where along that face the push touches it, m (0: the centre; see the module
    /// docs' turning push).
    pub fn contact_offset(&self) -> f64 {
        self.offset
    }

    /// Contact as last seen.
    pub fn contact(&self) -> ContactState {
        self.contact
    }

    /// Last measured gap between robot and box, m (NaN without states).
    pub fn gap(&self) -> f64 {
        self.gap
    }

    /// Contact losses during push, since start.
    pub fn contact_losses(&self) -> u64 {
        self.contact_losses
    }

    /// Touches seen outside engage/push/done, since start.
    pub fn approach_touches(&self) -> u64 {
        self.approach_touches
    }

    /// Box distance to the goal, m (NaN when unknown).
    pub fn distance_to_goal(&self) -> f64 {
        self.distance
    }

    /// Box heading error to the goal, rad (NaN when unknown).
    pub fn yaw_error(&self) -> f64 {
        self.yaw_error
    }

    /// Re-approaches of the current goal so far.
    pub fn reapproaches(&self) -> u32 {
        self.reapproaches
    }

    /// The box re-labelled for `face`.
    pub fn box_view(&self, pose: [f64; 3], face: Face) -> BoxView {
        face.view(pose, self.depth, self.width, self.offset)
    }

    /// Tells the machine how the MPC did this cycle: `usable` false means it fell back
    /// to braking (no plan left).
    pub fn report_mpc(&mut self, usable: bool, commanded_v: f64) {
        if usable {
            self.solver_failures = 0;
        } else {
            self.solver_failures += 1;
        }
        if commanded_v.abs() < self.cfg.stall_speed {
            self.stall_count += 1;
        } else {
            self.stall_count = 0;
        }
    }

    fn enter(&mut self, s: TaskState) {
        if s != self.state {
            self.lost_count = 0;
            self.stall_count = 0;
            self.engage_count = 0;
            self.leg = approach::Leg::Travel;
            self.solver_failures = 0;
            self.best_progress = f64::INFINITY;
            self.progress_count = 0;
            self.rest = None;
        }
        self.state = s;
        if !matches!(s, TaskState::SafeStop | TaskState::Failed) {
            self.reason = SafeStopReason::None;
        }
    }

    /// Back to approach on the face chosen for where the box is now, or, past
    /// `max_reapproaches`, the goal given up.
    fn reapproach(&mut self, seen: &Seen) {
        if self.reapproaches >= self.cfg.max_reapproaches {
            self.gave_up = true;
            self.enter(TaskState::Failed);
            self.reason = SafeStopReason::GaveUp;
            return;
        }
        self.reapproaches += 1;
        self.choose_push(seen);
        self.enter(TaskState::Approach);
    }

    fn safe_stop(&mut self, reason: SafeStopReason) -> Action {
        self.enter(TaskState::SafeStop);
        self.reason = reason;
        Action::Stop
    }

    /// One cycle: transitions on the validated inputs, and what to do.
    pub fn update(&mut self, input: &CycleInput) -> Action {
        // the measurement-derived quantities first (also reported in safe stop)
        let geometry = self.measure(input);
        if let Some(reason) = self.unhealthy(input) {
            // a solver failure stays latched until the next healthy cycle
            return self.safe_stop(reason);
        }
        if self.state == TaskState::SafeStop {
            self.enter(TaskState::Idle);
            return Action::Stop;
        }
        let Some(seen) = self.follow_goal(input, geometry) else {
            return Action::Drive { v: 0.0, omega: 0.0 };
        };
        self.count_touch();
        // a few transitions may chain within one cycle; the bound only guards the logic
        for _ in 0..6 {
            let action = match self.state {
                TaskState::Idle => self.idle(&seen),
                TaskState::Approach => self.approach(&seen),
                TaskState::Engage => self.engage(&seen),
                TaskState::Push => self.push(&seen),
                TaskState::Done => self.done(&seen),
                TaskState::SafeStop | TaskState::Failed => Some(Action::Stop),
            };
            if let Some(a) = action {
                return a;
            }
        }
        Action::Stop
    }

    /// Contact, gap, distance and heading error from this cycle's states; the robot
    /// pose, box pose and box twist when both states are there and the box is valid.
    fn measure(&mut self, input: &CycleInput) -> Option<Geometry> {
        let geometry = match (input.robot, input.object) {
            (Some(r), Some(o)) if o.valid == 1 => {
                let rp = [r.pose.x, r.pose.y, r.pose.theta];
                let op = [o.pose.x, o.pose.y, o.pose.theta];
                let c = disk_contact(&self.footprint, op, [rp[0], rp[1]], self.radius);
                self.gap = c.gap;
                self.contact = if c.gap <= self.cfg.contact_gap {
                    ContactState::Closed
                } else {
                    ContactState::Open
                };
                Some((rp, op, o.twist))
            }
            _ => {
                self.gap = f64::NAN;
                self.contact = ContactState::Unknown;
                None
            }
        };
        if let (Some(g), Some((_, op, _))) = (input.goal, geometry) {
            self.distance = (g.pose.x - op[0]).hypot(g.pose.y - op[1]);
            self.yaw_error = wrap_angle(g.pose.theta - op[2]);
        } else {
            self.distance = f64::NAN;
            self.yaw_error = f64::NAN;
        }
        geometry
    }

    /// Why this cycle must safe-stop, if it must (the one rule: [`crate::safe_stop`]).
    /// A sample rejected by validation is not a hazard: the runtime keeps the last
    /// valid one until it goes stale.
    fn unhealthy(&self, input: &CycleInput) -> Option<SafeStopReason> {
        let running = self.state != TaskState::Idle;
        let reason = Hazards {
            shutdown: input.shutdown,
            hal_fault: input.hal_fault,
            robot_stale: input.robot_stale || (input.robot.is_none() && running),
            object_stale: input.object_stale
                || (running && input.object.is_none_or(|o| o.valid != 1)),
            solver_failure: self.state == TaskState::Push
                && self.solver_failures >= self.cfg.solver_failures,
        }
        .reason();
        (reason != SafeStopReason::None).then_some(reason)
    }

    /// Restarts on a new goal id and idles without a goal or states; else what the
    /// states see this cycle.
    fn follow_goal(&mut self, input: &CycleInput, geometry: Option<Geometry>) -> Option<Seen> {
        let Some(g) = input.goal else {
            self.goal_id = None;
            self.reapproaches = 0;
            self.gave_up = false;
            self.enter(TaskState::Idle);
            return None;
        };
        if self.goal_id != Some(g.id) {
            self.goal_id = Some(g.id);
            self.reapproaches = 0;
            self.gave_up = false;
            self.enter(TaskState::Idle);
        }
        let Some((rp, op, twist)) = geometry else {
            self.enter(TaskState::Idle);
            return None;
        };
        let f = self.cfg.knocked_out;
        Some(Seen {
            rp,
            op,
            twist,
            gp: [g.pose.x, g.pose.y, g.pose.theta],
            yaw_tol: g.yaw_tolerance,
            within: self.distance <= g.pos_tolerance && self.yaw_error.abs() <= g.yaw_tolerance,
            knocked_out: self.distance > f * g.pos_tolerance
                || self.yaw_error.abs() > f * g.yaw_tolerance,
        })
    }

    /// Touches outside engage/push/done are violations (edge-counted).
    fn count_touch(&mut self) {
        let touching = self.gap <= 0.0;
        if touching && !self.touching && matches!(self.state, TaskState::Approach | TaskState::Idle)
        {
            self.approach_touches += 1;
        }
        self.touching = touching;
    }

    /// Idle with a goal: done if already there, else approach the best face (failed
    /// again for a goal given up before a safe stop).
    fn idle(&mut self, seen: &Seen) -> Option<Action> {
        if self.gave_up {
            self.enter(TaskState::Failed);
            self.reason = SafeStopReason::GaveUp;
        } else if seen.within {
            self.enter(TaskState::Done);
        } else {
            self.choose_push(seen);
            self.enter(TaskState::Approach);
        }
        None
    }

    /// The face of the next push and its contact offset: for a push that starts
    /// within `turn_distance` of the goal with the heading outside its tolerance, the
    /// [`Self::turning_contact`] of the heading error; at the centre otherwise.
    fn choose_push(&mut self, seen: &Seen) {
        self.face = choose_face(seen.op, seen.gp);
        let turning =
            self.distance <= self.cfg.turn_distance && self.yaw_error.abs() > seen.yaw_tol;
        self.turning = turning;
        self.offset = if turning {
            self.turning_contact(self.yaw_error)
        } else {
            0.0
        };
    }

    /// Where a turning push touches the face for the heading error `turn` (goal minus
    /// box), m: on the side that turns the box towards the goal's heading (a push at
    /// y_c turns it by −y_c F), 2 m per radian of error (0.17 m at 5°), at most 0.08 m
    /// inside the face's ends (engage gives up 0.05 m from them). The MPC's contact
    /// reference follows it every cycle, so that the contact moves back to the centre
    /// as the heading comes right instead of turning the box past it.
    fn turning_contact(&self, turn: f64) -> f64 {
        let (_, width) = self.face.dims(self.depth, self.width);
        -turn.signum() * (2.0 * turn.abs()).min((width / 2.0 - 0.08).max(0.0))
    }

    /// The approach law of [`approach::steer`]: retreat, go to the pre-push pose and
    /// align there, engage once aligned.
    fn approach(&mut self, seen: &Seen) -> Option<Action> {
        if seen.within {
            self.enter(TaskState::Done);
            return None;
        }
        let b = self.box_view(seen.op, self.face);
        match approach::steer(&self.cfg.approach, &b, seen.rp, self.radius, self.leg) {
            approach::Steer::Engage => {
                self.enter(TaskState::Engage);
                None
            }
            approach::Steer::Drive { v, omega, leg } => {
                self.leg = leg;
                Some(Action::Drive { v, omega })
            }
        }
    }

    /// Run on into contact, slowing to `v_engage`, until contact is seen; give up when it takes too long or the
    /// robot has drifted off the face.
    fn engage(&mut self, seen: &Seen) -> Option<Action> {
        let speed = seen.twist.vx.hypot(seen.twist.vy);
        // a moving box only counts when the robot is close enough to be what moves
        // it: velocity noise alone must not start a push
        let near = self.gap <= self.cfg.lost_gap;
        if self.gap <= self.cfg.contact_gap || (near && speed > self.cfg.moving_speed) {
            self.enter(TaskState::Push);
            return Some(Action::Push {
                face: self.face,
                contact: self.offset,
            });
        }
        self.engage_count += 1;
        let b = self.box_view(seen.op, self.face);
        let rb = to_frame(b.pose, [seen.rp[0], seen.rp[1]]);
        let off_line = rb[1].abs() > b.width / 2.0 - 0.05;
        if self.engage_count > self.cfg.engage_cycles || off_line {
            self.reapproach(seen);
            return None;
        }
        let (v, omega) = approach::engage(&self.cfg.approach, &b, seen.rp, self.gap);
        Some(Action::Drive { v, omega })
    }

    /// The MPC's push; re-approach on a lost contact, a stall or no progress.
    fn push(&mut self, seen: &Seen) -> Option<Action> {
        if seen.within {
            self.enter(TaskState::Done);
            return None;
        }
        if self.gap > self.cfg.lost_gap {
            self.lost_count += 1;
        } else {
            self.lost_count = 0;
        }
        if self.lost_count >= self.cfg.lost_cycles {
            self.contact_losses += 1;
            self.reapproach(seen);
            return None;
        }
        let metric = self.distance + 0.3 * self.yaw_error.abs();
        if metric < self.best_progress - self.cfg.progress_step {
            self.best_progress = metric;
            self.progress_count = 0;
        } else {
            self.progress_count += 1;
        }
        let resting = !self.turning && self.box_rests(seen.op);
        let passed = !self.turning && self.passed_goal(seen);
        if self.stall_count >= self.cfg.stall_cycles
            || passed
            || self.progress_count >= self.cfg.progress_cycles
            || resting
        {
            self.reapproach(seen);
            return None;
        }
        let contact = if self.turning {
            self.turning_contact(self.yaw_error)
        } else {
            0.0
        };
        Some(Action::Push {
            face: self.face,
            contact,
        })
    }

    /// Whether the box has passed the goal: the goal lies behind the box's centre along
    /// the pushed heading. A push moves the box along that heading, so pushing on only
    /// takes it further away; before this rule such a push sat still beside the goal
    /// until the stall rule (`stall_cycles`, 4 s) ended it (`basepush eval --tasks 200`,
    /// Riccati: time to goal p95 45.4 → 41.9 s on `--seed 1`, 46.5 → 41.8 s on
    /// `--randomize`). A turning push is exempt: its goal is close and may lie
    /// behind while the box turns.
    fn passed_goal(&self, seen: &Seen) -> bool {
        let b = self.box_view(seen.op, self.face);
        to_frame(b.pose, [seen.gp[0], seen.gp[1]])[0] < 0.0
    }

    /// Counts the cycles the box at `op` has stayed where it came to rest; true once
    /// that reaches `rest_cycles` (never with `rest_cycles` 0).
    fn box_rests(&mut self, op: [f64; 3]) -> bool {
        let (anchor, count) = match self.rest {
            Some((a, n))
                if (op[0] - a[0]).hypot(op[1] - a[1]) < self.cfg.rest_distance
                    && wrap_angle(op[2] - a[2]).abs() < self.cfg.rest_angle =>
            {
                (a, n + 1)
            }
            _ => (op, 0),
        };
        self.rest = Some((anchor, count));
        self.cfg.rest_cycles > 0 && count >= self.cfg.rest_cycles
    }

    /// Hold still at the goal; a box knocked out of it restarts the push.
    fn done(&mut self, seen: &Seen) -> Option<Action> {
        if seen.knocked_out {
            self.reapproach(seen);
            return None;
        }
        Some(Action::Drive { v: 0.0, omega: 0.0 })
    }
}

/// Robot pose, box pose and box twist of one cycle.
type Geometry = ([f64; 3], [f64; 3], Twist2);

/// What the states see in a cycle with a goal and both states.
#[derive(Debug, Clone, Copy)]
struct Seen {
    /// Robot pose [x, y, θ].
    rp: [f64; 3],
    /// Box pose [x, y, θ].
    op: [f64; 3],
    /// Box twist.
    twist: Twist2,
    /// Goal pose [x, y, θ].
    gp: [f64; 3],
    /// The goal's heading tolerance, rad.
    yaw_tol: f64,
    /// The box is within the goal's tolerances.
    within: bool,
    /// The box is outside `knocked_out` times the goal's tolerances.
    knocked_out: bool,
}

#[cfg(test)]
mod tests;
