//! truss's counter: seed 000's tracking and counting with odometry-based inter-frame prediction (§2.3.2)
//! and the improvements of [`CountConfig`], as a streaming [`Counter`]. One file per job:
//!
//! - `track`: the truss tracks: prediction, matches, reporting, coasting and new tracks;
//! - `assoc`: association by IoU (greedy or Hungarian, with the cascade) and its reusable buffers;
//! - `fruit`: the 3D fruit tracks that count each fruit once over all views;
//! - `slip`: the fruit's vote on the odometry's error, which corrects wheel slips;
//! - `finalise`: post-processing (seed 000 Fig. 8) and the final record of a track.

mod assoc;
mod finalise;
mod fruit;
mod slip;
mod track;

use std::time::{Duration, Instant};

use truss_core::{BBox, Camera, Detection, Frame, FrameIndex, Intrinsics};

use crate::config::FruitCount;
use crate::tuple::{FrameInput, Tuple, build_tuples};
use crate::{CountConfig, CountError, CountSummary, Counter, TrackBox, TrussRecord};

use assoc::Scratch;
use finalise::Reference;
use fruit::FruitTrack;
use track::Track;

/// truss's counter: seed 000's tracker with the improvements of [`CountConfig`].
pub struct TrussCounter {
    config: CountConfig,
    k: Intrinsics,
    tracks: Vec<Track>,
    next_id: u64,
    finals: Vec<TrussRecord>,
    frame_boxes: Vec<TrackBox>,
    summary: CountSummary,
    /// Correction added to the odometry, metres.
    odometry_offset_m: f64,
    last_odometry: Option<(FrameIndex, f64)>,
    reference: Reference,
    /// Every fruit followed across frames, whichever truss it appears in.
    fruits: Vec<FruitTrack>,
    /// Time spent in steps 3–10 of `push` (everything but building the tuples).
    assoc_time: Duration,
    /// The part of `assoc_time` spent following fruit.
    fruit_time: Duration,
    /// Buffers reused from frame to frame.
    scratch: Scratch,
}

impl TrussCounter {
    /// A counter for frames of `camera`.
    #[must_use]
    pub fn new(config: CountConfig, camera: &Camera) -> Self {
        Self {
            config,
            k: camera.intrinsics,
            tracks: Vec::new(),
            next_id: 1,
            finals: Vec::new(),
            frame_boxes: Vec::new(),
            summary: CountSummary::default(),
            odometry_offset_m: 0.0,
            last_odometry: None,
            reference: Reference::default(),
            fruits: Vec::new(),
            assoc_time: Duration::ZERO,
            fruit_time: Duration::ZERO,
            scratch: Scratch::default(),
        }
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &CountConfig {
        &self.config
    }

    /// Whether `b` lies inside the image, touching none of its borders (within `edge_touch_px`).
    fn inside_image(&self, b: &BBox) -> bool {
        let (w, h) = (self.k.width as f32, self.k.height as f32);
        let e = self.config.edge_touch_px;
        b.x1 > e && b.x2 < w - e && b.y1 > e && b.y2 < h - e
    }

    /// Step 1: checks the frame's size, order and odometry, and counts it. Returns its odometry and the
    /// previous frame's index.
    fn check_frame(&mut self, frame: &Frame) -> Result<(f64, Option<FrameIndex>), CountError> {
        if frame.rgb.width() != self.k.width || frame.rgb.height() != self.k.height {
            return Err(CountError::FrameSize {
                frame: frame.index,
                width: frame.rgb.width(),
                height: frame.rgb.height(),
                expected_width: self.k.width,
                expected_height: self.k.height,
            });
        }
        let odo = frame
            .odometry
            .ok_or(CountError::NoOdometry { frame: frame.index })?;
        if let Some((prev_frame, prev)) = self.last_odometry {
            if frame.index <= prev_frame {
                return Err(CountError::FrameOrder {
                    frame: frame.index,
                    previous: prev_frame,
                });
            }
            if odo.x_m < prev - self.config.max_backward_m {
                return Err(CountError::OdometryBackwards {
                    frame: frame.index,
                    x_m: odo.x_m,
                    previous_m: prev,
                });
            }
        }
        let previous_frame = self.last_odometry.map(|(f, _)| f);
        self.last_odometry = Some((frame.index, odo.x_m));
        self.summary.frames += 1;
        if frame.depth.is_none() {
            self.summary.frames_without_depth += 1;
        }
        Ok((odo.x_m, previous_frame))
    }

    /// Step 2: the frame's tuples with the robot at `s` (depth, gates, ripeness: [`build_tuples`]).
    fn tuples(&mut self, frame: &Frame, detections: &[Detection], s: f64) -> Vec<Tuple> {
        let input = FrameInput {
            frame: frame.index,
            rgb: &frame.rgb,
            depth: frame.depth.as_ref(),
            detections,
        };
        let (tuples, stats) = build_tuples(&self.config, &self.k, &input, s);
        self.summary.stats.add(&stats);
        tuples
    }
}

impl Counter for TrussCounter {
    /// Steps: 1. check the frame and its odometry; 2. the tuples; 3. predict every track seen in the last
    /// t frames; 4. predict the fruit tracks, correcting the odometry where they show a slip; 5. mark
    /// occluded tuples for post-processing; 6. associate by IoU; 7. give every tuple its truss id; 8.
    /// follow the fruit; 9. update the matched tracks, coast the missed and start new ones; 10. finalise
    /// the tracks that can no longer match (the boxes of those that count are the push's output).
    fn push(&mut self, frame: &Frame, detections: &[Detection]) -> Result<(), CountError> {
        // 1. Inputs.
        self.frame_boxes.clear();
        let (odometry_m, previous_frame) = self.check_frame(frame)?;
        // 2. Tuples, with the robot where the odometry and every slip corrected so far put it.
        let mut s = odometry_m + self.odometry_offset_m;
        let mut tuples = self.tuples(frame, detections, s);
        let start = Instant::now();
        let mut sc = std::mem::take(&mut self.scratch);
        // 3. Candidates: tracks seen within the last t frames, and the boxes they may match.
        self.predict_candidates(frame.index, s, &tuples, &mut sc);
        let distinct_fruit = self.config.fruit_count == FruitCount::Distinct3d;
        // 4. The fruit tracks' predictions, and the odometry correction where they show a slip.
        if distinct_fruit {
            self.predict_fruits(frame.index, s, &tuples, &mut sc);
            if self.config.odometry_correction {
                s = self.correct_slip(frame.index, previous_frame, s, &mut tuples, &mut sc);
            }
        }
        // 5. Post-processing's marks.
        if self.config.occlusion_compensation || self.config.edge_compensation {
            self.post_process_frame(&mut tuples);
        }
        // 6. Association.
        self.associate(&mut sc);
        // 7. Truss ids.
        self.label_tuples(&mut tuples, &mut sc);
        // 8. Fruit.
        if distinct_fruit {
            self.follow_fruits(frame.index, s, &tuples, &mut sc);
        }
        // 9. Tracks.
        self.update_tracks(frame.index, tuples, &sc);
        self.scratch = sc;
        // 10. Finalisation.
        self.finalise_gone(frame.index, s);
        self.assoc_time += start.elapsed();
        Ok(())
    }

    fn frame_tracks(&self) -> &[TrackBox] {
        &self.frame_boxes
    }

    fn drain_final(&mut self, out: &mut Vec<TrussRecord>) {
        out.append(&mut self.finals);
    }

    fn finish(&mut self, out: &mut Vec<TrussRecord>) -> CountSummary {
        self.frame_boxes.clear();
        self.finalise_all();
        out.append(&mut self.finals);
        self.summary
    }

    /// Prediction, assignment, track and fruit-track updates and finalisation (steps 3–10 of `push`).
    fn assoc_time(&self) -> Option<Duration> {
        Some(self.assoc_time)
    }

    /// Following fruit across frames (the fruit tracks, which no baseline tracker has).
    fn fruit_time(&self) -> Option<Duration> {
        Some(self.fruit_time)
    }
}
