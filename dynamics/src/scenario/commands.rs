//! The command file: body-velocity set-points over time.
//!
//! ```text
//! t,v,omega
//! 0,0.1,0
//! 2.5,0.3,0.05
//! ```
//!
//! * the header is exactly `t,v,omega` (blank lines and lines starting with `#` are
//!   skipped anywhere, whitespace around a field is ignored, CRLF line ends are fine);
//! * `t` in s, `v` in m/s (forward), `omega` in rad/s (counter-clockwise), all finite;
//!   `t` starts at or after 0 and strictly increases;
//! * a set-point holds from its `t` until the next row's. It takes effect at the first
//!   simulation step k whose time k·dt reaches `t` ([`CommandSchedule::start_step`]);
//!   before the first row the command is (0, 0). Two rows inside one step: the later
//!   one wins. Set-points go through the wheel model, which enforces the base's
//!   limits, so values outside them are allowed (and saturate).

use std::path::Path;

use thiserror::Error;

/// Why a command file could not be used. `Display` is `file:line: field: message`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CommandsError {
    /// The file could not be read.
    #[error("{origin}: cannot read the command file: {message}")]
    Io {
        /// The path that was read.
        origin: String,
        /// The operating system's reason.
        message: String,
    },
    /// A line is malformed.
    #[error("{origin}:{line}: {field}: {message}")]
    Line {
        /// The file (or label).
        origin: String,
        /// 1-based line number.
        line: usize,
        /// `header`, `row`, `t`, `v` or `omega`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// One body-velocity set-point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// From when it holds, s.
    pub t: f64,
    /// Forward velocity v, m/s.
    pub v: f64,
    /// Yaw rate ω, rad/s.
    pub omega: f64,
}

/// The set-points of a command file, in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandSchedule {
    origin: String,
    setpoints: Vec<Setpoint>,
}

/// The fields of a row, in order.
const FIELDS: [&str; 3] = ["t", "v", "omega"];

/// Tolerance, in steps, for a set-point time that a rounding error puts just past a
/// step's time.
const STEP_SLACK: f64 = 1e-9;

impl CommandSchedule {
    /// Parses the command file `text`; `origin` is what error messages name.
    pub fn parse(text: &str, origin: &str) -> Result<Self, CommandsError> {
        let err = |line: usize, field: &str, message: String| CommandsError::Line {
            origin: origin.to_owned(),
            line,
            field: field.to_owned(),
            message,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text
            .split('\n')
            .enumerate()
            .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
            .filter(|(_, l)| {
                let l = l.trim();
                !l.is_empty() && !l.starts_with('#')
            });
        let Some((hline, header)) = lines.next() else {
            return Err(err(
                1,
                "header",
                "empty file: expected the header t,v,omega".into(),
            ));
        };
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        if names != FIELDS {
            return Err(err(
                hline,
                "header",
                format!("expected exactly \"t,v,omega\", got \"{header}\""),
            ));
        }
        let mut setpoints: Vec<Setpoint> = Vec::new();
        let mut last_line = hline;
        for (line, row) in lines {
            last_line = line;
            let cells: Vec<&str> = row.split(',').map(str::trim).collect();
            if cells.len() != FIELDS.len() {
                return Err(err(
                    line,
                    "row",
                    format!(
                        "expected 3 fields t,v,omega, got {}: \"{row}\"",
                        cells.len()
                    ),
                ));
            }
            let mut vals = [0.0; 3];
            for ((slot, cell), name) in vals.iter_mut().zip(&cells).zip(FIELDS) {
                let x: f64 = cell
                    .parse()
                    .map_err(|_| err(line, name, format!("not a number: \"{cell}\"")))?;
                if !x.is_finite() {
                    return Err(err(line, name, format!("must be finite, got {x}")));
                }
                *slot = x;
            }
            let [t, v, omega] = vals;
            if t < 0.0 {
                return Err(err(line, "t", format!("must be ≥ 0 s, got {t}")));
            }
            if let Some(prev) = setpoints.last()
                && t <= prev.t
            {
                return Err(err(
                    line,
                    "t",
                    format!(
                        "must increase strictly: got {t} after {} on the row before",
                        prev.t
                    ),
                ));
            }
            setpoints.push(Setpoint { t, v, omega });
        }
        if setpoints.is_empty() {
            return Err(err(
                last_line,
                "row",
                "no set-points after the header".into(),
            ));
        }
        Ok(Self {
            origin: origin.to_owned(),
            setpoints,
        })
    }

    /// Reads and parses the command file at `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, CommandsError> {
        let path = path.as_ref();
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CommandsError::Io {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &origin)
    }

    /// Where the schedule came from.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The set-points, in strictly increasing time (never empty).
    pub fn setpoints(&self) -> &[Setpoint] {
        &self.setpoints
    }

    /// The last set-point's time, s.
    pub fn last_time(&self) -> f64 {
        self.setpoints.last().map_or(0.0, |s| s.t)
    }

    /// The first step index k with k·dt ≥ t (up to a rounding slack of 10⁻⁹ step):
    /// the step at which a set-point at time `t` takes effect, and the last step of a
    /// run of duration `t`.
    ///
    /// `dt` must be positive; negative `t` maps to step 0.
    pub fn start_step(t: f64, dt: f64) -> u64 {
        let k = (t / dt - STEP_SLACK).ceil();
        if k > 0.0 { k as u64 } else { 0 }
    }

    /// The set-point (v, ω) in force during step k (from k·dt to (k+1)·dt): that of
    /// the last row whose start step is ≤ k, or (0, 0) before the first.
    pub fn command_at(&self, k: u64, dt: f64) -> (f64, f64) {
        let n = self
            .setpoints
            .partition_point(|s| Self::start_step(s.t, dt) <= k);
        match n.checked_sub(1).and_then(|i| self.setpoints.get(i)) {
            Some(s) => (s.v, s.omega),
            None => (0.0, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_and_holds() {
        let s = CommandSchedule::parse("t,v,omega\n0.5,0.1,0\n0.7,0.2,0.1\n", "c.csv").unwrap();
        let dt = 0.001;
        // 0.7 / 0.001 is 699.999…: the slack must not push it a step late, and 0.3-like
        // times that land just above an integer must not either.
        assert_eq!(CommandSchedule::start_step(0.7, dt), 700);
        assert_eq!(CommandSchedule::start_step(0.5, dt), 500);
        assert_eq!(CommandSchedule::start_step(0.0, dt), 0);
        assert_eq!(CommandSchedule::start_step(0.0005, dt), 1);
        assert_eq!(s.command_at(0, dt), (0.0, 0.0));
        assert_eq!(s.command_at(499, dt), (0.0, 0.0));
        assert_eq!(s.command_at(500, dt), (0.1, 0.0));
        assert_eq!(s.command_at(699, dt), (0.1, 0.0));
        assert_eq!(s.command_at(700, dt), (0.2, 0.1));
        assert_eq!(s.command_at(1_000_000, dt), (0.2, 0.1));
        assert_eq!(s.last_time(), 0.7);
    }

    #[test]
    fn every_multiple_of_dt_maps_to_its_own_step() {
        for dt in [0.001, 0.002, 0.01, 0.1] {
            for k in 0..20_000_u64 {
                let t = k as f64 * dt;
                assert_eq!(CommandSchedule::start_step(t, dt), k, "dt {dt} k {k}");
            }
        }
    }

    #[test]
    fn rows_inside_one_step_later_wins() {
        let s = CommandSchedule::parse("t,v,omega\n0.0101,0.1,0\n0.0102,0.2,0\n", "c").unwrap();
        assert_eq!(s.command_at(10, 0.001), (0.0, 0.0));
        assert_eq!(s.command_at(11, 0.001), (0.2, 0.0));
    }
}
