//! A small synthetic task for tests of the trainer: the first 12 observation values are a
//! random target; reward `1 - mean_j (a_j - target_j)^2`; a "fall" when that error exceeds
//! 8. A trainer whose gradient has the wrong sign makes the reward worse, not better.

use firmware::obs::{NUM_JOINTS, OBS_DIM};
use firmware::rng::FirmwareRng;

use super::task::{Task, TaskStep};

/// Error above which the synthetic robot "falls".
pub const FALL_ERROR: f32 = 8.0;

/// The tracking task (its own seeded RNG per episode).
#[derive(Clone, Debug)]
pub struct TrackingTask {
    rng: FirmwareRng,
    obs: [f32; OBS_DIM],
}

impl Default for TrackingTask {
    fn default() -> Self {
        Self { rng: FirmwareRng::seed_from_u64(0), obs: [0.0; OBS_DIM] }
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
    type Error = std::convert::Infallible;

    fn reset(&mut self, k: u64) -> Result<[f32; OBS_DIM], Self::Error> {
        self.rng = FirmwareRng::seed_from_u64(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x5eed);
        Ok(self.draw())
    }

    fn step(&mut self, a: &[f32; NUM_JOINTS]) -> TaskStep {
        let err = a.iter().zip(&self.obs).map(|(a, t)| (a - t) * (a - t)).sum::<f32>() / NUM_JOINTS as f32;
        let reward = 1.0 - err;
        TaskStep { obs: self.draw(), reward, fallen: err > FALL_ERROR, forward_velocity: reward }
    }
}
