//! Training data for picking (seed 001): ultralytics pose labels (each fruit's box and its five keypoints,
//! `kpt_shape: [5, 3]`, maturity as the class) and segmentation labels (each fruit's pedicel as a polygon
//! traced from the label image), beside the detector export of [`crate::yolo`].
//!
//! Pose line: `cls cx cy w h x1 y1 v1 ... x5 y5 v5`, all coordinates shares of the image, `v` COCO's
//! visibility (0 outside the image, written as `0 0 0`; 1 hidden; 2 visible), keypoints in
//! [`crate::fruit`]'s order with `flip_idx: [1, 0, 2, 4, 3]` in `data.yaml`. Classes `0 fruit_mature`,
//! `1 fruit_immature`. The fruit labelled are the detector export's (visible share and size); the others go
//! to `ignore/` as box lines (`cls cx cy w h`).
//!
//! Seg line: `0 x1 y1 x2 y2 ...`: the outline of a fruit's pedicel pixels (its largest 4-connected part, when
//! occlusion splits it) traced along the pixel edges and simplified by Douglas–Peucker within
//! [`POLYGON_TOLERANCE_PX`]. Class `0 pedicel`. Pedicels of fewer than [`MIN_PEDICEL_PX`] pixels go to
//! `ignore/` as box lines.

use truss_core::{BBox, Class, TOMATO_FLIP_IDX, TOMATO_KEYPOINTS};
use truss_io::GtBox;
use truss_io::pick_truth::GtFrameKeypoints;

use crate::SimError;
use crate::yolo::YoloLabel;

/// Largest distance of a dropped outline vertex from the simplified polygon, pixels: half a pixel keeps a
/// 2–3 px wide pedicel's polygon covering its own pixel centres (one pixel would thin it away: 82% of a
/// pick run's polygons mostly cover their pedicel, against 95% or more at half a pixel).
pub const POLYGON_TOLERANCE_PX: f64 = 0.5;
/// Fewest pixels of a labelled pedicel, in the rendered image: below this a pedicel is a few pixels of green
/// no segmenter can outline.
pub const MIN_PEDICEL_PX: usize = 12;

/// What `--task` exports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// Boxes of trusses and fruit ([`crate::yolo`]).
    Detect,
    /// Fruit boxes with their five keypoints.
    Pose,
    /// Pedicel polygons.
    Seg,
}

impl Task {
    /// Parses `detect`, `pose` or `seg`.
    ///
    /// # Errors
    /// [`SimError::Config`] for any other name.
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        match name {
            "detect" => Ok(Self::Detect),
            "pose" => Ok(Self::Pose),
            "seg" => Ok(Self::Seg),
            other => Err(SimError::Config(format!(
                "unknown export task {other:?}; expected detect, pose or seg"
            ))),
        }
    }

    /// The `data.yaml` of the task's dataset (`images/` for training and validation).
    #[must_use]
    pub fn data_yaml(self) -> String {
        // The detector export's file is as it was before tasks existed.
        let task = match self {
            Self::Detect => String::new(),
            _ => format!(" --task {}", self.name()),
        };
        let images = crate::yolo::IMAGES_DIR;
        let head = format!(
            "# written by `truss sim --export-yolo{task}`\npath: .\ntrain: {images}\nval: {images}\n"
        );
        match self {
            Self::Detect => {
                let names: Vec<String> = Class::ALL
                    .iter()
                    .enumerate()
                    .map(|(i, c)| format!("  {i}: {}", c.name()))
                    .collect();
                format!("{head}names:\n{}\n", names.join("\n"))
            }
            Self::Pose => {
                let flip: Vec<String> = TOMATO_FLIP_IDX.iter().map(ToString::to_string).collect();
                format!(
                    "{head}kpt_shape: [{TOMATO_KEYPOINTS}, 3]\nflip_idx: [{}]\nnames:\n  0: {}\n  1: {}\n",
                    flip.join(", "),
                    Class::FruitMature.name(),
                    Class::FruitImmature.name()
                )
            }
            Self::Seg => format!("{head}names:\n  0: pedicel\n"),
        }
    }

    /// The task's name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Detect => "detect",
            Self::Pose => "pose",
            Self::Seg => "seg",
        }
    }
}

/// One pose label: a fruit's box and keypoints as shares of the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseLabel {
    /// The box; its class id is 0 for mature and 1 for immature fruit.
    pub bbox: YoloLabel,
    /// `(x, y, visibility)` per keypoint; `(0, 0, 0)` outside the image.
    pub keypoints: [(f32, f32, u8); TOMATO_KEYPOINTS],
}

impl PoseLabel {
    /// The label of a fruit's ground-truth box and keypoints in a `width` x `height` image; `None` for a
    /// truss.
    #[must_use]
    pub fn new(object: &GtBox, truth: &GtFrameKeypoints, width: u32, height: u32) -> Option<Self> {
        let class_id = match object.class {
            Class::FruitMature => 0,
            Class::FruitImmature => 1,
            Class::Truss => return None,
        };
        let mut bbox = YoloLabel::from_bbox(object.class, &object.bbox, width, height);
        bbox.class_id = class_id;
        let (w, h) = (f64::from(width), f64::from(height));
        let keypoints = truth.keypoints.map(|k| {
            if k.visibility == 0 {
                (0.0, 0.0, 0)
            } else {
                (((k.u + 0.5) / w) as f32, ((k.v + 0.5) / h) as f32, k.visibility)
            }
        });
        Some(Self { bbox, keypoints })
    }

    /// The line of a label file (no newline).
    #[must_use]
    pub fn to_line(&self) -> String {
        let b = &self.bbox;
        let mut s = format!("{} {:.6} {:.6} {:.6} {:.6}", b.class_id, b.cx, b.cy, b.w, b.h);
        for (x, y, v) in self.keypoints {
            s.push_str(&format!(" {x:.6} {y:.6} {v}"));
        }
        s
    }

    /// Parses a pose label line.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the line when it is not a class 0 or 1, four box numbers and five
    /// `x y v` triples with `v` in 0..=2.
    pub fn parse(line: &str) -> Result<Self, SimError> {
        let bad = || {
            SimError::Config(format!(
                "bad pose label line {line:?}; expected `cls cx cy w h` and {TOMATO_KEYPOINTS} `x y v`"
            ))
        };
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 5 + 3 * TOMATO_KEYPOINTS {
            return Err(bad());
        }
        let num = |i: usize| f[i].parse::<f32>().map_err(|_| bad());
        let class_id: usize = f[0].parse().map_err(|_| bad())?;
        if class_id > 1 {
            return Err(bad());
        }
        let bbox = YoloLabel {
            class_id,
            cx: num(1)?,
            cy: num(2)?,
            w: num(3)?,
            h: num(4)?,
        };
        let mut keypoints = [(0.0, 0.0, 0); TOMATO_KEYPOINTS];
        for (i, k) in keypoints.iter_mut().enumerate() {
            let at = 5 + 3 * i;
            let v: u8 = f[at + 2].parse().map_err(|_| bad())?;
            if v > 2 {
                return Err(bad());
            }
            *k = (num(at)?, num(at + 1)?, v);
        }
        Ok(Self { bbox, keypoints })
    }
}

/// The directions of a walk along pixel edges (y down): east, south, west, north.
const STEPS: [(i64, i64); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];
/// For each direction, the offsets from a corner to the pixels right and left of the edge leaving it.
const RIGHT_PIXEL: [(i64, i64); 4] = [(0, 0), (-1, 0), (-1, -1), (0, -1)];
const LEFT_PIXEL: [(i64, i64); 4] = [(0, -1), (0, 0), (-1, 0), (-1, -1)];

/// The largest 4-connected part of the pixels `mask` marks in a `width`-wide image, as pixel indices.
fn largest_component(mask: &[bool], width: usize) -> Vec<usize> {
    let mut seen = vec![false; mask.len()];
    let mut best = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || seen[start] {
            continue;
        }
        let (mut part, mut stack) = (Vec::new(), vec![start]);
        seen[start] = true;
        while let Some(i) = stack.pop() {
            part.push(i);
            let (x, y) = (i % width, i / width);
            let mut visit = |j: usize| {
                if mask[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < width {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - width);
            }
            if i + width < mask.len() {
                visit(i + width);
            }
        }
        if part.len() > best.len() {
            best = part;
        }
    }
    best
}

/// The outline of a set of pixels (`inside`) as a polygon of pixel corners `(X, Y)` (corner `(X, Y)` is
/// the top-left of pixel `(X, Y)`), walking the edges with the pixels on the right from the top-left
/// pixel's top edge; collinear corners are dropped.
///
/// Steps: 1. start on the top edge of the topmost, leftmost pixel, heading east; 2. at each corner take the
/// first of left turn, straight on, right turn whose edge has an inside pixel on its right and an outside
/// one on its left; 3. stop back at the start heading east.
fn trace(inside: &dyn Fn(i64, i64) -> bool, start: (i64, i64), max_steps: usize) -> Vec<(i64, i64)> {
    // 1. Start.
    let (mut p, mut d) = (start, 0usize);
    let mut corners = Vec::new();
    for _ in 0..max_steps {
        corners.push(p);
        p = (p.0 + STEPS[d].0, p.1 + STEPS[d].1);
        // 2. The next edge.
        let edge = |c: usize| {
            let (r, l) = (RIGHT_PIXEL[c], LEFT_PIXEL[c]);
            inside(p.0 + r.0, p.1 + r.1) && !inside(p.0 + l.0, p.1 + l.1)
        };
        let Some(next) = [(d + 3) % 4, d, (d + 1) % 4].into_iter().find(|&c| edge(c)) else {
            break;
        };
        d = next;
        // 3. Closed.
        if p == start && d == 0 {
            break;
        }
    }
    // Keep the corners where the direction changes.
    let n = corners.len();
    (0..n)
        .filter(|&i| {
            let (a, b, c) = (corners[(i + n - 1) % n], corners[i], corners[(i + 1) % n]);
            (b.0 - a.0) * (c.1 - b.1) != (b.1 - a.1) * (c.0 - b.0)
        })
        .map(|i| corners[i])
        .collect()
}

/// Douglas–Peucker simplification of a closed polygon within `tolerance`.
fn simplify(points: &[(f64, f64)], tolerance: f64) -> Vec<(f64, f64)> {
    fn dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len == 0.0 {
            return (p.0 - a.0).hypot(p.1 - a.1);
        }
        ((p.0 - a.0) * dy - (p.1 - a.1) * dx).abs() / len
    }
    fn recurse(pts: &[(f64, f64)], tol: f64, out: &mut Vec<(f64, f64)>) {
        let (a, b) = (pts[0], pts[pts.len() - 1]);
        let far = (1..pts.len() - 1)
            .map(|i| (i, dist(pts[i], a, b)))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        match far {
            Some((i, d)) if d > tol => {
                recurse(&pts[..=i], tol, out);
                recurse(&pts[i..], tol, out);
            }
            _ => out.push(a),
        }
    }
    if points.len() < 4 {
        return points.to_vec();
    }
    // Split the ring at its first point and the point farthest from it, simplify both halves.
    let far = (1..points.len())
        .max_by(|&i, &j| {
            let d = |k: usize| (points[k].0 - points[0].0).hypot(points[k].1 - points[0].1);
            d(i).total_cmp(&d(j))
        })
        .unwrap_or(1);
    let mut out = Vec::new();
    recurse(&points[..=far], tolerance, &mut out);
    let mut back: Vec<(f64, f64)> = points[far..].to_vec();
    back.push(points[0]);
    recurse(&back, tolerance, &mut out);
    out
}

/// The outline polygon, in pixel coordinates (pixel centres at integers), of the largest 4-connected part of
/// the pixels of a `width` x `height` image where `mask` is set; `None` when none is set.
#[must_use]
pub fn mask_polygon(mask: &[bool], width: usize, height: usize) -> Option<Vec<(f64, f64)>> {
    let part = largest_component(mask, width);
    let first = *part.iter().min()?;
    let mut member = vec![false; mask.len()];
    for &i in &part {
        member[i] = true;
    }
    let inside = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && (x as usize) < width
            && (y as usize) < height
            && member[y as usize * width + x as usize]
    };
    let start = ((first % width) as i64, (first / width) as i64);
    let corners = trace(&inside, start, 4 * part.len() + 4);
    let ring: Vec<(f64, f64)> = corners
        .iter()
        .map(|&(x, y)| (x as f64 - 0.5, y as f64 - 0.5))
        .collect();
    Some(simplify(&ring, POLYGON_TOLERANCE_PX))
}

/// The seg label line of a polygon (pixel coordinates) in a `width` x `height` image: class 0 and the
/// vertices as shares of the image.
#[must_use]
pub fn seg_line(polygon: &[(f64, f64)], width: u32, height: u32) -> String {
    let (w, h) = (f64::from(width), f64::from(height));
    let mut s = String::from("0");
    for &(x, y) in polygon {
        s.push_str(&format!(" {:.6} {:.6}", (x + 0.5) / w, (y + 0.5) / h));
    }
    s
}

/// The box line of a set of pixel indices in a `width` x `height` image (class 0), for `ignore/`.
#[must_use]
pub fn pixels_box_line(pixels: &[usize], width: u32, height: u32) -> String {
    let w = width as usize;
    let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
    for &i in pixels {
        let (x, y) = (i % w, i / w);
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let b = BBox::new(x0 as f32 - 0.5, y0 as f32 - 0.5, x1 as f32 + 0.5, y1 as f32 + 0.5);
    let mut l = YoloLabel::from_bbox(Class::Truss, &b, width, height);
    l.class_id = 0;
    l.to_line()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_rectangle_traces_to_its_four_corners() {
        // Pixels x 2..=4, y 1..=2 of a 7x4 image: the outline runs along their outer edges.
        let (w, h) = (7, 4);
        let mask: Vec<bool> = (0..w * h)
            .map(|i| (2..=4).contains(&(i % w)) && (1..=2).contains(&(i / w)))
            .collect();
        let p = mask_polygon(&mask, w, h).unwrap();
        assert_eq!(p, vec![(1.5, 0.5), (4.5, 0.5), (4.5, 2.5), (1.5, 2.5)]);
        assert!(mask_polygon(&[false; 4], 2, 2).is_none());
    }

    #[test]
    fn a_diagonal_band_keeps_its_pixels() {
        // A 3 px wide band at 30 degrees, plus a stray pixel (a smaller part) that is dropped.
        let (w, h) = (60, 40);
        let band = |x: usize, y: usize| ((y as f64) - 0.577 * x as f64 - 3.0).abs() <= 1.5 && x < 55;
        let mut mask: Vec<bool> = (0..w * h).map(|i| band(i % w, i / w)).collect();
        mask[39 * w] = true;
        let poly = mask_polygon(&mask, w, h).unwrap();
        // Simplified (68 vertices with the half-pixel tolerance).
        assert!(poly.len() < 80, "{} vertices", poly.len());
        // Rasterise the polygon at pixel centres (even-odd rule) and compare.
        let inside = |x: f64, y: f64| {
            let mut c = false;
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                if (a.1 > y) != (b.1 > y) && x < a.0 + (y - a.1) / (b.1 - a.1) * (b.0 - a.0) {
                    c = !c;
                }
            }
            c
        };
        let (mut both, mut either) = (0, 0);
        for i in 0..w * h {
            let (x, y) = (i % w, i / w);
            let (m, p) = (band(x, y), inside(x as f64, y as f64));
            both += usize::from(m && p);
            either += usize::from(m || p);
        }
        assert!(
            both * 100 >= either * 90,
            "IoU {both}/{either} with {} vertices",
            poly.len()
        );
    }

    #[test]
    fn pose_lines_round_trip() {
        let l = PoseLabel {
            bbox: YoloLabel {
                class_id: 1,
                cx: 0.5,
                cy: 0.25,
                w: 0.1,
                h: 0.125,
            },
            keypoints: [
                (0.45, 0.2, 2),
                (0.55, 0.2, 1),
                (0.5, 0.3, 2),
                (0.0, 0.0, 0),
                (0.55, 0.25, 2),
            ],
        };
        assert_eq!(PoseLabel::parse(&l.to_line()).unwrap(), l);
        assert!(PoseLabel::parse("2 0.5 0.5 0.1 0.1").is_err());
        assert!(PoseLabel::parse(&l.to_line().replace(" 1 0.5", " 3 0.5")).is_err());
        assert!(Task::data_yaml(Task::Pose).contains("kpt_shape: [5, 3]\nflip_idx: [1, 0, 2, 4, 3]"));
        assert!(Task::from_name("keypoints").is_err());
    }
}
