//! Detectors for a run directory: truss-detect's [`DetectorSpec`] built over the run's ground truth
//! (the oracle's `gt/boxes.csv`) and detection files, opened with truss-io's readers.

use std::path::Path;

use truss_core::Intrinsics;
use truss_detect::{DetectionSource, Detector, DetectorSpec, SourceError, Sources, TrueObject, TruthSource};
use truss_io::{BoxesReader, DetectionsReader, GtBox, RunReader, gt_files, paths};

use crate::PipelineError;

/// The counter's default depth gate (`CountConfig::max_depth_m`), for commands that build a detector
/// without counting settings.
#[must_use]
pub fn default_max_depth_m() -> f64 {
    truss_count::CountConfig::default().max_depth_m
}

/// The detector `spec` names, for the run directory `run` (where the oracle finds its ground truth)
/// whose colour camera has `intrinsics`, gating depth at `max_depth_m` (the counter's gate).
///
/// # Errors
/// As [`DetectorSpec::build`]; the oracle on a run without `gt/boxes.csv`.
pub fn build_detector(
    spec: &DetectorSpec,
    run: &Path,
    intrinsics: &Intrinsics,
    max_depth_m: f64,
) -> Result<Box<dyn Detector>, PipelineError> {
    Ok(spec.build(intrinsics, max_depth_m, &mut RunFiles { run })?)
}

/// A run directory's files, opened with truss-io's readers for [`DetectorSpec::build`].
struct RunFiles<'a> {
    run: &'a Path,
}

impl Sources for RunFiles<'_> {
    fn truth(&mut self) -> Result<TruthSource, SourceError> {
        let path = self.run.join(paths::GT_DIR).join(gt_files::BOXES);
        if !path.is_file() {
            return Err(format!(
                "the oracle detector needs a simulated run's {} ({} is missing); use --detector file:PATH for other runs",
                gt_files::BOXES,
                path.display()
            )
            .into());
        }
        let mut reader = BoxesReader::open(&path)?;
        let mut buf: Vec<GtBox> = Vec::new();
        Ok(Box::new(move |frame, out: &mut Vec<TrueObject>| {
            reader.boxes_for(frame, &mut buf).map_err(|e| e.to_string())?;
            out.extend(buf.iter().map(|b| TrueObject {
                class: b.class,
                bbox: b.bbox,
                visibility: b.visibility,
            }));
            Ok(())
        }))
    }

    fn detections(&mut self, path: &Path) -> Result<DetectionSource, SourceError> {
        check_detection_frames(path, self.run)?;
        let mut reader = DetectionsReader::open(path)?;
        Ok(Box::new(move |frame, out| {
            reader.detections_for(frame, out).map_err(|e| e.to_string())
        }))
    }
}

/// Checks that the detections file at `path` belongs to the run at `run`: it holds detections, and
/// every frame it names is a frame of the run (a file of another run, or shifted frames, would otherwise
/// count nothing and look like an empty row).
fn check_detection_frames(path: &Path, run: &Path) -> Result<(), SourceError> {
    let detected = truss_io::read_detections(path)?;
    if detected.is_empty() {
        return Err(format!(
            "{}: holds no detections (only its header): nothing to count; was it written for this run?",
            path.display()
        )
        .into());
    }
    let mut reader = RunReader::open(run)?;
    let mut frames = std::collections::BTreeSet::new();
    while let Some(r) = reader.next_record()? {
        frames.insert(r.frame);
    }
    if let Some(stray) = detected.keys().find(|f| !frames.contains(f)) {
        let range = match (frames.first(), frames.last()) {
            (Some(a), Some(b)) => format!("frames {a} to {b}"),
            _ => "no frames".to_owned(),
        };
        return Err(format!(
            "{}: names frame {stray}, which {} does not have (it has {range}): the detections are not this run's",
            path.display(),
            run.display()
        )
        .into());
    }
    Ok(())
}
