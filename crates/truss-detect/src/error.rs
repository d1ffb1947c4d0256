//! [`DetectError`], truss-detect's one error type: bad detector specs, models that cannot be loaded or run,
//! and sources of replayed detections that fail.

use std::path::PathBuf;

use truss_core::FrameIndex;

use crate::yolo::{RuntimeKind, SUPPORTED_LAYOUTS};

/// What can go wrong detecting.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DetectError {
    /// A detector specification that cannot be parsed.
    #[error("invalid detector spec {spec:?}: {message}")]
    Spec {
        /// The spec as given.
        spec: String,
        /// What is wrong.
        message: String,
    },
    /// A model file that cannot be loaded.
    #[error("{}: {message}", path.display())]
    Model {
        /// The model file.
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },
    /// A file that is not a serialised ONNX model.
    #[error(
        "{} is not an ONNX model; export one with e.g. `yolo export model=best.pt format=onnx opset=12`",
        path.display()
    )]
    NotOnnx {
        /// The file.
        path: PathBuf,
    },
    /// A runtime this build of truss does not include.
    #[error("{}", not_built(*runtime))]
    RuntimeNotBuilt {
        /// The runtime asked for.
        runtime: RuntimeKind,
    },
    /// A runtime name that is not `tract` or `ort`.
    #[error("unknown runtime {name:?}; expected tract or ort")]
    UnknownRuntime {
        /// The name given.
        name: String,
    },
    /// Model outputs that fit none of the layouts truss decodes.
    #[error("outputs {shapes:?}; truss decodes {SUPPORTED_LAYOUTS}{detail}")]
    Layout {
        /// The output shapes found.
        shapes: Vec<Vec<usize>>,
        /// Why the class names or keypoints do not fit, after `; ` (empty when the shapes alone fit nothing).
        detail: String,
    },
    /// The runtime failed running the model.
    #[error("inference failed: {message}")]
    Inference {
        /// The runtime's error.
        message: String,
    },
    /// Outputs of a run that do not fit the model's layout.
    #[error("{message}")]
    Outputs {
        /// What does not fit.
        message: String,
    },
    /// A class name the model does not have.
    #[error("the model has no class {name:?}; its classes: {}", classes.join(", "))]
    UnknownClass {
        /// The name asked for.
        name: String,
        /// The model's class names.
        classes: Vec<String>,
    },
    /// A decoding threshold outside `[0, 1]`.
    #[error("{what}, {value}, must lie in [0, 1]")]
    OutOfRange {
        /// Which threshold, e.g. `the NMS IoU of "truss"`.
        what: String,
        /// The value given.
        value: f32,
    },
    /// The ground truth or recorded detections a detector replays cannot be opened.
    #[error("{what}: {cause}")]
    Open {
        /// What was being opened, e.g. `opening detections det.csv`.
        what: String,
        /// Why it failed (the caller's error: truss-detect reads no run files itself).
        cause: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The source of ground truth or recorded detections failed, or a model failed on a frame.
    #[error("frame {frame}: {message}")]
    Source {
        /// The frame being detected.
        frame: FrameIndex,
        /// The source's error.
        message: String,
    },
}

/// What to do about a runtime this build lacks.
fn not_built(runtime: RuntimeKind) -> &'static str {
    match runtime {
        RuntimeKind::Tract => {
            "this truss was built without tract (cargo feature `tract`); rebuild with it or use --runtime ort"
        }
        RuntimeKind::Ort => {
            "this truss was built without ONNX Runtime; rebuild with `cargo build --release -p truss-cli \
             --features ort` and set ORT_DYLIB_PATH (see README)"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every message is one line that says what is wrong (the CLI prints them as they are).
    #[test]
    fn messages_name_what_is_wrong_in_one_line() {
        let cases: Vec<(DetectError, &[&str])> = vec![
            (
                DetectError::NotOnnx {
                    path: "m.onnx".into(),
                },
                &["m.onnx is not an ONNX model", "yolo export"],
            ),
            (
                DetectError::RuntimeNotBuilt {
                    runtime: RuntimeKind::Ort,
                },
                &["without ONNX Runtime", "--features ort"],
            ),
            (
                DetectError::RuntimeNotBuilt {
                    runtime: RuntimeKind::Tract,
                },
                &["without tract", "`tract`"],
            ),
            (
                DetectError::UnknownRuntime { name: "onnx".into() },
                &["unknown runtime \"onnx\"", "tract or ort"],
            ),
            (
                DetectError::Layout {
                    shapes: vec![vec![1, 7, 8, 12]],
                    detail: String::new(),
                },
                &["outputs [[1, 7, 8, 12]]", "truss decodes detect [1, 4+nc, N]"],
            ),
            (
                DetectError::UnknownClass {
                    name: "stem".into(),
                    classes: vec!["truss".into(), "fruit".into()],
                },
                &["no class \"stem\"", "its classes: truss, fruit"],
            ),
            (
                DetectError::OutOfRange {
                    what: "the NMS IoU of \"truss\"".into(),
                    value: 1.5,
                },
                &["the NMS IoU of \"truss\", 1.5, must lie in [0, 1]"],
            ),
            (
                DetectError::Model {
                    path: "m.onnx".into(),
                    message: "cannot read the model: gone".into(),
                },
                &["m.onnx: cannot read the model: gone"],
            ),
            (
                DetectError::Open {
                    what: "opening detections d.csv".into(),
                    cause: "no such file".into(),
                },
                &["opening detections d.csv: no such file"],
            ),
            (
                DetectError::Source {
                    frame: 7,
                    message: "short row".into(),
                },
                &["frame 7: short row"],
            ),
            (
                DetectError::Inference {
                    message: "bad input".into(),
                },
                &["inference failed: bad input"],
            ),
        ];
        for (e, says) in cases {
            let text = e.to_string();
            assert_eq!(text.lines().count(), 1, "{text}");
            for s in says {
                assert!(text.contains(s), "{text:?} lacks {s:?}");
            }
        }
    }
}
