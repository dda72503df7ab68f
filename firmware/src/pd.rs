//! The PD joint law, run at the physics rate (400 Hz) on the latest targets:
//! `tau = Kp (q_target - q) + Kd (0 - qd)`, clamped to per-joint limits. There is no
//! feedforward term: nothing in the product has a torque to feed forward (the policy's
//! targets carry the static load, as in the paper's RaiSim task), see the README.

use crate::action::{JointTargets, Torques};
use crate::obs::{JointState, NUM_JOINTS};

/// Per-joint gains and torque limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdGains {
    /// Proportional gain (N m / rad).
    pub kp: [f32; NUM_JOINTS],
    /// Derivative gain (N m s / rad).
    pub kd: [f32; NUM_JOINTS],
    /// Torque limit, symmetric (N m, > 0).
    pub torque_limit: [f32; NUM_JOINTS],
}

/// Why gains are unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GainsError {
    /// A gain of joint `j` is negative or not finite.
    BadGain(usize),
    /// The torque limit of joint `j` is not finite and positive.
    BadLimit(usize),
}

impl PdGains {
    /// The same gains and limit on every joint (the paper: Kp 100, Kd 1).
    pub const fn uniform(kp: f32, kd: f32, torque_limit: f32) -> Self {
        Self { kp: [kp; NUM_JOINTS], kd: [kd; NUM_JOINTS], torque_limit: [torque_limit; NUM_JOINTS] }
    }

    /// Checks gains are finite and non-negative and limits finite and positive.
    pub fn validate(&self) -> Result<(), GainsError> {
        for j in 0..NUM_JOINTS {
            let ok = |g: f32| g.is_finite() && g >= 0.0;
            if !ok(self.kp[j]) || !ok(self.kd[j]) {
                return Err(GainsError::BadGain(j));
            }
            if !(self.torque_limit[j].is_finite() && self.torque_limit[j] > 0.0) {
                return Err(GainsError::BadLimit(j));
            }
        }
        Ok(())
    }

    /// Clamps each torque to its limit; NaN becomes 0 (never sent to a motor), and so does
    /// every torque of a joint whose limit is not a positive number.
    pub fn clamp(&self, tau: &mut Torques) {
        for (t, lim) in tau.0.iter_mut().zip(&self.torque_limit) {
            *t = clamp_symmetric(*t, *lim);
        }
    }

    /// The PD law with zero velocity targets (N m).
    pub fn torques(&self, target: &JointTargets, joints: &JointState) -> Torques {
        let mut tau = Torques::default();
        for j in 0..NUM_JOINTS {
            let p = self.kp[j] * (target.0[j] - joints.q[j]);
            let d = self.kd[j] * (0.0 - joints.qd[j]);
            tau.0[j] = p + d;
        }
        self.clamp(&mut tau);
        tau
    }
}

/// `v` clamped to `[-limit, limit]`; NaN `v` or a limit that is not `>= 0` gives 0.
/// (Unlike `f32::clamp`, this cannot panic.)
pub fn clamp_symmetric(v: f32, limit: f32) -> f32 {
    if v.is_nan() || limit.is_nan() || limit < 0.0 {
        0.0
    } else if v > limit {
        limit
    } else if v < -limit {
        -limit
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_formula_and_clamp() {
        let g = PdGains::uniform(100.0, 1.0, 80.0);
        let mut t = JointTargets([0.0; 12]);
        t.0[0] = 0.1;
        t.0[1] = 2.0;
        let mut js = JointState::default();
        js.qd[0] = 3.0;
        js.q[2] = 1.0;
        let tau = g.torques(&t, &js);
        assert_eq!(tau.0[0], 100.0 * 0.1 - 3.0);
        assert_eq!(tau.0[1], 80.0, "clamped");
        assert_eq!(tau.0[2], -80.0, "clamped");
        assert_eq!(tau.0[3], 0.0, "no feedforward");
    }

    #[test]
    fn symmetric_clamp_never_panics_and_never_passes_nan() {
        assert_eq!(clamp_symmetric(5.0, 2.0), 2.0);
        assert_eq!(clamp_symmetric(-5.0, 2.0), -2.0);
        assert_eq!(clamp_symmetric(1.0, 2.0), 1.0);
        assert_eq!(clamp_symmetric(f32::NAN, 2.0), 0.0);
        assert_eq!(clamp_symmetric(1.0, f32::NAN), 0.0);
        assert_eq!(clamp_symmetric(1.0, -1.0), 0.0);
    }

    #[test]
    fn bad_gains_are_rejected() {
        let mut g = PdGains::uniform(100.0, 1.0, 80.0);
        assert!(g.validate().is_ok());
        g.kd[4] = f32::NAN;
        assert_eq!(g.validate(), Err(GainsError::BadGain(4)));
        g.kd[4] = 1.0;
        g.torque_limit[7] = 0.0;
        assert_eq!(g.validate(), Err(GainsError::BadLimit(7)));
    }
}
