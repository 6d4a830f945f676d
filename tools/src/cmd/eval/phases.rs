//! Where an episode's time goes: time per task phase, the pushes it took, the box's
//! speed while pushed, and the time to goal over a per-task lower bound.
//!
//! # The lower bound of `time_ratio`
//!
//! A task cannot take less than the robot's straight path from its start to the
//! pre-push pose of the face the controller first chooses, at the approach's cruise
//! speed `v_cruise`, plus the box's straight path from its start to the goal at the
//! pushing speed cap `v_push_max`:
//!
//! ```text
//! T_lb = |p_r,0 − p_pre| / v_cruise + |p_o,0 − p_g| / v_push_max
//! ```
//!
//! It leaves out the orbit around the box, the turns in place, the engage creep and
//! every acceleration, so a ratio of 1 is not reachable; `time_ratio` = time to goal
//! / T_lb measures how far a run is from it. [`super::ideal`] prices the turns a
//! differential-drive base cannot avoid (`kinematic_ideal` in the report: over T_lb
//! at p50 1.35 on `--tasks 200 --seed 1`), for telling the part of `time_ratio` a
//! controller can remove from the part the base's kinematics impose.

use basepush_daemon::task::approach::{BoxView, pre_push_pose};
use basepush_daemon::task::choose_face;
use basepush_ipc_types::TaskState;
use serde_json::json;

use super::episode::{EpisodeResult, EpisodeSpec, Task};
use super::num;

/// Below this forward speed (m/s) a robot that yaws counts as turning in place.
pub const TURNING_SPEED: f64 = 0.02;

/// Above this yaw rate (rad/s) a robot below [`TURNING_SPEED`] counts as turning in
/// place.
pub const TURNING_RATE: f64 = 0.05;

/// One episode's time per phase and its pushes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PhaseLog {
    /// Simulated time in approach, s.
    pub approach_s: f64,
    /// Of it, the time the robot turned in place (speed below [`TURNING_SPEED`], yaw
    /// rate above [`TURNING_RATE`]), s.
    pub turning_s: f64,
    /// Simulated time in engage, s.
    pub engage_s: f64,
    /// Simulated time in push, s.
    pub push_s: f64,
    /// Push phases begun.
    pub pushes: u32,
    /// Mean true box speed of each push phase, m/s, in order.
    pub push_speeds: Vec<f64>,
    /// Where each push phase ended: the controller's distance (m) and heading error
    /// (rad) to the goal in its last cycle.
    pub push_ends: Vec<(f64, f64)>,
    /// The approach leg of the task's lower bound on the time to goal (module docs):
    /// the robot's straight path to the pre-push pose at `v_cruise`, s.
    pub approach_bound_s: f64,
    /// Its push leg: the box's straight path to the goal at `v_push_max`, s.
    pub push_bound_s: f64,
    /// The task's kinematic ideal ([`super::ideal`]), s; `None` when no candidate
    /// path keeps the robot off the box.
    pub ideal_s: Option<f64>,
    /// The push phase under way: summed box speed and ticks.
    current: Option<(f64, u32)>,
    /// The last push cycle's distance and heading error.
    last_error: (f64, f64),
}

impl PhaseLog {
    /// An empty log for `task` (its lower bound and kinematic ideal computed).
    pub fn new(spec: &EpisodeSpec, task: &Task) -> Self {
        let (approach_bound_s, push_bound_s) = bound_parts(spec, task);
        Self {
            approach_bound_s,
            push_bound_s,
            ideal_s: super::ideal::ideal_s(spec, task),
            ..Self::default()
        }
    }

    /// The task's lower bound on the time to goal (module docs), s.
    pub fn lower_bound_s(&self) -> f64 {
        self.approach_bound_s + self.push_bound_s
    }

    /// One control period of `period_s` spent in `state`, the true robot moving at
    /// `robot` (forward speed m/s, yaw rate rad/s) and the true box at `box_speed` m/s
    /// at its end; `error`: the controller's distance and heading error to the goal.
    pub fn tick(
        &mut self,
        state: TaskState,
        period_s: f64,
        robot: (f64, f64),
        box_speed: f64,
        error: (f64, f64),
    ) {
        match state {
            TaskState::Approach => {
                self.approach_s += period_s;
                if robot.0.abs() < TURNING_SPEED && robot.1.abs() > TURNING_RATE {
                    self.turning_s += period_s;
                }
            }
            TaskState::Engage => self.engage_s += period_s,
            TaskState::Push => self.push_s += period_s,
            _ => {}
        }
        if state == TaskState::Push {
            let (sum, n) = self.current.get_or_insert((0.0, 0));
            if *n == 0 {
                self.pushes += 1;
            }
            *sum += box_speed;
            *n += 1;
            self.last_error = error;
        } else {
            self.close();
        }
    }

    /// Ends the push phase under way, if any (call at the episode's end too).
    pub fn close(&mut self) {
        if let Some((sum, n)) = self.current.take()
            && n > 0
        {
            self.push_speeds.push(sum / f64::from(n));
            self.push_ends.push(self.last_error);
        }
    }
}

/// The box re-labelled for the face the controller first chooses (the push from the
/// centre), as the approach sees it.
pub fn first_push(task: &Task) -> BoxView {
    choose_face(task.box_pose, task.goal).view(task.box_pose, task.body.depth, task.body.width, 0.0)
}

/// The task's lower bound's two legs, s: the robot's to the pre-push pose at
/// `v_cruise` and the box's to the goal at `v_push_max`.
pub fn bound_parts(spec: &EpisodeSpec, task: &Task) -> (f64, f64) {
    let c = &spec.controller;
    let pp = pre_push_pose(
        &c.task.approach,
        &first_push(task),
        spec.scenario.robot.radius,
    );
    let approach = (pp[0] - task.robot[0]).hypot(pp[1] - task.robot[1]);
    let push = (task.goal[0] - task.box_pose[0]).hypot(task.goal[1] - task.box_pose[1]);
    (approach / c.task.approach.v_cruise, push / c.mpc.v_push_max)
}

/// The ratio of the time to goal over the lower bound (`None` without a time to goal).
pub fn time_ratio(e: &EpisodeResult) -> Option<f64> {
    e.time_to_goal_s.map(|t| t / e.phases.lower_bound_s())
}

/// The time to goal over the kinematic ideal (`None` without either).
pub fn ideal_ratio(e: &EpisodeResult) -> Option<f64> {
    Some(e.time_to_goal_s? / e.phases.ideal_s?)
}

/// Percentile by nearest rank (p in 0..=100) of `v`; NaN when empty.
fn pct(v: &[f64], p: f64) -> f64 {
    super::percentile(&super::sorted(v.to_vec()), p)
}

fn p50_p95(v: &[f64]) -> serde_json::Value {
    json!({ "p50": num(pct(v, 50.0)), "p95": num(pct(v, 95.0)) })
}

/// The report's keys on where time goes: `phase_time_s` (approach, of it turning in
/// place, engage, push: p50 and p95 over the tasks of each task's time in that phase),
/// `pushes_per_task` (p50, p95, max), `push_speed_mps` (p50 over all push phases of
/// their mean box speed) and `time_ratio` (p50, p95 over the tasks that reached the
/// goal), with the lower bound's definition; `kinematic_ideal` (p50, p95 of the ideal
/// over the lower bound, and of the time to goal over the ideal; the tasks without
/// one).
pub fn report_keys(eps: &[EpisodeResult]) -> serde_json::Map<String, serde_json::Value> {
    let of = |f: fn(&PhaseLog) -> f64| eps.iter().map(|e| f(&e.phases)).collect::<Vec<_>>();
    let pushes = of(|p| f64::from(p.pushes));
    let speeds: Vec<f64> = eps
        .iter()
        .flat_map(|e| e.phases.push_speeds.iter().copied())
        .collect();
    let ratios: Vec<f64> = eps.iter().filter_map(time_ratio).collect();
    let mut m = serde_json::Map::new();
    m.insert(
        "phase_time_s".into(),
        json!({
            "approach": p50_p95(&of(|p| p.approach_s)),
            "approach_turning": p50_p95(&of(|p| p.turning_s)),
            "engage": p50_p95(&of(|p| p.engage_s)),
            "push": p50_p95(&of(|p| p.push_s)),
        }),
    );
    m.insert(
        "pushes_per_task".into(),
        json!({ "p50": num(pct(&pushes, 50.0)), "p95": num(pct(&pushes, 95.0)),
                "max": num(pct(&pushes, 100.0)) }),
    );
    m.insert(
        "push_speed_mps".into(),
        json!({ "p50": num(pct(&speeds, 50.0)) }),
    );
    m.insert(
        "time_ratio".into(),
        json!({
            "p50": num(pct(&ratios, 50.0)),
            "p95": num(pct(&ratios, 95.0)),
            "lower_bound": "straight path from the robot's start to the pre-push pose of the first chosen face at v_cruise, plus the straight box path to the goal at v_push_max; time_ratio = time to goal / that bound, over the tasks that reached the goal",
        }),
    );
    let over_bound: Vec<f64> = eps
        .iter()
        .filter_map(|e| Some(e.phases.ideal_s? / e.phases.lower_bound_s()))
        .collect();
    let over_ideal: Vec<f64> = eps.iter().filter_map(ideal_ratio).collect();
    m.insert(
        "kinematic_ideal".into(),
        json!({
            "over_lower_bound": p50_p95(&over_bound),
            "time_over_ideal": p50_p95(&over_ideal),
            "tasks_without": eps.iter().filter(|e| e.phases.ideal_s.is_none()).count(),
            "definition": "the fastest forward way clear of the box from the robot's start, at rest, to the pre-push pose of the first chosen face: Dubins words of turn radii 0.05-1.5 m at v_cruise (arcs at min(v_cruise, omega_cruise * radius)) plus v_cruise / (2 a_max), or straight legs with turns in place, direct or through one or two waypoints around the box, each turn and leg from rest to rest (omega_cruise and alpha_max, v_cruise and a_max); plus the clearance and the straight box path to the goal at v_push_max. Dubins paths change curvature instantly and do not brake; no engage, no braking at the goal, no box turn is priced",
        }),
    );
    m
}

/// The per-task part of `--verbose`: phase times, pushes, push speeds, bound, ideal,
/// ratio.
pub fn verbose(e: &EpisodeResult) -> String {
    let p = &e.phases;
    let speeds: Vec<String> = p.push_speeds.iter().map(|s| format!("{s:.3}")).collect();
    let ends: Vec<String> = p
        .push_ends
        .iter()
        .map(|(d, y)| format!("{d:.3}m/{:.1}deg", y.to_degrees()))
        .collect();
    format!(
        "approach {:.1} s (turning {:.1} s) engage {:.1} s push {:.1} s pushes {} push speed [{}] m/s ends [{}] bound {:.1} s (push {:.1} s) ideal {} s ratio {}",
        p.approach_s,
        p.turning_s,
        p.engage_s,
        p.push_s,
        p.pushes,
        speeds.join(" "),
        ends.join(" "),
        p.lower_bound_s(),
        p.push_bound_s,
        p.ideal_s.map_or("-".to_owned(), |t| format!("{t:.1}")),
        time_ratio(e).map_or("-".to_owned(), |r| format!("{r:.2}")),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_add_up_and_pushes_are_counted_per_entry() {
        let mut log = PhaseLog::default();
        let seq = [
            (TaskState::Approach, 0.0),
            (TaskState::Engage, 0.0),
            (TaskState::Push, 0.2),
            (TaskState::Push, 0.4),
            (TaskState::Approach, 0.0),
            (TaskState::Push, 0.1),
            (TaskState::Done, 0.0),
        ];
        for (k, (s, v)) in seq.into_iter().enumerate() {
            let robot = if s == TaskState::Approach {
                (0.0, 0.5)
            } else {
                (0.1, 0.0)
            };
            log.tick(s, 0.1, robot, v, (k as f64, 0.0));
        }
        log.close();
        assert!((log.approach_s - 0.2).abs() < 1e-12);
        assert!((log.turning_s - 0.2).abs() < 1e-12);
        assert!((log.engage_s - 0.1).abs() < 1e-12);
        assert!((log.push_s - 0.3).abs() < 1e-12);
        assert_eq!(log.pushes, 2);
        assert_eq!(log.push_speeds.len(), 2);
        assert!((log.push_speeds[0] - 0.3).abs() < 1e-12);
        assert!((log.push_speeds[1] - 0.1).abs() < 1e-12);
        assert_eq!(log.push_ends, vec![(3.0, 0.0), (5.0, 0.0)]);
    }

    #[test]
    fn the_lower_bound_is_the_two_straight_legs() {
        let spec = super::super::episode::test_spec();
        let c = &spec.controller;
        // box at the origin, goal 2 m ahead along +x: the paper face, pre-push pose
        // at x = −W_o/2 − r_r − clearance; the robot 1 m behind that
        let pre = -spec.scenario.body.depth / 2.0
            - spec.scenario.robot.radius
            - c.task.approach.clearance;
        let task = Task {
            seed: 0,
            body: spec.scenario.body,
            robot: [pre - 1.0, 0.0, 0.0],
            box_pose: [0.0, 0.0, 0.0],
            goal: [2.0, 0.0, 0.0],
        };
        let want = 1.0 / c.task.approach.v_cruise + 2.0 / c.mpc.v_push_max;
        let (approach, push) = bound_parts(&spec, &task);
        assert!((approach + push - want).abs() < 1e-12);
    }

    #[test]
    fn the_report_puts_the_ideal_against_the_bound_and_the_time() {
        let episode = |time: Option<f64>, ideal: Option<f64>| EpisodeResult {
            time_to_goal_s: time,
            phases: PhaseLog {
                approach_bound_s: 4.0,
                push_bound_s: 6.0,
                ideal_s: ideal,
                ..PhaseLog::default()
            },
            ..EpisodeResult::default()
        };
        let eps = [
            episode(Some(15.0), Some(12.0)),
            episode(None, Some(12.0)),
            episode(Some(20.0), None),
        ];
        let keys = report_keys(&eps);
        let k = &keys["kinematic_ideal"];
        assert!((k["over_lower_bound"]["p50"].as_f64().unwrap() - 1.2).abs() < 1e-12);
        // only the task with both a time to goal and an ideal
        assert!((k["time_over_ideal"]["p50"].as_f64().unwrap() - 1.25).abs() < 1e-12);
        assert_eq!(k["tasks_without"], 1);
        assert!((keys["time_ratio"]["p50"].as_f64().unwrap() - 1.5).abs() < 1e-12);
    }
}
