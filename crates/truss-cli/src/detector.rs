//! `--detector`: truss-detect's [`DetectorSpec`] and truss-pipeline's builder over a run directory.

pub use truss_detect::DetectorSpec;
pub use truss_detect::yolo::{COUNT_CONF_TRUSS, bundled_model};
pub use truss_pipeline::{build_detector as build, default_max_depth_m};
