//! Sensor plausibility checks and the faults that put the controller in safe mode.

use crate::obs::{idx, JointState, Observation, NUM_JOINTS, OBS_DIM};

/// Plausibility bounds on raw sensor values; anything outside is a fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorBounds {
    /// Body height range (m).
    pub height: (f32, f32),
    /// Allowed range of the length of the measured up-axis (a unit vector when healthy).
    pub up_norm: (f32, f32),
    /// Largest joint angle magnitude (rad).
    pub joint_pos: f32,
    /// Largest joint velocity magnitude (rad/s).
    pub joint_vel: f32,
    /// Largest body linear velocity component (m/s).
    pub lin_vel: f32,
    /// Largest body angular velocity component (rad/s).
    pub ang_vel: f32,
}

impl Default for SensorBounds {
    /// Generous bounds for a 20-50 kg quadruped: they catch broken sensors, not hard motion.
    fn default() -> Self {
        Self {
            height: (-1.0, 5.0),
            up_norm: (0.8, 1.2),
            joint_pos: 4.0 * core::f32::consts::PI,
            joint_vel: 100.0,
            lin_vel: 20.0,
            ang_vel: 50.0,
        }
    }
}

/// Why the controller entered safe mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// Observation value `i` (observation index) is NaN or infinite.
    NonFiniteSensor(usize),
    /// Observation value `i` (observation index) is outside its [`SensorBounds`].
    SensorOutOfRange(usize),
    /// The policy produced a non-finite action for joint `j`.
    NonFiniteAction(usize),
    /// The attack produced a non-finite perturbation of dimension `i`.
    NonFinitePerturbation(usize),
    /// No new targets for longer than the configured age (servo ticks).
    StaleTargets,
    /// A tick earlier than the previous one.
    ClockWentBackwards,
    /// The sensor-consistency monitor, set to [`MonitorAction::SafeMode`], flagged a reading
    /// that disagrees with itself or with the previous tick's (observation index of the
    /// first flagged channel, [`Verdict::first_index`]).
    ///
    /// [`MonitorAction::SafeMode`]: crate::monitor::MonitorAction::SafeMode
    /// [`Verdict::first_index`]: crate::monitor::Verdict::first_index
    Inconsistent(usize),
}

impl SensorBounds {
    /// Checks a full observation.
    pub fn check_observation(&self, obs: &Observation) -> Result<(), Fault> {
        let v = obs.as_array();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Fault::NonFiniteSensor(i));
        }
        if !(self.height.0..=self.height.1).contains(&obs.height) {
            return Err(Fault::SensorOutOfRange(idx::HEIGHT));
        }
        let n2: f32 = obs.up_in_body.iter().map(|x| x * x).sum();
        let (lo, hi) = self.up_norm;
        if !(lo * lo..=hi * hi).contains(&n2) {
            return Err(Fault::SensorOutOfRange(idx::GRAVITY.start));
        }
        let limits = [(idx::LIN_VEL, self.lin_vel), (idx::ANG_VEL, self.ang_vel)];
        for (range, lim) in limits {
            if let Some(k) = v[range.clone()].iter().position(|x| x.abs() > lim) {
                return Err(Fault::SensorOutOfRange(range.start + k));
            }
        }
        self.check_joints(&obs.joint_state())
    }

    /// Checks joint angles and velocities (fault indices are observation indices).
    pub fn check_joints(&self, js: &JointState) -> Result<(), Fault> {
        let groups =
            [(&js.q, idx::JOINT_POS.start, self.joint_pos), (&js.qd, idx::JOINT_VEL.start, self.joint_vel)];
        for (values, base, lim) in groups {
            for (j, x) in values.iter().enumerate().take(NUM_JOINTS) {
                if !x.is_finite() {
                    return Err(Fault::NonFiniteSensor(base + j));
                }
                if x.abs() > lim {
                    return Err(Fault::SensorOutOfRange(base + j));
                }
            }
        }
        const { assert!(idx::JOINT_VEL.end == OBS_DIM) };
        Ok(())
    }
}
