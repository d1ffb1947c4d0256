//! `truss detect`'s pipeline: a YOLO model over an image, a folder of images or a run directory, into a
//! folder of detections.csv (what `truss count --detector file:PATH` reads), objects.csv (every object of
//! the model: keypoints, mask areas), images.csv (folders) and annotated images.

use std::io::Write;
use std::path::{Path, PathBuf};

use truss_core::{Class, Detection, Frame, RgbImage};
use truss_detect::yolo::{StageTimes, YoloModel, YoloObject, truss_class};
use truss_io::{DetectionsWriter, FrameSource, IoError, RunReader, read_rgb_image, write_rgb_png};

use crate::PipelineError;
use crate::picture::{draw_box, draw_dot, track_colour};

/// What [`detect_to_folder`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DetectOutcome {
    /// Frames (or images) run.
    pub frames: u64,
    /// Objects the model found in them.
    pub objects: usize,
    /// Time in each stage, summed over the frames.
    pub times: StageTimes,
}

/// The frames of `input`: a run's or a recording's frames, or images in name order (with their file
/// names).
enum Input<'a> {
    Frames(&'a mut dyn FrameSource),
    Run(Box<RunReader>),
    Images(Vec<PathBuf>),
}

/// The frames of `input`: one image, a folder's PNG / JPEG images in name order, or a run's frames.
fn open_input(input: &Path) -> Result<Input<'static>, PipelineError> {
    if input.is_file() {
        return Ok(Input::Images(vec![input.to_owned()]));
    }
    if !input.is_dir() {
        return Err(PipelineError::Setting(format!(
            "{} is neither an image, a folder of images nor a run directory",
            input.display()
        )));
    }
    if input.join(truss_io::paths::FRAMES).is_file() {
        return Ok(Input::Run(Box::new(RunReader::open(input)?)));
    }
    let mut images: Vec<PathBuf> = std::fs::read_dir(input)
        .map_err(|e| IoError::os(input, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    images.sort();
    if images.is_empty() {
        return Err(PipelineError::Setting(format!(
            "{} holds no PNG or JPEG images and is not a run directory (no frames.csv)",
            input.display()
        )));
    }
    Ok(Input::Images(images))
}

/// Runs `model` on every frame of `input` (an image, a folder of images or a run directory), writing
/// `out`'s detections.csv (the objects of truss classes), objects.csv, images.csv (for images) and
/// annotated/ (every `annotate_every`-th frame of a run, every image).
///
/// Steps per frame: 1. read it; 2. run the model, timing its stages; 3. the objects of truss classes as
/// detections; 4. write both files' rows and, where due, the annotated image.
///
/// # Errors
/// An input that is none of the three, a frame that cannot be read, the model failing on a frame, or an
/// output that cannot be written.
pub fn detect_to_folder(
    model: &mut YoloModel,
    input: &Path,
    out: &Path,
    annotate_every: u64,
) -> Result<DetectOutcome, PipelineError> {
    detect_input(model, open_input(input)?, out, annotate_every)
}

/// [`detect_to_folder`] over the frames of any source (a recording: `truss detect REC`), annotating
/// every `annotate_every`-th frame.
///
/// # Errors
/// A frame that cannot be read, the model failing on a frame, or an output that cannot be written.
pub fn detect_source_to_folder(
    model: &mut YoloModel,
    source: &mut dyn FrameSource,
    out: &Path,
    annotate_every: u64,
) -> Result<DetectOutcome, PipelineError> {
    detect_input(model, Input::Frames(source), out, annotate_every)
}

fn detect_input(
    model: &mut YoloModel,
    mut input: Input<'_>,
    out: &Path,
    annotate_every: u64,
) -> Result<DetectOutcome, PipelineError> {
    let classes: Vec<Option<Class>> = model.names().iter().map(|n| truss_class(n)).collect();
    let os = |path: &Path| {
        let path = path.to_owned();
        move |e: std::io::Error| PipelineError::from(IoError::os(&path, e))
    };
    let annotated = out.join("annotated");
    std::fs::create_dir_all(&annotated).map_err(os(&annotated))?;
    let mut dets = DetectionsWriter::create(&out.join("detections.csv"))?;
    let objects_path = out.join("objects.csv");
    let mut objects_csv = truss_io::AtomicFile::create(&objects_path)?;
    writeln!(
        objects_csv,
        "frame,class_id,class,score,x1,y1,x2,y2,keypoints,mask_area"
    )
    .map_err(os(&objects_path))?;
    if let Input::Images(images) = &input {
        let path = out.join("images.csv");
        let mut text = String::from("frame,file\n");
        for (i, p) in images.iter().enumerate() {
            text.push_str(&format!("{i},{}\n", p.display()));
        }
        truss_io::write_atomic(&path, text.as_bytes())?;
    }
    let annotate_every = match input {
        Input::Frames(_) | Input::Run(_) => annotate_every.max(1),
        Input::Images(_) => 1,
    };
    let mut outcome = DetectOutcome::default();
    let mut objects = Vec::new();
    let mut detections = Vec::new();
    let mut next = 0usize;
    loop {
        // 1. The next frame.
        let frame = match &mut input {
            Input::Frames(source) => match source.next_frame() {
                Some(f) => f?,
                None => break,
            },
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
        // 2. The model, timed by stage.
        objects.clear();
        detections.clear();
        let t = model
            .detect_timed(&frame.rgb, &mut objects)
            .map_err(|source| PipelineError::AtFrame {
                frame: frame.index,
                source,
            })?;
        outcome.times.preprocess_s += t.preprocess_s;
        outcome.times.inference_s += t.inference_s;
        outcome.times.decode_s += t.decode_s;
        // 3. Truss classes as detections.
        for o in &objects {
            if let Some(class) = classes.get(o.class_id).copied().flatten() {
                detections.push(Detection {
                    class,
                    score: o.score,
                    bbox: o.bbox,
                });
            }
        }
        // 4. The rows and the picture.
        write_objects(&mut objects_csv, frame.index, &objects, model.names()).map_err(os(&objects_path))?;
        dets.write(frame.index, &detections)?;
        if frame.index % annotate_every == 0 {
            let mut img = frame.rgb.clone();
            annotate(&mut img, &objects);
            write_rgb_png(&annotated.join(format!("{:06}.png", frame.index)), &img)?;
        }
        outcome.objects += objects.len();
        outcome.frames += 1;
    }
    dets.finish()?;
    objects_csv.commit()?;
    Ok(outcome)
}

/// Appends one frame's objects to objects.csv: keypoints as `x:y:v` separated by `;`, the mask's area.
fn write_objects(
    f: &mut impl Write,
    frame: u64,
    objects: &[YoloObject],
    names: &[String],
) -> std::io::Result<()> {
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
