//! The picking oracle for simulated runs (`truss sim --preset pick`): what a pose model and a pedicel
//! segmenter trained on the simulator's exports could give, from the run's picking truth — the fruit the
//! pose export labels, each with its box, maturity class and five keypoints jittered by a small share of
//! the box, a confidence by the keypoint's visibility; and one mask per pedicel from the pedicel label
//! image. Like the counting oracle (`truss_detect::OracleDetector`) it passes on nothing a model could not
//! see: no ids, no depths, no 3D points.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use truss_core::rng::{Rng, hash3};
use truss_core::{Class, Frame, TOMATO_KEYPOINTS};
use truss_io::pick_truth::{self, GtFrameKeypoints};
use truss_io::{BoxesReader, GtBox, gt_files, paths};
use truss_pick::{FruitDetection, Keypoint, PedicelMask};

use crate::PipelineError;
use crate::pick::{FruitFinder, PedicelFinder};

/// Confidence of a visible keypoint (COCO visibility 2): a trained model is sure of what it sees.
pub const VISIBLE_CONFIDENCE: f64 = 0.95;
/// Confidence of a keypoint hidden behind something (visibility 1): pose models still place occluded
/// keypoints, with a confidence above ultralytics' 0.5 drawing threshold when the fruit's shape implies
/// them.
pub const HIDDEN_CONFIDENCE: f64 = 0.7;
/// Confidence of a keypoint outside the image (visibility 0): below every threshold.
pub const OUTSIDE_CONFIDENCE: f64 = 0.05;
/// Default keypoint jitter: the standard deviation of each coordinate as a share of the box's longer side,
/// 0.015 (about 1 px on a 60 px close-up fruit; the radial error's mean, 1.9% of the box, is well inside
/// PCK@0.05's 5%).
pub const DEFAULT_KEYPOINT_JITTER: f64 = 0.015;
/// Score of a fruit detection: this plus [`SCORE_PER_VISIBILITY`] times its visible share (a model is
/// surer of a fruit it sees whole).
pub const BASE_SCORE: f32 = 0.5;
/// See [`BASE_SCORE`].
pub const SCORE_PER_VISIBILITY: f32 = 0.45;
/// Score of every oracle pedicel mask.
pub const PEDICEL_SCORE: f32 = 0.9;
/// Random stream of the keypoint jitter.
const STREAM_KEYPOINTS: u64 = 0x9_1C4;

/// How the picking oracle errs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OraclePickConfig {
    /// Standard deviation of each keypoint coordinate, as a share of the fruit box's longer side.
    pub keypoint_jitter: f64,
    /// Seed of the jitter.
    pub seed: u64,
}

impl Default for OraclePickConfig {
    fn default() -> Self {
        Self {
            keypoint_jitter: DEFAULT_KEYPOINT_JITTER,
            seed: 1,
        }
    }
}

/// Whether `run` holds the picking truth the oracle reads (`gt/keypoints.csv`, written by `truss sim
/// --preset pick`).
#[must_use]
pub fn has_pick_truth(run: &Path) -> bool {
    run.join(paths::GT_DIR)
        .join(pick_truth::files::TOMATO_KEYPOINTS)
        .is_file()
}

/// The message for a run without picking truth.
fn no_truth(run: &Path) -> PipelineError {
    PipelineError::Setting(format!(
        "{}: no picking truth (gt/{} is missing): without --pose-model, truss pick runs the oracle, which \
         needs a run of `truss sim --preset pick`",
        run.display(),
        pick_truth::files::TOMATO_KEYPOINTS
    ))
}

/// Whether the pose export labels a fruit box (`truss_sim::yolo`'s rule: visible share and size); the
/// others are neither labelled nor detected.
#[must_use]
pub fn labelled_fruit(b: &GtBox) -> bool {
    b.class.is_fruit()
        && b.visibility >= truss_sim::yolo::MIN_FRUIT_VISIBILITY
        && b.bbox.width() >= truss_sim::yolo::MIN_BOX_PX
        && b.bbox.height() >= truss_sim::yolo::MIN_BOX_PX
}

/// The pose export's class id and name of a fruit class.
fn class_of(c: Class) -> (usize, &'static str) {
    match c {
        Class::FruitMature => (0, Class::FruitMature.name()),
        _ => (1, Class::FruitImmature.name()),
    }
}

/// The oracle's fruit: a run's true keypoints, jittered.
pub struct OracleFruits {
    config: OraclePickConfig,
    keypoints: BTreeMap<(u64, u64), GtFrameKeypoints>,
    /// The labelled fruit boxes per frame, read at once so that frames can be asked for in any order.
    boxes: BTreeMap<u64, Vec<GtBox>>,
}

impl OracleFruits {
    /// Reads `run`'s keypoint truth and opens its boxes.
    ///
    /// # Errors
    /// A run without picking truth, or truth files that cannot be read.
    pub fn open(run: &Path, config: OraclePickConfig) -> Result<Self, PipelineError> {
        if !has_pick_truth(run) {
            return Err(no_truth(run));
        }
        let gt = run.join(paths::GT_DIR);
        let keypoints: BTreeMap<(u64, u64), GtFrameKeypoints> =
            pick_truth::read_keypoints(&gt.join(pick_truth::files::TOMATO_KEYPOINTS))?
                .into_iter()
                .map(|k| ((k.frame, k.fruit_id), k))
                .collect();
        let frames: std::collections::BTreeSet<u64> = keypoints.keys().map(|k| k.0).collect();
        let mut reader = BoxesReader::open(&gt.join(gt_files::BOXES))?;
        let mut boxes = BTreeMap::new();
        for frame in frames {
            let mut b = Vec::new();
            reader.boxes_for(frame, &mut b)?;
            b.retain(labelled_fruit);
            boxes.insert(frame, b);
        }
        Ok(Self {
            config,
            keypoints,
            boxes,
        })
    }
}

impl FruitFinder for OracleFruits {
    /// Steps: 1. the frame's fruit boxes the pose export labels; 2. each with its true keypoints; 3. each
    /// keypoint jittered, with a confidence by its visibility.
    fn fruits(&mut self, frame: &Frame, out: &mut Vec<FruitDetection>) -> Result<(), PipelineError> {
        // 1. Labelled fruit boxes.
        for b in self.boxes.get(&frame.index).map_or(&[][..], Vec::as_slice) {
            // 2. Their keypoints.
            let Some(truth) = self.keypoints.get(&(frame.index, b.id)) else {
                continue;
            };
            // 3. Jitter and confidence.
            let mut rng = Rng::new(hash3(self.config.seed, frame.index, b.id), STREAM_KEYPOINTS);
            let sigma = self.config.keypoint_jitter * f64::from(b.bbox.width().max(b.bbox.height()));
            let keypoints: Vec<Keypoint> = truth
                .keypoints
                .iter()
                .map(|k| Keypoint {
                    x: k.u + sigma * rng.normal(),
                    y: k.v + sigma * rng.normal(),
                    confidence: match k.visibility {
                        2 => VISIBLE_CONFIDENCE,
                        1 => HIDDEN_CONFIDENCE,
                        _ => OUTSIDE_CONFIDENCE,
                    },
                })
                .collect();
            debug_assert_eq!(keypoints.len(), TOMATO_KEYPOINTS);
            let (class_id, class) = class_of(b.class);
            out.push(FruitDetection {
                class_id,
                class: class.to_owned(),
                score: BASE_SCORE + SCORE_PER_VISIBILITY * b.visibility.clamp(0.0, 1.0),
                bbox: b.bbox,
                keypoints,
            });
        }
        Ok(())
    }
}

/// The oracle's pedicels: one mask per pedicel seen in the label image with at least the seg export's
/// [`truss_sim::yolo_pick::MIN_PEDICEL_PX`] pixels.
pub struct OraclePedicels {
    gt: PathBuf,
}

impl OraclePedicels {
    /// The pedicel images of `run`.
    ///
    /// # Errors
    /// A run without picking truth.
    pub fn open(run: &Path) -> Result<Self, PipelineError> {
        if !has_pick_truth(run) {
            return Err(no_truth(run));
        }
        Ok(Self {
            gt: run.join(paths::GT_DIR),
        })
    }
}

impl PedicelFinder for OraclePedicels {
    /// Steps: 1. read the frame's pedicel label image; 2. group its pixels by pedicel; 3. each large enough
    /// as a mask cropped to its rectangle (in the order of the label values, which says nothing a model
    /// could not see).
    fn pedicels(&mut self, frame: &Frame, out: &mut Vec<PedicelMask>) -> Result<(), PipelineError> {
        // 1. The label image.
        let path = pick_truth::pedicel_image_path(&self.gt, frame.index);
        let (w, _, ids) = pick_truth::read_pedicel_image(&path)?;
        // 2. Pixels by pedicel.
        let mut by_id: BTreeMap<u16, Vec<usize>> = BTreeMap::new();
        for (i, &id) in ids.iter().enumerate().filter(|(_, id)| **id > 0) {
            by_id.entry(id).or_default().push(i);
        }
        // 3. Masks.
        let w = w as usize;
        for pixels in by_id.values() {
            if pixels.len() < truss_sim::yolo_pick::MIN_PEDICEL_PX {
                continue;
            }
            let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
            for &i in pixels {
                let (x, y) = (i % w, i / w);
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
            let (mw, mh) = (x1 - x0 + 1, y1 - y0 + 1);
            let mut bits = vec![false; mw * mh];
            for &i in pixels {
                bits[(i / w - y0) * mw + (i % w - x0)] = true;
            }
            out.push(PedicelMask {
                score: PEDICEL_SCORE,
                x: x0 as i64,
                y: y0 as i64,
                width: mw,
                height: mh,
                bits,
            });
        }
        Ok(())
    }
}
