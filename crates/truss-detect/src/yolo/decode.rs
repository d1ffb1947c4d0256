//! The output layouts of ultralytics-style YOLO models and their decoding: candidates above the confidence
//! threshold, per-class non-maximum suppression, boxes, keypoints and masks mapped back to the image.

use truss_core::BBox;

use super::letterbox::Letterbox;
use crate::DetectError;

/// Mask coefficients of a YOLO segmentation model (ultralytics' 32 prototypes).
pub const MASK_COEFFICIENTS: usize = 32;

/// A raw output of a model: its shape and values in row-major order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tensor {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// The values, `shape.iter().product()` of them.
    pub data: Vec<f32>,
}

/// How a model lays out its predictions (`nc` classes, `N` anchors).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// YOLOv8 / v11 detection: `[1, 4 + nc, N]`, boxes as cx, cy, w, h in input pixels, class scores.
    Detect {
        /// Number of classes.
        classes: usize,
    },
    /// YOLOv5 detection: `[1, N, 5 + nc]`, box, objectness, class scores.
    V5 {
        /// Number of classes.
        classes: usize,
    },
    /// Pose: `[1, 4 + nc + K * dims, N]`, each keypoint x, y (input pixels) and, with `dims = 3`, visibility.
    Pose {
        /// Number of classes.
        classes: usize,
        /// Keypoints per object.
        keypoints: usize,
        /// Values per keypoint: 2 (x, y) or 3 (x, y, visibility).
        dims: usize,
    },
    /// Segmentation: `[1, 4 + nc + 32, N]` and prototypes `[1, 32, H / 4, W / 4]`.
    Seg {
        /// Number of classes.
        classes: usize,
    },
}

/// What the layouts truss decodes look like, for error messages.
pub const SUPPORTED_LAYOUTS: &str = "detect [1, 4+nc, N] (YOLOv8/v11), v5 [1, N, 5+nc], \
     pose [1, 4+nc+3K, N], seg [1, 4+nc+32, N] + prototypes [1, 32, H/4, W/4]";

impl Layout {
    /// The layout of a model whose outputs have `shapes`, given the number of class names when the model
    /// or the user states it and the keypoint shape `(K, dims)` when the model states it.
    ///
    /// # Errors
    /// [`DetectError::Layout`], naming the shapes found, when they fit none of [`SUPPORTED_LAYOUTS`].
    pub fn infer(
        shapes: &[Vec<usize>],
        classes: Option<usize>,
        keypoints: Option<(usize, usize)>,
    ) -> Result<Self, DetectError> {
        let found = || DetectError::Layout {
            shapes: shapes.to_vec(),
            detail: String::new(),
        };
        let Some([1, a, b]) = shapes.first().map(Vec::as_slice) else {
            return Err(found());
        };
        let (a, b) = (*a, *b);
        // 1. Segmentation: a second output of prototypes.
        if let Some(p) = shapes.get(1) {
            let nc = a.checked_sub(4 + MASK_COEFFICIENTS).filter(|&nc| nc > 0);
            return match (p.as_slice(), nc) {
                ([1, MASK_COEFFICIENTS, _, _], Some(nc)) if classes.is_none_or(|c| c == nc) => {
                    Ok(Self::Seg { classes: nc })
                }
                _ => Err(found()),
            };
        }
        // 2. Anchors first (more rows than values per row): v5.
        if a > b {
            return match b.checked_sub(5) {
                Some(nc) if nc > 0 && classes.is_none_or(|c| c == nc) => Ok(Self::V5 { classes: nc }),
                _ => Err(found()),
            };
        }
        // 3. Values first: detect, or pose when the model says so or the rows left over are keypoints.
        let rest = a.checked_sub(4).filter(|&r| r > 0).ok_or_else(found)?;
        match (classes, keypoints) {
            (Some(nc), Some((k, dims))) if nc + k * dims == rest && (2..=3).contains(&dims) => {
                Ok(Self::Pose {
                    classes: nc,
                    keypoints: k,
                    dims,
                })
            }
            (Some(nc), None) if nc == rest => Ok(Self::Detect { classes: nc }),
            (Some(nc), None) if rest > nc && (rest - nc) % 3 == 0 => Ok(Self::Pose {
                classes: nc,
                keypoints: (rest - nc) / 3,
                dims: 3,
            }),
            (None, None) => Ok(Self::Detect { classes: rest }),
            _ => Err(DetectError::Layout {
                shapes: shapes.to_vec(),
                detail: format!(
                    "; the model's {} class names (and keypoint shape {keypoints:?}) do not fit",
                    classes.unwrap_or(0)
                ),
            }),
        }
    }

    /// Number of classes.
    #[must_use]
    pub fn classes(self) -> usize {
        match self {
            Self::Detect { classes }
            | Self::V5 { classes }
            | Self::Pose { classes, .. }
            | Self::Seg { classes } => classes,
        }
    }
}

/// Thresholds of decoding.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeConfig {
    /// Candidates need a score above this.
    pub conf: f32,
    /// NMS drops a box overlapping a better one of its class by more than this IoU.
    pub iou: f32,
    /// `(class id, IoU)`: the NMS IoU of these classes instead of `iou` (objects that overlap a lot in
    /// the image, such as tomato trusses hanging behind one another, need a higher one).
    pub class_iou: Vec<(usize, f32)>,
    /// `(class id, score, IoU)`: a box of this class scoring at least `score` is dropped only when it
    /// overlaps a better one by more than `IoU` (at least the class's NMS IoU). Two objects that overlap
    /// a lot are found as a confident box each, while the duplicates of one object mostly score lower.
    pub class_confident: Vec<(usize, f32, f32)>,
    /// At most this many objects per image, the best kept.
    pub max_det: usize,
    /// NMS across classes (ultralytics' `agnostic_nms`): a box is dropped by a better one of any class,
    /// for classes that are states of one kind of object, such as a fruit's maturity.
    pub agnostic: bool,
}

impl Default for DecodeConfig {
    /// ultralytics' prediction defaults: conf 0.25, IoU 0.7 is theirs for `predict`, but 0.45 is the
    /// classic YOLO NMS value and suits touching fruit better; at most 300 objects.
    fn default() -> Self {
        Self {
            conf: 0.25,
            iou: 0.45,
            class_iou: Vec::new(),
            class_confident: Vec::new(),
            max_det: 300,
            agnostic: false,
        }
    }
}

/// One keypoint in image pixels (pixel-centre frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint {
    /// Column.
    pub x: f32,
    /// Row.
    pub y: f32,
    /// Visibility in `[0, 1]` (1 for models without it).
    pub visibility: f32,
}

/// An object's mask in image pixels, cropped to its box: `width * height` pixels from `(x, y)`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Mask {
    /// Leftmost column.
    pub x: i64,
    /// Top row.
    pub y: i64,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major pixels, `true` inside the object.
    pub bits: Vec<bool>,
}

impl Mask {
    /// Pixels inside the object.
    #[must_use]
    pub fn area(&self) -> usize {
        self.bits.iter().filter(|&&b| b).count()
    }
}

/// One decoded object.
#[derive(Debug, Clone, PartialEq)]
pub struct YoloObject {
    /// Index of the class in the model's names.
    pub class_id: usize,
    /// Score in `[0, 1]`.
    pub score: f32,
    /// Box in image pixels (pixel-centre frame), clipped to the image.
    pub bbox: BBox,
    /// Keypoints (pose models), in image pixels.
    pub keypoints: Vec<Keypoint>,
    /// Mask (segmentation models).
    pub mask: Option<Mask>,
}

/// A candidate before NMS: its anchor, class, score and box in input pixels (corner frame).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    anchor: usize,
    class: usize,
    score: f32,
    bbox: BBox,
}

/// Decodes `outputs` of a model of `layout` for an image placed by `lb`, appending to `out`, and returns
/// how many candidates it dropped as invalid:
/// 1. candidates whose score (v5: objectness x class) beats `conf`; those with a non-finite score or a
///    box that is non-finite or empty are dropped and counted (they would poison NMS and the counter);
/// 2. per-class NMS in score order;
/// 3. the best `max_det` mapped back to the image, with keypoints and masks.
///
/// # Errors
/// [`DetectError::Outputs`] when the outputs' sizes do not match the layout.
pub fn decode(
    layout: Layout,
    outputs: &[Tensor],
    lb: &Letterbox,
    image: (u32, u32),
    cfg: &DecodeConfig,
    out: &mut Vec<YoloObject>,
) -> Result<usize, DetectError> {
    let first = outputs
        .first()
        .ok_or_else(|| outputs_error("the model returned no output".into()))?;
    let (rows, anchors, anchors_first) = match (layout, first.shape.as_slice()) {
        (Layout::V5 { .. }, [1, n, r]) => (*r, *n, true),
        (_, [1, r, n]) => (*r, *n, false),
        (_, s) => {
            return Err(outputs_error(format!(
                "output of shape {s:?} does not fit layout {layout:?}"
            )));
        }
    };
    if first.data.len() != rows * anchors {
        return Err(outputs_error(format!(
            "output of shape {:?} holds {} values",
            first.shape,
            first.data.len()
        )));
    }
    let at = |row: usize, i: usize| {
        if anchors_first {
            first.data[i * rows + row]
        } else {
            first.data[row * anchors + i]
        }
    };
    let nc = layout.classes();
    let (class_row, objectness) = match layout {
        Layout::V5 { .. } => (5, true),
        _ => (4, false),
    };
    // 1. Candidates.
    let mut candidates = Vec::new();
    let mut dropped = 0;
    for i in 0..anchors {
        let obj = if objectness { at(4, i) } else { 1.0 };
        if !obj.is_finite() {
            dropped += 1;
            continue;
        }
        if objectness && obj <= cfg.conf {
            continue;
        }
        let (mut class, mut score, mut finite) = (0, f32::NEG_INFINITY, true);
        for c in 0..nc {
            let s = at(class_row + c, i) * obj;
            finite &= s.is_finite();
            if s > score {
                (class, score) = (c, s);
            }
        }
        if !finite {
            dropped += 1;
            continue;
        }
        if score > cfg.conf {
            let (cx, cy, bw, bh) = (at(0, i), at(1, i), at(2, i), at(3, i));
            if ![cx, cy, bw, bh].iter().all(|v| v.is_finite()) || bw <= 0.0 || bh <= 0.0 {
                dropped += 1;
                continue;
            }
            let bbox = BBox::from_cxcywh(cx, cy, bw, bh);
            candidates.push(Candidate {
                anchor: i,
                class,
                score,
                bbox,
            });
        }
    }
    // 2. Per-class NMS, then the best max_det overall.
    let mut iou_by_class = vec![cfg.iou; nc];
    for &(c, iou) in cfg.class_iou.iter().filter(|(c, _)| *c < nc) {
        iou_by_class[c] = iou;
    }
    let mut confident_by_class = vec![None; nc];
    for &(c, score, iou) in cfg.class_confident.iter().filter(|(c, _, _)| *c < nc) {
        confident_by_class[c] = Some((score, iou.max(iou_by_class[c])));
    }
    let limit = |c: &Candidate| match confident_by_class[c.class] {
        Some((score, iou)) if c.score >= score => iou,
        _ => iou_by_class[c.class],
    };
    let kept = nms(candidates, limit, cfg.max_det, cfg.agnostic);
    // 3. Back to the image.
    let (w, h) = image;
    let (xmax, ymax) = (w as f32 - 0.5, h as f32 - 0.5);
    let prototypes = match layout {
        Layout::Seg { .. } => Some(prototypes(outputs, lb)?),
        _ => None,
    };
    for c in kept {
        let b = c.bbox;
        let bbox = BBox::new(
            lb.image_x(b.x1).clamp(-0.5, xmax),
            lb.image_y(b.y1).clamp(-0.5, ymax),
            lb.image_x(b.x2).clamp(-0.5, xmax),
            lb.image_y(b.y2).clamp(-0.5, ymax),
        );
        let first_extra = 4 + nc;
        let keypoints = match layout {
            Layout::Pose { keypoints, dims, .. } => (0..keypoints)
                .map(|k| {
                    let row = first_extra + k * dims;
                    Keypoint {
                        x: lb.image_x(at(row, c.anchor)),
                        y: lb.image_y(at(row + 1, c.anchor)),
                        visibility: if dims == 3 { at(row + 2, c.anchor) } else { 1.0 },
                    }
                })
                .collect(),
            _ => Vec::new(),
        };
        let mask = prototypes.as_ref().map(|p| {
            let coefficients: Vec<f32> = (0..MASK_COEFFICIENTS)
                .map(|k| at(first_extra + k, c.anchor))
                .collect();
            p.mask(&coefficients, &bbox, lb)
        });
        out.push(YoloObject {
            class_id: c.class,
            score: c.score,
            bbox,
            keypoints,
            mask,
        });
    }
    Ok(dropped)
}

/// Greedy per-class NMS: in score order (ties: lower anchor first) a box is kept unless it overlaps a kept
/// box of its class (of any class when `agnostic`) by more than its `iou` (by class and score); then the
/// best `max_det` of all classes, in score order.
fn nms(
    mut candidates: Vec<Candidate>,
    iou: impl Fn(&Candidate) -> f32,
    max_det: usize,
    agnostic: bool,
) -> Vec<Candidate> {
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.anchor.cmp(&b.anchor)));
    let mut kept: Vec<Candidate> = Vec::new();
    for c in candidates {
        let limit = iou(&c);
        let suppressed = kept
            .iter()
            .any(|k| (agnostic || k.class == c.class) && k.bbox.iou(&c.bbox) > limit);
        if !suppressed {
            kept.push(c);
            if kept.len() == max_det {
                break;
            }
        }
    }
    kept
}

/// The prototypes of a segmentation model and where they sit on its input.
struct Prototypes<'a> {
    data: &'a [f32],
    width: usize,
    height: usize,
    /// Prototype pixels per input pixel, horizontally and vertically.
    per_input: (f32, f32),
}

/// The error of outputs that do not fit the layout.
fn outputs_error(message: String) -> DetectError {
    DetectError::Outputs { message }
}

/// The second output of a segmentation model, checked.
fn prototypes<'a>(outputs: &'a [Tensor], lb: &Letterbox) -> Result<Prototypes<'a>, DetectError> {
    let p = outputs
        .get(1)
        .ok_or_else(|| outputs_error("a segmentation model needs a second output of prototypes".into()))?;
    let [1, MASK_COEFFICIENTS, height, width] = p.shape.as_slice() else {
        return Err(outputs_error(format!(
            "prototypes of shape {:?}, expected [1, 32, H/4, W/4]",
            p.shape
        )));
    };
    if p.data.len() != MASK_COEFFICIENTS * height * width || *height == 0 || *width == 0 {
        return Err(outputs_error(format!(
            "prototypes of shape {:?} hold {} values",
            p.shape,
            p.data.len()
        )));
    }
    let per_input = (
        *width as f32 / lb.input_width as f32,
        *height as f32 / lb.input_height as f32,
    );
    Ok(Prototypes {
        data: &p.data,
        width: *width,
        height: *height,
        per_input,
    })
}

impl Prototypes<'_> {
    /// The mask of an object with `coefficients` and image box `bbox`: an image pixel is inside when its
    /// centre is in the box and the mask logit (coefficients . prototypes), sampled bilinearly at the
    /// centre, is positive (sigmoid > 0.5).
    fn mask(&self, coefficients: &[f32], bbox: &BBox, lb: &Letterbox) -> Mask {
        // 1. The box's pixels (corner frame: a pixel u spans [u, u + 1]) and where their centres fall on
        //    the prototypes.
        let (x1, y1, x2, y2) = (bbox.x1 + 0.5, bbox.y1 + 0.5, bbox.x2 + 0.5, bbox.y2 + 0.5);
        let (u0, v0, u1, v1) = (
            x1.floor() as i64,
            y1.floor() as i64,
            x2.ceil() as i64,
            y2.ceil() as i64,
        );
        let (width, height) = ((u1 - u0).max(0) as usize, (v1 - v0).max(0) as usize);
        let mask = |bits| Mask {
            x: u0,
            y: v0,
            width,
            height,
            bits,
        };
        if width == 0 || height == 0 {
            return mask(Vec::new());
        }
        let (left, top, xmax, ymax) = (
            lb.left as f32,
            lb.top as f32,
            (self.width - 1) as f32,
            (self.height - 1) as f32,
        );
        let px = |u: i64| ((u as f32 + 0.5) * lb.scale + left) * self.per_input.0 - 0.5;
        let py = |v: i64| ((v as f32 + 0.5) * lb.scale + top) * self.per_input.1 - 0.5;
        // 2. The logit (coefficients . prototypes) over the window of prototype pixels those samples
        //    read, each summed in coefficient order as over the whole map. The window reaches one pixel
        //    past the last sample (the bilinear tap), or to the map's edge, where `sample` stops too.
        let window = |lo: f32, hi: f32, max: f32| {
            (
                lo.clamp(0.0, max).floor() as usize,
                (hi.clamp(0.0, max).floor() as usize + 1).min(max as usize),
            )
        };
        let (wx0, wx1) = window(px(u0), px(u1 - 1), xmax);
        let (wy0, wy1) = window(py(v0), py(v1 - 1), ymax);
        let (ww, wh) = (wx1 + 1 - wx0, wy1 + 1 - wy0);
        let plane = self.width * self.height;
        let mut logit = vec![0f32; ww * wh];
        for (k, &c) in coefficients.iter().enumerate() {
            let proto = &self.data[k * plane..(k + 1) * plane];
            for (y, l) in (wy0..=wy1).zip(logit.chunks_exact_mut(ww)) {
                let row = y * self.width;
                for (l, &p) in l.iter_mut().zip(&proto[row + wx0..=row + wx1]) {
                    *l += c * p;
                }
            }
        }
        // 3. The mask: centre in the box and the logit, sampled bilinearly there (in the window's own
        //    coordinates, an exact shift by whole pixels), positive.
        let (ox, oy) = (wx0 as f32, wy0 as f32);
        let mut bits = Vec::with_capacity(width * height);
        for v in v0..v1 {
            let yc = v as f32 + 0.5;
            let py = py(v).clamp(0.0, ymax) - oy;
            for u in u0..u1 {
                let xc = u as f32 + 0.5;
                let inside = xc >= x1 && xc < x2 && yc >= y1 && yc < y2;
                let px = px(u).clamp(0.0, xmax) - ox;
                bits.push(inside && sample(&logit, ww, wh, px, py) > 0.0);
            }
        }
        mask(bits)
    }
}

/// Bilinear sample of a `width` x `height` map at `(x, y)`, inside the map.
fn sample(map: &[f32], width: usize, height: usize, x: f32, y: f32) -> f32 {
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let row = |y: usize| map[y * width + x0] * (1.0 - fx) + map[y * width + x1] * fx;
    row(y0) * (1.0 - fy) + row(y1) * fy
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shapes(s: &[&[usize]]) -> Vec<Vec<usize>> {
        s.iter().map(|v| v.to_vec()).collect()
    }

    #[test]
    fn layouts_are_told_apart_by_their_shapes_and_names() {
        let infer = |s: &[&[usize]], nc, kpt| Layout::infer(&shapes(s), nc, kpt);
        assert_eq!(
            infer(&[&[1, 84, 8400]], Some(80), None).ok(),
            Some(Layout::Detect { classes: 80 })
        );
        assert_eq!(
            infer(&[&[1, 7, 8400]], None, None).ok(),
            Some(Layout::Detect { classes: 3 })
        );
        assert_eq!(
            infer(&[&[1, 25200, 85]], Some(80), None).ok(),
            Some(Layout::V5 { classes: 80 })
        );
        let pose = Layout::Pose {
            classes: 1,
            keypoints: 17,
            dims: 3,
        };
        assert_eq!(infer(&[&[1, 56, 8400]], Some(1), None).ok(), Some(pose));
        assert_eq!(infer(&[&[1, 56, 8400]], Some(1), Some((17, 3))).ok(), Some(pose));
        let seg = &[&[1, 116, 8400][..], &[1, 32, 160, 160]];
        assert_eq!(infer(seg, Some(80), None).ok(), Some(Layout::Seg { classes: 80 }));
        // Wrong: names that do not fit, feature maps, prototypes of the wrong depth.
        assert!(infer(&[&[1, 84, 8400]], Some(3), None).is_err_and(|e| e.to_string().contains("do not fit")));
        assert!(infer(&[&[1, 7, 8, 12]], None, None).is_err_and(|e| e.to_string().contains("truss decodes")));
        assert!(infer(&[&[1, 116, 8400], &[1, 16, 160, 160]], None, None).is_err());
    }

    /// A detect-layout output (`[1, 4 + 1, anchors]`, one class) holding `anchors` as (cx, cy, w, h, score).
    fn one_class_output(anchors: &[[f32; 5]]) -> Tensor {
        let n = anchors.len();
        let mut data = vec![0.0; 5 * n];
        for (i, a) in anchors.iter().enumerate() {
            for (row, v) in a.iter().enumerate() {
                data[row * n + i] = *v;
            }
        }
        Tensor {
            shape: vec![1, 5, n],
            data,
        }
    }

    #[test]
    fn non_finite_and_empty_boxes_are_dropped_and_counted() {
        let (nan, inf) = (f32::NAN, f32::INFINITY);
        let output = one_class_output(&[
            [100.0, 100.0, 40.0, 40.0, 0.9], // kept
            [nan, 100.0, 40.0, 40.0, 0.9],   // non-finite centre
            [300.0, 300.0, inf, 40.0, 0.9],  // infinite width
            [200.0, 200.0, 0.0, 40.0, 0.9],  // empty
            [250.0, 250.0, 30.0, -5.0, 0.9], // negative height
            [400.0, 400.0, 30.0, 30.0, nan], // non-finite score
            [500.0, 500.0, 30.0, 30.0, 0.1], // below conf: neither kept nor dropped
        ]);
        let lb = Letterbox::new(640, 640, 640, 640);
        let mut out = Vec::new();
        let dropped = decode(
            Layout::Detect { classes: 1 },
            &[output],
            &lb,
            (640, 640),
            &DecodeConfig::default(),
            &mut out,
        )
        .unwrap_or(usize::MAX);
        assert_eq!(dropped, 5);
        assert_eq!(out.len(), 1);
        // Corner 80 in input pixels is 79.5 in the pixel-centre frame of the image.
        assert!((out[0].bbox.x1 - 79.5).abs() < 1e-3, "{:?}", out[0].bbox);
    }

    /// A 10 px square candidate at column `x`.
    fn c(anchor: usize, class: usize, score: f32, x: f32) -> Candidate {
        Candidate {
            anchor,
            class,
            score,
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0),
        }
    }

    #[test]
    fn nms_keeps_the_best_of_each_class_and_overlaps_across_classes() {
        let kept = nms(
            vec![
                c(0, 0, 0.5, 0.0),
                c(1, 0, 0.9, 1.0),
                c(2, 1, 0.6, 0.0),
                c(3, 0, 0.7, 30.0),
            ],
            |_| 0.45,
            300,
            false,
        );
        let anchors: Vec<usize> = kept.iter().map(|k| k.anchor).collect();
        assert_eq!(anchors, vec![1, 3, 2]);
        assert_eq!(
            nms(vec![c(0, 0, 0.5, 0.0), c(1, 0, 0.9, 50.0)], |_| 0.45, 1, false).len(),
            1
        );
        // Boxes 1 px apart overlap by IoU 0.82: one class's own IoU of 0.9 keeps both, the other's
        // 0.45 only the better.
        let pairs = vec![
            c(0, 0, 0.9, 0.0),
            c(1, 0, 0.8, 1.0),
            c(2, 1, 0.9, 0.0),
            c(3, 1, 0.8, 1.0),
        ];
        let kept = nms(
            pairs.clone(),
            |c| if c.class == 1 { 0.9 } else { 0.45 },
            300,
            false,
        );
        let anchors: Vec<usize> = kept.iter().map(|k| k.anchor).collect();
        assert_eq!(anchors, vec![0, 2, 3]);
        // A confident box (0.8 and up) is dropped only above IoU 0.9: it survives, a weaker one does not.
        let confident = |c: &Candidate| if c.score >= 0.8 { 0.9 } else { 0.45 };
        let kept = nms(pairs[..2].to_vec(), confident, 300, false);
        assert_eq!(kept.len(), 2);
        let weaker = vec![c(0, 0, 0.9, 0.0), c(1, 0, 0.7, 1.0)];
        assert_eq!(nms(weaker, confident, 300, false).len(), 1);
    }

    #[test]
    fn agnostic_nms_drops_overlaps_of_any_class() {
        // One object scored as both classes (IoU 0.82), and a second one apart.
        let boxes = vec![c(0, 0, 0.9, 0.0), c(1, 1, 0.8, 1.0), c(2, 1, 0.7, 30.0)];
        let anchors = |agnostic| -> Vec<usize> {
            nms(boxes.clone(), |_| 0.45, 300, agnostic)
                .iter()
                .map(|k| k.anchor)
                .collect()
        };
        assert_eq!(anchors(false), vec![0, 1, 2]);
        assert_eq!(anchors(true), vec![0, 2]);
    }

    #[test]
    fn a_mask_reads_the_logit_only_where_its_box_samples_and_matches_the_whole_map() {
        // 3 coefficients over 20x15 prototypes of a 40x30 input, a 80x60 image letterboxed at 0.5.
        let (pw, ph, k) = (20usize, 15usize, 3usize);
        let data: Vec<f32> = (0..k * pw * ph)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) / 25.0)
            .collect();
        let protos = Prototypes {
            data: &data,
            width: pw,
            height: ph,
            per_input: (0.5, 0.5),
        };
        let lb = Letterbox::new(80, 60, 40, 30);
        let coefficients = [0.7, -1.3, 0.4];
        let mut whole = vec![0f32; pw * ph];
        for (c, proto) in coefficients.iter().zip(data.chunks_exact(pw * ph)) {
            for (l, p) in whole.iter_mut().zip(proto) {
                *l += c * p;
            }
        }
        // Boxes inside, across every edge, and a sliver.
        for bbox in [
            BBox::new(10.2, 7.9, 31.6, 22.4),
            BBox::new(-5.0, -3.0, 12.0, 9.0),
            BBox::new(60.0, 40.0, 85.0, 64.0),
            BBox::new(33.0, 0.0, 33.4, 59.5),
        ] {
            let m = protos.mask(&coefficients, &bbox, &lb);
            let (x1, y1, x2, y2) = (bbox.x1 + 0.5, bbox.y1 + 0.5, bbox.x2 + 0.5, bbox.y2 + 0.5);
            let mut want = Vec::new();
            for v in m.y..m.y + m.height as i64 {
                for u in m.x..m.x + m.width as i64 {
                    let (xc, yc) = (u as f32 + 0.5, v as f32 + 0.5);
                    let px = ((xc * lb.scale + lb.left as f32) * 0.5 - 0.5).clamp(0.0, (pw - 1) as f32);
                    let py = ((yc * lb.scale + lb.top as f32) * 0.5 - 0.5).clamp(0.0, (ph - 1) as f32);
                    let inside = xc >= x1 && xc < x2 && yc >= y1 && yc < y2;
                    want.push(inside && sample(&whole, pw, ph, px, py) > 0.0);
                }
            }
            assert_eq!(m.bits, want, "{bbox:?}");
            assert!(
                m.bits.iter().any(|&b| b) && m.bits.iter().any(|&b| !b),
                "{bbox:?}: a mixed mask"
            );
        }
    }
}
