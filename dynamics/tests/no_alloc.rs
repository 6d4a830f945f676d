//! `World::step` must not allocate: the simulator calls it in its real-time loop.

use basepush_dynamics::{FrictionLaw, FrictionModel, Integrator, World, WorldConfig};

#[test]
fn world_step_does_not_allocate() {
    for model in [
        FrictionModel::Corners,
        FrictionModel::Patch { resolution: 16 },
        FrictionModel::Patch { resolution: 7 },
    ] {
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
                let mut c = WorldConfig::paper_default();
                c.friction.model = model;
                c.friction.law = law;
                c.integrator = integrator;
                c.robot.a_max = 20.0;
                let mut w = World::new(c, [-0.7, 0.1, 0.0], [0.0; 3]).unwrap();
                let mut pushed = false;
                // approach, close, push and turn, brake (the contact opens), slide
                let info = allocation_counter::measure(|| {
                    w.set_body_command(0.4, 0.3);
                    for _ in 0..800 {
                        w.step();
                    }
                    pushed = w.state().in_contact;
                    w.set_wheel_command(-1.0, -1.0);
                    for _ in 0..400 {
                        w.step();
                    }
                });
                let s = w.state();
                assert!(pushed && !s.in_contact, "{model:?} {law:?}: {s:?}");
                assert_eq!(
                    info.count_total, 0,
                    "{model:?} {law:?} {integrator:?} allocated"
                );
            }
        }
    }
    // the counter works: a Vec allocates
    let info = allocation_counter::measure(|| {
        std::hint::black_box(vec![1u8; 16]);
    });
    assert_eq!(info.count_total, 1);
}
