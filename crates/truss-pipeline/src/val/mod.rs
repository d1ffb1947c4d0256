//! `truss val`'s pipeline (the counterpart of ultralytics' `yolo val`): a detector over labelled images,
//! scored against their labels with truss-metrics' COCO-style AP ([`truss_metrics::detection`]), with the
//! detector's classes mapped onto the label classes; images of the misses on request.
//!
//! The detector is the one `truss detect` and `truss count` name (`--detector`): YOLO models are loaded as
//! `truss detect` loads them ([`load_model`], candidates from the chosen confidence, per-class NMS), the
//! other image detectors are built by [`DetectorSpec::build`].

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use truss_core::{BBox, Class, Frame, Intrinsics, RgbImage};
use truss_detect::yolo::{DecodeConfig, YoloConfig, YoloModel, YoloObject, load_model};
use truss_detect::{DetectionSource, Detector, DetectorSpec, SourceError, Sources, TruthSource};
use truss_io::{IoError, YoloLabel, read_coco_labels, read_rgb_image, write_rgb_png};
use truss_metrics::detection::{
    ApFigures, Confusion, Dt, Gt, ImageBoxes, Selection, coco_ap, confusion, match_image,
};

mod classes;

use classes::{ClassMap, class_map, mapped_indices};

use crate::PipelineError;
use crate::picture::draw_box;

/// Half the horizontal field of view assumed for the colour detector's expected fruit sizes when no
/// focal length is given: the colour detector's own assumption without usable intrinsics (a 70° lens).
const ASSUMED_HALF_FOV_DEG: f64 = 35.0;

/// The folder of miss images under `--out`.
pub const MISSES_DIR: &str = "misses";

/// Colour of a label no detection matched (a false negative): yellow.
const MISSED_COLOUR: [u8; 3] = [255, 255, 0];
/// Colour of a detection that matched no label (a false positive): magenta.
const SPURIOUS_COLOUR: [u8; 3] = [255, 0, 255];
/// Colour of a matched detection of another class than its label: cyan.
const CONFUSED_COLOUR: [u8; 3] = [0, 255, 255];

/// Where the labels are.
#[derive(Debug, Clone, PartialEq)]
pub enum Labels {
    /// A YOLO label folder (`STEM.txt` per image; an image without one has no objects) and its class
    /// names in id order.
    Yolo {
        /// The folder.
        dir: PathBuf,
        /// Class names, id order.
        names: Vec<String>,
    },
    /// A COCO ground-truth JSON file (its images found by `file_name` in the image folder).
    Coco(PathBuf),
}

/// What [`validate`] runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ValSettings {
    /// The folder of images.
    pub images: PathBuf,
    /// Their labels.
    pub labels: Labels,
    /// The detector (`oracle` is refused: it needs a simulated run).
    pub detector: DetectorSpec,
    /// Class names replacing a YOLO model's `names` metadata.
    pub model_names: Option<Vec<String>>,
    /// Detections scoring below this are dropped (a YOLO model decodes from it).
    pub conf: f32,
    /// `(detector class, label class)` pairs; empty: classes of the same name.
    pub map: Vec<(String, String)>,
    /// The colour detector's focal length, pixels (default: a 70° lens).
    pub focal_px: Option<f64>,
    /// Where images of the misses go (`None`: none drawn).
    pub misses: Option<PathBuf>,
}

/// The figures of a validation.
#[derive(Debug, Clone, PartialEq)]
pub struct ValReport {
    /// Images scored.
    pub images: usize,
    /// Images without a label file (scored as having no objects).
    pub unlabelled: usize,
    /// The label classes, id order.
    pub label_names: Vec<String>,
    /// The detector, as its spec prints.
    pub detector: String,
    /// The confidence threshold.
    pub conf: f32,
    /// `(detector class, label class)` pairs in use.
    pub mapped: Vec<(String, String)>,
    /// Detector classes mapped onto no label class: their detections are ignored.
    pub ignored: Vec<String>,
    /// Over the mapped classes, class ignored.
    pub agnostic: ApFigures,
    /// Per label class, id order.
    pub classes: Vec<ApFigures>,
    /// Classes of matched boxes (class-agnostic matching at IoU 0.5), label index by label index.
    pub confusion: Confusion,
    /// Miss images written.
    pub miss_images: usize,
}

impl ValReport {
    /// The label classes some detector class maps onto, id order.
    #[must_use]
    pub fn mapped_classes(&self) -> Vec<usize> {
        mapped_indices(&self.label_names, &self.mapped)
    }

    /// The report as `truss val --json` prints it: `images`, `agnostic` and `classes` (each with `ap50`,
    /// `ap50_95`, `precision`, `recall`, and the counts behind them; AP `null` without labels), then
    /// `mean` (COCO's mAP over the mapped classes), `confusion`, the map and the settings.
    #[must_use]
    pub fn to_json(&self) -> Value {
        let classes: serde_json::Map<String, Value> = self
            .label_names
            .iter()
            .zip(&self.classes)
            .map(|(n, f)| (n.clone(), figures_json(f)))
            .collect();
        let mapped = self.mapped_classes();
        let mean = |get: fn(&ApFigures) -> Option<f64>| {
            let v: Vec<f64> = mapped.iter().filter_map(|&c| get(&self.classes[c])).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let map: serde_json::Map<String, Value> = self
            .mapped
            .iter()
            .map(|(m, l)| (m.clone(), Value::from(l.clone())))
            .collect();
        json!({
            "images": self.images,
            "agnostic": figures_json(&self.agnostic),
            "classes": classes,
            "mean": {"ap50": mean(|f| f.ap50), "ap50_95": mean(|f| f.ap50_95)},
            "confusion": {
                "labels": self.label_names,
                "matched": self.confusion.matched,
                "missed": self.confusion.missed,
                "spurious": self.confusion.spurious,
            },
            "map": map,
            "ignored_classes": self.ignored,
            "unlabelled_images": self.unlabelled,
            "detector": self.detector,
            // The threshold as typed (0.01, not f32's 0.009999999776...).
            "conf": self.conf.to_string().parse::<f64>().unwrap_or(f64::from(self.conf)),
            "miss_images": self.miss_images,
        })
    }
}

/// One selection's figures as JSON.
fn figures_json(f: &ApFigures) -> Value {
    json!({
        "ap50": f.ap50,
        "ap50_95": f.ap50_95,
        "precision": f.precision,
        "recall": f.recall,
        "labels": f.labels,
        "detections": f.detections,
        "true_positives": f.true_positives,
    })
}

/// One image to score: its file, its position among the folder's images in name order (the frame
/// number `truss detect` gives it, which `file:` replays by) and its labels.
struct Item {
    image: PathBuf,
    frame: usize,
    labels: LabelsOf,
}

/// Where one image's labels come from.
enum LabelsOf {
    /// A YOLO file (normalised: parsed once the image's size is known), or none.
    YoloFile(Option<PathBuf>),
    /// Read from the COCO file, with the size it gives the image.
    Coco(Vec<YoloLabel>, u32, u32),
}

/// The images of `folder` (`.png`, `.jpg`, `.jpeg`, any case), sorted by name.
fn list_images(folder: &Path) -> Result<Vec<PathBuf>, PipelineError> {
    if !folder.is_dir() {
        return Err(PipelineError::Setting(format!(
            "{}: not a folder of images",
            folder.display()
        )));
    }
    let mut images: Vec<PathBuf> = std::fs::read_dir(folder)
        .map_err(|e| IoError::os(folder, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    images.sort();
    Ok(images)
}

/// The images to score and the label class names. Steps: YOLO — every image of the folder, its label
/// file `DIR/STEM.txt` if there is one (at least one must be); COCO — the file's images, each of which
/// must be in the folder.
fn items(settings: &ValSettings) -> Result<(Vec<Item>, Vec<String>, usize), PipelineError> {
    let images = list_images(&settings.images)?;
    let (items, names, unlabelled) = match &settings.labels {
        Labels::Yolo { dir, names } => {
            if !dir.is_dir() {
                return Err(PipelineError::Setting(format!(
                    "--labels {}: no such folder of YOLO label files (or COCO .json file)",
                    dir.display()
                )));
            }
            let items: Vec<Item> = images
                .into_iter()
                .enumerate()
                .map(|(frame, image)| {
                    let stem = image.file_stem().unwrap_or_default();
                    let label = dir.join(stem).with_extension("txt");
                    let labels = LabelsOf::YoloFile(label.is_file().then_some(label));
                    Item { image, frame, labels }
                })
                .collect();
            let unlabelled = items
                .iter()
                .filter(|i| matches!(i.labels, LabelsOf::YoloFile(None)))
                .count();
            if !items.is_empty() && unlabelled == items.len() {
                return Err(PipelineError::Setting(format!(
                    "--labels {}: none of the {} images of {} has a label file there (STEM.txt)",
                    dir.display(),
                    items.len(),
                    settings.images.display()
                )));
            }
            (items, names.clone(), unlabelled)
        }
        Labels::Coco(path) => {
            let coco = read_coco_labels(path)?;
            let mut items = Vec::with_capacity(coco.images.len());
            for im in coco.images {
                let name = Path::new(&im.file_name).file_name().unwrap_or_default();
                let image = settings.images.join(name);
                let Some(frame) = images.iter().position(|p| *p == image) else {
                    return Err(IoError::MissingFile {
                        path: image,
                        referenced_by: path.display().to_string(),
                    }
                    .into());
                };
                items.push(Item {
                    image,
                    frame,
                    labels: LabelsOf::Coco(im.labels, im.width, im.height),
                });
            }
            items.sort_by_key(|i| i.frame);
            if let Some(w) = items.windows(2).find(|w| w[0].frame == w[1].frame) {
                return Err(PipelineError::Setting(format!(
                    "{}: names {} twice",
                    path.display(),
                    w[0].image.display()
                )));
            }
            (items, coco.names, 0)
        }
    };
    if items.is_empty() {
        return Err(PipelineError::Setting(format!(
            "{}: no images to score (no .png, .jpg or .jpeg files{})",
            settings.images.display(),
            if matches!(settings.labels, Labels::Coco(_)) {
                " named by the COCO file"
            } else {
                ""
            }
        )));
    }
    Ok((items, names, unlabelled))
}

/// One image's labels in pixels of its `width` x `height`, each class checked against `names`.
fn read_labels(item: &Item, width: u32, height: u32, names: &[String]) -> Result<Vec<Gt>, PipelineError> {
    let labels = match &item.labels {
        LabelsOf::YoloFile(None) => Vec::new(),
        LabelsOf::YoloFile(Some(path)) => {
            let labels = truss_io::read_yolo_labels(path, width, height)?;
            if let Some(l) = labels.iter().find(|l| l.class as usize >= names.len()) {
                return Err(PipelineError::Setting(format!(
                    "{}:{}: class {} is outside the {} label names ({})",
                    path.display(),
                    l.line,
                    l.class,
                    names.len(),
                    names.join(", ")
                )));
            }
            labels
        }
        LabelsOf::Coco(labels, w, h) => {
            if (*w, *h) != (width, height) {
                return Err(PipelineError::Setting(format!(
                    "{}: the image is {width}x{height}, its COCO entry says {w}x{h}",
                    item.image.display()
                )));
            }
            labels.clone()
        }
    };
    Ok(labels
        .into_iter()
        .map(|l| Gt {
            class: l.class as usize,
            bbox: l.bbox,
        })
        .collect())
}

/// The detector of a validation: a YOLO model (its own class names) or another image detector (truss's
/// classes), rebuilt when the image size changes (its intrinsics are the image's).
enum Runner {
    Yolo(YoloModel, Vec<YoloObject>),
    Other {
        spec: DetectorSpec,
        focal_px: Option<f64>,
        built: Option<((u32, u32), Box<dyn Detector>)>,
    },
}

impl Runner {
    fn new(settings: &ValSettings) -> Result<Self, PipelineError> {
        match &settings.detector {
            DetectorSpec::Yolo(path, runtime) => {
                let config = YoloConfig {
                    runtime: *runtime,
                    decode: DecodeConfig {
                        conf: settings.conf,
                        ..DecodeConfig::default()
                    },
                    names: settings.model_names.clone(),
                    ..YoloConfig::default()
                };
                Ok(Self::Yolo(load_model(path.as_deref(), &config)?, Vec::new()))
            }
            DetectorSpec::Oracle(_) => Err(PipelineError::Setting(
                "--detector oracle degrades a simulated run's ground truth; truss val scores image detectors \
                 (yolo, yolo-ort, color) or recorded detections (file:PATH)"
                    .to_owned(),
            )),
            spec => Ok(Self::Other {
                spec: spec.clone(),
                focal_px: settings.focal_px,
                built: None,
            }),
        }
    }

    /// The names of the detector's classes, by class id.
    fn names(&self) -> Vec<String> {
        match self {
            Self::Yolo(model, _) => model.names().to_vec(),
            Self::Other { .. } => Class::ALL.iter().map(|c| c.name().to_owned()).collect(),
        }
    }

    /// The detections of image number `index`, as `(class id, score, box)`.
    fn detect(&mut self, index: usize, rgb: &RgbImage) -> Result<Vec<(usize, f32, BBox)>, PipelineError> {
        let at = |source| PipelineError::AtFrame {
            frame: index as u64,
            source,
        };
        match self {
            Self::Yolo(model, objects) => {
                objects.clear();
                model.detect(rgb, objects).map_err(at)?;
                Ok(objects.iter().map(|o| (o.class_id, o.score, o.bbox)).collect())
            }
            Self::Other {
                spec,
                focal_px,
                built,
            } => {
                let size = (rgb.width(), rgb.height());
                if built.as_ref().is_none_or(|(s, _)| *s != size) {
                    let f = focal_px
                        .unwrap_or_else(|| f64::from(size.0) / 2.0 / ASSUMED_HALF_FOV_DEG.to_radians().tan());
                    let k = Intrinsics::centered(size.0, size.1, f, f);
                    let d = spec.build(&k, crate::default_max_depth_m(), &mut ImageSources)?;
                    *built = Some((size, d));
                }
                let Some((_, detector)) = built.as_mut() else {
                    return Ok(Vec::new());
                };
                let frame = Frame {
                    index: index as u64,
                    timestamp_s: 0.0,
                    rgb: rgb.clone(),
                    depth: None,
                    odometry: None,
                };
                let mut out = Vec::new();
                detector.detect(&frame, &mut out).map_err(at)?;
                Ok(out
                    .into_iter()
                    .map(|d| (d.class.index(), d.score, d.bbox))
                    .collect())
            }
        }
    }
}

/// What `file:PATH` replays over an image folder: the detections file of `truss detect` on that folder
/// (frame = the image's position in name order).
struct ImageSources;

impl Sources for ImageSources {
    fn truth(&mut self) -> Result<TruthSource, SourceError> {
        Err("the oracle needs a simulated run's ground truth".into())
    }

    fn detections(&mut self, path: &Path) -> Result<DetectionSource, SourceError> {
        let mut by_frame = truss_io::read_detections(path)?;
        Ok(Box::new(move |frame, out| {
            out.extend(by_frame.remove(&frame).unwrap_or_default());
            Ok(())
        }))
    }
}

/// Scores `settings.detector` on the labelled images.
///
/// Steps: 1. the images and their label names; 2. the detector and its classes mapped onto the label
/// classes; 3. per image: read it and its labels, detect, keep mapped detections scoring `conf` or more,
/// and draw its misses (class-agnostic at IoU 0.5) where asked; 4. AP, precision and recall per label class
/// and over the mapped classes, and the confusion of classes.
///
/// # Errors
/// A missing image or label folder, a label file or COCO file that does not parse, a class id outside the
/// names, a map naming an unknown class, no images, the detector failing, an image that cannot be read or
/// written.
pub fn validate(settings: &ValSettings) -> Result<ValReport, PipelineError> {
    if !(0.0..=1.0).contains(&settings.conf) {
        return Err(PipelineError::Setting(format!(
            "--conf {} must lie in [0, 1]",
            settings.conf
        )));
    }
    // 1. Images and label names.
    let (items, label_names, unlabelled) = items(settings)?;
    if label_names.is_empty() {
        return Err(PipelineError::Setting("the labels name no classes".to_owned()));
    }
    // 2. Detector and class map.
    let mut runner = Runner::new(settings)?;
    let ClassMap {
        table,
        pairs: mapped,
        ignored,
    } = class_map(&runner.names(), &label_names, &settings.map)?;
    let classes = mapped_indices(&label_names, &mapped);
    let agnostic = Selection::Agnostic(classes.clone());
    if let Some(dir) = &settings.misses {
        let d = dir.join(MISSES_DIR);
        std::fs::create_dir_all(&d).map_err(|e| IoError::os(&d, e))?;
    }
    // 3. Per image.
    let mut scored = Vec::with_capacity(items.len());
    let mut miss_images = 0;
    for item in &items {
        let rgb = read_rgb_image(&item.image)?;
        let gt = read_labels(item, rgb.width(), rgb.height(), &label_names)?;
        let dt = runner
            .detect(item.frame, &rgb)?
            .into_iter()
            .filter(|&(_, score, _)| score >= settings.conf)
            .filter_map(|(id, score, bbox)| {
                table
                    .get(id)
                    .copied()
                    .flatten()
                    .map(|class| Dt { class, score, bbox })
            })
            .collect();
        let boxes = ImageBoxes { gt, dt };
        if let Some(dir) = &settings.misses
            && draw_misses(dir, item, rgb, &boxes, &agnostic)?
        {
            miss_images += 1;
        }
        scored.push(boxes);
    }
    // 4. The figures.
    Ok(ValReport {
        images: scored.len(),
        unlabelled,
        detector: settings.detector.describe(),
        conf: settings.conf,
        agnostic: coco_ap(&scored, &agnostic),
        classes: (0..label_names.len())
            .map(|k| coco_ap(&scored, &Selection::Class(k)))
            .collect(),
        confusion: confusion(&scored, &classes, label_names.len()),
        label_names,
        mapped,
        ignored,
        miss_images,
    })
}

/// Draws one image's misses (labels unmatched, detections unmatched, matches of another class) into
/// `dir/misses/STEM.png` when it has any; whether it did.
fn draw_misses(
    dir: &Path,
    item: &Item,
    mut rgb: RgbImage,
    boxes: &ImageBoxes,
    select: &Selection,
) -> Result<bool, PipelineError> {
    let m = match_image(boxes, select);
    let matched = &m.matches[0];
    let mut hit = vec![false; m.gt.len()];
    let mut any = false;
    for (k, &d) in m.dt.iter().enumerate() {
        let det = &boxes.dt[d];
        match matched[k] {
            Some(g) => {
                hit[g] = true;
                if boxes.gt[m.gt[g]].class != det.class {
                    draw_box(&mut rgb, det.bbox, CONFUSED_COLOUR);
                    any = true;
                }
            }
            None => {
                draw_box(&mut rgb, det.bbox, SPURIOUS_COLOUR);
                any = true;
            }
        }
    }
    for (g, _) in hit.iter().enumerate().filter(|(_, h)| !**h) {
        draw_box(&mut rgb, boxes.gt[m.gt[g]].bbox, MISSED_COLOUR);
        any = true;
    }
    if any {
        let stem = item.image.file_stem().unwrap_or_default();
        let path = dir.join(MISSES_DIR).join(stem).with_extension("png");
        write_rgb_png(&path, &rgb)?;
    }
    Ok(any)
}
