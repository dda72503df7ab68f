//! The motors, as the plant applies them (`robot.toml` `[actuator]`): what torque a joint
//! receives for the controller's command at the joint's speed, and what the rotor adds to
//! the joint's inertia. The firmware keeps its own effort clamp; the speed-dependent
//! envelope belongs to the motor, so it lives here.
//!
//! - `ideal`: the command, clamped to `control.torque_limits`, at any speed; no friction,
//!   no rotor inertia. The plant the shipped victims were trained on.
//! - `dc-motor`: a DC motor's torque-speed line (saturation torque, effort limit, velocity
//!   limit; Isaac Lab's `DCMotor`, except that past the velocity limit the motor brakes
//!   rather than coasts), viscous and Coulomb joint friction, and the armature (the
//!   rotor's inertia reflected through the gearbox, `J_rotor * ratio^2`) added to the
//!   joint's child body about the joint axis.

use rapier3d::dynamics::MassProperties;
use rapier3d::math::{Matrix, Vector};

use firmware::obs::NUM_JOINTS;

/// Joint speed below which Coulomb friction ramps linearly from 0 (rad/s): a sign that flips
/// at zero speed would chatter at the 400 Hz step (and stiffen the explicit integration).
pub const COULOMB_RAMP: f32 = 0.1;

/// Which motor model the plant applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActuatorModel {
    /// The command, clamped to the torque limit, at any speed.
    Ideal,
    /// [`DcMotor`].
    DcMotor,
}

impl ActuatorModel {
    /// The `robot.toml` name (`"ideal"`, `"dc-motor"`).
    pub const fn name(self) -> &'static str {
        match self {
            ActuatorModel::Ideal => "ideal",
            ActuatorModel::DcMotor => "dc-motor",
        }
    }

    /// The model a `robot.toml` name names.
    pub fn parse(name: &str) -> Option<Self> {
        [ActuatorModel::Ideal, ActuatorModel::DcMotor].into_iter().find(|m| m.name() == name)
    }
}

/// Per-joint DC motor parameters (`[actuator.dc_motor]`), in `joints` order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DcMotor {
    /// Stall (peak) torque of the torque-speed line, N m (> 0).
    pub saturation_torque: [f32; NUM_JOINTS],
    /// Continuous torque limit, N m (> 0).
    pub effort_limit: [f32; NUM_JOINTS],
    /// Speed at which the drive torque in the direction of motion reaches zero, rad/s (> 0).
    pub velocity_limit: [f32; NUM_JOINTS],
    /// Reflected rotor inertia about the joint axis, kg m^2 (>= 0).
    pub armature: [f32; NUM_JOINTS],
    /// Viscous joint friction, N m s / rad (>= 0).
    pub viscous_friction: [f32; NUM_JOINTS],
    /// Coulomb joint friction, N m (>= 0).
    pub coulomb_friction: [f32; NUM_JOINTS],
}

impl DcMotor {
    /// The torque the motor of joint `j` gives for `command` (N m) at joint speed `qd`
    /// (rad/s): `command` clipped to `[clip(s (-1 - qd / v), -e, e), clip(s (1 - qd / v),
    /// -e, e)]` (`s` saturation torque, `e` effort limit, `v` velocity limit), the DC motor's
    /// torque-speed line at full supply voltage in both directions. At `qd = v` nothing
    /// drives further in `+`, at `qd = -v` nothing in `-`; braking is always possible.
    /// Beyond the limit the line goes negative: the back-EMF exceeds the supply and the motor
    /// brakes even under a full forward command, at most at the effort limit.
    ///
    /// Isaac Lab's `DCMotor` clips the bound at zero instead (the motor coasts past its
    /// limit). With that, the hind knees of a gait trained on it free-wheeled at up to 1.8x
    /// their limit, whipped by the swinging thigh (`host-sim plant`, issue 14); the line
    /// itself keeps them near it. A NaN command or speed gives 0.
    pub fn drive_torque(&self, j: usize, command: f32, qd: f32) -> f32 {
        let (s, e, v) = (self.saturation_torque[j], self.effort_limit[j], self.velocity_limit[j]);
        if command.is_nan() || qd.is_nan() {
            return 0.0;
        }
        let hi = (s * (1.0 - qd / v)).clamp(-e, e);
        let lo = (s * (-1.0 - qd / v)).clamp(-e, e);
        command.max(lo).min(hi)
    }

    /// Joint friction of joint `j` at speed `qd` (rad/s), N m, opposing the motion:
    /// `-b qd - c clamp(qd / COULOMB_RAMP, -1, 1)`. A NaN speed gives 0.
    pub fn friction_torque(&self, j: usize, qd: f32) -> f32 {
        if qd.is_nan() {
            return 0.0;
        }
        let ramp = (qd / COULOMB_RAMP).clamp(-1.0, 1.0);
        -self.viscous_friction[j] * qd - self.coulomb_friction[j] * ramp
    }

    /// What joint `j` receives: the drive torque plus the friction, N m.
    pub fn joint_torque(&self, j: usize, command: f32, qd: f32) -> f32 {
        self.drive_torque(j, command, qd) + self.friction_torque(j, qd)
    }
}

/// The motors of a robot (`[actuator]`): the active model, and the DC motor parameters when
/// the file has them (documented even while `ideal` is active).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuators {
    /// The model the plant applies.
    pub model: ActuatorModel,
    /// `[actuator.dc_motor]`, present whenever `model` is [`ActuatorModel::DcMotor`].
    pub dc_motor: Option<DcMotor>,
}

impl Default for Actuators {
    /// `ideal`, no DC motor parameters.
    fn default() -> Self {
        Self { model: ActuatorModel::Ideal, dc_motor: None }
    }
}

impl Actuators {
    /// The DC motor the plant applies, `None` for `ideal`.
    pub fn active_dc_motor(&self) -> Option<&DcMotor> {
        match self.model {
            ActuatorModel::Ideal => None,
            ActuatorModel::DcMotor => self.dc_motor.as_ref(),
        }
    }
}

/// `mass` (a body's mass properties in its frame) with `armature` (kg m^2) added about the
/// unit `axis` (body frame) through the centre of mass: a rotor spinning with the joint
/// adds `armature` to the body's inertia about that axis and nothing else (no mass).
/// (Parry re-diagonalises the sum; robot bodies have distinct principal inertias, where that
/// is exact to rounding: `armature_adds_inertia_about_the_joint_axis_only`. With repeated
/// principal values its frame came out wrong in testing, so the pendulum test avoids them.)
pub fn with_armature(mass: &MassProperties, axis: Vector, armature: f32) -> MassProperties {
    let a = axis.normalize_or_zero();
    let rotor = Matrix::from_cols(a * a.x, a * a.y, a * a.z) * armature;
    MassProperties::with_inertia_matrix(
        mass.local_com,
        mass.mass(),
        mass.reconstruct_inertia_matrix() + rotor,
    )
}

#[cfg(test)]
mod tests {
    use rapier3d::prelude::*;

    use super::*;
    use crate::sim::assembly::GRAVITY;
    use crate::sim::joint_math::joint_angle;
    use crate::sim::settings::PhysicsSettings;

    fn motor() -> DcMotor {
        DcMotor {
            saturation_torque: [120.0; NUM_JOINTS],
            effort_limit: [80.0; NUM_JOINTS],
            velocity_limit: [15.0; NUM_JOINTS],
            armature: [0.0; NUM_JOINTS],
            viscous_friction: [0.0; NUM_JOINTS],
            coulomb_friction: [0.0; NUM_JOINTS],
        }
    }

    #[test]
    fn motor_at_its_velocity_limit_gives_zero_drive_torque_in_that_direction() {
        let m = motor();
        for j in 0..NUM_JOINTS {
            assert_eq!(m.drive_torque(j, 80.0, 15.0), 0.0, "no drive along +qd at +v");
            assert_eq!(m.drive_torque(j, -80.0, -15.0), 0.0, "no drive along -qd at -v");
            let beyond = 120.0 * (1.0 - 20.0 / 15.0);
            assert!((m.drive_torque(j, 500.0, 20.0) - beyond).abs() < 1e-4, "beyond it the motor brakes");
            assert!((m.drive_torque(j, -500.0, -20.0) + beyond).abs() < 1e-4, "in both directions");
            assert_eq!(m.drive_torque(j, 500.0, 60.0), -80.0, "braking at most at the effort limit");
            assert_eq!(m.drive_torque(j, -80.0, 15.0), -80.0, "braking at +v: the full effort");
            assert_eq!(m.drive_torque(j, 80.0, -15.0), 80.0, "braking at -v: the full effort");
        }
        // Between: the line s (1 - qd / v), under the effort limit.
        assert_eq!(m.drive_torque(0, 80.0, 0.0), 80.0);
        assert!((m.drive_torque(0, 200.0, 7.5) - 60.0).abs() < 1e-4);
        assert_eq!(m.drive_torque(0, f32::NAN, 1.0), 0.0);
        assert_eq!(m.drive_torque(0, 10.0, f32::NAN), 0.0);
    }

    #[test]
    fn friction_opposes_motion_and_ramps_through_zero() {
        let mut m = motor();
        m.viscous_friction = [0.5; NUM_JOINTS];
        m.coulomb_friction = [0.2; NUM_JOINTS];
        assert_eq!(m.friction_torque(0, 0.0), 0.0);
        assert!((m.friction_torque(0, 2.0) - (-1.0 - 0.2)).abs() < 1e-6);
        assert!((m.friction_torque(0, -2.0) - (1.0 + 0.2)).abs() < 1e-6);
        assert!((m.friction_torque(0, 0.05) - (-0.025 - 0.1)).abs() < 1e-6);
        assert_eq!(m.friction_torque(0, f32::NAN), 0.0);
    }

    /// A pendulum (a 1 kg body whose centre of mass hangs `l` below a revolute joint to a
    /// fixed body) released from a small angle in rapier at the plant's settings; returns the
    /// mean period over its first oscillations, s.
    fn pendulum_period(com_inertia: f32, l: f32, armature: f32) -> f32 {
        let settings = PhysicsSettings::default();
        let mut w = PhysicsWorld::new();
        w.gravity = Vector::new(0.0, 0.0, -GRAVITY);
        w.integration_parameters = settings.integration_parameters();
        let axis = Vector::X;
        // Distinct principal inertias (the swing axis is x).
        let mass = MassProperties::new(Vector::ZERO, 1.0, Vector::new(com_inertia, 0.003, 0.004));
        let fixed = w.bodies.insert(RigidBodyBuilder::fixed().build());
        let theta0 = 0.05f32;
        let pivot = Vector::new(0.0, 0.0, 1.0);
        let start = Pose::from_parts(
            pivot + Rotation::from_rotation_x(theta0) * Vector::new(0.0, 0.0, -l),
            Rotation::from_rotation_x(theta0),
        );
        let bob = w.bodies.insert(
            RigidBodyBuilder::dynamic()
                .additional_mass_properties(with_armature(&mass, axis, armature))
                .pose(start)
                .can_sleep(false)
                .build(),
        );
        let frame_in_parent = Pose::from_translation(pivot);
        let frame_in_child = Pose::from_translation(Vector::new(0.0, 0.0, l));
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(frame_in_parent)
            .local_frame2(frame_in_child)
            .build();
        w.impulse_joints.insert(fixed, bob, joint, true);
        let angle = |w: &PhysicsWorld| {
            let b = &w.bodies[bob];
            joint_angle(&frame_in_parent, &(*b.position() * frame_in_child))
        };
        let dt = settings.integration_parameters().dt;
        let mut crossings = Vec::new();
        let mut last = angle(&w);
        for step in 1..4000 {
            w.step();
            let a = angle(&w);
            if last > 0.0 && a <= 0.0 {
                // Downward zero crossing, interpolated within the step.
                crossings.push((step as f32 - 1.0 + last / (last - a)) * dt);
            }
            last = a;
        }
        assert!(crossings.len() >= 3, "{crossings:?}");
        (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f32
    }

    #[test]
    fn armature_adds_inertia_about_the_joint_axis_only() {
        // A tilted body inertia (distinct principal values, as every robot body has) and a
        // tilted axis: the tensor gains exactly I_a a a^T.
        let r = Rotation::from_euler(rapier3d::glamx::EulerRot::ZYX, 0.3, -0.2, 0.5);
        let mass = MassProperties::with_principal_inertia_frame(
            Vector::new(0.01, -0.02, 0.03),
            1.3,
            Vector::new(0.002, 0.005, 0.009),
            r,
        );
        let axis = Vector::new(0.2, 0.9, -0.1).normalize();
        let added = with_armature(&mass, axis, 0.04);
        let want = mass.reconstruct_inertia_matrix()
            + Matrix::from_cols(axis * axis.x, axis * axis.y, axis * axis.z) * 0.04;
        let got = added.reconstruct_inertia_matrix();
        for (g, w) in got.to_cols_array().iter().zip(want.to_cols_array()) {
            assert!((g - w).abs() < 1e-5, "{got:?} vs {want:?}");
        }
        assert_eq!((added.mass(), added.local_com), (mass.mass(), mass.local_com));
    }

    #[test]
    fn armature_changes_the_pendulum_period_as_the_formula_says() {
        // T = 2 pi sqrt((I_com + m l^2 + I_a) / (m g l)), m = 1 kg.
        let (i_com, l) = (0.002f32, 0.2f32);
        let formula = |i_a: f32| std::f32::consts::TAU * ((i_com + l * l + i_a) / (GRAVITY * l)).sqrt();
        for i_a in [0.0f32, 0.02, 0.06] {
            let t = pendulum_period(i_com, l, i_a);
            let want = formula(i_a);
            assert!((t - want).abs() / want < 0.01, "armature {i_a}: period {t} s, formula {want} s");
        }
        let ratio = pendulum_period(i_com, l, 0.06) / pendulum_period(i_com, l, 0.0);
        let want = formula(0.06) / formula(0.0);
        assert!((ratio - want).abs() / want < 0.005, "ratio {ratio} vs {want}");
    }
}
