//! Physics steps per second of one world: a full step is the PD servo (read joint state,
//! compute torques), the physics step, and the fall/foot-contact check.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use firmware::action::JointTargets;
use firmware::obs::JointState;
use host_sim::robot_config::RobotConfig;
use host_sim::sim::{InitialState, PhysicsSettings, QuadrupedWorld};

fn standing_world(robot: &str, settings: PhysicsSettings) -> (RobotConfig, QuadrupedWorld) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots").join(robot);
    let config = RobotConfig::load(&dir.join("robot.toml")).unwrap_or_else(|e| panic!("{e}"));
    let mut world = QuadrupedWorld::with_settings(&config, &dir, settings).unwrap_or_else(|e| panic!("{e}"));
    world.reset(&InitialState::default()).unwrap_or_else(|e| panic!("{e}"));
    (config, world)
}

/// One full step: the firmware's PD holding the nominal pose, physics, contact check.
fn full_step(config: &RobotConfig, world: &mut QuadrupedWorld) -> bool {
    let (q, qd) = world.joint_state();
    let target = JointTargets(config.nominal_joint_angles);
    let tau = host_sim::env::pd_gains(config).torques(&target, &JointState { q, qd });
    world.apply_torques_and_step(&tau.0);
    world.fallen() || world.foot_contacts()[0]
}

/// The default settings first, then the solver alternatives measured for `PHYSICS.md`.
fn settings_named() -> Vec<(String, PhysicsSettings)> {
    let base = PhysicsSettings::default();
    let name = |s: &PhysicsSettings| format!("{}it_{}pgs", s.solver_iterations, s.internal_pgs_iterations);
    let mut out = vec![(format!("default_{}", name(&base)), base)];
    for (iterations, pgs) in [(1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (4, 1)] {
        let s = PhysicsSettings { solver_iterations: iterations, internal_pgs_iterations: pgs, ..base };
        if s != base {
            out.push((name(&s), s));
        }
    }
    out
}

fn physics_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("full_step");
    group.throughput(Throughput::Elements(1));
    for robot in ["anymal", "aliengo"] {
        let mut variants = settings_named();
        if robot != "anymal" {
            variants.truncate(1);
        }
        // The retraining lever of `PHYSICS.md`: ground colliders on the feet only.
        variants.push(("feet_only".into(), PhysicsSettings::feet_only()));
        for (name, settings) in variants {
            let (config, mut world) = standing_world(robot, settings);
            // Settle onto the ground first so the benchmark measures standing contact.
            for _ in 0..400 {
                full_step(&config, &mut world);
            }
            group.bench_function(format!("{robot}/{name}"), |b| {
                b.iter(|| full_step(&config, &mut world));
            });
        }
    }
    group.finish();
}

criterion_group!(benches, physics_steps);
criterion_main!(benches);
