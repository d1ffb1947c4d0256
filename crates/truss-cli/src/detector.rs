//! Detector specs of `--detector`: `oracle[:k=v,...]` and `file:PATH` (and, in later work, `color` and
//! `yolo[:PATH]`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use truss_core::Detection;
use truss_detect::{Detector, OracleConfig, OracleDetector, ReplayDetector, TrueObject};
use truss_io::{BoxesReader, DetectionsReader, GtBox, gt_files, paths};

/// A parsed `--detector` value.
#[derive(Debug, Clone, PartialEq)]
pub enum DetectorSpec {
    /// Ground truth of a simulated run, degraded.
    Oracle(OracleConfig),
    /// Detections from a CSV file.
    File(PathBuf),
}

impl DetectorSpec {
    /// Parses a spec.
    pub fn parse(spec: &str) -> Result<Self> {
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
        if spec == "color" || spec.starts_with("yolo") {
            bail!(
                "--detector {spec}: not available yet in this build; use oracle[:miss=..,fp=..,jitter=..] on simulated runs \
                 or file:PATH with detections from any model"
            );
        }
        bail!(
            "unknown detector {spec:?}; expected oracle[:miss=0.05,fp=0.03,jitter=0.05,flip=0.02,seed=1] or file:PATH"
        )
    }

    /// The short name used in reports.
    pub fn describe(&self) -> String {
        match self {
            Self::Oracle(c) => format!(
                "oracle:miss={},fp={},jitter={},flip={},seed={}",
                c.miss, c.fp, c.jitter, c.flip, c.seed
            ),
            Self::File(p) => format!("file:{}", p.display()),
        }
    }

    /// The detector for a run directory.
    pub fn build(&self, run: &Path, width: u32, height: u32) -> Result<Box<dyn Detector>> {
        match self {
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
