//! What the trainer needs from an environment: reset to a numbered episode start and step
//! with an action in network output units.

use firmware::obs::{NUM_JOINTS, OBS_DIM};

/// One control step's result (10 ms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskStep {
    /// The raw observation after the step (sensor units).
    pub obs: [f32; OBS_DIM],
    /// The step's reward (without the trainer's terminal reward).
    pub reward: f32,
    /// The robot fell: the episode ends here.
    pub fallen: bool,
    /// Forward velocity of the trunk, m/s (for progress reports).
    pub forward_velocity: f32,
}

/// An environment the trainer can drive (one per parallel env).
pub trait Task: Send {
    /// The environment's error.
    type Error: std::fmt::Display;
    /// Starts episode `k` (a deterministic start for each `k`); returns the raw observation.
    fn reset(&mut self, k: u64) -> Result<[f32; OBS_DIM], Self::Error>;
    /// One control step with the network's (sampled) action `a`, in output units.
    fn step(&mut self, a: &[f32; NUM_JOINTS]) -> TaskStep;
}
