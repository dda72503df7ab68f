//! The victim's learning curve: one CSV row per iteration ([`crate::onpolicy::curves`]).

pub use crate::onpolicy::curves::{csv, write_csv, CurveRow, FloatRow};

use super::trainer::IterationStats;
use super::update::UpdateStats;

/// The CSV header (units: velocity m/s, times s, rates per control step).
pub const HEADER: &str = "iteration,mean_reward,forward_velocity_mps,fall_rate,lr,mean_std,env_steps_per_s,sim_s,update_s,surrogate,value_loss,kl,grad_norm";

crate::float_row!(
    IterationStats,
    HEADER,
    [mean_reward, forward_velocity, fall_rate, lr, mean_std, steps_per_s, sim_s, update_s],
    update: UpdateStats [surrogate, value_loss, kl, grad_norm]
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_iteration() {
        let row = IterationStats { iteration: 1, mean_reward: 0.5, ..IterationStats::default() };
        crate::onpolicy::checks::assert_one_csv_row(row);
    }
}
