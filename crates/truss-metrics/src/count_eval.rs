//! Scoring a count against ground truth (`truss eval`): CLEAR-MOT of the truss tracks, counting accuracy
//! of trusses and of mature / immature fruit (seed 000 eq. 8), R² and slope of per-truss fruit counts
//! (eq. 9), and, given the detections the count ran on, whose its misses are. Everything is scored in
//! memory: the caller reads the files once.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use truss_core::TupleRow;

use crate::{
    CLEAR_MOT_MIN_IOU, GtObject, Hypothesis, MotEvaluator, MotMetrics, count_accuracy, r2_and_slope,
};

/// Boxes of a sequence by 1-based MOT frame.
pub type BoxesByFrame<T> = BTreeMap<u64, Vec<T>>;

/// The ground truth a count is scored against.
#[derive(Debug, Clone, Default)]
pub struct CountTruth {
    /// The target ridge's truss boxes per MOT frame (1-based), MOTChallenge `consider` flags included.
    pub boxes: BoxesByFrame<GtObject>,
    /// Every truss's true (mature, immature) fruit, by ground-truth id.
    pub fruit: BTreeMap<u64, (u32, u32)>,
    /// Frames in the run, those with nothing in them included.
    pub frames: u64,
    /// The band of box-centre x (pixels, inclusive) a truss must pass through in some frame to be scored:
    /// a truss that never reaches the middle of the view is not on the stretch driven (seed 000's edge
    /// gate band).
    pub scored_band_px: (f64, f64),
}

/// How a count's misses (FN) split between the detector and the tracker.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MissSplit {
    /// Misses where the detections held no truss box of the truss's own (one-to-one at CLEAR-MOT's IoU,
    /// with MOTChallenge's ignored boxes): no tracker reporting detected boxes could have hit them.
    pub detector: u64,
    /// Misses where they held one: the tracker lost or never started the truss.
    pub tracker: u64,
}

/// The figures of `truss eval`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountEvaluation {
    /// Tracking metrics.
    pub mot: MotMetrics,
    /// Ground-truth trusses (box centre inside the scored band in at least one frame).
    pub gt_trusses: u64,
    /// Their mature fruit.
    pub gt_mature: u64,
    /// Their immature fruit.
    pub gt_immature: u64,
    /// Counted trusses.
    pub trusses: u64,
    /// Counted mature fruit.
    pub mature: u64,
    /// Counted immature fruit.
    pub immature: u64,
    /// Truss count accuracy.
    pub truss_acc: f64,
    /// Mature fruit accuracy.
    pub mature_acc: f64,
    /// Immature fruit accuracy.
    pub immature_acc: f64,
    /// R² of per-truss fruit counts (0 when undefined).
    pub fruit_r2: f64,
    /// Slope of per-truss fruit counts (0 when undefined).
    pub fruit_slope: f64,
    /// With the detections the count ran on: whose its misses are.
    pub misses: Option<MissSplit>,
}

/// Scores a count: its tracks (per MOT frame), its counted trusses, and optionally the truss detections
/// it ran on (per MOT frame, each box a hypothesis with an id of its own).
///
/// Steps:
/// 1. Every frame holding ground truth or a track is scored by CLEAR-MOT; ground-truth trusses whose box
///    centre enters the scored band are the trusses to count.
/// 2. With detections, a second evaluator scores them on the same ground truth, and each miss of the count
///    is the detector's when the detections missed that truss too, else the tracker's.
/// 3. Counting accuracy of trusses and fruit against the trusses to count.
/// 4. R² and slope of each counted truss's fruit against its majority ground-truth truss's.
#[must_use]
pub fn evaluate_count(
    truth: &CountTruth,
    tracks: &BoxesByFrame<Hypothesis>,
    counted: &[TupleRow],
    detections: Option<&BoxesByFrame<Hypothesis>>,
) -> CountEvaluation {
    // 1. CLEAR-MOT over the frames, and the trusses to count.
    let mut ev = MotEvaluator::new(CLEAR_MOT_MIN_IOU);
    let mut det_ev = detections.map(|d| (d, MotEvaluator::new(CLEAR_MOT_MIN_IOU), MissSplit::default()));
    let frames: BTreeSet<u64> = truth.boxes.keys().chain(tracks.keys()).copied().collect();
    let (lo, hi) = truth.scored_band_px;
    let mut scored = BTreeSet::new();
    for f in frames {
        let g = truth.boxes.get(&f).map_or(&[][..], Vec::as_slice);
        scored.extend(
            g.iter()
                .filter(|o| (lo..=hi).contains(&f64::from(o.bbox.center().0)))
                .map(|o| o.id),
        );
        ev.update(g, tracks.get(&f).map_or(&[][..], Vec::as_slice));
        // 2. The detections' misses, frame by frame.
        if let Some((dets, det_ev, split)) = &mut det_ev {
            det_ev.update(g, dets.get(&f).map_or(&[][..], Vec::as_slice));
            for id in ev.missed() {
                if det_ev.missed().contains(id) {
                    split.detector += 1;
                } else {
                    split.tracker += 1;
                }
            }
        }
    }
    let mut mot = ev.result();
    mot.frames = truth.frames;
    // 3. Counting accuracy.
    let (gt_mature, gt_immature) = scored
        .iter()
        .filter_map(|id| truth.fruit.get(id))
        .fold((0, 0), |a, t| (a.0 + u64::from(t.0), a.1 + u64::from(t.1)));
    let by_id: BTreeMap<u64, (u32, u32)> = counted.iter().map(|t| (t.id, (t.mature, t.immature))).collect();
    let (mature, immature) = by_id
        .values()
        .fold((0, 0), |a, c| (a.0 + u64::from(c.0), a.1 + u64::from(c.1)));
    // 4. Per-truss fruit counts against the truss each track followed most.
    let majority = ev.majority_gt();
    let pairs: Vec<(f64, f64)> = by_id
        .iter()
        .filter_map(|(id, c)| {
            let g = truth.fruit.get(majority.get(id)?)?;
            Some((f64::from(c.0 + c.1), f64::from(g.0 + g.1)))
        })
        .collect();
    let (fruit_r2, fruit_slope) = r2_and_slope(&pairs).unwrap_or((0.0, 0.0));
    let gt_trusses = scored.len() as u64;
    let trusses = by_id.len() as u64;
    CountEvaluation {
        mot,
        gt_trusses,
        gt_mature,
        gt_immature,
        trusses,
        mature,
        immature,
        truss_acc: count_accuracy(trusses, gt_trusses),
        mature_acc: count_accuracy(mature, gt_mature),
        immature_acc: count_accuracy(immature, gt_immature),
        fruit_r2,
        fruit_slope,
        misses: det_ev.map(|(.., split)| split),
    }
}

impl CountEvaluation {
    /// The one-line JSON object of `truss eval --json` (figures to 4 decimals).
    #[must_use]
    pub fn json(&self) -> String {
        let m = &self.mot;
        let misses = self.misses.map_or(String::new(), |s| {
            format!(", \"fn_detector\": {}, \"fn_tracker\": {}", s.detector, s.tracker)
        });
        format!(
            "{{\"mota\": {:.4}, \"motp\": {:.4}, \"idf1\": {:.4}, \"fp\": {}, \"fn\": {}, \"idsw\": {}, \"truss_acc\": {:.4}, \
             \"mature_acc\": {:.4}, \"immature_acc\": {:.4}, \"fruit_r2\": {:.4}, \"fruit_slope\": {:.4}, \"frames\": {}, \"gt\": {}, \
             \"trusses\": {}, \"gt_trusses\": {}, \"mature\": {}, \"gt_mature\": {}, \"immature\": {}, \"gt_immature\": {}{misses}}}",
            m.mota,
            m.motp,
            m.idf1,
            m.fp,
            m.fn_,
            m.idsw,
            self.truss_acc,
            self.mature_acc,
            self.immature_acc,
            self.fruit_r2,
            self.fruit_slope,
            m.frames,
            m.gt,
            self.trusses,
            self.gt_trusses,
            self.mature,
            self.gt_mature,
            self.immature,
            self.gt_immature
        )
    }

    /// Seed 000's Tables 2–4 for this evaluation, as Markdown.
    #[must_use]
    pub fn tables(&self) -> String {
        let m = &self.mot;
        let mut s = String::new();
        let _ = writeln!(s, "| frames | GT | FN | FP | IDSW | MOTA | MOTP | IDF1 |");
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|---:|");
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} |",
            m.frames, m.gt, m.fn_, m.fp, m.idsw, m.mota, m.motp, m.idf1
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "| | ground truth | counted | ACC |");
        let _ = writeln!(s, "|---|---:|---:|---:|");
        for (name, gt, counted, acc) in [
            ("trusses", self.gt_trusses, self.trusses, self.truss_acc),
            ("mature fruit", self.gt_mature, self.mature, self.mature_acc),
            (
                "immature fruit",
                self.gt_immature,
                self.immature,
                self.immature_acc,
            ),
        ] {
            let _ = writeln!(s, "| {name} | {gt} | {counted} | {:.2}% |", 100.0 * acc);
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "per-truss fruit counts: R² {:.3}, slope {:.3}",
            self.fruit_r2, self.fruit_slope
        );
        if let Some(split) = self.misses {
            let _ = writeln!(
                s,
                "misses (FN {}): {} where the detections held no truss box of the truss's own (the detector's), \
                 {} where they held one (the tracker's)",
                m.fn_, split.detector, split.tracker
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::BBox;

    fn row(id: u64, mature: u32, immature: u32) -> TupleRow {
        TupleRow {
            frame: 0,
            id,
            x_px: 0.0,
            y_px: 0.0,
            x_m: 0.0,
            y_m: 0.0,
            w_px: 0.0,
            h_px: 0.0,
            w_m: 0.0,
            h_m: 0.0,
            mature,
            immature,
            depth_m: 0.5,
            odometry_m: 0.0,
        }
    }

    /// Two true trusses over three frames; the count tracks the first only, and the detections saw the
    /// second in frame 3, so two of its three misses are the detector's and one the tracker's.
    #[test]
    fn a_count_is_scored_and_its_misses_split() {
        let a = BBox::new(100.0, 100.0, 200.0, 200.0);
        let b = BBox::new(400.0, 100.0, 500.0, 200.0);
        let gt = |id, bbox| GtObject {
            id,
            bbox,
            consider: true,
        };
        let truth = CountTruth {
            boxes: (1..=3).map(|f| (f, vec![gt(1, a), gt(2, b)])).collect(),
            fruit: [(1, (2, 3)), (2, (1, 1))].into_iter().collect(),
            frames: 4,
            scored_band_px: (0.0, 1000.0),
        };
        let tracks = (1..=3)
            .map(|f| (f, vec![Hypothesis { id: 7, bbox: a }]))
            .collect();
        let dets: BoxesByFrame<Hypothesis> =
            [(3, vec![Hypothesis { id: 100, bbox: b }])].into_iter().collect();
        let e = evaluate_count(&truth, &tracks, &[row(7, 2, 2)], Some(&dets));
        assert_eq!((e.mot.frames, e.mot.gt, e.mot.fn_, e.mot.fp), (4, 6, 3, 0));
        assert_eq!((e.gt_trusses, e.trusses), (2, 1));
        assert_eq!((e.gt_mature, e.gt_immature, e.mature, e.immature), (3, 4, 2, 2));
        assert_eq!(
            e.misses,
            Some(MissSplit {
                detector: 2,
                tracker: 1
            })
        );
        assert!((e.truss_acc - count_accuracy(1, 2)).abs() < 1e-12);
        assert!(e.tables().contains("| trusses | 2 | 1 |"), "{}", e.tables());
        assert!(
            e.json().ends_with("\"fn_detector\": 2, \"fn_tracker\": 1}"),
            "{}",
            e.json()
        );
    }

    #[test]
    fn trusses_outside_the_band_are_not_counted_as_truth() {
        let a = BBox::new(0.0, 0.0, 10.0, 10.0);
        let truth = CountTruth {
            boxes: [(
                1,
                vec![GtObject {
                    id: 1,
                    bbox: a,
                    consider: true,
                }],
            )]
            .into_iter()
            .collect(),
            fruit: [(1, (5, 5))].into_iter().collect(),
            frames: 1,
            scored_band_px: (100.0, 200.0),
        };
        let e = evaluate_count(&truth, &BTreeMap::new(), &[], None);
        assert_eq!((e.gt_trusses, e.gt_mature, e.mot.fn_), (0, 0, 1));
        assert_eq!(e.misses, None);
    }
}
