//! Learning curves: one CSV row per iteration.

use std::fmt::Write as _;
use std::path::Path;

use super::error::PpoError;
use super::trainer::IterationStats;

/// The CSV header (units: velocity m/s, times s, rates per control step).
pub const HEADER: &str = "iteration,mean_reward,forward_velocity_mps,fall_rate,lr,mean_std,env_steps_per_s,sim_s,update_s,surrogate,value_loss,kl,grad_norm";

/// One iteration's row of a learning curve (the victim and the STAR mask trainers share the
/// CSV writing; each says what its columns are).
pub trait CurveRow {
    /// The CSV header.
    const HEADER: &'static str;
    /// Appends this row (no newline) to `out`.
    fn write_row(&self, out: &mut String);
}

/// The CSV text of a learning curve.
pub fn csv<R: CurveRow>(history: &[R]) -> String {
    let mut s = String::from(R::HEADER);
    s.push('\n');
    for h in history {
        h.write_row(&mut s);
        s.push('\n');
    }
    s
}

/// Writes the CSV atomically.
pub fn write_csv<R: CurveRow>(path: &Path, history: &[R]) -> Result<(), PpoError> {
    plant::image_io::write_atomic(path, csv(history).as_bytes())
        .map_err(|source| PpoError::Io { path: path.into(), source })
}

impl CurveRow for IterationStats {
    const HEADER: &'static str = HEADER;
    fn write_row(&self, s: &mut String) {
        let (h, u) = (self, &self.update);
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            h.iteration,
            h.mean_reward,
            h.forward_velocity,
            h.fall_rate,
            h.lr,
            h.mean_std,
            h.steps_per_s,
            h.sim_s,
            h.update_s,
            u.surrogate,
            u.value_loss,
            u.kl,
            u.grad_norm
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_iteration() {
        let h = [IterationStats { iteration: 1, mean_reward: 0.5, ..IterationStats::default() }];
        let c = csv(&h);
        assert_eq!(c.lines().count(), 2);
        assert!(c.lines().nth(1).unwrap().starts_with("1,0.5,"));
        assert_eq!(c.lines().nth(1).unwrap().split(',').count(), HEADER.split(',').count());
    }
}
