//! A small synthetic task for tests of the trainer: the first 12 observation values are a
//! random target; reward `1 - mean_j (a_j - target_j)^2`; a "fall" when that error exceeds
//! 8. A trainer whose gradient has the wrong sign makes the reward worse, not better. The
//! action comes from the firmware controller's control tick, as on the robot (no plant, so
//! no servo; the up-vector bound is widened for the random observations).

use firmware::action::Torques;
use firmware::attack::Attack;
use firmware::controller::{ControllerConfig, Tick};
use firmware::obs::{Observation, NUM_JOINTS, OBS_DIM};
use firmware::pd::GainsError;
use firmware::rng::FirmwareRng;
use firmware::safety::SensorBounds;

use super::export::ActionMap;
use super::task::{Act, ControllerSlot, Task, TaskStep};

/// Error above which the synthetic robot "falls".
pub const FALL_ERROR: f32 = 8.0;

/// The synthetic task's controller could not be built.
#[derive(Debug, thiserror::Error)]
#[error("tracking task: unusable controller gains: {0:?}")]
pub struct TrackingError(GainsError);

/// The tracking task (its own seeded RNG per episode).
#[derive(Clone, Debug)]
pub struct TrackingTask {
    rng: FirmwareRng,
    obs: [f32; OBS_DIM],
    controller: ControllerSlot,
    /// Control steps since the reset (the controller's clock, 4 ticks each).
    steps: u64,
}

impl Default for TrackingTask {
    fn default() -> Self {
        let bounds = SensorBounds { up_norm: (0.0, 2.0), ..SensorBounds::default() };
        let config = ControllerConfig { bounds, ..ControllerConfig::paper(1.0) };
        Self {
            rng: FirmwareRng::seed_from_u64(0),
            obs: [0.0; OBS_DIM],
            controller: ControllerSlot::new(config),
            steps: 0,
        }
    }
}

impl TrackingTask {
    fn draw(&mut self) -> [f32; OBS_DIM] {
        for o in self.obs.iter_mut() {
            *o = self.rng.uniform_symmetric();
        }
        self.obs
    }
}

impl Task for TrackingTask {
    type Error = TrackingError;

    fn action_map(&self) -> ActionMap {
        ActionMap::new(&[0.0; NUM_JOINTS], 1.0)
    }

    fn reset(&mut self, k: u64) -> Result<[f32; OBS_DIM], Self::Error> {
        self.rng = FirmwareRng::seed_from_u64(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x5eed);
        self.controller.reset();
        self.steps = 0;
        Ok(self.draw())
    }

    fn step<A: Attack>(&mut self, act: Act<'_, '_, A>) -> Result<TaskStep, Self::Error> {
        let (now, obs) = (Tick(4 * self.steps), Observation::from_array(&self.obs));
        let control = self
            .controller
            .run(act.policy, act.exploration, |c| c.control_tick(now, &obs, act.attack, act.budget, act.rng))
            .map_err(TrackingError)?;
        self.steps += 1;
        let a = control.map(|c| c.action).unwrap_or_default().0;
        let err = a.iter().zip(&self.obs).map(|(a, t)| (a - t) * (a - t)).sum::<f32>() / NUM_JOINTS as f32;
        let reward = 1.0 - err;
        Ok(TaskStep {
            obs: self.draw(),
            reward,
            fallen: err > FALL_ERROR,
            safe_mode: false,
            forward_velocity: reward,
            torques: Torques::default(),
            control,
        })
    }
}
