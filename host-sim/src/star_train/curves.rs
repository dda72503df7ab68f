//! The mask trainer's learning curve: one CSV row per iteration, written atomically.

use std::fmt::Write as _;
use std::path::Path;

use super::trainer::StarIterationStats;
use crate::ppo::PpoError;

/// The CSV header (units: velocity m/s, entropy nats, times s, rates per control step).
pub const HEADER: &str = "iteration,victim_reward,victim_velocity_mps,fall_rate,mask_entropy_nats,mask_selected_fraction,env_steps_per_s,sim_s,update_s,surrogate,update_entropy_nats,value_loss,mask_grad_norm";

/// The CSV text of a learning curve.
pub fn csv(history: &[StarIterationStats]) -> String {
    let mut s = String::from(HEADER);
    s.push('\n');
    for h in history {
        let u = &h.update;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            h.iteration,
            h.victim_reward,
            h.victim_velocity,
            h.fall_rate,
            h.mask_entropy,
            h.mask_selected,
            h.steps_per_s,
            h.sim_s,
            h.update_s,
            u.surrogate,
            u.entropy,
            u.value_loss,
            u.mask_grad_norm
        );
    }
    s
}

/// Writes the CSV atomically.
pub fn write_csv(path: &Path, history: &[StarIterationStats]) -> Result<(), PpoError> {
    crate::image_io::write_atomic(path, csv(history).as_bytes())
        .map_err(|source| PpoError::Io { path: path.into(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_iteration_with_every_column() {
        let h = [StarIterationStats { iteration: 1, victim_reward: 0.5, ..StarIterationStats::default() }];
        let c = csv(&h);
        assert_eq!(c.lines().count(), 2);
        assert!(c.lines().nth(1).unwrap().starts_with("1,0.5,"));
        assert_eq!(c.lines().nth(1).unwrap().split(',').count(), HEADER.split(',').count());
    }
}
