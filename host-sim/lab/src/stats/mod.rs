//! Statistics: the tests and summaries are the `report` crate's ([`report::stats`],
//! re-exported here); [`plateau`] (`host-sim plateau`) is the lab's.

pub use report::stats::*;

pub mod plateau;
