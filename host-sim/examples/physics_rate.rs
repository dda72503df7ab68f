//! Physics steps per second of one standing world, for `benches/peer/run.sh` (the MuJoCo
//! peer comparison): the physics bench's full step (the firmware's PD holding the nominal pose, physics,
//! fall and foot-contact check), 400 settling steps, then `STEPS` timed ones. Prints
//! `rapier <robot> <steps/s>`. Usage: `physics_rate ROBOT [STEPS] [feet-only]` (the last:
//! `PhysicsSettings::feet_only()` instead of the default settings).

use std::time::Instant;

use firmware::action::JointTargets;
use firmware::obs::JointState;
use host_sim::sim::{InitialState, PhysicsSettings, QuadrupedWorld};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let robot = args.next().unwrap_or_else(|| "anymal".into());
    let steps: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(20_000);
    let config = host_sim::robots::load_named(&robot)?;
    let settings = match args.next().as_deref() {
        Some("feet-only") => PhysicsSettings::feet_only(),
        Some(other) => return Err(format!("unknown setting {other}: feet-only or none").into()),
        None => PhysicsSettings::default(),
    };
    let mut world = QuadrupedWorld::with_settings(&config, config.robot_dir(), settings)?;
    world.reset(&InitialState::default())?;
    let gains = host_sim::env::pd_gains(&config);
    let step = |world: &mut QuadrupedWorld| {
        let (q, qd) = world.joint_state();
        let target = JointTargets(config.nominal_joint_angles);
        let tau = gains.torques(&target, &JointState { q, qd });
        world.apply_torques_and_step(&tau.0);
        world.fallen() || world.foot_contacts()[0]
    };
    for _ in 0..400 {
        step(&mut world);
    }
    let t0 = Instant::now();
    let mut touched = 0u32;
    for _ in 0..steps {
        touched += u32::from(step(&mut world));
    }
    let rate = f64::from(steps) / t0.elapsed().as_secs_f64();
    println!("rapier {robot} {rate:.0} steps/s (LF foot in contact on {touched} of {steps} steps)");
    Ok(())
}
