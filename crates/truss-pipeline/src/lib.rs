//! truss's pipelines end to end, for any program that wants what the `truss` binary does without its
//! flags: a run directory through a detector and a counter into a count folder ([`count_run`]), and a
//! count scored against the run's ground truth ([`evaluate`]). The algorithm crates never read files;
//! this crate wires truss-io's readers and writers to them.

pub mod bench;
pub mod cloud;
pub mod compare;
mod count;
mod detect;
mod detector;
mod error;
mod eval;
pub mod grow_bench;
mod locate;
pub mod pick;
pub mod pick_bench;
mod pick_draw;
pub mod pick_eval;
pub mod pick_finders;
mod pick_models;
pub mod pick_oracle;
pub mod pick_refine;
pub mod picture;
pub mod read_bench;
mod val;

pub use compare::{Comparison, MethodFigures, compare_run};
pub use count::{CountOutcome, count_run, summary_file, write_track_boxes};
pub use detect::{DetectOutcome, detect_source_to_folder, detect_to_folder};
pub use detector::{build_detector, default_max_depth_m};
pub use error::PipelineError;
pub use eval::{evaluate, read_count_truth, score};
pub use locate::{GT_SIZE_FACTOR, LOCATE_METHODS, LocateScores, detect_fruit, locate_run, quantile};
pub use val::{Labels, MISSES_DIR, ValReport, ValSettings, validate};
