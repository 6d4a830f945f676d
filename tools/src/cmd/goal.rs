//! `basepush goal X Y THETA`: sends a push goal to `basepushd` and waits until the
//! daemon's status shows it is working on it.
//!
//! ```text
//! basepush goal 1.5 0.3 0.0 [--pos-tol 0.05] [--yaw-tol-deg 5] [--id N]
//!               [--prefix basepush] [--timeout 5]
//! basepush goal --cancel [--prefix basepush] [--timeout 5]
//! ```
//!
//! `--cancel` sends a cancel ([`PushGoal::cancel`]): the daemon drops its goal and
//! brings the base to rest; the command returns once the status shows no goal and
//! names the cancelled one (`cancelled_goal_id`, also in `basepush status`).
//!
//! The goal is re-published every 100 ms until the status carries its id: a sample
//! of a publisher that has exited may never reach the daemon. It is stamped with the
//! daemon's own clock (its newest ControllerStatus), so that it is accepted by a
//! realtime and a lockstep daemon alike. Sequence numbers are the monotonic clock in
//! ns, so that successive invocations keep increasing.
//!
//! Exit codes: 0 once the daemon took the goal (or the cancel); 2 for bad
//! arguments; 1 when no daemon acknowledged it within `--timeout`.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Result;
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{ControllerStatus, Pose2, PushGoal, ServiceNames, TaskState};

/// What a goal sender needs of the daemon's services: a goal publisher and a status
/// subscriber on one node (`basepush goal` and `basepush demo`).
pub struct GoalLink {
    /// The node (signal handling on: Ctrl-C makes `node.wait` fail).
    pub node: IpcNode,
    /// Publishes on the push-goal service.
    pub goal: IpcPublisher<PushGoal>,
    /// Receives the daemon's ControllerStatus.
    pub status: IpcSubscriber<ControllerStatus>,
    _services: (IpcPubSub<PushGoal>, IpcPubSub<ControllerStatus>),
}

impl GoalLink {
    /// Opens the services of `names` on a node named `node_name`.
    pub fn open(node_name: &str, names: &ServiceNames) -> Result<Self> {
        let node = ipc::create_node(node_name, true)?;
        let goal_s = ipc::open_service::<PushGoal>(&node, &names.push_goal(), Qos::Goals)?;
        let goal = ipc::publisher(&goal_s, &names.push_goal())?;
        let status_s =
            ipc::open_service::<ControllerStatus>(&node, &names.controller_status(), Qos::Samples)?;
        let status = ipc::subscriber(&status_s, &names.controller_status())?;
        Ok(Self {
            node,
            goal,
            status,
            _services: (goal_s, status_s),
        })
    }
}

/// Arguments of `basepush goal`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Goal x of the box centroid, m (world frame).
    #[arg(allow_negative_numbers = true, required_unless_present = "cancel")]
    pub x: Option<f64>,
    /// Goal y, m.
    #[arg(allow_negative_numbers = true, required_unless_present = "cancel")]
    pub y: Option<f64>,
    /// Goal heading θ, rad.
    #[arg(allow_negative_numbers = true, required_unless_present = "cancel")]
    pub theta: Option<f64>,
    /// Cancel the daemon's current goal instead of sending one (the base comes to
    /// rest; `basepush status` then names the cancelled goal).
    #[arg(long, conflicts_with_all = ["x", "y", "theta", "id"])]
    pub cancel: bool,
    /// Position tolerance, m.
    #[arg(long, default_value_t = 0.05)]
    pub pos_tol: f64,
    /// Heading tolerance, degrees.
    #[arg(long, default_value_t = 5.0)]
    pub yaw_tol_deg: f64,
    /// Goal id (default: a fresh one from the monotonic clock); 18446744073709551615
    /// (u64::MAX) is reserved for `--cancel`.
    #[arg(long)]
    pub id: Option<u64>,
    /// Service-name prefix of the daemon.
    #[arg(long, default_value = basepush_ipc_types::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Seconds to wait for the daemon to take the goal (at most a day).
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
}

/// The longest `--timeout` a command takes, s: a day. Anything longer is a typo, and
/// a huge value must be refused, not overflow a `Duration`.
pub const MAX_TIMEOUT_S: f64 = 86_400.0;

/// `--timeout` as a duration: `flag = v` must lie in (0, [`MAX_TIMEOUT_S`]] seconds.
pub fn timeout_arg(flag: &str, v: f64) -> Result<Duration, String> {
    if v.is_finite() && v > 0.0 && v <= MAX_TIMEOUT_S {
        Duration::try_from_secs_f64(v).map_err(|e| format!("{flag} = {v}: {e}"))
    } else {
        Err(format!(
            "{flag} = {v} must be > 0 s and at most {MAX_TIMEOUT_S} s"
        ))
    }
}

fn check(a: &Args) -> Result<(), String> {
    for (name, v) in [("X", a.x), ("Y", a.y), ("THETA", a.theta)] {
        if let Some(v) = v
            && !v.is_finite()
        {
            return Err(format!("{name} = {v} is not a finite number"));
        }
    }
    if a.id == Some(PushGoal::CANCEL_ID) {
        return Err(format!(
            "--id {} is reserved for cancels (use --cancel)",
            PushGoal::CANCEL_ID
        ));
    }
    if !(a.pos_tol.is_finite() && a.pos_tol > 0.0) {
        return Err(format!("--pos-tol = {} must be > 0 m", a.pos_tol));
    }
    if !(a.yaw_tol_deg.is_finite() && a.yaw_tol_deg > 0.0) {
        return Err(format!("--yaw-tol-deg = {} must be > 0°", a.yaw_tol_deg));
    }
    timeout_arg("--timeout", a.timeout)?;
    Ok(())
}

/// What the command waits for in the daemon's status.
fn acknowledged(a: &Args, id: u64, s: &ControllerStatus) -> Option<String> {
    if a.cancel {
        return (s.goal_id == 0).then(|| match s.cancelled_goal_id {
            0 => "no goal to cancel: the daemon has none".to_owned(),
            g => format!("goal {g} cancelled; the base comes to rest"),
        });
    }
    (s.goal_id == id).then(|| {
        let task = TaskState::from_code(s.task_state).map_or("unknown", |t| t.as_str());
        format!(
            "goal {id} taken: ({}, {}, {}) ± {} m / {}°; task {task}, distance {:.3} m",
            a.x.unwrap_or(f64::NAN),
            a.y.unwrap_or(f64::NAN),
            a.theta.unwrap_or(f64::NAN),
            a.pos_tol,
            a.yaw_tol_deg,
            s.distance_to_goal
        )
    })
}

/// The sample to (re-)publish, stamped `stamp_ns` on the daemon's clock.
fn request(a: &Args, id: u64, stamp_ns: u64) -> PushGoal {
    let seq = monotonic_ns();
    match (a.cancel, a.x, a.y, a.theta) {
        (false, Some(x), Some(y), Some(theta)) => PushGoal {
            stamp_ns,
            seq,
            id,
            pose: Pose2::new(x, y, theta),
            pos_tolerance: a.pos_tol,
            yaw_tolerance: a.yaw_tol_deg.to_radians(),
        },
        // clap demands X Y THETA unless --cancel
        _ => PushGoal::cancel(stamp_ns, seq),
    }
}

/// Runs `basepush goal`.
pub fn run(a: Args) -> Result<ExitCode> {
    if let Err(e) = check(&a) {
        eprintln!("basepush goal: {e}");
        return Ok(ExitCode::from(2));
    }
    let names = ServiceNames::new(a.prefix.clone());
    let link = GoalLink::open(&format!("basepush-goal-{}", std::process::id()), &names)?;
    let (goal_pub, status_sub) = (&link.goal, &link.status);

    let id = if a.cancel {
        PushGoal::CANCEL_ID
    } else {
        a.id.unwrap_or_else(monotonic_ns)
    };
    let start = Instant::now();
    let timeout = timeout_arg("--timeout", a.timeout).map_err(anyhow::Error::msg)?;
    let mut last_sent: Option<Instant> = None;
    // The goal is stamped on the daemon's clock, read from its newest status: the
    // monotonic clock in realtime, the simulator's time in lockstep, where a stamp of
    // ours would be rejected as from the future. So nothing is sent before a status.
    let mut daemon_now: Option<u64> = None;
    while start.elapsed() < timeout {
        while let Some(s) = status_sub
            .receive()
            .map_err(|e| anyhow::anyhow!("reading the status: {e:?}"))?
        {
            let s = *s.payload();
            daemon_now = Some(daemon_now.map_or(s.stamp_ns, |t| t.max(s.stamp_ns)));
            if let Some(line) = acknowledged(&a, id, &s) {
                println!("{line}");
                return Ok(ExitCode::SUCCESS);
            }
        }
        if let Some(stamp_ns) = daemon_now
            && last_sent.is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        {
            let goal = request(&a, id, stamp_ns);
            ipc::send(goal_pub, goal).map_err(|e| anyhow::anyhow!("sending the goal: {e:?}"))?;
            last_sent = Some(Instant::now());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let what = if a.cancel {
        "the cancel".to_owned()
    } else {
        format!("goal {id}")
    };
    eprintln!(
        "basepush goal: no basepushd under prefix {:?} took {what} within {} s \
         (is the daemon running?)",
        a.prefix, a.timeout
    );
    Ok(ExitCode::FAILURE)
}
