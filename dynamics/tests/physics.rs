//! Physics of the simulator World against cases with known answers.

use basepush_dynamics::geometry::Feature;
use basepush_dynamics::{
    FrictionLaw, FrictionModel, GRAVITY, Integrator, World, WorldConfig, WorldState,
};

/// The robot centre touching the middle of the pushed face of the paper's box at the origin.
const TOUCH_X: f64 = -(0.565 / 2.0 + 0.27);

fn config(model: FrictionModel, k: f64) -> WorldConfig {
    let mut c = WorldConfig::paper_default();
    c.friction.model = model;
    c.friction.k = k;
    c
}

fn run(world: &mut World, seconds: f64, mut each: impl FnMut(&WorldState)) {
    let n = (seconds / world.config().dt).round() as usize;
    for _ in 0..n {
        world.step();
        each(&world.state());
    }
}

fn kinetic_energy(c: &WorldConfig, s: &WorldState) -> f64 {
    let t = s.object_twist;
    0.5 * c.body.mass * (t[0] * t[0] + t[1] * t[1]) + 0.5 * c.body.inertia * t[2] * t[2]
}

/// A centred push at constant speed v settles at λ = μ m g tanh(k v / 2) (every
/// footprint point slides at v), with no rotation and no sideways motion.
#[test]
fn centred_push_settles_at_mu_m_g() {
    for model in [
        FrictionModel::Corners,
        FrictionModel::Patch { resolution: 16 },
    ] {
        let c = config(model, 50.0);
        let mut w = World::new(c.clone(), [TOUCH_X, 0.0, 0.0], [0.0; 3]).unwrap();
        w.set_body_command(0.3, 0.0);
        run(&mut w, 3.0, |_| {});
        let s = w.state();
        let expect = c.body.mu * c.body.mass * GRAVITY * (50.0_f64 * 0.3 / 2.0).tanh();
        assert!(s.in_contact);
        assert!(
            (s.push_force - expect).abs() < 1e-9 * expect,
            "{model:?}: λ = {} expected {expect}",
            s.push_force
        );
        assert!((s.object_twist[0] - 0.3).abs() < 1e-9, "{s:?}");
        assert!(
            s.object[2].abs() < 1e-12 && s.object[1].abs() < 1e-12,
            "{s:?}"
        );
        assert!(s.object_twist[2].abs() < 1e-12, "{s:?}");
    }
}

/// With a large k the law is Coulomb's: λ → μ m g, whatever the push speed.
#[test]
fn centred_push_with_large_k_is_coulomb() {
    for v in [0.05, 0.3, 0.8] {
        let c = config(FrictionModel::Patch { resolution: 8 }, 1000.0);
        let mut w = World::new(c.clone(), [TOUCH_X, 0.0, 0.0], [0.0; 3]).unwrap();
        w.set_body_command(v, 0.0);
        run(&mut w, 3.0, |_| {});
        let mu_m_g = c.body.mu * c.body.mass * GRAVITY;
        let s = w.state();
        assert!(
            (s.push_force - mu_m_g).abs() < 1e-9 * mu_m_g,
            "v = {v}: {s:?}"
        );
    }
}

/// While the base ramps up at a_max the push force is m a_max plus the friction at
/// the current speed: Newton's second law through the contact.
#[test]
fn accelerating_push_adds_m_a() {
    let c = config(FrictionModel::Patch { resolution: 16 }, 50.0);
    let mut w = World::new(c.clone(), [TOUCH_X, 0.0, 0.0], [0.0; 3]).unwrap();
    w.set_body_command(1.0, 0.0);
    run(&mut w, 0.4, |_| {});
    let s = w.state();
    assert!((s.v - 0.2).abs() < 1e-12, "{s:?}");
    let b = &c.body;
    // push_force is the mean over the last step: friction at the mid-step speed
    let v_mid = 0.2 - 0.5 * c.robot.a_max * c.dt;
    let expect = b.mass * c.robot.a_max + b.mu * b.mass * GRAVITY * (50.0 * v_mid / 2.0).tanh();
    assert!(
        (s.push_force - expect).abs() < 1e-6 * expect,
        "{} vs {expect}",
        s.push_force
    );
    // RK4's intermediate stages see the constraint violated by O(a dt²) and the
    // Baumgarte terms react to it: a bias of ~1e-9 m/s, 1e-11 m of penetration
    assert!((s.object_twist[0] - 0.2).abs() < 1e-8, "{s:?}");
    assert!(w.contact().gap.abs() < 1e-10, "{:?}", w.contact());
}

/// Pushing above the centroid (y_c > 0) turns the box clockwise (θ_o < 0): away
/// from the contact side; below it, counter-clockwise.
#[test]
fn off_centre_push_turns_away_from_the_contact_side() {
    for yc in [0.15, -0.15, 0.3, -0.3] {
        let c = config(FrictionModel::Patch { resolution: 16 }, 50.0);
        let mut w = World::new(c, [TOUCH_X, yc, 0.0], [0.0; 3]).unwrap();
        w.set_body_command(0.3, 0.0);
        run(&mut w, 1.5, |_| {});
        let th = w.state().object[2];
        assert!(th * yc < 0.0 && th.abs() > 0.01, "y_c = {yc}: θ_o = {th}");
    }
}

/// A box released at speed v slides to rest after v² / (2 μ g) (large k: the law is
/// close to Coulomb's), whatever its heading and direction of travel.
#[test]
fn released_box_slides_v2_over_2_mu_g() {
    for (v, dir, heading) in [
        (0.1, 0.0, 0.0),
        (0.3, 0.0, 0.0),
        (0.6, 1.0, 0.4),
        (1.0, -2.0, 1.2),
    ] {
        let c = config(FrictionModel::Patch { resolution: 8 }, 1000.0);
        let mut w = World::new(c.clone(), [-5.0, 3.0, 0.0], [0.0, 0.0, heading]).unwrap();
        let (s, co) = f64::sin_cos(dir);
        w.set_object_twist([v * co, v * s, 0.0]);
        run(&mut w, 1.0, |_| {});
        let st = w.state();
        let dist = st.object[0].hypot(st.object[1]);
        let expect = v * v / (2.0 * c.body.mu * GRAVITY);
        assert!(
            (dist - expect).abs() < 2e-3 * expect,
            "v = {v}: slid {dist}, expected {expect}"
        );
        assert!(st.object_twist[0].hypot(st.object_twist[1]) < 1e-6);
        assert!(st.object[2] == heading || (st.object[2] - heading).abs() < 1e-12);
        assert!(!st.in_contact);
    }
}

/// For a translation along a world axis both laws give the same friction, so the
/// whole trajectory agrees.
#[test]
fn laws_agree_for_axis_translation() {
    let traj = |law: FrictionLaw, along_y: bool| {
        let mut c = config(FrictionModel::Patch { resolution: 8 }, 50.0);
        c.friction.law = law;
        let (robot, cmd) = if along_y {
            // touching the -y face, driving +y
            (
                [0.0, -(0.755 / 2.0 + 0.27), std::f64::consts::FRAC_PI_2],
                0.25,
            )
        } else {
            ([TOUCH_X, 0.0, 0.0], 0.4)
        };
        let mut w = World::new(c, robot, [0.0; 3]).unwrap();
        w.set_body_command(cmd, 0.0);
        let mut out = Vec::new();
        run(&mut w, 1.0, |s| out.push(*s));
        w.set_body_command(0.0, 0.0);
        run(&mut w, 1.0, |s| out.push(*s));
        out
    };
    for along_y in [false, true] {
        let a = traj(FrictionLaw::Isotropic, along_y);
        let b = traj(FrictionLaw::Componentwise, along_y);
        for (x, y) in a.iter().zip(&b) {
            for i in 0..3 {
                assert!((x.object[i] - y.object[i]).abs() < 1e-12, "{x:?} {y:?}");
                assert!((x.object_twist[i] - y.object_twist[i]).abs() < 1e-12);
            }
            assert!((x.push_force - y.push_force).abs() < 1e-10);
        }
    }
}

/// Mirroring the scenario in the x axis (y → −y, θ → −θ, ω → −ω) mirrors the
/// trajectory, contact events included.
#[test]
fn mirrored_scenarios_give_mirrored_trajectories() {
    for model in [
        FrictionModel::Corners,
        FrictionModel::Patch { resolution: 12 },
    ] {
        let traj = |m: f64| {
            let c = config(model, 50.0);
            let mut w = World::new(
                c,
                [TOUCH_X - 0.05, m * 0.12, m * 0.1],
                [0.02, m * 0.01, m * 0.05],
            )
            .unwrap();
            let mut out = Vec::new();
            w.set_body_command(0.3, m * 0.25);
            run(&mut w, 2.0, |s| out.push(*s));
            w.set_body_command(0.3, -m * 0.4);
            run(&mut w, 1.0, |s| out.push(*s));
            out
        };
        let (a, b) = (traj(1.0), traj(-1.0));
        assert!(a.iter().any(|s| s.in_contact) && a.iter().any(|s| s.push_force > 0.5));
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.in_contact, y.in_contact, "{x:?} {y:?}");
            for (i, sign) in [1.0, -1.0, -1.0].into_iter().enumerate() {
                assert!(
                    (x.object[i] - sign * y.object[i]).abs() < 1e-9,
                    "{x:?} {y:?}"
                );
                assert!((x.robot[i] - sign * y.robot[i]).abs() < 1e-12);
                assert!((x.object_twist[i] - sign * y.object_twist[i]).abs() < 1e-8);
            }
            assert!((x.push_force - y.push_force).abs() < 1e-7);
        }
    }
}

/// A robot that brakes harder than friction can stop the box lets go of it: the
/// contact opens, λ is zero while open, and the box's kinetic energy only falls.
#[test]
fn energy_is_only_dissipated_while_sliding_free() {
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let mut c = config(FrictionModel::Patch { resolution: 16 }, 50.0);
        c.integrator = integrator;
        c.robot.a_max = 20.0;
        c.robot.wheel_lag = 0.005;
        let mut w = World::new(c.clone(), [TOUCH_X, 0.1, 0.0], [0.0; 3]).unwrap();
        w.set_body_command(0.5, 0.2);
        run(&mut w, 1.0, |_| {});
        assert!(w.state().in_contact);
        w.set_body_command(-0.1, 0.0);
        let mut prev = kinetic_energy(&c, &w.state());
        let mut open_steps = 0;
        run(&mut w, 1.0, |s| {
            let e = kinetic_energy(&c, s);
            if !s.in_contact {
                open_steps += 1;
                assert_eq!(s.push_force, 0.0);
                assert!(
                    e <= prev,
                    "{integrator:?}: energy rose {prev} -> {e} at {s:?}"
                );
            }
            prev = e;
        });
        assert!(open_steps > 500, "{integrator:?}: {open_steps}");
        let s = w.state();
        assert!(s.object_twist.iter().all(|v| v.abs() < 1e-6), "{s:?}");
    }
}

/// Drives the robot at the box along `heading` from `start` and returns the contact
/// feature at the first closed step and the normal approach rate right after.
fn first_contact(start: [f64; 3]) -> (Feature, WorldState) {
    let c = config(FrictionModel::Corners, 50.0);
    let mut w = World::new(c, start, [0.0; 3]).unwrap();
    assert!(!w.state().in_contact);
    w.set_body_command(0.3, 0.0);
    for _ in 0..5000 {
        w.step();
        if w.state().in_contact {
            let feature = w.contact().feature;
            let gap = w.contact().gap;
            // penetration at most one step's travel, then removed by the stabilisation
            assert!(gap > -0.3 * 0.001 - 1e-9, "{gap}");
            return (feature, w.state());
        }
    }
    panic!("contact never closed from {start:?}");
}

/// Contact closes on whatever face or corner the robot reaches, and the inelastic
/// impulse makes the box move with the robot's normal velocity.
#[test]
fn contact_closes_on_a_side_face_and_on_a_corner() {
    let (hx, hy, r) = (0.565 / 2.0, 0.755 / 2.0, 0.27);
    // the -y face (face 0), approached head-on
    let (f, s) = first_contact([0.1, -(hy + r + 0.05), std::f64::consts::FRAC_PI_2]);
    assert_eq!(f, Feature::Face(0));
    // the impulse sets the box moving along +y, slower than the robot since the
    // off-centre hit also turns it
    assert!(s.object_twist[1] > 0.0 && s.object_twist[1] < s.v, "{s:?}");
    assert!(s.object_twist[2] != 0.0, "{s:?}");
    // the +x face (face 1), from behind the box
    let (f, _) = first_contact([hx + r + 0.05, 0.0, std::f64::consts::PI]);
    assert_eq!(f, Feature::Face(1));
    // corner 0 at (-hx, -hy), approached along its diagonal
    let len = hx.hypot(hy);
    let u = [-hx / len, -hy / len];
    let d = len + r + 0.05;
    let (f, s) = first_contact([u[0] * d, u[1] * d, f64::atan2(-u[1], -u[0])]);
    assert_eq!(f, Feature::Corner(0));
    assert!(s.object_twist[0] > 0.0 && s.object_twist[1] > 0.0, "{s:?}");
}

/// The inelastic impulse zeroes the normal relative velocity: a centred head-on
/// impact leaves the box moving exactly with the robot.
#[test]
fn inelastic_impact_matches_the_robot_velocity() {
    let mut c = config(FrictionModel::Corners, 50.0);
    c.robot.a_max = 100.0;
    c.robot.wheel_lag = 0.0;
    let mut w = World::new(c, [TOUCH_X - 0.1, 0.0, 0.0], [0.0; 3]).unwrap();
    w.set_body_command(0.3, 0.0);
    let mut hit = None;
    for _ in 0..2000 {
        w.step();
        if w.state().in_contact {
            hit = Some(w.state());
            break;
        }
    }
    let s = hit.expect("the robot reaches the box");
    assert!((s.object_twist[0] - 0.3).abs() < 1e-12, "{s:?}");
    assert!(s.object_twist[1].abs() < 1e-12 && s.object_twist[2].abs() < 1e-12);
}

/// A long push along a weaving path, steered by a simple feedback on the contact
/// offset so that contact stays closed, keeps the disk on the box: the constraint
/// drift stays small.
#[test]
fn constraint_drift_stays_bounded_in_a_long_push() {
    let c = config(FrictionModel::Corners, 50.0);
    let mut w = World::new(c, [TOUCH_X, 0.05, 0.0], [0.0; 3]).unwrap();
    let mut worst: f64 = 0.0;
    let mut turned: f64 = 0.0;
    let n = 30_000;
    for i in 0..n {
        let s = w.state();
        let (sn, cs) = s.object[2].sin_cos();
        let offset = -sn * (s.robot[0] - s.object[0]) + cs * (s.robot[1] - s.object[1]);
        let weave = 0.15 * (0.4 * s.t).sin();
        w.set_body_command(0.3, weave - offset + 2.0 * (s.object[2] - s.robot[2]));
        w.step();
        assert!(w.state().in_contact, "contact opened at step {i}");
        turned = turned.max(w.state().object[2].abs());
        if i > 100 {
            worst = worst.max(w.contact().gap.abs());
        }
    }
    assert!(turned > 0.2, "the push should turn the box: {turned}");
    assert!(worst < 1e-6, "drift {worst} m");
}

/// Semi-implicit Euler and RK4 approach each other as dt shrinks (Euler's error is
/// first order, so the gap roughly halves with dt).
#[test]
fn integrators_converge_to_each_other() {
    let end = |integrator: Integrator, dt: f64| {
        let mut c = config(FrictionModel::Patch { resolution: 8 }, 50.0);
        c.integrator = integrator;
        c.dt = dt;
        let mut w = World::new(c, [TOUCH_X, 0.1, 0.0], [0.0; 3]).unwrap();
        w.set_body_command(0.3, 0.2);
        run(&mut w, 2.0, |_| {});
        w.state()
    };
    let mut diffs = Vec::new();
    for dt in [0.004, 0.002, 0.001, 0.0005] {
        let (a, b) = (
            end(Integrator::Rk4, dt),
            end(Integrator::SemiImplicitEuler, dt),
        );
        let d = (0..3)
            .map(|i| (a.object[i] - b.object[i]).abs())
            .fold(0.0, f64::max);
        diffs.push(d);
    }
    for p in diffs.windows(2) {
        assert!(p[1] < p[0] / 1.5, "{diffs:?}");
    }
    assert!(diffs[3] < 1e-3, "{diffs:?}");
}

/// Same inputs, same bits: two runs of a push with contact events agree exactly.
#[test]
fn runs_are_bit_identical() {
    let traj = || {
        let mut c = config(FrictionModel::Patch { resolution: 16 }, 50.0);
        c.robot.a_max = 20.0;
        let mut w = World::new(c, [TOUCH_X - 0.02, 0.07, 0.1], [0.0; 3]).unwrap();
        let mut out = Vec::new();
        w.set_body_command(0.4, 0.3);
        run(&mut w, 1.0, |s| out.push(*s));
        w.set_body_command(-0.1, 0.0);
        run(&mut w, 0.5, |s| out.push(*s));
        out
    };
    let bits = |s: &WorldState| {
        let mut v: Vec<u64> = [s.t, s.v, s.omega, s.push_force]
            .iter()
            .chain(&s.robot)
            .chain(&s.object)
            .chain(&s.object_twist)
            .map(|x| x.to_bits())
            .collect();
        v.push(s.in_contact as u64);
        v
    };
    let (a, b) = (traj(), traj());
    assert!(a.iter().any(|s| s.in_contact) && a.iter().any(|s| !s.in_contact));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(bits(x), bits(y));
    }
}
