//! The victim's 34-value observation, its index groups and human-readable labels.
//!
//! Order (the paper's RaiSim `rsg_anymal` environment):
//!
//! | index | group | unit |
//! |---|---|---|
//! | 0 | body height | m |
//! | 1..4 | world z-axis in the body frame ((0,0,1) upright) | - |
//! | 4..16 | joint angles, leg by leg (hip, thigh, calf) | rad |
//! | 16..19 | body-frame linear velocity | m/s |
//! | 19..22 | body-frame angular velocity | rad/s |
//! | 22..34 | joint velocities, leg by leg (hip, thigh, calf) | rad/s |
//!
//! Leg order is a property of the robot ([`LegLayout`]): ANYmal lists LF, RF, LH, RH;
//! Aliengo lists FR, FL, RR, RL.

use core::fmt;
use core::ops::Range;

use crate::pod::F32Pod;

/// Number of observation values.
pub const OBS_DIM: usize = 34;
/// Number of actuated joints.
pub const NUM_JOINTS: usize = 12;
/// Number of legs.
pub const NUM_LEGS: usize = 4;
/// Joints per leg (hip, thigh, calf).
pub const JOINTS_PER_LEG: usize = 3;

/// Index ranges of the observation groups.
pub mod idx {
    use core::ops::Range;
    /// Body height (m).
    pub const HEIGHT: usize = 0;
    /// World z-axis expressed in the body frame.
    pub const GRAVITY: Range<usize> = 1..4;
    /// Joint angles (rad).
    pub const JOINT_POS: Range<usize> = 4..16;
    /// Body-frame linear velocity (m/s).
    pub const LIN_VEL: Range<usize> = 16..19;
    /// Body-frame angular velocity (rad/s).
    pub const ANG_VEL: Range<usize> = 19..22;
    /// Joint velocities (rad/s).
    pub const JOINT_VEL: Range<usize> = 22..34;
    /// The body-state dimensions (everything that is not a joint): height, z-axis, velocities.
    pub const BODY: [usize; 10] = [0, 1, 2, 3, 16, 17, 18, 19, 20, 21];
}

/// A raw (un-normalised) observation in sensor units, in the order of the module table.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Observation {
    /// Body (trunk) height above the ground (m).
    pub height: f32,
    /// World z-axis in the body frame (unit vector, (0,0,1) upright).
    pub up_in_body: [f32; 3],
    /// Joint angles (rad), in the robot's joint order.
    pub joint_pos: [f32; NUM_JOINTS],
    /// Body-frame linear velocity (m/s).
    pub lin_vel: [f32; 3],
    /// Body-frame angular velocity (rad/s).
    pub ang_vel: [f32; 3],
    /// Joint velocities (rad/s), in the robot's joint order.
    pub joint_vel: [f32; NUM_JOINTS],
}
crate::impl_f32_pod!(Observation => f32, [f32; 3], [f32; 12], [f32; 3], [f32; 3], [f32; 12]);

impl Observation {
    /// The 34 values in observation order.
    pub fn as_array(&self) -> &[f32; OBS_DIM] {
        // The pod cast cannot fail: `Observation::LEN == OBS_DIM` (checked at compile time).
        const { assert!(<Observation as F32Pod>::LEN == OBS_DIM) };
        match <[f32; OBS_DIM]>::from_flat(self.as_flat()) {
            Some(a) => a,
            None => &[0.0; OBS_DIM], // unreachable by the const assertion
        }
    }

    /// Builds an observation from 34 values in observation order.
    pub fn from_array(values: &[f32; OBS_DIM]) -> Self {
        let mut obs = Self::default();
        obs.as_flat_mut().copy_from_slice(values);
        obs
    }

    /// The joint angles and velocities the servo loop needs.
    pub fn joint_state(&self) -> JointState {
        JointState { q: self.joint_pos, qd: self.joint_vel }
    }
}

/// Joint angles (rad) and velocities (rad/s) in the robot's joint order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointState {
    /// Joint angles (rad).
    pub q: [f32; NUM_JOINTS],
    /// Joint velocities (rad/s).
    pub qd: [f32; NUM_JOINTS],
}

/// An observation after the policy's normalisation `(o - mean) / sqrt(var + 1e-8)`:
/// what the network sees, and the space in which attack budgets are measured by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormObs(pub [f32; OBS_DIM]);

/// A perturbation of the normalised observation (normalised units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation(pub [f32; OBS_DIM]);

impl Perturbation {
    /// No perturbation.
    pub const ZERO: Self = Self([0.0; OBS_DIM]);

    /// L-infinity norm (normalised units).
    pub fn linf(&self) -> f32 {
        self.0.iter().fold(0.0f32, |m, v| m.max(libm::fabsf(*v)))
    }

    /// L2 norm (normalised units).
    pub fn l2(&self) -> f32 {
        libm::sqrtf(self.0.iter().map(|v| v * v).sum())
    }
}

impl NormObs {
    /// `self + eta`, value by value.
    pub fn perturbed(&self, eta: &Perturbation) -> Self {
        let mut out = *self;
        for (o, e) in out.0.iter_mut().zip(eta.0.iter()) {
            *o += *e;
        }
        out
    }
}

/// A leg, by where it is on the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Leg {
    /// Front left.
    FrontLeft,
    /// Front right.
    FrontRight,
    /// Hind (rear) left.
    HindLeft,
    /// Hind (rear) right.
    HindRight,
}

impl Leg {
    /// Short name as used in reports: FL, FR, HL, HR.
    pub const fn short(self) -> &'static str {
        match self {
            Leg::FrontLeft => "FL",
            Leg::FrontRight => "FR",
            Leg::HindLeft => "HL",
            Leg::HindRight => "HR",
        }
    }

    /// Long name, e.g. "front-left".
    pub const fn long(self) -> &'static str {
        match self {
            Leg::FrontLeft => "front-left",
            Leg::FrontRight => "front-right",
            Leg::HindLeft => "hind-left",
            Leg::HindRight => "hind-right",
        }
    }
}

/// A joint within a leg.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegJoint {
    /// Hip abduction/adduction (ANYmal HAA), about the body x-axis.
    Hip = 0,
    /// Hip flexion/extension (ANYmal HFE), about the y-axis.
    Thigh = 1,
    /// Knee flexion/extension (ANYmal KFE), about the y-axis.
    Calf = 2,
}

impl LegJoint {
    /// All three, in joint order.
    pub const ALL: [LegJoint; 3] = [LegJoint::Hip, LegJoint::Thigh, LegJoint::Calf];

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            LegJoint::Hip => "hip",
            LegJoint::Thigh => "thigh",
            LegJoint::Calf => "calf",
        }
    }
}

/// One of three Cartesian axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// x (forward in the body frame).
    X,
    /// y (left).
    Y,
    /// z (up).
    Z,
}

impl Axis {
    const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];
    const fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
        }
    }
}

/// What one observation dimension means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsDim {
    /// Body height.
    Height,
    /// A component of the world z-axis in the body frame.
    UpInBody(Axis),
    /// A joint angle.
    JointAngle(Leg, LegJoint),
    /// A component of the body-frame linear velocity.
    LinVel(Axis),
    /// A component of the body-frame angular velocity.
    AngVel(Axis),
    /// A joint velocity.
    JointVel(Leg, LegJoint),
}

impl ObsDim {
    /// The leg this dimension belongs to, or `None` for body state.
    pub fn leg(self) -> Option<Leg> {
        match self {
            ObsDim::JointAngle(l, _) | ObsDim::JointVel(l, _) => Some(l),
            _ => None,
        }
    }
}

impl fmt::Display for ObsDim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ObsDim::Height => f.write_str("body height"),
            ObsDim::UpInBody(a) => write!(f, "up-axis {}", a.name()),
            ObsDim::JointAngle(l, j) => write!(f, "{} {} angle", l.short(), j.name()),
            ObsDim::LinVel(a) => write!(f, "lin vel {}", a.name()),
            ObsDim::AngVel(a) => write!(f, "ang vel {}", a.name()),
            ObsDim::JointVel(l, j) => write!(f, "{} {} vel", l.short(), j.name()),
        }
    }
}

/// The robot's leg order: which leg each group of three joints belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LegLayout {
    /// Legs in joint order: joints `3k..3k+3` belong to `legs[k]`.
    pub legs: [Leg; NUM_LEGS],
}

impl LegLayout {
    /// ANYmal (RaiSim order): LF, RF, LH, RH.
    pub const ANYMAL: Self = Self { legs: [Leg::FrontLeft, Leg::FrontRight, Leg::HindLeft, Leg::HindRight] };
    /// Aliengo (Unitree order): FR, FL, RR, RL.
    pub const ALIENGO: Self = Self { legs: [Leg::FrontRight, Leg::FrontLeft, Leg::HindRight, Leg::HindLeft] };

    /// The joint index (0..12) of `joint` on `leg`, or `None` if the layout lacks the leg.
    pub fn joint_index(&self, leg: Leg, joint: LegJoint) -> Option<usize> {
        let slot = self.legs.iter().position(|l| *l == leg)?;
        Some(slot * JOINTS_PER_LEG + joint as usize)
    }

    /// The six observation indices of a leg: three angles, then three velocities.
    pub fn leg_dims(&self, leg: Leg) -> Option<[usize; 6]> {
        let base = self.joint_index(leg, LegJoint::Hip)?;
        let (p, v) = (idx::JOINT_POS.start + base, idx::JOINT_VEL.start + base);
        Some([p, p + 1, p + 2, v, v + 1, v + 2])
    }

    /// What observation dimension `i` means; `None` for `i >= 34`.
    pub fn describe(&self, i: usize) -> Option<ObsDim> {
        let joint = |r: Range<usize>| {
            let j = i - r.start;
            (self.legs[j / JOINTS_PER_LEG], LegJoint::ALL[j % JOINTS_PER_LEG])
        };
        Some(match i {
            idx::HEIGHT => ObsDim::Height,
            1..=3 => ObsDim::UpInBody(Axis::ALL[i - 1]),
            4..=15 => {
                let (l, j) = joint(idx::JOINT_POS);
                ObsDim::JointAngle(l, j)
            }
            16..=18 => ObsDim::LinVel(Axis::ALL[i - 16]),
            19..=21 => ObsDim::AngVel(Axis::ALL[i - 19]),
            22..=33 => {
                let (l, j) = joint(idx::JOINT_VEL);
                ObsDim::JointVel(l, j)
            }
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observation_fields_are_in_documented_order() {
        let mut values = [0.0f32; OBS_DIM];
        for (i, v) in values.iter_mut().enumerate() {
            *v = i as f32;
        }
        let obs = Observation::from_array(&values);
        assert_eq!(obs.height, 0.0);
        assert_eq!(obs.up_in_body, [1.0, 2.0, 3.0]);
        assert_eq!(obs.joint_pos[0], 4.0);
        assert_eq!(obs.lin_vel, [16.0, 17.0, 18.0]);
        assert_eq!(obs.ang_vel, [19.0, 20.0, 21.0]);
        assert_eq!(obs.joint_vel[11], 33.0);
        assert_eq!(obs.as_array(), &values);
    }

    #[test]
    fn labels_follow_the_robot_leg_order() {
        let a = LegLayout::ANYMAL;
        assert_eq!(a.describe(4), Some(ObsDim::JointAngle(Leg::FrontLeft, LegJoint::Hip)));
        let g = LegLayout::ALIENGO;
        assert_eq!(g.describe(4), Some(ObsDim::JointAngle(Leg::FrontRight, LegJoint::Hip)));
        assert_eq!(g.leg_dims(Leg::FrontLeft), Some([7, 8, 9, 25, 26, 27]));
        assert_eq!(a.describe(33), Some(ObsDim::JointVel(Leg::HindRight, LegJoint::Calf)));
        assert_eq!(a.describe(34), None);
    }

    #[test]
    fn every_dimension_has_exactly_one_label() {
        let layout = LegLayout::ANYMAL;
        let mut leg_dims = 0;
        for i in 0..OBS_DIM {
            let d = layout.describe(i).unwrap();
            if d.leg().is_some() {
                leg_dims += 1;
            } else {
                assert!(idx::BODY.contains(&i), "{i} {d}");
            }
        }
        assert_eq!(leg_dims + idx::BODY.len(), OBS_DIM);
    }
}
