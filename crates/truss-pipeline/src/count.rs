//! `truss count`'s pipeline: frames from any source, through a detector and the counter, into a count
//! folder (tuples.csv, fruits.csv, tracks_mot.txt, summary.json).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use truss_core::{BBox, Detection, Frame, FruitRecord, TupleRow};
use truss_count::{CountConfig, CountSummary, Counter, TrackBox, TrussCounter, TrussRecord};
use truss_detect::Detector;
use truss_io::{CountSummaryFile, FrameSource, IoError, MotRecord, MotWriter, count_files, round_to};
use truss_metrics::{BoxesByFrame, Hypothesis};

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
/// Every file appears whole or not at all, and summary.json, the manifest (the source's identity and
/// the other files' hashes), comes last: an earlier count's manifest in `out` is removed first, so an
/// interrupted count leaves a folder that [`truss_io::check_count`] refuses. (Callers that take `--out`
/// from a user check the folder first with [`truss_io::prepare_output`].)
///
/// Steps: 1. per frame, detect, push to the counter (timed) and collect the boxes of the tracks it ended;
/// 2. finalise the tracks left; 3. write the track boxes, the trusses, their fruit and, last, the summary.
///
/// # Errors
/// A frame that cannot be read, a source without frames, a detector or counter failure, or an output
/// that cannot be written.
pub fn count_run(
    run: &Path,
    source: &mut dyn FrameSource,
    detector: &mut dyn Detector,
    detector_spec: &str,
    config: &CountConfig,
    out: &Path,
    progress: &mut dyn FnMut(),
) -> Result<CountOutcome, PipelineError> {
    let identity = truss_io::source_identity(run)?;
    let manifest = out.join(count_files::SUMMARY);
    if manifest.exists() {
        std::fs::remove_file(&manifest).map_err(|e| IoError::os(&manifest, e))?;
    }
    let counter = Box::new(TrussCounter::new(config.clone(), source.camera()));
    let mut lane = Lane::create(out, counter)?;
    let mut detections = Vec::new();
    // 1. Detect, count and collect the ended tracks' boxes.
    while let Some(frame) = source.next_frame() {
        let frame = frame?;
        detections.clear();
        detector.detect(&frame, &mut detections)?;
        lane.push(run, &frame, &detections)?;
        progress();
    }
    if lane.frames == 0 {
        return Err(PipelineError::NoFrames { run: run.to_owned() });
    }
    // 2. The tracks still open, and 3. the count's files, the manifest last.
    let push_time = lane.push_time;
    let (summary, ..) = lane.finish()?;
    let post_detection_fps = summary.frames as f64 / push_time.as_secs_f64().max(1e-9);
    let mut file = summary_file(&summary, detector_spec, config, post_detection_fps);
    file.source = identity;
    file.recorded_at_unix_s = source.recorded_at_unix_s();
    file.detections_dropped = detector.dropped();
    file.files = truss_io::count_file_hashes(out)?;
    truss_io::write_json(&manifest, &file)?;
    Ok(CountOutcome {
        summary,
        post_detection_fps,
    })
}

/// One counter filling one count folder as frames arrive: its track boxes and final trusses are
/// collected, its pushes are timed.
pub(crate) struct Lane {
    /// The counter.
    pub counter: Box<dyn Counter>,
    /// Every box released so far, written to tracks_mot.txt in frame order at the end (a track's boxes
    /// are released when it ends).
    boxes: Vec<TrackBox>,
    records: Vec<TrussRecord>,
    dir: PathBuf,
    /// Time spent in the counter's pushes.
    pub push_time: Duration,
    /// Frames pushed.
    pub frames: u64,
}

impl Lane {
    /// A lane writing into the folder `dir` (created).
    pub fn create(dir: &Path, counter: Box<dyn Counter>) -> Result<Self, PipelineError> {
        std::fs::create_dir_all(dir).map_err(|e| IoError::os(dir, e))?;
        Ok(Self {
            counter,
            boxes: Vec::new(),
            records: Vec::new(),
            dir: dir.to_owned(),
            push_time: Duration::ZERO,
            frames: 0,
        })
    }

    /// Pushes one frame (timed), writes the boxes it reports and collects the trusses it finalised.
    pub fn push(&mut self, run: &Path, frame: &Frame, detections: &[Detection]) -> Result<(), PipelineError> {
        let t = Instant::now();
        self.counter
            .push(frame, detections)
            .map_err(|source| PipelineError::Count {
                run: run.to_owned(),
                source,
            })?;
        self.push_time += t.elapsed();
        self.frames += 1;
        self.boxes.extend_from_slice(self.counter.frame_tracks());
        self.counter.drain_final(&mut self.records);
        Ok(())
    }

    /// Finalises the counter and writes the folder's tracks_mot.txt (by frame, then track id),
    /// tuples.csv and fruits.csv. Returns the totals, the counted trusses' rows by id, and the track
    /// boxes as written.
    pub fn finish(mut self) -> Result<(CountSummary, Vec<TupleRow>, Vec<TrackBox>), PipelineError> {
        let summary = self.counter.finish(&mut self.records);
        self.boxes.extend_from_slice(self.counter.frame_tracks());
        self.boxes.sort_by_key(|b| (b.frame, b.id));
        let mut mot = MotWriter::create(&self.dir.join(count_files::TRACKS))?;
        write_track_boxes(&mut mot, &self.boxes)?;
        mot.finish()?;
        self.records.sort_by_key(|r| r.id);
        let rows: Vec<TupleRow> = self.records.iter().map(TrussRecord::row).collect();
        truss_io::write_tuples(&self.dir.join(count_files::TUPLES), &rows)?;
        let fruits: Vec<FruitRecord> = self
            .records
            .iter()
            .flat_map(|r| r.fruits.iter().copied())
            .collect();
        truss_io::write_counted_fruits(&self.dir.join(count_files::FRUITS), &fruits)?;
        Ok((summary, rows, self.boxes))
    }
}

/// Writes a counter's boxes of one frame as MOTChallenge hypotheses (1-based frames).
///
/// # Errors
/// The write fails.
pub fn write_track_boxes(mot: &mut MotWriter, boxes: &[TrackBox]) -> Result<(), PipelineError> {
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

/// The contents of summary.json for a count: its totals, the detector spec, every setting, and the speed
/// (its source, file hashes and dropped detections are left empty for the caller to fill).
#[must_use]
pub fn summary_file(
    s: &CountSummary,
    detector_spec: &str,
    config: &CountConfig,
    fps: f64,
) -> CountSummaryFile {
    let st = &s.stats;
    CountSummaryFile {
        truss_version: env!("CARGO_PKG_VERSION").to_owned(),
        source: truss_io::SourceIdentity {
            path: String::new(),
            hash: String::new(),
        },
        recorded_at_unix_s: None,
        files: std::collections::BTreeMap::new(),
        detections_dropped: 0,
        trusses: s.trusses,
        mature: s.mature,
        immature: s.immature,
        frames: s.frames,
        detector: detector_spec.to_owned(),
        // A table of plain fields and string-keyed enums: serde_json cannot fail on it.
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

/// Track boxes `(1-based MOT frame, id, box)` as MOT hypotheses by frame, for scoring: a count's own
/// boxes or those read back from its tracks_mot.txt.
pub(crate) fn hypotheses_by_frame(
    boxes: impl IntoIterator<Item = (u64, u64, BBox)>,
) -> BoxesByFrame<Hypothesis> {
    let mut tracks = BoxesByFrame::new();
    for (frame, id, bbox) in boxes {
        tracks.entry(frame).or_default().push(Hypothesis { id, bbox });
    }
    tracks
}
