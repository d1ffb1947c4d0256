//! DeepSORT (Wojke, Bewley, Paulus 2017, "Simple Online and Realtime Tracking with a Deep Association
//! Metric", ICIP; github.com/nwojke/deep_sort `deep_sort/tracker.py`, `linear_assignment.py`,
//! `nn_matching.py`), with a colour histogram of the box in place of the CNN embedding (the issue's
//! "DeepSORT-style"): Kalman filter on `[cx, cy, a, h]`, a matching cascade of confirmed tracks by time
//! since update on the appearance distance gated by the Mahalanobis distance, then IoU matching of the
//! tentative tracks and of those missed for one frame.

use std::collections::BTreeMap;

use truss_core::{BBox, RgbImage, hungarian_assign};

use super::kalman::{XyahKalman, iou};
use super::{BoxTracker, ScoredBox, TrackerStep, corners, to_bbox};

/// Hue bins of the appearance histogram.
const HUE_BINS: usize = 8;
/// Saturation bins.
const SAT_BINS: usize = 4;
/// Value bins.
const VAL_BINS: usize = 4;
/// Length of the appearance feature: an HSV histogram of `8 x 4 x 4` bins.
pub const FEATURE_LEN: usize = HUE_BINS * SAT_BINS * VAL_BINS;
/// Pixels between histogram samples in x and y (a 300 px box gives ~5,600 samples).
const SAMPLE_STEP: usize = 4;
/// `linear_assignment.INFTY_COST`: the cost of a gated pair.
const INFTY_COST: f64 = 1e5;
/// `min_cost_matching`'s margin above the threshold for costs beyond it.
const CLIP: f64 = 1e-5;

/// DeepSORT's settings; `Default` is `deep_sort_app.py` as its README runs it (`--min_confidence 0.3
/// --nn_budget 100`, `max_cosine_distance 0.2`, `max_iou_distance 0.7`) with `Tracker`'s defaults
/// (`max_age 70`, `n_init 3`) and the chi² 0.95 gate of 4 degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeepSortConfig {
    /// Detections scoring below this are dropped (`--min_confidence 0.3`).
    pub min_confidence: f32,
    /// Maximum cosine distance of an appearance match (`--max_cosine_distance 0.2`).
    pub max_cosine_distance: f64,
    /// Appearance samples kept per track (`--nn_budget 100`).
    pub nn_budget: usize,
    /// Maximum `1 − IoU` of an IoU match (`max_iou_distance = 0.7`).
    pub max_iou_distance: f64,
    /// Frames a confirmed track survives without a match (`max_age = 70`; also the cascade depth).
    pub max_age: u32,
    /// Matches before a track is confirmed (`n_init = 3`).
    pub n_init: u32,
    /// Squared Mahalanobis gate (`chi2inv95[4] = 9.4877`).
    pub gating_threshold: f64,
}

impl Default for DeepSortConfig {
    fn default() -> Self {
        Self {
            min_confidence: 0.3,
            max_cosine_distance: 0.2,
            nn_budget: 100,
            max_iou_distance: 0.7,
            max_age: 70,
            n_init: 3,
            gating_threshold: 9.4877,
        }
    }
}

/// An L2-normalised HSV colour histogram of the part of `bbox` inside the image (all zeros when none).
#[must_use]
pub fn color_histogram(rgb: &RgbImage, bbox: &BBox) -> [f32; FEATURE_LEN] {
    let mut h = [0f32; FEATURE_LEN];
    let Some(b) = bbox.clipped(rgb.width(), rgb.height()) else {
        return h;
    };
    let (x0, x1, y0, y1) = (
        b.x1.max(0.0).ceil() as u32,
        b.x2.max(0.0).floor() as u32,
        b.y1.max(0.0).ceil() as u32,
        b.y2.max(0.0).floor() as u32,
    );
    for y in (y0..=y1).step_by(SAMPLE_STEP) {
        for x in (x0..=x1).step_by(SAMPLE_STEP) {
            let Some([r, g, bl]) = rgb.get(x, y) else { continue };
            let (r, g, bl) = (f32::from(r), f32::from(g), f32::from(bl));
            let max = r.max(g).max(bl);
            let min = r.min(g).min(bl);
            let c = max - min;
            let hue = if c <= 0.0 {
                0.0
            } else if max == r {
                ((g - bl) / c).rem_euclid(6.0)
            } else if max == g {
                (bl - r) / c + 2.0
            } else {
                (r - g) / c + 4.0
            } / 6.0;
            let sat = if max > 0.0 { c / max } else { 0.0 };
            let val = max / 255.0;
            let bin = |v: f32, n: usize| ((v * n as f32) as usize).min(n - 1);
            h[(bin(hue, HUE_BINS) * SAT_BINS + bin(sat, SAT_BINS)) * VAL_BINS + bin(val, VAL_BINS)] += 1.0;
        }
    }
    let norm = h.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm > 0.0 {
        for v in &mut h {
            *v /= norm;
        }
    }
    h
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Tentative,
    Confirmed,
    Deleted,
}

/// One track (`deep_sort/track.py`).
#[derive(Debug, Clone)]
struct DsTrack {
    id: u64,
    kf: XyahKalman,
    state: State,
    hits: u32,
    time_since_update: u32,
    /// Features since the last `partial_fit`.
    features: Vec<[f32; FEATURE_LEN]>,
}

/// The DeepSORT tracker.
#[derive(Debug, Clone)]
pub struct DeepSortTracker {
    config: DeepSortConfig,
    tracks: Vec<DsTrack>,
    /// `NearestNeighborDistanceMetric.samples`: the latest features of each confirmed track.
    samples: BTreeMap<u64, Vec<[f32; FEATURE_LEN]>>,
    next_id: u64,
}

/// `min_cost_matching` on a cost matrix over `tracks` x `dets` (indices into the caller's lists): costs
/// above `max` clipped to `max + 1e-5`, a minimum-cost assignment, pairs above `max` unmatched.
fn min_cost_matching(cost: &[Vec<f64>], max: f64) -> Vec<(usize, usize)> {
    if cost.is_empty() || cost[0].is_empty() {
        return Vec::new();
    }
    let clipped: Vec<Vec<f64>> = cost
        .iter()
        .map(|r| r.iter().map(|&v| if v > max { max + CLIP } else { v }).collect())
        .collect();
    hungarian_assign(clipped.len(), clipped[0].len(), |i, j| clipped[i][j])
        .into_iter()
        .enumerate()
        .filter_map(|(i, j)| j.filter(|&j| clipped[i][j] <= max).map(|j| (i, j)))
        .collect()
}

/// Cosine distance `1 − a·b` of two normalised features.
fn cosine(a: &[f32; FEATURE_LEN], b: &[f32; FEATURE_LEN]) -> f64 {
    1.0 - f64::from(a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>())
}

impl DeepSortTracker {
    /// A tracker with `config`.
    #[must_use]
    pub fn new(config: DeepSortConfig) -> Self {
        Self {
            config,
            tracks: Vec::new(),
            samples: BTreeMap::new(),
            next_id: 1,
        }
    }

    /// The appearance cost of tracks x detections (`nn_matching._nn_cosine_distance`: the smallest
    /// distance to any stored sample), gated by the Mahalanobis distance (`gate_cost_matrix`).
    fn gated_metric(
        &self,
        rows: &[usize],
        cols: &[usize],
        dets: &[[f64; 4]],
        feats: &[[f32; FEATURE_LEN]],
    ) -> Vec<Vec<f64>> {
        rows.iter()
            .map(|&ti| {
                let t = &self.tracks[ti];
                let samples = self.samples.get(&t.id).map_or(&[][..], Vec::as_slice);
                cols.iter()
                    .map(|&di| {
                        if t.kf.gating_distance(dets[di]) > self.config.gating_threshold {
                            return INFTY_COST;
                        }
                        samples
                            .iter()
                            .map(|s| cosine(s, &feats[di]))
                            .fold(f64::INFINITY, f64::min)
                            .min(INFTY_COST)
                    })
                    .collect()
            })
            .collect()
    }
}

impl BoxTracker for DeepSortTracker {
    /// `Tracker.predict` then `Tracker.update`: 1. predict every track; 2. appearance features of the
    /// boxes; 3. matching cascade of the confirmed tracks by time since update; 4. IoU matching of the
    /// tentative tracks and those missed for one frame; 5. update the matched, mark the missed, start
    /// tracks from the unmatched boxes, drop the deleted; 6. move the confirmed tracks' features into the
    /// metric; 7. output the confirmed tracks seen now or one frame ago.
    fn step(&mut self, rgb: &RgbImage, boxes: &[ScoredBox], out: &mut TrackerStep) {
        let c = self.config;
        // 1. Predict.
        for t in &mut self.tracks {
            t.kf.predict();
            t.time_since_update += 1;
        }
        // 2. Features.
        let dets: Vec<[f64; 4]> = boxes.iter().map(|b| corners(&b.bbox)).collect();
        let feats: Vec<[f32; FEATURE_LEN]> = boxes.iter().map(|b| color_histogram(rgb, &b.bbox)).collect();
        // 3. Matching cascade.
        let mut unmatched: Vec<usize> = (0..dets.len()).collect();
        let mut matches: Vec<(usize, usize)> = Vec::new();
        let confirmed: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| self.tracks[i].state == State::Confirmed)
            .collect();
        for level in 0..c.max_age {
            if unmatched.is_empty() {
                break;
            }
            let rows: Vec<usize> = confirmed
                .iter()
                .copied()
                .filter(|&i| self.tracks[i].time_since_update == 1 + level)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let cost = self.gated_metric(&rows, &unmatched, &dets, &feats);
            let found = min_cost_matching(&cost, c.max_cosine_distance);
            let taken: Vec<usize> = found.iter().map(|&(_, j)| unmatched[j]).collect();
            matches.extend(found.iter().map(|&(i, j)| (rows[i], unmatched[j])));
            unmatched.retain(|d| !taken.contains(d));
        }
        let matched_a: Vec<usize> = matches.iter().map(|m| m.0).collect();
        // 4. IoU matching.
        let candidates: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| {
                let t = &self.tracks[i];
                t.state != State::Confirmed || (!matched_a.contains(&i) && t.time_since_update == 1)
            })
            .collect();
        let cost: Vec<Vec<f64>> = candidates
            .iter()
            .map(|&ti| {
                let t = &self.tracks[ti];
                let b = t.kf.bbox();
                unmatched
                    .iter()
                    .map(|&di| {
                        if t.time_since_update > 1 {
                            INFTY_COST
                        } else {
                            1.0 - iou(&b, &dets[di])
                        }
                    })
                    .collect()
            })
            .collect();
        let found = if unmatched.is_empty() {
            Vec::new()
        } else {
            min_cost_matching(&cost, c.max_iou_distance)
        };
        let taken: Vec<usize> = found.iter().map(|&(_, j)| unmatched[j]).collect();
        matches.extend(found.iter().map(|&(i, j)| (candidates[i], unmatched[j])));
        unmatched.retain(|d| !taken.contains(d));
        // 5. Update, mark missed, start, delete.
        let mut matched_track = vec![false; self.tracks.len()];
        for &(ti, di) in &matches {
            matched_track[ti] = true;
            let t = &mut self.tracks[ti];
            t.kf.update(dets[di]);
            t.features.push(feats[di]);
            t.hits += 1;
            t.time_since_update = 0;
            if t.state == State::Tentative && t.hits >= c.n_init {
                t.state = State::Confirmed;
            }
            out.assigned.push((t.id, di));
        }
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            if !matched_track[ti] && (t.state == State::Tentative || t.time_since_update > c.max_age) {
                t.state = State::Deleted;
            }
        }
        for di in unmatched {
            self.tracks.push(DsTrack {
                id: self.next_id,
                kf: XyahKalman::new(dets[di]),
                state: State::Tentative,
                hits: 1,
                time_since_update: 0,
                features: vec![feats[di]],
            });
            out.assigned.push((self.next_id, di));
            self.next_id += 1;
        }
        self.tracks.retain(|t| {
            let keep = t.state != State::Deleted;
            if !keep {
                out.removed.push(t.id);
            }
            keep
        });
        // 6. The metric keeps the confirmed tracks' latest `nn_budget` features.
        let mut samples = BTreeMap::new();
        for t in &mut self.tracks {
            if t.state != State::Confirmed {
                continue;
            }
            let mut s = self.samples.remove(&t.id).unwrap_or_default();
            s.append(&mut t.features);
            if s.len() > c.nn_budget {
                s.drain(..s.len() - c.nn_budget);
            }
            samples.insert(t.id, s);
        }
        self.samples = samples;
        // 7. Output.
        for t in &self.tracks {
            if t.state == State::Confirmed && t.time_since_update <= 1 {
                out.reported.push((t.id, to_bbox(t.kf.bbox())));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100x100 image: left half red, right half green.
    fn image() -> RgbImage {
        let mut data = Vec::new();
        for _y in 0..100 {
            for x in 0..100 {
                data.extend_from_slice(if x < 50 { &[200, 30, 30] } else { &[40, 160, 40] });
            }
        }
        RgbImage::new(100, 100, data).unwrap_or_else(|_| RgbImage::black(100, 100))
    }

    #[test]
    fn histograms_tell_red_from_green_and_match_alike_boxes() {
        let img = image();
        let red_a = color_histogram(&img, &BBox::new(0.0, 0.0, 40.0, 50.0));
        let red_b = color_histogram(&img, &BBox::new(5.0, 40.0, 45.0, 99.0));
        let green = color_histogram(&img, &BBox::new(60.0, 0.0, 99.0, 99.0));
        let limit = DeepSortConfig::default().max_cosine_distance;
        assert!(cosine(&red_a, &red_b) < 1e-6);
        assert!(cosine(&red_a, &green) > limit, "{}", cosine(&red_a, &green));
        // Half red, half green: between the two.
        let mixed = color_histogram(&img, &BBox::new(25.0, 0.0, 75.0, 99.0));
        let d = cosine(&red_a, &mixed);
        assert!(d > 0.1 && d < 0.9, "{d}");
        // A box outside the image has no colour.
        assert!(
            color_histogram(&img, &BBox::new(200.0, 0.0, 300.0, 10.0))
                .iter()
                .all(|v| *v == 0.0)
        );
    }

    #[test]
    fn a_tentative_track_missed_once_is_deleted_a_confirmed_one_coasts() {
        let img = RgbImage::black(640, 480);
        let b = |x: f32| ScoredBox {
            bbox: BBox::new(x, 100.0, x + 80.0, 200.0),
            score: 0.9,
        };
        let mut t = DeepSortTracker::new(DeepSortConfig::default());
        let mut step = TrackerStep::default();
        t.step(&img, &[b(100.0)], &mut step);
        step.clear();
        t.step(&img, &[], &mut step);
        assert_eq!(step.removed, vec![1], "a tentative track dies on its first miss");
        // Confirmed after n_init = 3 matches; then one missed frame is still reported, at the prediction.
        for i in 0..3 {
            step.clear();
            t.step(&img, &[b(100.0 + 4.0 * i as f32)], &mut step);
        }
        assert_eq!(step.reported.len(), 1);
        step.clear();
        t.step(&img, &[], &mut step);
        assert_eq!(step.reported.len(), 1, "coasts one frame");
        step.clear();
        t.step(&img, &[], &mut step);
        assert!(
            step.reported.is_empty() && step.removed.is_empty(),
            "kept, not reported"
        );
    }
}
