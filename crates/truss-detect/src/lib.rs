//! Detection of tomato trusses and fruit: the [`Detector`] trait every pipeline calls once per frame, and
//! the detectors that need no model — [`ColorDetector`] (classical: colour blobs split by shape, grouped
//! into trusses by depth), [`OracleDetector`] (simulated runs: ground truth degraded the way a real
//! detector errs) and [`ReplayDetector`] (detections computed elsewhere) — and [`RipenessClassifier`], the
//! mature / immature decision on a fruit box of a real photo, beside seed 000's k-index baseline.
//! [`DetectorSpec`] names any detector, YOLO models included, in the one grammar every command takes
//! (`--detector`), prints it back in full and builds it.
//!
//! ```
//! use truss_core::{BBox, Class, Frame, RgbImage};
//! use truss_detect::{Detector, OracleConfig, OracleDetector, TrueObject};
//! let truth = |_frame: u64, out: &mut Vec<TrueObject>| {
//!     out.push(TrueObject { class: Class::Truss, bbox: BBox::new(10.0, 10.0, 200.0, 300.0), visibility: 1.0 });
//!     Ok(())
//! };
//! let mut oracle = OracleDetector::new(OracleConfig::parse("miss=0,fp=0,jitter=0")?, 640, 480, truth);
//! let frame = Frame { index: 0, timestamp_s: 0.0, rgb: RgbImage::black(640, 480), depth: None, odometry: None };
//! let mut found = Vec::new();
//! oracle.detect(&frame, &mut found)?;
//! assert_eq!(found.len(), 1);
//! # Ok::<(), truss_detect::DetectError>(())
//! ```

mod color;
mod error;
mod oracle;
mod params;
mod ripeness;
mod spec;
pub mod yolo;

pub use color::{ColorConfig, ColorDetector};
pub use error::DetectError;
pub use oracle::{OracleConfig, OracleDetector, TrueObject};
pub use ripeness::{
    ELLIPSE_SCALE, GrayWorld, K_INDEX_MATURE, RipenessClassifier, best_threshold, k_index_mature,
    k_index_raw, normalise_min_max,
};
pub use spec::{DetectionSource, DetectorSpec, GRAMMAR, NoSources, SourceError, Sources, TruthSource};
pub use yolo::{YoloConfig, YoloDetector, YoloModel};

use truss_core::{Detection, Frame, FrameIndex};

/// Finds trusses and fruit in one frame.
pub trait Detector {
    /// Appends the detections of `frame` to `out` (which the caller clears).
    ///
    /// # Errors
    /// The detector's source or model failed on this frame.
    fn detect(&mut self, frame: &Frame, out: &mut Vec<Detection>) -> Result<(), DetectError>;

    /// Detections dropped so far as invalid (a model's non-finite or empty boxes), for the summary.
    fn dropped(&self) -> u64 {
        0
    }
}

/// Detections computed by anything else (another model, a file), replayed frame by frame.
pub struct ReplayDetector<F> {
    source: F,
}

impl<F> ReplayDetector<F>
where
    F: FnMut(FrameIndex, &mut Vec<Detection>) -> Result<(), String>,
{
    /// A detector that asks `source` for each frame's detections.
    pub fn new(source: F) -> Self {
        Self { source }
    }
}

impl<F> Detector for ReplayDetector<F>
where
    F: FnMut(FrameIndex, &mut Vec<Detection>) -> Result<(), String>,
{
    fn detect(&mut self, frame: &Frame, out: &mut Vec<Detection>) -> Result<(), DetectError> {
        (self.source)(frame.index, out).map_err(|message| DetectError::Source {
            frame: frame.index,
            message,
        })
    }
}
