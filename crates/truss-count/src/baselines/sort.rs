//! SORT (Bewley, Ge, Ott, Ramos, Upcroft 2016, "Simple Online and Realtime Tracking", ICIP;
//! github.com/abewley/sort `sort.py`): a constant-velocity Kalman filter per track on `[cx, cy, s, r]`,
//! Hungarian assignment on IoU, a track output once it has `min_hits` consecutive matches and deleted
//! after `max_age` missed frames.

use truss_core::{RgbImage, hungarian_assign};

use super::kalman::{SortKalman, iou};
use super::{BoxTracker, ScoredBox, TrackerStep, corners, to_bbox};

/// SORT's settings; `Default` is `sort.py`'s (`--max_age 1 --min_hits 3 --iou_threshold 0.3`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SortConfig {
    /// Frames a track survives without a match (`max_age = 1`).
    pub max_age: u32,
    /// Consecutive matches before a track is output (`min_hits = 3`).
    pub min_hits: u32,
    /// Minimum IoU of a match (`iou_threshold = 0.3`).
    pub iou_threshold: f64,
}

impl Default for SortConfig {
    fn default() -> Self {
        Self {
            max_age: 1,
            min_hits: 3,
            iou_threshold: 0.3,
        }
    }
}

/// One SORT track (`KalmanBoxTracker`).
#[derive(Debug, Clone)]
struct SortTrack {
    id: u64,
    kf: SortKalman,
    time_since_update: u32,
    hit_streak: u32,
}

/// The SORT tracker.
#[derive(Debug, Clone)]
pub struct SortTracker {
    config: SortConfig,
    tracks: Vec<SortTrack>,
    frame_count: u64,
    next_id: u64,
}

impl SortTracker {
    /// A tracker with `config`.
    #[must_use]
    pub fn new(config: SortConfig) -> Self {
        Self {
            config,
            tracks: Vec::new(),
            frame_count: 0,
            next_id: 1,
        }
    }
}

/// `(row, col)` pairs of the assignment maximising the total IoU (`linear_assignment(-iou_matrix)`, here
/// the equivalent minimum of `1 − IoU` over all pairs), keeping those with IoU at least `threshold`
/// (`associate_detections_to_trackers`: pairs under it are dropped after the assignment).
pub(crate) fn match_iou(iou_m: &[Vec<f64>], threshold: f64) -> Vec<(usize, usize)> {
    let cols = iou_m.first().map_or(0, Vec::len);
    hungarian_assign(iou_m.len(), cols, |i, j| 1.0 - iou_m[i][j])
        .into_iter()
        .enumerate()
        .filter_map(|(i, j)| j.filter(|&j| iou_m[i][j] >= threshold).map(|j| (i, j)))
        .collect()
}

impl BoxTracker for SortTracker {
    /// `Sort.update`: 1. predict every track (dropping those whose box degenerates); 2. Hungarian on IoU;
    /// 3. update the matched, start tracks from the unmatched boxes; 4. output tracks matched now with
    /// `min_hits` consecutive matches (or in the first `min_hits` frames); 5. delete tracks missed for
    /// more than `max_age` frames.
    fn step(&mut self, _rgb: &RgbImage, boxes: &[ScoredBox], out: &mut TrackerStep) {
        let c = self.config;
        self.frame_count += 1;
        // 1. Predict.
        let mut predicted = Vec::with_capacity(self.tracks.len());
        let mut i = 0;
        while i < self.tracks.len() {
            let t = &mut self.tracks[i];
            t.kf.predict();
            if t.time_since_update > 0 {
                t.hit_streak = 0;
            }
            t.time_since_update += 1;
            if let Some(b) = t.kf.bbox() {
                predicted.push(b);
                i += 1;
            } else {
                out.removed.push(t.id);
                self.tracks.remove(i);
            }
        }
        // 2. Associate.
        let dets: Vec<[f64; 4]> = boxes.iter().map(|b| corners(&b.bbox)).collect();
        let iou_m: Vec<Vec<f64>> = dets
            .iter()
            .map(|d| predicted.iter().map(|p| iou(d, p)).collect())
            .collect();
        let pairs = match_iou(&iou_m, c.iou_threshold);
        // 3. Update and start.
        let mut det_used = vec![false; dets.len()];
        for &(d, t) in &pairs {
            det_used[d] = true;
            let tr = &mut self.tracks[t];
            tr.kf.update(dets[d]);
            tr.time_since_update = 0;
            tr.hit_streak += 1;
            out.assigned.push((tr.id, d));
        }
        for (d, b) in dets.iter().enumerate() {
            if !det_used[d] {
                self.tracks.push(SortTrack {
                    id: self.next_id,
                    kf: SortKalman::new(*b),
                    time_since_update: 0,
                    hit_streak: 0,
                });
                out.assigned.push((self.next_id, d));
                self.next_id += 1;
            }
        }
        // 4. Output; 5. delete.
        let warm_up = self.frame_count <= u64::from(c.min_hits);
        self.tracks.retain(|t| {
            if t.time_since_update < 1
                && (t.hit_streak >= c.min_hits || warm_up)
                && let Some(b) = t.kf.bbox()
            {
                out.reported.push((t.id, to_bbox(b)));
            }
            let keep = t.time_since_update <= c.max_age;
            if !keep {
                out.removed.push(t.id);
            }
            keep
        });
    }
}
