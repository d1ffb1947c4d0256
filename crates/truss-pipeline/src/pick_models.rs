//! Ultralytics pose and seg ONNX models as `truss pick`'s finders: the checks that a model fits, its
//! objects as fruit with five keypoints or as pedicel masks, and test-time mirroring of the pose model.

use std::path::Path;

use truss_core::{Frame, TOMATO_FLIP_IDX, TOMATO_KEYPOINT_NAMES, TOMATO_KEYPOINTS};
use truss_detect::yolo::{Layout, YoloModel, YoloObject, names_preview};
use truss_pick::{FruitDetection, Keypoint, PedicelMask};

use crate::PipelineError;
use crate::pick::{FruitFinder, PedicelFinder};
use crate::pick_refine::KeypointRefiner;

/// Class names (any case, as a part of the name) a segmentation model's pedicel class goes by: the
/// botanical names of a fruit's stem (pedicel; peduncle, used loosely for it in the picking literature)
/// and the plain one (stem).
pub const PEDICEL_NAMES: [&str; 3] = ["pedicel", "peduncle", "stem"];

/// The message for a pose model whose objects carry `found` keypoints.
fn keypoint_count_message(found: usize) -> String {
    format!(
        "pose model gives {found} keypoints; truss needs {TOMATO_KEYPOINTS} ({})",
        TOMATO_KEYPOINT_NAMES.join(", ")
    )
}

/// Checks that `model` (loaded from `path`) is a pose model with seed 001's five keypoints.
///
/// # Errors
/// [`PipelineError::Setting`]: a model of another layout (no keypoints), or a keypoint count other than
/// five.
pub fn check_pose_model(model: &YoloModel, path: &Path) -> Result<(), PipelineError> {
    match model.layout() {
        Layout::Pose { keypoints, .. } if keypoints == TOMATO_KEYPOINTS => Ok(()),
        Layout::Pose { keypoints, .. } => Err(PipelineError::Setting(format!(
            "{}: {}",
            path.display(),
            keypoint_count_message(keypoints)
        ))),
        other => Err(PipelineError::Setting(format!(
            "{}: the pose model gives no keypoints (its outputs are the {} layout); truss pick needs an \
             ultralytics pose model with {TOMATO_KEYPOINTS} keypoints ({})",
            path.display(),
            layout_name(other),
            TOMATO_KEYPOINT_NAMES.join(", ")
        ))),
    }
}

/// The name of a layout in messages.
fn layout_name(layout: Layout) -> &'static str {
    match layout {
        Layout::Detect { .. } => "detect",
        Layout::V5 { .. } => "YOLOv5 detect",
        Layout::Pose { .. } => "pose",
        Layout::Seg { .. } => "seg",
    }
}

/// The first class of `names` that names a pedicel ([`PEDICEL_NAMES`], any case), if any.
#[must_use]
pub fn pedicel_class(names: &[String]) -> Option<usize> {
    names.iter().position(|n| {
        let n = n.to_ascii_lowercase();
        PEDICEL_NAMES.iter().any(|p| n.contains(p))
    })
}

/// Checks that `model` (loaded from `path`) is a segmentation model with a pedicel class, and returns
/// that class's id.
///
/// # Errors
/// [`PipelineError::Setting`]: a model of another layout (no masks), or no class named like a pedicel.
pub fn check_seg_model(model: &YoloModel, path: &Path) -> Result<usize, PipelineError> {
    if !matches!(model.layout(), Layout::Seg { .. }) {
        return Err(PipelineError::Setting(format!(
            "{}: the seg model gives no masks (its outputs are the {} layout); truss pick needs an ultralytics \
             seg model with a pedicel class",
            path.display(),
            layout_name(model.layout())
        )));
    }
    pedicel_class(model.names()).ok_or_else(|| {
        PipelineError::Setting(format!(
            "{}: the seg model has no class named like pedicel, peduncle or stem (its classes: {}); give \
             --seg-names to rename them",
            path.display(),
            names_preview(model.names())
        ))
    })
}

/// A pose model's objects as fruit: class, score, box and the five keypoints, each keypoint's confidence
/// the model's visibility (1 for models without one).
///
/// # Errors
/// [`PipelineError::Setting`] when an object's keypoint count is not five.
pub fn fruit_detections(
    objects: &[YoloObject],
    names: &[String],
) -> Result<Vec<FruitDetection>, PipelineError> {
    objects
        .iter()
        .map(|o| {
            if o.keypoints.len() != TOMATO_KEYPOINTS {
                return Err(PipelineError::Setting(keypoint_count_message(o.keypoints.len())));
            }
            Ok(FruitDetection {
                class_id: o.class_id,
                class: names
                    .get(o.class_id)
                    .cloned()
                    .unwrap_or_else(|| format!("class{}", o.class_id)),
                score: o.score,
                bbox: o.bbox,
                keypoints: o
                    .keypoints
                    .iter()
                    .map(|k| Keypoint {
                        x: f64::from(k.x),
                        y: f64::from(k.y),
                        confidence: f64::from(k.visibility),
                    })
                    .collect(),
            })
        })
        .collect()
}

/// A segmentation model's objects of class `pedicel_class` as pedicel masks (objects without a mask are
/// skipped).
#[must_use]
pub fn pedicel_masks(objects: &[YoloObject], pedicel_class: usize) -> Vec<PedicelMask> {
    objects
        .iter()
        .filter(|o| o.class_id == pedicel_class)
        .filter_map(|o| {
            let m = o.mask.as_ref()?;
            Some(PedicelMask {
                score: o.score,
                x: m.x,
                y: m.y,
                width: m.width,
                height: m.height,
                bits: m.bits.clone(),
            })
        })
        .collect()
}

/// An ultralytics pose model as a [`FruitFinder`].
pub struct PoseModel {
    model: YoloModel,
    /// Whether the model also runs on the mirrored frame ([`merge_mirrored`]).
    mirror: bool,
    objects: Vec<YoloObject>,
    mirrored: Vec<YoloObject>,
    /// Places each fruit's keypoints again from a crop around it, after the mirror's average.
    refiner: Option<KeypointRefiner>,
}

/// A fruit of the mirrored frame is the same as one of the frame when their boxes overlap by more than
/// this IoU (NMS's usual 0.5: two boxes of one fruit overlap more, two neighbours less).
const MIRROR_MATCH_IOU: f32 = 0.5;

impl PoseModel {
    /// Wraps `model` (loaded from `path`, named in errors); with `mirror`, each frame is also run mirrored
    /// and the two views' fruit averaged.
    ///
    /// # Errors
    /// As [`check_pose_model`].
    pub fn new(model: YoloModel, path: &Path, mirror: bool) -> Result<Self, PipelineError> {
        check_pose_model(&model, path)?;
        Ok(Self {
            model,
            mirror,
            objects: Vec::new(),
            mirrored: Vec::new(),
            refiner: None,
        })
    }

    /// The pose model with `refiner` placing each fruit's keypoints again.
    #[must_use]
    pub fn with_refiner(mut self, refiner: Option<KeypointRefiner>) -> Self {
        self.refiner = refiner;
        self
    }
}

impl FruitFinder for PoseModel {
    fn fruits(&mut self, frame: &Frame, out: &mut Vec<FruitDetection>) -> Result<(), PipelineError> {
        run_model(&mut self.model, frame, &mut self.objects)?;
        if self.mirror {
            let mirrored = Frame {
                rgb: mirror_image(&frame.rgb),
                depth: None,
                ..*frame
            };
            run_model(&mut self.model, &mirrored, &mut self.mirrored)?;
            merge_mirrored(&mut self.objects, &mut self.mirrored, frame.rgb.width());
        }
        if let Some(r) = &mut self.refiner {
            r.refine(&frame.rgb, frame.depth.as_ref(), &mut self.objects)?;
        }
        out.extend(fruit_detections(&self.objects, self.model.names())?);
        Ok(())
    }
}

/// `rgb` mirrored left to right.
fn mirror_image(rgb: &truss_core::RgbImage) -> truss_core::RgbImage {
    let w = rgb.width() as usize;
    let mut data = rgb.as_bytes().to_vec();
    for row in data.chunks_exact_mut(3 * w.max(1)) {
        for x in 0..w / 2 {
            for c in 0..3 {
                row.swap(3 * x + c, 3 * (w - 1 - x) + c);
            }
        }
    }
    truss_core::RgbImage::new(rgb.width(), rgb.height(), data)
        .unwrap_or_else(|_| unreachable!("the same size as rgb"))
}

/// Test-time mirroring (ultralytics' `augment`, its flip half): the fruit found in the mirrored frame, its
/// boxes and keypoints mirrored back over an image `width` wide (pixel-centre frame) and the keypoints
/// re-ordered by [`TOMATO_FLIP_IDX`] (the left calyx point of the mirror is the right one), are averaged
/// into the frame's fruit they overlap by more than [`MIRROR_MATCH_IOU`] (box, score, keypoints and their
/// confidences); fruit seen in one view only stay as they are. Averaging two looks halves the variance
/// of the keypoints' independent errors.
pub fn merge_mirrored(objects: &mut [YoloObject], mirrored: &mut [YoloObject], width: u32) {
    let last = width.saturating_sub(1) as f32;
    // 1. The mirrored view's fruit, back in the frame.
    for o in mirrored.iter_mut() {
        o.bbox = truss_core::BBox::new(last - o.bbox.x2, o.bbox.y1, last - o.bbox.x1, o.bbox.y2);
        if o.keypoints.len() == TOMATO_KEYPOINTS {
            let k = o.keypoints.clone();
            for (slot, &from) in o.keypoints.iter_mut().zip(TOMATO_FLIP_IDX.iter()) {
                *slot = k[from];
                slot.x = last - k[from].x;
            }
        }
    }
    // 2. Each fruit with the mirrored one overlapping it most, each used once, averaged.
    let mut used = vec![false; mirrored.len()];
    for a in objects.iter_mut() {
        let best = mirrored
            .iter()
            .enumerate()
            .filter(|&(j, b)| !used[j] && b.keypoints.len() == a.keypoints.len())
            .map(|(j, b)| (j, a.bbox.iou(&b.bbox)))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        let Some((j, _)) = best.filter(|&(_, iou)| iou > MIRROR_MATCH_IOU) else {
            continue;
        };
        used[j] = true;
        let b = &mirrored[j];
        let mean = |p: f32, q: f32| (p + q) / 2.0;
        a.bbox = truss_core::BBox::new(
            mean(a.bbox.x1, b.bbox.x1),
            mean(a.bbox.y1, b.bbox.y1),
            mean(a.bbox.x2, b.bbox.x2),
            mean(a.bbox.y2, b.bbox.y2),
        );
        a.score = mean(a.score, b.score);
        for (ka, kb) in a.keypoints.iter_mut().zip(&b.keypoints) {
            ka.x = mean(ka.x, kb.x);
            ka.y = mean(ka.y, kb.y);
            ka.visibility = mean(ka.visibility, kb.visibility);
        }
    }
}

/// `model`'s objects in `frame` into `objects` (cleared first); an error names the frame.
fn run_model(
    model: &mut YoloModel,
    frame: &Frame,
    objects: &mut Vec<YoloObject>,
) -> Result<(), PipelineError> {
    objects.clear();
    model
        .detect(&frame.rgb, objects)
        .map_err(|source| PipelineError::AtFrame {
            frame: frame.index,
            source,
        })
}

/// An ultralytics seg model's pedicel class as a [`PedicelFinder`].
pub struct SegModel {
    model: YoloModel,
    class: usize,
    objects: Vec<YoloObject>,
}

impl SegModel {
    /// Wraps `model` (loaded from `path`, named in errors).
    ///
    /// # Errors
    /// As [`check_seg_model`].
    pub fn new(model: YoloModel, path: &Path) -> Result<Self, PipelineError> {
        let class = check_seg_model(&model, path)?;
        Ok(Self {
            model,
            class,
            objects: Vec::new(),
        })
    }
}

impl PedicelFinder for SegModel {
    fn pedicels(&mut self, frame: &Frame, out: &mut Vec<PedicelMask>) -> Result<(), PipelineError> {
        run_model(&mut self.model, frame, &mut self.objects)?;
        out.extend(pedicel_masks(&self.objects, self.class));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::BBox;
    use truss_detect::yolo::{Keypoint as YoloKeypoint, Mask};

    fn object(class_id: usize, keypoints: usize) -> YoloObject {
        YoloObject {
            class_id,
            score: 0.8,
            bbox: BBox::new(10.0, 10.0, 40.0, 40.0),
            keypoints: (0..keypoints)
                .map(|i| YoloKeypoint {
                    x: i as f32,
                    y: 2.0 * i as f32,
                    visibility: 0.25,
                })
                .collect(),
            mask: None,
        }
    }

    #[test]
    fn pose_objects_become_fruit_and_a_wrong_count_is_named() {
        let names = vec!["fruit_mature".to_owned(), "fruit_immature".to_owned()];
        let fruit = fruit_detections(&[object(1, 5)], &names).unwrap_or_default();
        assert_eq!(fruit.len(), 1);
        assert_eq!(fruit[0].class, "fruit_immature");
        assert_eq!(
            fruit[0].keypoints[3],
            Keypoint {
                x: 3.0,
                y: 6.0,
                confidence: 0.25
            }
        );
        let e = fruit_detections(&[object(0, 17)], &names)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert_eq!(
            e,
            "pose model gives 17 keypoints; truss needs 5 (p1, p2, bottom, left, right)"
        );
    }

    #[test]
    fn pedicel_classes_by_name_and_their_masks() {
        let names = |n: &[&str]| n.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
        assert_eq!(pedicel_class(&names(&["fruit", "Tomato_Pedicel"])), Some(1));
        assert_eq!(pedicel_class(&names(&["peduncle"])), Some(0));
        assert_eq!(pedicel_class(&names(&["fruit", "leaf"])), None);
        let mut with_mask = object(1, 0);
        with_mask.mask = Some(Mask {
            x: 3,
            y: 4,
            width: 2,
            height: 1,
            bits: vec![true, false],
        });
        let masks = pedicel_masks(&[object(1, 0), with_mask, object(0, 0)], 1);
        assert_eq!(masks.len(), 1);
        assert_eq!((masks[0].x, masks[0].y, masks[0].width), (3, 4, 2));
        assert_eq!(masks[0].pixels(10, 10).collect::<Vec<_>>(), vec![(3, 4)]);
    }

    #[test]
    fn a_fruit_seen_mirrored_averages_back_onto_itself() {
        // A fruit in a 100 px wide frame, and what the mirrored frame shows of it: the box and the
        // keypoints mirrored, P1 / P2 and left / right swapped, every row 2 px lower.
        let mut a = object(1, TOMATO_KEYPOINTS);
        a.keypoints = [
            (20.0, 10.0),
            (30.0, 11.0),
            (26.0, 38.0),
            (12.0, 25.0),
            (39.0, 24.0),
        ]
        .iter()
        .map(|&(x, y)| YoloKeypoint {
            x,
            y,
            visibility: 0.9,
        })
        .collect();
        let last = 99.0;
        let mut m = a.clone();
        m.bbox = BBox::new(
            last - a.bbox.x2,
            a.bbox.y1 + 2.0,
            last - a.bbox.x1,
            a.bbox.y2 + 2.0,
        );
        m.score = 0.6;
        for (i, &from) in TOMATO_FLIP_IDX.iter().enumerate() {
            let k = a.keypoints[from];
            m.keypoints[i] = YoloKeypoint {
                x: last - k.x,
                y: k.y + 2.0,
                visibility: 0.5,
            };
        }
        // Another fruit, seen in the mirror only: not added.
        let mut elsewhere = object(0, TOMATO_KEYPOINTS);
        elsewhere.bbox = BBox::new(80.0, 80.0, 95.0, 95.0);
        let mut objects = vec![a.clone()];
        merge_mirrored(&mut objects, &mut [m, elsewhere], 100);
        assert_eq!(objects.len(), 1);
        let got = &objects[0];
        assert!((got.score - 0.7).abs() < 1e-6, "{}", got.score);
        assert!((got.bbox.x1 - a.bbox.x1).abs() < 1e-4 && (got.bbox.y1 - a.bbox.y1 - 1.0).abs() < 1e-4);
        for (g, k) in got.keypoints.iter().zip(&a.keypoints) {
            assert!((g.x - k.x).abs() < 1e-4, "{g:?} {k:?}");
            assert!((g.y - (k.y + 1.0)).abs() < 1e-4, "{g:?} {k:?}");
            assert!((g.visibility - 0.7).abs() < 1e-6);
        }
    }

    #[test]
    fn mirroring_an_image_twice_gives_it_back() {
        let data: Vec<u8> = (0..3 * 5 * 2).map(|v| v as u8).collect();
        let img = truss_core::RgbImage::new(5, 2, data).unwrap();
        let once = mirror_image(&img);
        assert_eq!(
            &once.as_bytes()[..3],
            &img.as_bytes()[12..15],
            "column 4 is column 0"
        );
        assert_eq!(mirror_image(&once).as_bytes(), img.as_bytes());
    }
}
