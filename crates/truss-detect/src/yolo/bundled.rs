//! The bundled models (trained by `tools/train/` on simulated rows; `models/MODEL_CARD.md`), built into the
//! library so they work from anywhere with nothing to download: the detector truss-det
//! (`models/truss-det.onnx`) and seed 001's picking models, truss-pose (fruit with 5 keypoints),
//! truss-kpt (those keypoints placed again from a crop around each fruit) and truss-seg (pedicels).
//!
//! The bytes are not behind a runtime feature: the model runs on either runtime (tract or ONNX Runtime), and
//! a program that never calls [`bundled_model`] does not link them.

use std::path::Path;

use super::{YoloConfig, YoloModel};
use crate::DetectError;

/// Where the bundled model lives in the repository, and its name in messages.
pub const BUNDLED_MODEL: &str = "models/truss-det.onnx";

/// The bundled model's ONNX bytes (2.8 MB).
#[must_use]
pub fn bundled_model() -> &'static [u8] {
    include_bytes!("../../../../models/truss-det.onnx")
}

/// Where the bundled fruit pose model (ultralytics pose layout, 5 keypoints) lives, and its name.
pub const BUNDLED_POSE_MODEL: &str = "models/truss-pose.onnx";

/// Where the bundled pedicel segmentation model (ultralytics seg layout) lives, and its name.
pub const BUNDLED_SEG_MODEL: &str = "models/truss-seg.onnx";

/// Where the bundled keypoint refiner (truss-kpt: each fruit's five keypoints placed again from a crop
/// around it) lives, and its name.
pub const BUNDLED_KPT_MODEL: &str = "models/truss-kpt.onnx";

/// The bundled keypoint refiner's ONNX bytes.
#[must_use]
pub fn bundled_kpt_model() -> &'static [u8] {
    include_bytes!("../../../../models/truss-kpt.onnx")
}

/// The bundled pose model's ONNX bytes.
#[must_use]
pub fn bundled_pose_model() -> &'static [u8] {
    include_bytes!("../../../../models/truss-pose.onnx")
}

/// The bundled pedicel segmentation model's ONNX bytes.
#[must_use]
pub fn bundled_seg_model() -> &'static [u8] {
    include_bytes!("../../../../models/truss-seg.onnx")
}

/// Loads the YOLO model at `path`, or the bundled model when `path` is `None`.
///
/// # Errors
/// As [`YoloModel::load`].
pub fn load_model(path: Option<&Path>, config: &YoloConfig) -> Result<YoloModel, DetectError> {
    match path {
        Some(p) => YoloModel::load(p, config),
        None => YoloModel::from_bytes(bundled_model(), Path::new(BUNDLED_MODEL), config),
    }
}
