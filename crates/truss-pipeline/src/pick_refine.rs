//! The keypoint refiner (truss-kpt): each fruit the pose model found looked at again alone, top-down, as
//! SimpleBaseline-style pose estimators do, and its five keypoints placed from that crop.
//!
//! A refiner model (`tools/train/train_kpt.py`) takes `batch` square crops side by side as one
//! `[1, 3, crop, crop * batch]` RGB image (0..1) and gives `[1, batch, 5, 2]`: each keypoint's x and y in
//! its crop, 0..1. Each crop is centred on a fruit's box, `margin` times the box's longer side, resampled
//! bilinearly (black outside the frame). Its metadata names the task (`keypoint-refine`), `crop`,
//! `margin` and `batch`. The keypoints' confidences stay the pose model's.

use std::path::Path;

use truss_core::{DepthImage, RgbImage, TOMATO_KEYPOINTS};
use truss_detect::yolo::{Runtime, RuntimeKind, YoloObject, load, load_bytes};
use truss_metrics::keypoints::{KeypointGt, TOMATO_SIGMAS, oks};

use crate::PipelineError;

/// The `task` metadata a refiner model carries.
pub const REFINE_TASK: &str = "keypoint-refine";

/// Fruit boxes whose longer side is below this many pixels keep the pose model's keypoints: a 40 mm
/// fruit 0.7 m away (`truss eval-pick`'s reach) spans 24 px on the pick preset's 640x480 camera (fx 412),
/// so smaller boxes are out of a picking arm's reach (225 of pick run 31's 603 fruit).
pub const MIN_REFINE_SIDE_PX: f32 = 24.0;

/// Fruit whose box centre's depth lies beyond this many metres keep the pose model's keypoints too: out of
/// reach ([`crate::pick_eval::REACH_M`], measured to the fruit's centre) even with the fruit's radius and
/// a few centimetres of depth noise; 1 in 7 of the boxes large enough on pick runs 31, 42, 52 and 53.
pub const MAX_REFINE_DEPTH_M: f64 = crate::pick_eval::REACH_M + 0.1;

/// A refined fruit whose keypoints score an OKS above this against a better-scoring fruit's is the same
/// fruit found twice and is dropped (OKS-NMS, as top-down pose pipelines such as HRNet's run after their
/// keypoint stage): two boxes that overlap less than NMS's IoU, one of them off the fruit, give crops in
/// which the refiner places both keypoint sets on the one fruit they share. 0.3: one keypoint scores that
/// 0.11 (calyx points) to 0.16 (outline) box sides from the other's, while two fruit side by side, centres
/// a diameter apart, score about 0 ([`truss_metrics::keypoints::TOMATO_SIGMAS`], `s²` the better box's area). On the
/// tuning pick runs 21–23 success rose from 71.1% (none) to 73.1% at 0.5 and 74.3% at 0.3; 0.2 lowered
/// keypoint AP.
pub const DUPLICATE_OKS: f64 = 0.3;

/// Half-width of the window whose median depth a fruit's box centre reads, pixels: 5x5 pixels, within
/// the smallest refined box, so one hole or edge pixel does not decide.
const CENTRE_DEPTH_RADIUS_PX: u32 = 2;

/// A loaded keypoint refiner.
pub struct KeypointRefiner {
    runtime: Box<dyn Runtime>,
    /// Crop side, pixels of the model's input.
    crop: usize,
    /// Crop side over the fruit box's longer side.
    margin: f32,
    /// Crops per run.
    batch: usize,
    /// The input strip, reused.
    input: Vec<f32>,
}

impl KeypointRefiner {
    /// Loads a refiner from its ONNX bytes (`name` names it in errors) on `runtime` with `threads`.
    ///
    /// # Errors
    /// [`PipelineError::Setting`] for a model without the refiner's metadata or whose input or output
    /// does not fit it; the runtime's errors.
    pub fn from_bytes(
        bytes: &[u8],
        name: &Path,
        runtime: RuntimeKind,
        threads: usize,
    ) -> Result<Self, PipelineError> {
        Self::checked(load_bytes(bytes, name, runtime, threads)?, name)
    }

    /// Loads a refiner from a file.
    ///
    /// # Errors
    /// The file cannot be read, or as [`KeypointRefiner::from_bytes`].
    pub fn load(path: &Path, runtime: RuntimeKind, threads: usize) -> Result<Self, PipelineError> {
        Self::checked(load(path, runtime, threads)?, path)
    }

    /// The refiner `rt` (loaded from `name`) runs, once its metadata, input and output fit one.
    fn checked(rt: Box<dyn Runtime>, name: &Path) -> Result<Self, PipelineError> {
        let refuse = |why: String| {
            PipelineError::Setting(format!(
                "{}: not a keypoint refiner ({why}); --refine-model takes a tools/train/train_kpt.py \
                 export, bundled or none",
                name.display()
            ))
        };
        if rt.metadata("task").as_deref() != Some(REFINE_TASK) {
            return Err(refuse(format!("its task is not {REFINE_TASK}")));
        }
        let number = |key: &str| -> Result<f64, PipelineError> {
            rt.metadata(key)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| refuse(format!("no positive {key} in its metadata")))
        };
        let (crop, margin, batch) = (number("crop")?, number("margin")?, number("batch")?);
        let (crop, batch) = (crop as usize, batch as usize);
        if rt.input_size() != (crop * batch, crop) {
            return Err(refuse(format!(
                "its input is {}x{}, not {batch} crops of {crop}x{crop} side by side",
                rt.input_size().0,
                rt.input_size().1
            )));
        }
        let want = vec![1, batch, TOMATO_KEYPOINTS, 2];
        if rt.output_shapes().first() != Some(&want) {
            return Err(refuse(format!(
                "its output is {:?}, not {want:?}",
                rt.output_shapes().first()
            )));
        }
        Ok(Self {
            runtime: rt,
            crop,
            margin: margin as f32,
            batch,
            input: vec![0.0; 3 * crop * crop * batch],
        })
    }

    /// The square a fruit's crop covers: its top-left corner and side, in the pixel-centre frame.
    fn square(&self, o: &YoloObject) -> (f32, f32, f32) {
        let side = self.margin * longer_side(o).max(1.0);
        let (cx, cy) = o.bbox.center();
        (cx - side / 2.0, cy - side / 2.0, side)
    }

    /// Places again the keypoints of every object of `objects` with five whose box is at least
    /// [`MIN_REFINE_SIDE_PX`] and, where `depth` reads its box centre, no farther than
    /// [`MAX_REFINE_DEPTH_M`], from crops of `rgb`.
    ///
    /// Steps: 1. each fruit's square crop, resampled into the input strip, `batch` crops at a time, the
    /// last run padded with black; 2. the model; 3. each keypoint from its crop's units back to the frame;
    /// 4. fruit found twice dropped ([`drop_repeats`]).
    ///
    /// # Errors
    /// The runtime's error, or an output of another size.
    pub fn refine(
        &mut self,
        rgb: &RgbImage,
        depth: Option<&DepthImage>,
        objects: &mut Vec<YoloObject>,
    ) -> Result<(), PipelineError> {
        let big = |o: &YoloObject| longer_side(o) >= MIN_REFINE_SIDE_PX;
        let near = |o: &YoloObject| {
            let (cx, cy) = o.bbox.center();
            depth
                .filter(|_| cx >= 0.0 && cy >= 0.0)
                .and_then(|d| d.median_depth_m(cx as u32, cy as u32, CENTRE_DEPTH_RADIUS_PX))
                .is_none_or(|z| z <= MAX_REFINE_DEPTH_M)
        };
        let fruit: Vec<usize> = (0..objects.len())
            .filter(|&i| {
                objects[i].keypoints.len() == TOMATO_KEYPOINTS && big(&objects[i]) && near(&objects[i])
            })
            .collect();
        for chunk in fruit.chunks(self.batch) {
            // 1. The crops, fruit n in slot n.
            let squares: Vec<(f32, f32, f32)> = chunk.iter().map(|&i| self.square(&objects[i])).collect();
            self.input.fill(0.0);
            for (n, &square) in squares.iter().enumerate() {
                sample_crop(rgb, square, self.crop, n, self.batch, &mut self.input);
            }
            // 2. The model.
            let out = self.runtime.run(&self.input)?;
            let k = out.first().map(|t| t.data.as_slice()).unwrap_or_default();
            if k.len() != self.batch * TOMATO_KEYPOINTS * 2 {
                return Err(PipelineError::Setting(format!(
                    "the keypoint refiner gave {} values, not {}",
                    k.len(),
                    self.batch * TOMATO_KEYPOINTS * 2
                )));
            }
            // 3. Back to the frame (the square's corner and the model's units share one frame).
            for (n, (&i, &(x0, y0, side))) in chunk.iter().zip(&squares).enumerate() {
                for (j, kp) in objects[i].keypoints.iter_mut().enumerate() {
                    let at = (n * TOMATO_KEYPOINTS + j) * 2;
                    kp.x = x0 + k[at] * side;
                    kp.y = y0 + k[at + 1] * side;
                }
            }
        }
        // 4. Repeats.
        drop_repeats(objects, DUPLICATE_OKS);
        Ok(())
    }
}

/// Drops each fruit of `objects` with five keypoints whose OKS against a better-scoring one's keypoints
/// (as ground truth: all five labelled, `s²` its box's area) exceeds `max_oks`, in score order (ties:
/// the earlier kept); the rest keep their order.
pub fn drop_repeats(objects: &mut Vec<YoloObject>, max_oks: f64) {
    let points = |o: &YoloObject| -> Vec<[f64; 3]> {
        o.keypoints
            .iter()
            .map(|k| [f64::from(k.x), f64::from(k.y), 2.0])
            .collect()
    };
    let mut order: Vec<usize> = (0..objects.len()).collect();
    order.sort_by(|&a, &b| objects[b].score.total_cmp(&objects[a].score).then(a.cmp(&b)));
    let mut kept: Vec<KeypointGt> = Vec::new();
    let mut keep = vec![true; objects.len()];
    for i in order {
        let o = &objects[i];
        if o.keypoints.len() != TOMATO_KEYPOINTS {
            continue;
        }
        let dt = points(o);
        if kept.iter().any(|g| oks(g, &dt, &TOMATO_SIGMAS) > max_oks) {
            keep[i] = false;
        } else {
            kept.push(KeypointGt {
                class: 0,
                bbox: o.bbox,
                area: f64::from(o.bbox.width() * o.bbox.height()),
                keypoints: dt,
            });
        }
    }
    let mut flags = keep.into_iter();
    objects.retain(|_| flags.next().unwrap_or(true));
}

/// The longer side of `o`'s box, pixels.
fn longer_side(o: &YoloObject) -> f32 {
    o.bbox.width().max(o.bbox.height())
}

/// Resamples the square `(x0, y0, side)` of `rgb` (top-left corner in the pixel-centre frame) into crop
/// `slot` of a `[3, crop, crop * batch]` strip, bilinear, RGB 0..1,
/// black outside the image: the sampling `tools/train/train_kpt.py`'s `crop` trains on (its corner frame
/// is this frame plus 0.5).
fn sample_crop(
    rgb: &RgbImage,
    (x0, y0, side): (f32, f32, f32),
    crop: usize,
    slot: usize,
    batch: usize,
    strip: &mut [f32],
) {
    let (w, h) = (i64::from(rgb.width()), i64::from(rgb.height()));
    let px = rgb.as_bytes();
    let step = side / crop as f32;
    let row_len = crop * batch;
    let plane = crop * row_len;
    let value = |x: i64, y: i64, c: usize| -> f32 {
        if x < 0 || y < 0 || x >= w || y >= h {
            0.0
        } else {
            f32::from(px[((y * w + x) * 3) as usize + c])
        }
    };
    for r in 0..crop {
        // Output pixel r's centre lies (r + 0.5) steps from the corner, in the corner frame; less 0.5
        // in the pixel-centre frame, where pixel (x, y) is at (x, y).
        let sy = y0 + (r as f32 + 0.5) * step;
        let (yi, fy) = (sy.floor() as i64, sy - sy.floor());
        for col in 0..crop {
            let sx = x0 + (col as f32 + 0.5) * step;
            let (xi, fx) = (sx.floor() as i64, sx - sx.floor());
            for c in 0..3 {
                let top = value(xi, yi, c) * (1.0 - fx) + value(xi + 1, yi, c) * fx;
                let bottom = value(xi, yi + 1, c) * (1.0 - fx) + value(xi + 1, yi + 1, c) * fx;
                strip[c * plane + r * row_len + slot * crop + col] = (top * (1.0 - fy) + bottom * fy) / 255.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 9x7 image whose red channel is 10x + y and green 3y.
    fn ramp() -> RgbImage {
        let (w, h) = (9u32, 7u32);
        let mut data = Vec::new();
        for y in 0..h {
            for x in 0..w {
                data.extend([(10 * x + y) as u8, (3 * y) as u8, 200]);
            }
        }
        RgbImage::new(w, h, data).unwrap()
    }

    #[test]
    fn a_crop_samples_the_pixel_centres_bilinearly() {
        let img = ramp();
        // A 4-pixel square at pixel-centre corner (1.5, 2.5) into a 4x4 crop: output pixel (r, c) samples
        // (2 + c, 3 + r) exactly.
        let mut strip = vec![0.0; 3 * 4 * 8];
        sample_crop(&img, (1.5, 2.5, 4.0), 4, 1, 2, &mut strip);
        let at = |c: usize, r: usize, col: usize| strip[c * 32 + r * 8 + 4 + col] * 255.0;
        for r in 0..4 {
            for col in 0..4 {
                let (x, y) = (2 + col, 3 + r);
                assert!((at(0, r, col) - (10 * x + y) as f32).abs() < 1e-3, "{r} {col}");
                assert!((at(1, r, col) - (3 * y) as f32).abs() < 1e-3);
            }
        }
        // Slot 0 is left alone.
        assert!(strip[..4].iter().all(|&v| v == 0.0));
        // Half-way between pixels the value is their mean.
        let mut half = vec![0.0; 3];
        sample_crop(&img, (2.0, 3.0, 1.0), 1, 0, 1, &mut half);
        assert!(
            (half[0] * 255.0 - (10.0 * 2.5 + 3.5)).abs() < 1e-3,
            "{}",
            half[0] * 255.0
        );
    }

    #[test]
    fn a_crop_is_black_outside_the_image() {
        let img = ramp();
        let mut strip = vec![1.0; 3 * 2 * 2];
        sample_crop(&img, (-10.0, -10.0, 4.0), 2, 0, 1, &mut strip);
        assert!(strip.iter().all(|&v| v == 0.0));
    }

    /// A refiner model that puts keypoint j of every crop at (0.1 + 0.2 j, 0.3).
    struct Fixed {
        batch: usize,
    }

    impl Runtime for Fixed {
        fn input_size(&self) -> (usize, usize) {
            (8 * self.batch, 8)
        }
        fn output_shapes(&self) -> Vec<Vec<usize>> {
            vec![vec![1, self.batch, TOMATO_KEYPOINTS, 2]]
        }
        fn metadata(&self, _: &str) -> Option<String> {
            None
        }
        fn run(&mut self, _: &[f32]) -> Result<Vec<truss_detect::yolo::Tensor>, truss_detect::DetectError> {
            let one: Vec<f32> = (0..TOMATO_KEYPOINTS)
                .flat_map(|j| [0.1 + 0.2 * j as f32, 0.3])
                .collect();
            Ok(vec![truss_detect::yolo::Tensor {
                shape: self.output_shapes()[0].clone(),
                data: one.repeat(self.batch),
            }])
        }
    }

    /// A refiner of [`Fixed`], 4 crops of 8x8 per run, each 2 box sides.
    fn fixed_refiner() -> KeypointRefiner {
        KeypointRefiner {
            runtime: Box::new(Fixed { batch: 4 }),
            crop: 8,
            margin: 2.0,
            batch: 4,
            input: vec![0.0; 3 * 8 * 8 * 4],
        }
    }

    fn fruit(x1: f32, y1: f32, x2: f32, y2: f32) -> YoloObject {
        let k = truss_detect::yolo::Keypoint {
            x: 0.0,
            y: 0.0,
            visibility: 0.8,
        };
        YoloObject {
            class_id: 0,
            score: 0.9,
            bbox: truss_core::BBox::new(x1, y1, x2, y2),
            keypoints: vec![k; TOMATO_KEYPOINTS],
            mask: None,
        }
    }

    #[test]
    fn crop_units_go_back_to_the_frame() {
        let img = ramp();
        let mut refiner = fixed_refiner();
        // Five fruit: more than one run of the batch; each 15 px wide, 30 tall, so a 60 px square. A
        // sixth, 10 px by 20, is too small to refine.
        let mut objects: Vec<YoloObject> = (0..5)
            .map(|i| fruit(15.0 * i as f32, 5.0, 15.0 * i as f32 + 15.0, 35.0))
            .chain([fruit(0.0, 0.0, 10.0, 20.0)])
            .collect();
        refiner.refine(&img, None, &mut objects).unwrap();
        for (i, o) in objects.iter().take(5).enumerate() {
            let (x0, y0) = (15.0 * i as f32 + 7.5 - 30.0, 20.0 - 30.0);
            for (j, k) in o.keypoints.iter().enumerate() {
                assert!(
                    (k.x - (x0 + 60.0 * (0.1 + 0.2 * j as f32))).abs() < 1e-4,
                    "{i} {j} {}",
                    k.x
                );
                assert!((k.y - (y0 + 60.0 * 0.3)).abs() < 1e-4);
                assert_eq!(k.visibility, 0.8, "the pose model's confidence stays");
            }
        }
        assert!(objects[5].keypoints.iter().all(|k| k.x == 0.0 && k.y == 0.0));
    }

    #[test]
    fn fruit_beyond_the_depth_gate_keep_their_keypoints() {
        let img = ramp();
        let mut refiner = fixed_refiner();
        // Depth (mm) 500 on the left half of a 60x40 map, 1000 on the right, nothing in the top-left corner.
        let (w, h) = (60u32, 40u32);
        let raw: Vec<u16> = (0..w * h)
            .map(|i| match (i % w, i / w) {
                (x, y) if x < 10 && y < 10 => 0,
                (x, _) if x < 30 => 500,
                _ => 1000,
            })
            .collect();
        let depth = DepthImage::new(w, h, raw, 0.001).unwrap();
        let mut objects = vec![
            fruit(5.0, 10.0, 20.0, 40.0),
            fruit(35.0, 10.0, 50.0, 40.0),
            fruit(-10.0, -10.0, 20.0, 20.0),
        ];
        refiner.refine(&img, Some(&depth), &mut objects).unwrap();
        let refined = |o: &YoloObject| o.keypoints.iter().any(|k| k.x != 0.0);
        assert!(refined(&objects[0]), "0.5 m: refined");
        assert!(!refined(&objects[1]), "1.0 m is beyond {MAX_REFINE_DEPTH_M} m");
        assert!(refined(&objects[2]), "no depth at the centre: refined");
    }

    #[test]
    fn a_fruit_found_twice_is_dropped_and_neighbours_are_kept() {
        // Keypoints on a 30 px fruit at x0, with its box; `shift` moves every keypoint.
        let at = |x0: f32, score: f32, shift: f32, bbox: (f32, f32, f32, f32)| {
            let mut o = fruit(bbox.0, bbox.1, bbox.2, bbox.3);
            o.score = score;
            let pts = [(10.0, 0.0), (20.0, 0.0), (15.0, 30.0), (0.0, 15.0), (30.0, 15.0)];
            for (k, (x, y)) in o.keypoints.iter_mut().zip(pts) {
                k.x = x0 + x + shift;
                k.y = y + shift;
            }
            o
        };
        let whole = (0.0, 0.0, 30.0, 30.0);
        let mut objects = vec![
            at(0.0, 0.6, 1.0, (10.0, 0.0, 40.0, 30.0)), // the same fruit from a box half off it, weaker
            at(0.0, 0.9, 0.0, whole),
            at(32.0, 0.8, 0.0, (32.0, 0.0, 62.0, 30.0)), // the next fruit, touching
            fruit(0.0, 0.0, 30.0, 30.0),                 // no keypoints placed: all at the origin
        ];
        objects[3].keypoints.truncate(2);
        drop_repeats(&mut objects, DUPLICATE_OKS);
        let scores: Vec<f32> = objects.iter().map(|o| o.score).collect();
        assert_eq!(
            scores,
            vec![0.9, 0.8, 0.9],
            "the repeat dropped, the rest in their order"
        );
        // Keypoints 3 px right and down (4.2 px, a seventh of the 30 px box) score exp(-18 / (2 * 900 *
        // 0.01)) = 0.37 on the outline and 0.13 at the calyx, OKS 0.27: two fruit at 0.3, one at 0.2.
        let pair = || vec![at(0.0, 0.9, 0.0, whole), at(0.0, 0.5, 3.0, whole)];
        let mut two = pair();
        drop_repeats(&mut two, DUPLICATE_OKS);
        assert_eq!(two.len(), 2);
        let mut one = pair();
        drop_repeats(&mut one, 0.2);
        assert_eq!(one.len(), 1);
    }
}
