//! What pycocotools' `COCOeval` does the same way for every `iouType`: the thresholds, the greedy match of
//! one image's detections to its ground truth (`evaluateImg`), and the precision–recall accumulation
//! (`accumulate`). [`crate::detection`] (boxes, IoU) and [`crate::keypoints`] (OKS) differ only in the
//! similarity they feed in and in which ground truth they ignore.

/// COCOeval's number of recall thresholds (`recThrs`: 0, 0.01, ..., 1).
pub const RECALL_POINTS: usize = 101;

/// COCOeval's number of similarity thresholds (`iouThrs`: 0.5, 0.55, ..., 0.95), used for IoU and OKS.
pub const IOU_STEPS: usize = 10;

/// numpy's `np.spacing(1)`, which COCOeval adds to precision's denominator (and OKS to the area).
pub(crate) const EPS: f64 = f64::EPSILON;

/// COCOeval caps a match's threshold just below 1 so that a perfect similarity still matches at 0.95.
const IOU_CAP: f64 = 1.0 - 1e-10;

/// COCOeval's thresholds, as `np.linspace(.5, .95, 10)` computes them (so a boundary similarity compares
/// the same way).
#[must_use]
pub fn iou_thresholds() -> [f64; IOU_STEPS] {
    let (start, stop) = (0.5_f64, 0.95_f64);
    let step = (stop - start) / (IOU_STEPS - 1) as f64;
    let mut t = [0.0; IOU_STEPS];
    for (i, v) in t.iter_mut().enumerate() {
        *v = i as f64 * step + start;
    }
    t[IOU_STEPS - 1] = stop;
    t
}

/// COCOeval's recall thresholds, as `np.linspace(0, 1, 101)` computes them.
pub(crate) fn recall_thresholds() -> [f64; RECALL_POINTS] {
    let step = 1.0 / (RECALL_POINTS - 1) as f64;
    let mut r = [0.0; RECALL_POINTS];
    for (i, v) in r.iter_mut().enumerate() {
        *v = i as f64 * step;
    }
    r[RECALL_POINTS - 1] = 1.0;
    r
}

/// COCOeval's `evaluateImg` order of one image's entries (positions into the inputs): the labels of
/// `classes` grouped by class in that order (each class in input order), ignored ones last; the detections
/// of `classes` grouped the same way, then best score first (stable), the best `max_dets` kept.
/// `labels[i]` is label `i`'s (class, ignored), `detections[i]` detection `i`'s (class, score).
pub(crate) fn coco_order(
    labels: &[(usize, bool)],
    detections: &[(usize, f64)],
    classes: &[usize],
    max_dets: usize,
) -> (Vec<usize>, Vec<usize>) {
    let pick = |class: usize| classes.iter().position(|&c| c == class);
    let mut gt: Vec<usize> = (0..labels.len())
        .filter(|&i| pick(labels[i].0).is_some())
        .collect();
    gt.sort_by_key(|&i| pick(labels[i].0));
    gt.sort_by_key(|&i| labels[i].1);
    let mut dt: Vec<usize> = (0..detections.len())
        .filter(|&i| pick(detections[i].0).is_some())
        .collect();
    dt.sort_by_key(|&i| pick(detections[i].0));
    dt.sort_by(|&a, &b| detections[b].1.total_cmp(&detections[a].1));
    dt.truncate(max_dets);
    (gt, dt)
}

/// COCOeval's greedy match of one image at one threshold (`evaluateImg`, no crowd ground truth).
///
/// `similarity[d][g]`: detection `d` (best score first) against ground truth `g` (ignored ones last,
/// as COCOeval sorts them). Each detection in turn takes the unmatched ground truth of highest
/// similarity at or above `threshold` (of equal ones, the later); once it holds a regular one it does
/// not look at ignored ones. Returns each detection's match.
pub(crate) fn greedy_match(
    similarity: &[Vec<f64>],
    gt_ignore: &[bool],
    threshold: f64,
) -> Vec<Option<usize>> {
    let mut taken = vec![false; gt_ignore.len()];
    similarity
        .iter()
        .map(|row| {
            let mut best = threshold.min(IOU_CAP);
            let mut m: Option<usize> = None;
            for (g, &s) in row.iter().enumerate() {
                if taken[g] {
                    continue;
                }
                if m.is_some_and(|m| !gt_ignore[m]) && gt_ignore[g] {
                    break;
                }
                if s < best {
                    continue;
                }
                best = s;
                m = Some(g);
            }
            if let Some(g) = m {
                taken[g] = true;
            }
            m
        })
        .collect()
}

/// One kept detection as `accumulate` sees it: its score and, per threshold, whether it matched and
/// whether it is ignored (matched to an ignored ground truth: neither true nor false positive).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Scored {
    /// The detection's score.
    pub score: f64,
    /// Per threshold: matched a ground truth.
    pub hit: [bool; IOU_STEPS],
    /// Per threshold: ignored.
    pub ignored: [bool; IOU_STEPS],
}

/// COCOeval's `accumulate` for one category and area range: AP and final recall per threshold, or
/// `None` when there is no regular ground truth (COCOeval's -1).
///
/// Steps: 1. every image's kept detections together (in image order), best score first (stable, as
/// numpy's mergesort); 2. per threshold, cumulative true and false positives (ignored ones count as
/// neither) give recall and precision at each detection; 3. precision made non-increasing from the end;
/// 4. sampled at the 101 recall thresholds (the first detection reaching each; 0 past the last), averaged.
pub(crate) fn accumulate(
    mut scored: Vec<Scored>,
    positives: usize,
) -> Option<([f64; IOU_STEPS], [f64; IOU_STEPS])> {
    if positives == 0 {
        return None;
    }
    // 1. Best first, stable.
    scored.sort_by(|a, b| b.score.total_cmp(&a.score));
    let recall_at = recall_thresholds();
    let (mut ap, mut recall) = ([0.0; IOU_STEPS], [0.0; IOU_STEPS]);
    let n = positives as f64;
    for t in 0..IOU_STEPS {
        // 2. Cumulative counts.
        let (mut tp, mut fp) = (0.0_f64, 0.0_f64);
        let mut rc = Vec::with_capacity(scored.len());
        let mut pr = Vec::with_capacity(scored.len());
        for s in &scored {
            if !s.ignored[t] {
                if s.hit[t] {
                    tp += 1.0;
                } else {
                    fp += 1.0;
                }
            }
            rc.push(tp / n);
            pr.push(tp / (fp + tp + EPS));
        }
        recall[t] = rc.last().copied().unwrap_or(0.0);
        // 3. The precision envelope.
        for i in (1..pr.len()).rev() {
            if pr[i] > pr[i - 1] {
                pr[i - 1] = pr[i];
            }
        }
        // 4. Sampled at the recall thresholds (np.searchsorted, side 'left').
        let sum: f64 = recall_at
            .iter()
            .map(|&r| pr.get(rc.partition_point(|&x| x < r)).copied().unwrap_or(0.0))
            .sum();
        ap[t] = sum / RECALL_POINTS as f64;
    }
    Some((ap, recall))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_are_numpys() {
        let t = iou_thresholds();
        assert_eq!(t[0], 0.5);
        assert_eq!(t[9], 0.95);
        // np.linspace(.5, .95, 10)[1] == 0.55 exactly in float64; [3] == 0.65 likewise.
        assert!((t[1] - 0.55).abs() < 1e-15 && (t[3] - 0.65).abs() < 1e-15);
        let r = recall_thresholds();
        assert_eq!((r[0], r[100]), (0.0, 1.0));
        assert_eq!(r[7], 7.0 * 0.01);
    }

    /// A detection that could take a regular or an ignored ground truth takes the regular one even when
    /// the ignored one is more similar; with only an ignored one left it takes that.
    #[test]
    fn regular_ground_truth_is_preferred_over_ignored() {
        let sim = vec![vec![0.6, 0.9], vec![0.0, 0.8]];
        let m = greedy_match(&sim, &[false, true], 0.5);
        assert_eq!(m, vec![Some(0), Some(1)]);
        // Of equal similarities, the later ground truth.
        assert_eq!(
            greedy_match(&[vec![0.7, 0.7]], &[false, false], 0.5),
            vec![Some(1)]
        );
    }

    /// Ignored detections hold their rank but count as neither. One label, ranked miss, ignored, hit:
    /// precision at the hit is 1/2 (1/3 were the ignored one a false positive; a true positive would
    /// make recall 2), so the envelope and AP are 1/2.
    #[test]
    fn ignored_detections_count_as_neither() {
        let mk = |score, hit, ignored| Scored {
            score,
            hit: [hit; IOU_STEPS],
            ignored: [ignored; IOU_STEPS],
        };
        let scored = vec![mk(0.7, true, false), mk(0.9, false, false), mk(0.8, true, true)];
        let (ap, rc) = accumulate(scored, 1).unwrap_or(([0.0; IOU_STEPS], [0.0; IOU_STEPS]));
        assert!(
            (ap[0] - 0.5).abs() < 1e-12 && (rc[0] - 1.0).abs() < 1e-12,
            "{ap:?}"
        );
        assert_eq!(accumulate(vec![mk(0.5, false, false)], 0), None);
    }
}
