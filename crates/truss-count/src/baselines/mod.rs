//! The baselines of seed 000's comparison and the trackers people pick today, behind the same streaming
//! [`Counter`] interface as truss's own tracker and fed the same tuples ([`build_tuples`]: depth gate, edge
//! gate, fruit assigned to trusses, ripeness), so every method sees the same detections after the same
//! gates.
//!
//! - [`SortCounter`]: SORT (Bewley et al. 2016), Kalman filter on `[cx, cy, s, r]` + Hungarian on IoU.
//! - [`ByteTrackCounter`]: ByteTrack (Zhang et al. 2022), two-stage association of high and low scores.
//! - [`DeepSortCounter`]: DeepSORT (Wojke et al. 2017) with a colour histogram as appearance.
//! - [`DensityCounter`]: seed 000 §3.3's density estimation (eqs. 10–11), no tracking.
//!
//! The trackers count a truss per track they confirmed (reported at least once by their own output rule)
//! and give it the fruit of its best view, the tuple with the most fruit (seed 000 Figs. 6–7). A track's
//! boxes are held until the tracker reports it, then released with their frames (the convention of
//! [`crate::TrussCounter`]: confirmation costs no frames in the MOT output); boxes of tracks never reported
//! are dropped. Matched tracks report the detection's box, coasted ones the tracker's prediction.

mod bytetrack;
mod deepsort;
mod density;
mod kalman;
mod sort;

pub use bytetrack::{ByteTrackConfig, ByteTracker};
pub use deepsort::{DeepSortConfig, DeepSortTracker};
pub use density::{DensityConfig, DensityCounter};
pub use sort::{SortConfig, SortTracker};

use std::collections::BTreeMap;

use truss_core::{BBox, Camera, Detection, Frame, FrameIndex, Intrinsics, RgbImage};

use crate::tuple::{FrameInput, Tuple, build_tuples};
use crate::{CountConfig, CountError, CountSummary, Counter, TrackBox, TrussRecord};

/// One truss box handed to a box tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoredBox {
    /// The box.
    pub bbox: BBox,
    /// The detector's score.
    pub score: f32,
}

/// What a box tracker did with one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackerStep {
    /// `(track, box index)` for every track matched to or started from a box of this frame.
    pub assigned: Vec<(u64, usize)>,
    /// The tracks the tracker outputs for this frame by its published rule, with the box it outputs.
    pub reported: Vec<(u64, BBox)>,
    /// Tracks deleted in this frame.
    pub removed: Vec<u64>,
}

impl TrackerStep {
    /// Empties it for the next frame.
    pub fn clear(&mut self) {
        self.assigned.clear();
        self.reported.clear();
        self.removed.clear();
    }
}

/// A multi-object tracker over boxes: SORT, ByteTrack, DeepSORT.
pub trait BoxTracker {
    /// Processes one frame's boxes into `out` (which the caller has cleared). `rgb` is the frame, for
    /// appearance.
    fn step(&mut self, rgb: &RgbImage, boxes: &[ScoredBox], out: &mut TrackerStep);
}

/// `[x1, y1, x2, y2]` in f64.
pub(crate) fn corners(b: &BBox) -> [f64; 4] {
    [f64::from(b.x1), f64::from(b.y1), f64::from(b.x2), f64::from(b.y2)]
}

/// A box from f64 corners.
pub(crate) fn to_bbox(b: [f64; 4]) -> BBox {
    BBox::new(b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32)
}

/// One tracker track as the counter sees it.
#[derive(Debug, Clone)]
struct Ledger {
    best: Tuple,
    first_frame: FrameIndex,
    last_frame: FrameIndex,
    hits: u32,
    pending: Vec<TrackBox>,
    confirmed: bool,
}

/// Checks of a frame shared by every baseline: its size and its order.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameGuard {
    k: Intrinsics,
    last: Option<FrameIndex>,
}

impl FrameGuard {
    pub(crate) fn new(camera: &Camera) -> Self {
        Self {
            k: camera.intrinsics,
            last: None,
        }
    }

    pub(crate) fn check(&mut self, frame: &Frame) -> Result<(), CountError> {
        if frame.rgb.width() != self.k.width || frame.rgb.height() != self.k.height {
            return Err(CountError::FrameSize {
                frame: frame.index,
                width: frame.rgb.width(),
                height: frame.rgb.height(),
                expected_width: self.k.width,
                expected_height: self.k.height,
            });
        }
        if let Some(prev) = self.last
            && frame.index <= prev
        {
            return Err(CountError::FrameOrder {
                frame: frame.index,
                previous: prev,
            });
        }
        self.last = Some(frame.index);
        Ok(())
    }
}

/// A [`Counter`] around a [`BoxTracker`]: tuples in, confirmed tracks out as counted trusses with their
/// best view.
pub struct TrackerCounter<T> {
    tracker: T,
    tuples_config: CountConfig,
    k: Intrinsics,
    guard: FrameGuard,
    ledgers: BTreeMap<u64, Ledger>,
    step: TrackerStep,
    frame_boxes: Vec<TrackBox>,
    finals: Vec<TrussRecord>,
    summary: CountSummary,
    assoc_time: std::time::Duration,
}

/// SORT as a counter.
pub type SortCounter = TrackerCounter<SortTracker>;
/// ByteTrack as a counter.
pub type ByteTrackCounter = TrackerCounter<ByteTracker>;
/// DeepSORT as a counter.
pub type DeepSortCounter = TrackerCounter<DeepSortTracker>;

impl TrackerCounter<SortTracker> {
    /// SORT on the tuples of `tuples` (its gates), for frames of `camera`.
    #[must_use]
    pub fn sort(config: SortConfig, tuples: CountConfig, camera: &Camera) -> Self {
        Self::with_tracker(SortTracker::new(config), tuples, camera)
    }
}

impl TrackerCounter<ByteTracker> {
    /// ByteTrack on the tuples of `tuples`; its detection score floor is lowered to ByteTrack's low
    /// threshold, since the second association stage exists for low-score boxes.
    #[must_use]
    pub fn bytetrack(config: ByteTrackConfig, mut tuples: CountConfig, camera: &Camera) -> Self {
        tuples.min_score = tuples.min_score.min(config.low_thresh);
        Self::with_tracker(ByteTracker::new(config), tuples, camera)
    }
}

impl TrackerCounter<DeepSortTracker> {
    /// DeepSORT on the tuples of `tuples`; detections below its `min_confidence` are dropped first.
    #[must_use]
    pub fn deepsort(config: DeepSortConfig, mut tuples: CountConfig, camera: &Camera) -> Self {
        tuples.min_score = tuples.min_score.max(config.min_confidence);
        Self::with_tracker(DeepSortTracker::new(config), tuples, camera)
    }
}

impl<T: BoxTracker> TrackerCounter<T> {
    /// A counter around `tracker`, building tuples with `tuples`' gates.
    #[must_use]
    pub fn with_tracker(tracker: T, tuples: CountConfig, camera: &Camera) -> Self {
        Self {
            tracker,
            tuples_config: tuples,
            k: camera.intrinsics,
            guard: FrameGuard::new(camera),
            ledgers: BTreeMap::new(),
            step: TrackerStep::default(),
            frame_boxes: Vec::new(),
            finals: Vec::new(),
            summary: CountSummary::default(),
            assoc_time: std::time::Duration::ZERO,
        }
    }

    /// The tracker.
    #[must_use]
    pub fn tracker(&self) -> &T {
        &self.tracker
    }

    fn finalise(&mut self, key: u64) {
        let Some(l) = self.ledgers.remove(&key) else {
            return;
        };
        if !l.confirmed {
            self.summary.unconfirmed_tracks += 1;
            return;
        }
        self.summary.trusses += 1;
        self.summary.mature += u64::from(l.best.mature);
        self.summary.immature += u64::from(l.best.immature);
        self.finals.push(TrussRecord {
            id: key,
            mature: l.best.mature,
            immature: l.best.immature,
            tuple: l.best,
            first_frame: l.first_frame,
            last_frame: l.last_frame,
            hits: l.hits,
            edge_compensated: 0,
            occlusion_compensated: 0,
            fruits: Vec::new(),
        });
    }
}

impl<T: BoxTracker> Counter for TrackerCounter<T> {
    /// Steps: 1. check the frame; 2. tuples (same gates as truss); 3. the tracker's step on the truss
    /// boxes; 4. matched tracks keep their best view and hold their box; 5. reported tracks release their
    /// held boxes (and coasted ones add their prediction); 6. deleted tracks are counted if confirmed.
    fn push(&mut self, frame: &Frame, detections: &[Detection]) -> Result<(), CountError> {
        // 1. Inputs (odometry is optional: these trackers do not use it).
        self.guard.check(frame)?;
        self.summary.frames += 1;
        if frame.depth.is_none() {
            self.summary.frames_without_depth += 1;
        }
        // 2. Tuples.
        let s = frame.odometry.map_or(0.0, |o| o.x_m);
        let input = FrameInput {
            frame: frame.index,
            rgb: &frame.rgb,
            depth: frame.depth.as_ref(),
            detections,
        };
        let (mut tuples, stats) = build_tuples(&self.tuples_config, &self.k, &input, s);
        self.summary.stats.add(&stats);
        // 3. Track.
        let start = std::time::Instant::now();
        let boxes: Vec<ScoredBox> = tuples
            .iter()
            .map(|t| ScoredBox {
                bbox: t.bbox,
                score: t.score,
            })
            .collect();
        self.step.clear();
        self.tracker.step(&frame.rgb, &boxes, &mut self.step);
        self.frame_boxes.clear();
        // 4. Matched tracks.
        let mut assigned_now: Vec<u64> = Vec::with_capacity(self.step.assigned.len());
        for &(key, j) in &self.step.assigned {
            let Some(tuple) = tuples.get_mut(j) else { continue };
            tuple.id = key;
            assigned_now.push(key);
            let b = TrackBox {
                id: key,
                frame: frame.index,
                bbox: tuple.bbox,
                predicted: false,
            };
            let l = self.ledgers.entry(key).or_insert_with(|| Ledger {
                best: tuple.clone(),
                first_frame: frame.index,
                last_frame: frame.index,
                hits: 0,
                pending: Vec::new(),
                confirmed: false,
            });
            l.hits += 1;
            l.last_frame = frame.index;
            if tuple.fruit() > l.best.fruit() {
                l.best = tuple.clone();
            }
            l.pending.push(b);
        }
        // 5. Reported tracks.
        for &(key, bbox) in &self.step.reported {
            let Some(l) = self.ledgers.get_mut(&key) else {
                continue;
            };
            l.confirmed = true;
            self.frame_boxes.append(&mut l.pending);
            if !assigned_now.contains(&key) {
                self.frame_boxes.push(TrackBox {
                    id: key,
                    frame: frame.index,
                    bbox,
                    predicted: true,
                });
            }
        }
        // 6. Deleted tracks.
        let removed = std::mem::take(&mut self.step.removed);
        for &key in &removed {
            self.finalise(key);
        }
        self.step.removed = removed;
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
        // The baselines report boxes as frames come: finishing releases none.
        self.frame_boxes.clear();
        let keys: Vec<u64> = self.ledgers.keys().copied().collect();
        for key in keys {
            self.finalise(key);
        }
        out.append(&mut self.finals);
        self.summary
    }

    /// The tracker's steps and the bookkeeping of tracks (steps 3–6 of `push`).
    fn assoc_time(&self) -> Option<std::time::Duration> {
        Some(self.assoc_time)
    }
}
