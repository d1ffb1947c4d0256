//! Evaluation metrics of the seed papers: CLEAR-MOT (MOTA of seed 000 eq. 7, MOTP, FP, FN, IDSW) and IDF1
//! computed as py-motmetrics does, with MOTChallenge's ignored boxes; counting accuracy (eq. 8); and the
//! coefficient of determination of per-truss fruit counts (eq. 9); detection AP as pycocotools'
//! COCOeval computes it ([`detection`]); and keypoint AP by OKS and PCK ([`keypoints`], seed 001), both
//! on COCOeval's shared matching and accumulation ([`coco`]).
//!
//! ```
//! use truss_core::BBox;
//! use truss_metrics::{GtObject, Hypothesis, MotEvaluator};
//! let b = BBox::new(0.0, 0.0, 10.0, 10.0);
//! let mut ev = MotEvaluator::new(0.5);
//! ev.update(&[GtObject { id: 1, bbox: b, consider: true }], &[Hypothesis { id: 7, bbox: b }]);
//! let m = ev.result();
//! assert_eq!((m.mota, m.idf1), (1.0, 1.0));
//! ```

pub mod coco;
mod count_eval;
pub mod detection;
pub mod keypoints;

pub use count_eval::{BoxesByFrame, CountEvaluation, CountTruth, MissSplit, evaluate_count};

use std::collections::HashMap;

use truss_core::BBox;
use truss_core::hungarian_assign;

/// CLEAR-MOT's matching threshold: a hypothesis and a ground-truth box match at IoU 0.5 or more
/// (Bernardin & Stiefelhagen 2008; MOTChallenge; seed 000's MOTA).
pub const CLEAR_MOT_MIN_IOU: f32 = 0.5;

/// A ground-truth box in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtObject {
    /// Ground-truth id.
    pub id: u64,
    /// The box.
    pub bbox: BBox,
    /// Whether the box is scored (MOTChallenge `consider`); hypotheses on ignored boxes are dropped.
    pub consider: bool,
}

/// A tracker's box in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    /// Track id.
    pub id: u64,
    /// The box.
    pub bbox: BBox,
}

/// CLEAR-MOT and identity metrics of a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotMetrics {
    /// Frames evaluated.
    pub frames: u64,
    /// Scored ground-truth boxes.
    pub gt: u64,
    /// Matched pairs that kept their identity (py-motmetrics' `num_matches`; switches are counted apart).
    pub matches: u64,
    /// Missed ground-truth boxes.
    pub fn_: u64,
    /// Unmatched hypotheses.
    pub fp: u64,
    /// Identity switches.
    pub idsw: u64,
    /// `1 - (FN + FP + IDSW) / GT` (seed 000 eq. 7).
    pub mota: f64,
    /// Mean `1 - IoU` of all matched pairs, switches included (py-motmetrics' distance form; lower is
    /// better).
    pub motp: f64,
    /// Identity F1: `2 IDTP / (GT + hypotheses)` under the best one-to-one track assignment.
    pub idf1: f64,
}

/// Accumulates CLEAR-MOT events frame by frame (the algorithm of py-motmetrics' `MOTAccumulator`).
#[derive(Debug, Clone)]
pub struct MotEvaluator {
    /// Boxes match when their IoU is at least this (CLEAR-MOT: 0.5).
    min_iou: f32,
    /// Ground-truth id -> the hypothesis it was last matched with.
    mapping: HashMap<u64, u64>,
    /// Ground-truth ids matched in the previous frame.
    matched_last_frame: HashMap<u64, u64>,
    /// Co-occurrences of (gt, hypothesis) within the IoU threshold, for IDF1.
    co: HashMap<(u64, u64), u64>,
    hyps: u64,
    distance_sum: f64,
    m: MotMetrics,
    /// Ids of the scored ground-truth boxes the latest frame missed.
    missed: Vec<u64>,
}

/// Cost of an impossible pair in the assignment.
const FORBIDDEN: f64 = 1e6;

impl MotEvaluator {
    /// An evaluator matching at `min_iou`.
    #[must_use]
    pub fn new(min_iou: f32) -> Self {
        Self {
            min_iou,
            mapping: HashMap::new(),
            matched_last_frame: HashMap::new(),
            co: HashMap::new(),
            hyps: 0,
            distance_sum: 0.0,
            m: MotMetrics::default(),
            missed: Vec::new(),
        }
    }

    fn distance(&self, a: &BBox, b: &BBox) -> Option<f64> {
        let iou = a.iou(b);
        (iou >= self.min_iou).then(|| 1.0 - f64::from(iou))
    }

    /// Minimum-distance one-to-one pairs among the allowed ones.
    fn assign(&self, gt: &[&GtObject], hyp: &[&Hypothesis]) -> Vec<(usize, usize, f64)> {
        let d: Vec<Vec<Option<f64>>> = gt
            .iter()
            .map(|g| hyp.iter().map(|h| self.distance(&g.bbox, &h.bbox)).collect())
            .collect();
        hungarian_assign(gt.len(), hyp.len(), |i, j| d[i][j].unwrap_or(FORBIDDEN))
            .into_iter()
            .enumerate()
            .filter_map(|(i, j)| j.and_then(|j| d[i][j].map(|x| (i, j, x))))
            .collect()
    }

    /// Adds one frame. Steps: 1. drop hypotheses that match an ignored box (MOTChallenge preprocessing);
    /// 2. keep last frame's matches that still overlap; 3. assign the rest by minimum distance, counting a
    /// switch when a ground truth changes hypothesis; 4. the unmatched are FN and FP.
    pub fn update(&mut self, gt: &[GtObject], hyp: &[Hypothesis]) {
        self.m.frames += 1;
        // 1. Ignored boxes take the hypotheses on them out of the evaluation.
        let all_gt: Vec<&GtObject> = gt.iter().collect();
        let all_hyp: Vec<&Hypothesis> = hyp.iter().collect();
        let mut dropped = vec![false; hyp.len()];
        if gt.iter().any(|g| !g.consider) {
            for (i, j, _) in self.assign(&all_gt, &all_hyp) {
                if !all_gt[i].consider {
                    dropped[j] = true;
                }
            }
        }
        let gt: Vec<&GtObject> = gt.iter().filter(|g| g.consider).collect();
        let hyp: Vec<&Hypothesis> = hyp
            .iter()
            .zip(&dropped)
            .filter(|(_, d)| !**d)
            .map(|(h, _)| h)
            .collect();
        self.m.gt += gt.len() as u64;
        self.hyps += hyp.len() as u64;
        for g in &gt {
            for h in &hyp {
                if self.distance(&g.bbox, &h.bbox).is_some() {
                    *self.co.entry((g.id, h.id)).or_default() += 1;
                }
            }
        }
        // 2. Continue last frame's matches.
        let (mut gt_done, mut hyp_done) = (vec![false; gt.len()], vec![false; hyp.len()]);
        let mut matched_now = HashMap::new();
        for (i, g) in gt.iter().enumerate() {
            let Some(&h_id) = self.matched_last_frame.get(&g.id) else {
                continue;
            };
            let Some(j) = hyp.iter().position(|h| h.id == h_id) else {
                continue;
            };
            if hyp_done[j] {
                continue;
            }
            if let Some(d) = self.distance(&g.bbox, &hyp[j].bbox) {
                gt_done[i] = true;
                hyp_done[j] = true;
                self.m.matches += 1;
                self.distance_sum += d;
                matched_now.insert(g.id, h_id);
            }
        }
        // 3. Assign the rest.
        let rest_gt: Vec<usize> = (0..gt.len()).filter(|&i| !gt_done[i]).collect();
        let rest_hyp: Vec<usize> = (0..hyp.len()).filter(|&j| !hyp_done[j]).collect();
        let g_refs: Vec<&GtObject> = rest_gt.iter().map(|&i| gt[i]).collect();
        let h_refs: Vec<&Hypothesis> = rest_hyp.iter().map(|&j| hyp[j]).collect();
        for (a, b, d) in self.assign(&g_refs, &h_refs) {
            let (g, h) = (g_refs[a], h_refs[b]);
            if self.mapping.get(&g.id).is_some_and(|&prev| prev != h.id) {
                self.m.idsw += 1;
            } else {
                self.m.matches += 1;
            }
            gt_done[rest_gt[a]] = true;
            hyp_done[rest_hyp[b]] = true;
            self.distance_sum += d;
            matched_now.insert(g.id, h.id);
        }
        for (&g, &h) in &matched_now {
            self.mapping.insert(g, h);
        }
        self.matched_last_frame = matched_now;
        // 4. Misses and false positives.
        self.missed.clear();
        self.missed
            .extend(gt.iter().zip(&gt_done).filter(|(_, d)| !**d).map(|(g, _)| g.id));
        self.m.fn_ += self.missed.len() as u64;
        self.m.fp += hyp_done.iter().filter(|d| !**d).count() as u64;
    }

    /// The ids of the scored ground-truth boxes that the latest frame ([`MotEvaluator::update`]) missed.
    #[must_use]
    pub fn missed(&self) -> &[u64] {
        &self.missed
    }

    /// The metrics so far.
    #[must_use]
    pub fn result(&self) -> MotMetrics {
        let mut m = self.m;
        {
            m.mota = if m.gt > 0 {
                1.0 - (m.fn_ + m.fp + m.idsw) as f64 / m.gt as f64
            } else {
                0.0
            };
            let pairs = m.matches + m.idsw;
            m.motp = if pairs > 0 {
                self.distance_sum / pairs as f64
            } else {
                0.0
            };
            let idtp = self.id_true_positives() as f64;
            let denom = (m.gt + self.hyps) as f64;
            m.idf1 = if denom > 0.0 { 2.0 * idtp / denom } else { 0.0 };
        }
        m
    }

    /// Identity true positives under the best one-to-one assignment of ground-truth to hypothesis tracks.
    fn id_true_positives(&self) -> u64 {
        let mut gts: Vec<u64> = self.co.keys().map(|k| k.0).collect();
        let mut hyps: Vec<u64> = self.co.keys().map(|k| k.1).collect();
        gts.sort_unstable();
        gts.dedup();
        hyps.sort_unstable();
        hyps.dedup();
        let costs: Vec<Vec<f64>> = gts
            .iter()
            .map(|g| {
                hyps.iter()
                    .map(|h| -(self.co.get(&(*g, *h)).copied().unwrap_or(0) as f64))
                    .collect()
            })
            .collect();
        hungarian_assign(gts.len(), hyps.len(), |i, j| costs[i][j])
            .into_iter()
            .enumerate()
            .filter_map(|(i, j)| j.and_then(|j| self.co.get(&(gts[i], hyps[j])).copied()))
            .sum()
    }

    /// For each hypothesis track, the ground-truth track it overlapped in the most frames (ignored boxes
    /// included), to pair counted trusses with true ones.
    #[must_use]
    pub fn majority_gt(&self) -> HashMap<u64, u64> {
        let mut best: HashMap<u64, (u64, u64)> = HashMap::new();
        for (&(g, h), &n) in &self.co {
            let e = best.entry(h).or_insert((g, 0));
            if n > e.1 || (n == e.1 && g < e.0) {
                *e = (g, n);
            }
        }
        best.into_iter().map(|(h, (g, _))| (h, g)).collect()
    }
}

/// Counting accuracy of seed 000 eq. 8: `1 - |EC - AC| / AC`.
#[must_use]
pub fn count_accuracy(estimated: u64, actual: u64) -> f64 {
    if actual == 0 {
        return if estimated == 0 { 1.0 } else { 0.0 };
    }
    1.0 - (estimated as f64 - actual as f64).abs() / actual as f64
}

/// Coefficient of determination of estimates against truths (seed 000 eq. 9, `1 - SSE / SST` about the
/// identity line) and the least-squares slope of estimate on truth. `None` with fewer than two pairs or
/// no spread in the truths.
#[must_use]
pub fn r2_and_slope(pairs: &[(f64, f64)]) -> Option<(f64, f64)> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean_t = pairs.iter().map(|p| p.1).sum::<f64>() / n;
    let mean_e = pairs.iter().map(|p| p.0).sum::<f64>() / n;
    let sst: f64 = pairs.iter().map(|p| (p.1 - mean_t).powi(2)).sum();
    if sst <= 0.0 {
        return None;
    }
    let sse: f64 = pairs.iter().map(|p| (p.0 - p.1).powi(2)).sum();
    let cov: f64 = pairs.iter().map(|p| (p.0 - mean_e) * (p.1 - mean_t)).sum();
    Some((1.0 - sse / sst, cov / sst))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: f32) -> BBox {
        BBox::new(x, 0.0, x + 10.0, 10.0)
    }

    fn gt(id: u64, x: f32) -> GtObject {
        GtObject {
            id,
            bbox: b(x),
            consider: true,
        }
    }

    fn hyp(id: u64, x: f32) -> Hypothesis {
        Hypothesis { id, bbox: b(x) }
    }

    #[test]
    fn switch_miss_and_false_positive() {
        let mut ev = MotEvaluator::new(0.5);
        ev.update(&[gt(1, 0.0), gt(2, 100.0)], &[hyp(10, 0.0), hyp(20, 100.0)]);
        assert!(ev.missed().is_empty());
        // Hypothesis 30 takes over ground truth 1: a switch. Ground truth 2 is missed; 40 is spurious.
        ev.update(&[gt(1, 1.0), gt(2, 101.0)], &[hyp(30, 2.0), hyp(40, 300.0)]);
        assert_eq!(ev.missed(), [2]);
        let m = ev.result();
        assert_eq!((m.gt, m.matches, m.idsw, m.fn_, m.fp), (4, 2, 1, 1, 1));
        assert!((m.mota - (1.0 - 3.0 / 4.0)).abs() < 1e-12);
        // IDTP: 1<->10 (1 frame) and 2<->20 (1 frame); 30 cannot also take 1.
        assert!((m.idf1 - 2.0 * 2.0 / (4.0 + 4.0)).abs() < 1e-12);
        // MOTP: distances 0, 0 and 1 - 9/11 for the 1-pixel shift.
        assert!(
            (m.motp - (1.0 - 9.0 / 11.0) / 3.0).abs() < 1e-6,
            "motp {}",
            m.motp
        );
    }

    #[test]
    fn ignored_boxes_remove_their_hypotheses() {
        let mut ev = MotEvaluator::new(0.5);
        let ignored = GtObject {
            id: 5,
            bbox: b(200.0),
            consider: false,
        };
        ev.update(&[gt(1, 0.0), ignored], &[hyp(10, 0.0), hyp(11, 200.0)]);
        let m = ev.result();
        assert_eq!((m.gt, m.fp, m.fn_, m.matches), (1, 0, 0, 1));
        // Without a hypothesis on it, an ignored box costs nothing either, and is never missed.
        ev.update(&[ignored], &[]);
        assert_eq!(ev.result().fn_, 0);
        assert!(ev.missed().is_empty());
    }

    #[test]
    fn continuing_matches_win_over_better_overlaps() {
        // py-motmetrics keeps last frame's pair while it is within the threshold, even if another
        // hypothesis overlaps more.
        let mut ev = MotEvaluator::new(0.5);
        ev.update(&[gt(1, 0.0)], &[hyp(10, 0.0)]);
        ev.update(&[gt(1, 0.0)], &[hyp(10, 2.0), hyp(20, 0.0)]);
        let m = ev.result();
        assert_eq!((m.idsw, m.fp, m.matches), (0, 1, 2));
    }

    #[test]
    fn accuracy_and_r2() {
        assert!((count_accuracy(97, 100) - 0.97).abs() < 1e-12);
        assert!((count_accuracy(103, 100) - 0.97).abs() < 1e-12);
        let perfect = [(1.0, 1.0), (5.0, 5.0), (9.0, 9.0)];
        assert_eq!(r2_and_slope(&perfect), Some((1.0, 1.0)));
        let (r2, slope) = r2_and_slope(&[(2.0, 1.0), (6.0, 5.0), (10.0, 9.0)]).unwrap();
        assert!((slope - 1.0).abs() < 1e-12 && (r2 - (1.0 - 3.0 / 32.0)).abs() < 1e-12);
        assert_eq!(r2_and_slope(&[(1.0, 1.0)]), None);
    }
}
