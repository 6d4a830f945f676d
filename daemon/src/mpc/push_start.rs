//! The push-start template: the first guess of a push's first cycle.
//!
//! A push's first cycle has no plan to shift, and its QPs used to start cold: zero
//! inputs, and (Riccati backend) every multiplier at λ₀. Those cycles set the step's
//! tail (`basepush bench mpc --episodes 20`, riccati: a push's first step p50 1.9 ms
//! against 0.6 ms for the others, 16 iterations at p99). Push starts look alike in the
//! box's frame: both at rest, in contact, the reference accelerating from rest along a
//! path ahead. So [`Mpc::new`] solves one canonical push start (at the face's centre,
//! the goal 2 m straight ahead) and keeps its plan and its last QP's multipliers;
//! [`Mpc::reset`] (the controller calls it at every push's start) makes them the next
//! cycle's first guess and the Riccati solver's warm start. The inputs (a, α) are the
//! robot's own, so the plan means the same in any frame; a push whose active rows
//! differ from the template's falls back to the cautious restart of
//! [`super::riccati`]'s warm start. Measured (fast build, same run, 20 episodes): a push's first step
//! p50 1.94 → 1.49 ms, the step's p99 1.92–2.03 → 1.52–1.57 ms, IP iterations per step
//! p99 16 → 14. The template is built from the configuration alone, so a replay builds
//! the same one and stays bit-exact. [`Mpc::reset_cold`] starts cold instead.

use super::ocp::{Target, ix};
use super::{CommandSource, Input, Mpc, MpcRequest};

impl Mpc {
    /// Solves a canonical push start (at rest in contact at the face's centre, the goal
    /// 2 m straight ahead) and keeps its plan and the QP solver's multipliers as the
    /// start of every push's first cycle ([`Mpc::reset`]); then forgets the plan. A
    /// template solve that fails leaves none: push starts are then cold.
    pub(super) fn solve_template(&mut self) {
        let x0 = self.models[0].pushing_state([0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0);
        let (bx, by) = (x0[ix::XO], x0[ix::YO]);
        let req = MpcRequest {
            orientation: 0,
            x0,
            target: Target {
                x: bx + 2.0,
                y: by,
                theta: 0.0,
            },
            path_start: Some([bx, by, 0.0]),
            yc_ref: 0.0,
            u_prev: Input::zeros(),
            budget_ns: None,
            stops: None,
            now_ns: 0,
        };
        let r = self.solve(&req);
        if r.source == CommandSource::Solved && r.sqp_accepted == self.cfg.sqp_iterations {
            self.u_template.copy_from_slice(&self.u_plan);
            self.qp.keep_template();
        }
        self.last_iter_ns = 0;
        self.reset();
    }

    /// Forgets the plan at a push's start: the next call starts from the push-start
    /// template (module docs), its inputs and, with the Riccati backend, its
    /// multipliers.
    pub fn reset(&mut self) {
        self.forget_plan(true);
        self.qp.reset();
    }

    /// The push-start template's inputs (module docs; zeros when its solve failed).
    pub fn push_start_inputs(&self) -> &[Input] {
        &self.u_template
    }

    /// Forgets the plan and does not use the template: the next call starts from zero
    /// inputs with its QP solver cold (what a push's first cycle did before the
    /// template; for comparisons).
    pub fn reset_cold(&mut self) {
        self.forget_plan(false);
        self.qp.reset_cold();
    }

    /// No plan left; the next first guess is the template's inputs or zeros.
    fn forget_plan(&mut self, from_template: bool) {
        self.have_plan = false;
        self.plan_age = 0;
        self.plan_start_ns = 0;
        self.from_template = from_template;
    }
}
