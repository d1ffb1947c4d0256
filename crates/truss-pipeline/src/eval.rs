//! `truss eval`'s pipeline: a count folder and its run's ground truth, each file read once, scored by
//! truss-metrics.

use std::collections::BTreeMap;
use std::path::Path;

use truss_core::Class;
use truss_count::CountConfig;
use truss_io::{FrameSource as _, RunReader, count_files, gt_files, paths};
use truss_metrics::{BoxesByFrame, CountEvaluation, CountTruth, GtObject, Hypothesis};

use crate::PipelineError;

/// The ground truth of a simulated run that a count is scored against: the target ridge's truss boxes
/// (gt/trusses_mot.txt), their fruit (gt/trusses.csv), the run's frame count, and seed 000's edge gate
/// band at the run's width (`CountConfig::paper()`), which a truss must enter to be one to count.
///
/// # Errors
/// A missing or malformed ground-truth file.
pub fn read_count_truth(run: &Path) -> Result<CountTruth, PipelineError> {
    let gt_dir = run.join(paths::GT_DIR);
    let mut boxes: BoxesByFrame<GtObject> = BTreeMap::new();
    for r in truss_io::read_mot(&gt_dir.join(gt_files::TRUSSES_MOT))? {
        boxes.entry(r.frame).or_default().push(GtObject {
            id: r.id,
            bbox: r.bbox,
            consider: r.mark > 0.0,
        });
    }
    let fruit = truss_io::read_trusses(&gt_dir.join(gt_files::TRUSSES))?
        .iter()
        .map(|t| (t.id, (t.mature, t.immature)))
        .collect();
    let mut reader = RunReader::open(run)?;
    let scored_band_px = CountConfig::paper().edge_band_px(reader.camera().intrinsics.width);
    let mut frames = 0;
    while reader.next_record()?.is_some() {
        frames += 1;
    }
    Ok(CountTruth {
        boxes,
        fruit,
        frames,
        scored_band_px,
    })
}

/// Scores the count in `out` against the ground truth of `run`. With `detections` (the detections file
/// the count ran on and the score a truss detection needs), also splits the count's misses between the
/// detector and the tracker.
///
/// The count must be complete and made from `run` ([`truss_io::check_count`]).
///
/// # Errors
/// A missing or malformed file, a count that is incomplete, mixed or made from another run, or a
/// `min_score` outside [0, 1].
pub fn evaluate(
    run: &Path,
    out: &Path,
    detections: Option<(&Path, f32)>,
) -> Result<CountEvaluation, PipelineError> {
    truss_io::check_count(out, Some(run))?;
    score(run, out, detections)
}

/// [`evaluate`] without checking that the count was made from `run` itself: for a count of a recording
/// of that run (the recording's identity is not the run directory's). The count must still be whole.
///
/// # Errors
/// As [`evaluate`].
pub fn score(
    run: &Path,
    out: &Path,
    detections: Option<(&Path, f32)>,
) -> Result<CountEvaluation, PipelineError> {
    truss_io::check_count(out, None)?;
    let truth = read_count_truth(run)?;
    let mot = truss_io::read_mot(&out.join(count_files::TRACKS))?;
    let tracks = crate::count::hypotheses_by_frame(mot.into_iter().map(|r| (r.frame, r.id, r.bbox)));
    let counted = truss_io::read_tuples(&out.join(count_files::TUPLES))?;
    let detections = match detections {
        Some((_, min_score)) if !(0.0..=1.0).contains(&min_score) => {
            return Err(PipelineError::Setting(format!(
                "--min-score {min_score} must lie in [0, 1]"
            )));
        }
        Some((path, min_score)) => Some(truss_hypotheses(path, min_score)?),
        None => None,
    };
    Ok(truss_metrics::evaluate_count(
        &truth,
        &tracks,
        &counted,
        detections.as_ref(),
    ))
}

/// The truss detections of a detections file scoring `min_score` or more, by 1-based MOT frame, each a
/// one-frame hypothesis with an id of its own.
fn truss_hypotheses(path: &Path, min_score: f32) -> Result<BoxesByFrame<Hypothesis>, PipelineError> {
    let mut next_id = 0;
    let mut out = BTreeMap::new();
    for (frame, dets) in truss_io::read_detections(path)? {
        let h: Vec<Hypothesis> = dets
            .iter()
            .filter(|d| d.class == Class::Truss && d.score >= min_score)
            .map(|d| {
                next_id += 1;
                Hypothesis {
                    id: next_id,
                    bbox: d.bbox,
                }
            })
            .collect();
        out.insert(frame + 1, h);
    }
    Ok(out)
}
