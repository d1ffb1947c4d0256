//! `truss count`'s pipeline: frames from any source, through a detector and the counter, into a count
//! folder (tuples.csv, fruits.csv, tracks_mot.txt, summary.json).

use std::path::Path;
use std::time::{Duration, Instant};

use truss_count::{CountConfig, CountSummary, Counter, TrussCounter, TrussRecord};
use truss_detect::Detector;
use truss_io::{CountSummaryFile, FrameSource, MotRecord, MotWriter, count_files, round_to};

use crate::PipelineError;

/// What [`count_run`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct CountOutcome {
    /// The totals.
    pub summary: CountSummary,
    /// Frames/s of everything after detection.
    pub post_detection_fps: f64,
}

/// Counts every frame of `source` (the run at `run`, named in errors) with `detector` into the folder
/// `out`, calling `progress` after each frame. `detector_spec` is the detector as its spec, written to
/// summary.json so that the run can be reproduced.
///
/// Steps: 1. per frame, detect, push to the counter (timed) and write the tracks' boxes; 2. finalise the
/// tracks left; 3. write the trusses, their fruit and the summary.
///
/// # Errors
/// A frame that cannot be read, a detector or counter failure, or an output that cannot be written.
pub fn count_run(
    run: &Path,
    source: &mut dyn FrameSource,
    detector: &mut dyn Detector,
    detector_spec: &str,
    config: &CountConfig,
    out: &Path,
    progress: &mut dyn FnMut(),
) -> Result<CountOutcome, PipelineError> {
    std::fs::create_dir_all(out).map_err(|e| truss_io::IoError::Os {
        path: out.to_owned(),
        source: e,
    })?;
    let mut mot = MotWriter::create(&out.join(count_files::TRACKS))?;
    let mut counter = TrussCounter::new(config.clone(), source.camera());
    let mut detections = Vec::new();
    let mut records: Vec<TrussRecord> = Vec::new();
    let mut count_time = Duration::ZERO;
    // 1. Detect, count and write each frame's track boxes.
    while let Some(frame) = source.next_frame() {
        let frame = frame?;
        detections.clear();
        detector.detect(&frame, &mut detections)?;
        let t = Instant::now();
        counter
            .push(&frame, &detections)
            .map_err(|source| PipelineError::Count {
                run: run.to_owned(),
                source,
            })?;
        count_time += t.elapsed();
        write_track_boxes(&mut mot, counter.frame_tracks())?;
        counter.drain_final(&mut records);
        progress();
    }
    // 2. The tracks still open.
    let summary = counter.finish(&mut records);
    mot.finish()?;
    // 3. The count's files.
    records.sort_by_key(|r| r.id);
    write_records(out, &records)?;
    let post_detection_fps = summary.frames as f64 / count_time.as_secs_f64().max(1e-9);
    let file = summary_file(&summary, detector_spec, config, post_detection_fps);
    truss_io::write_json(&out.join(count_files::SUMMARY), &file)?;
    Ok(CountOutcome {
        summary,
        post_detection_fps,
    })
}

/// Writes a counter's boxes of one frame as MOTChallenge hypotheses (1-based frames).
///
/// # Errors
/// The write fails.
pub fn write_track_boxes(mot: &mut MotWriter, boxes: &[truss_count::TrackBox]) -> Result<(), PipelineError> {
    for b in boxes {
        mot.write(&MotRecord {
            frame: b.frame + 1,
            id: b.id,
            bbox: b.bbox,
            mark: 1.0,
            class: 1,
            visibility: 1.0,
        })?;
    }
    Ok(())
}

/// Writes the counted trusses (sorted by id) to `out`'s tuples.csv and their fruit to fruits.csv.
///
/// # Errors
/// A file cannot be written.
pub fn write_records(out: &Path, records: &[TrussRecord]) -> Result<(), PipelineError> {
    let rows: Vec<truss_core::TupleRow> = records.iter().map(TrussRecord::row).collect();
    truss_io::write_tuples(&out.join(count_files::TUPLES), &rows)?;
    let fruits: Vec<truss_core::FruitRecord> =
        records.iter().flat_map(|r| r.fruits.iter().copied()).collect();
    truss_io::write_counted_fruits(&out.join(count_files::FRUITS), &fruits)?;
    Ok(())
}

/// The contents of summary.json for a count: its totals, the detector spec, every setting, and the speed.
#[must_use]
pub fn summary_file(
    s: &CountSummary,
    detector_spec: &str,
    config: &CountConfig,
    fps: f64,
) -> CountSummaryFile {
    let st = &s.stats;
    CountSummaryFile {
        trusses: s.trusses,
        mature: s.mature,
        immature: s.immature,
        frames: s.frames,
        detector: detector_spec.to_owned(),
        settings: serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        frames_without_depth: s.frames_without_depth,
        fruits_detected: st.fruits,
        fruits_without_depth: st.fruits_without_depth,
        fruits_ambiguous_depth: st.fruits_ambiguous_depth,
        fruits_beyond_gate: st.fruits_beyond_gate,
        fruits_unassigned: st.fruits_unassigned,
        trusses_detected: st.trusses,
        trusses_beyond_gate: st.trusses_beyond_gate,
        trusses_without_fruit: st.trusses_without_fruit,
        trusses_at_edge: st.trusses_at_edge,
        unconfirmed_tracks: s.unconfirmed_tracks,
        fruitless_tracks: s.fruitless_tracks,
        ripeness_disagreements: st.ripeness_disagreements,
        odometry_correction_m: round_to(s.odometry_correction_m, 4),
        post_detection_fps: round_to(fps, 1),
    }
}
