//! The demo's live progress: a bar on a terminal, a plain line a second otherwise.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use basepush_ipc_types::{ControllerStatus, TaskState};

/// The task state of `s` by name.
pub fn task(s: &ControllerStatus) -> &'static str {
    TaskState::from_code(s.task_state).map_or("unknown", TaskState::as_str)
}

/// One progress line: task state, distance and yaw error to the goal, cycle.
fn line(s: &ControllerStatus) -> String {
    format!(
        "{:<8} dist {:>6.3} m  yaw {:>6.1}°  cycle {}",
        task(s),
        s.distance_to_goal,
        s.yaw_error.to_degrees(),
        s.cycle
    )
}

/// Progress on the terminal: an indicatif bar on a TTY, a plain line a second otherwise.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    start_dist: Option<f64>,
    last_line: Option<Instant>,
}

impl Progress {
    /// A bar when stdout is a terminal, plain lines otherwise.
    pub fn new() -> Self {
        let bar = std::io::stdout().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(1000);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:20}] {msg}")
            {
                b.set_style(style.progress_chars("=> "));
            }
            b
        });
        Self {
            bar,
            start_dist: None,
            last_line: None,
        }
    }

    /// Shows the status `s`: the bar follows the distance covered since the first one.
    pub fn show(&mut self, s: &ControllerStatus) {
        let msg = line(s);
        match &self.bar {
            Some(b) => {
                if s.distance_to_goal.is_finite() {
                    let d0 = *self.start_dist.get_or_insert(s.distance_to_goal.max(1e-6));
                    b.set_position(
                        (1000.0 * (1.0 - s.distance_to_goal / d0)).clamp(0.0, 1000.0) as u64,
                    );
                }
                b.set_message(msg);
            }
            None => {
                if self
                    .last_line
                    .is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
                {
                    println!("{msg}");
                    self.last_line = Some(Instant::now());
                }
            }
        }
    }

    /// Clears the bar and leaves the last status as a plain line.
    pub fn finish(&self, last: Option<&ControllerStatus>) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
            if let Some(s) = last {
                println!("{}", line(s));
            }
        }
    }
}
