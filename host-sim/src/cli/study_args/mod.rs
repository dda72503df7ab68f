//! The measuring commands' command lines: a clap twin of each lab options struct (same
//! flags, defaults, bounds and help), written with [`twin!`](crate::cli_args) and converted
//! into it with `From` / `options()`, so that the lab knows no command line: `eval`,
//! `star-study`, `defend-eval`, `sweep`, `heatmap`, `motion`, `plant`, `certify`, `monitor`,
//! `compare-curves`, `plateau`.

mod certify;
mod compare;
mod defend_eval;
mod eval;
mod heatmap;
mod monitor;
mod motion;
mod plant;
mod plateau;
mod star_study;
mod sweep;

pub use certify::{CertifyArgs, CertifyMethodArg};
pub use compare::CompareCurvesArgs;
pub use defend_eval::DefendEvalArgs;
pub use eval::EvalArgs;
pub use heatmap::HeatmapArgs;
pub use monitor::MonitorArgs;
pub use motion::MotionArgs;
pub use plant::PlantArgs;
pub use plateau::PlateauArgs;
pub use star_study::StudyArgs;
pub use sweep::SweepArgs;
