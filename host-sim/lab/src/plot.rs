//! Figures: the drawing toolkit is the `report` crate's ([`report::plot`], re-exported here);
//! [`compare`] (`host-sim compare-curves`) is the lab's.

pub use report::plot::*;

pub mod compare;
