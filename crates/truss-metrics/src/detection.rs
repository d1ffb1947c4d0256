//! Detection AP as pycocotools' `COCOeval` computes it for boxes with its default parameters: IoU thresholds
//! 0.50:0.05:0.95, 101-point interpolated precision, area range `all`, at most 100 detections per image
//! (and per class, when scoring one class), detections matched greedily in score order to the unmatched
//! ground truth of highest IoU. No crowd boxes (truss's labels have none), so nothing is ignored.
//!
//! Also what a validation reports beside AP: precision and recall of the detections given (IoU 0.5), and
//! the confusion of classes on boxes matched regardless of class.
//!
//! ```
//! use truss_core::BBox;
//! use truss_metrics::detection::{Dt, Gt, ImageBoxes, Selection, coco_ap};
//! let b = BBox::new(0.0, 0.0, 10.0, 10.0);
//! let image = ImageBoxes {
//!     gt: vec![Gt { class: 0, bbox: b }],
//!     dt: vec![Dt { class: 0, score: 0.9, bbox: b }],
//! };
//! let f = coco_ap(&[image], &Selection::Class(0));
//! // 1 within COCOeval's epsilon in the precision's denominator
//! assert!((f.ap50.unwrap_or(0.0) - 1.0).abs() < 1e-12 && (f.recall - 1.0).abs() < 1e-12);
//! ```

use truss_core::BBox;

/// COCOeval's `maxDets[-1]`: detections kept per image (per class when one class is scored), best first.
pub const MAX_DETS: usize = 100;

pub use crate::coco::{IOU_STEPS, RECALL_POINTS, iou_thresholds};

use crate::coco::{Scored, accumulate, coco_order, greedy_match};

/// The IoU at which precision, recall, AP50 and the confusion are measured (PASCAL VOC's, COCO's `AP50`).
pub const MATCH_IOU: f64 = 0.5;

/// A labelled (ground-truth) box of one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gt {
    /// The label class (index into the label names).
    pub class: usize,
    /// The box.
    pub bbox: BBox,
}

/// A detection of one image, its class already mapped onto the label classes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dt {
    /// The label class it claims.
    pub class: usize,
    /// The detector's score.
    pub score: f32,
    /// The box.
    pub bbox: BBox,
}

/// One image's labels and detections (in the order the detector gave them: ties in score keep it).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImageBoxes {
    /// Labelled boxes.
    pub gt: Vec<Gt>,
    /// Detections.
    pub dt: Vec<Dt>,
}

/// Which boxes are scored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Selection {
    /// One class: its labels against its detections (COCOeval per category).
    Class(usize),
    /// These classes merged into one, in this order (COCOeval with `useCats = 0`, whose boxes are grouped
    /// by category in category order): a detection of any of them may match a label of any of them.
    Agnostic(Vec<usize>),
}

impl Selection {
    /// The classes selected, in order.
    pub(crate) fn classes(&self) -> &[usize] {
        match self {
            Self::Class(c) => std::slice::from_ref(c),
            Self::Agnostic(cs) => cs,
        }
    }
}

/// The figures of one selection over a set of images.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ApFigures {
    /// AP at IoU 0.5; `None` without labels (COCOeval's -1).
    pub ap50: Option<f64>,
    /// AP averaged over IoU 0.50:0.05:0.95; `None` without labels.
    pub ap50_95: Option<f64>,
    /// Matched detections over all detections scored (IoU 0.5); 0 without detections.
    pub precision: f64,
    /// Matched labels over all labels (IoU 0.5); 0 without labels.
    pub recall: f64,
    /// Labels.
    pub labels: usize,
    /// Detections scored (at most [`MAX_DETS`] per image).
    pub detections: usize,
    /// Detections matched at IoU 0.5.
    pub true_positives: usize,
}

/// IoU as pycocotools' `maskUtils.iou` computes it for two non-crowd boxes (in `f64`).
#[must_use]
pub fn coco_iou(a: &BBox, b: &BBox) -> f64 {
    let (ax1, ay1, ax2, ay2) = (f64::from(a.x1), f64::from(a.y1), f64::from(a.x2), f64::from(a.y2));
    let (bx1, by1, bx2, by2) = (f64::from(b.x1), f64::from(b.y1), f64::from(b.x2), f64::from(b.y2));
    let w = ax2.min(bx2) - ax1.max(bx1);
    let h = ay2.min(by2) - ay1.max(by1);
    if w <= 0.0 || h <= 0.0 {
        return 0.0;
    }
    let inter = w * h;
    let union = (ax2 - ax1) * (ay2 - ay1) + (bx2 - bx1) * (by2 - by1) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// One image's boxes of a selection, in COCOeval's order, and its detections' matches.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImageMatch {
    /// Indices into the image's `gt`: the selected labels, grouped by class in selection order.
    pub gt: Vec<usize>,
    /// Indices into the image's `dt`: the selected detections, best score first (ties in selection
    /// order), at most [`MAX_DETS`].
    pub dt: Vec<usize>,
    /// For each IoU threshold ([`iou_thresholds`]) and each entry of `dt`, the position in `gt` of the
    /// label it matched.
    pub matches: Vec<Vec<Option<usize>>>,
}

/// Matches one image's detections of `select` to its labels, as COCOeval's `evaluateImg`.
///
/// Steps: 1. the selected labels and detections, grouped by class in selection order (each class in
/// input order); 2. detections sorted by score, best first (stable), the best [`MAX_DETS`] kept; 3. the
/// IoU of every pair; 4. per threshold, each detection in turn takes the unmatched label of highest IoU at
/// or above the threshold (of equal IoUs, the later label).
#[must_use]
pub fn match_image(image: &ImageBoxes, select: &Selection) -> ImageMatch {
    // 1–2. The selection in COCOeval's order, detections best score first, at most MAX_DETS.
    let classes = select.classes();
    let labels: Vec<(usize, bool)> = image.gt.iter().map(|g| (g.class, false)).collect();
    let dets: Vec<(usize, f64)> = image.dt.iter().map(|d| (d.class, f64::from(d.score))).collect();
    let (gt, dt) = coco_order(&labels, &dets, classes, MAX_DETS);
    // 3. IoUs, detection-major.
    let ious: Vec<Vec<f64>> = dt
        .iter()
        .map(|&d| {
            gt.iter()
                .map(|&g| coco_iou(&image.dt[d].bbox, &image.gt[g].bbox))
                .collect()
        })
        .collect();
    // 4. Greedy matching per threshold (no label is ignored).
    let ignore = vec![false; gt.len()];
    let matches = iou_thresholds()
        .iter()
        .map(|&t| greedy_match(&ious, &ignore, t))
        .collect();
    ImageMatch { gt, dt, matches }
}

/// AP50, AP50-95, precision and recall of `select` over `images`, as COCOeval's `evaluate` +
/// `accumulate` + `summarize` give them (images in the order given, like COCOeval's sorted image ids).
///
/// Steps: 1. match each image ([`match_image`]); 2. every image's kept detections together, best score
/// first (stable: image order, then each image's order); 3. per IoU threshold, cumulative true and false
/// positives give recall and precision at each detection; 4. precision made non-increasing from the end;
/// 5. sampled at the 101 recall thresholds (the first detection reaching each; 0 past the last), averaged;
/// 6. AP50 the first threshold's, AP50-95 the mean over thresholds; precision and recall at IoU 0.5.
#[must_use]
pub fn coco_ap(images: &[ImageBoxes], select: &Selection) -> ApFigures {
    // 1. Per image.
    let mut labels = 0usize;
    let mut scored: Vec<Scored> = Vec::new();
    for image in images {
        let m = match_image(image, select);
        labels += m.gt.len();
        for (k, &d) in m.dt.iter().enumerate() {
            let mut hit = [false; IOU_STEPS];
            for (h, per_t) in hit.iter_mut().zip(&m.matches) {
                *h = per_t[k].is_some();
            }
            scored.push(Scored {
                score: f64::from(image.dt[d].score),
                hit,
                ignored: [false; IOU_STEPS],
            });
        }
    }
    let true_positives = scored.iter().filter(|s| s.hit[0]).count();
    let mut f = ApFigures {
        labels,
        detections: scored.len(),
        true_positives,
        precision: if scored.is_empty() {
            0.0
        } else {
            true_positives as f64 / scored.len() as f64
        },
        recall: if labels == 0 {
            0.0
        } else {
            true_positives as f64 / labels as f64
        },
        ..ApFigures::default()
    };
    // 2.-5. COCOeval's accumulation; 6. the summaries.
    if let Some((ap, _)) = accumulate(scored, labels) {
        f.ap50 = Some(ap[0]);
        f.ap50_95 = Some(ap.iter().sum::<f64>() / IOU_STEPS as f64);
    }
    f
}

/// How labels and detections of `n` classes met at IoU 0.5 when matched regardless of class.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Confusion {
    /// `matched[label][detected]`: matched pairs by the label's class and the detection's class.
    pub matched: Vec<Vec<usize>>,
    /// Labels of each class that no detection matched.
    pub missed: Vec<usize>,
    /// Detections of each class that matched no label.
    pub spurious: Vec<usize>,
}

/// The confusion of the classes in `classes` over `images`: one class-agnostic match per image at IoU 0.5
/// ([`match_image`] with [`Selection::Agnostic`]), each pair counted by both classes. Classes are indexed
/// by their label index, so the tables have `n` rows and columns (`n` at least every class named).
#[must_use]
pub fn confusion(images: &[ImageBoxes], classes: &[usize], n: usize) -> Confusion {
    let n = classes.iter().map(|&c| c + 1).max().unwrap_or(0).max(n);
    let mut c = Confusion {
        matched: vec![vec![0; n]; n],
        missed: vec![0; n],
        spurious: vec![0; n],
    };
    let select = Selection::Agnostic(classes.to_vec());
    for image in images {
        let m = match_image(image, &select);
        let mut hit = vec![false; m.gt.len()];
        for (k, &d) in m.dt.iter().enumerate() {
            let class = image.dt[d].class;
            match m.matches[0][k] {
                Some(g) => {
                    hit[g] = true;
                    c.matched[image.gt[m.gt[g]].class][class] += 1;
                }
                None => c.spurious[class] += 1,
            }
        }
        for (g, _) in hit.iter().enumerate().filter(|(_, h)| !**h) {
            c.missed[image.gt[m.gt[g]].class] += 1;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gt(class: usize, x: f32) -> Gt {
        Gt {
            class,
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0),
        }
    }

    fn dt(class: usize, score: f32, x: f32) -> Dt {
        Dt {
            class,
            score,
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0),
        }
    }

    /// Two labels, three detections, worked by hand. Ranked: d1 (0.9) hits label A, d2 (0.8) is a false
    /// positive, d3 (0.7) hits label B. Precision at each: 1, 1/2, 2/3; recall: 1/2, 1/2, 1. The envelope
    /// makes it 1, 2/3, 2/3. Recall thresholds 0..0.50 (51 of them) take precision 1; 0.51..1 (50) take
    /// 2/3: AP = (51 + 50 * 2/3) / 101.
    #[test]
    fn closed_form_two_labels_three_detections() {
        let image = ImageBoxes {
            gt: vec![gt(0, 0.0), gt(0, 100.0)],
            dt: vec![dt(0, 0.9, 0.0), dt(0, 0.8, 50.0), dt(0, 0.7, 100.0)],
        };
        let f = coco_ap(std::slice::from_ref(&image), &Selection::Class(0));
        let eps = 1e-12;
        // COCOeval's epsilon in the precision denominator shifts values by ~1e-16 only.
        let expected = (51.0 + 50.0 * 2.0 / 3.0) / 101.0;
        assert!((f.ap50.unwrap_or(0.0) - expected).abs() < eps, "{f:?}");
        // Both hits are exact overlaps: the same at every threshold.
        assert!((f.ap50_95.unwrap_or(0.0) - expected).abs() < eps, "{f:?}");
        assert!((f.precision - 2.0 / 3.0).abs() < eps && (f.recall - 1.0).abs() < eps);
        assert_eq!((f.labels, f.detections, f.true_positives), (2, 3, 2));
    }

    /// A detection shifted by 2 px overlaps its label at IoU 8/12 = 0.667: a hit at thresholds 0.50..0.65
    /// (4 of 10), a miss above; with one label and one detection AP is 1 at those and 0 at the others.
    #[test]
    fn iou_thresholds_split_a_loose_box() {
        let image = ImageBoxes {
            gt: vec![gt(1, 0.0)],
            dt: vec![dt(1, 0.5, 2.0)],
        };
        let f = coco_ap(&[image], &Selection::Class(1));
        assert!((f.ap50.unwrap_or(0.0) - 1.0).abs() < 1e-12, "{f:?}");
        assert!((f.ap50_95.unwrap_or(0.0) - 0.4).abs() < 1e-12, "{f:?}");
    }

    #[test]
    fn no_labels_is_none_and_no_detections_is_zero() {
        let only_dt = ImageBoxes {
            gt: vec![],
            dt: vec![dt(0, 0.9, 0.0)],
        };
        let f = coco_ap(std::slice::from_ref(&only_dt), &Selection::Class(0));
        assert_eq!((f.ap50, f.ap50_95, f.precision), (None, None, 0.0));
        let only_gt = ImageBoxes {
            gt: vec![gt(0, 0.0)],
            dt: vec![],
        };
        let f = coco_ap(&[only_gt, only_dt], &Selection::Class(0));
        assert_eq!((f.ap50, f.recall, f.precision), (Some(0.0), 0.0, 0.0));
    }

    #[test]
    fn agnostic_matches_across_classes_and_confusion_counts_them() {
        // A mature label found as immature, an immature label missed, a spurious mature detection.
        let image = ImageBoxes {
            gt: vec![gt(1, 0.0), gt(0, 100.0)],
            dt: vec![dt(0, 0.9, 0.0), dt(1, 0.8, 300.0)],
        };
        let images = [image];
        let per_class = coco_ap(&images, &Selection::Class(1));
        assert_eq!((per_class.ap50, per_class.true_positives), (Some(0.0), 0));
        let any = coco_ap(&images, &Selection::Agnostic(vec![0, 1]));
        assert_eq!((any.true_positives, any.labels, any.detections), (1, 2, 2));
        let c = confusion(&images, &[0, 1], 2);
        assert_eq!(c.matched, vec![vec![0, 0], vec![1, 0]]);
        assert_eq!((c.missed, c.spurious), (vec![1, 0], vec![0, 1]));
    }

    #[test]
    fn at_most_max_dets_per_image_are_scored() {
        let mut image = ImageBoxes {
            gt: vec![gt(0, 0.0)],
            dt: (0..MAX_DETS)
                .map(|i| dt(0, 0.9, 1000.0 + 20.0 * i as f32))
                .collect(),
        };
        image.dt.push(dt(0, 0.1, 0.0));
        let f = coco_ap(&[image], &Selection::Class(0));
        assert_eq!((f.detections, f.true_positives, f.ap50), (MAX_DETS, 0, Some(0.0)));
    }
}
