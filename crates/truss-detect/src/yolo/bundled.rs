//! The bundled model, truss-det (`models/truss-det.onnx`, trained by `tools/train/` on simulated rows;
//! `models/MODEL_CARD.md`): built into the library so `yolo` works from anywhere with nothing to download.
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
