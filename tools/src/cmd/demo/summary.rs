//! The demo's result: the terminal summary and `summary.json`.

use basepush_ipc_types::{ControllerStatus, LatencyStats, Pose2};

/// What one demo run achieved and how the controller kept time.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The goal was reached: the daemon reported `done` and the simulator's truth
    /// puts the box within the tolerances.
    pub success: bool,
    /// Why not, when `success` is false.
    pub failure: Option<String>,
    /// `lockstep` or `realtime`.
    pub mode: &'static str,
    /// The goal of the box.
    pub goal: Pose2,
    /// Controller-clock seconds from the goal being taken to `done` (None: not reached).
    pub time_to_goal_s: Option<f64>,
    /// Distance of the box centroid from the goal at the end, m (simulator truth).
    pub final_pos_err_m: f64,
    /// |heading error| of the box at the end, degrees (simulator truth).
    pub final_yaw_err_deg: f64,
    /// Simulated seconds covered by the truth.
    pub sim_time_s: f64,
    /// The daemon's last ControllerStatus.
    pub status: Option<ControllerStatus>,
}

fn stats(s: Option<&LatencyStats>) -> serde_json::Value {
    match s {
        Some(s) => serde_json::json!({
            "p50_ms": s.p50_ns as f64 / 1e6,
            "p99_ms": s.p99_ns as f64 / 1e6,
            "max_ms": s.max_ns as f64 / 1e6,
        }),
        None => serde_json::Value::Null,
    }
}

impl Summary {
    /// `summary.json`'s content.
    pub fn to_json(&self) -> serde_json::Value {
        let st = self.status.as_ref();
        serde_json::json!({
            "success": self.success,
            "failure": self.failure,
            "mode": self.mode,
            "goal": { "x": self.goal.x, "y": self.goal.y, "theta": self.goal.theta },
            "time_to_goal_s": self.time_to_goal_s,
            "final_pos_err_m": self.final_pos_err_m,
            "final_yaw_err_deg": self.final_yaw_err_deg,
            "sim_time_s": self.sim_time_s,
            "deadline_misses": st.map(|s| s.deadline_misses),
            "rejected_inputs": st.map(|s| s.rejected_inputs),
            "contact_losses": st.map(|s| s.contact_losses),
            "cycles": st.map(|s| s.cycle),
            "cycle_compute": stats(st.map(|s| &s.compute)),
            "solve": stats(st.map(|s| &s.solve)),
            "wakeup_lateness": stats(st.map(|s| &s.lateness)),
        })
    }

    /// The human-readable summary, several lines.
    pub fn to_text(&self) -> String {
        let ms = |s: &LatencyStats| {
            format!(
                "p50 {:.2} / p99 {:.2} / max {:.2} ms",
                s.p50_ns as f64 / 1e6,
                s.p99_ns as f64 / 1e6,
                s.max_ns as f64 / 1e6
            )
        };
        let mut t = String::new();
        t += &format!(
            "result:            {}\n",
            match (&self.success, &self.failure) {
                (true, _) => "goal reached".to_owned(),
                (false, Some(why)) => format!("goal NOT reached: {why}"),
                (false, None) => "goal NOT reached".to_owned(),
            }
        );
        t += &format!(
            "goal:              ({:.3} m, {:.3} m, {:.1}°), {} mode\n",
            self.goal.x,
            self.goal.y,
            self.goal.theta.to_degrees(),
            self.mode
        );
        t += &match self.time_to_goal_s {
            Some(s) => format!("time to goal:      {s:.2} s\n"),
            None => "time to goal:      —\n".to_owned(),
        };
        t += &format!(
            "final box error:   {:.1} mm, {:.2}° (simulator truth after {:.2} s)\n",
            self.final_pos_err_m * 1e3,
            self.final_yaw_err_deg,
            self.sim_time_s
        );
        match &self.status {
            Some(s) => {
                t += &format!("cycle compute:     {}\n", ms(&s.compute));
                t += &format!("MPC solve:         {}\n", ms(&s.solve));
                t += &format!("wake-up lateness:  {}\n", ms(&s.lateness));
                t += &format!(
                    "deadline misses:   {} in {} cycles (rejected inputs {}, contact losses {})\n",
                    s.deadline_misses, s.cycle, s.rejected_inputs, s.contact_losses
                );
            }
            None => t += "controller status: none received\n",
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_has_the_required_keys_with_their_types() {
        let s = Summary {
            success: false,
            failure: Some("timeout".into()),
            mode: "lockstep",
            goal: Pose2::new(1.0, 0.0, 0.0),
            time_to_goal_s: None,
            final_pos_err_m: 0.5,
            final_yaw_err_deg: 2.0,
            sim_time_s: 3.0,
            status: Some(ControllerStatus {
                deadline_misses: 4,
                ..Default::default()
            }),
        };
        let j = s.to_json();
        assert_eq!(j["success"], false);
        assert!(j["time_to_goal_s"].is_null());
        assert_eq!(j["final_pos_err_m"], 0.5);
        assert_eq!(j["deadline_misses"], 4);
        assert!(s.to_text().contains("goal NOT reached: timeout"));
    }
}
