#!/usr/bin/env python3
"""CasADi peers of the basepush MPC (IPOPT to convergence; sqpmethod at 2 GN iterations).

A line protocol over stdin/stdout, one JSON object per line:

* first line: the problem spec written by ``basepush bench peers`` (model constants,
  OCP weights, horizon, which solver); the peer builds its NLP once and answers
  ``{"ready": true, "build_s": ...}``;
* ``{"op": "step", "x": [11], "u": [2]}`` -> ``{"x": [11]}``: the peer's discrete model
  f(x, u) (rootfinder on the implicit stages), for the model check;
* ``{"op": "solve", "x0", "refs": [[x, y, th]]*N (the pose references of nodes 1..N), "yc_ref" (the contact reference), "u_prev", "v_min": [N], "limits": [6],
  "warm_u": [[a, al]]*N, "warm_x": [[11]]*(N+1), "shift": bool}`` ->
  ``{"u": [[a, al]]*N, "solve_us": t, "status": str, "success": bool, "usable": bool,
  "iters": n}``; ``shift`` asks the peer to warm start from its own previous solution
  (primal and dual) shifted by one node instead of ``warm_u``/``warm_x``. ``solve_us``
  is measured inside the peer around the solver call only. ``usable``: IPOPT
  converged, or sqpmethod ran its fixed iterations (it then reports
  Maximum_Iterations_Exceeded by design) to a finite iterate; the closed loop of
  ``basepush bench peers`` falls back on anything else;
* a request the peer cannot answer (an exception in CasADi) gets ``{"error": str}``
  and the peer keeps serving.

The model replicates ``basepush_dynamics::prediction`` (robot flow with 3-point
Gauss-Legendre quadrature, box by implicit Euler or SDIRK2 on the stage twists, face
contact with Baumgarte terms, corners/any friction points with the isotropic law and
the same tanh(hs)/s series near zero). The implicit stage twists are NLP variables
with their residuals as equality constraints (the expert multiple-shooting setup: no
nested Newton solve inside the NLP).
"""

import json
import math
import sys
import time

import casadi as ca

GL3 = [(0.11270166537925831, 5.0 / 18.0), (0.5, 8.0 / 18.0), (0.8872983346207417, 5.0 / 18.0)]
GAMMA = 1.0 - 1.0 / math.sqrt(2.0)
NX, NU = 11, 2


class Model:
    """The prediction model on CasADi SX (or MX) scalars."""

    def __init__(self, m):
        self.mass = m["mass"]  # [m, m, I]
        self.points = m["points"]  # friction points in the box frame
        self.loads = m["loads"]
        self.mu = m["mu"]
        self.half_k = m["half_k"]
        self.law = m["law"]  # "isotropic" | "componentwise"
        self.normal = m["normal"]
        self.offset = m["offset"]
        self.radius = m["radius"]
        self.b_alpha = m["baumgarte_alpha"]
        self.b_beta = m["baumgarte_beta"]
        self.dt = m["dt"]
        self.substeps = m["substeps"]
        self.scheme = m["scheme"]  # "implicit_euler" | "sdirk2"
        self.h = self.dt / self.substeps
        self.stages = 2 if self.scheme == "sdirk2" else 1

    @staticmethod
    def tanh_over_s(s2, h):
        x2 = s2 * (h * h)
        series = (1 - x2 * (1.0 / 3.0) + x2 * x2 * (2.0 / 15.0) - x2 * x2 * x2 * (17.0 / 315.0)) * h
        s = ca.sqrt(ca.fmax(s2, 1e-30))
        return ca.if_else(x2 < 1e-4, series, ca.tanh(s * h) / s)

    def wrench(self, th, tw):
        s, c = ca.sin(th), ca.cos(th)
        fx = fy = tau = 0
        for p, load in zip(self.points, self.loads):
            rx = c * p[0] - s * p[1]
            ry = s * p[0] + c * p[1]
            vx = tw[0] - tw[2] * ry
            vy = tw[1] + tw[2] * rx
            scale = -self.mu * load
            if self.law == "componentwise":
                px, py = ca.tanh(vx * self.half_k), ca.tanh(vy * self.half_k)
            else:
                g = self.tanh_over_s(vx * vx + vy * vy, self.half_k)
                px, py = g * vx, g * vy
            gx, gy = scale * px, scale * py
            fx, fy, tau = fx + gx, fy + gy, tau + rx * gy - ry * gx
        return [fx, fy, tau]

    @staticmethod
    def unicycle(x, y, th, v, om, a):
        s, c = ca.sin(th), ca.cos(th)
        vw = v * om
        return ([x, y], [v * c, v * s], [a * c - vw * s, a * s + vw * c])

    def box_accel(self, robot, q, qd):
        pos, vel, acc = robot
        w = self.wrench(q[2], qd)
        s, c = ca.sin(q[2]), ca.cos(q[2])
        no = self.normal
        n = [c * no[0] - s * no[1], s * no[0] + c * no[1]]
        n_perp = [-n[1], n[0]]
        delta = [pos[0] - q[0], pos[1] - q[1]]
        delta_dot = [vel[0] - qd[0], vel[1] - qd[1]]
        jac = [n[0], n[1], delta[0] * n[1] - delta[1] * n[0]]
        dot = lambda a, b: a[0] * b[0] + a[1] * b[1]
        depth = (self.offset + self.radius) - dot(n, delta)
        rate = jac[0] * qd[0] + jac[1] * qd[1] + jac[2] * qd[2] - dot(n, vel)
        om = qd[2]
        gamma = om * om * dot(n, delta) - om * dot(n_perp, delta_dot) * 2.0 - dot(n, acc)
        m = self.mass
        cm = [jac[i] / m[i] for i in range(3)]
        schur = cm[0] * jac[0] + cm[1] * jac[1] + cm[2] * jac[2]
        g = gamma + rate * (2.0 * self.b_alpha) + depth * (self.b_beta * self.b_beta)
        lam = (cm[0] * w[0] + cm[1] * w[1] + cm[2] * w[2] + g) / schur
        qdd = [(w[i] - jac[i] * lam) / m[i] for i in range(3)]
        return qdd, lam

    def derivative_lambda(self, x, u):
        robot = self.unicycle(x[0], x[1], x[2], x[3], x[4], u[0])
        _, lam = self.box_accel(robot, [x[5], x[6], x[7]], [x[8], x[9], x[10]])
        return lam

    @staticmethod
    def robot_flow(r, u, h):
        x, y = r[0], r[1]
        for node, weight in GL3:
            t = node * h
            th = r[2] + r[4] * t + u[1] * (0.5 * t * t)
            v = (r[3] + u[0] * t) * (weight * h)
            x = x + v * ca.cos(th)
            y = y + v * ca.sin(th)
        return [x, y, r[2] + r[4] * h + u[1] * (0.5 * h * h), r[3] + u[0] * h, r[4] + u[1] * h]

    def stage_residual(self, y, u, tau, eta, w):
        """G(W) = W - c_w - eta A(c_q + eta W, W, robot(tau)); returns (G, robot end)."""
        robot = self.robot_flow([y[i] for i in range(5)], u, tau)
        motion = self.unicycle(robot[0], robot[1], robot[2], robot[3], robot[4], u[0])
        q = [w[i] * eta + y[5 + i] for i in range(3)]
        acc, _ = self.box_accel(motion, q, [w[0], w[1], w[2]])
        return [w[i] - acc[i] * eta - y[8 + i] for i in range(3)], robot

    def substep(self, x, u, ws):
        """The sub-step given the stage twists ws (list of 3-vectors): (x+, residuals)."""
        h = self.h
        if self.scheme == "sdirk2":
            g1, _ = self.stage_residual(x, u, GAMMA * h, GAMMA * h, ws[0])
            y2 = list(x)
            for i in range(3):
                y2[5 + i] = x[5 + i] + (1.0 - GAMMA) * h * ws[0][i]
                y2[8 + i] = x[8 + i] + (1.0 - GAMMA) / GAMMA * (ws[0][i] - x[8 + i])
            g2, robot = self.stage_residual(y2, u, h, GAMMA * h, ws[1])
            base, eta, w, res = y2, GAMMA * h, ws[1], g1 + g2
        else:
            res, robot = self.stage_residual(x, u, h, h, ws[0])
            base, eta, w = x, h, ws[0]
        xn = robot + [base[5 + i] + eta * w[i] for i in range(3)] + [w[0], w[1], w[2]]
        return xn, res

    def step_function(self):
        """f(x, u) evaluated numerically: CasADi's Newton rootfinder on each implicit
        stage in turn (for the model check against the Rust model)."""
        xs_ = ca.SX.sym("x", NX)
        us_ = ca.SX.sym("u", NU)
        xl, ul = [xs_[i] for i in range(NX)], [us_[0], us_[1]]
        finders = []
        for st in range(self.stages):
            w = ca.SX.sym("w", 3)
            prev = ca.SX.sym("prev", 3 * st)
            pl = [[prev[3 * i], prev[3 * i + 1], prev[3 * i + 2]] for i in range(st)]
            wl = [w[0], w[1], w[2]]
            cand = pl + [wl] * (self.stages - st)
            _, res = self.substep(xl, ul, cand)
            g = ca.Function("g%d" % st, [w, xs_, us_, prev], [ca.vertcat(*res[3 * st:3 * st + 3])])
            finders.append(ca.rootfinder("rf%d" % st, "newton", g,
                                         {"abstol": 1e-15, "abstolStep": 1e-15,
                                          "max_iter": 200, "error_on_fail": False}))
        wall = ca.SX.sym("wall", 3 * self.stages)
        wl = [[wall[3 * i], wall[3 * i + 1], wall[3 * i + 2]] for i in range(self.stages)]
        xn, _ = self.substep(xl, ul, wl)
        advance = ca.Function("advance", [xs_, us_, wall], [ca.vertcat(*xn)])

        def step(x, u):
            x = ca.DM(x)
            u = ca.DM(u)
            for _ in range(self.substeps):
                ws = []
                guess = x[8:11]
                for st in range(self.stages):
                    prev = ca.vertcat(*ws) if ws else ca.DM(0, 1)
                    w = finders[st](guess, x, u, prev)
                    ws.append(w)
                    guess = w
                x = advance(x, u, ca.vertcat(*ws))
            return x

        return step


def build_nlp(spec, model):
    n = spec["horizon"]
    w8 = spec["weights"]
    nl = model.substeps + 1
    ns = model.substeps * model.stages
    X = ca.SX.sym("X", NX, n)  # x_1..x_N
    U = ca.SX.sym("U", NU, n)
    W = ca.SX.sym("W", 3 * ns, n)
    S = ca.SX.sym("S", n)
    x0 = ca.SX.sym("x0", NX)
    tgt = ca.SX.sym("tgt", 3, n)  # the pose reference of nodes 1..N
    up = ca.SX.sym("up", NU)
    vmin = ca.SX.sym("vmin", n)
    ycref = ca.SX.sym("ycref", 1)  # the contact reference of the w_yc term
    lim = ca.SX.sym("lim", 6)  # a_max, alpha_max, omega_max, wheel_speed, half_track, yc_max
    P = ca.vertcat(x0, ca.vec(tgt), up, vmin, lim, ycref)
    eqs, ineqs, res = [], [], []
    prev_x = [x0[i] for i in range(NX)]
    prev_u = [up[0], up[1]]
    for k in range(n):
        uk = [U[0, k], U[1, k]]
        xs = prev_x
        lams = [model.derivative_lambda(xs, uk)]
        for j in range(model.substeps):
            ws = []
            for st in range(model.stages):
                o = 3 * (j * model.stages + st)
                ws.append([W[o, k], W[o + 1, k], W[o + 2, k]])
            xs, r = model.substep(xs, uk, ws)
            eqs += r
            lams.append(model.derivative_lambda(xs, uk))
        xk = [X[i, k] for i in range(NX)]
        eqs += [xk[i] - xs[i] for i in range(NX)]
        # cost residuals (Gauss-Newton: J = 1/2 |r|^2 + rho_l1 sum s)
        term = k == n - 1
        # position error along (lag) and across (contour) the reference's heading
        wt = w8["w_pos_terminal"] if term else 0.0
        wl, wc = w8["w_lag"] + wt, w8["w_pos"] + wt
        wy = w8["w_yaw"] + (w8["w_yaw_terminal"] if term else 0.0)
        sr, cr = ca.sin(tgt[2, k]), ca.cos(tgt[2, k])
        ex, ey = xk[5] - tgt[0, k], xk[6] - tgt[1, k]
        sth, cth = ca.sin(xk[7]), ca.cos(xk[7])
        yc = -sth * (xk[0] - xk[5]) + cth * (xk[1] - xk[6])
        phi = xk[2] - xk[7]
        res += [math.sqrt(wl) * (cr * ex + sr * ey), math.sqrt(wc) * (-sr * ex + cr * ey),
                math.sqrt(wy) * (xk[7] - tgt[2, k]), math.sqrt(w8["w_yc"]) * (yc - ycref),
                math.sqrt(w8["w_phi"]) * phi, math.sqrt(w8["w_v"]) * xk[3],
                math.sqrt(w8["w_omega"]) * xk[4]]
        if term:
            res += [math.sqrt(w8["w_twist_terminal"]) * xk[i] for i in (8, 9, 10)]
        res += [math.sqrt(w8["w_a"]) * uk[0], math.sqrt(w8["w_alpha"]) * uk[1],
                math.sqrt(w8["w_da"]) * (uk[0] - prev_u[0]),
                math.sqrt(w8["w_dalpha"]) * (uk[1] - prev_u[1]),
                math.sqrt(w8["rho_l2"]) * S[k]]
        v, om, s, hb = xk[3], xk[4], S[k], lim[4]
        ws_ = lim[3]
        ineqs += [vmin[k] - v - s, phi - w8["phi_max"] - s, -phi - w8["phi_max"] - s,
                  om - lim[2] - s, -om - lim[2] - s,
                  v + hb * om - ws_ - s, -v - hb * om - ws_ - s,
                  v - hb * om - ws_ - s, -v + hb * om - ws_ - s,
                  yc - lim[5] - s, -yc - lim[5] - s, v - w8["v_push_max"] - s]
        ineqs += [w8["lambda_min"] - lam - s for lam in lams[:nl]]
        prev_x, prev_u = xk, uk
    r = ca.vertcat(*res)
    f = 0.5 * ca.dot(r, r) + w8["rho_l1"] * ca.sum1(S)
    z = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(W), S)
    g = ca.vertcat(*(eqs + ineqs))
    ne, ni = len(eqs), len(ineqs)
    return dict(z=z, P=P, f=f, g=g, r=r, ne=ne, ni=ni, X=X, U=U, W=W, S=S, n=n, ns=ns)


class Peer:
    def __init__(self, spec):
        self.spec = spec
        self.model = Model(spec["model"])
        self.n = spec["horizon"]
        t0 = time.perf_counter()
        self.step = self.model.step_function()
        nlp = build_nlp(spec, self.model)
        self.nlp = nlp
        z, P = nlp["z"], nlp["P"]
        prob = {"x": z, "p": P, "f": nlp["f"], "g": nlp["g"]}
        solver = spec["solver"]
        self.lbg = [0.0] * nlp["ne"] + [-ca.inf] * nlp["ni"]
        self.ubg = [0.0] * (nlp["ne"] + nlp["ni"])
        if solver == "ipopt":
            opts = {
                "expand": True,
                "print_time": False,
                "ipopt": {
                    "print_level": 0,
                    "sb": "yes",
                    "tol": 1e-8,
                    "max_iter": 500,
                    "linear_solver": "mumps",
                    "hessian_approximation": spec.get("ipopt_hessian", "exact"),
                    "warm_start_init_point": "yes",
                    "warm_start_bound_push": 1e-6,
                    "warm_start_mult_bound_push": 1e-6,
                    "mu_init": 1e-3,
                },
            }
            if spec.get("jit"):
                opts.update({"jit": True, "compiler": "shell",
                             "jit_options": {"flags": ["-O1"], "verbose": False}})
            self.solver = ca.nlpsol("ipopt_peer", "ipopt", prob, opts)
        else:
            # Gauss-Newton Hessian of the Lagrangian: lam_f * J_r' J_r (constraint
            # curvature dropped), given to sqpmethod as its hess_lag.
            lam_f = ca.SX.sym("lam_f")
            lam_g = ca.SX.sym("lam_g", nlp["g"].shape[0])
            jr = ca.jacobian(nlp["r"], z)
            hgn = lam_f * ca.mtimes(jr.T, jr)  # sqpmethod wants the full symmetric matrix
            hess = ca.Function("nlp_hess_l", [z, P, lam_f, lam_g], [hgn],
                               ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
            qp = spec.get("qpsol", "qrqp")
            qpo = {"print_iter": False, "print_header": False, "print_info": False,
                   "error_on_fail": False} if qp == "qrqp" else {
                "error_on_fail": False, "osqp": {"verbose": False, "eps_abs": 1e-6,
                                                  "eps_rel": 1e-6, "polish": True}}
            opts = {
                "expand": True,
                "print_time": False,
                "print_header": False,
                "print_iteration": False,
                "print_status": False,
                "hess_lag": hess,
                "max_iter": spec.get("sqp_iterations", 2),
                "min_iter": spec.get("sqp_iterations", 2),
                "max_iter_ls": 0,
                "qpsol": qp,
                "qpsol_options": qpo,
                "error_on_fail": False,
            }
            self.solver = ca.nlpsol("sqp_peer", "sqpmethod", prob, opts)
        self.build_s = time.perf_counter() - t0
        self.prev = None

    def layout(self, zsol):
        n, ns = self.n, self.nlp["ns"]
        o = 0
        X = ca.reshape(zsol[o:o + NX * n], NX, n); o += NX * n
        U = ca.reshape(zsol[o:o + NU * n], NU, n); o += NU * n
        W = ca.reshape(zsol[o:o + 3 * ns * n], 3 * ns, n); o += 3 * ns * n
        S = zsol[o:o + n]
        return X, U, W, S

    def pack(self, X, U, W, S):
        return ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(W), S)

    def initial_guess(self, req):
        n, ns = self.n, self.nlp["ns"]
        if req.get("shift") and self.prev is not None:
            z, lam_x, lam_g = self.prev
            X, U, W, S = self.layout(z)
            sh = lambda M: ca.horzcat(M[:, 1:], M[:, -1:])
            z0 = self.pack(sh(X), sh(U), sh(W), ca.vertcat(S[1:], S[-1:]))
            # multipliers: shift the per-node blocks of g and of the variables alike
            ne_k = self.nlp["ne"] // n
            ni_k = self.nlp["ni"] // n
            lg = lam_g
            ge = ca.reshape(lg[:self.nlp["ne"]], ne_k, n)
            gi = ca.reshape(lg[self.nlp["ne"]:], ni_k, n)
            lg0 = ca.vertcat(ca.vec(sh(ge)), ca.vec(sh(gi)))
            LX, LU, LW, LS = self.layout(lam_x)
            lx0 = self.pack(sh(LX), sh(LU), sh(LW), ca.vertcat(LS[1:], LS[-1:]))
            return z0, lx0, lg0
        xs = req["warm_x"]
        X = ca.DM(xs[1:]).T
        U = ca.DM(req["warm_u"]).T
        # stage twists: the end-of-step twist is the implicit Euler root and a close
        # guess of each SDIRK2 stage
        W = ca.DM.zeros(3 * ns, n)
        for k in range(n):
            for st in range(ns):
                for i in range(3):
                    W[3 * st + i, k] = xs[k + 1][8 + i]
        S = ca.DM.zeros(n)
        return self.pack(X, U, W, S), None, None

    def solve(self, req):
        lim = req["limits"]
        p = ca.vertcat(ca.DM(req["x0"]), ca.vec(ca.DM(req["refs"]).T), ca.DM(req["u_prev"]),
                       ca.DM(req["v_min"]), ca.DM(lim), ca.DM(req["yc_ref"]))
        z0, lx0, lg0 = self.initial_guess(req)
        n, ns = self.n, self.nlp["ns"]
        inf = ca.inf
        lbx = ([-inf] * (NX * n) + [-lim[0], -lim[1]] * n + [-inf] * (3 * ns * n) + [0.0] * n)
        ubx = ([inf] * (NX * n) + [lim[0], lim[1]] * n + [inf] * (3 * ns * n) + [inf] * n)
        args = dict(x0=z0, p=p, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
        if lx0 is not None:
            args["lam_x0"] = lx0
            args["lam_g0"] = lg0
        t0 = time.perf_counter()
        sol = self.solver(**args)
        dt = time.perf_counter() - t0
        st = self.solver.stats()
        self.prev = (sol["x"], sol["lam_x"], sol["lam_g"])
        X, U, W, S = self.layout(sol["x"])
        u = [[float(U[0, k]), float(U[1, k])] for k in range(n)]
        status = str(st.get("return_status", ""))
        success = bool(st.get("success", False))
        finite = all(math.isfinite(v) for uk in u for v in uk)
        if self.spec["solver"] == "ipopt":
            usable = success and finite
        else:
            usable = finite and (success or status == "Maximum_Iterations_Exceeded")
        return {
            "u": u,
            "solve_us": dt * 1e6,
            "status": status,
            "success": success,
            "usable": usable,
            "iters": int(st.get("iter_count", -1)),
            "cost": float(sol["f"]),
            "max_slack": float(ca.mmax(S)),
        }


def main():
    line = sys.stdin.readline()
    if not line:
        return 2
    spec = json.loads(line)
    peer = Peer(spec)
    out = sys.stdout
    out.write(json.dumps({"ready": True, "build_s": peer.build_s}) + "\n")
    out.flush()
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        req = json.loads(line)
        op = req.get("op")
        if op == "quit":
            break
        try:
            if op == "step":
                xn = peer.step(ca.DM(req["x"]), ca.DM(req["u"]))
                reply = {"x": [float(v) for v in ca.vertsplit(xn)]}
            elif op == "solve":
                reply = peer.solve(req)
            else:
                reply = {"error": f"unknown op {op!r}"}
        except Exception as e:  # noqa: BLE001 - any CasADi failure is one bad solve
            peer.prev = None
            reply = {"error": f"{type(e).__name__}: {e}"}
        out.write(json.dumps(reply) + "\n")
        out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
