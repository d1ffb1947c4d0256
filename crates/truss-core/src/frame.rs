//! One frame as every pipeline sees it.

use crate::{DepthImage, Odometry, RgbImage};

/// Index of a frame within its run (0-based, as in `frames.csv`; gaps mean dropped frames).
pub type FrameIndex = u64;

/// One captured frame: colour, optional aligned depth, optional odometry.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Frame index within the run.
    pub index: FrameIndex,
    /// Capture time in seconds from the start of the run.
    pub timestamp_s: f64,
    /// The colour image.
    pub rgb: RgbImage,
    /// The depth image aligned to `rgb`, when the run has depth.
    pub depth: Option<DepthImage>,
    /// The robot's odometry at capture time, when the run has it.
    pub odometry: Option<Odometry>,
}
