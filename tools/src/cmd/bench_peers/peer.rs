//! The peers behind one interface, for both orientations of the box, and their
//! adapter to the controller's [`PushSolver`] for the closed loop.
//!
//! A peer holds one solver instance per orientation (0: the box as given, 1: depth and
//! width swapped), each built on first use from that orientation's prediction model and
//! limits, so every request is solved on the problem of its own orientation.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use basepush_daemon::controller::ControllerConfig;
use basepush_daemon::mpc::ocp::{MpcConfig, OcpLimits};
use basepush_daemon::mpc::push_solver::PushSolver;
use basepush_daemon::mpc::{CommandSource, Mpc, MpcRequest, MpcResult};
use basepush_dynamics::prediction::{Input, PredictionModel, State};
use basepush_peer_open::{Instance, OpenPeer, OpenSettings};

use super::casadi::{PyPeer, spec};

/// The peers other than ours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// OpEn, PANOC + ALM (`peers/open`).
    Open,
    /// CasADi + IPOPT to convergence.
    Ipopt,
    /// CasADi `sqpmethod`, fixed SQP iterations.
    Sqp,
}

impl Kind {
    /// Parses a name of `--peers`.
    pub(super) fn parse(name: &str) -> Option<Self> {
        match name {
            "open" => Some(Self::Open),
            "ipopt" => Some(Self::Ipopt),
            "sqp" => Some(Self::Sqp),
            _ => None,
        }
    }

    /// The name on the command line.
    pub(super) fn key(self) -> &'static str {
        match self {
            Self::Open => "open",
            Self::Ipopt => "ipopt",
            Self::Sqp => "sqp",
        }
    }

    /// The label in the tables.
    pub(super) fn label(self) -> &'static str {
        match self {
            Self::Open => "OpEn PANOC+ALM",
            Self::Ipopt => "CasADi IPOPT (exact H)",
            Self::Sqp => "CasADi sqpmethod GN 2 it.",
        }
    }

    /// What a usable solve means for this peer (the status column).
    pub(super) fn usable_word(self) -> &'static str {
        match self {
            Self::Open => "converged",
            Self::Ipopt => "solver success",
            Self::Sqp => "usable (2 it. by design)",
        }
    }
}

/// How to start the CasADi peers.
#[derive(Debug, Clone)]
pub(super) struct PyEnv {
    /// The venv's python.
    pub(super) python: PathBuf,
    /// QP solver of the sqpmethod peer.
    pub(super) qpsol: String,
}

/// One peer solve.
#[derive(Debug, Clone)]
pub(super) struct PeerSolve {
    /// u_0 … u_{N−1}.
    pub(super) inputs: Vec<Input>,
    /// The solver call's time, ns (measured inside the peer).
    pub(super) solve_ns: u64,
    /// Converged (or, for sqpmethod, ran its fixed iterations) to a finite iterate.
    pub(super) usable: bool,
    /// The solver's iterations (OpEn: inner PANOC iterations).
    pub(super) iterations: u32,
    /// The solver's return status.
    pub(super) status: String,
}

/// What both orientations' instances are built from.
struct Problem {
    cfg: MpcConfig,
    models: [PredictionModel; 2],
    limits: [OcpLimits; 2],
}

impl Problem {
    fn new(cfg: &ControllerConfig) -> Result<Self> {
        let mpc = Mpc::new(cfg.mpc.clone(), cfg.body, cfg.robot).context("building our MPC")?;
        Ok(Self {
            cfg: cfg.mpc.clone(),
            models: [mpc.model(0).clone(), mpc.model(1).clone()],
            limits: [*mpc.limits(0), *mpc.limits(1)],
        })
    }
}

// a few kB, built once per peer and episode: not worth a box
#[allow(clippy::large_enum_variant)]
enum Instances {
    Open([Option<OpenPeer>; 2]),
    Py {
        env: PyEnv,
        /// Per orientation: the process, or `Err` once it could not be started (so a
        /// broken venv fails each solve at once instead of restarting Python).
        peers: [Option<std::result::Result<PyPeer, String>>; 2],
    },
}

/// A peer for both orientations of one controller configuration.
pub(super) struct Peer {
    kind: Kind,
    key: ControllerConfig,
    problem: Problem,
    instances: Instances,
}

impl Peer {
    /// The peer `kind` on the OCP of `cfg`; instances start on first use.
    pub(super) fn new(kind: Kind, cfg: &ControllerConfig, env: Option<&PyEnv>) -> Result<Self> {
        let instances = match kind {
            Kind::Open => Instances::Open([None, None]),
            Kind::Ipopt | Kind::Sqp => Instances::Py {
                env: env.context("the CasADi peers need their venv")?.clone(),
                peers: [None, None],
            },
        };
        Ok(Self {
            kind,
            key: cfg.clone(),
            problem: Problem::new(cfg)?,
            instances,
        })
    }

    /// Which peer.
    pub(super) fn kind(&self) -> Kind {
        self.kind
    }

    /// The prediction model of `orientation`.
    #[cfg(test)]
    pub(super) fn model(&self, orientation: usize) -> &PredictionModel {
        &self.problem.models[orientation.min(1)]
    }

    /// Forgets the warm starts (multipliers, previous solutions) of both orientations.
    pub(super) fn reset(&mut self) {
        match &mut self.instances {
            Instances::Open(p) => p.iter_mut().flatten().for_each(OpenPeer::reset),
            Instances::Py { peers, .. } => {
                peers.iter_mut().flatten().flatten().for_each(PyPeer::reset)
            }
        }
    }

    fn py(&mut self, o: usize) -> Result<&mut PyPeer> {
        let Instances::Py { env, peers } = &mut self.instances else {
            bail!("not a CasADi peer");
        };
        let slot = &mut peers[o];
        if slot.is_none() {
            let p = &self.problem;
            let solver = if self.kind == Kind::Ipopt {
                "ipopt"
            } else {
                "sqp"
            };
            let started = spec(&p.cfg, &p.models[o], solver, &env.qpsol).and_then(|sp| {
                PyPeer::start(
                    &env.python,
                    &sp,
                    self.kind.key(),
                    &p.cfg,
                    &p.models[o],
                    p.limits[o],
                )
            });
            *slot = Some(started.map_err(|e| format!("{e:#}")));
        }
        match slot {
            Some(Ok(p)) => Ok(p),
            Some(Err(e)) => bail!("{} (orientation {o}) could not start: {e}", self.kind.key()),
            None => bail!("unreachable: the slot was just filled"),
        }
    }

    fn open(&mut self, o: usize) -> Result<&mut OpenPeer> {
        let p = &self.problem;
        match &mut self.instances {
            Instances::Open(peers) => Ok(peers[o].get_or_insert_with(|| {
                OpenPeer::new(p.cfg.clone(), p.models[o].clone(), OpenSettings::default())
            })),
            Instances::Py { .. } => bail!("not the OpEn peer"),
        }
    }

    /// Starts the instance of `orientation` now (to time the NLP build apart); returns
    /// the build time the peer reports, s (0 for OpEn).
    pub(super) fn start(&mut self, orientation: usize) -> Result<f64> {
        let o = orientation.min(1);
        match self.kind {
            Kind::Open => {
                self.open(o)?;
                Ok(0.0)
            }
            Kind::Ipopt | Kind::Sqp => Ok(self.py(o)?.build_s),
        }
    }

    /// The peer's f(x, u) on `orientation`'s model.
    pub(super) fn step(&mut self, orientation: usize, x: &State, u: &Input) -> Result<State> {
        let o = orientation.min(1);
        match self.kind {
            Kind::Open => Ok(self.open(o)?.model().step(x, u)),
            Kind::Ipopt | Kind::Sqp => self.py(o)?.step(x, u),
        }
    }

    /// Solves `req` on its orientation's problem from `warm` (N inputs); with
    /// `own_shift` a CasADi peer starts from its own previous primal and dual solution
    /// shifted instead (OpEn keeps its multipliers either way; its primal is `warm`).
    pub(super) fn solve(
        &mut self,
        req: &MpcRequest,
        warm: &[Input],
        own_shift: bool,
    ) -> Result<PeerSolve> {
        let o = req.orientation.min(1);
        match self.kind {
            Kind::Open => {
                let p = &self.problem;
                let inst = Instance::new(&p.cfg, &p.models[o], p.limits[o], req, warm);
                let r = self.open(o)?.solve(&inst, warm)?;
                Ok(PeerSolve {
                    inputs: r.inputs,
                    solve_ns: r.solve_ns,
                    usable: r.converged,
                    iterations: r.inner_iterations.min(u32::MAX as usize) as u32,
                    status: if r.converged {
                        "converged".into()
                    } else {
                        "not converged".into()
                    },
                })
            }
            Kind::Ipopt | Kind::Sqp => {
                let p = self.py(o)?;
                let r = p.solve(req, warm, own_shift);
                if r.is_err() && p.exited() {
                    // restart it on the next solve
                    if let Instances::Py { peers, .. } = &mut self.instances {
                        peers[o] = None;
                    }
                }
                r
            }
        }
    }
}

/// The peer's previous solution shifted by one period (last input repeated).
pub(super) fn shift(plan: &[Input]) -> Vec<Input> {
    let mut p = plan[1..].to_vec();
    p.push(plan[plan.len() - 1]);
    p
}

/// Counts of one peer's closed-loop solves, over all episodes and threads.
#[derive(Debug, Default)]
pub(super) struct ClosedLoopCounts {
    /// Solves asked for.
    pub(super) solves: AtomicU64,
    /// Solves that were not usable (not converged): fallback command.
    pub(super) unusable: AtomicU64,
    /// Solves that failed (an error from the solver or its process): fallback command.
    pub(super) errors: AtomicU64,
}

/// A peer as the controller's push solver: the peer's own shifted solution is its warm
/// start; a solve that errors or is not usable gives the fallback command — zero
/// acceleration with [`CommandSource::ShiftedPlan`] (the controller then reports
/// `mpc_ok = false` and the episode counts a fallback) — and is counted. The time
/// reported is the peer's solver time.
///
/// This adapter allocates and, for the CasADi peers, blocks on a pipe in every solve:
/// it serves the benchmark's in-process closed loop, never the daemon.
pub(super) struct PeerPush {
    peer: Option<Peer>,
    home: Sender<Peer>,
    plan: Option<Vec<Input>>,
    orientation: usize,
    horizon: usize,
    counts: Arc<ClosedLoopCounts>,
}

impl PeerPush {
    fn fallback(&self, started: Instant, solve_ns: u64) -> MpcResult {
        MpcResult {
            input: Input::zeros(),
            source: CommandSource::ShiftedPlan,
            // non-zero: the controller reports 0 as "no solve ran"
            solve_ns: solve_ns.max(started.elapsed().as_nanos() as u64).max(1),
            cost: f64::NAN,
            ..MpcResult::default()
        }
    }
}

impl PushSolver for PeerPush {
    fn reset(&mut self) {
        self.plan = None;
        if let Some(p) = &mut self.peer {
            p.reset();
        }
    }

    fn solve(&mut self, req: &MpcRequest) -> MpcResult {
        let started = Instant::now();
        self.counts.solves.fetch_add(1, Ordering::Relaxed);
        if req.orientation != self.orientation {
            // another face: the previous solution is of another problem
            self.orientation = req.orientation;
            self.reset();
        }
        let Some(peer) = &mut self.peer else {
            self.counts.errors.fetch_add(1, Ordering::Relaxed);
            return self.fallback(started, 0);
        };
        let own = self.plan.is_some();
        let warm = match &self.plan {
            Some(p) => shift(p),
            None => vec![Input::zeros(); self.horizon],
        };
        match peer.solve(req, &warm, own) {
            Ok(s) => {
                let finite = s.inputs.len() == self.horizon
                    && s.inputs.iter().all(|u| u.iter().all(|v| v.is_finite()));
                if !finite {
                    self.plan = None;
                    self.counts.errors.fetch_add(1, Ordering::Relaxed);
                    return self.fallback(started, s.solve_ns);
                }
                let input = s.inputs[0];
                self.plan = Some(s.inputs);
                if !s.usable {
                    self.counts.unusable.fetch_add(1, Ordering::Relaxed);
                    return self.fallback(started, s.solve_ns);
                }
                MpcResult {
                    input,
                    source: CommandSource::Solved,
                    sqp_accepted: 1,
                    qp_iterations: s.iterations,
                    solve_ns: s.solve_ns.max(1),
                    ..MpcResult::default()
                }
            }
            Err(e) => {
                if self.counts.errors.fetch_add(1, Ordering::Relaxed) == 0 {
                    eprintln!(
                        "bench peers: {} solve failed (first error; later ones are only counted): {e:#}",
                        peer.kind().key()
                    );
                }
                self.plan = None;
                self.fallback(started, 0)
            }
        }
    }
}

impl Drop for PeerPush {
    fn drop(&mut self) {
        // back to the thread's pool: the next episode reuses the started processes
        if let Some(p) = self.peer.take() {
            let _ = self.home.send(p);
        }
    }
}

/// One worker thread's peers: handed to each episode's controller inside a
/// [`PeerPush`] and returned to the pool when that controller is dropped, so that a
/// thread starts each CasADi process once per orientation, not once per episode.
pub(super) struct Pool {
    kind: Kind,
    env: Option<PyEnv>,
    counts: Arc<ClosedLoopCounts>,
    tx: Sender<Peer>,
    rx: Receiver<Peer>,
}

impl Pool {
    /// An empty pool of `kind` peers whose adapters count into `counts`.
    pub(super) fn new(kind: Kind, env: Option<PyEnv>, counts: Arc<ClosedLoopCounts>) -> Self {
        let (tx, rx) = std::sync::mpsc::channel();
        Self {
            kind,
            env,
            counts,
            tx,
            rx,
        }
    }

    /// The push solver of one episode whose controller is configured by `cfg`.
    pub(super) fn solver(&self, cfg: &ControllerConfig) -> Result<Box<dyn PushSolver>> {
        let peer = match self.rx.try_recv() {
            Ok(p) if p.key == *cfg => p,
            // none yet, or one for another box: its processes end when it drops
            _ => Peer::new(self.kind, cfg, self.env.as_ref())?,
        };
        Ok(Box::new(PeerPush {
            peer: Some(peer),
            home: self.tx.clone(),
            plan: None,
            orientation: 0,
            horizon: cfg.mpc.horizon,
            counts: self.counts.clone(),
        }))
    }
}
