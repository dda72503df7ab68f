//! The mask trainer's learning curve: one CSV row per iteration, written atomically.

use super::trainer::MaskFigures;
#[cfg(test)]
use super::trainer::StarIterationStats;
use super::update::StarUpdateStats;
pub use crate::onpolicy::curves::{csv, write_csv};
use crate::onpolicy::rollout::OwnColumns;

/// The CSV header (units: velocity m/s, entropy nats, times s, rates per control step).
pub const HEADER: &str = "iteration,victim_reward,victim_velocity_mps,fall_rate,mask_entropy_nats,mask_selected_fraction,env_steps_per_s,sim_s,update_s,surrogate,update_entropy_nats,value_loss,mask_grad_norm";

impl OwnColumns for MaskFigures {
    const HEADER: &'static str = HEADER;
}

crate::columns!(StarUpdateStats [surrogate, entropy, value_loss, mask_grad_norm]);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_iteration_with_every_column() {
        let row = StarIterationStats { iteration: 1, victim_reward: 0.5, ..StarIterationStats::default() };
        crate::onpolicy::checks::assert_one_csv_row(row);
    }
}
