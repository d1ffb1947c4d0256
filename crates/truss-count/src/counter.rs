//! Tracking and counting with odometry-based inter-frame prediction (seed 000 §2.3.2): association of
//! each frame's tuples with the stored tracks, retention of the tuple with the most fruit, post-processing,
//! and finalisation once a track can no longer match.

use truss_core::{BBox, Camera, Detection, Frame, FrameIndex, Intrinsics};

use crate::config::{Assignment, FruitCount};
use crate::tuple::{FrameInput, Tuple, build_tuples};
use crate::{CountConfig, CountError, CountSummary, Counter, FruitRecord, TrackBox, TrussRecord};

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

    /// Depth of the fruit's centre, which its box follows across the image: the measured front surface
    /// plus the radius its box spans there. At the surface depth a 6 cm fruit seen at 0.42 m (110 px) is
    /// predicted 7% too far, 2.6 px a frame: lost, against its 55 px matching radius, after about 20
    /// frames missed.
    fn centre_depth_m(&self, fx: f64) -> f64 {
        let size_px = f64::from(self.bbox.width().max(self.bbox.height()));
        self.depth_m * (1.0 + size_px / (2.0 * fx))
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
    /// Sum of the detection scores of its matches.
    score_sum: f64,
    /// Boxes of the frames before the track was confirmed, reported once it is trusted (so confirmation
    /// costs no missed frames in the tracker output).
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
    /// Buffers reused from frame to frame.
    scratch: Scratch,
}

/// Half the width of the window of travel in which fruit votes agree on the odometry's error, metres: the
/// oracle's box jitter (5% of the size per edge) moves a 60-110 px fruit box's centre by about 3-5 px
/// between two frames, 1.6-3 mm at 0.45 m.
const SLIP_VOTE_HALF_WIDTH_M: f64 = 0.003;
/// Fewest agreeing fruit votes that can call a slip (one or two are a stray box lining up by chance).
const MIN_SLIP_VOTES: usize = 3;

/// Every fruit of the tuples as (tuple, fruit) indices, into `out`.
fn collect_fruit(tuples: &[Tuple], out: &mut Vec<(usize, usize)>) {
    out.clear();
    for (t, tuple) in tuples.iter().enumerate() {
        out.extend((0..tuple.fruits.len()).map(|f| (t, f)));
    }
}

/// A fruit's surface point in the track frame: camera x is along the travel (objects move left as the
/// robot moves on), so the track x is the robot's position plus the camera x.
fn track_point(s: f64, f: &crate::tuple::FruitObs) -> [f64; 3] {
    [s + f.point_m[0], f.point_m[1], f.point_m[2]]
}

/// A box seen with the robot at `from_m`, predicted with the robot at `to_m` for an object at `depth_m`
/// (seed 000 eqs. 3–4: constant depth, shifted by the displacement).
fn shifted(bbox: BBox, from_m: f64, to_m: f64, depth_m: f64, fx: f64) -> BBox {
    let du = (-(to_m - from_m) * fx / depth_m) as f32;
    bbox.translated(du, 0.0)
}

/// Cost of a pair below the IoU threshold in the Hungarian assignment: larger than any sum of real costs.
const FORBIDDEN: f64 = 1e6;

/// `marks` value of a row or column that [`greedy`] paired.
const PAIRED: u32 = u32::MAX;

/// How many `(score, row, column)` candidates want each row, then each column, into `marks`.
fn count_wants(candidates: &[(f32, usize, usize)], rows: usize, cols: usize, marks: &mut Vec<u32>) {
    marks.clear();
    marks.resize(rows + cols, 0);
    for &(_, i, j) in candidates {
        marks[i] += 1;
        marks[rows + j] += 1;
    }
}

/// Highest-score-first one-to-one pairing of `(score, row, column)` candidates among `rows` rows and
/// `cols` columns (equal scores in row, then column order), appended to `out` (in no particular order);
/// `marks` ends [`PAIRED`] for the rows, then the columns, that were paired.
fn greedy(
    candidates: &mut Vec<(f32, usize, usize)>,
    rows: usize,
    cols: usize,
    marks: &mut Vec<u32>,
    out: &mut Vec<(usize, usize)>,
) {
    // 1. A candidate whose row and column no other wants is paired whatever the order.
    count_wants(candidates, rows, cols, marks);
    candidates.retain(|&(_, i, j)| {
        let lonely = marks[i] == 1 && marks[rows + j] == 1;
        if lonely {
            out.push((i, j));
            marks[i] = PAIRED;
            marks[rows + j] = PAIRED;
        }
        !lonely
    });
    // 2. The competing ones by score.
    candidates.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for &(_, i, j) in candidates.iter() {
        if marks[i] != PAIRED && marks[rows + j] != PAIRED {
            marks[i] = PAIRED;
            marks[rows + j] = PAIRED;
            out.push((i, j));
        }
    }
}

/// A key ordering by `u` (IEEE total order), then by the index `i` (its low 32 bits).
fn x_key(u: f32, i: usize) -> u64 {
    let bits = u.to_bits();
    let ordered = if bits >> 31 == 1 { !bits } else { bits | 1 << 31 };
    u64::from(ordered) << 32 | (i as u64 & u64::from(u32::MAX))
}

/// The index of an [`x_key`].
fn key_index(key: u64) -> usize {
    key as u32 as usize
}

/// The IoU of every box of `rows` with every box of `cols`, row-major, into `out`.
fn iou_matrix(rows: &[BBox], cols: &[BBox], out: &mut Vec<f32>) {
    out.clear();
    out.extend(rows.iter().flat_map(|p| cols.iter().map(|b| p.iou(b))));
}

/// Reusable buffers of one frame's association, so that a warm counter allocates little per frame.
#[derive(Debug, Default)]
struct Scratch {
    live: Vec<usize>,
    predicted: Vec<BBox>,
    detected: Vec<BBox>,
    iou: Vec<f32>,
    rows: Vec<usize>,
    cols: Vec<usize>,
    candidates: Vec<(f32, usize, usize)>,
    marks: Vec<u32>,
    pairs: Vec<(usize, usize)>,
    /// Fruit observations of the frame as (tuple, fruit) indices.
    obs: Vec<(usize, usize)>,
    /// Fruit tracks that can match, their predicted boxes, and those sorted by centre x ([`x_key`]).
    fruit_live: Vec<usize>,
    fruit_predicted: Vec<BBox>,
    by_x: Vec<u64>,
    /// The odometry errors the fruit vote for, and the fruit box centres they vote on
    /// ([`TrussCounter::odometry_error`]).
    votes: Vec<f64>,
    vote_centres: Vec<(f32, f32)>,
    /// (fruit track, observation) pairs.
    fruit_pairs: Vec<(usize, usize)>,
    matched: Vec<bool>,
}

impl Scratch {
    /// Pairs `(row, column)` of `self.iou` (`width` columns) among the rows `self.rows` and the columns
    /// `self.cols` whose IoU is above `threshold`, by `method`, appended to `self.pairs`.
    fn assign(&mut self, width: usize, threshold: f32, method: Assignment) {
        let (rows, cols) = (&self.rows, &self.cols);
        let at = |a: usize, b: usize| self.iou[rows[a] * width + cols[b]];
        self.candidates.clear();
        for a in 0..rows.len() {
            for b in 0..cols.len() {
                if at(a, b) > threshold {
                    self.candidates.push((at(a, b), a, b));
                }
            }
        }
        match method {
            Assignment::Greedy => {
                let start = self.pairs.len();
                greedy(
                    &mut self.candidates,
                    rows.len(),
                    cols.len(),
                    &mut self.marks,
                    &mut self.pairs,
                );
                for p in &mut self.pairs[start..] {
                    *p = (rows[p.0], cols[p.1]);
                }
            }
            Assignment::Hungarian => {
                count_wants(&self.candidates, rows.len(), cols.len(), &mut self.marks);
                if self.marks.iter().all(|&m| m <= 1) {
                    // Pairs above the threshold that compete for nothing are the optimal assignment as
                    // they are (in row order, like the solver's).
                    self.pairs
                        .extend(self.candidates.iter().map(|&(_, a, b)| (rows[a], cols[b])));
                    return;
                }
                let cost = |a, b| {
                    let v = at(a, b);
                    if v > threshold {
                        1.0 - f64::from(v)
                    } else {
                        FORBIDDEN
                    }
                };
                for (a, b) in truss_core::hungarian_assign(rows.len(), cols.len(), cost)
                    .into_iter()
                    .enumerate()
                {
                    if let Some(b) = b
                        && at(a, b) > threshold
                    {
                        self.pairs.push((rows[a], cols[b]));
                    }
                }
            }
        }
    }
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
            scratch: Scratch::default(),
        }
    }

    /// Whether `b` lies inside the image, touching none of its borders (within `edge_touch_px`).
    fn inside_image(&self, b: &BBox) -> bool {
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

    /// The boxes of the tracks `sc.live` predicted at robot position `s`, into `sc.predicted`.
    fn predict_live(&self, sc: &mut Scratch, s: f64) {
        sc.predicted.clear();
        sc.predicted
            .extend(sc.live.iter().map(|&i| self.predict(&self.tracks[i], s)));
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

    /// The fruit tracks seen in the last t frames whose box, predicted for the robot at `s`, is still in
    /// the image (one that has left it cannot match), into `sc.fruit_live` and `sc.fruit_predicted`.
    fn predict_fruits(&self, frame: FrameIndex, s: f64, sc: &mut Scratch) {
        let width = self.k.width as f32;
        sc.fruit_live.clear();
        sc.fruit_predicted.clear();
        for (i, f) in self.fruits.iter().enumerate() {
            if frame - f.last_frame > self.config.max_track_frames {
                continue;
            }
            let p = shifted(f.bbox, f.odometry_m, s, f.centre_depth_m(self.k.fx), self.k.fx);
            if p.x2 > 0.0 && p.x1 < width {
                sc.fruit_live.push(i);
                sc.fruit_predicted.push(p);
            }
        }
    }

    /// The odometry's error over the step from frame `previous`, metres, when the fruit clearly show one.
    /// Steps: 1. every fruit seen in the previous frame votes, for each of this frame's fruit boxes level
    /// with its prediction, the travel that would put the prediction on that box (boxes cut by the image
    /// border, this frame's or the track's last, do not vote: their centres move less than the fruit);
    /// 2. the densest window of votes wins; 3. it is a slip only if it holds at least [`MIN_SLIP_VOTES`],
    /// more than twice the votes of the window around zero (a normal step), and lies beyond the noise.
    /// Reads this frame's fruit and the fruit tracks' predictions from `sc` ([`Self::predict_fruits`]).
    fn odometry_error(&self, previous: FrameIndex, tuples: &[Tuple], sc: &mut Scratch) -> Option<f64> {
        let (c, fx) = (&self.config, self.k.fx);
        // 1. Votes, on the centres of this frame's fruit boxes clear of the border.
        sc.vote_centres.clear();
        sc.vote_centres.extend(sc.obs.iter().filter_map(|&(t, j)| {
            let b = &tuples[t].fruits[j].bbox;
            self.inside_image(b).then(|| b.center())
        }));
        sc.votes.clear();
        for (&i, p) in sc.fruit_live.iter().zip(&sc.fruit_predicted) {
            let f = &self.fruits[i];
            if f.last_frame != previous || !self.inside_image(&f.bbox) {
                continue;
            }
            let (pu, pv) = p.center();
            let level = 0.5 * p.width().max(p.height());
            let metres_per_px = f.centre_depth_m(fx) / fx;
            for &(u, v) in &sc.vote_centres {
                // Objects move left as the robot moves on: a box left of its prediction means the robot
                // went further than the odometry says.
                let travel = -f64::from(u - pu) * metres_per_px;
                if (v - pv).abs() <= level && travel.abs() <= c.max_correction_m {
                    sc.votes.push(travel);
                }
            }
        }
        // 2. The densest window: (first vote, count) of the window starting at `lo`.
        let votes = &mut sc.votes;
        votes.sort_unstable_by(f64::total_cmp);
        let window = |lo: f64| {
            let start = votes.partition_point(|&v| v < lo);
            (
                start,
                votes.partition_point(|&v| v <= lo + 2.0 * SLIP_VOTE_HALF_WIDTH_M) - start,
            )
        };
        let (mut best, mut error) = (0, 0.0);
        for &lo in votes.iter() {
            let (start, n) = window(lo);
            if n > best {
                // The window's median (the mean of the middle two when even).
                (best, error) = (n, 0.5 * (votes[start + (n - 1) / 2] + votes[start + n / 2]));
            }
        }
        // 3. A clear slip.
        let (_, normal) = window(-SLIP_VOTE_HALF_WIDTH_M);
        (best >= MIN_SLIP_VOTES && best > 2 * normal && error.abs() >= c.min_correction_m).then_some(error)
    }

    /// Follows every fruit of this frame's tuples across frames: each fruit track's box is predicted from
    /// the robot's displacement at the depth of the fruit's centre and paired with this frame's nearest fruit boxes.
    /// Each fruit is then counted once, for the truss it was inside most often, however many views and
    /// however many overlapping truss boxes saw it — and a fruit hidden in one view counts from another.
    /// Reads this frame's fruit and the predictions for the robot at `s` from `sc` ([`Self::predict_fruits`]).
    fn follow_fruits(&mut self, frame: FrameIndex, s: f64, tuples: &[Tuple], sc: &mut Scratch) {
        let c = &self.config;
        let fruit = |(t, f): (usize, usize)| &tuples[t].fruits[f];
        // Closeness of centres relative to the fruit's size: visible fruit boxes change shape as leaves
        // move across them, so centres pair more reliably than overlaps.
        // Only predictions whose centre x lies within reach of a fruit's can be close to it: the
        // predictions sorted by centre x, each fruit scans its window.
        let size_of = |b: &BBox| b.width().max(b.height());
        let predicted = &sc.fruit_predicted;
        sc.by_x.clear();
        sc.by_x
            .extend(predicted.iter().enumerate().map(|(i, p)| x_key(p.center().0, i)));
        sc.by_x.sort_unstable();
        let largest = predicted.iter().map(size_of).fold(1.0_f32, f32::max);
        sc.candidates.clear();
        for (j, &o) in sc.obs.iter().enumerate() {
            let f = fruit(o);
            let (fu, fv) = f.bbox.center();
            let reach = c.fruit_match_radius * largest.max(size_of(&f.bbox));
            let from = sc.by_x.partition_point(|&k| k < x_key(fu - reach, 0));
            let to = x_key(fu + reach, usize::MAX);
            for &k in sc.by_x[from..].iter().take_while(|&&k| k <= to) {
                let i = key_index(k);
                let p = &predicted[i];
                let size = size_of(p).max(size_of(&f.bbox)).max(1.0);
                let (pu, pv) = p.center();
                let distance = ((pu - fu) * (pu - fu) + (pv - fv) * (pv - fv)).sqrt();
                let closeness = 1.0 - distance / (c.fruit_match_radius * size);
                if closeness > 0.0 {
                    // With the cascade, fewer frames since its last view come first and closeness (in 0..1)
                    // orders within the same count.
                    let missed = if c.fruit_recent_first {
                        (frame - self.fruits[sc.fruit_live[i]].last_frame) as f32
                    } else {
                        0.0
                    };
                    sc.candidates.push((closeness - missed, i, j));
                }
            }
        }
        let rows = predicted.len();
        sc.fruit_pairs.clear();
        greedy(
            &mut sc.candidates,
            rows,
            sc.obs.len(),
            &mut sc.marks,
            &mut sc.fruit_pairs,
        );
        let vote = |f: &crate::tuple::FruitObs| if f.mature { 1 } else { -1 };
        for &(i, j) in &sc.fruit_pairs {
            let (owner, f) = (tuples[sc.obs[j].0].id, fruit(sc.obs[j]));
            let t = &mut self.fruits[sc.fruit_live[i]];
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
        for (j, &o) in sc.obs.iter().enumerate() {
            if sc.marks[rows + j] != PAIRED {
                let f = fruit(o);
                self.fruits.push(FruitTrack {
                    bbox: f.bbox,
                    odometry_m: s,
                    depth_m: f.depth_m,
                    views: 1,
                    mature_votes: vote(f),
                    last_frame: frame,
                    parallax_travel_m: 0.0,
                    parallax_shift_px: 0.0,
                    owners: vec![(tuples[o.0].id, 1)],
                    position_sum_m: track_point(s, f),
                });
            }
        }
    }

    /// Takes the fruit tracks owned by truss `id` out of the pool: those seen often enough to count, each
    /// at its mean position over its views.
    fn take_fruits(&mut self, id: u64) -> Vec<FruitRecord> {
        let (min_views, fx) = (self.config.fruit_min_views, self.k.fx);
        let gate = self.config.parallax_gate.then_some(self.config.max_depth_m);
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

    /// Takes the fruit of a track that is never counted away from it: each goes to the truss it was
    /// assigned to next most often, if that one is still tracked (a fruit also seen inside a spurious box
    /// is still the real truss's fruit), and is dropped otherwise.
    fn disown_fruits(&mut self, id: u64) {
        let tracks = &self.tracks;
        self.fruits.retain_mut(|f| {
            if f.owner() != Some(id) {
                return true;
            }
            f.owners.retain(|o| o.0 != id);
            f.owner().is_some_and(|o| tracks.iter().any(|t| t.id == o))
        });
    }

    /// The final record of a track, with post-processing; `None` for unconfirmed tracks.
    fn finalise(&mut self, t: Track) -> Option<TrussRecord> {
        if !t.confirmed(&self.config) {
            self.summary.unconfirmed_tracks += 1;
            self.disown_fruits(t.id);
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
        if mature + immature < self.config.min_truss_fruits {
            // Its counted fruit, fewer than demanded, go with it (with the default minimum of 2, at most one).
            self.summary.fruitless_tracks += 1;
            return None;
        }
        let c = &self.config;
        let best = &t.best;
        let counted = mature + immature;
        let mut edge = 0;
        if c.edge_compensation && best.touches_edge {
            // The part cut off by the edge, from the reference shape, filled at the reference density.
            let hidden_h = (self.reference.aspect() * best.w_m - best.h_m).max(0.0);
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
        let extra_mature = (extra_mature as u32).min(extra);
        Some(TrussRecord {
            id: t.id,
            tuple: t.best,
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

    fn emit(&mut self, t: Track) {
        if let Some(r) = self.finalise(t) {
            self.summary.trusses += 1;
            self.summary.mature += u64::from(r.mature);
            self.summary.immature += u64::from(r.immature);
            self.finals.push(r);
        }
    }
}

impl Track {
    /// A track started by `tuple`, its first match.
    fn new(tuple: Tuple) -> Self {
        Self {
            id: tuple.id,
            first_frame: tuple.frame,
            score_sum: f64::from(tuple.score),
            last: tuple.clone(),
            best: tuple,
            hits: 1,
            pending: Vec::new(),
        }
    }

    /// Counts a match with a detection of `score`.
    fn hit(&mut self, score: f32) {
        self.hits += 1;
        self.score_sum += f64::from(score);
    }

    /// Matched `min_hits` times: counted, and matched before the tentative tracks.
    fn confirmed(&self, c: &CountConfig) -> bool {
        self.hits >= c.min_hits
    }

    /// Whether the track's boxes are reported: confirmed, with a mean score of its matches of at least
    /// `c.min_track_score`, and a view that held `c.min_truss_fruits` of its own fruit.
    fn trusted(&self, c: &CountConfig) -> bool {
        self.confirmed(c)
            && self.score_sum >= f64::from(c.min_track_score) * f64::from(self.hits)
            && self.best.mature + self.best.immature >= c.min_truss_fruits
    }

    /// Reports a box of this track while it is trusted. Boxes from before its confirmation are held back
    /// and released with the first reported one, kept only if their detection `score` reaches
    /// `c.backfill_score`.
    fn report(&mut self, b: TrackBox, score: f32, c: &CountConfig, out: &mut Vec<TrackBox>) {
        if self.trusted(c) {
            out.append(&mut self.pending);
            out.push(b);
        } else if !self.confirmed(c) && score >= c.backfill_score {
            self.pending.push(b);
        }
    }
}

impl Counter for TrussCounter {
    /// Steps: 1. check the frame and odometry; 2. tuples (depth, gates, ripeness); 3. predict every track
    /// seen in the last t frames; 4. predict the fruit tracks, correcting the odometry where they show a slip; 5. associate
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
        let previous_frame = self.last_odometry.map(|(f, _)| f);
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
        let mut sc = std::mem::take(&mut self.scratch);
        // 3. Candidates: tracks seen within the last t frames.
        sc.live.clear();
        sc.live.extend(
            (0..self.tracks.len()).filter(|&i| frame.index - self.tracks[i].last.frame <= c.max_track_frames),
        );
        self.predict_live(&mut sc, s);
        // The boxes to associate (neither the correction nor post-processing moves them).
        sc.detected.clear();
        sc.detected.extend(tuples.iter().map(|t| t.bbox));
        let (n_live, n_det) = (sc.live.len(), sc.detected.len());
        // 4. The fruit tracks' predictions, and the odometry correction where they show a slip.
        if c.fruit_count == FruitCount::Distinct3d {
            collect_fruit(&tuples, &mut sc.obs);
            self.predict_fruits(frame.index, s, &mut sc);
            if c.odometry_correction
                && let Some(previous) = previous_frame
                && let Some(ds) = self.odometry_error(previous, &tuples, &mut sc)
            {
                self.odometry_offset_m += ds;
                self.summary.odometry_correction_m += ds.abs();
                s += ds;
                for t in &mut tuples {
                    t.odometry_m = s;
                }
                self.predict_live(&mut sc, s);
                self.predict_fruits(frame.index, s, &mut sc);
            }
        }
        if c.occlusion_compensation || c.edge_compensation {
            self.post_process_frame(&mut tuples);
        }
        // 5. Association: with the cascade, confirmed tracks first, then the tentative ones with what is left
        // (a new track started by a duplicate box must not take over an established truss).
        iou_matrix(&sc.predicted, &sc.detected, &mut sc.iou);
        sc.pairs.clear();
        let stages: &[Option<bool>] = if c.confirmed_first {
            &[Some(true), Some(false)]
        } else {
            &[None]
        };
        for &stage in stages {
            sc.rows.clear();
            let tracks = &self.tracks;
            sc.rows
                .extend((0..n_live).filter(|&i| stage.is_none_or(|s| tracks[sc.live[i]].confirmed(&c) == s)));
            sc.cols.clear();
            let pairs = &sc.pairs;
            sc.cols
                .extend((0..n_det).filter(|&j| pairs.iter().all(|p| p.1 != j)));
            sc.assign(n_det, c.iou_threshold, c.assignment);
        }
        // 6. Update matched tracks, create new ones, coast the missed.
        self.frame_boxes.clear();
        sc.matched.clear();
        sc.matched.resize(n_live, false);
        for &(i, j) in &sc.pairs {
            sc.matched[i] = true;
            tuples[j].id = self.tracks[sc.live[i]].id;
        }
        for t in tuples.iter_mut().filter(|t| t.id == 0) {
            t.id = self.next_id;
            self.next_id += 1;
        }
        if c.fruit_count == FruitCount::Distinct3d {
            let t = std::time::Instant::now();
            self.follow_fruits(frame.index, s, &tuples, &mut sc);
            self.fruit_time += t.elapsed();
        }
        let mut tuples: Vec<Option<Tuple>> = tuples.into_iter().map(Some).collect();
        for &(i, j) in &sc.pairs {
            let Some(tuple) = tuples[j].take() else { continue };
            let track = &mut self.tracks[sc.live[i]];
            track.hit(tuple.score);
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
        for (i, &m) in sc.matched.iter().enumerate() {
            let t = &self.tracks[sc.live[i]];
            if !m && t.trusted(&c) && frame.index - t.last.frame <= c.coast_frames {
                let b = sc.predicted[i];
                let (u, _) = b.center();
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
        self.scratch = sc;
        for tuple in tuples.into_iter().flatten() {
            let (id, score) = (tuple.id, tuple.score);
            let b = TrackBox {
                id,
                frame: frame.index,
                bbox: tuple.bbox,
                predicted: false,
            };
            let mut track = Track::new(tuple);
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
                self.emit(t);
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

    fn finish(&mut self, out: &mut Vec<TrussRecord>) -> CountSummary {
        // The never-counted tracks first, while the others are still tracked and can take their fruit.
        let (unconfirmed, confirmed) = std::mem::take(&mut self.tracks)
            .into_iter()
            .partition::<Vec<_>, _>(|t| !t.confirmed(&self.config));
        self.tracks = confirmed;
        for t in unconfirmed {
            self.emit(t);
        }
        for t in std::mem::take(&mut self.tracks) {
            self.emit(t);
        }
        out.append(&mut self.finals);
        self.summary
    }

    /// Prediction, assignment, track and fruit-track updates and finalisation (steps 3–7 of `push`).
    fn assoc_time(&self) -> Option<std::time::Duration> {
        Some(self.assoc_time)
    }

    /// Following fruit across frames (the fruit tracks, which no baseline tracker has).
    fn fruit_time(&self) -> Option<std::time::Duration> {
        Some(self.fruit_time)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fruit_is_predicted_at_the_depth_of_its_centre() {
        // A sphere of radius 3 cm centred 45 cm away: the depth camera sees its front at 42 cm, its box
        // spans the silhouette, fx·r/√(z² − r²) either side of the centre.
        let (fx, r, z) = (823.88, 0.03_f64, 0.45_f64);
        let half = (fx * r / (z * z - r * r).sqrt()) as f32;
        let f = FruitTrack {
            bbox: BBox::from_cxcywh(640.0, 360.0, 2.0 * half, 2.0 * half),
            odometry_m: 0.0,
            depth_m: z - r,
            views: 1,
            mature_votes: 0,
            last_frame: 0,
            parallax_travel_m: 0.0,
            parallax_shift_px: 0.0,
            owners: Vec::new(),
            position_sum_m: [0.0; 3],
        };
        let centre = f.centre_depth_m(fx);
        assert!((centre - z).abs() < 0.003, "centre depth {centre} m for {z} m");
    }
}
