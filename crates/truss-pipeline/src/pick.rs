//! `truss pick`'s pipeline (seed 001): RGB-D frames — every frame of a run directory or recording, or one
//! image + depth pair — through a pose model's fruit (five keypoints) and a segmentation model's pedicels
//! into [`truss_pick::pick_frame`], written as `picks.csv` with annotated frames.
//!
//! The models plug in through two small traits, [`FruitFinder`] and [`PedicelFinder`]: ultralytics pose and
//! seg ONNX models ([`PoseModel`], [`SegModel`], adapted by [`fruit_detections`] and [`pedicel_masks`]), or
//! on a simulated run the oracle of [`crate::pick_oracle`].

use std::path::Path;
use std::time::Instant;

use truss_core::{Camera, Frame};
use truss_io::{AtomicFile, FrameSource, IoError, read_depth_png, read_rgb_image, write_rgb_png};
pub use truss_pick::{
    CameraPose, FruitDetection, FruitPick, Keypoint, PedicelMask, PickInput, PickSettings, PickStatus,
};

use crate::PipelineError;
pub use crate::pick_draw::annotate;
use crate::pick_finders::Finders;
pub use crate::pick_models::{
    PEDICEL_NAMES, PoseModel, SegModel, check_pose_model, check_seg_model, fruit_detections, merge_mirrored,
    pedicel_class, pedicel_masks,
};

/// The folder of annotated frames inside a pick output.
pub const ANNOTATED_DIR: &str = "annotated";
/// The picks file inside a pick output.
pub const PICKS_FILE: &str = "picks.csv";

/// What finds the fruit with their five keypoints in a frame: a pose model, or the oracle. `Send`: it runs
/// beside the pedicel finder ([`find_in_frame`]).
pub trait FruitFinder: Send {
    /// Appends the fruit of `frame` to `out`.
    ///
    /// # Errors
    /// The model failed, or its output is not seed 001's five keypoints per fruit.
    fn fruits(&mut self, frame: &Frame, out: &mut Vec<FruitDetection>) -> Result<(), PipelineError>;
}

/// What finds the pedicel instances in a frame: a segmentation model, the oracle, or nothing. `Send`: it
/// runs beside the fruit finder ([`find_in_frame`]).
pub trait PedicelFinder: Send {
    /// Appends the pedicels of `frame` to `out`.
    ///
    /// # Errors
    /// The model failed.
    fn pedicels(&mut self, frame: &Frame, out: &mut Vec<PedicelMask>) -> Result<(), PipelineError>;
}

/// A pedicel finder that finds none: every fruit comes out `no_pedicel` (a pose model without a seg model
/// still gives keypoints, P3 and the growth vector).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoPedicels;

impl PedicelFinder for NoPedicels {
    fn pedicels(&mut self, _: &Frame, _: &mut Vec<PedicelMask>) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// One colour image with its aligned depth image as a one-frame [`FrameSource`] (frame 0, no odometry).
pub struct ImagePair {
    camera: Camera,
    frame: Option<Frame>,
}

impl ImagePair {
    /// Reads the colour image at `rgb` and the 16-bit depth PNG at `depth` (in `camera`'s depth scale).
    ///
    /// # Errors
    /// Either file missing or undecodable, depth that is not 16-bit grey.
    pub fn open(rgb: &Path, depth: &Path, camera: Camera) -> Result<Self, PipelineError> {
        let frame = Frame {
            index: 0,
            timestamp_s: 0.0,
            rgb: read_rgb_image(rgb)?,
            depth: Some(read_depth_png(depth, camera.depth_scale_m)?),
            odometry: None,
        };
        Ok(Self {
            camera,
            frame: Some(frame),
        })
    }
}

impl FrameSource for ImagePair {
    fn camera(&self) -> &Camera {
        &self.camera
    }

    fn next_frame(&mut self) -> Option<Result<Frame, IoError>> {
        self.frame.take().map(Ok)
    }
}

/// How [`pick_source`] runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickOptions {
    /// The picking pipeline's settings.
    pub settings: PickSettings,
    /// Annotate every Nth frame (1: every frame).
    pub annotate_every: u64,
}

impl Default for PickOptions {
    fn default() -> Self {
        Self {
            settings: PickSettings::default(),
            annotate_every: 1,
        }
    }
}

/// Seconds spent in each stage of [`pick_source`], summed over the frames.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PickTimes {
    /// Reading and decoding the frames.
    pub read_s: f64,
    /// The fruit and pedicel finders (the models).
    pub find_s: f64,
    /// [`truss_pick::pick_frame`].
    pub pick_s: f64,
    /// Drawing and writing the annotated frames and picks.csv.
    pub write_s: f64,
}

impl PickTimes {
    /// The whole pipeline's time.
    #[must_use]
    pub fn total_s(&self) -> f64 {
        self.read_s + self.find_s + self.pick_s + self.write_s
    }

    /// Milliseconds per frame over `frames` frames: read, models, pick, annotate + write.
    #[must_use]
    pub fn ms_per_frame(&self, frames: u64) -> [f64; 4] {
        [self.read_s, self.find_s, self.pick_s, self.write_s].map(|s| s * 1e3 / frames.max(1) as f64)
    }

    /// [`PickTimes::ms_per_frame`] as the JSON object `truss pick` and `truss bench pick` print.
    #[must_use]
    pub fn ms_per_frame_json(&self, frames: u64) -> serde_json::Value {
        let [read, models, pick, write] = self.ms_per_frame(frames);
        serde_json::json!({ "read": read, "models": models, "pick": pick, "write": write })
    }
}

/// What [`pick_source`] did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PickOutcome {
    /// Frames picked.
    pub frames: u64,
    /// Fruit found in them.
    pub fruits: usize,
    /// Pedicel instances found in them.
    pub pedicels: usize,
    /// Fruit per status, in [`PickStatus::ALL`]'s order.
    pub by_status: [usize; PickStatus::ALL.len()],
    /// Time per stage.
    pub times: PickTimes,
}

impl PickOutcome {
    /// Fruit of `status`.
    #[must_use]
    pub fn count(&self, status: PickStatus) -> usize {
        PickStatus::ALL
            .iter()
            .position(|&s| s == status)
            .map_or(0, |i| self.by_status[i])
    }

    /// The outcome as `truss pick --json` prints it, with where the fruit, the keypoint refiner and the
    /// pedicels came from.
    #[must_use]
    pub fn to_json(&self, finders: &Finders) -> serde_json::Value {
        let statuses: serde_json::Map<String, serde_json::Value> = PickStatus::ALL
            .iter()
            .map(|s| (s.name().to_owned(), self.count(*s).into()))
            .collect();
        serde_json::json!({
            "frames": self.frames,
            "fruits": self.fruits,
            "pedicels": self.pedicels,
            "fruit_source": finders.fruit_name(),
            "keypoint_refiner": finders.refiner_name(),
            "pedicel_source": finders.pedicel_name(),
            "statuses": statuses,
            "ms_per_frame": self.times.ms_per_frame_json(self.frames),
        })
    }
}

/// The camera's pose in the track frame for a frame: along the track by its odometry, as truss-count
/// places fruit (the origin for frames without odometry).
#[must_use]
pub fn camera_pose(frame: &Frame) -> CameraPose {
    frame
        .odometry
        .map_or_else(CameraPose::identity, |o| CameraPose::along_track(o.x_m))
}

/// Step 2 of a frame: its fruit into `found` and its pedicels into `masks`, found at once on two threads
/// (tract runs each model on one core, so a pose and a seg model take the time of the slower).
///
/// # Errors
/// Either finder's failure (the fruit finder's when both fail).
pub fn find_in_frame(
    fruits: &mut dyn FruitFinder,
    pedicels: &mut dyn PedicelFinder,
    frame: &Frame,
    found: &mut Vec<FruitDetection>,
    masks: &mut Vec<PedicelMask>,
) -> Result<(), PipelineError> {
    std::thread::scope(|s| {
        let seg = s.spawn(|| pedicels.pedicels(frame, masks));
        let pose = fruits.fruits(frame, found);
        let seg = seg
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        pose.and(seg)
    })
}

/// Runs every frame of `source` through `fruits`, `pedicels` and [`truss_pick::pick_frame`], writing
/// `out/picks.csv` (last, whole or not at all) and `out/annotated/NNNNNN.png` for every
/// `annotate_every`-th frame. `out` must exist (`truss_io::prepare_output` with `PICK_OUTPUT`).
///
/// Steps per frame: 1. read it (frames without depth refused); 2. the fruit and pedicels; 3. pick them
/// (the camera's pose from the odometry, [`camera_pose`]); 4. count statuses and, where due, write the
/// annotated frame. Then 5. picks.csv.
///
/// # Errors
/// A frame that cannot be read or has no depth, a finder failing, the pipeline refusing its input, or an
/// output that cannot be written.
pub fn pick_source(
    source: &mut dyn FrameSource,
    fruits: &mut dyn FruitFinder,
    pedicels: &mut dyn PedicelFinder,
    out: &Path,
    options: &PickOptions,
) -> Result<PickOutcome, PipelineError> {
    options.settings.validate()?;
    let annotated = out.join(ANNOTATED_DIR);
    std::fs::create_dir_all(&annotated).map_err(|e| IoError::os(&annotated, e))?;
    let k = source.camera().intrinsics;
    let every = options.annotate_every.max(1);
    let mut outcome = PickOutcome::default();
    let mut picks: Vec<FruitPick> = Vec::new();
    let (mut found, mut masks) = (Vec::new(), Vec::new());
    loop {
        // 1. The next frame, with depth.
        let t0 = Instant::now();
        let Some(frame) = source.next_frame() else { break };
        let frame = frame?;
        let Some(depth) = frame.depth.as_ref() else {
            return Err(PipelineError::Setting(format!(
                "frame {} has no depth: truss pick needs RGB-D frames (a depth image aligned to the colour \
                 image)",
                frame.index
            )));
        };
        // 2. Fruit and pedicels.
        let t1 = Instant::now();
        found.clear();
        masks.clear();
        find_in_frame(fruits, pedicels, &frame, &mut found, &mut masks)?;
        // 3. Picking.
        let t2 = Instant::now();
        let input = PickInput {
            frame: frame.index,
            rgb: &frame.rgb,
            depth,
            intrinsics: k,
            pose: camera_pose(&frame),
            fruits: &found,
            pedicels: &masks,
        };
        let frame_picks =
            truss_pick::pick_frame(&input, &options.settings).map_err(|source| PipelineError::PickAt {
                frame: frame.index,
                source,
            })?;
        // 4. Statuses and the annotated frame.
        let t3 = Instant::now();
        for p in &frame_picks {
            if let Some(i) = PickStatus::ALL.iter().position(|&s| s == p.status) {
                outcome.by_status[i] += 1;
            }
        }
        if frame.index % every == 0 {
            let mut img = frame.rgb.clone();
            annotate(&mut img, &k, &frame_picks, &masks);
            write_rgb_png(&annotated.join(format!("{:06}.png", frame.index)), &img)?;
        }
        outcome.frames += 1;
        outcome.fruits += frame_picks.len();
        outcome.pedicels += masks.len();
        picks.extend(frame_picks);
        let t4 = Instant::now();
        outcome.times.read_s += (t1 - t0).as_secs_f64();
        outcome.times.find_s += (t2 - t1).as_secs_f64();
        outcome.times.pick_s += (t3 - t2).as_secs_f64();
        outcome.times.write_s += (t4 - t3).as_secs_f64();
    }
    // 5. picks.csv, whole or not at all.
    let t = Instant::now();
    let path = out.join(PICKS_FILE);
    let mut file = AtomicFile::create(&path)?;
    truss_pick::write_picks(&mut file, &picks)?;
    file.commit()?;
    outcome.times.write_s += t.elapsed().as_secs_f64();
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::BBox;

    /// A finder giving one fruit (or failing), and one giving one pedicel (or failing), to run side by side.
    struct Fruits(bool);
    impl FruitFinder for Fruits {
        fn fruits(&mut self, _: &Frame, out: &mut Vec<FruitDetection>) -> Result<(), PipelineError> {
            if self.0 {
                return Err(PipelineError::Setting("the fruit finder failed".into()));
            }
            out.push(FruitDetection {
                class_id: 0,
                class: "fruit_mature".into(),
                score: 0.8,
                bbox: BBox::new(0.0, 0.0, 2.0, 2.0),
                keypoints: vec![Keypoint::default(); truss_core::TOMATO_KEYPOINTS],
            });
            Ok(())
        }
    }
    struct Pedicels(bool);
    impl PedicelFinder for Pedicels {
        fn pedicels(&mut self, _: &Frame, out: &mut Vec<PedicelMask>) -> Result<(), PipelineError> {
            if self.0 {
                return Err(PipelineError::Setting("the pedicel finder failed".into()));
            }
            out.push(PedicelMask {
                score: 0.5,
                x: 0,
                y: 0,
                width: 1,
                height: 1,
                bits: vec![true],
            });
            Ok(())
        }
    }

    #[test]
    fn both_finders_run_and_either_failure_is_the_frames() {
        let frame = Frame {
            index: 0,
            timestamp_s: 0.0,
            rgb: truss_core::RgbImage::new(4, 4, vec![0; 48]).unwrap(),
            depth: None,
            odometry: None,
        };
        let run = |f: bool, p: bool| {
            let (mut found, mut masks) = (Vec::new(), Vec::new());
            let r = find_in_frame(&mut Fruits(f), &mut Pedicels(p), &frame, &mut found, &mut masks);
            (r.map_err(|e| e.to_string()), found.len(), masks.len())
        };
        assert_eq!(run(false, false), (Ok(()), 1, 1));
        assert_eq!(run(false, true).0, Err("the pedicel finder failed".into()));
        assert_eq!(run(true, false).0, Err("the fruit finder failed".into()));
        assert_eq!(run(true, true).0, Err("the fruit finder failed".into()));
    }
}
