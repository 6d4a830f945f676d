//! The CasADi peers (`peers/casadi_peer.py`) behind their line protocol, the spec they
//! build their NLP from, and the venv they run in. One process serves one orientation
//! of the box (the spec holds the pushed face's geometry).

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use anyhow::{Context, Result, bail};
use basepush_daemon::mpc::MpcRequest;
use basepush_daemon::mpc::ocp::{MpcConfig, OcpLimits};
use basepush_dynamics::FrictionLaw;
use basepush_dynamics::friction::FrictionPoints;
use basepush_dynamics::prediction::{Input, PredictionModel, Scheme, State};
use basepush_peer_open::Instance;
use serde_json::{Value, json};

use super::peer::PeerSolve;
use super::peers_dir;

/// A CasADi peer in a Python subprocess speaking the line protocol of
/// `peers/casadi_peer.py`.
pub(super) struct PyPeer {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    name: &'static str,
    cfg: MpcConfig,
    model: PredictionModel,
    limits: OcpLimits,
    n: usize,
    /// Seconds the peer took to build its NLP.
    pub(super) build_s: f64,
    plan_valid: bool,
}

impl PyPeer {
    /// Starts `peers/casadi_peer.py` with `spec` (see [`spec`]) for the OCP of `cfg` on
    /// `model` (one orientation) with `limits`.
    pub(super) fn start(
        python: &Path,
        spec: &Value,
        name: &'static str,
        cfg: &MpcConfig,
        model: &PredictionModel,
        limits: OcpLimits,
    ) -> Result<Self> {
        let script = peers_dir().join("casadi_peer.py");
        let mut child = Command::new(python)
            .arg(&script)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {} {}", python.display(), script.display()))?;
        let stdin = child.stdin.take().context("peer stdin")?;
        let stdout = BufReader::new(child.stdout.take().context("peer stdout")?);
        let mut p = Self {
            child,
            stdin,
            stdout,
            name,
            cfg: cfg.clone(),
            model: model.clone(),
            limits,
            n: cfg.horizon,
            build_s: 0.0,
            plan_valid: false,
        };
        let ready = p.call(spec)?;
        if ready.get("ready") != Some(&Value::Bool(true)) {
            bail!("{name}: peer did not start: {ready}");
        }
        p.build_s = ready["build_s"].as_f64().unwrap_or(f64::NAN);
        Ok(p)
    }

    fn call(&mut self, v: &Value) -> Result<Value> {
        writeln!(self.stdin, "{v}").with_context(|| format!("{}: writing", self.name))?;
        self.stdin.flush()?;
        let mut line = String::new();
        let n = self
            .stdout
            .read_line(&mut line)
            .with_context(|| format!("{}: reading", self.name))?;
        if n == 0 {
            bail!("{}: the peer exited (see its stderr above)", self.name);
        }
        let v: Value = serde_json::from_str(&line)
            .with_context(|| format!("{}: bad reply {line:?}", self.name))?;
        if let Some(e) = v.get("error") {
            bail!("{}: {e}", self.name);
        }
        Ok(v)
    }

    /// Whether the process has exited (a crash, or the pipe closed).
    pub(super) fn exited(&mut self) -> bool {
        !matches!(self.child.try_wait(), Ok(None))
    }

    /// Forgets the previous solution: the next solve starts from its `warm`.
    pub(super) fn reset(&mut self) {
        self.plan_valid = false;
    }

    /// The peer's f(x, u) (for the model check).
    pub(super) fn step(&mut self, x: &State, u: &Input) -> Result<State> {
        let r = self.call(&json!({"op": "step", "x": x.as_slice(), "u": u.as_slice()}))?;
        let v = floats(&r["x"], 11).with_context(|| format!("{}: step reply", self.name))?;
        Ok(State::from_column_slice(&v))
    }

    /// Solves from `warm` or, with `shift`, from the peer's own previous solution
    /// (primal and dual) shifted; `warm`'s rollout fixes v_min,k either way, as in
    /// `Instance::new`.
    pub(super) fn solve(
        &mut self,
        req: &MpcRequest,
        warm: &[Input],
        shift: bool,
    ) -> Result<PeerSolve> {
        let (x0, u_prev) = (&req.x0, &req.u_prev);
        let inst = Instance::new(&self.cfg, &self.model, self.limits, req, warm);
        let mut xs = vec![*x0];
        for u in warm {
            let x = self.model.step(&xs[xs.len() - 1], u);
            xs.push(x);
        }
        let l = &self.limits;
        let req = json!({
            "op": "solve",
            "x0": x0.as_slice(),
            "refs": inst.refs.nodes[1..].iter().map(|t| [t.x, t.y, t.theta]).collect::<Vec<_>>(),
            "u_prev": u_prev.as_slice(),
            "yc_ref": inst.refs.yc,
            "v_min": inst.v_min,
            "limits": [l.a_max, l.alpha_max, l.omega_max, l.wheel_speed, l.half_track, l.yc_max],
            "warm_u": warm.iter().map(|u| vec![u[0], u[1]]).collect::<Vec<_>>(),
            "warm_x": xs.iter().map(|x| x.as_slice().to_vec()).collect::<Vec<_>>(),
            "shift": shift && self.plan_valid,
        });
        let r = self.call(&req)?;
        self.plan_valid = true;
        let mut us = Vec::with_capacity(self.n);
        for u in r["u"].as_array().context("reply without u")? {
            let v = floats(u, 2)?;
            us.push(Input::new(v[0], v[1]));
        }
        let t = r["solve_us"].as_f64().context("reply without solve_us")?;
        Ok(PeerSolve {
            inputs: us,
            solve_ns: (t * 1e3) as u64,
            usable: r["usable"].as_bool().unwrap_or(false),
            iterations: r["iters"].as_u64().unwrap_or(0).min(u64::from(u32::MAX)) as u32,
            status: r["status"].as_str().unwrap_or("").to_string(),
        })
    }
}

impl Drop for PyPeer {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin, "{}", json!({"op": "quit"}));
        let _ = self.stdin.flush();
        let _ = self.child.wait();
    }
}

pub(super) fn floats(v: &Value, n: usize) -> Result<Vec<f64>> {
    let a = v.as_array().context("expected an array")?;
    if a.len() != n {
        bail!("expected {n} numbers, got {}", a.len());
    }
    a.iter()
        .map(|x| x.as_f64().context("expected a number"))
        .collect()
}

/// The problem spec the Python peers build their NLP from: the OCP of `c` on `model`
/// (one orientation's prediction model), solved by `solver` (`ipopt` or `sqp`, the
/// latter with QP solver `qpsol`).
pub(super) fn spec(
    c: &MpcConfig,
    model: &PredictionModel,
    solver: &str,
    qpsol: &str,
) -> Result<Value> {
    let m = model.config();
    let points = FrictionPoints::new(&m.footprint, &m.body, &m.friction);
    let face = m.footprint.push_face();
    let scheme = match m.scheme {
        Scheme::ImplicitEuler => "implicit_euler",
        Scheme::Sdirk2 => "sdirk2",
        Scheme::Rk4 => bail!("the CasADi peers replicate the implicit schemes only, not RK4"),
    };
    let law = match m.friction.law {
        FrictionLaw::Isotropic => "isotropic",
        FrictionLaw::Componentwise => "componentwise",
    };
    Ok(json!({
        "solver": solver,
        "qpsol": qpsol,
        "horizon": c.horizon,
        "sqp_iterations": c.sqp_iterations,
        "model": {
            "mass": [m.body.mass, m.body.mass, m.body.inertia],
            "points": points.points(),
            "loads": points.loads(),
            "mu": m.body.mu,
            "half_k": 0.5 * m.friction.k,
            "law": law,
            "normal": m.footprint.normal(face),
            "offset": m.footprint.offset(face),
            "radius": m.robot_radius,
            "baumgarte_alpha": m.baumgarte.alpha,
            "baumgarte_beta": m.baumgarte.beta,
            "dt": m.dt,
            "substeps": m.substeps,
            "scheme": scheme,
        },
        "weights": {
            "w_pos": c.w_pos, "w_lag": c.w_lag, "w_yaw": c.w_yaw, "w_pos_terminal": c.w_pos_terminal,
            "w_yaw_terminal": c.w_yaw_terminal, "w_twist_terminal": c.w_twist_terminal,
            "w_yc": c.w_yc, "w_phi": c.w_phi, "w_v": c.w_v, "w_omega": c.w_omega,
            "w_a": c.w_a, "w_alpha": c.w_alpha, "w_da": c.w_da, "w_dalpha": c.w_dalpha,
            "rho_l1": c.rho_l1, "rho_l2": c.rho_l2, "phi_max": c.phi_max,
            "v_push_max": c.v_push_max, "lambda_min": c.lambda_min,
        },
    }))
}

/// The python of `venv` (default `peers/.venv`), creating the venv with `python -m
/// venv` and pip if it is missing.
pub(super) fn venv_python(venv: Option<&Path>, python: &str) -> Result<PathBuf> {
    let venv = venv.map_or_else(|| peers_dir().join(".venv"), Path::to_path_buf);
    let py = venv.join("bin/python");
    let ok = Command::new(&py)
        .args(["-c", "import casadi; assert casadi.__version__ == '3.8.2'"])
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if ok {
        return Ok(py);
    }
    eprintln!(
        "creating the CasADi venv at {} (pip install)",
        venv.display()
    );
    let st = Command::new(python)
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .with_context(|| format!("running {python} -m venv"))?;
    if !st.success() {
        bail!("{python} -m venv {} failed", venv.display());
    }
    let st = Command::new(venv.join("bin/pip"))
        .args(["install", "-q", "-r"])
        .arg(peers_dir().join("requirements.txt"))
        .status()
        .context("running pip install")?;
    if !st.success() {
        bail!("pip install -r peers/requirements.txt failed");
    }
    Ok(py)
}
