//! ByteTrack (Zhang, Sun, Jiang, Yu, Weng, Yuan, Luo, Liu, Wang 2022, "ByteTrack: Multi-Object Tracking by
//! Associating Every Detection Box", ECCV; github.com/ifzhang/ByteTrack `yolox/tracker/byte_tracker.py`),
//! step for step as the MIT-licensed port in `supervision` 0.26 (`supervision/tracker/byte_tracker`), the
//! golden reference of `tools/golden/bytetrack_golden.py`: DeepSORT's Kalman filter on `[cx, cy, a, h]`;
//! first association of the high-score boxes with tracked and lost tracks on IoU fused with the score,
//! second of the low-score boxes with the still unmatched tracked ones on IoU, third of the remaining
//! high boxes with the unconfirmed tracks; new tracks from unmatched high boxes above `track_thresh + 0.1`.

use std::collections::BTreeSet;

use truss_core::{RgbImage, hungarian_assign};

use super::kalman::{XyahKalman, iou};
use super::{BoxTracker, ScoredBox, TrackerStep, corners, to_bbox};

/// ByteTrack's settings; `Default` is the paper's MOT17 settings (`--track_thresh 0.5 --track_buffer 30
/// --match_thresh 0.8`, 30 frames/s, not MOT20 so scores are fused into the first association).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ByteTrackConfig {
    /// Boxes scoring above this are "high" (`track_thresh = 0.5`).
    pub track_thresh: f32,
    /// Boxes scoring above this (and below `track_thresh`) are "low" (0.1 in the code).
    pub low_thresh: f32,
    /// New tracks need a score of at least `track_thresh` plus this (`det_thresh = track_thresh + 0.1`).
    pub new_track_margin: f32,
    /// Maximum `1 − IoU·score` of a first-stage match (`match_thresh = 0.8`).
    pub match_thresh: f64,
    /// Maximum `1 − IoU` of a second-stage (low-score) match (0.5 in the code).
    pub second_match_thresh: f64,
    /// Maximum `1 − IoU·score` of an unconfirmed track's match (0.7 in the code).
    pub unconfirmed_match_thresh: f64,
    /// Frames a lost track is kept (`track_buffer = 30` at 30 frames/s: `max_time_lost`).
    pub track_buffer: u64,
    /// Matches after which a new track is output (`minimum_consecutive_frames = 1` in `supervision`;
    /// the original activates on the second frame, which is the same).
    pub min_consecutive: u32,
    /// Tracked and lost tracks closer than this `1 − IoU` are duplicates; the younger goes (0.15).
    pub duplicate_iou_distance: f64,
}

impl Default for ByteTrackConfig {
    fn default() -> Self {
        Self {
            track_thresh: 0.5,
            low_thresh: 0.1,
            new_track_margin: 0.1,
            match_thresh: 0.8,
            second_match_thresh: 0.5,
            unconfirmed_match_thresh: 0.7,
            track_buffer: 30,
            min_consecutive: 1,
            duplicate_iou_distance: 0.15,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Tracked,
    Lost,
    Removed,
}

/// One track (`STrack`).
#[derive(Debug, Clone)]
struct BtTrack {
    id: u64,
    kf: XyahKalman,
    state: State,
    activated: bool,
    tracklet_len: u32,
    frame_id: u64,
    start_frame: u64,
}

/// The ByteTrack tracker.
#[derive(Debug, Clone)]
pub struct ByteTracker {
    config: ByteTrackConfig,
    frame_id: u64,
    /// Every track by id: `tracked` and `lost` hold ids into it.
    tracks: std::collections::BTreeMap<u64, BtTrack>,
    tracked: Vec<u64>,
    lost: Vec<u64>,
    /// The previous frame's removed tracks (the reference subtracts them one frame late).
    removed_prev: Vec<u64>,
    next_id: u64,
}

/// `(row, col)` matches of `linear_assignment(cost, thresh)`: costs above `thresh` clipped to
/// `thresh + 1e-4`, a minimum-cost assignment, then only pairs at most `thresh` kept; plus the unmatched
/// rows and columns in ascending order.
fn linear_assignment(
    cost: &[Vec<f64>],
    cols: usize,
    thresh: f64,
) -> (Vec<(usize, usize)>, Vec<usize>, Vec<usize>) {
    /// `supervision`'s clip margin above the threshold.
    const CLIP: f64 = 1e-4;
    let rows = cost.len();
    if rows == 0 || cols == 0 {
        return (Vec::new(), (0..rows).collect(), (0..cols).collect());
    }
    let clipped: Vec<Vec<f64>> = cost
        .iter()
        .map(|r| {
            r.iter()
                .map(|&v| if v > thresh { thresh + CLIP } else { v })
                .collect()
        })
        .collect();
    let mut matches = Vec::new();
    let (mut row_used, mut col_used) = (vec![false; rows], vec![false; cols]);
    for (i, j) in hungarian_assign(rows, cols, |i, j| clipped[i][j])
        .into_iter()
        .enumerate()
    {
        if let Some(j) = j
            && clipped[i][j] <= thresh
        {
            matches.push((i, j));
            row_used[i] = true;
            col_used[j] = true;
        }
    }
    let free = |used: &[bool]| used.iter().enumerate().filter(|u| !*u.1).map(|u| u.0).collect();
    (matches, free(&row_used), free(&col_used))
}

impl ByteTracker {
    /// A tracker with `config`.
    #[must_use]
    pub fn new(config: ByteTrackConfig) -> Self {
        Self {
            config,
            frame_id: 0,
            tracks: std::collections::BTreeMap::new(),
            tracked: Vec::new(),
            lost: Vec::new(),
            removed_prev: Vec::new(),
            next_id: 1,
        }
    }

    /// `1 − IoU` between tracks' boxes and `dets`, optionally fused with the detection scores
    /// (`1 − IoU·score`).
    fn distances(&self, ids: &[u64], dets: &[([f64; 4], f32)], fuse: bool) -> Vec<Vec<f64>> {
        ids.iter()
            .map(|id| {
                let b = self.tracks.get(id).map_or([0.0; 4], |t| t.kf.bbox());
                dets.iter()
                    .map(|(d, s)| {
                        let v = iou(&b, d);
                        1.0 - if fuse { v * f64::from(*s) } else { v }
                    })
                    .collect()
            })
            .collect()
    }

    /// `STrack.update`: the Kalman correction, and activation after `min_consecutive` matches.
    fn update_track(&mut self, id: u64, b: [f64; 4]) {
        let (frame_id, mcf) = (self.frame_id, self.config.min_consecutive);
        if let Some(t) = self.tracks.get_mut(&id) {
            t.frame_id = frame_id;
            t.tracklet_len += 1;
            t.kf.update(b);
            t.state = State::Tracked;
            if t.tracklet_len == mcf {
                t.activated = true;
            }
        }
    }

    /// `STrack.re_activate` of a lost track.
    fn reactivate_track(&mut self, id: u64, b: [f64; 4]) {
        let frame_id = self.frame_id;
        if let Some(t) = self.tracks.get_mut(&id) {
            t.kf.update(b);
            t.tracklet_len = 0;
            t.state = State::Tracked;
            t.frame_id = frame_id;
        }
    }

    fn state(&self, id: u64) -> Option<State> {
        self.tracks.get(&id).map(|t| t.state)
    }
}

/// `joint_tracks`: `a` then the ids of `b` not in it.
fn joint(a: &[u64], b: &[u64]) -> Vec<u64> {
    let mut out = a.to_vec();
    for &id in b {
        if !out.contains(&id) {
            out.push(id);
        }
    }
    out
}

impl BoxTracker for ByteTracker {
    /// `ByteTrack.update_with_tensors`: 1. split boxes into high and low scores; 2. predict tracked and
    /// lost tracks; 3. first association (high boxes, fused IoU); 4. second association (low boxes, IoU,
    /// tracked tracks left over), the rest become lost; 5. unconfirmed tracks with the remaining high
    /// boxes, the unmatched removed; 6. new tracks; 7. lost tracks past the buffer removed; 8. the lists
    /// merged, duplicates between tracked and lost dropped; 9. output of the activated tracked ones.
    #[allow(clippy::too_many_lines)] // one published procedure, kept in its order
    fn step(&mut self, _rgb: &RgbImage, boxes: &[ScoredBox], out: &mut TrackerStep) {
        let c = self.config;
        self.frame_id += 1;
        let alive_before: BTreeSet<u64> = self.tracked.iter().chain(&self.lost).copied().collect();
        // 1. Split.
        let (mut high, mut low): (Vec<usize>, Vec<usize>) = (Vec::new(), Vec::new());
        for (i, b) in boxes.iter().enumerate() {
            if b.score > c.track_thresh {
                high.push(i);
            } else if b.score > c.low_thresh && b.score < c.track_thresh {
                low.push(i);
            }
        }
        let det = |i: usize| (corners(&boxes[i].bbox), boxes[i].score);
        let high_dets: Vec<([f64; 4], f32)> = high.iter().map(|&i| det(i)).collect();
        let low_dets: Vec<([f64; 4], f32)> = low.iter().map(|&i| det(i)).collect();
        let (mut activated, mut refind, mut lost_now, mut removed_now) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let unconfirmed: Vec<u64> = self
            .tracked
            .iter()
            .copied()
            .filter(|id| self.tracks.get(id).is_some_and(|t| !t.activated))
            .collect();
        let confirmed: Vec<u64> = self
            .tracked
            .iter()
            .copied()
            .filter(|id| !unconfirmed.contains(id))
            .collect();
        // 2. Predict the pool.
        let pool = joint(&confirmed, &self.lost);
        for id in &pool {
            if let Some(t) = self.tracks.get_mut(id) {
                if t.state != State::Tracked {
                    t.kf.stop_height_velocity();
                }
                t.kf.predict();
            }
        }
        // 3. First association.
        let d = self.distances(&pool, &high_dets, true);
        let (matches, u_track, u_high) = linear_assignment(&d, high_dets.len(), c.match_thresh);
        for (it, idet) in matches {
            let id = pool[it];
            if self.state(id) == Some(State::Tracked) {
                self.update_track(id, high_dets[idet].0);
                activated.push(id);
            } else {
                self.reactivate_track(id, high_dets[idet].0);
                refind.push(id);
            }
            out.assigned.push((id, high[idet]));
        }
        // 4. Second association.
        let r_tracked: Vec<u64> = u_track
            .iter()
            .map(|&i| pool[i])
            .filter(|&id| self.state(id) == Some(State::Tracked))
            .collect();
        let d = self.distances(&r_tracked, &low_dets, false);
        let (matches, u_track, _) = linear_assignment(&d, low_dets.len(), c.second_match_thresh);
        for (it, idet) in matches {
            let id = r_tracked[it];
            self.update_track(id, low_dets[idet].0);
            activated.push(id);
            out.assigned.push((id, low[idet]));
        }
        for it in u_track {
            let id = r_tracked[it];
            if let Some(t) = self.tracks.get_mut(&id)
                && t.state != State::Lost
            {
                t.state = State::Lost;
                lost_now.push(id);
            }
        }
        // 5. Unconfirmed tracks.
        let rest: Vec<usize> = u_high.iter().map(|&i| high[i]).collect();
        let rest_dets: Vec<([f64; 4], f32)> = rest.iter().map(|&i| det(i)).collect();
        let d = self.distances(&unconfirmed, &rest_dets, true);
        let (matches, u_unconfirmed, u_rest) =
            linear_assignment(&d, rest_dets.len(), c.unconfirmed_match_thresh);
        for (it, idet) in matches {
            let id = unconfirmed[it];
            self.update_track(id, rest_dets[idet].0);
            activated.push(id);
            out.assigned.push((id, rest[idet]));
        }
        for it in u_unconfirmed {
            let id = unconfirmed[it];
            if let Some(t) = self.tracks.get_mut(&id) {
                t.state = State::Removed;
            }
            removed_now.push(id);
        }
        // 6. New tracks.
        for inew in u_rest {
            let (b, score) = rest_dets[inew];
            if score < c.track_thresh + c.new_track_margin {
                continue;
            }
            let id = self.next_id;
            self.next_id += 1;
            self.tracks.insert(
                id,
                BtTrack {
                    id,
                    kf: XyahKalman::new(b),
                    state: State::Tracked,
                    activated: self.frame_id == 1,
                    tracklet_len: 0,
                    frame_id: self.frame_id,
                    start_frame: self.frame_id,
                },
            );
            activated.push(id);
            out.assigned.push((id, rest[inew]));
        }
        // 7. Lost tracks past the buffer.
        for &id in &self.lost {
            if let Some(t) = self.tracks.get_mut(&id)
                && self.frame_id - t.frame_id > c.track_buffer
            {
                t.state = State::Removed;
                removed_now.push(id);
            }
        }
        // 8. Merge the lists.
        let mut tracked: Vec<u64> = self
            .tracked
            .iter()
            .copied()
            .filter(|&id| self.state(id) == Some(State::Tracked))
            .collect();
        tracked = joint(&tracked, &activated);
        tracked = joint(&tracked, &refind);
        let mut lost: Vec<u64> = self
            .lost
            .iter()
            .copied()
            .filter(|id| !tracked.contains(id))
            .collect();
        lost.extend(lost_now);
        lost.retain(|id| !self.removed_prev.contains(id));
        // `sub_tracks` goes through a dict: duplicates collapse to their first place.
        let mut seen = BTreeSet::new();
        lost.retain(|id| seen.insert(*id));
        self.removed_prev = removed_now;
        let age = |id: u64| self.tracks.get(&id).map_or(0, |t| t.frame_id - t.start_frame);
        let d = self.distances(
            &tracked,
            &lost
                .iter()
                .map(|id| (self.tracks.get(id).map_or([0.0; 4], |t| t.kf.bbox()), 1.0))
                .collect::<Vec<_>>(),
            false,
        );
        let (mut dup_a, mut dup_b) = (BTreeSet::new(), BTreeSet::new());
        for (ia, row) in d.iter().enumerate() {
            for (ib, &v) in row.iter().enumerate() {
                if v < c.duplicate_iou_distance {
                    if age(tracked[ia]) > age(lost[ib]) {
                        dup_b.insert(ib);
                    } else {
                        dup_a.insert(ia);
                    }
                }
            }
        }
        self.tracked = tracked
            .into_iter()
            .enumerate()
            .filter(|(i, _)| !dup_a.contains(i))
            .map(|x| x.1)
            .collect();
        self.lost = lost
            .into_iter()
            .enumerate()
            .filter(|(i, _)| !dup_b.contains(i))
            .map(|x| x.1)
            .collect();
        // Tracks in neither list are gone.
        let alive: BTreeSet<u64> = self.tracked.iter().chain(&self.lost).copied().collect();
        for id in alive_before.iter().chain(out.assigned.iter().map(|a| &a.0)) {
            if !alive.contains(id) && !out.removed.contains(id) {
                out.removed.push(*id);
            }
        }
        self.tracks.retain(|id, _| alive.contains(id));
        // 9. Output.
        for &id in &self.tracked {
            if let Some(t) = self.tracks.get(&id)
                && t.activated
            {
                out.reported.push((t.id, to_bbox(t.kf.bbox())));
            }
        }
    }
}
