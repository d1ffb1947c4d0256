//! YOLO models exported to ONNX in the ultralytics layouts (detect, v5, pose, seg), run on tract or ONNX
//! Runtime: letterbox, inference, decoding, per-class NMS, and the objects mapped back to the image.
//!
//! [`YoloModel`] is the model on its own (any classes, keypoints, masks); [`YoloDetector`] is a model used
//! as a truss [`Detector`], its class names mapped to truss' classes by [`truss_class`]; [`load_model`]
//! loads a file or the bundled model, and [`counting_detector`] applies the counting thresholds.

mod bundled;
mod counting;
mod decode;
mod letterbox;
mod runtime;

use std::path::Path;

pub use bundled::{
    BUNDLED_KPT_MODEL, BUNDLED_MODEL, BUNDLED_POSE_MODEL, BUNDLED_SEG_MODEL, bundled_kpt_model,
    bundled_model, bundled_pose_model, bundled_seg_model, load_model,
};
pub use counting::{COUNT_CONF_FRUIT, COUNT_CONF_TRUSS, counting_config, counting_detector};
pub use decode::{
    DecodeConfig, Keypoint, Layout, MASK_COEFFICIENTS, Mask, SUPPORTED_LAYOUTS, Tensor, YoloObject, decode,
};
pub use letterbox::{Letterbox, PAD_VALUE};
pub use runtime::{DEFAULT_INPUT_SIDE, Runtime, RuntimeKind, TELEMETRY_VAR, load, load_bytes};

use truss_core::{Class, Detection, Frame, RgbImage};

use crate::{DetectError, Detector};

/// How to load and decode a model.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct YoloConfig {
    /// The runtime.
    pub runtime: RuntimeKind,
    /// Threads of the runtime (0 = all cores).
    pub threads: usize,
    /// Decoding thresholds.
    pub decode: DecodeConfig,
    /// Class names overriding the model's `names` metadata.
    pub names: Option<Vec<String>>,
}

/// A YOLO ONNX model, loaded and ready to run.
pub struct YoloModel {
    runtime: Box<dyn Runtime>,
    layout: Layout,
    names: Vec<String>,
    decode: DecodeConfig,
    input: Vec<f32>,
    dropped: u64,
}

impl std::fmt::Debug for YoloModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("YoloModel")
            .field("layout", &self.layout)
            .field("names", &self.names)
            .field("input", &self.runtime.input_size())
            .finish_non_exhaustive()
    }
}

/// The time one [`YoloModel::detect_timed`] call spent in each stage, in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Letterboxing into the input tensor.
    pub preprocess_s: f64,
    /// The runtime.
    pub inference_s: f64,
    /// Decoding, NMS and mapping back.
    pub decode_s: f64,
}

impl YoloModel {
    /// Loads the model at `path`: 1. the runtime, 2. the class names (override, else metadata), 3. the
    /// layout from the output shapes.
    ///
    /// # Errors
    /// [`DetectError::Model`] naming the file and what to do: not ONNX, runtime missing, or a layout that
    /// is not one of [`SUPPORTED_LAYOUTS`].
    pub fn load(path: &Path, config: &YoloConfig) -> Result<Self, DetectError> {
        let bytes = std::fs::read(path).map_err(|e| DetectError::Model {
            path: path.to_owned(),
            message: format!("cannot read the model: {e}"),
        })?;
        Self::from_bytes(&bytes, path, config)
    }

    /// Loads a model held in memory, such as one built into the binary; `name` names it in errors.
    ///
    /// # Errors
    /// As [`YoloModel::load`].
    pub fn from_bytes(bytes: &[u8], name: &Path, config: &YoloConfig) -> Result<Self, DetectError> {
        let err = |message: String| DetectError::Model {
            path: name.to_owned(),
            message,
        };
        let runtime = runtime::load_bytes(bytes, name, config.runtime, config.threads)?;
        let names = match &config.names {
            Some(n) => Some(n.clone()),
            None => runtime
                .metadata("names")
                .map(|m| parse_names(&m).ok_or_else(|| err(format!("unreadable `names` metadata {m:?}"))))
                .transpose()?,
        };
        let keypoints = runtime.metadata("kpt_shape").and_then(|k| parse_pair(&k));
        let layout = Layout::infer(&runtime.output_shapes(), names.as_ref().map(Vec::len), keypoints)
            .map_err(|e| err(e.to_string()))?;
        let names = names.unwrap_or_else(|| (0..layout.classes()).map(|i| format!("class{i}")).collect());
        Ok(Self {
            runtime,
            layout,
            names,
            decode: config.decode.clone(),
            input: Vec::new(),
            dropped: 0,
        })
    }

    /// Sets the NMS IoU of the class named `name` (a name of [`YoloModel::names`]).
    ///
    /// # Errors
    /// [`DetectError::OutOfRange`] for an IoU outside `[0, 1]`, [`DetectError::UnknownClass`] for a name
    /// the model does not have (the message lists its names).
    pub fn set_class_iou(&mut self, name: &str, iou: f32) -> Result<(), DetectError> {
        unit(iou, || format!("the NMS IoU of {name:?}"))?;
        let class = self.class_id(name)?;
        self.decode.class_iou.retain(|&(c, _)| c != class);
        self.decode.class_iou.push((class, iou));
        Ok(())
    }

    /// Lets boxes of the class named `name` that score at least `score` overlap a better one up to NMS IoU
    /// `iou` ([`DecodeConfig::class_confident`]).
    ///
    /// # Errors
    /// [`DetectError::OutOfRange`] for a score or IoU outside `[0, 1]`, [`DetectError::UnknownClass`] for
    /// a name the model does not have (the message lists its names).
    pub fn set_class_confident(&mut self, name: &str, score: f32, iou: f32) -> Result<(), DetectError> {
        unit(score, || format!("the confident score of {name:?}"))?;
        unit(iou, || format!("the confident IoU of {name:?}"))?;
        let class = self.class_id(name)?;
        self.decode.class_confident.retain(|&(c, _, _)| c != class);
        self.decode.class_confident.push((class, score, iou));
        Ok(())
    }

    /// The id of the class named `name`.
    fn class_id(&self, name: &str) -> Result<usize, DetectError> {
        self.names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| DetectError::UnknownClass {
                name: name.to_owned(),
                classes: self.names.clone(),
            })
    }

    /// Candidates dropped so far for a non-finite score or a non-finite or empty box.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The model's layout.
    #[must_use]
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The class names, by class id.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The input's `(width, height)`.
    #[must_use]
    pub fn input_size(&self) -> (usize, usize) {
        self.runtime.input_size()
    }

    /// The letterboxed input tensor of `rgb` (`[1, 3, h, w]`, row-major), as the model sees it.
    pub fn preprocess(&mut self, rgb: &RgbImage) -> (&[f32], Letterbox) {
        let (w, h) = self.runtime.input_size();
        let lb = Letterbox::new(rgb.width(), rgb.height(), w, h);
        lb.fill(rgb, &mut self.input);
        (&self.input, lb)
    }

    /// The model's raw outputs on `rgb`.
    ///
    /// # Errors
    /// [`DetectError::Inference`]: the runtime failed.
    pub fn raw_outputs(&mut self, rgb: &RgbImage) -> Result<Vec<Tensor>, DetectError> {
        self.preprocess(rgb);
        self.runtime.run(&self.input)
    }

    /// Appends the objects in `rgb` to `out`.
    ///
    /// # Errors
    /// [`DetectError::Inference`]: the runtime failed; [`DetectError::Outputs`]: it returned outputs that do
    /// not fit the layout.
    pub fn detect(&mut self, rgb: &RgbImage, out: &mut Vec<YoloObject>) -> Result<(), DetectError> {
        self.detect_timed(rgb, out).map(|_| ())
    }

    /// [`YoloModel::detect`], timing each stage.
    ///
    /// # Errors
    /// As [`YoloModel::detect`].
    pub fn detect_timed(
        &mut self,
        rgb: &RgbImage,
        out: &mut Vec<YoloObject>,
    ) -> Result<StageTimes, DetectError> {
        let t0 = std::time::Instant::now();
        let (_, lb) = self.preprocess(rgb);
        let t1 = std::time::Instant::now();
        let outputs = self.runtime.run(&self.input)?;
        let t2 = std::time::Instant::now();
        self.dropped += decode(
            self.layout,
            &outputs,
            &lb,
            (rgb.width(), rgb.height()),
            &self.decode,
            out,
        )? as u64;
        let t3 = std::time::Instant::now();
        Ok(StageTimes {
            preprocess_s: (t1 - t0).as_secs_f64(),
            inference_s: (t2 - t1).as_secs_f64(),
            decode_s: (t3 - t2).as_secs_f64(),
        })
    }
}

/// `Ok` when `value` lies in `[0, 1]`, else [`DetectError::OutOfRange`] naming it as `what()`.
fn unit(value: f32, what: impl FnOnce() -> String) -> Result<(), DetectError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(DetectError::OutOfRange { what: what(), value })
    }
}

/// The truss class a model's class name stands for: truss' own names, and the common names of
/// public tomato datasets (`red` / `ripe` mature, `green` / `unripe` immature, `cluster` a truss).
#[must_use]
pub fn truss_class(name: &str) -> Option<Class> {
    let name = name.trim().to_ascii_lowercase();
    if let Ok(c) = Class::from_name(&name) {
        return Some(c);
    }
    match name.as_str() {
        "cluster" | "bunch" | "truss_tomato" => Some(Class::Truss),
        "red" | "ripe" | "mature" | "fruit_ripe" | "tomato_red" => Some(Class::FruitMature),
        "green" | "unripe" | "immature" | "fruit_unripe" | "tomato_green" => Some(Class::FruitImmature),
        _ => None,
    }
}

/// A YOLO model as a truss detector: its objects of classes that [`truss_class`] maps, others ignored.
pub struct YoloDetector {
    model: YoloModel,
    classes: Vec<Option<Class>>,
    min_scores: [f32; 3],
    objects: Vec<YoloObject>,
}

impl YoloDetector {
    /// Wraps `model`.
    ///
    /// # Errors
    /// [`DetectError::Spec`] when none of the model's class names is a truss class.
    pub fn new(model: YoloModel) -> Result<Self, DetectError> {
        let classes: Vec<Option<Class>> = model.names().iter().map(|n| truss_class(n)).collect();
        if classes.iter().all(Option::is_none) {
            return Err(DetectError::Spec {
                spec: "yolo".into(),
                message: format!(
                    "none of the model's classes ({}) is a truss class (truss, fruit_mature, fruit_immature, \
                     or red/green); give --names to map them",
                    names_preview(model.names())
                ),
            });
        }
        Ok(Self {
            model,
            classes,
            min_scores: [0.0; 3],
            objects: Vec::new(),
        })
    }

    /// Keeps only detections scoring at least `by_class[class.index()]` (on top of the decoder's `conf`).
    #[must_use]
    pub fn with_min_scores(mut self, by_class: [f32; 3]) -> Self {
        self.min_scores = by_class;
        self
    }

    /// The model.
    #[must_use]
    pub fn model(&self) -> &YoloModel {
        &self.model
    }

    /// The truss class of each model class (`None`: ignored).
    #[must_use]
    pub fn classes(&self) -> &[Option<Class>] {
        &self.classes
    }
}

impl Detector for YoloDetector {
    fn detect(&mut self, frame: &Frame, out: &mut Vec<Detection>) -> Result<(), DetectError> {
        self.objects.clear();
        self.model
            .detect(&frame.rgb, &mut self.objects)
            .map_err(|e| DetectError::Source {
                frame: frame.index,
                message: e.to_string(),
            })?;
        out.extend(self.objects.iter().filter_map(|o| {
            let class = self.classes.get(o.class_id).copied().flatten()?;
            (o.score >= self.min_scores[class.index()]).then_some(Detection {
                class,
                score: o.score,
                bbox: o.bbox,
            })
        }));
        Ok(())
    }

    fn dropped(&self) -> u64 {
        self.model.dropped()
    }
}

/// The first few of `names`, for messages (an 80-class model's list is too long to print).
#[must_use]
pub fn names_preview(names: &[String]) -> String {
    /// Names shown before the rest are counted.
    const SHOWN: usize = 5;
    let mut text = names
        .iter()
        .take(SHOWN)
        .map(|n| format!("{n:?}"))
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        text.push_str(&format!(" and {} more", names.len() - SHOWN));
    }
    text
}

/// The class names of ultralytics' `names` metadata, `{0: 'truss', 1: 'fruit'}` (or a bare list).
fn parse_names(text: &str) -> Option<Vec<String>> {
    let body = text.trim().strip_prefix(['{', '['])?.strip_suffix(['}', ']'])?;
    let mut names = Vec::new();
    let mut rest = body.trim();
    while !rest.is_empty() {
        // 1. An optional `index:` key, which must count up from 0.
        if let Some((key, after)) = rest.split_once(':')
            && let Ok(i) = key.trim().parse::<usize>()
        {
            if i != names.len() {
                return None;
            }
            rest = after.trim_start();
        }
        // 2. A quoted name.
        let quote = rest.chars().next().filter(|c| *c == '\'' || *c == '"')?;
        let end = rest[1..].find(quote)? + 1;
        names.push(rest[1..end].to_owned());
        rest = rest[end + 1..].trim_start();
        rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
    }
    (!names.is_empty()).then_some(names)
}

/// `[a, b]` from metadata such as `kpt_shape`.
fn parse_pair(text: &str) -> Option<(usize, usize)> {
    let inner = text.trim().strip_prefix('[')?.strip_suffix(']')?;
    let (a, b) = inner.split_once(',')?;
    Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_metadata_in_ultralytics_form() {
        let n = parse_names("{0: 'truss', 1: 'fruit_mature', 2: \"fruit, immature\"}").unwrap();
        assert_eq!(n, vec!["truss", "fruit_mature", "fruit, immature"]);
        assert_eq!(parse_names("['a', 'b']").unwrap(), vec!["a", "b"]);
        assert_eq!(parse_names("{1: 'a'}"), None, "indices must count from 0");
        assert_eq!(parse_names("{0: a}"), None);
        assert_eq!(parse_pair("[5, 3]"), Some((5, 3)));
    }

    #[test]
    fn dataset_names_map_to_truss_classes() {
        assert_eq!(truss_class("fruit_mature"), Some(Class::FruitMature));
        assert_eq!(truss_class("Red"), Some(Class::FruitMature));
        assert_eq!(truss_class("green"), Some(Class::FruitImmature));
        assert_eq!(truss_class("truss"), Some(Class::Truss));
        assert_eq!(truss_class("stem"), None);
    }
}
