//! Detector specs of `--detector`: `color[:k=v,...]`, `oracle[:k=v,...]` and `file:PATH` (and, in later
//! work, `yolo[:PATH]`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use truss_core::{Detection, Intrinsics};
use truss_detect::{
    ColorConfig, ColorDetector, Detector, OracleConfig, OracleDetector, ReplayDetector, TrueObject,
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
        if spec.starts_with("yolo") {
            bail!(
                "--detector {spec}: not available yet in this build; use color[:k=v,...], \
                 oracle[:miss=..,fp=..,jitter=..] on simulated runs or file:PATH with detections from any model"
            );
        }
        bail!(
            "unknown detector {spec:?}; expected color[:step=2,max_depth=0.7,...], \
             oracle[:miss=0.05,fp=0.03,jitter=0.05,flip=0.02,seed=1] or file:PATH"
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
        }
    }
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
        let e = DetectorSpec::parse("yolo").unwrap_err().to_string();
        assert!(e.contains("color"), "{e}");
        let e = DetectorSpec::parse("colour").unwrap_err().to_string();
        assert!(e.contains("color[:"), "{e}");
    }
}
