//! The simulator's truth (docs/design.md §4): a kinematic differential-drive cylinder that
//! pushes a dynamic box over the ground, with unilateral frictionless contact.
//!
//! The box obeys M q̈_o = w_g(θ_o, q̇_o) − Cᵀ λ with M = diag(m, m, I), the ground
//! friction wrench w_g of [`FrictionPoints`] (its fast f64 path
//! [`FrictionPoints::wrench_f64`]) and the contact of the robot's disk with the
//! closest face or corner of the footprint (the feature [`disk_contact`] finds,
//! re-found at every integrator stage, with [`face_terms_sc`] or [`corner_terms_sc`]).
//! While contact is closed λ comes from the closed-form KKT solve of
//! [`crate::contact::solve_unilateral`] (λ = max(0, λ_kkt), the exact complementarity
//! solution for one frictionless contact; here with the inverse masses precomputed),
//! with Baumgarte terms against drift. At the end of a step:
//!
//! * a closed contact **opens** when the step's push force vanished (λ_kkt < 0 at every
//!   stage) and the bodies separate (ḣ < 0);
//! * an open contact **closes** inelastically when the disk reaches any face or corner
//!   (h ≥ 0) while approaching (ḣ > 0): the impulse P = ḣ / (C M⁻¹ Cᵀ), applied as
//!   −Cᵀ P to the box, makes the normal relative velocity zero, and the Baumgarte terms
//!   then remove the residual penetration (at most one step's approach, v dt).
//!
//! The robot is not pushed back (it is velocity controlled, see [`crate::robot`]).
//! The reported push force is the step's mean, the impulse over the step divided by
//! dt, weighted as the integrator weights its stages. `step` does not allocate (a
//! counting-allocator test checks it). Its sines and cosines: one [`trig::sin_cos`]
//! of the box heading per step, rotated to each stage's heading by [`trig::rotate`]
//! (a series in the stage's small turn) and shared by the friction and the contact;
//! one of the robot's end heading, kept for the next step's start. A free box at rest
//! is not integrated (nothing acts on it).

use thiserror::Error;

pub mod trig;

use crate::contact::{
    Baumgarte, ContactTerms, RobotMotion, corner_terms_sc, face_terms_sc, mass_diag,
};
use crate::friction::FrictionPoints;
use crate::geometry::{DiskContact, Feature, Footprint, disk_contact};
use crate::integrator::Integrator;
use crate::params::{BoxParams, FrictionModel, FrictionParams, RobotParams};
use crate::robot::Robot;

/// Penetration below which two bodies count as touching at start-up, m.
pub const TOUCH_TOLERANCE: f64 = 1e-9;

/// Everything that defines a simulated world.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    /// The box's mass, inertia and ground friction coefficient.
    pub body: BoxParams,
    /// The box's footprint (object frame, centroid at the origin).
    pub footprint: Footprint,
    /// The ground friction law and quadrature.
    pub friction: FrictionParams,
    /// The base.
    pub robot: RobotParams,
    /// Fixed step, s (default 0.001).
    pub dt: f64,
    /// The box integrator.
    pub integrator: Integrator,
    /// Drift correction of the contact constraint.
    pub baumgarte: Baumgarte,
}

impl WorldConfig {
    /// The paper's box on the PMB2 base: isotropic law, k = 50 s/m, patch of 16 × 16
    /// points, RK4 at 1 ms, the default Baumgarte correction.
    pub fn paper_default() -> Self {
        let body = BoxParams::paper();
        // The paper's dimensions are positive constants, so this cannot fail.
        let footprint = match Footprint::rectangle(body.depth, body.width) {
            Ok(f) => f,
            Err(e) => unreachable!("the paper's box is a rectangle: {e}"),
        };
        Self {
            body,
            footprint,
            friction: FrictionParams::default(),
            robot: RobotParams::pmb2(),
            dt: 0.001,
            integrator: Integrator::Rk4,
            baumgarte: Baumgarte::default(),
        }
    }
}

/// The state of the world at one instant: one row of the rollout CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldState {
    /// Time, s.
    pub t: f64,
    /// Robot pose [x, y, θ], world frame.
    pub robot: [f64; 3],
    /// Robot forward velocity, m/s.
    pub v: f64,
    /// Robot yaw rate, rad/s.
    pub omega: f64,
    /// Actual left wheel angular velocity, rad/s.
    pub wheel_left: f64,
    /// Actual right wheel angular velocity, rad/s.
    pub wheel_right: f64,
    /// Box pose [x, y, θ], world frame.
    pub object: [f64; 3],
    /// Box twist [ẋ, ẏ, θ̇], world frame.
    pub object_twist: [f64; 3],
    /// Push force λ, N: the mean over the step that ended at `t` (0 while open).
    pub push_force: f64,
    /// Whether the contact is closed.
    pub in_contact: bool,
}

/// Why a world could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WorldError {
    /// The step is not a positive finite number.
    #[error("time step dt must be positive and finite, got {0}")]
    BadStep(f64),
    /// A parameter is not finite.
    #[error("parameter `{name}` must be finite, got {value}")]
    NonFinite {
        /// Which parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter is out of its range.
    #[error("parameter `{name}` = {value} is out of range: {why}")]
    OutOfRange {
        /// Which parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The range it must lie in.
        why: &'static str,
    },
    /// The robot's disk starts inside the box.
    #[error("the robot starts {depth} m inside the box (at most {TOUCH_TOLERANCE} m allowed)")]
    InitialPenetration {
        /// Penetration depth, m.
        depth: f64,
    },
}

/// Steps between exact recomputations of the carried headings' (sin, cos) (see
/// [`World::step`]): each rotation rounds by about an ulp, so the carried values stay
/// within ~1e-14 of `sin_cos` of the heading.
const RESYNC_STEPS: u64 = 1024;

/// The simulated world: the base, the box, their contact.
#[derive(Debug, Clone)]
pub struct World {
    config: WorldConfig,
    friction: FrictionPoints,
    /// The footprint's faces for [`closest_feature`].
    faces: Vec<Face>,
    mass: [f64; 3],
    /// 1 / mass, per axis: the KKT solve multiplies instead of dividing.
    inv_mass: [f64; 3],
    /// Baumgarte's 2α and β², the constraint-acceleration terms of γ̃.
    two_alpha: f64,
    beta2: f64,
    robot: Robot,
    /// (sin, cos) of the robot's heading, kept from the last step's end.
    robot_sc: (f64, f64),
    /// (sin, cos) of the box heading q\[2\], kept from the last step's end.
    box_sc: (f64, f64),
    q: [f64; 3],
    qd: [f64; 3],
    closed: bool,
    push_force: f64,
    steps: u64,
}

fn check(name: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), WorldError> {
    if !value.is_finite() {
        Err(WorldError::NonFinite { name, value })
    } else if !ok {
        Err(WorldError::OutOfRange { name, value, why })
    } else {
        Ok(())
    }
}

fn validate(c: &WorldConfig, robot_pose: [f64; 3], box_pose: [f64; 3]) -> Result<(), WorldError> {
    if !(c.dt.is_finite() && c.dt > 0.0) {
        return Err(WorldError::BadStep(c.dt));
    }
    let (b, r, f) = (&c.body, &c.robot, &c.friction);
    check("box.mass", b.mass, b.mass > 0.0, "must be > 0")?;
    check("box.inertia", b.inertia, b.inertia > 0.0, "must be > 0")?;
    check("box.mu", b.mu, b.mu >= 0.0, "must be >= 0")?;
    check("friction.k", f.k, f.k > 0.0, "must be > 0")?;
    if let FrictionModel::Patch { resolution } = f.model {
        let n = resolution as f64;
        check("friction.resolution", n, resolution >= 1, "must be >= 1")?;
    }
    check("robot.radius", r.radius, r.radius > 0.0, "must be > 0")?;
    check(
        "robot.wheel_radius",
        r.wheel_radius,
        r.wheel_radius > 0.0,
        "must be > 0",
    )?;
    check(
        "robot.wheel_separation",
        r.wheel_separation,
        r.wheel_separation > 0.0,
        "must be > 0",
    )?;
    check(
        "robot.wheel_lag",
        r.wheel_lag,
        r.wheel_lag >= 0.0,
        "must be >= 0",
    )?;
    check("robot.a_max", r.a_max, r.a_max > 0.0, "must be > 0")?;
    check(
        "robot.alpha_max",
        r.alpha_max,
        r.alpha_max > 0.0,
        "must be > 0",
    )?;
    let bg = &c.baumgarte;
    check("baumgarte.alpha", bg.alpha, bg.alpha >= 0.0, "must be >= 0")?;
    check("baumgarte.beta", bg.beta, bg.beta >= 0.0, "must be >= 0")?;
    for i in 0..3 {
        check(
            ["robot.x", "robot.y", "robot.theta"][i],
            robot_pose[i],
            true,
            "",
        )?;
        check(["box.x", "box.y", "box.theta"][i], box_pose[i], true, "")?;
    }
    Ok(())
}

/// The feature of a convex footprint closest to the object-frame point `p`: the same
/// answer as [`Footprint::closest`] (a test checks it) without its square roots and
/// divisions, which dominate a corners-model step. Outside the footprint the closest
/// point is inside face i exactly when p lies in that face's half-strip (d_i > 0 and
/// the projection falls strictly inside the edge; for a convex polygon these strips are
/// disjoint), else it is the nearest vertex.
#[inline]
fn closest_feature(faces: &[Face], p: [f64; 2]) -> Feature {
    let mut best = 0;
    let mut best_d = f64::NEG_INFINITY;
    for (i, f) in faces.iter().enumerate() {
        let d = f.normal[0] * p[0] + f.normal[1] * p[1] - f.offset;
        if d > best_d {
            best_d = d;
            best = i;
        }
        if d > 0.0 {
            let t = (p[0] - f.start[0]) * f.edge[0] + (p[1] - f.start[1]) * f.edge[1];
            if t > 0.0 && t < f.edge2 {
                return Feature::Face(i);
            }
        }
    }
    if best_d <= 0.0 {
        return Feature::Face(best);
    }
    let mut corner = 0;
    let mut best_d2 = f64::INFINITY;
    for (j, f) in faces.iter().enumerate() {
        let c = f.start;
        let d2 = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2);
        if d2 < best_d2 {
            best_d2 = d2;
            corner = j;
        }
    }
    Feature::Corner(corner)
}

/// One face of the footprint as [`closest_feature`] reads it, precomputed: the face
/// from vertex i (`start`) along `edge` to vertex i + 1, its outward normal and offset.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Face {
    normal: [f64; 2],
    offset: f64,
    start: [f64; 2],
    edge: [f64; 2],
    /// |edge|².
    edge2: f64,
}

fn faces_of(fp: &Footprint) -> Vec<Face> {
    let v = fp.vertices();
    let n = fp.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            let e = [b[0] - a[0], b[1] - a[1]];
            Face {
                normal: fp.normal(i),
                offset: fp.offset(i),
                start: a,
                edge: e,
                edge2: e[0] * e[0] + e[1] * e[1],
            }
        })
        .collect()
}

impl World {
    /// A world with the robot and the box at rest at the given poses. Fails on a bad
    /// configuration or when the robot's disk starts inside the box; touching (within
    /// [`TOUCH_TOLERANCE`]) starts with the contact closed.
    pub fn new(
        config: WorldConfig,
        robot_pose: [f64; 3],
        box_pose: [f64; 3],
    ) -> Result<World, WorldError> {
        validate(&config, robot_pose, box_pose)?;
        let friction = FrictionPoints::new(&config.footprint, &config.body, &config.friction);
        let contact = disk_contact(
            &config.footprint,
            box_pose,
            [robot_pose[0], robot_pose[1]],
            config.robot.radius,
        );
        if contact.gap < -TOUCH_TOLERANCE {
            return Err(WorldError::InitialPenetration {
                depth: -contact.gap,
            });
        }
        let mass = mass_diag(config.body.mass, config.body.inertia);
        let bg = config.baumgarte;
        Ok(World {
            faces: faces_of(&config.footprint),
            mass,
            inv_mass: mass.map(|m| 1.0 / m),
            two_alpha: 2.0 * bg.alpha,
            beta2: bg.beta * bg.beta,
            robot: Robot::new(config.robot, robot_pose, config.dt),
            robot_sc: trig::sin_cos(robot_pose[2]),
            box_sc: trig::sin_cos(box_pose[2]),
            friction,
            q: box_pose,
            qd: [0.0; 3],
            closed: contact.gap <= TOUCH_TOLERANCE,
            push_force: 0.0,
            steps: 0,
            config,
        })
    }

    /// Sets the wheel angular velocity targets (left, right), rad/s.
    pub fn set_wheel_command(&mut self, left: f64, right: f64) {
        self.robot.set_wheel_command(left, right);
    }

    /// Sets body velocity targets (v, ω) through [`RobotParams::wheels_from_body`].
    pub fn set_body_command(&mut self, v: f64, omega: f64) {
        self.robot.set_body_command(v, omega);
    }

    /// Gives the box the world twist `twist` (for releasing a sliding box). An open
    /// contact stays open; a closed one is re-judged at the next step's end.
    pub fn set_object_twist(&mut self, twist: [f64; 3]) {
        self.qd = twist;
    }

    /// The contact quantities of the closest feature at the box state (q, q̇), with
    /// (sin θ_o, cos θ_o) given.
    #[inline]
    fn terms(
        &self,
        (s, co): (f64, f64),
        q: [f64; 3],
        qd: [f64; 3],
        motion: &RobotMotion<f64>,
    ) -> ContactTerms<f64> {
        let fp = &self.config.footprint;
        let radius = self.config.robot.radius;
        // the robot centre in the object frame (geometry::to_frame without its sin_cos)
        let d = [motion.pos[0] - q[0], motion.pos[1] - q[1]];
        let local = [co * d[0] + s * d[1], -s * d[0] + co * d[1]];
        match closest_feature(&self.faces, local) {
            Feature::Face(i) => {
                face_terms_sc(fp.normal(i), fp.offset(i), radius, (s, co), q, qd, motion)
            }
            Feature::Corner(i) => corner_terms_sc(fp.vertices()[i], radius, (s, co), q, qd, motion),
        }
    }

    /// Box accelerations and push force at the box state (q, q̇) with the robot
    /// moving as `motion`; `sc` = (sin q\[2\], cos q\[2\]).
    #[inline]
    fn rhs(
        &self,
        motion: &RobotMotion<f64>,
        closed: bool,
        sc: (f64, f64),
        q: [f64; 3],
        qd: [f64; 3],
    ) -> ([f64; 3], f64) {
        let w = self.friction.wrench_f64_sc(sc.0, sc.1, qd);
        let im = &self.inv_mass;
        let free = [w[0] * im[0], w[1] * im[1], w[2] * im[2]];
        if !closed {
            return (free, 0.0);
        }
        let t = self.terms(sc, q, qd, motion);
        // The KKT solve of Eq. 5 in closed form (see `contact::solve_kkt`), unilateral
        // as `contact::solve_unilateral`: λ = (C M⁻¹ w + γ̃) / (C M⁻¹ Cᵀ), kept if ≥ 0.
        let j = t.jac;
        let cm = [j[0] * im[0], j[1] * im[1], j[2] * im[2]];
        let schur = cm[0] * j[0] + cm[1] * j[1] + cm[2] * j[2];
        let gamma = t.gamma + t.rate * self.two_alpha + t.depth * self.beta2;
        let lambda = (cm[0] * w[0] + cm[1] * w[1] + cm[2] * w[2] + gamma) / schur;
        if lambda >= 0.0 {
            let qdd = [
                free[0] - cm[0] * lambda,
                free[1] - cm[1] * lambda,
                free[2] - cm[2] * lambda,
            ];
            (qdd, lambda)
        } else {
            (free, 0.0)
        }
    }

    /// Advances the world by one step dt. Does not allocate.
    pub fn step(&mut self) {
        let rs = self.robot.plan();
        let closed = self.closed;
        let dt = self.config.dt;
        // The integrators evaluate at τ = 0, dt/2 and dt only: the robot's motion at
        // those times is computed once per step (dt/2 only for RK4).
        let half = 0.5 * dt;
        // The headings' (sin, cos) are carried from step to step, rotated by
        // `trig::rotate`'s series (the turn of one step is small), and recomputed from
        // the heading every `RESYNC_STEPS` steps so that rounding cannot accumulate.
        let resync = self.steps.is_multiple_of(RESYNC_STEPS);
        let robot_th0 = rs.start.pose[2];
        let robot_th1 = rs.heading(dt);
        let robot_sc_end = if resync {
            trig::sin_cos(robot_th1)
        } else {
            trig::rotate(self.robot_sc, robot_th0, robot_th1)
        };
        let (m_end, robot_end) = rs.motion_state_from(dt, robot_sc_end);
        // The stages' box headings differ from the step's by at most dt |θ̇|.
        let theta0 = self.q[2];
        let sc0 = if resync {
            trig::sin_cos(theta0)
        } else {
            self.box_sc
        };
        let ((q, mut qd), lambda) = if !closed && self.qd == [0.0; 3] {
            // At rest and free: no friction, no force, nothing moves (what the
            // integrator would compute, without the work).
            ((self.q, self.qd), 0.0)
        } else {
            // the start heading's sin/cos are the last step's end's; the half step's
            // are rotated from them
            let m_start = rs.motion_sc(0.0, self.robot_sc);
            let m_half = match self.config.integrator {
                Integrator::Rk4 => {
                    let th = rs.start.pose[2];
                    rs.motion_sc(half, trig::rotate(self.robot_sc, th, rs.heading(half)))
                }
                Integrator::SemiImplicitEuler => m_start,
            };
            self.config
                .integrator
                .step(dt, self.q, self.qd, |tau, q, qd| {
                    let m = if tau == 0.0 {
                        m_start
                    } else if tau == half {
                        m_half
                    } else if tau == dt {
                        m_end
                    } else {
                        rs.motion(tau)
                    };
                    let sc = trig::rotate(sc0, theta0, q[2]);
                    self.rhs(&m, closed, sc, q, qd)
                })
        };
        self.robot.finish_at(robot_end);
        self.robot_sc = robot_sc_end;
        let box_sc_end = trig::rotate(sc0, theta0, q[2]);
        if closed {
            // A positive mean force means some stage pushed: the contact holds, and
            // the end-of-step terms are not needed.
            if lambda <= 0.0 && self.terms(box_sc_end, q, qd, &m_end).rate < 0.0 {
                self.closed = false;
            }
        } else {
            let terms = self.terms(box_sc_end, q, qd, &m_end);
            if terms.depth >= 0.0 && terms.rate > 0.0 {
                let j = terms.jac;
                let m = &self.mass;
                let schur = j[0] * j[0] / m[0] + j[1] * j[1] / m[1] + j[2] * j[2] / m[2];
                let p = terms.rate / schur;
                for i in 0..3 {
                    qd[i] -= j[i] * p / m[i];
                }
                self.closed = true;
            }
        }
        self.box_sc = box_sc_end;
        self.q = q;
        self.qd = qd;
        self.push_force = if closed { lambda } else { 0.0 };
        self.steps += 1;
    }

    /// The current state.
    pub fn state(&self) -> WorldState {
        let r = self.robot.state();
        let (wl, wr) = self.robot.wheel_speeds();
        WorldState {
            t: self.time(),
            robot: r.pose,
            v: r.v,
            omega: r.omega,
            wheel_left: wl,
            wheel_right: wr,
            object: self.q,
            object_twist: self.qd,
            push_force: self.push_force,
            in_contact: self.closed,
        }
    }

    /// The disk–footprint contact now: closest feature, gap, normal.
    pub fn contact(&self) -> DiskContact {
        let p = self.robot.state().pose;
        disk_contact(
            &self.config.footprint,
            self.q,
            [p[0], p[1]],
            self.config.robot.radius,
        )
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Time since start, s: the step count times dt (no accumulated rounding).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.config.dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_configs_are_rejected_with_the_field_named() {
        let mut c = WorldConfig::paper_default();
        c.dt = 0.0;
        assert_eq!(
            World::new(c, [-1.0, 0.0, 0.0], [0.0; 3]).err(),
            Some(WorldError::BadStep(0.0))
        );
        let mut c = WorldConfig::paper_default();
        c.body.mass = f64::NAN;
        assert!(matches!(
            World::new(c, [-1.0, 0.0, 0.0], [0.0; 3]),
            Err(WorldError::NonFinite {
                name: "box.mass",
                ..
            })
        ));
        let c = WorldConfig::paper_default();
        assert!(matches!(
            World::new(c, [-0.5, 0.0, 0.0], [0.0; 3]),
            Err(WorldError::InitialPenetration { .. })
        ));
    }

    #[test]
    fn closest_feature_agrees_with_the_geometry() {
        let fp = WorldConfig::paper_default().footprint;
        let hexagon = Footprint::convex(
            (0..6)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::PI / 3.0 + 0.1;
                    [0.4 * a.cos(), 0.4 * a.sin()]
                })
                .collect(),
        )
        .unwrap();
        for f in [fp, hexagon] {
            let mut counts = [0usize; 2];
            for i in 0..120 {
                for j in 0..120 {
                    let p = [-1.2 + 0.02 * i as f64 + 1e-4, -1.2 + 0.02 * j as f64 + 3e-4];
                    let want = f.closest(p).feature;
                    assert_eq!(closest_feature(&faces_of(&f), p), want, "{p:?}");
                    counts[matches!(want, Feature::Corner(_)) as usize] += 1;
                }
            }
            assert!(counts[0] > 1000 && counts[1] > 1000, "{counts:?}");
        }
    }

    /// The (sin, cos) carried between steps match `sin_cos` of the headings they stand
    /// for, both just before a resynchronisation (the most rotations) and after one,
    /// while the robot turns and pushes.
    #[test]
    fn carried_headings_stay_on_their_angles() {
        let c = WorldConfig::paper_default();
        let touch = -(c.body.depth / 2.0 + c.robot.radius);
        let mut w = World::new(c, [touch, 0.0, 0.0], [0.0; 3]).unwrap();
        let mut worst: f64 = 0.0;
        for i in 0..3 * RESYNC_STEPS {
            w.set_body_command(0.3, 0.8 * (i as f64 * 3e-3).sin());
            w.step();
            let (rs, bs) = (trig::sin_cos(w.state().robot[2]), trig::sin_cos(w.q[2]));
            for (a, b) in [(w.robot_sc, rs), (w.box_sc, bs)] {
                worst = worst.max((a.0 - b.0).abs()).max((a.1 - b.1).abs());
            }
        }
        assert!(w.q[2].abs() > 0.01, "the box did not turn: {}", w.q[2]);
        assert!(worst < 1e-13, "carried sin/cos off by {worst}");
    }

    /// A free box at rest is skipped, not integrated: it stays exactly where it is
    /// while the robot approaches, and the contact still closes when the robot arrives.
    #[test]
    fn resting_free_box_waits_for_the_robot() {
        let c = WorldConfig::paper_default();
        let mut w = World::new(c, [-0.6, 0.0, 0.0], [0.0; 3]).unwrap();
        assert!(!w.state().in_contact);
        w.set_body_command(0.2, 0.0);
        let mut closed_at = None;
        for i in 0..2000 {
            w.step();
            let s = w.state();
            if s.in_contact {
                closed_at = Some(i);
                break;
            }
            assert_eq!(s.object, [0.0; 3]);
            assert_eq!(s.object_twist, [0.0; 3]);
        }
        // 4.75 cm at a ramp of 0.5 m/s² towards 0.2 m/s: about 0.3 s
        let i = closed_at.expect("the contact never closed");
        assert!((250..450).contains(&i), "closed at step {i}");
        w.step();
        assert!(w.state().object_twist[0] > 0.0);
    }

    #[test]
    fn touching_start_is_closed_and_at_rest() {
        let c = WorldConfig::paper_default();
        let mut w = World::new(c, [-0.5525, 0.0, 0.0], [0.0; 3]).unwrap();
        assert!(w.state().in_contact);
        for _ in 0..10 {
            w.step();
        }
        let s = w.state();
        assert!(s.in_contact && s.push_force == 0.0 && s.object == [0.0; 3]);
        assert!((s.t - 0.01).abs() < 1e-15);
    }
}
