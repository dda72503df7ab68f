//! Learning curves: one CSV row per iteration, for every learner. A learner's row type says
//! what its columns are ([`CurveRow`], or [`FloatRow`] through [`crate::float_row!`]).

use std::fmt::Write as _;
use std::path::Path;

use crate::ppo::PpoError;

/// One iteration's row of a learning curve (every learner shares the CSV writing; each says
/// what its columns are).
pub trait CurveRow {
    /// The CSV header.
    const HEADER: &'static str;
    /// Appends this row (no newline) to `out`.
    fn write_row(&self, out: &mut String);
}

/// A learning-curve row that is its iteration and a fixed list of f32 columns, in the order
/// of its CSV header; checkpoints store the row in the same order
/// ([`crate::ppo::checkpoint::write_float_row`]).
pub trait FloatRow: Sized {
    /// The CSV header.
    const HEADER: &'static str;
    /// The number of f32 columns.
    const FLOATS: usize;
    /// Iteration number, from 1.
    fn iteration(&self) -> u64;
    /// The f32 columns, in the header's order.
    fn floats(&self) -> Vec<f32>;
    /// The row of `iteration` with the columns `f` ([`FloatRow::FLOATS`] of them).
    fn from_floats(iteration: u64, f: &[f32]) -> Self;
}

impl<R: FloatRow> CurveRow for R {
    const HEADER: &'static str = <R as FloatRow>::HEADER;
    fn write_row(&self, s: &mut String) {
        let _ = write!(s, "{}", self.iteration());
        for v in self.floats() {
            let _ = write!(s, ",{v}");
        }
    }
}

/// A fixed group of f32 columns of a curve row (a learner's own figures, an update's
/// losses), in header order; the CSV and the checkpoints store them in that order.
pub trait Columns: Sized {
    /// The number of columns.
    const N: usize;
    /// The columns, in order.
    fn columns(&self) -> Vec<f32>;
    /// The group from the next `N` values of `next`, in order.
    fn from_columns(next: &mut dyn FnMut() -> f32) -> Self;
}

/// Implements [`Columns`] for a struct of the f32 fields `fields`, in that order.
#[macro_export]
macro_rules! columns {
    ($ty:ident [$($field:ident),*]) => {
        impl $crate::onpolicy::curves::Columns for $ty {
            const N: usize = [$(stringify!($field),)*].len();
            fn columns(&self) -> Vec<f32> {
                vec![$(self.$field,)*]
            }
            fn from_columns(next: &mut dyn FnMut() -> f32) -> Self {
                $ty { $($field: next(),)* }
            }
        }
    };
}

/// Implements [`FloatRow`] for a row type with an `iteration` field, the f32 fields
/// `fields`, and an `update` struct of f32 fields `update_fields`, stored in that order; the
/// order is written once, for both directions.
#[macro_export]
macro_rules! float_row {
    ($row:ident, $header:expr, [$($field:ident),*], $update:ident: $update_ty:ident [$($ufield:ident),*]) => {
        impl $crate::onpolicy::curves::FloatRow for $row {
            const HEADER: &'static str = $header;
            const FLOATS: usize = [$(stringify!($field),)* $(stringify!($ufield),)*].len();
            fn iteration(&self) -> u64 {
                self.iteration
            }
            fn floats(&self) -> Vec<f32> {
                vec![$(self.$field,)* $(self.$update.$ufield,)*]
            }
            fn from_floats(iteration: u64, f: &[f32]) -> Self {
                let mut cells = f.iter().copied();
                let mut next = || cells.next().unwrap_or(0.0);
                $row { iteration, $($field: next(),)* $update: $update_ty { $($ufield: next(),)* } }
            }
        }
    };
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
