//! The mask trainer's learning curve: one CSV row per iteration, written atomically.

use super::trainer::StarIterationStats;
use super::update::StarUpdateStats;
pub use crate::onpolicy::curves::{csv, write_csv};

/// The CSV header (units: velocity m/s, entropy nats, times s, rates per control step).
pub const HEADER: &str = "iteration,victim_reward,victim_velocity_mps,fall_rate,mask_entropy_nats,mask_selected_fraction,env_steps_per_s,sim_s,update_s,surrogate,update_entropy_nats,value_loss,mask_grad_norm";

// The mask trainer's rows, written (CSV and checkpoint) by the shared
// [`crate::ppo::curves`] codec.
crate::float_row!(
    StarIterationStats,
    HEADER,
    [victim_reward, victim_velocity, fall_rate, mask_entropy, mask_selected, steps_per_s, sim_s, update_s],
    update: StarUpdateStats [surrogate, entropy, value_loss, mask_grad_norm]
);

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
