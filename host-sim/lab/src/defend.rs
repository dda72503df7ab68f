//! The defense: training is the learning crate's ([`learning::defend`], re-exported here);
//! [`eval`] (`host-sim defend-eval`, original vs defended under every attack row) is the
//! lab's.

pub use learning::defend::*;

pub mod adaptive;
pub mod eval;
