//! `basepush bench sim`: lockstep simulator throughput, in simulated seconds per wall
//! second, with a trivial scripted controller (ramp to 0.3 m/s, then straight on).
//!
//! ```text
//! basepush bench sim [--scenario FILE] [--seconds S] [--period P] [--process]
//! ```
//!
//! Always measured in-process ([`SimCore`] ticked directly), once with the scenario's
//! friction model and once with the corners model. With `--process` also through the
//! real `basepush-sim` process over iceoryx2 (the binary next to this one), which adds
//! the cost of one lockstep round trip per tick. Figures are printed, never asserted.

use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use basepush_dynamics::FrictionModel;
use basepush_dynamics::scenario::Scenario;
use basepush_hal::sim::{SimCore, SimOptions};
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{CommandMode, LockstepTick, ServiceNames, WheelCommand};

/// Arguments of `bench sim`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The scenario.
    #[arg(long, default_value = "config/scenarios/tiago-box.toml")]
    pub scenario: PathBuf,
    /// Simulated seconds per measurement.
    #[arg(long, default_value_t = 30.0)]
    pub seconds: f64,
    /// Control period (lockstep tick), s.
    #[arg(long, default_value_t = 0.1)]
    pub period: f64,
    /// Also run the real `basepush-sim` process over iceoryx2.
    #[arg(long)]
    pub process: bool,
}

fn command(scenario: &Scenario, k: u64, stamp_ns: u64) -> WheelCommand {
    let v = (0.04 * (k + 1) as f64).min(0.3);
    let (left, right) = scenario.robot.wheels_from_body(v, 0.0);
    WheelCommand {
        stamp_ns,
        seq: k,
        left,
        right,
        mode: CommandMode::Drive.code(),
        reserved: 0,
    }
}

struct Figures {
    sim_seconds: f64,
    wall: f64,
    tick_p50_us: f64,
    tick_max_us: f64,
}

fn in_process(scenario: &Scenario, period_ns: u64, ticks: u64) -> anyhow::Result<Figures> {
    let mut sim = SimCore::new(scenario, SimOptions::lockstep(1, period_ns))?;
    let mut per_tick = Vec::with_capacity(ticks as usize);
    let start = Instant::now();
    for k in 0..ticks {
        let t0 = Instant::now();
        let cmd = command(scenario, k, sim.now_ns());
        sim.tick(Some(&cmd));
        per_tick.push(t0.elapsed().as_secs_f64());
    }
    let wall = start.elapsed().as_secs_f64();
    per_tick.sort_by(f64::total_cmp);
    let p50 = per_tick.get(per_tick.len() / 2).copied().unwrap_or(0.0);
    let max = per_tick.last().copied().unwrap_or(0.0);
    Ok(Figures {
        sim_seconds: sim.world().time(),
        wall,
        tick_p50_us: p50 * 1e6,
        tick_max_us: max * 1e6,
    })
}

fn through_process(args: &Args, scenario: &Scenario, ticks: u64) -> anyhow::Result<Figures> {
    let exe = std::env::current_exe().context("locating this executable")?;
    let sim_exe = exe.with_file_name("basepush-sim");
    if !sim_exe.exists() {
        bail!(
            "{} not found: build it with `cargo build --release -p basepush-hal --bin basepush-sim`",
            sim_exe.display()
        );
    }
    let prefix = format!("bench_sim_{}", std::process::id());
    let names = ServiceNames::new(prefix.clone());
    let node = ipc::create_node(&format!("bench-sim-{}", std::process::id()), false)?;
    let tick_s = ipc::open_service::<LockstepTick>(&node, &names.sim_tick(), Qos::Ticks)?;
    let cmd_s =
        ipc::open_service::<WheelCommand>(&node, &names.sim_wheel_command(), Qos::Commands)?;
    let ticks_sub = ipc::subscriber(&tick_s, &names.sim_tick())?;
    let commands = ipc::publisher(&cmd_s, &names.sim_wheel_command())?;
    let duration = ticks as f64 * args.period;
    let mut child = Command::new(&sim_exe)
        .args(["--mode", "lockstep", "--prefix", &prefix, "--period"])
        .arg(args.period.to_string())
        .arg("--duration")
        .arg(duration.to_string())
        .arg("--scenario")
        .arg(&args.scenario)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {}", sim_exe.display()))?;
    let mut start = None;
    let mut last_seen = Instant::now();
    let result = loop {
        match ipc::receive_latest(&ticks_sub) {
            Ok(Some(t)) => {
                last_seen = Instant::now();
                let started = *start.get_or_insert_with(Instant::now);
                if t.last == 1 {
                    break Ok(started.elapsed().as_secs_f64());
                }
                let cmd = command(scenario, t.seq, t.stamp_ns);
                if let Err(e) = ipc::send(&commands, cmd) {
                    break Err(anyhow::anyhow!("sending a command: {e:?}"));
                }
            }
            Ok(None) => {
                if last_seen.elapsed() > Duration::from_secs(30) {
                    break Err(anyhow::anyhow!("no tick from basepush-sim for 30 s"));
                }
                std::hint::spin_loop();
            }
            Err(e) => break Err(anyhow::anyhow!("receiving ticks: {e:?}")),
        }
    };
    let status = child.wait().context("waiting for basepush-sim")?;
    let wall = result?;
    if !status.success() {
        bail!("basepush-sim exited with {status}");
    }
    Ok(Figures {
        sim_seconds: duration,
        wall,
        tick_p50_us: f64::NAN,
        tick_max_us: f64::NAN,
    })
}

fn print(label: &str, f: &Figures) {
    let extra = if f.tick_p50_us.is_nan() {
        String::new()
    } else {
        format!(
            ", tick p50 {:.0} us, max {:.0} us",
            f.tick_p50_us, f.tick_max_us
        )
    };
    println!(
        "{label:<34} {:>8.1} sim s/wall s  ({} sim s in {:.3} s wall{extra})",
        f.sim_seconds / f.wall,
        f.sim_seconds,
        f.wall
    );
}

/// Runs `bench sim`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        eprintln!(
            "basepush bench sim: --seconds = {}: must be > 0",
            args.seconds
        );
        return Ok(ExitCode::from(2));
    }
    if !(args.period.is_finite() && args.period > 0.0) {
        eprintln!(
            "basepush bench sim: --period = {}: must be > 0",
            args.period
        );
        return Ok(ExitCode::from(2));
    }
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("basepush bench sim: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let period_ns = (args.period * 1e9).round() as u64;
    let ticks = (args.seconds / args.period).round().max(1.0) as u64;
    println!(
        "lockstep, period {} s, {} ticks, scenario {} ({:?}), trivial scripted controller",
        args.period, ticks, scenario.origin, scenario.friction.model
    );
    let f = in_process(&scenario, period_ns, ticks)?;
    print("in-process SimCore, scenario", &f);
    let mut corners = scenario.clone();
    corners.friction.model = FrictionModel::Corners;
    let f = in_process(&corners, period_ns, ticks)?;
    print("in-process SimCore, corners", &f);
    if args.process {
        let f = through_process(&args, &scenario, ticks)?;
        print("basepush-sim process + iceoryx2", &f);
    }
    Ok(ExitCode::SUCCESS)
}
