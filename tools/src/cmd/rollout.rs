//! `basepush rollout`: the open-loop rollout of a scenario under a command sequence.
//!
//! ```text
//! basepush rollout --scenario FILE.toml --commands FILE.csv --out FILE.csv
//!                  [--tail SECONDS | --duration SECONDS]
//! ```
//!
//! Builds the scenario's `World`, applies the body-velocity set-points of the command
//! file through the wheel model (`World::set_body_command`) and writes one CSV row per
//! step, t = 0 included (formats: `basepush_dynamics::scenario`). The run lasts until
//! the last set-point's time plus `--tail` (default 5 s), or exactly `--duration`
//! seconds; it ends at the first step whose time reaches that length.
//!
//! Exit codes: 0 on success; 2 for a malformed argument, scenario or command file
//! (one message naming file, line and field), an input that cannot be read or an
//! output file that cannot be created; 1 when writing the output fails midway.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use basepush_dynamics::scenario::{
    CommandSchedule, Scenario, write_trajectory_header, write_trajectory_row,
};
use basepush_dynamics::world::World;

/// Output buffer: large enough that a row never waits on a system call.
const OUT_BUFFER: usize = 1 << 20;

/// More steps than this is almost certainly a typo in `--duration` or a command time.
const MAX_STEPS: u64 = 100_000_000;

/// Arguments of `basepush rollout`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (TOML: tables [box] [friction] [robot] [initial] [sim]).
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: PathBuf,
    /// Command file: CSV with header `t,v,omega`, set-points held until the next row.
    #[arg(long, value_name = "FILE.csv")]
    pub commands: PathBuf,
    /// Output trajectory CSV, one row per step ("-" for standard output).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Seconds simulated after the last set-point's time.
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 5.0,
        allow_negative_numbers = true,
        conflicts_with = "duration"
    )]
    pub tail: f64,
    /// Total simulated time in seconds, instead of last set-point + tail.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
}

/// A failure of the rollout: bad input (exit 2, one message) or a failed output.
enum Failure {
    Input(String),
    Output(anyhow::Error),
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Self::Output(e)
    }
}

/// What a finished rollout reports.
struct Summary {
    rows: u64,
    simulated: f64,
    dt: f64,
    wall: f64,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match rollout(&args) {
        Ok(s) => {
            let speed = if s.wall > 0.0 {
                format!("{:.0}x real time", s.simulated / s.wall)
            } else {
                "instant".to_owned()
            };
            eprintln!(
                "basepush rollout: wrote {} rows ({} s at dt = {} s) to {} in {:.3} s wall ({speed})",
                s.rows,
                s.simulated,
                s.dt,
                args.out.display(),
                s.wall,
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(Failure::Input(msg)) => {
            eprintln!("basepush rollout: {msg}");
            Ok(ExitCode::from(2))
        }
        Err(Failure::Output(e)) => Err(e),
    }
}

fn seconds_arg(name: &str, x: f64) -> Result<f64, Failure> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(Failure::Input(format!(
            "{name}: must be a finite number of seconds ≥ 0, got {x}"
        )))
    }
}

fn rollout(args: &Args) -> Result<Summary, Failure> {
    let scenario = Scenario::load(&args.scenario).map_err(|e| Failure::Input(e.to_string()))?;
    let commands =
        CommandSchedule::load(&args.commands).map_err(|e| Failure::Input(e.to_string()))?;
    let length = match args.duration {
        Some(d) => seconds_arg("--duration", d)?,
        None => commands.last_time() + seconds_arg("--tail", args.tail)?,
    };
    let dt = scenario.dt;
    let steps = CommandSchedule::start_step(length, dt);
    if steps > MAX_STEPS {
        return Err(Failure::Input(format!(
            "--duration/--tail: {length} s at sim.dt = {dt} s of {} would be {steps} steps, \
             more than the limit of {MAX_STEPS}",
            scenario.origin
        )));
    }
    let mut world = World::new(
        scenario.world_config(),
        scenario.robot_pose,
        scenario.box_pose,
    )
    .map_err(|e| Failure::Input(format!("{}: {e}", scenario.origin)))?;

    let started = Instant::now();
    let written = if args.out == Path::new("-") {
        let mut out = BufWriter::with_capacity(OUT_BUFFER, io::stdout().lock());
        write_all(&mut out, &mut world, &commands, steps, dt).and_then(|()| out.flush())
    } else {
        // A path that cannot be created is a bad argument, found before anything runs.
        let file = File::create(&args.out).map_err(|e| {
            Failure::Input(format!(
                "--out: cannot create the output file {}: {e}",
                args.out.display()
            ))
        })?;
        let mut out = BufWriter::with_capacity(OUT_BUFFER, file);
        write_all(&mut out, &mut world, &commands, steps, dt).and_then(|()| out.flush())
    };
    written.with_context(|| format!("writing {}", args.out.display()))?;
    Ok(Summary {
        rows: steps + 1,
        simulated: world.time(),
        dt,
        wall: started.elapsed().as_secs_f64(),
    })
}

/// Steps the world `steps` times, writing the state before the first step and after
/// each. A set-point is applied once, at the step it takes effect; of several rows
/// taking effect at the same step the last wins.
fn write_all<W: Write>(
    out: &mut W,
    world: &mut World,
    commands: &CommandSchedule,
    steps: u64,
    dt: f64,
) -> io::Result<()> {
    let setpoints = commands.setpoints();
    let mut next = 0;
    write_trajectory_header(out)?;
    write_trajectory_row(out, &world.state())?;
    for k in 0..steps {
        let mut due = None;
        while let Some(s) = setpoints.get(next)
            && CommandSchedule::start_step(s.t, dt) <= k
        {
            due = Some(s);
            next += 1;
        }
        if let Some(s) = due {
            world.set_body_command(s.v, s.omega);
        }
        world.step();
        write_trajectory_row(out, &world.state())?;
    }
    Ok(())
}
