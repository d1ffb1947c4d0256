//! `truss val`: a detector scored on labelled images (the counterpart of ultralytics' `yolo val`): AP50,
//! AP50-95, precision and recall per label class and over the mapped classes, the confusion of classes;
//! the work is truss-pipeline's `validate`.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::Args;
use truss_detect::DetectorSpec;
use truss_metrics::detection::ApFigures;
use truss_pipeline::{Labels, ValReport, ValSettings};

/// ultralytics' `yolo val` confidence: AP wants every candidate.
const DEFAULT_CONF: f32 = 0.001;

/// Flags of `truss val`.
#[derive(Args)]
pub struct ValArgs {
    /// Folder of images (.png, .jpg, .jpeg).
    pub images: PathBuf,
    /// The labels: a folder of YOLO label files (STEM.txt per image, `class cx cy w h` normalised; an
    /// image without one has no objects) or a COCO ground-truth .json file.
    #[arg(long)]
    pub labels: PathBuf,
    /// The detector, in `truss count`'s grammar: yolo[:MODEL.onnx], yolo-ort[:MODEL.onnx], color[:KEY=VALUE,...]
    /// or file:DETECTIONS.csv (what `truss detect` wrote for this folder). [default: yolo, the bundled model]
    #[arg(long, value_name = "SPEC")]
    pub detector: Option<DetectorSpec>,
    /// A YOLO ONNX model: the same as --detector yolo:MODEL.
    #[arg(long, conflicts_with = "detector")]
    pub model: Option<PathBuf>,
    /// Class names replacing the YOLO model's `names` metadata, comma-separated, id order.
    #[arg(long, value_delimiter = ',')]
    pub names: Option<Vec<String>>,
    /// Detections scoring below this are dropped (precision and recall are those of the rest).
    #[arg(long, default_value_t = DEFAULT_CONF)]
    pub conf: f32,
    /// The YOLO labels' class names, comma-separated, in id order (0, 1, ...).
    #[arg(long, value_delimiter = ',', conflicts_with = "data")]
    pub label_names: Option<Vec<String>>,
    /// An ultralytics dataset file whose `names:` are the YOLO labels' class names [default: data.yaml
    /// beside the labels folder, if there is one].
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Detector classes onto label classes, DETECTOR=LABEL comma-separated, e.g.
    /// fruit_immature=green,fruit_mature=red; detector classes left out are ignored [default: classes of
    /// the same name].
    #[arg(long, value_delimiter = ',', value_name = "DETECTOR=LABEL")]
    pub map: Vec<String>,
    /// Focal length in pixels for the colour detector's expected fruit sizes [default: a 70° lens].
    #[arg(long)]
    pub focal_px: Option<f64>,
    /// Print the figures as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write val.json and misses/ (each image with a miss: labels not found in yellow, spurious detections
    /// in magenta, found in another class in cyan) here; empty, or an earlier `truss val` output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into --out even when it holds other files (those are kept).
    #[arg(long)]
    pub force: bool,
}

/// The YOLO labels' class names: --label-names, --data, or data.yaml beside the labels folder.
fn label_names(args: &ValArgs) -> Result<Vec<String>> {
    if let Some(names) = &args.label_names {
        return Ok(names.iter().map(|n| n.trim().to_owned()).collect());
    }
    if let Some(data) = &args.data {
        return Ok(truss_io::read_dataset_names(data)?);
    }
    let beside = args
        .labels
        .parent()
        .unwrap_or_else(|| Path::new("."))
        .join("data.yaml");
    if beside.is_file() {
        return Ok(truss_io::read_dataset_names(&beside)?);
    }
    bail!(
        "--labels {}: YOLO labels need their class names: --label-names a,b (ids 0, 1, ... in order) or --data data.yaml",
        args.labels.display()
    )
}

/// The settings the flags name.
fn settings(args: &ValArgs) -> Result<ValSettings> {
    let coco = args
        .labels
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let labels = if coco {
        if args.label_names.is_some() || args.data.is_some() {
            bail!(
                "--labels {}: a COCO file names its own classes; drop --label-names / --data",
                args.labels.display()
            );
        }
        Labels::Coco(args.labels.clone())
    } else {
        Labels::Yolo {
            dir: args.labels.clone(),
            names: label_names(args)?,
        }
    };
    let mut map = Vec::with_capacity(args.map.len());
    for pair in &args.map {
        let Some((m, l)) = pair.split_once('=') else {
            bail!("--map {pair:?} must be DETECTOR=LABEL, e.g. fruit_mature=red");
        };
        map.push((m.trim().to_owned(), l.trim().to_owned()));
    }
    let detector = match (&args.detector, &args.model) {
        (Some(spec), _) => spec.clone(),
        (None, Some(m)) => DetectorSpec::Yolo(Some(m.clone()), truss_detect::yolo::RuntimeKind::Tract),
        (None, None) => DetectorSpec::default(),
    };
    Ok(ValSettings {
        images: args.images.clone(),
        labels,
        detector,
        model_names: args.names.clone(),
        conf: args.conf,
        map,
        focal_px: args.focal_px,
        misses: args.out.clone(),
    })
}

/// Runs `truss val`.
pub fn val(args: &ValArgs) -> Result<()> {
    let settings = settings(args)?;
    if let Some(out) = &args.out {
        truss_io::prepare_output(out, &truss_io::VAL_OUTPUT, args.force)?;
    }
    let report = truss_pipeline::validate(&settings)?;
    let json = report.to_json();
    if let Some(out) = &args.out {
        truss_io::write_json(&out.join(truss_io::VAL_OUTPUT.manifest), &json)?;
    }
    if args.json {
        println!("{json}");
    } else {
        print!("{}", table(&report));
    }
    if !report.ignored.is_empty() {
        eprintln!(
            "note: detector classes mapped onto no label class, ignored: {}",
            report.ignored.join(", ")
        );
    }
    if report.unlabelled > 0 {
        eprintln!(
            "note: {} of {} images have no label file: scored as images without objects",
            report.unlabelled, report.images
        );
    }
    Ok(())
}

/// The report as a table.
fn table(r: &ValReport) -> String {
    let fmt = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.3}"));
    let row = |name: &str, f: &ApFigures| {
        format!(
            "{name:<16} {:>7} {:>7} {:>6.3} {:>6.3} {:>7} {:>8}\n",
            f.labels,
            f.detections,
            f.precision,
            f.recall,
            fmt(f.ap50),
            fmt(f.ap50_95)
        )
    };
    let pairs: Vec<String> = r.mapped.iter().map(|(m, l)| format!("{m} -> {l}")).collect();
    let mut s = format!(
        "{} images, detector {}, conf {}; {}\n{:<16} {:>7} {:>7} {:>6} {:>6} {:>7} {:>8}\n",
        r.images,
        r.detector,
        r.conf,
        pairs.join(", "),
        "class",
        "labels",
        "dets",
        "P",
        "R",
        "AP50",
        "AP50-95"
    );
    s.push_str(&row("all (any class)", &r.agnostic));
    for (name, f) in r.label_names.iter().zip(&r.classes) {
        s.push_str(&row(name, f));
    }
    let mapped = r.mapped_classes();
    if mapped.len() > 1 {
        s.push_str("matched at IoU 0.5 regardless of class (rows: label, columns: detection):\n");
        s.push_str(&format!("{:<16}", ""));
        for &c in &mapped {
            s.push_str(&format!(" {:>10}", r.label_names[c]));
        }
        s.push_str(&format!(" {:>10}\n", "missed"));
        for &g in &mapped {
            s.push_str(&format!("{:<16}", r.label_names[g]));
            for &d in &mapped {
                s.push_str(&format!(" {:>10}", r.confusion.matched[g][d]));
            }
            s.push_str(&format!(" {:>10}\n", r.confusion.missed[g]));
        }
        s.push_str(&format!("{:<16}", "spurious"));
        for &d in &mapped {
            s.push_str(&format!(" {:>10}", r.confusion.spurious[d]));
        }
        s.push('\n');
    }
    if r.miss_images > 0 {
        s.push_str(&format!("{} images with misses drawn\n", r.miss_images));
    }
    s
}
