//! How a YOLO model serves counting (`--detector yolo`): the least scores a box needs before the counter
//! sees it, per class, and the detector built with them. Their measurements are in docs/detect.md
//! ("Counting thresholds").

use truss_core::Class;

use super::{DecodeConfig, RuntimeKind, YoloConfig, YoloDetector, YoloModel};
use crate::DetectError;

/// The score a YOLO fruit detection needs before the counter sees it. The decoder's default (0.25) suits
/// AP, but the counter needs fewer, surer boxes: a spurious fruit box opens a track, a missed one is
/// usually seen again in the next frames. 0.6 tracked and counted fruit best on the demo row.
pub const COUNT_CONF_FRUIT: f32 = 0.6;

/// The score a YOLO truss detection needs: trusses score lower than fruit (at the fruit threshold a
/// quarter of the demo row's trusses went uncounted); 0.45 balances truss counting against tracking.
pub const COUNT_CONF_TRUSS: f32 = 0.45;

/// The loading and decoding settings of a model used for counting on `runtime`: candidates from the lower
/// of the two thresholds, plain per-class NMS. (A looser NMS for trusses hanging behind one another,
/// `truss detect --confident-iou`, only kept duplicate boxes on the current simulator.)
#[must_use]
pub fn counting_config(runtime: RuntimeKind) -> YoloConfig {
    YoloConfig {
        runtime,
        decode: DecodeConfig {
            conf: COUNT_CONF_TRUSS.min(COUNT_CONF_FRUIT),
            ..DecodeConfig::default()
        },
        ..YoloConfig::default()
    }
}

/// `model` as the counter's detector: fruit boxes below [`COUNT_CONF_FRUIT`] and truss boxes below
/// [`COUNT_CONF_TRUSS`] dropped.
///
/// # Errors
/// As [`YoloDetector::new`]: none of the model's classes is a truss class.
pub fn counting_detector(model: YoloModel) -> Result<YoloDetector, DetectError> {
    let by_class = Class::ALL.map(|c| {
        if c.is_fruit() {
            COUNT_CONF_FRUIT
        } else {
            COUNT_CONF_TRUSS
        }
    });
    Ok(YoloDetector::new(model)?.with_min_scores(by_class))
}
