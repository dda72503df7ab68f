//! Figures and statistics, knowing nothing of robots or the command line: [`plot`] (PNG
//! figures: line panels, box plots, heat maps, a trainer's learning-curve CSV) and [`stats`]
//! (mean and SD, paired t-test, Wilcoxon signed-rank, Kendall's tau-b). The trainers draw
//! their curves with it and the lab its tables' figures and tests. It depends on the plant
//! only for atomic file writes.
pub mod plot;
pub mod stats;
