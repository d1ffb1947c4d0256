//! Detector specs of `--detector`: `color[:k=v,...]`, `oracle[:k=v,...]`, `file:PATH`, and
//! `yolo[:PATH]` / `yolo-ort[:PATH]` (a YOLO ONNX model on tract / ONNX Runtime; the bundled model by default).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use truss_core::{Class, Detection, Intrinsics};
use truss_detect::yolo::{DecodeConfig, RuntimeKind};
use truss_detect::{
    ColorConfig, ColorDetector, Detector, OracleConfig, OracleDetector, ReplayDetector, TrueObject,
    YoloConfig, YoloDetector, YoloModel,
};
use truss_io::{BoxesReader, DetectionsReader, GtBox, gt_files, paths};

/// A parsed `--detector` value.
#[derive(Debug, Clone, PartialEq)]
pub enum DetectorSpec {
    /// The classical colour detector (no model).
    Color(ColorConfig),
    /// Ground truth of a simulated run, degraded.
    Oracle(OracleConfig),
    /// Detections from a CSV file.
    File(PathBuf),
    /// A YOLO ONNX model (`None`: the bundled model) on a runtime.
    Yolo(Option<PathBuf>, RuntimeKind),
}

/// The score a YOLO fruit detection needs before the counter sees it. The decoder's default (0.25) suits
/// AP, but the counter needs fewer, surer boxes: with the bundled model on the demo row (seed 7, not one of
/// the evaluation rows) MOTA was -0.17 at 0.25, 0.70 at 0.4, 0.79 at 0.55, 0.79 at 0.6 and 0.77 at 0.7 for all
/// classes alike, and fruit ACC was best at 0.6 (mature 87%, immature 98%).
pub const COUNT_CONF_FRUIT: f32 = 0.6;

/// The score a YOLO truss detection needs: trusses score lower than fruit, and at 0.6 a quarter of the
/// demo row's trusses went uncounted. With fruit at 0.6, truss thresholds of 0.35 / 0.4 / 0.45 / 0.5 gave
/// MOTA 0.54 / 0.70 / 0.73 / 0.75 and truss ACC 74 / 100 / 97 / 85% on the demo row; 0.45 balances the two.
/// Both thresholds were chosen with the model of earlier releases and kept for the current one: on three
/// tuning rows (seeds 7-9, plain NMS) truss 0.4 counted best and 0.5-0.55 tracked best, none both (docs/detect.md).
pub const COUNT_CONF_TRUSS: f32 = 0.45;

/// Where the bundled model lives in the repository, and its name in messages.
pub const BUNDLED_MODEL: &str = "models/truss-det.onnx";

/// Loads the YOLO model at `path`, or the bundled model.
pub fn load_model(path: Option<&Path>, config: &YoloConfig) -> Result<YoloModel> {
    match path {
        Some(p) => Ok(YoloModel::load(p, config)?),
        None => Ok(YoloModel::from_bytes(
            bundled_model()?,
            Path::new(BUNDLED_MODEL),
            config,
        )?),
    }
}

impl DetectorSpec {
    /// Parses a spec.
    pub fn parse(spec: &str) -> Result<Self> {
        if spec == "color" {
            return Ok(Self::Color(ColorConfig::default()));
        }
        if let Some(params) = spec.strip_prefix("color:") {
            return Ok(Self::Color(ColorConfig::parse(params)?));
        }
        if spec == "oracle" {
            return Ok(Self::Oracle(OracleConfig::default()));
        }
        if let Some(params) = spec.strip_prefix("oracle:") {
            return Ok(Self::Oracle(OracleConfig::parse(params)?));
        }
        if let Some(path) = spec.strip_prefix("file:") {
            if path.is_empty() {
                bail!("--detector file: needs a path, e.g. file:detections.csv");
            }
            return Ok(Self::File(PathBuf::from(path)));
        }
        for (name, runtime) in [("yolo", RuntimeKind::Tract), ("yolo-ort", RuntimeKind::Ort)] {
            if spec == name {
                return Ok(Self::Yolo(None, runtime));
            }
            if let Some(path) = spec.strip_prefix(name).and_then(|s| s.strip_prefix(':')) {
                if path.is_empty() {
                    bail!(
                        "--detector {name}: needs a model path after the colon, or none for the bundled model"
                    );
                }
                return Ok(Self::Yolo(Some(PathBuf::from(path)), runtime));
            }
        }
        bail!(
            "unknown detector {spec:?}; expected color[:step=2,max_depth=0.7,...], \
             oracle[:miss=0.05,fp=0.03,jitter=0.05,flip=0.02,seed=1], file:PATH, yolo[:MODEL.onnx] \
             or yolo-ort[:MODEL.onnx]"
        )
    }

    /// The short name used in reports.
    pub fn describe(&self) -> String {
        match self {
            Self::Color(c) => format!(
                "color:step={},max_depth={},yellow_min={},red_a_min={},min_radius_share={},truss_link={},min_truss_fruits={}",
                c.step,
                c.max_depth_m,
                c.yellow_min,
                c.red_a_min,
                c.min_radius_share,
                c.truss_link,
                c.min_truss_fruits
            ),
            Self::Oracle(c) => format!(
                "oracle:miss={},fp={},jitter={},flip={},seed={}",
                c.miss, c.fp, c.jitter, c.flip, c.seed
            ),
            Self::File(p) => format!("file:{}", p.display()),
            Self::Yolo(p, runtime) => {
                let name = if *runtime == RuntimeKind::Ort {
                    "yolo-ort"
                } else {
                    "yolo"
                };
                format!(
                    "{name}:{}",
                    p.as_deref().unwrap_or(Path::new(BUNDLED_MODEL)).display()
                )
            }
        }
    }

    /// The detector for a run directory whose colour camera has `intrinsics`.
    pub fn build(&self, run: &Path, intrinsics: &Intrinsics) -> Result<Box<dyn Detector>> {
        let (width, height) = (intrinsics.width, intrinsics.height);
        match self {
            Self::Color(c) => Ok(Box::new(ColorDetector::new(*c, *intrinsics))),
            Self::Oracle(c) => {
                let path = run.join(paths::GT_DIR).join(gt_files::BOXES);
                if !path.is_file() {
                    bail!(
                        "the oracle detector needs a simulated run's {} ({} is missing); use --detector file:PATH for other runs",
                        gt_files::BOXES,
                        path.display()
                    );
                }
                let mut reader = BoxesReader::open(&path)?;
                let mut buf: Vec<GtBox> = Vec::new();
                let truth = move |frame: u64, out: &mut Vec<TrueObject>| {
                    reader.boxes_for(frame, &mut buf).map_err(|e| e.to_string())?;
                    out.extend(buf.iter().map(|b| TrueObject {
                        class: b.class,
                        bbox: b.bbox,
                        visibility: b.visibility,
                    }));
                    Ok(())
                };
                Ok(Box::new(OracleDetector::new(*c, width, height, truth)))
            }
            Self::File(p) => {
                let mut reader = DetectionsReader::open(p)
                    .with_context(|| format!("opening detections {}", p.display()))?;
                let source = move |frame: u64, out: &mut Vec<Detection>| {
                    reader.detections_for(frame, out).map_err(|e| e.to_string())
                };
                Ok(Box::new(ReplayDetector::new(source)))
            }
            Self::Yolo(p, runtime) => {
                let config = YoloConfig {
                    runtime: *runtime,
                    decode: DecodeConfig {
                        conf: COUNT_CONF_TRUSS.min(COUNT_CONF_FRUIT),
                        ..DecodeConfig::default()
                    },
                    ..YoloConfig::default()
                };
                let by_class = Class::ALL.map(|c| {
                    if c.is_fruit() {
                        COUNT_CONF_FRUIT
                    } else {
                        COUNT_CONF_TRUSS
                    }
                });
                // Plain per-class NMS: trusses no longer share space in the simulator, and the looser
                // truss NMS once used here for trusses hanging behind one another (`truss detect
                // --confident-iou`) now only keeps duplicate boxes (docs/detect.md).
                let model = load_model(p.as_deref(), &config)?;
                Ok(Box::new(YoloDetector::new(model)?.with_min_scores(by_class)))
            }
        }
    }
}

/// The bundled model's bytes, built into the binary so that `truss` works from anywhere (2.8 MB).
pub fn bundled_model() -> Result<&'static [u8]> {
    Ok(include_bytes!("../../../models/truss-det.onnx"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn color_specs_parse() {
        assert_eq!(
            DetectorSpec::parse("color").unwrap(),
            DetectorSpec::Color(ColorConfig::default())
        );
        let DetectorSpec::Color(c) = DetectorSpec::parse("color:step=4,truss_link=2").unwrap() else {
            panic!("not a colour spec");
        };
        assert_eq!((c.step, c.truss_link), (4, 2.0));
        assert!(DetectorSpec::parse("color:step=0").is_err());
        assert_eq!(
            DetectorSpec::parse("yolo").unwrap(),
            DetectorSpec::Yolo(None, RuntimeKind::Tract)
        );
        assert_eq!(
            DetectorSpec::parse("yolo-ort:m.onnx").unwrap(),
            DetectorSpec::Yolo(Some("m.onnx".into()), RuntimeKind::Ort)
        );
        assert!(DetectorSpec::parse("yolo:").is_err());
        let e = DetectorSpec::parse("colour").unwrap_err().to_string();
        assert!(e.contains("color[:"), "{e}");
    }
}
