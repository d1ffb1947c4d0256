//! [`DetectorSpec`]: which detector a pipeline runs and with what settings, in one grammar for every
//! command (`color[:k=v,...]`, `oracle[:k=v,...]`, `file:PATH`, `yolo[:PATH]`, `yolo-ort[:PATH]`); parsed by
//! `FromStr` (so it serves as clap's value parser), printed by `Display` in a form that parses back to the
//! same spec (reports write it, so a report names the detector it ran), and built into a [`Detector`].
//!
//! truss-detect reads no run files: [`DetectorSpec::build`] asks its caller, through [`Sources`], for the
//! ground truth the oracle degrades and the recorded detections `file:` replays.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use truss_core::{Detection, FrameIndex, Intrinsics};

use crate::yolo::{RuntimeKind, counting_config, counting_detector, load_model};
use crate::{
    ColorConfig, ColorDetector, DetectError, Detector, OracleConfig, OracleDetector, ReplayDetector,
    TrueObject,
};

/// The grammar of a detector spec, for messages and help texts.
pub const GRAMMAR: &str = "color[:KEY=VALUE,...], oracle[:KEY=VALUE,...], file:PATH, yolo[:MODEL.onnx] or \
                           yolo-ort[:MODEL.onnx]";

/// A detector and its settings, as `--detector` names it.
#[derive(Debug, Clone, PartialEq)]
pub enum DetectorSpec {
    /// `color[:k=v,...]`: the classical colour detector (no model).
    Color(ColorConfig),
    /// `oracle[:k=v,...]`: ground truth of a simulated run, degraded.
    Oracle(OracleConfig),
    /// `file:PATH`: detections from a CSV file (`frame,class,score,x1,y1,x2,y2`).
    File(PathBuf),
    /// `yolo[:PATH]` (tract) or `yolo-ort[:PATH]` (ONNX Runtime): a YOLO ONNX model (`None`: the bundled
    /// model, [`crate::yolo::BUNDLED_MODEL`]), decoded with the counting thresholds
    /// ([`crate::yolo::COUNT_CONF_FRUIT`], [`crate::yolo::COUNT_CONF_TRUSS`]).
    Yolo(Option<PathBuf>, RuntimeKind),
}

impl Default for DetectorSpec {
    /// The bundled YOLO model on tract.
    fn default() -> Self {
        Self::Yolo(None, RuntimeKind::Tract)
    }
}

/// The spec's name of a YOLO runtime.
fn yolo_name(runtime: RuntimeKind) -> &'static str {
    match runtime {
        RuntimeKind::Tract => "yolo",
        RuntimeKind::Ort => "yolo-ort",
    }
}

impl FromStr for DetectorSpec {
    type Err = DetectError;

    /// Parses a spec of [`GRAMMAR`].
    fn from_str(spec: &str) -> Result<Self, DetectError> {
        let err = |message: String| DetectError::Spec {
            spec: spec.to_owned(),
            message,
        };
        let (name, params) = match spec.split_once(':') {
            Some((name, params)) => (name, Some(params)),
            None => (spec, None),
        };
        match (name, params) {
            ("color", None) => Ok(Self::Color(ColorConfig::default())),
            ("color", Some(p)) => Ok(Self::Color(ColorConfig::parse(p)?)),
            ("oracle", None) => Ok(Self::Oracle(OracleConfig::default())),
            ("oracle", Some(p)) => Ok(Self::Oracle(OracleConfig::parse(p)?)),
            ("file", None | Some("")) => Err(err("file: needs a path, e.g. file:detections.csv".into())),
            ("file", Some(path)) => Ok(Self::File(PathBuf::from(path))),
            ("yolo" | "yolo-ort", _) => {
                let runtime = if name == "yolo" {
                    RuntimeKind::Tract
                } else {
                    RuntimeKind::Ort
                };
                match params {
                    None => Ok(Self::Yolo(None, runtime)),
                    Some("") => Err(err(format!(
                        "{name}: needs a model path after the colon, or none for the bundled model"
                    ))),
                    Some(path) => Ok(Self::Yolo(Some(PathBuf::from(path)), runtime)),
                }
            }
            _ => Err(err(format!("unknown detector; expected {GRAMMAR}"))),
        }
    }
}

impl fmt::Display for DetectorSpec {
    /// The spec with every setting spelled out, which parses back to the same spec.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Color(c) => write!(f, "color:{c}"),
            Self::Oracle(c) => write!(f, "oracle:{c}"),
            Self::File(p) => write!(f, "file:{}", p.display()),
            Self::Yolo(None, runtime) => f.write_str(yolo_name(*runtime)),
            Self::Yolo(Some(p), runtime) => write!(f, "{}:{}", yolo_name(*runtime), p.display()),
        }
    }
}

/// Ground truth of a run: fills the objects truly visible in a frame (the oracle's input).
pub type TruthSource = Box<dyn FnMut(FrameIndex, &mut Vec<TrueObject>) -> Result<(), String>>;

/// Recorded detections: fills the detections of a frame (`file:` replays them).
pub type DetectionSource = Box<dyn FnMut(FrameIndex, &mut Vec<Detection>) -> Result<(), String>>;

/// Why a [`Sources`] could not open what it was asked for (any error of the caller's).
pub type SourceError = Box<dyn std::error::Error + Send + Sync>;

/// The recorded inputs some detectors replay, opened by the caller (who knows where runs keep them), and
/// only for the spec that needs them.
pub trait Sources {
    /// The ground truth of the run being detected, for `oracle`.
    ///
    /// # Errors
    /// The run has no ground truth, or it cannot be opened.
    fn truth(&mut self) -> Result<TruthSource, SourceError>;

    /// The detections recorded at `path`, for `file:PATH`.
    ///
    /// # Errors
    /// The file cannot be opened.
    fn detections(&mut self, path: &Path) -> Result<DetectionSource, SourceError>;
}

/// No recorded inputs: for image detectors (`color`, `yolo`) outside a run; `oracle` and `file:` fail with
/// a message saying what they need.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoSources;

impl Sources for NoSources {
    fn truth(&mut self) -> Result<TruthSource, SourceError> {
        Err("the oracle detector needs a simulated run's ground truth".into())
    }

    fn detections(&mut self, path: &Path) -> Result<DetectionSource, SourceError> {
        Err(format!("{} is a detections file; only a run is replayed", path.display()).into())
    }
}

impl DetectorSpec {
    /// Parses a spec of [`GRAMMAR`] (as [`str::parse`] does).
    ///
    /// # Errors
    /// [`DetectError::Spec`]: an unknown detector (the message lists the grammar), or settings that do
    /// not parse (the message names the key).
    pub fn parse(spec: &str) -> Result<Self, DetectError> {
        spec.parse()
    }

    /// The spec as reports print it: the same as `to_string()`.
    #[must_use]
    pub fn describe(&self) -> String {
        self.to_string()
    }

    /// The detector's name: `color`, `oracle`, `file`, `yolo` or `yolo-ort` (the spec without settings).
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Color(_) => "color",
            Self::Oracle(_) => "oracle",
            Self::File(_) => "file",
            Self::Yolo(_, runtime) => yolo_name(*runtime),
        }
    }

    /// Whether the detector looks at images (`color`, `yolo`) rather than replaying what a run recorded
    /// (`oracle`, `file:`).
    #[must_use]
    pub fn sees_images(&self) -> bool {
        matches!(self, Self::Color(_) | Self::Yolo(..))
    }

    /// The detector for a camera with `intrinsics` (those of the colour image; the oracle keeps its
    /// spurious boxes inside that image) that gates depth at `max_depth_m` (the counter's
    /// `CountConfig::max_depth_m`, so detector and counter cut at the same depth), opening what it replays
    /// through `sources`.
    ///
    /// # Errors
    /// [`DetectError::Spec`] for a gate that is not a positive number, [`DetectError::Open`] when
    /// `sources` cannot open the ground truth or detections, and the errors of
    /// [`crate::yolo::load_model`] and [`crate::YoloDetector::new`] for models.
    pub fn build(
        &self,
        intrinsics: &Intrinsics,
        max_depth_m: f64,
        sources: &mut dyn Sources,
    ) -> Result<Box<dyn Detector>, DetectError> {
        match self {
            Self::Color(c) => {
                if !(max_depth_m.is_finite() && max_depth_m > 0.0) {
                    return Err(DetectError::Spec {
                        spec: self.to_string(),
                        message: format!("the depth gate max_depth_m = {max_depth_m} must be > 0"),
                    });
                }
                Ok(Box::new(ColorDetector::new(*c, *intrinsics, max_depth_m)))
            }
            Self::Oracle(c) => {
                let truth = sources.truth().map_err(|cause| DetectError::Open {
                    what: "the oracle's ground truth".into(),
                    cause,
                })?;
                let (w, h) = (intrinsics.width, intrinsics.height);
                Ok(Box::new(OracleDetector::new(*c, w, h, truth)))
            }
            Self::File(p) => {
                let source = sources.detections(p).map_err(|cause| DetectError::Open {
                    what: format!("opening detections {}", p.display()),
                    cause,
                })?;
                Ok(Box::new(ReplayDetector::new(source)))
            }
            Self::Yolo(p, runtime) => {
                let model = load_model(p.as_deref(), &counting_config(*runtime))?;
                Ok(Box::new(counting_detector(model)?))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::tests::all_changed;

    #[test]
    fn specs_print_what_parses_back_to_them() {
        let specs = [
            DetectorSpec::Color(ColorConfig::default()),
            DetectorSpec::Color(all_changed()),
            DetectorSpec::Color(ColorConfig::parse("step=4,truss_link=2").unwrap()),
            DetectorSpec::Oracle(OracleConfig::default()),
            DetectorSpec::Oracle(OracleConfig::parse("miss=0.1,seed=7,min_fruit_vis=0.55").unwrap()),
            DetectorSpec::File("runs/a b/detections.csv".into()),
            DetectorSpec::Yolo(None, RuntimeKind::Tract),
            DetectorSpec::Yolo(None, RuntimeKind::Ort),
            DetectorSpec::Yolo(Some("models/best.onnx".into()), RuntimeKind::Tract),
            DetectorSpec::Yolo(Some("m.onnx".into()), RuntimeKind::Ort),
        ];
        for spec in specs {
            let text = spec.to_string();
            assert_eq!(text.parse::<DetectorSpec>().unwrap(), spec, "{text}");
            assert_eq!(spec.describe(), text);
        }
        let all = DetectorSpec::Color(all_changed()).to_string();
        for key in ColorConfig::keys() {
            assert!(all.contains(&format!("{key}=")), "{key} missing from {all}");
        }
        assert_eq!(DetectorSpec::default().to_string(), "yolo");
    }

    #[test]
    fn the_grammar_parses_each_detector() {
        let p = |s: &str| DetectorSpec::parse(s).unwrap();
        assert_eq!(p("color"), DetectorSpec::Color(ColorConfig::default()));
        let DetectorSpec::Color(c) = p("color:step=4,truss_link=2") else {
            panic!("not a colour spec");
        };
        assert_eq!((c.step, c.truss_link), (4, 2.0));
        assert_eq!(p("color:"), DetectorSpec::Color(ColorConfig::default()));
        assert_eq!(p("oracle"), DetectorSpec::Oracle(OracleConfig::default()));
        assert_eq!(p("file:d.csv"), DetectorSpec::File("d.csv".into()));
        assert_eq!(p("file:C:/x.csv"), DetectorSpec::File("C:/x.csv".into()));
        assert_eq!(p("yolo"), DetectorSpec::Yolo(None, RuntimeKind::Tract));
        assert_eq!(
            p("yolo-ort:m.onnx"),
            DetectorSpec::Yolo(Some("m.onnx".into()), RuntimeKind::Ort)
        );
        assert!(p("color").sees_images() && !p("oracle").sees_images());
        let names = ["color", "oracle:seed=2", "file:x", "yolo", "yolo-ort:m.onnx"].map(|s| p(s).name());
        assert_eq!(names, ["color", "oracle", "file", "yolo", "yolo-ort"]);
    }

    #[test]
    fn bad_specs_say_what_is_wrong() {
        for (spec, says) in [
            (
                "colour",
                "unknown detector; expected color[:KEY=VALUE,...], oracle[:KEY=VALUE,...], file:PATH",
            ),
            ("magic", "yolo[:MODEL.onnx] or yolo-ort[:MODEL.onnx]"),
            ("", "unknown detector"),
            ("yolo:", "needs a model path"),
            ("yolo-ort:", "yolo-ort: needs a model path"),
            ("file:", "needs a path"),
            ("file", "needs a path"),
            ("color:step=0", "step=0 must be a whole number in [1, 16]"),
            ("color:max_depth=0.8", "`max_depth_m`"),
            ("oracle:miss=3", "miss=3 must be in [0, 1]"),
        ] {
            let e = DetectorSpec::parse(spec).unwrap_err().to_string();
            assert!(e.contains(says), "{spec:?}: {e}");
            assert!(
                e.contains(&format!("{spec:?}")) || spec.contains(':'),
                "{spec:?}: {e}"
            );
        }
    }

    /// Sources that hand out fixed objects and detections.
    struct Fixed;

    impl Sources for Fixed {
        fn truth(&mut self) -> Result<TruthSource, SourceError> {
            Ok(Box::new(|_, out: &mut Vec<TrueObject>| {
                out.push(TrueObject {
                    class: truss_core::Class::Truss,
                    bbox: truss_core::BBox::new(10.0, 10.0, 200.0, 300.0),
                    visibility: 1.0,
                });
                Ok(())
            }))
        }

        fn detections(&mut self, _: &Path) -> Result<DetectionSource, SourceError> {
            Ok(Box::new(|frame, out: &mut Vec<Detection>| {
                if frame > 2 {
                    return Err("only 3 frames recorded".into());
                }
                out.push(Detection {
                    class: truss_core::Class::FruitMature,
                    score: 0.9,
                    bbox: truss_core::BBox::new(1.0, 2.0, 3.0, 4.0),
                });
                Ok(())
            }))
        }
    }

    #[test]
    fn build_asks_the_sources_only_for_what_the_spec_replays() {
        let k = Intrinsics::centered(640, 480, 500.0, 500.0);
        let frame = |index| truss_core::Frame {
            index,
            timestamp_s: 0.0,
            rgb: truss_core::RgbImage::black(640, 480),
            depth: None,
            odometry: None,
        };
        let mut out = Vec::new();
        let oracle = DetectorSpec::parse("oracle:miss=0,fp=0,jitter=0").unwrap();
        oracle
            .build(&k, 0.7, &mut Fixed)
            .unwrap()
            .detect(&frame(0), &mut out)
            .unwrap();
        assert_eq!(out.len(), 1);
        let mut file = DetectorSpec::parse("file:any.csv")
            .unwrap()
            .build(&k, 0.7, &mut Fixed)
            .unwrap();
        out.clear();
        file.detect(&frame(1), &mut out).unwrap();
        assert_eq!(out.len(), 1);
        let e = file.detect(&frame(5), &mut out).unwrap_err().to_string();
        assert_eq!(e, "frame 5: only 3 frames recorded");
        // Image detectors need no sources; replaying ones say what they lack.
        let mut colour = DetectorSpec::parse("color")
            .unwrap()
            .build(&k, 0.7, &mut NoSources)
            .unwrap();
        out.clear();
        colour.detect(&frame(0), &mut out).unwrap();
        assert!(out.is_empty());
        let e = oracle.build(&k, 0.7, &mut NoSources).err().unwrap().to_string();
        assert!(e.contains("ground truth"), "{e}");
        let e = DetectorSpec::parse("color")
            .unwrap()
            .build(&k, 0.0, &mut NoSources)
            .err()
            .unwrap();
        assert!(e.to_string().contains("max_depth_m"), "{e}");
    }
}
