//! `truss detect`: a YOLO ONNX model (`--detector yolo[:MODEL.onnx]`, the grammar of `truss count`) on an
//! image, a folder of images or a run directory; writes the detections `truss count --detector file:PATH`
//! reads, every object of the model, and annotated images.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_core::{Class, Detection, Frame, RgbImage};
use truss_detect::DetectorSpec;
use truss_detect::yolo::{
    DecodeConfig, RuntimeKind, StageTimes, YoloConfig, YoloModel, YoloObject, load_model, names_preview,
    truss_class,
};
use truss_io::{DetectionsWriter, FrameSource, RunReader, read_rgb_image, write_rgb_png};

use crate::show::{draw_box, draw_dot, track_colour};

/// Flags of `truss detect`.
#[derive(Args)]
pub struct DetectArgs {
    /// An image (PNG / JPEG), a folder of images, or a run directory.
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
    /// Output directory: detections.csv, objects.csv, images.csv (folders) and annotated/.
    #[arg(long, default_value = "truss-detect")]
    pub out: PathBuf,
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
    /// On a run directory, annotate every Nth frame (images and folders: every image).
    #[arg(long, default_value_t = 50)]
    pub annotate_every: u64,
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

/// The frames of `input`: a run's frames, or images in name order (with their file names).
enum Input {
    Run(Box<RunReader>),
    Images(Vec<PathBuf>),
}

fn open_input(input: &Path) -> Result<Input> {
    if input.is_file() {
        return Ok(Input::Images(vec![input.to_owned()]));
    }
    if !input.is_dir() {
        bail!(
            "{} is neither an image, a folder of images nor a run directory",
            input.display()
        );
    }
    if input.join(truss_io::paths::FRAMES).is_file() {
        return Ok(Input::Run(Box::new(RunReader::open(input)?)));
    }
    let mut images: Vec<PathBuf> = std::fs::read_dir(input)
        .with_context(|| format!("reading {}", input.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    images.sort();
    if images.is_empty() {
        bail!(
            "{} holds no PNG or JPEG images and is not a run directory (no frames.csv)",
            input.display()
        );
    }
    Ok(Input::Images(images))
}

/// Runs `truss detect`.
pub fn detect(args: &DetectArgs) -> Result<()> {
    let mut model = load(args)?;
    let classes: Vec<Option<Class>> = model.names().iter().map(|n| truss_class(n)).collect();
    if classes.iter().all(Option::is_none) {
        eprintln!(
            "note: none of the model's classes ({}) is a truss class; detections.csv stays empty (objects.csv has them all)",
            names_preview(model.names())
        );
    }
    let out = &args.out;
    std::fs::create_dir_all(out.join("annotated")).with_context(|| format!("creating {}", out.display()))?;
    let mut dets = DetectionsWriter::create(&out.join("detections.csv"))?;
    let mut objects_csv = std::io::BufWriter::new(
        std::fs::File::create(out.join("objects.csv"))
            .with_context(|| format!("creating {}/objects.csv", out.display()))?,
    );
    writeln!(
        objects_csv,
        "frame,class_id,class,score,x1,y1,x2,y2,keypoints,mask_area"
    )?;
    let mut input = open_input(&args.input)?;
    if let Input::Images(images) = &input {
        let mut f = std::io::BufWriter::new(std::fs::File::create(out.join("images.csv"))?);
        writeln!(f, "frame,file")?;
        for (i, p) in images.iter().enumerate() {
            writeln!(f, "{i},{}", p.display())?;
        }
        f.flush()?;
    }
    let annotate_every = match input {
        Input::Run(_) => args.annotate_every.max(1),
        Input::Images(_) => 1,
    };
    let (mut frames, mut n_objects, mut times) = (0u64, 0usize, StageTimes::default());
    let mut objects = Vec::new();
    let mut detections = Vec::new();
    let mut next = 0usize;
    loop {
        let frame = match &mut input {
            Input::Run(reader) => match reader.next_frame() {
                Some(f) => f?,
                None => break,
            },
            Input::Images(images) => match images.get(next) {
                Some(p) => Frame {
                    index: next as u64,
                    timestamp_s: 0.0,
                    rgb: read_rgb_image(p)?,
                    depth: None,
                    odometry: None,
                },
                None => break,
            },
        };
        next += 1;
        objects.clear();
        detections.clear();
        let t = model
            .detect_timed(&frame.rgb, &mut objects)
            .with_context(|| format!("frame {}", frame.index))?;
        times.preprocess_s += t.preprocess_s;
        times.inference_s += t.inference_s;
        times.decode_s += t.decode_s;
        for o in &objects {
            if let Some(class) = classes.get(o.class_id).copied().flatten() {
                detections.push(Detection {
                    class,
                    score: o.score,
                    bbox: o.bbox,
                });
            }
        }
        write_objects(&mut objects_csv, frame.index, &objects, model.names())?;
        dets.write(frame.index, &detections)?;
        if frame.index % annotate_every == 0 {
            let mut img = frame.rgb.clone();
            annotate(&mut img, &objects);
            write_rgb_png(
                &out.join("annotated").join(format!("{:06}.png", frame.index)),
                &img,
            )?;
        }
        n_objects += objects.len();
        frames += 1;
    }
    dets.finish()?;
    objects_csv.flush()?;
    let per = |s: f64| s * 1e3 / frames.max(1) as f64;
    println!(
        "{frames} frames, {n_objects} objects; per frame: preprocess {:.1} ms, inference {:.1} ms, decode {:.1} ms -> {}",
        per(times.preprocess_s),
        per(times.inference_s),
        per(times.decode_s),
        out.display()
    );
    Ok(())
}

/// Appends one frame's objects to objects.csv: keypoints as `x:y:v` separated by `;`, the mask's area.
fn write_objects(f: &mut impl Write, frame: u64, objects: &[YoloObject], names: &[String]) -> Result<()> {
    for o in objects {
        let b = &o.bbox;
        let kpts: Vec<String> = o
            .keypoints
            .iter()
            .map(|k| format!("{:.1}:{:.1}:{:.3}", k.x, k.y, k.visibility))
            .collect();
        writeln!(
            f,
            "{frame},{},{},{:.4},{:.2},{:.2},{:.2},{:.2},{},{}",
            o.class_id,
            names.get(o.class_id).map_or("?", String::as_str),
            o.score,
            b.x1,
            b.y1,
            b.x2,
            b.y2,
            kpts.join(";"),
            o.mask.as_ref().map_or(0, truss_detect::yolo::Mask::area)
        )?;
    }
    Ok(())
}

/// Draws each object: its mask tinted, its box and keypoints in its class's colour.
fn annotate(img: &mut RgbImage, objects: &[YoloObject]) {
    for o in objects {
        let colour = track_colour(o.class_id as u64 + 1);
        if let Some(m) = &o.mask {
            tint(img, m, colour);
        }
        draw_box(img, o.bbox, colour);
        for k in &o.keypoints {
            draw_dot(img, k.x, k.y, colour);
        }
    }
}

/// Blends `colour` over the mask's pixels.
fn tint(img: &mut RgbImage, m: &truss_detect::yolo::Mask, colour: [u8; 3]) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    let data = img.as_bytes_mut();
    for (i, _) in m.bits.iter().enumerate().filter(|(_, b)| **b) {
        let (x, y) = (m.x + (i % m.width) as i64, m.y + (i / m.width) as i64);
        if (0..w).contains(&x) && (0..h).contains(&y) {
            let p = ((y * w + x) * 3) as usize;
            for c in 0..3 {
                data[p + c] = ((u16::from(data[p + c]) + u16::from(colour[c])) / 2) as u8;
            }
        }
    }
}
