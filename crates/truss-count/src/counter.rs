//! Tracking and counting with odometry-based inter-frame prediction (seed 000 §2.3.2): association of
//! each frame's tuples with the stored tracks, retention of the tuple with the most fruit, post-processing,
//! and finalisation once a track can no longer match.

use truss_core::{BBox, Camera, Detection, Frame, FrameIndex, Intrinsics};

use crate::config::{Assignment, FruitCount};
use crate::tuple::{FrameInput, Tuple, build_tuples};
use crate::{CountConfig, CountError, CountSummary, Counter, FruitRecord, TrackBox, TrussRecord, hungarian};

/// A fruit of a track, followed over views like the truss itself: its latest box, where the robot was, and
/// its depth.
#[derive(Debug, Clone)]
struct FruitTrack {
    bbox: BBox,
    odometry_m: f64,
    depth_m: f64,
    views: u32,
    mature_votes: i32,
    last_frame: FrameIndex,
    /// Robot travel and image motion between consecutive matches, summed: their ratio is the fruit's depth
    /// by motion parallax.
    parallax_travel_m: f64,
    parallax_shift_px: f64,
    /// (truss id, frames the fruit was inside that truss's box).
    owners: Vec<(u64, u32)>,
    /// Sum over views of its surface point in the track frame (x along the travel, y down, z forward).
    position_sum_m: [f64; 3],
}

impl FruitTrack {
    /// Depth by motion parallax, once the fruit has moved enough across the image to measure it.
    fn parallax_depth_m(&self, fx: f64) -> Option<f64> {
        (self.parallax_shift_px > MIN_PARALLAX_PX)
            .then(|| fx * self.parallax_travel_m / self.parallax_shift_px)
    }

    /// The truss the fruit was assigned to most often.
    fn owner(&self) -> Option<u64> {
        self.owners
            .iter()
            .max_by_key(|o| (o.1, std::cmp::Reverse(o.0)))
            .map(|o| o.0)
    }
}

/// One truss being tracked.
#[derive(Debug, Clone)]
struct Track {
    id: u64,
    /// The latest observation: the base of the prediction.
    last: Tuple,
    /// The observation with the most fruit (seed 000 Figs. 6–7).
    best: Tuple,
    first_frame: FrameIndex,
    hits: u32,
    /// Boxes of the frames before the track was confirmed, reported once it is (so confirmation costs no
    /// missed frames in the tracker output).
    pending: Vec<TrackBox>,
}

/// Running means of complete trusses' shape and fruit density, the references of post-processing.
#[derive(Debug, Clone, Copy, Default)]
struct Reference {
    aspect_sum: f64,
    density_sum: f64,
    n: u32,
}

/// Image motion a fruit needs before its parallax depth is trusted, pixels (box centres jitter by a few;
/// one frame moves a fruit at 0.45 m by 37 px and one at 0.8 m by 20 px).
const MIN_PARALLAX_PX: f64 = 15.0;

/// Height / width of a truss box before any complete truss is seen: the mean over the 133 scored, at least
/// 95% visible truss boxes of the demo row (`truss sim --seed 7`).
const PRIOR_ASPECT: f64 = 1.06;
/// Fruit per square metre of truss box before any complete truss is seen: the mean over the same boxes.
const PRIOR_DENSITY_PER_M2: f64 = 213.0;

impl Reference {
    fn aspect(&self) -> f64 {
        if self.n == 0 {
            PRIOR_ASPECT
        } else {
            self.aspect_sum / f64::from(self.n)
        }
    }

    fn density(&self) -> f64 {
        if self.n == 0 {
            PRIOR_DENSITY_PER_M2
        } else {
            self.density_sum / f64::from(self.n)
        }
    }
}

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
    /// Time spent in steps 3–7 of `push` (everything but building the tuples).
    assoc_time: std::time::Duration,
    /// The part of `assoc_time` spent following fruit.
    fruit_time: std::time::Duration,
}

/// A fruit's surface point in the track frame: camera x is along the travel (objects move left as the
/// robot moves on), so the track x is the robot's position plus the camera x.
fn track_point(s: f64, f: &crate::tuple::FruitObs) -> [f64; 3] {
    [s + f.point_m[0], f.point_m[1], f.point_m[2]]
}

/// A box seen with the robot at `from_m`, predicted with the robot at `to_m` for an object at `depth_m`
/// (seed 000 eqs. 3–4: constant depth, shifted by the displacement).
fn shifted(bbox: BBox, from_m: f64, to_m: f64, depth_m: f64, fx: f64) -> BBox {
    #[allow(clippy::cast_possible_truncation)]
    let du = (-(to_m - from_m) * fx / depth_m) as f32;
    bbox.translated(du, 0.0)
}

/// Highest-score-first one-to-one pairing of `(score, row, column)` candidates.
fn greedy(mut candidates: Vec<(f32, usize, usize)>, rows: usize, cols: usize) -> Vec<(usize, usize)> {
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut used_row, mut used_col) = (vec![false; rows], vec![false; cols]);
    let mut out = Vec::new();
    for (_, i, j) in candidates {
        if !used_row[i] && !used_col[j] {
            used_row[i] = true;
            used_col[j] = true;
            out.push((i, j));
        }
    }
    out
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
            assoc_time: std::time::Duration::ZERO,
            fruit_time: std::time::Duration::ZERO,
        }
    }

    /// Time spent associating so far: prediction, assignment, track and fruit-track updates and
    /// finalisation (steps 3–7 of `push`), everything but building the tuples.
    #[must_use]
    pub fn assoc_time(&self) -> std::time::Duration {
        self.assoc_time
    }

    /// The part of [`TrussCounter::assoc_time`] spent following fruit across frames (the fruit tracks,
    /// which no baseline tracker has).
    #[must_use]
    pub fn fruit_time(&self) -> std::time::Duration {
        self.fruit_time
    }

    /// Whether `b` lies inside the image, touching none of its borders (within `edge_touch_px`).
    fn inside_image(&self, b: &BBox) -> bool {
        #[allow(clippy::cast_precision_loss)]
        let (w, h) = (self.k.width as f32, self.k.height as f32);
        let e = self.config.edge_touch_px;
        b.x1 > e && b.x2 < w - e && b.y1 > e && b.y2 < h - e
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &CountConfig {
        &self.config
    }

    /// A track's box predicted at robot position `s`.
    fn predict(&self, t: &Track, s: f64) -> BBox {
        shifted(t.last.bbox, t.last.odometry_m, s, t.last.depth_m, self.k.fx)
    }

    /// Pairs of (track, tuple) with IoU above `threshold`, by the configured method.
    fn pair(
        &self,
        predicted: &[BBox],
        detected: &[BBox],
        threshold: f32,
        method: Assignment,
    ) -> Vec<(usize, usize)> {
        let iou: Vec<Vec<f32>> = predicted
            .iter()
            .map(|p| detected.iter().map(|b| p.iou(b)).collect())
            .collect();
        match method {
            Assignment::Greedy => {
                let mut cand: Vec<(f32, usize, usize)> = Vec::new();
                for (i, row) in iou.iter().enumerate() {
                    for (j, &v) in row.iter().enumerate() {
                        if v > threshold {
                            cand.push((v, i, j));
                        }
                    }
                }
                greedy(cand, predicted.len(), detected.len())
            }
            Assignment::Hungarian => {
                /// Cost of a pair below the threshold: larger than any sum of real costs.
                const FORBIDDEN: f64 = 1e6;
                let costs: Vec<Vec<f64>> = iou
                    .iter()
                    .map(|row| {
                        row.iter()
                            .map(|&v| {
                                if v > threshold {
                                    1.0 - f64::from(v)
                                } else {
                                    FORBIDDEN
                                }
                            })
                            .collect()
                    })
                    .collect();
                hungarian::assign(&costs)
                    .into_iter()
                    .enumerate()
                    .filter_map(|(i, j)| j.filter(|&j| iou[i][j] > threshold).map(|j| (i, j)))
                    .collect()
            }
        }
    }

    /// Pairs confirmed tracks first, then the others with the tuples left over; indices as in [`Self::pair`].
    fn pair_cascade(&self, predicted: &[BBox], detected: &[BBox], confirmed: &[bool]) -> Vec<(usize, usize)> {
        let c = &self.config;
        let mut pairs = Vec::new();
        let mut free: Vec<usize> = (0..detected.len()).collect();
        for stage in [true, false] {
            let rows: Vec<usize> = (0..predicted.len()).filter(|&i| confirmed[i] == stage).collect();
            let boxes: Vec<BBox> = rows.iter().map(|&i| predicted[i]).collect();
            let left: Vec<BBox> = free.iter().map(|&j| detected[j]).collect();
            let found = self.pair(&boxes, &left, c.iou_threshold, c.assignment);
            let taken: Vec<usize> = found.iter().map(|&(_, j)| free[j]).collect();
            pairs.extend(found.iter().map(|&(i, j)| (rows[i], free[j])));
            free.retain(|j| !taken.contains(j));
        }
        pairs
    }

    /// Marks tuples hidden behind an overlapping neighbour and updates the references from complete ones.
    fn post_process_frame(&mut self, tuples: &mut [Tuple]) {
        let n = tuples.len();
        let mut occluded = vec![None; n];
        for i in 0..n {
            for j in 0..n {
                let (a, b) = (&tuples[i], &tuples[j]);
                if i != j && a.bbox.iou(&b.bbox) > self.config.occlusion_min_iou && a.depth_m > b.depth_m {
                    // a is behind b: estimate a's fruit from b's density over a's area.
                    let density = f64::from(b.fruit()) / (b.w_m * b.h_m).max(1e-6);
                    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // non-negative, small
                    let estimate = (density * a.w_m * a.h_m).round() as u32;
                    occluded[i] = Some(estimate.max(occluded[i].unwrap_or(0)));
                }
            }
        }
        for (t, est) in tuples.iter_mut().zip(occluded) {
            t.occlusion_estimate = est;
            if est.is_none() && !t.touches_edge && t.fruit() > 0 {
                self.reference.aspect_sum += t.h_m / t.w_m.max(1e-6);
                self.reference.density_sum += f64::from(t.fruit()) / (t.w_m * t.h_m).max(1e-6);
                self.reference.n += 1;
            }
        }
    }

    /// Follows every fruit of this frame's tuples across frames: each fruit track's box is predicted from
    /// the robot's displacement at the fruit's own depth and paired with this frame's nearest fruit boxes.
    /// Each fruit is then counted once, for the truss it was inside most often, however many views and
    /// however many overlapping truss boxes saw it — and a fruit hidden in one view counts from another.
    fn follow_fruits(&mut self, frame: FrameIndex, s: f64, tuples: &[Tuple]) {
        let c = &self.config;
        let obs: Vec<(u64, &crate::tuple::FruitObs)> = tuples
            .iter()
            .flat_map(|t| t.fruits.iter().map(move |f| (t.id, f)))
            .collect();
        // Fruit tracks seen in the last t frames whose predicted box is still in the image (one that has
        // left it cannot match).
        #[allow(clippy::cast_precision_loss)]
        let width = self.k.width as f32;
        let (live, predicted): (Vec<usize>, Vec<BBox>) = (0..self.fruits.len())
            .filter(|&i| frame - self.fruits[i].last_frame <= c.max_track_frames)
            .map(|i| {
                let f = &self.fruits[i];
                (i, shifted(f.bbox, f.odometry_m, s, f.depth_m, self.k.fx))
            })
            .filter(|(_, p)| p.x2 > 0.0 && p.x1 < width)
            .unzip();
        // Closeness of centres relative to the fruit's size: visible fruit boxes change shape as leaves
        // move across them, so centres pair more reliably than overlaps.
        // Only predictions whose centre x lies within reach of a fruit's can be close to it: the
        // predictions sorted by centre x, each fruit scans its window.
        let size_of = |b: &BBox| b.width().max(b.height());
        let mut by_x: Vec<(f32, usize)> = predicted
            .iter()
            .enumerate()
            .map(|(i, p)| (p.center().0, i))
            .collect();
        by_x.sort_by(|a, b| a.0.total_cmp(&b.0));
        let largest = predicted.iter().map(size_of).fold(1.0_f32, f32::max);
        let mut cand: Vec<(f32, usize, usize)> = Vec::new();
        for (j, (_, f)) in obs.iter().enumerate() {
            let fu = f.bbox.center().0;
            let reach = c.fruit_match_radius * largest.max(size_of(&f.bbox));
            let from = by_x.partition_point(|&(u, _)| u < fu - reach);
            for &(_, i) in by_x[from..].iter().take_while(|&&(u, _)| u <= fu + reach) {
                let p = &predicted[i];
                let size = p
                    .width()
                    .max(p.height())
                    .max(f.bbox.width())
                    .max(f.bbox.height())
                    .max(1.0);
                let ((pu, pv), (fu, fv)) = (p.center(), f.bbox.center());
                let closeness = 1.0 - (pu - fu).hypot(pv - fv) / (c.fruit_match_radius * size);
                if closeness > 0.0 {
                    cand.push((closeness, i, j));
                }
            }
        }
        let mut used_obs = vec![false; obs.len()];
        let vote = |f: &crate::tuple::FruitObs| if f.mature { 1 } else { -1 };
        for (i, j) in greedy(cand, predicted.len(), obs.len()) {
            used_obs[j] = true;
            let (owner, f) = obs[j];
            let t = &mut self.fruits[live[i]];
            t.parallax_travel_m += (s - t.odometry_m).abs();
            t.parallax_shift_px += f64::from((f.bbox.center().0 - t.bbox.center().0).abs());
            t.bbox = f.bbox;
            t.odometry_m = s;
            t.depth_m = f.depth_m;
            t.views += 1;
            for (sum, v) in t.position_sum_m.iter_mut().zip(track_point(s, f)) {
                *sum += v;
            }
            t.mature_votes += vote(f);
            t.last_frame = frame;
            match t.owners.iter_mut().find(|o| o.0 == owner) {
                Some(o) => o.1 += 1,
                None => t.owners.push((owner, 1)),
            }
        }
        for (j, (owner, f)) in obs.iter().enumerate() {
            if !used_obs[j] {
                self.fruits.push(FruitTrack {
                    bbox: f.bbox,
                    odometry_m: s,
                    depth_m: f.depth_m,
                    views: 1,
                    mature_votes: vote(f),
                    last_frame: frame,
                    parallax_travel_m: 0.0,
                    parallax_shift_px: 0.0,
                    owners: vec![(*owner, 1)],
                    position_sum_m: track_point(s, f),
                });
            }
        }
    }

    /// Takes the fruit tracks owned by truss `id` out of the pool: those seen often enough to count, each
    /// at its mean position over its views.
    fn take_fruits(&mut self, id: u64) -> Vec<FruitRecord> {
        let (min_views, fx) = (self.config.fruit_min_views, self.k.fx);
        let gate = self.config.parallax_gate.then_some(self.config.fruit_max_depth_m);
        let mut out = Vec::new();
        self.fruits.retain(|f| {
            if f.owner() != Some(id) {
                return true;
            }
            let behind = gate.is_some_and(|g| f.parallax_depth_m(fx).is_some_and(|z| z > g));
            if f.views >= min_views && !behind {
                let n = f64::from(f.views);
                let [x, y, z] = f.position_sum_m.map(|v| v / n);
                out.push(FruitRecord {
                    truss_id: id,
                    x_m: x,
                    y_m: y,
                    z_m: z,
                    mature: f.mature_votes > 0,
                    views: f.views,
                });
            }
            false
        });
        out
    }

    /// The final record of a track, with post-processing; `None` for unconfirmed tracks.
    fn finalise(&mut self, t: &Track) -> Option<TrussRecord> {
        if t.hits < self.config.min_hits {
            self.summary.unconfirmed_tracks += 1;
            let _ = self.take_fruits(t.id);
            return None;
        }
        let (mut mature, mut immature) = (t.best.mature, t.best.immature);
        let mut fruits = Vec::new();
        if self.config.fruit_count == FruitCount::Distinct3d {
            fruits = self.take_fruits(t.id);
            let m = fruits.iter().filter(|f| f.mature).count();
            mature = u32::try_from(m).unwrap_or(u32::MAX);
            immature = u32::try_from(fruits.len() - m).unwrap_or(u32::MAX);
        }
        let c = &self.config;
        let best = &t.best;
        let counted = mature + immature;
        let mut edge = 0;
        if c.edge_compensation && best.touches_edge {
            // The part cut off by the edge, from the reference shape, filled at the reference density.
            let hidden_h = (self.reference.aspect() * best.w_m - best.h_m).max(0.0);
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // non-negative, small
            let e = (self.reference.density() * best.w_m * hidden_h).round() as u32;
            edge = e;
        }
        let mut occlusion = 0;
        if c.occlusion_compensation
            && let Some(est) = best.occlusion_estimate
        {
            occlusion = est.saturating_sub(counted);
        }
        // Compensation splits like the counted fruit.
        let extra = edge + occlusion;
        let extra_mature = if counted > 0 {
            (f64::from(extra) * f64::from(mature) / f64::from(counted)).round()
        } else {
            0.0
        };
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // in 0..=extra
        let extra_mature = (extra_mature as u32).min(extra);
        Some(TrussRecord {
            id: t.id,
            tuple: t.best.clone(),
            mature: mature + extra_mature,
            immature: immature + extra - extra_mature,
            first_frame: t.first_frame,
            last_frame: t.last.frame,
            hits: t.hits,
            edge_compensated: edge,
            occlusion_compensated: occlusion,
            fruits,
        })
    }

    fn emit(&mut self, t: &Track) {
        if let Some(r) = self.finalise(t) {
            self.summary.trusses += 1;
            self.summary.mature += u64::from(r.mature);
            self.summary.immature += u64::from(r.immature);
            self.finals.push(r);
        }
    }
}

impl Track {
    /// Reports a box of this track: held back until the track is confirmed, then released with its
    /// predecessors; a box held back is kept only if its detection `score` reaches `c.backfill_score`.
    fn report(&mut self, b: TrackBox, score: f32, c: &CountConfig, out: &mut Vec<TrackBox>) {
        if self.hits >= c.min_hits {
            out.append(&mut self.pending);
            out.push(b);
        } else if score >= c.backfill_score {
            self.pending.push(b);
        }
    }
}

impl Counter for TrussCounter {
    /// Steps: 1. check the frame and odometry; 2. tuples (depth, gates, ripeness); 3. predict every track
    /// seen in the last t frames; 4. correct the odometry from the matched boxes' median shift; 5. associate
    /// by IoU; 6. update, create and coast tracks; 7. finalise tracks that can no longer match.
    fn push(&mut self, frame: &Frame, detections: &[Detection]) -> Result<(), CountError> {
        let c = self.config.clone();
        // 1. Inputs.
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
            if odo.x_m < prev - c.max_backward_m {
                return Err(CountError::OdometryBackwards {
                    frame: frame.index,
                    x_m: odo.x_m,
                    previous_m: prev,
                });
            }
        }
        self.last_odometry = Some((frame.index, odo.x_m));
        self.summary.frames += 1;
        if frame.depth.is_none() {
            self.summary.frames_without_depth += 1;
        }
        // 2. Tuples.
        let mut s = odo.x_m + self.odometry_offset_m;
        let input = FrameInput {
            frame: frame.index,
            rgb: &frame.rgb,
            depth: frame.depth.as_ref(),
            detections,
        };
        let (mut tuples, stats) = build_tuples(&c, &self.k, &input, s);
        self.summary.stats.add(&stats);
        let start = std::time::Instant::now();
        // 3. Candidates: tracks seen within the last t frames.
        let live: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| frame.index - self.tracks[i].last.frame <= c.max_track_frames)
            .collect();
        let mut predicted: Vec<BBox> = live.iter().map(|&i| self.predict(&self.tracks[i], s)).collect();
        // The boxes to associate (neither the correction nor post-processing moves them).
        let detected: Vec<BBox> = tuples.iter().map(|t| t.bbox).collect();
        // 4. Odometry correction: the median image shift between loosely paired boxes that touch no image
        // border (boxes entering or leaving the view change shape, not position). Shifts within the noise of
        // box shapes are left alone: per frame, scale error and drift are far below them; slips are not.
        if c.odometry_correction && !tuples.is_empty() && !predicted.is_empty() {
            let pairs = self.pair(&predicted, &detected, c.correction_iou, Assignment::Greedy);
            let inside = |b: &BBox| self.inside_image(b);
            // Per pair: the image residual in pixels and the same residual in metres at the track's depth.
            let mut shifts: Vec<(f64, f64)> = pairs
                .iter()
                .filter(|&&(i, j)| inside(&predicted[i]) && inside(&tuples[j].bbox))
                .map(|&(i, j)| {
                    let px = tuples[j].x_px - f64::from(predicted[i].center().0);
                    (px, px * self.tracks[live[i]].last.depth_m / self.k.fx)
                })
                .collect();
            shifts.sort_by(|a, b| a.0.total_cmp(&b.0));
            if let Some(&(px, shift_m)) = shifts.get(shifts.len() / 2)
                && px.abs() > c.correction_min_shift_px
            {
                // Objects move left as the robot moves on: a box further left means the robot went further.
                let ds = (-shift_m).clamp(-c.max_correction_m, c.max_correction_m);
                self.odometry_offset_m += ds;
                self.summary.odometry_correction_m += ds.abs();
                s += ds;
                for t in &mut tuples {
                    t.odometry_m = s;
                }
                predicted = live.iter().map(|&i| self.predict(&self.tracks[i], s)).collect();
            }
        }
        if c.occlusion_compensation || c.edge_compensation {
            self.post_process_frame(&mut tuples);
        }
        // 5. Association: with the cascade, confirmed tracks first, then the tentative ones with what is left
        // (a new track started by a duplicate box must not take over an established truss).
        let pairs = if c.confirmed_first {
            let confirmed: Vec<bool> = live.iter().map(|&i| self.tracks[i].hits >= c.min_hits).collect();
            self.pair_cascade(&predicted, &detected, &confirmed)
        } else {
            self.pair(&predicted, &detected, c.iou_threshold, c.assignment)
        };
        // 6. Update matched tracks, create new ones, coast the missed.
        self.frame_boxes.clear();
        let mut matched_track = vec![false; live.len()];
        for &(i, j) in &pairs {
            matched_track[i] = true;
            tuples[j].id = self.tracks[live[i]].id;
        }
        for t in tuples.iter_mut().filter(|t| t.id == 0) {
            t.id = self.next_id;
            self.next_id += 1;
        }
        if c.fruit_count == FruitCount::Distinct3d {
            let t = std::time::Instant::now();
            self.follow_fruits(frame.index, s, &tuples);
            self.fruit_time += t.elapsed();
        }
        let mut tuples: Vec<Option<Tuple>> = tuples.into_iter().map(Some).collect();
        for &(i, j) in &pairs {
            let Some(tuple) = tuples[j].take() else { continue };
            let track = &mut self.tracks[live[i]];
            track.hits += 1;
            let b = TrackBox {
                id: track.id,
                frame: frame.index,
                bbox: tuple.bbox,
                predicted: false,
            };
            track.report(b, tuple.score, &c, &mut self.frame_boxes);
            if tuple.fruit() > track.best.fruit() {
                track.best = tuple.clone();
            }
            track.last = tuple;
        }
        for (i, &m) in matched_track.iter().enumerate() {
            let t = &self.tracks[live[i]];
            if !m && t.hits >= c.min_hits && frame.index - t.last.frame <= c.coast_frames {
                let b = predicted[i];
                let (u, _) = b.center();
                #[allow(clippy::cast_precision_loss)]
                let in_view = u >= 0.0 && u < self.k.width as f32;
                if in_view && (!c.coast_inside_only || self.inside_image(&b)) {
                    self.frame_boxes.push(TrackBox {
                        id: t.id,
                        frame: frame.index,
                        bbox: b,
                        predicted: true,
                    });
                }
            }
        }
        for tuple in tuples.into_iter().flatten() {
            let (id, score) = (tuple.id, tuple.score);
            let b = TrackBox {
                id,
                frame: frame.index,
                bbox: tuple.bbox,
                predicted: false,
            };
            let mut track = Track {
                id,
                last: tuple.clone(),
                best: tuple,
                first_frame: frame.index,
                hits: 1,
                pending: Vec::new(),
            };
            track.report(b, score, &c, &mut self.frame_boxes);
            self.tracks.push(track);
        }
        // 7. Finalise tracks that can no longer match: older than t frames, or predicted out of the image.
        let mut i = 0;
        while i < self.tracks.len() {
            let t = &self.tracks[i];
            let gone = frame.index - t.last.frame > c.max_track_frames || self.predict(t, s).x2 < -0.5;
            if gone {
                let t = self.tracks.swap_remove(i);
                self.emit(&t);
            } else {
                i += 1;
            }
        }
        self.assoc_time += start.elapsed();
        Ok(())
    }

    fn frame_tracks(&self) -> &[TrackBox] {
        &self.frame_boxes
    }

    fn drain_final(&mut self, out: &mut Vec<TrussRecord>) {
        out.append(&mut self.finals);
    }

    fn finish(mut self, out: &mut Vec<TrussRecord>) -> CountSummary {
        let tracks = std::mem::take(&mut self.tracks);
        for t in tracks {
            self.emit(&t);
        }
        out.append(&mut self.finals);
        self.summary
    }
}
