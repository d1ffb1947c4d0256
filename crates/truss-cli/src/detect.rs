//! `truss detect`: a YOLO ONNX model (`--detector yolo[:MODEL.onnx]`, the grammar of `truss count`) on an
//! image, a folder of images, a run directory or a recording; writes the detections `truss count --detector file:PATH`
//! reads, every object of the model, and annotated images.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_detect::DetectorSpec;
use truss_detect::yolo::{
    DecodeConfig, RuntimeKind, YoloConfig, YoloModel, load_model, names_preview, truss_class,
};

/// Flags of `truss detect`.
#[derive(Args)]
pub struct DetectArgs {
    /// An image (PNG / JPEG), a folder of images, a run directory, or a recording (.mcap, .db3, .bag,
    /// a rosbag2 folder).
    pub input: PathBuf,
    /// The YOLO ONNX model (ultralytics detect / v5 / pose / seg layout), in `truss count`'s grammar:
    /// yolo[:MODEL.onnx] on tract (pure Rust) or yolo-ort[:MODEL.onnx] on ONNX Runtime (build with
    /// --features ort, set ORT_DYLIB_PATH); without a path, truss's bundled model. [default: yolo]
    #[arg(long, value_name = "SPEC")]
    pub detector: Option<DetectorSpec>,
    /// Hidden alias, kept for scripts written before --detector: `--model M.onnx` is `--detector yolo:M.onnx`.
    #[arg(long, hide = true, conflicts_with = "detector")]
    pub model: Option<PathBuf>,
    /// Hidden alias, kept for scripts written before --detector: `--runtime ort` makes the model's spec
    /// `yolo-ort` (`tract`, the default, `yolo`).
    #[arg(long, hide = true, conflicts_with = "detector")]
    pub runtime: Option<RuntimeKind>,
    /// Output directory: detections.csv, objects.csv, images.csv (folders) and annotated/; empty, or an
    /// earlier `truss detect` output (replaced).
    #[arg(long, default_value = "truss-detect")]
    pub out: PathBuf,
    /// Write into `--out` even when it holds other files (those are kept).
    #[arg(long)]
    pub force: bool,
    /// Confidence threshold.
    #[arg(long, default_value_t = DecodeConfig::default().conf)]
    pub conf: f32,
    /// NMS IoU threshold (per class).
    #[arg(long, default_value_t = DecodeConfig::default().iou)]
    pub iou: f32,
    /// NMS IoU of one class instead of --iou, as NAME=IOU (repeatable), e.g. truss=0.65.
    #[arg(long, value_name = "NAME=IOU")]
    pub class_iou: Vec<String>,
    /// Boxes of one class scoring SCORE or more are dropped only when they overlap a better one by more
    /// than IOU, as NAME=SCORE:IOU (repeatable), e.g. truss=0.65:0.65, for objects that hang behind one
    /// another (`truss count` decodes with plain per-class NMS).
    #[arg(long, value_name = "NAME=SCORE:IOU")]
    pub confident_iou: Vec<String>,
    /// Class names replacing the model's `names` metadata, comma-separated, in class-id order.
    #[arg(long, value_delimiter = ',')]
    pub names: Option<Vec<String>>,
    /// Runtime threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// On a run directory or a recording, annotate every Nth frame (images and folders: every image).
    #[arg(long, default_value_t = 50)]
    pub annotate_every: u64,
    #[command(flatten)]
    pub topics: crate::recording::TopicArgs,
}

/// The model file (`None`: the bundled model) and runtime the flags name.
fn model_spec(args: &DetectArgs) -> Result<(Option<PathBuf>, RuntimeKind)> {
    match &args.detector {
        Some(DetectorSpec::Yolo(path, runtime)) => Ok((path.clone(), *runtime)),
        Some(other) => bail!(
            "--detector {}: truss detect runs YOLO models (yolo[:MODEL.onnx] or yolo-ort[:MODEL.onnx]); \
             the other detectors run inside truss count",
            other.name()
        ),
        None => Ok((args.model.clone(), args.runtime.unwrap_or_default())),
    }
}

/// Loads the model with the flags' settings.
fn load(args: &DetectArgs) -> Result<YoloModel> {
    if !(0.0..=1.0).contains(&args.conf) || !(0.0..=1.0).contains(&args.iou) {
        bail!("--conf {} and --iou {} must lie in [0, 1]", args.conf, args.iou);
    }
    let (path, runtime) = model_spec(args)?;
    let config = YoloConfig {
        runtime,
        threads: args.threads,
        decode: DecodeConfig {
            conf: args.conf,
            iou: args.iou,
            ..DecodeConfig::default()
        },
        names: args.names.clone(),
    };
    let mut model = load_model(path.as_deref(), &config)?;
    for spec in &args.class_iou {
        let (name, iou) = spec
            .split_once('=')
            .and_then(|(n, v)| Some((n, v.trim().parse::<f32>().ok()?)))
            .with_context(|| format!("--class-iou {spec:?} must be NAME=IOU, e.g. truss=0.65"))?;
        model.set_class_iou(name.trim(), iou)?;
    }
    for spec in &args.confident_iou {
        let parsed = spec.split_once('=').and_then(|(n, v)| {
            let (score, iou) = v.split_once(':')?;
            Some((
                n,
                score.trim().parse::<f32>().ok()?,
                iou.trim().parse::<f32>().ok()?,
            ))
        });
        let (name, score, iou) = parsed.with_context(|| {
            format!("--confident-iou {spec:?} must be NAME=SCORE:IOU, e.g. truss=0.65:0.65")
        })?;
        model.set_class_confident(name.trim(), score, iou)?;
    }
    Ok(model)
}

/// Runs `truss detect`.
pub fn detect(args: &DetectArgs) -> Result<()> {
    let mut model = load(args)?;
    if model.names().iter().all(|n| truss_class(n).is_none()) {
        eprintln!(
            "note: none of the model's classes ({}) is a truss class; detections.csv stays empty (objects.csv has them all)",
            names_preview(model.names())
        );
    }
    truss_io::prepare_output(&args.out, &truss_io::DETECT_OUTPUT, args.force)?;
    let o = if crate::recording::is_recording(&args.input) {
        let mut source = crate::recording::open_source(&args.input, &args.topics)?;
        let o =
            truss_pipeline::detect_source_to_folder(&mut model, &mut source, &args.out, args.annotate_every)?;
        crate::recording::report_stats(&source);
        o
    } else {
        truss_pipeline::detect_to_folder(&mut model, &args.input, &args.out, args.annotate_every)?
    };
    let per = |s: f64| s * 1e3 / o.frames.max(1) as f64;
    println!(
        "{} frames, {} objects; per frame: preprocess {:.1} ms, inference {:.1} ms, decode {:.1} ms -> {}",
        o.frames,
        o.objects,
        per(o.times.preprocess_s),
        per(o.times.inference_s),
        per(o.times.decode_s),
        args.out.display()
    );
    Ok(())
}
