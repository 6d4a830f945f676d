//! `basepush bench friction` and `basepush bench rollout`: cost and accuracy of the
//! friction wrench, and simulated seconds per wall second of `dynamics::World`.
//!
//! Figures are printed, never asserted: the machine is shared and noisy.

use std::hint::black_box;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use basepush_dynamics::friction::FrictionPoints;
use basepush_dynamics::{
    BoxParams, FrictionLaw, FrictionModel, FrictionParams, Integrator, World, WorldConfig,
};

/// Arguments of `bench friction`.
#[derive(Debug, clap::Args)]
pub struct FrictionArgs {
    /// Patch resolutions to measure (points per side); corners are always added.
    #[arg(long, value_delimiter = ',', default_value = "4,8,16,32,64,128")]
    pub resolutions: Vec<usize>,
    /// Resolution of the reference wrench the errors are measured against.
    #[arg(long, default_value_t = 1024)]
    pub reference: usize,
    /// Friction law: isotropic or componentwise.
    #[arg(long, default_value = "isotropic")]
    pub law: String,
    /// Sigmoid steepness k, s/m.
    #[arg(long, default_value_t = 50.0)]
    pub k: f64,
    /// Wall time spent timing each row, ms.
    #[arg(long, default_value_t = 300)]
    pub millis: u64,
}

/// Arguments of `bench rollout`.
#[derive(Debug, clap::Args)]
pub struct RolloutArgs {
    /// Simulated duration of each rollout, s.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Patch resolution (points per side) of the patch rollouts.
    #[arg(long, default_value_t = 16)]
    pub resolution: usize,
    /// Integration step, s.
    #[arg(long, default_value_t = 0.001)]
    pub dt: f64,
    /// Push speed, m/s.
    #[arg(long, default_value_t = 0.3)]
    pub speed: f64,
    /// Amplitude of the slow weaving turn set-point, rad/s.
    #[arg(long, default_value_t = 0.15)]
    pub turn: f64,
    /// Repetitions of each rollout; the fastest is reported.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Period of the steering set-points, s: they are held in between, as the rows of
    /// a `basepush rollout` commands file are (0: a new set-point every step).
    #[arg(long, default_value_t = 0.01)]
    pub command_period: f64,
    /// Only these friction models (`patch`, `corners`); default both.
    #[arg(long, value_delimiter = ',')]
    pub models: Vec<String>,
    /// Only these integrators (`rk4`, `semi-implicit-euler`); default both.
    #[arg(long, value_delimiter = ',')]
    pub integrators: Vec<String>,
}

fn parse_law(s: &str) -> anyhow::Result<FrictionLaw> {
    match s {
        "isotropic" => Ok(FrictionLaw::Isotropic),
        "componentwise" => Ok(FrictionLaw::Componentwise),
        other => bail!("--law must be `isotropic` or `componentwise`, got `{other}`"),
    }
}

/// The twist of the crate docs' convergence table: the instantaneous centre of
/// rotation lies inside the footprint, the hard case for quadrature.
const TWIST: [f64; 3] = [0.3, 0.1, 0.8];
const THETA: f64 = 0.4;

fn points(model: FrictionModel, law: FrictionLaw, k: f64) -> anyhow::Result<FrictionPoints> {
    let body = BoxParams::paper();
    let footprint = basepush_dynamics::geometry::Footprint::rectangle(body.depth, body.width)
        .context("building the paper's footprint")?;
    Ok(FrictionPoints::new(
        &footprint,
        &body,
        &FrictionParams { law, k, model },
    ))
}

/// |w − w_ref| / |w_ref| with the torque scaled by the half-diagonal.
fn rel_err(a: [f64; 3], b: [f64; 3]) -> f64 {
    let body = BoxParams::paper();
    let arm = 0.5 * body.depth.hypot(body.width);
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + ((a[2] - b[2]) / arm).powi(2)).sqrt();
    let n = (b[0].powi(2) + b[1].powi(2) + (b[2] / arm).powi(2)).sqrt();
    d / n
}

/// Nanoseconds per call of `f`, timed in batches for about `budget`.
fn ns_per_call(budget: Duration, mut f: impl FnMut(f64) -> [f64; 3]) -> f64 {
    let mut calls = 0u64;
    let mut batch = 16u64;
    let start = Instant::now();
    let mut sink = 0.0;
    while start.elapsed() < budget {
        for i in 0..batch {
            // vary θ a little so nothing is hoisted out of the loop
            let w = f(black_box(THETA + 1e-9 * i as f64));
            sink += w[0];
        }
        calls += batch;
        batch = (batch * 2).min(1 << 16);
    }
    black_box(sink);
    start.elapsed().as_nanos() as f64 / calls as f64
}

/// Runs `bench friction`.
pub fn run_friction(args: FrictionArgs) -> anyhow::Result<ExitCode> {
    let law = parse_law(&args.law)?;
    if !(args.k.is_finite() && args.k > 0.0) {
        bail!("--k must be positive and finite, got {}", args.k);
    }
    if args.reference < 1 || args.resolutions.contains(&0) {
        bail!("resolutions must be at least 1");
    }
    let budget = Duration::from_millis(args.millis);
    let reference = points(
        FrictionModel::Patch {
            resolution: args.reference,
        },
        law,
        args.k,
    )?
    .wrench_f64(THETA, TWIST);
    println!(
        "law {}, k = {} s/m, twist {TWIST:?} at θ = {THETA} rad, reference: patch {}",
        args.law, args.k, args.reference
    );
    println!();
    println!("| model | points | rel. error | ns/eval (fast f64) | ns/eval (generic) |");
    println!("|---|---:|---:|---:|---:|");
    let mut models: Vec<(String, FrictionModel)> = args
        .resolutions
        .iter()
        .map(|&n| (format!("patch {n}"), FrictionModel::Patch { resolution: n }))
        .collect();
    models.push(("corners".into(), FrictionModel::Corners));
    for (name, model) in models {
        let p = points(model, law, args.k)?;
        let err = rel_err(p.wrench_f64(THETA, TWIST), reference);
        let fast = ns_per_call(budget, |th| p.wrench_f64(th, TWIST));
        let generic = ns_per_call(budget, |th| p.wrench(th, TWIST));
        println!(
            "| {name} | {} | {err:.2e} | {fast:.0} | {generic:.0} |",
            p.points().len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// CPU time of the calling thread, s (Linux `/proc/thread-self/schedstat`); `None`
/// where it cannot be read. On a shared machine it is steadier than wall time.
fn thread_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Wall and CPU time of one rollout, and where it ended.
struct Timing {
    wall: Duration,
    cpu: Option<f64>,
    contact: f64,
    /// The box pose at the end.
    end: [f64; 3],
}

/// One rollout: a push from the centre of the pushed face at `speed` along a slowly
/// weaving path, steered by a proportional law on the contact offset so the contact
/// stays closed (open loop it would be lost within seconds), its set-points held for
/// `--command-period` as a commands file holds its rows. Returns the wall time and
/// the fraction of steps in contact.
fn rollout(config: &WorldConfig, args: &RolloutArgs) -> anyhow::Result<Timing> {
    let touch = -(config.body.depth / 2.0 + config.robot.radius);
    let mut world = World::new(config.clone(), [touch, 0.0, 0.0], [0.0; 3])
        .context("building the benchmark world")?;
    let steps = (args.seconds / config.dt).round() as u64;
    let every = ((args.command_period / config.dt).round() as u64).max(1);
    let mut closed = 0u64;
    let cpu0 = thread_cpu_seconds();
    let start = Instant::now();
    for i in 0..steps {
        if i % every == 0 {
            let s = world.state();
            let (sn, cs) = s.object[2].sin_cos();
            let offset = -sn * (s.robot[0] - s.object[0]) + cs * (s.robot[1] - s.object[1]);
            let weave = args.turn * (0.4 * s.t).sin();
            world.set_body_command(
                args.speed,
                weave - offset + 2.0 * (s.object[2] - s.robot[2]),
            );
        }
        world.step();
        closed += u64::from(world.state().in_contact);
    }
    let wall = start.elapsed();
    let cpu = thread_cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
    Ok(Timing {
        wall,
        cpu,
        contact: closed as f64 / steps.max(1) as f64,
        end: black_box(world.state()).object,
    })
}

/// Runs `bench rollout`.
pub fn run_rollout(args: RolloutArgs) -> anyhow::Result<ExitCode> {
    let integrators = check_rollout_args(&args)?;
    println!(
        "{} s rollouts, dt = {} s, push {} m/s with a ±{} rad/s weave, set-points every {} s; best of {}",
        args.seconds, args.dt, args.speed, args.turn, args.command_period, args.repeat
    );
    println!();
    println!(
        "| model | integrator | wall (ms) | × real time | CPU (ms) | × real time (CPU) | µs/step | in contact |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
    // where each model's rollouts ended, per integrator, to compare their accuracy
    let mut ends: Vec<(String, Integrator, [f64; 3])> = Vec::new();
    for (name, model) in [
        (
            format!("patch {}", args.resolution),
            FrictionModel::Patch {
                resolution: args.resolution,
            },
        ),
        ("corners".to_string(), FrictionModel::Corners),
    ] {
        let kind = if name == "corners" {
            "corners"
        } else {
            "patch"
        };
        if !(args.models.is_empty() || args.models.iter().any(|m| m == kind)) {
            continue;
        }
        for &integrator in &integrators {
            let mut config = WorldConfig::paper_default();
            config.friction.model = model;
            config.integrator = integrator;
            config.dt = args.dt;
            let Some(t) = best_rollout(&config, &args)? else {
                continue;
            };
            print_rollout_row(&name, integrator, &t, &args);
            ends.push((name.clone(), integrator, t.end));
        }
    }
    print_integrator_agreement(&ends, args.seconds);
    Ok(ExitCode::SUCCESS)
}

/// Rejects what would make an empty or endless rollout; returns the integrators of
/// `--integrators` (all when empty), in their table order.
fn check_rollout_args(args: &RolloutArgs) -> anyhow::Result<Vec<Integrator>> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!(
            "--seconds must be positive and finite, got {}",
            args.seconds
        );
    }
    if !(args.dt.is_finite() && args.dt > 0.0) {
        bail!("--dt must be positive and finite, got {}", args.dt);
    }
    if args.resolution < 1 || args.repeat < 1 {
        bail!("--resolution and --repeat must be at least 1");
    }
    if !(args.command_period.is_finite() && args.command_period >= 0.0) {
        bail!(
            "--command-period must be finite and >= 0, got {}",
            args.command_period
        );
    }
    for m in &args.models {
        if m != "patch" && m != "corners" {
            bail!("--models takes `patch` and `corners`, got `{m}`");
        }
    }
    let integrators: Vec<Integrator> = [Integrator::Rk4, Integrator::SemiImplicitEuler]
        .into_iter()
        .filter(|i| args.integrators.is_empty() || args.integrators.iter().any(|n| n == i.name()))
        .collect();
    for n in &args.integrators {
        if n != "rk4" && n != "semi-implicit-euler" {
            bail!("--integrators takes `rk4` and `semi-implicit-euler`, got `{n}`");
        }
    }
    Ok(integrators)
}

/// The fastest of `--repeat` rollouts of `config` (wall time).
fn best_rollout(config: &WorldConfig, args: &RolloutArgs) -> anyhow::Result<Option<Timing>> {
    let mut best: Option<Timing> = None;
    for _ in 0..args.repeat {
        let t = rollout(config, args)?;
        if best.as_ref().is_none_or(|b| t.wall < b.wall) {
            best = Some(t);
        }
    }
    Ok(best)
}

/// One row of the rollout table.
fn print_rollout_row(name: &str, integrator: Integrator, t: &Timing, args: &RolloutArgs) {
    let secs = t.wall.as_secs_f64();
    let steps = (args.seconds / args.dt).round();
    let (cpu_ms, cpu_x) = match t.cpu {
        Some(c) => (
            format!("{:.1}", c * 1e3),
            format!("{:.0}", args.seconds / c),
        ),
        None => ("n/a".into(), "n/a".into()),
    };
    println!(
        "| {name} | {} | {:.1} | {:.0} | {cpu_ms} | {cpu_x} | {:.2} | {:.1} % |",
        integrator.name(),
        secs * 1e3,
        args.seconds / secs,
        secs * 1e6 / steps,
        t.contact * 100.0
    );
}

/// For each model rolled out with both integrators: how far apart the two runs' boxes
/// end (the same commands law steers both, so the gap is the integrators' difference
/// compounded through the closed steering loop).
fn print_integrator_agreement(ends: &[(String, Integrator, [f64; 3])], seconds: f64) {
    let mut first = true;
    for (name, int, rk4) in ends {
        if *int != Integrator::Rk4 {
            continue;
        }
        let Some((_, _, sie)) = ends
            .iter()
            .find(|(n, i, _)| n == name && *i == Integrator::SemiImplicitEuler)
        else {
            continue;
        };
        if first {
            println!();
            first = false;
        }
        println!(
            "{name}: after {seconds} s the semi-implicit Euler box ends {:.2} mm and {:.4}° from the RK4 box ({:.2} m pushed)",
            (sie[0] - rk4[0]).hypot(sie[1] - rk4[1]) * 1e3,
            (sie[2] - rk4[2]).to_degrees().abs(),
            rk4[0].hypot(rk4[1]),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The benchmark's push keeps the contact closed with both integrators, and at the
    /// default dt the semi-implicit Euler run ends within a millimetre of the RK4 run:
    /// the speed table compares integrators that compute the same push.
    #[test]
    fn both_integrators_push_the_same_way() {
        let args = RolloutArgs {
            seconds: 10.0,
            resolution: 16,
            dt: 0.001,
            speed: 0.3,
            turn: 0.15,
            repeat: 1,
            command_period: 0.01,
            models: Vec::new(),
            integrators: Vec::new(),
        };
        let run = |integrator| {
            let mut config = WorldConfig::paper_default();
            config.friction.model = FrictionModel::Corners;
            config.integrator = integrator;
            rollout(&config, &args).expect("rollout")
        };
        let (rk4, sie) = (run(Integrator::Rk4), run(Integrator::SemiImplicitEuler));
        for t in [&rk4, &sie] {
            assert_eq!(t.contact, 1.0);
        }
        let pushed = rk4.end[0].hypot(rk4.end[1]);
        assert!(pushed > 2.5, "pushed only {pushed} m");
        let gap = (sie.end[0] - rk4.end[0]).hypot(sie.end[1] - rk4.end[1]);
        assert!(gap < 1e-3, "integrators end {gap} m apart");
        assert!((sie.end[2] - rk4.end[2]).abs() < 1e-3);
    }
}
