//! Keypoint AP as pycocotools' `COCOeval(iouType='keypoints')` computes it, and PCK.
//!
//! **OKS** (COCO's object keypoint similarity) of a detection against a ground truth:
//! `OKS = Σ_i exp(−d_i² / (2 s² k_i²)) δ(v_i > 0) / Σ_i δ(v_i > 0)`, with `d_i` the pixel distance of
//! keypoint `i`, `s²` the ground truth's area, `k_i = 2σ_i` and `v_i` its COCO visibility (0 not labelled,
//! 1 labelled but hidden, 2 visible). A ground truth without a labelled keypoint is *ignored* (COCOeval's
//! `num_keypoints == 0`): a detection it absorbs is neither true nor false positive, and its OKS is the
//! distance of the keypoints outside the box grown by its size on every side, as COCOeval's `computeOks`.
//!
//! **AP** uses COCOeval's keypoint parameters: OKS thresholds 0.50:0.05:0.95, 101-point interpolated
//! precision, area range `all`, at most [`MAX_DETS`] (20) detections per image, greedy matching in score
//! order ([`crate::coco`], shared with [`crate::detection`]).
//!
//! **PCK@α** (percentage of correct keypoints): of the labelled keypoints of regular ground truth, the share
//! whose detection — the one COCOeval matched to it at OKS 0.5 — is within `α · L` pixels, `L` the longer
//! side of the ground-truth box (the fruit's size in the image, so the figure does not depend on range).
//!
//! ```
//! use truss_core::BBox;
//! use truss_metrics::detection::Selection;
//! use truss_metrics::keypoints::{ImageKeypoints, KeypointDt, KeypointGt, TOMATO_SIGMAS, keypoint_ap};
//! let kp = vec![[10.0, 5.0, 2.0], [20.0, 5.0, 2.0], [15.0, 30.0, 2.0], [5.0, 15.0, 2.0], [25.0, 15.0, 1.0]];
//! let image = ImageKeypoints {
//!     gt: vec![KeypointGt { class: 0, bbox: BBox::new(0.0, 0.0, 30.0, 30.0), area: 700.0, keypoints: kp.clone() }],
//!     dt: vec![KeypointDt { class: 0, score: 0.9, keypoints: kp }],
//! };
//! let f = keypoint_ap(&[image], &Selection::Class(0), &TOMATO_SIGMAS).unwrap();
//! assert!((f.ap50.unwrap_or(0.0) - 1.0).abs() < 1e-12);
//! ```

use truss_core::BBox;

use crate::coco::{EPS, IOU_STEPS, Scored, accumulate, coco_order, greedy_match, iou_thresholds};
use crate::detection::Selection;

pub use truss_core::{TOMATO_FLIP_IDX, TOMATO_KEYPOINT_NAMES, TOMATO_KEYPOINTS};

/// Per-keypoint OKS sigmas σ_i of the tomato keypoints, in [`TOMATO_KEYPOINT_NAMES`] order (P1, P2,
/// bottom, left and right side; [`truss_core::TomatoKeypoint`]).
///
/// COCO measured its 17 person sigmas as the spread of redundant human labels; no such study exists for
/// tomatoes, so each takes the COCO sigma of the most alike kind of point. The calyx points P1, P2 are
/// sharp junctions (green sepal on red or green skin), like COCO's ears: 0.035. The outline vertices
/// (bottom, sides) lie on a crisp edge but are defined only by where the outline is extreme, so they
/// slide along it: 0.05, between COCO's face points (0.025–0.035) and its soft body outlines (shoulders
/// 0.079, hips 0.107), which a rigid fruit's edge is sharper than. With `s²` the box area of a fruit of
/// diameter `D`, one keypoint scores 0.5 at `d = √(2 ln 2) · 2σ · D`: 0.082 D for the calyx points,
/// 0.118 D for the outline vertices (2.5 and 3.5 px on a 30 px fruit).
/// Stricter than ultralytics' own pose metric for custom keypoint sets ([`ULTRALYTICS_SIGMA`]).
pub const TOMATO_SIGMAS: [f64; TOMATO_KEYPOINTS] = [0.035, 0.035, 0.05, 0.05, 0.05];

/// The sigma ultralytics' pose validation uses for every keypoint of a set that is not COCO's 17 (`1 / K`:
/// 0.2 for five), with `s²` the box area × 0.53: the convention behind YOLO-pose papers' keypoint mAP, the
/// seed's 97.2% likely among them; about four times as lenient as [`TOMATO_SIGMAS`].
pub const ULTRALYTICS_SIGMA: f64 = 1.0 / TOMATO_KEYPOINTS as f64;

/// COCOeval's `maxDets` for keypoints: detections kept per image (per class when one class is scored).
pub const MAX_DETS: usize = 20;

/// COCOeval's area range `all` (`[0, 1e5²]`): a ground truth whose area is outside it is ignored.
pub const AREA_ALL: (f64, f64) = (0.0, 1e10);

/// The PCK tolerance as a share of the ground truth box's longer side (PCK@0.05, issue 22).
pub const PCK_ALPHA: f64 = 0.05;

/// A labelled object of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointGt {
    /// The label class (index into the label names).
    pub class: usize,
    /// Its box (COCO's `bbox`: used for PCK's normaliser and, when no keypoint is labelled, for OKS).
    pub bbox: BBox,
    /// Its area in square pixels: OKS's `s²` (COCO: the segment's area).
    pub area: f64,
    /// Its keypoints `[x, y, v]`: pixels, COCO visibility (0 not labelled, 1 hidden, 2 visible).
    pub keypoints: Vec<[f64; 3]>,
}

impl KeypointGt {
    /// Whether COCOeval ignores it: no labelled keypoint (`num_keypoints == 0`), or an area outside
    /// [`AREA_ALL`].
    #[must_use]
    pub fn ignored(&self) -> bool {
        !self.keypoints.iter().any(|k| k[2] > 0.0) || self.area < AREA_ALL.0 || self.area > AREA_ALL.1
    }
}

/// A detected object of one image, its class already mapped onto the label classes.
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointDt {
    /// The label class it claims.
    pub class: usize,
    /// The detector's score.
    pub score: f32,
    /// Its keypoints `[x, y, confidence]` in pixels; the confidence plays no part in OKS (as in COCO).
    pub keypoints: Vec<[f64; 3]>,
}

/// One image's labels and detections (detections in the order the detector gave them: ties keep it).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImageKeypoints {
    /// Labelled objects.
    pub gt: Vec<KeypointGt>,
    /// Detections.
    pub dt: Vec<KeypointDt>,
}

/// Input that keypoint metrics cannot score.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KeypointError {
    /// An object whose keypoint count is not the sigmas' count.
    #[error("image {image}: {what} {index} has {found} keypoints, the sigmas are for {expected}")]
    Count {
        /// "label" or "detection".
        what: &'static str,
        /// The image's position in the input.
        image: usize,
        /// The object's position in the image.
        index: usize,
        /// Keypoints it has.
        found: usize,
        /// Keypoints expected.
        expected: usize,
    },
    /// Sigmas that are empty, not finite or not positive.
    #[error("keypoint sigmas must be finite and positive, one per keypoint; got {sigmas:?}")]
    Sigmas {
        /// The sigmas given.
        sigmas: Vec<f64>,
    },
}

/// OKS of detected keypoints `dt` against `gt`, as COCOeval's `computeOks` (lengths as checked by
/// [`keypoint_ap`]; a shorter list is scored over the common keypoints).
#[must_use]
pub fn oks(gt: &KeypointGt, dt: &[[f64; 3]], sigmas: &[f64]) -> f64 {
    let labelled = gt.keypoints.iter().filter(|k| k[2] > 0.0).count();
    let (bx, by) = (f64::from(gt.bbox.x1), f64::from(gt.bbox.y1));
    let (bw, bh) = (f64::from(gt.bbox.width()), f64::from(gt.bbox.height()));
    let (x0, x1, y0, y1) = (bx - bw, bx + 2.0 * bw, by - bh, by + 2.0 * bh);
    let (mut sum, mut n) = (0.0, 0usize);
    for ((g, d), &sigma) in gt.keypoints.iter().zip(dt).zip(sigmas) {
        let (dx, dy) = if labelled > 0 {
            if g[2] <= 0.0 {
                continue;
            }
            (d[0] - g[0], d[1] - g[1])
        } else {
            // No labelled keypoint: the distance outside the grown box.
            (
                (x0 - d[0]).max(0.0) + (d[0] - x1).max(0.0),
                (y0 - d[1]).max(0.0) + (d[1] - y1).max(0.0),
            )
        };
        let var = (2.0 * sigma) * (2.0 * sigma);
        let e = (dx * dx + dy * dy) / var / (gt.area + EPS) / 2.0;
        sum += (-e).exp();
        n += 1;
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// One image's objects of a selection in COCOeval's order, their OKS and the matches.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KeypointMatch {
    /// Indices into the image's `gt`: the selected labels grouped by class in selection order, regular
    /// ones first and ignored ones last (COCOeval's order).
    pub gt: Vec<usize>,
    /// Whether each entry of `gt` is ignored ([`KeypointGt::ignored`]).
    pub gt_ignore: Vec<bool>,
    /// Indices into the image's `dt`: the selected detections, best score first (ties in selection
    /// order), at most the cap given ([`MAX_DETS`] in COCOeval).
    pub dt: Vec<usize>,
    /// `oks[d][g]` for the entries of `dt` and `gt`.
    pub oks: Vec<Vec<f64>>,
    /// Per OKS threshold ([`iou_thresholds`]) and entry of `dt`, the position in `gt` it matched.
    pub matches: Vec<Vec<Option<usize>>>,
}

/// Checks that every object of `images` has one keypoint per sigma and that the sigmas are usable.
fn check(images: &[ImageKeypoints], sigmas: &[f64]) -> Result<(), KeypointError> {
    if sigmas.is_empty() || sigmas.iter().any(|s| !s.is_finite() || *s <= 0.0) {
        return Err(KeypointError::Sigmas {
            sigmas: sigmas.to_vec(),
        });
    }
    let expected = sigmas.len();
    for (image, im) in images.iter().enumerate() {
        let gts = im
            .gt
            .iter()
            .enumerate()
            .map(|(i, g)| ("label", i, g.keypoints.len()));
        let dts = im
            .dt
            .iter()
            .enumerate()
            .map(|(i, d)| ("detection", i, d.keypoints.len()));
        if let Some((what, index, found)) = gts.chain(dts).find(|o| o.2 != expected) {
            return Err(KeypointError::Count {
                what,
                image,
                index,
                found,
                expected,
            });
        }
    }
    Ok(())
}

/// Matches one image's detections of `select` to its labels by OKS, as COCOeval's `evaluateImg`
/// (keypoint counts as checked by [`keypoint_ap`]).
///
/// Steps: 1. the selected labels and detections, grouped by class in selection order (each class in
/// input order), labels ignored last; 2. detections best score first (stable), the best [`MAX_DETS`]
/// kept; 3. the OKS of every pair; 4. per threshold, the greedy match (a detection takes a regular label
/// before an ignored one).
#[must_use]
pub fn match_keypoints(
    image: &ImageKeypoints,
    select: &Selection,
    sigmas: &[f64],
    max_dets: usize,
) -> KeypointMatch {
    // 1–2. The selection in COCOeval's order, detections best score first, at most `max_dets`.
    let classes = select.classes();
    let labels: Vec<(usize, bool)> = image.gt.iter().map(|g| (g.class, g.ignored())).collect();
    let dets: Vec<(usize, f64)> = image.dt.iter().map(|d| (d.class, f64::from(d.score))).collect();
    let (gt, dt) = coco_order(&labels, &dets, classes, max_dets);
    let gt_ignore: Vec<bool> = gt.iter().map(|&i| labels[i].1).collect();
    // 3. OKS, detection-major.
    let oks: Vec<Vec<f64>> = dt
        .iter()
        .map(|&d| {
            gt.iter()
                .map(|&g| oks(&image.gt[g], &image.dt[d].keypoints, sigmas))
                .collect()
        })
        .collect();
    // 4. Greedy matching per threshold.
    let matches = iou_thresholds()
        .iter()
        .map(|&t| greedy_match(&oks, &gt_ignore, t))
        .collect();
    KeypointMatch {
        gt,
        gt_ignore,
        dt,
        oks,
        matches,
    }
}

/// Keypoint AP of one selection over a set of images.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KeypointFigures {
    /// AP at OKS 0.5 (COCOeval `stats[1]`); `None` without regular labels (COCOeval's -1).
    pub ap50: Option<f64>,
    /// AP at OKS 0.75 (`stats[2]`).
    pub ap75: Option<f64>,
    /// AP averaged over OKS 0.50:0.05:0.95 (`stats[0]`).
    pub ap50_95: Option<f64>,
    /// Recall at OKS 0.5 (COCOeval's `recall`, the last detection's); 0 without regular labels.
    pub recall50: f64,
    /// Regular (scored) labels.
    pub labels: usize,
    /// Ignored labels (no labelled keypoint).
    pub ignored_labels: usize,
    /// Detections scored (at most [`MAX_DETS`] per image).
    pub detections: usize,
}

/// Keypoint AP of `select` over `images` with per-keypoint `sigmas` (e.g. [`TOMATO_SIGMAS`]), as
/// COCOeval's `evaluate` + `accumulate` + `summarize` with `iouType='keypoints'` (images in the order
/// given, like COCOeval's sorted image ids).
///
/// Steps: 1. check the keypoint counts; 2. match each image ([`match_keypoints`]), a detection matched to
/// an ignored label ignored at that threshold; 3. COCOeval's accumulation over every image's detections;
/// 4. AP50, AP75 and the mean over thresholds.
///
/// # Errors
/// [`KeypointError`] when an object's keypoint count differs from the sigmas' or a sigma is unusable.
pub fn keypoint_ap(
    images: &[ImageKeypoints],
    select: &Selection,
    sigmas: &[f64],
) -> Result<KeypointFigures, KeypointError> {
    keypoint_ap_capped(images, select, sigmas, MAX_DETS)
}

/// [`keypoint_ap`] with at most `max_dets` detections scored per image instead of COCOeval's
/// [`MAX_DETS`] (a picking frame can hold more fruit than COCO's people).
///
/// # Errors
/// As [`keypoint_ap`].
pub fn keypoint_ap_capped(
    images: &[ImageKeypoints],
    select: &Selection,
    sigmas: &[f64],
    max_dets: usize,
) -> Result<KeypointFigures, KeypointError> {
    // 1. Counts.
    check(images, sigmas)?;
    // 2. Per image.
    let mut f = KeypointFigures::default();
    let mut scored = Vec::new();
    for image in images {
        let m = match_keypoints(image, select, sigmas, max_dets);
        f.labels += m.gt_ignore.iter().filter(|i| !**i).count();
        f.ignored_labels += m.gt_ignore.iter().filter(|i| **i).count();
        for (k, &d) in m.dt.iter().enumerate() {
            let (mut hit, mut ignored) = ([false; IOU_STEPS], [false; IOU_STEPS]);
            for t in 0..IOU_STEPS {
                hit[t] = m.matches[t][k].is_some();
                ignored[t] = m.matches[t][k].is_some_and(|g| m.gt_ignore[g]);
            }
            scored.push(Scored {
                score: f64::from(image.dt[d].score),
                hit,
                ignored,
            });
        }
    }
    f.detections = scored.len();
    // 3. Accumulation; 4. the summaries.
    if let Some((ap, recall)) = accumulate(scored, f.labels) {
        f.ap50 = Some(ap[0]);
        f.ap75 = Some(ap[5]);
        f.ap50_95 = Some(ap.iter().sum::<f64>() / IOU_STEPS as f64);
        f.recall50 = recall[0];
    }
    Ok(f)
}

/// PCK of one selection over a set of images.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PckFigures {
    /// Correct keypoints over all labelled keypoints of regular labels (a missed fruit's count as wrong);
    /// 0 without any.
    pub pck: f64,
    /// Correct keypoints over the labelled keypoints of the labels a detection matched; 0 without any.
    pub pck_matched: f64,
    /// Keypoints within the tolerance.
    pub correct: usize,
    /// Labelled keypoints of regular labels.
    pub keypoints: usize,
    /// Labelled keypoints of matched labels.
    pub matched_keypoints: usize,
}

/// PCK@`alpha` of `select` over `images` (module docs: labelled keypoints of regular labels, each against
/// the detection COCOeval matched to its label at OKS 0.5, within `alpha` × the label box's longer side,
/// the boundary included).
///
/// # Errors
/// As [`keypoint_ap`].
pub fn pck(
    images: &[ImageKeypoints],
    select: &Selection,
    sigmas: &[f64],
    alpha: f64,
) -> Result<PckFigures, KeypointError> {
    pck_capped(images, select, sigmas, alpha, MAX_DETS)
}

/// [`pck`] with at most `max_dets` detections matched per image (as [`keypoint_ap_capped`]).
///
/// # Errors
/// As [`keypoint_ap`].
pub fn pck_capped(
    images: &[ImageKeypoints],
    select: &Selection,
    sigmas: &[f64],
    alpha: f64,
    max_dets: usize,
) -> Result<PckFigures, KeypointError> {
    check(images, sigmas)?;
    let mut f = PckFigures::default();
    for image in images {
        let m = match_keypoints(image, select, sigmas, max_dets);
        // The detection matched to each label at the first threshold (OKS 0.5).
        let mut matched: Vec<Option<usize>> = vec![None; m.gt.len()];
        for (k, g) in m.matches[0].iter().enumerate() {
            if let Some(g) = *g {
                matched[g] = Some(m.dt[k]);
            }
        }
        for (pos, &g) in m.gt.iter().enumerate().filter(|(pos, _)| !m.gt_ignore[*pos]) {
            let gt = &image.gt[g];
            let tolerance = alpha * f64::from(gt.bbox.width().max(gt.bbox.height()));
            let labelled: Vec<usize> = (0..gt.keypoints.len())
                .filter(|&i| gt.keypoints[i][2] > 0.0)
                .collect();
            f.keypoints += labelled.len();
            let Some(d) = matched[pos] else { continue };
            f.matched_keypoints += labelled.len();
            let dk = &image.dt[d].keypoints;
            f.correct += labelled
                .iter()
                .filter(|&&i| {
                    let (dx, dy) = (dk[i][0] - gt.keypoints[i][0], dk[i][1] - gt.keypoints[i][1]);
                    (dx * dx + dy * dy).sqrt() <= tolerance
                })
                .count();
        }
    }
    let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    f.pck = share(f.correct, f.keypoints);
    f.pck_matched = share(f.correct, f.matched_keypoints);
    Ok(f)
}

#[cfg(test)]
#[path = "keypoints_tests.rs"]
mod tests;
