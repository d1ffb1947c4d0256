//! Training data for detectors: simulated frames as images plus YOLO label files (`cls cx cy w h`,
//! normalised to the image), the layout every YOLO trainer reads.
//!
//! Which objects are labelled is the oracle detector's choice (`truss_detect::OracleConfig`'s defaults):
//! every truss and fruit on every ridge whose visible share reaches [`MIN_TRUSS_VISIBILITY`] /
//! [`MIN_FRUIT_VISIBILITY`] and whose box is at least [`MIN_BOX_PX`] wide and high. The rest (heavily
//! occluded or cut by the border, or a few pixels big) go to a separate `ignore/` file, so an evaluation can
//! neither demand them nor punish a detector that finds them. A truss box is tight around its visible fruit,
//! as in the ground truth.

use std::io::Write;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use truss_core::{BBox, Class, RgbImage};
use truss_io::{GtBox, IoError};

use crate::yolo_pick::{MIN_PEDICEL_PX, PoseLabel, Task, mask_polygon, pixels_box_line, seg_line};
use crate::{FramePlan, SimError, Simulation, pick, render};

/// Least visible share of a labelled truss: the oracle detector's default `min_truss_visibility` (a truss
/// with less than a third of its fruit in view is rarely found by a detector).
pub const MIN_TRUSS_VISIBILITY: f32 = 0.3;
/// Least visible share of a labelled fruit: the oracle detector's default `min_fruit_visibility`.
pub const MIN_FRUIT_VISIBILITY: f32 = 0.4;
/// Least width and height of a labelled box, in pixels of the exported image: below this a box is a few
/// pixels of colour that no detector at this input size can classify.
pub const MIN_BOX_PX: f32 = 4.0;

/// Folder of the images.
pub const IMAGES_DIR: &str = "images";
/// Folder of the label files.
pub const LABELS_DIR: &str = "labels";
/// Folder of the ignored boxes (same format as the labels).
pub const IGNORE_DIR: &str = "ignore";
/// The dataset description ultralytics-style trainers read.
pub const DATA_YAML: &str = "data.yaml";

/// One YOLO label: class id ([`Class::ALL`] order) and the box's centre and size as shares of the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YoloLabel {
    /// Index into [`Class::ALL`].
    pub class_id: usize,
    /// Centre x / image width.
    pub cx: f32,
    /// Centre y / image height.
    pub cy: f32,
    /// Width / image width.
    pub w: f32,
    /// Height / image height.
    pub h: f32,
}

impl YoloLabel {
    /// The label of a pixel box (pixel centres at integers, so the image spans `-0.5..width-0.5`).
    #[must_use]
    pub fn from_bbox(class: Class, b: &BBox, width: u32, height: u32) -> Self {
        let (w, h) = (width as f32, height as f32);
        Self {
            class_id: class_id(class),
            cx: (0.5 * (b.x1 + b.x2) + 0.5) / w,
            cy: (0.5 * (b.y1 + b.y2) + 0.5) / h,
            w: (b.x2 - b.x1) / w,
            h: (b.y2 - b.y1) / h,
        }
    }

    /// The pixel box of this label in an image of `width` x `height`.
    #[must_use]
    pub fn to_bbox(&self, width: u32, height: u32) -> BBox {
        let (w, h) = (width as f32, height as f32);
        let (cx, cy) = (self.cx * w - 0.5, self.cy * h - 0.5);
        let (hw, hh) = (0.5 * self.w * w, 0.5 * self.h * h);
        BBox::new(cx - hw, cy - hh, cx + hw, cy + hh)
    }

    /// The label's class.
    #[must_use]
    pub fn class(&self) -> Option<Class> {
        Class::ALL.get(self.class_id).copied()
    }

    /// The line of a label file (no newline).
    #[must_use]
    pub fn to_line(&self) -> String {
        format!(
            "{} {:.6} {:.6} {:.6} {:.6}",
            self.class_id, self.cx, self.cy, self.w, self.h
        )
    }

    /// Parses a label file's line.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the line when it is not `cls cx cy w h` with a known class.
    pub fn parse(line: &str) -> Result<Self, SimError> {
        let bad = || SimError::Config(format!("bad YOLO label line {line:?}; expected `cls cx cy w h`"));
        let mut it = line.split_whitespace();
        let class_id: usize = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        let mut next = || it.next().and_then(|s| s.parse::<f32>().ok()).ok_or_else(bad);
        let (cx, cy, w, h) = (next()?, next()?, next()?, next()?);
        if class_id >= Class::ALL.len() || it.next().is_some() {
            return Err(bad());
        }
        Ok(Self {
            class_id,
            cx,
            cy,
            w,
            h,
        })
    }
}

/// Index of a class in [`Class::ALL`].
fn class_id(class: Class) -> usize {
    Class::ALL.iter().position(|&c| c == class).unwrap_or(0)
}

/// Splits a frame's objects into labelled and ignored boxes, in an image `shrink` times smaller than the
/// rendered `width` x `height`.
#[must_use]
pub fn split_labels(
    objects: &[GtBox],
    width: u32,
    height: u32,
    shrink: u32,
) -> (Vec<YoloLabel>, Vec<YoloLabel>) {
    let (mut keep, mut ignore) = (Vec::new(), Vec::new());
    for o in objects {
        let label = YoloLabel::from_bbox(o.class, &o.bbox, width, height);
        if demanded(o, shrink) {
            keep.push(label);
        } else {
            ignore.push(label);
        }
    }
    (keep, ignore)
}

/// Whether an object is labelled (visible share and size in an image `shrink` times smaller) rather than
/// ignored.
fn demanded(o: &GtBox, shrink: u32) -> bool {
    let min_side = MIN_BOX_PX * shrink.max(1) as f32;
    let min_vis = if o.class.is_fruit() {
        MIN_FRUIT_VISIBILITY
    } else {
        MIN_TRUSS_VISIBILITY
    };
    let big = o.bbox.x2 - o.bbox.x1 >= min_side && o.bbox.y2 - o.bbox.y1 >= min_side;
    o.visibility >= min_vis && big
}

/// Averages `factor` x `factor` blocks (an area downscale; the image's edge rows and columns that do not fill
/// a block are dropped).
#[must_use]
pub fn shrink_image(rgb: &RgbImage, factor: u32) -> RgbImage {
    if factor <= 1 {
        return rgb.clone();
    }
    let (w, h) = (rgb.width() / factor, rgb.height() / factor);
    let src = rgb.as_bytes();
    let stride = rgb.width() as usize * 3;
    let f = factor as usize;
    let n = u32::try_from(f * f).unwrap_or(u32::MAX);
    let mut out = Vec::with_capacity(w as usize * h as usize * 3);
    for y in 0..h as usize {
        for x in 0..w as usize {
            let mut sum = [0u32; 3];
            for dy in 0..f {
                let row = (y * f + dy) * stride + x * f * 3;
                for dx in 0..f {
                    for (c, s) in sum.iter_mut().enumerate() {
                        *s += u32::from(src[row + dx * 3 + c]);
                    }
                }
            }
            for s in sum {
                out.push(((s + n / 2) / n) as u8);
            }
        }
    }
    RgbImage::new(w, h, out).unwrap_or_else(|_| RgbImage::black(w, h))
}

/// What [`Simulation::export_yolo`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExportSummary {
    /// Images written.
    pub images: u64,
    /// Labelled objects per class id of the task's `data.yaml` (detect: [`Class::ALL`] order; pose: mature,
    /// immature fruit; seg: pedicels).
    pub labels: [u64; 3],
    /// Ignored boxes.
    pub ignored: u64,
}

fn os_error(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| {
        SimError::Io(IoError::Os {
            path: path.to_path_buf(),
            source,
        })
    }
}

fn write_lines(path: &Path, lines: &[String]) -> Result<(), SimError> {
    let mut text = String::new();
    for l in lines {
        text.push_str(l);
        text.push('\n');
    }
    let mut f = std::fs::File::create(path).map_err(os_error(path))?;
    f.write_all(text.as_bytes()).map_err(os_error(path))
}

impl Simulation {
    /// The file stem of a frame in an export: seed, lighting, size and frame, so exports of many seeds and
    /// lightings share one folder.
    #[must_use]
    pub fn export_stem(&self, frame: u64) -> String {
        let c = &self.config;
        format!(
            "s{:05}-{}-{}x{}-f{frame:06}",
            c.seed,
            c.lighting.name(),
            c.width,
            c.height
        )
    }

    /// Renders every `every`-th planned frame (colour and labels only: no depth model, no run files),
    /// shrinks it `shrink` times and adds it to the YOLO detector dataset in `dir` (created or appended to):
    /// `images/STEM.png`, `labels/STEM.txt`, `ignore/STEM.txt` and `data.yaml`. `progress` gets the number of
    /// images done.
    ///
    /// # Errors
    /// [`SimError::Config`] for `every` or `shrink` of 0; files that cannot be written.
    pub fn export_yolo(
        &self,
        dir: &Path,
        every: usize,
        shrink: u32,
        progress: impl Fn(u64) + Sync,
    ) -> Result<ExportSummary, SimError> {
        self.export_yolo_task(dir, Task::Detect, every, shrink, progress)
    }

    /// [`Simulation::export_yolo`] for a task: detector boxes, pose labels (fruit boxes with their five
    /// keypoints) or pedicel polygons ([`crate::yolo_pick`]), each with its `data.yaml`.
    ///
    /// # Errors
    /// As [`Simulation::export_yolo`].
    pub fn export_yolo_task(
        &self,
        dir: &Path,
        task: Task,
        every: usize,
        shrink: u32,
        progress: impl Fn(u64) + Sync,
    ) -> Result<ExportSummary, SimError> {
        if every == 0 || shrink == 0 {
            return Err(SimError::Config(format!(
                "--export-every ({every}) and --export-shrink ({shrink}) must be at least 1"
            )));
        }
        let dirs: Vec<PathBuf> = [IMAGES_DIR, LABELS_DIR, IGNORE_DIR]
            .iter()
            .map(|d| dir.join(d))
            .collect();
        for d in &dirs {
            std::fs::create_dir_all(d).map_err(os_error(d))?;
        }
        let yaml = dir.join(DATA_YAML);
        std::fs::write(&yaml, task.data_yaml()).map_err(os_error(&yaml))?;
        let chosen: Vec<&FramePlan> = self.plan.iter().step_by(every).collect();
        let batch = 2 * rayon::current_num_threads();
        let mut summary = ExportSummary::default();
        for chunk in chosen.chunks(batch) {
            let results: Vec<Result<TaskLabels, SimError>> = chunk
                .par_iter()
                .map(|p| {
                    let (rgb, labels) = self.task_labels(p, task, shrink);
                    let stem = self.export_stem(p.index);
                    let small = shrink_image(&rgb, shrink);
                    // Distractors alone need the objects' boxes.
                    let avoid = if self.randomise.distractors > 0 {
                        labelled_extents(&labels, task, small.width(), small.height())
                    } else {
                        Vec::new()
                    };
                    let image = self
                        .randomise
                        .apply(&small, self.config.seed, p.index, &avoid)
                        .map_err(SimError::Randomise)?;
                    truss_io::write_rgb_png(&dirs[0].join(format!("{stem}.png")), &image)?;
                    write_lines(&dirs[1].join(format!("{stem}.txt")), &labels.keep)?;
                    write_lines(&dirs[2].join(format!("{stem}.txt")), &labels.ignore)?;
                    Ok(labels)
                })
                .collect();
            for r in results {
                let labels = r?;
                for (n, c) in summary.labels.iter_mut().zip(labels.per_class) {
                    *n += c;
                }
                summary.ignored += labels.ignore.len() as u64;
                summary.images += 1;
                progress(summary.images);
            }
        }
        Ok(summary)
    }

    /// One frame's image and label lines for a task.
    fn task_labels(&self, p: &FramePlan, task: Task, shrink: u32) -> (RgbImage, TaskLabels) {
        let k = self.camera.intrinsics;
        let light = self.config.lighting.lighting();
        let (rgb, rendered) =
            render::render(&self.scene, &k, p.camera_m(), &light, self.config.seed, p.index);
        let objects = render::object_boxes(&self.scene, &rendered, &k, p.camera_m(), p.index);
        let mut out = TaskLabels::default();
        match task {
            Task::Detect => {
                let (keep, ignore) = split_labels(&objects, k.width, k.height, shrink);
                for l in &keep {
                    out.per_class[l.class_id] += 1;
                }
                out.keep = keep.iter().map(YoloLabel::to_line).collect();
                out.ignore = ignore.iter().map(YoloLabel::to_line).collect();
            }
            Task::Pose => {
                let truth = pick::pick_frame(&self.scene, &rendered, &k, p.camera_m(), p.index);
                for o in objects.iter().filter(|o| o.class.is_fruit()) {
                    let row = truth.keypoints.iter().find(|r| r.fruit_id == o.id);
                    match row.and_then(|r| PoseLabel::new(o, r, k.width, k.height)) {
                        Some(l) if demanded(o, shrink) => {
                            out.per_class[l.bbox.class_id] += 1;
                            out.keep.push(l.to_line());
                        }
                        Some(l) => out.ignore.push(l.bbox.to_line()),
                        None => {}
                    }
                }
            }
            Task::Seg => {
                let truth = pick::pick_frame(&self.scene, &rendered, &k, p.camera_m(), p.index);
                let mut pixels = std::collections::BTreeMap::<u16, Vec<usize>>::new();
                for (i, &id) in truth.pedicels.iter().enumerate() {
                    if id > 0 {
                        pixels.entry(id).or_default().push(i);
                    }
                }
                let (w, h) = (k.width as usize, k.height as usize);
                let min_px = MIN_PEDICEL_PX * (shrink as usize).pow(2);
                for px in pixels.values() {
                    let mut mask = vec![false; w * h];
                    for &i in px {
                        mask[i] = true;
                    }
                    match mask_polygon(&mask, w, h) {
                        Some(poly) if px.len() >= min_px && poly.len() >= 3 => {
                            out.per_class[0] += 1;
                            out.keep.push(seg_line(&poly, k.width, k.height));
                        }
                        _ => out.ignore.push(pixels_box_line(px, k.width, k.height)),
                    }
                }
            }
        }
        (rgb, out)
    }
}

/// Every kept and ignored object's box `[x0, y0, x1, y1]` in the pixels of a `width` x `height` image, read
/// back from its label lines (a seg task's kept lines are polygons; every other line is `cls cx cy w h`).
fn labelled_extents(labels: &TaskLabels, task: Task, width: u32, height: u32) -> Vec<[f64; 4]> {
    let (w, h) = (f64::from(width), f64::from(height));
    let numbers = |line: &String| -> Vec<f64> {
        line.split_whitespace()
            .skip(1)
            .filter_map(|v| v.parse().ok())
            .collect()
    };
    let polygons = labels.keep.iter().filter(|_| task == Task::Seg).map(numbers);
    let boxes = labels
        .keep
        .iter()
        .filter(|_| task != Task::Seg)
        .chain(&labels.ignore)
        .map(numbers);
    let from_polygon = polygons.filter_map(|v| {
        let (xs, ys) = (v.iter().step_by(2), v.iter().skip(1).step_by(2));
        let (x0, x1) = xs.fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        let (y0, y1) = ys.fold((f64::MAX, f64::MIN), |(a, b), &y| (a.min(y), b.max(y)));
        (x0 <= x1 && y0 <= y1).then_some([x0 * w, y0 * h, x1 * w, y1 * h])
    });
    let from_box = boxes.filter_map(|v| {
        let [cx, cy, bw, bh] = v.get(..4)?.try_into().ok()?;
        Some([
            (cx - bw / 2.0) * w,
            (cy - bh / 2.0) * h,
            (cx + bw / 2.0) * w,
            (cy + bh / 2.0) * h,
        ])
    });
    from_polygon.chain(from_box).collect()
}

/// The label lines of one exported frame.
#[derive(Debug, Default)]
struct TaskLabels {
    keep: Vec<String>,
    ignore: Vec<String>,
    per_class: [u64; 3],
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn labelled_extents_read_boxes_and_polygons_back_in_pixels() {
        let labels = TaskLabels {
            keep: vec!["0 0.1 0.2 0.3 0.2 0.4 0.5".into()],
            ignore: vec!["0 0.5 0.5 0.2 0.4".into()],
            per_class: [1, 0, 0],
        };
        let seg = labelled_extents(&labels, Task::Seg, 100, 50);
        let close = |a: [f64; 4], b: [f64; 4]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        assert!(close(seg[0], [10.0, 10.0, 40.0, 25.0]), "{seg:?}");
        assert!(close(seg[1], [40.0, 15.0, 60.0, 35.0]), "{seg:?}");
        // Other tasks' kept lines are boxes too (a pose line's keypoints follow its box).
        let labels = TaskLabels {
            keep: vec!["2 0.5 0.5 0.2 0.4 0.45 0.4 2".into()],
            ..labels
        };
        let pose = labelled_extents(&labels, Task::Pose, 100, 50);
        assert_eq!(pose.len(), 2);
        assert!(close(pose[0], [40.0, 15.0, 60.0, 35.0]), "{pose:?}");
    }

    #[test]
    fn labels_round_trip_through_their_lines_and_pixels() {
        let b = BBox::new(99.5, 19.5, 140.5, 80.5);
        let l = YoloLabel::from_bbox(Class::FruitMature, &b, 1280, 720);
        assert_eq!(l.class_id, 1);
        let back = YoloLabel::parse(&l.to_line()).unwrap().to_bbox(1280, 720);
        for (a, e) in [(back.x1, b.x1), (back.y1, b.y1), (back.x2, b.x2), (back.y2, b.y2)] {
            assert!((a - e).abs() < 0.01, "{a} vs {e}");
        }
        // A box over the whole image is centred at 0.5 with size 1.
        let full = YoloLabel::from_bbox(Class::Truss, &BBox::new(-0.5, -0.5, 639.5, 359.5), 640, 360);
        assert!((full.cx - 0.5).abs() < 1e-6 && (full.w - 1.0).abs() < 1e-6 && (full.cy - 0.5).abs() < 1e-6);
        assert!(YoloLabel::parse("3 0.5 0.5 0.1 0.1").is_err());
        assert!(YoloLabel::parse("0 0.5 0.5 0.1").is_err());
    }

    #[test]
    fn shrink_averages_blocks() {
        let img = RgbImage::new(2, 2, vec![0, 0, 0, 10, 20, 30, 20, 40, 60, 30, 60, 90]).unwrap();
        let s = shrink_image(&img, 2);
        assert_eq!((s.width(), s.height()), (1, 1));
        assert_eq!(s.as_bytes(), &[15, 30, 45]);
    }
}
