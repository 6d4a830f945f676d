//! Reads the simulator's `--truth-out` file (the rollout's trajectory CSV).

use std::path::Path;

use anyhow::{Context, Result, bail};
use basepush_dynamics::scenario::TRAJECTORY_HEADER;
use basepush_ipc_types::Pose2;

/// One world step of the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// Simulated time, s.
    pub t: f64,
    /// Robot pose.
    pub robot: Pose2,
    /// Box pose.
    pub object: Pose2,
}

/// Every complete row of `path`. A last line cut short (a simulator killed while
/// writing) is ignored; any other malformed line is an error naming it.
pub fn read(path: &Path) -> Result<Vec<TruthRow>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h == TRAJECTORY_HEADER => {}
        Some(h) => bail!(
            "{}: header {h:?} is not {TRAJECTORY_HEADER:?}",
            path.display()
        ),
        None => bail!("{}: empty (the simulator wrote no truth)", path.display()),
    }
    let complete = text.ends_with('\n');
    let rows: Vec<&str> = lines.collect();
    let n = rows.len();
    let mut out = Vec::with_capacity(n);
    for (i, line) in rows.into_iter().enumerate() {
        let v: Result<Vec<f64>, _> = line.split(',').map(str::parse::<f64>).collect();
        match v {
            Ok(v) if v.len() == 14 => out.push(TruthRow {
                t: v[0],
                robot: Pose2::new(v[1], v[2], v[3]),
                object: Pose2::new(v[6], v[7], v[8]),
            }),
            _ if i + 1 == n && !complete => {}
            _ => bail!(
                "{} line {}: not a trajectory row: {line:?}",
                path.display(),
                i + 2
            ),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_rows_and_drops_a_cut_last_line() -> Result<()> {
        let dir = std::env::temp_dir().join(format!("demo-truth-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let p = dir.join("t.csv");
        std::fs::write(
            &p,
            format!("{TRAJECTORY_HEADER}\n0.001,1,2,0.5,0,0,3,4,-0.25,0,0,0,0,1\n0.002,1,2"),
        )?;
        let rows = read(&p)?;
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].t, 0.001);
        assert_eq!(rows[0].robot, Pose2::new(1.0, 2.0, 0.5));
        assert_eq!(rows[0].object, Pose2::new(3.0, 4.0, -0.25));
        std::fs::write(&p, format!("{TRAJECTORY_HEADER}\n0.001,x\n0.002,1\n"))?;
        assert!(read(&p).is_err());
        std::fs::remove_dir_all(&dir)?;
        Ok(())
    }
}
