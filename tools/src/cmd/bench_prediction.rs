//! `basepush bench prediction`: the cost of the MPC prediction model's `step`,
//! `step_with_jacobians` and `linearise` (Jacobians plus push forces on the sub-step
//! grid with their gradients), per scheme, sub-step count and k, and what 30 nodes ×
//! 2 SQP iterations of it cost.
//!
//! Figures are printed, never asserted: the machine is shared and noisy.

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use basepush_dynamics::prediction::{
    Input, Linearisation, PredictionConfig, PredictionModel, Scheme, State, idx,
};

/// Arguments of `bench prediction`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Configurations to measure, `scheme:substeps[:k]` with scheme `sdirk` (the
    /// default model), `ie` (implicit Euler) or `rk4`; k defaults to 50 s/m.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "sdirk:1,sdirk:2,sdirk:4,sdirk:1:10,sdirk:1:200,ie:1,ie:2,rk4:11,rk4:16,rk4:4:10"
    )]
    pub configs: Vec<String>,
    /// Wall time spent timing each call kind of each row, ms.
    #[arg(long, default_value_t = 500)]
    pub millis: u64,
    /// Horizon nodes the MPC linearises per SQP iteration.
    #[arg(long, default_value_t = 30)]
    pub nodes: usize,
    /// SQP iterations per MPC step.
    #[arg(long, default_value_t = 2)]
    pub sqp: usize,
    /// Instead of timing, call `step`, `jac` (step_with_jacobians) or `lin` (linearise)
    /// of the first configuration `--calls` times and print nothing else: for a
    /// load-independent instruction count, e.g. `valgrind --tool=callgrind basepush
    /// bench prediction --configs sdirk:1 --count jac --calls 6000` (subtract a
    /// `--calls 0` run, divide by the calls).
    #[arg(long)]
    pub count: Option<String>,
    /// Calls made by `--count`.
    #[arg(long, default_value_t = 6000)]
    pub calls: usize,
}

/// The `--count` mode: a fixed number of calls, no clock.
fn count_calls(m: &PredictionModel, kind: &str, calls: usize) -> anyhow::Result<()> {
    let st = states(m);
    let mut lin = Linearisation::default();
    for i in 0..calls {
        let (x, u) = &st[i % st.len()];
        match kind {
            "step" => {
                black_box(m.step(black_box(x), u));
            }
            "jac" => {
                black_box(m.step_with_jacobians(black_box(x), u));
            }
            "lin" => {
                m.linearise(black_box(x), u, &mut lin);
                black_box(&lin);
            }
            other => bail!("--count {other:?}: expected step, jac or lin"),
        }
    }
    Ok(())
}

struct Row {
    scheme: Scheme,
    substeps: usize,
    k: f64,
}

fn parse(s: &str) -> anyhow::Result<Row> {
    let parts: Vec<&str> = s.split(':').collect();
    if !(2..=3).contains(&parts.len()) {
        bail!("--configs entry {s:?}: expected scheme:substeps[:k], e.g. sdirk:1 or rk4:11:50");
    }
    let scheme = match parts[0] {
        "ie" => Scheme::ImplicitEuler,
        "sdirk" => Scheme::Sdirk2,
        "rk4" => Scheme::Rk4,
        other => bail!("--configs entry {s:?}: scheme {other:?} is not sdirk, ie or rk4"),
    };
    let substeps = parts[1]
        .parse()
        .with_context(|| format!("--configs entry {s:?}: substeps {:?}", parts[1]))?;
    let k = match parts.get(2) {
        Some(k) => k
            .parse()
            .with_context(|| format!("--configs entry {s:?}: k {k:?}"))?,
        None => 50.0,
    };
    Ok(Row {
        scheme,
        substeps,
        k,
    })
}

/// The states an MPC linearises at: rest, slow and fast pushes, turning, off-centre,
/// and a box sliding relative to the robot.
fn states(m: &PredictionModel) -> Vec<(State, Input)> {
    let mut sliding = m.pushing_state([0.0; 3], 0.2, 0.0, 0.0, 0.0);
    sliding[idx::VYO] = 0.1;
    sliding[idx::WO] = -0.3;
    vec![
        (
            m.pushing_state([0.0; 3], 0.0, 0.0, 0.0, 0.0),
            Input::zeros(),
        ),
        (
            m.pushing_state([0.0; 3], 0.04, 0.0, 0.0, 0.0),
            Input::new(0.1, 0.0),
        ),
        (
            m.pushing_state([1.0, 2.0, 0.3], 0.3, 0.2, 0.1, 0.05),
            Input::new(0.2, 0.3),
        ),
        (
            m.pushing_state([1.0, 2.0, -0.7], 0.6, -0.3, -0.2, -0.1),
            Input::new(-0.2, -0.4),
        ),
        (
            m.pushing_state([0.0; 3], 1.0, 0.0, 0.0, 0.0),
            Input::zeros(),
        ),
        (sliding, Input::zeros()),
    ]
}

/// Windows per measurement; the fastest is reported, the least disturbed by the
/// other processes on a shared machine.
const WINDOWS: u32 = 5;

/// ns per call of `f`, averaged over the states, cycling through them for
/// `millis / WINDOWS` per window; the fastest window's mean.
fn time_calls(millis: u64, states: &[(State, Input)], mut f: impl FnMut(&State, &Input)) -> f64 {
    let budget = std::time::Duration::from_millis(millis) / WINDOWS;
    let mut best = f64::INFINITY;
    for _ in 0..WINDOWS {
        let start = Instant::now();
        let mut calls = 0u64;
        while start.elapsed() < budget {
            for (x, u) in states {
                for _ in 0..16 {
                    f(black_box(x), black_box(u));
                }
                calls += 16;
            }
        }
        best = best.min(start.elapsed().as_nanos() as f64 / calls as f64);
    }
    best
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let rows: Vec<Row> = args
        .configs
        .iter()
        .map(|s| parse(s))
        .collect::<anyhow::Result<_>>()?;
    if let Some(kind) = &args.count {
        let Some(row) = rows.first() else {
            bail!("--count needs at least one entry in --configs");
        };
        let mut c = PredictionConfig::paper_default();
        c.scheme = row.scheme;
        c.substeps = row.substeps;
        c.friction.k = row.k;
        let m = PredictionModel::new(c).context("building the prediction model")?;
        count_calls(&m, kind, args.calls)?;
        return Ok(ExitCode::SUCCESS);
    }
    let per_mpc = (args.nodes * args.sqp) as f64;
    println!(
        "prediction model, paper box, corners friction, isotropic law, dt 0.1 s; \
         mean over {} representative states",
        states(&PredictionModel::new(PredictionConfig::paper_default())?).len()
    );
    println!(
        "load average (1, 5, 15 min): {} — figures are the fastest of {WINDOWS} windows",
        super::machine::load_average()
    );
    println!(
        "{:<6} {:>4} {:>6} {:>10} {:>12} {:>12} {:>9} {:>14}",
        "scheme", "sub", "k", "step ns", "jac ns", "lin ns", "newton", "lin ×N×SQP µs"
    );
    for row in rows {
        let mut c = PredictionConfig::paper_default();
        c.scheme = row.scheme;
        c.substeps = row.substeps;
        c.friction.k = row.k;
        let m = PredictionModel::new(c).context("building the prediction model")?;
        let st = states(&m);
        let step = time_calls(args.millis, &st, |x, u| {
            black_box(m.step(x, u));
        });
        let jac = time_calls(args.millis, &st, |x, u| {
            black_box(m.step_with_jacobians(x, u));
        });
        let mut lin = Linearisation::default();
        let mut newton = 0usize;
        for (x, u) in &st {
            m.linearise(x, u, &mut lin);
            newton += lin.newton_iterations;
        }
        let lin_ns = time_calls(args.millis, &st, |x, u| {
            m.linearise(x, u, &mut lin);
            black_box(&lin);
        });
        let name = match row.scheme {
            Scheme::ImplicitEuler => "ie",
            Scheme::Sdirk2 => "sdirk",
            Scheme::Rk4 => "rk4",
        };
        println!(
            "{:<6} {:>4} {:>6} {:>10.0} {:>12.0} {:>12.0} {:>9.1} {:>14.1}",
            name,
            row.substeps,
            row.k,
            step,
            jac,
            lin_ns,
            newton as f64 / st.len() as f64,
            lin_ns * per_mpc / 1e3
        );
    }
    println!(
        "newton: mean Newton iterations per period; last column: {} nodes × {} SQP \
         iterations of `linearise`",
        args.nodes, args.sqp
    );
    Ok(ExitCode::SUCCESS)
}
