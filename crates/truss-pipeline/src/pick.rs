//! `truss pick`'s pipeline (seed 001): RGB-D frames — every frame of a run directory or recording, or one
//! image + depth pair — through a pose model's fruit (five keypoints) and a segmentation model's pedicels
//! into [`truss_pick::pick_frame`], written as `picks.csv` with annotated frames.
//!
//! The models plug in through two small traits, [`FruitFinder`] and [`PedicelFinder`]: ultralytics pose and
//! seg ONNX models ([`PoseModel`], [`SegModel`], adapted by [`fruit_detections`] and [`pedicel_masks`]), or
//! on a simulated run the oracle of [`crate::pick_oracle`].

use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, mpsc};
use std::time::Instant;

use truss_core::{Camera, Frame, Intrinsics};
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

/// Seconds spent in each stage of [`pick_source`], summed over the frames, and the whole run's. The
/// finders run beside each other and beside reading, picking and writing, so the stages add up to more
/// than the whole.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PickTimes {
    /// Reading and decoding the frames.
    pub read_s: f64,
    /// The fruit and pedicel finders (the models): per frame the slower of the two.
    pub find_s: f64,
    /// [`truss_pick::pick_frame`].
    pub pick_s: f64,
    /// Drawing and writing the annotated frames and picks.csv.
    pub write_s: f64,
    /// The whole run, wall clock.
    pub wall_s: f64,
}

impl PickTimes {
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

/// One frame's fruit into `found` and its pedicels into `masks`, found at once on two threads (tract runs
/// each model on one core, so a pose and a seg model take the time of the slower); [`pick_source`] keeps
/// a thread per finder for the whole run instead.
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

/// Step 3 of a frame: [`truss_pick::pick_frame`] on its fruit and pedicels, the camera placed by
/// [`camera_pose`].
///
/// # Errors
/// A frame without depth, or the pipeline refusing its input.
pub fn pick_one(
    frame: &Frame,
    k: Intrinsics,
    fruits: &[FruitDetection],
    pedicels: &[PedicelMask],
    settings: &PickSettings,
) -> Result<Vec<FruitPick>, PipelineError> {
    let Some(depth) = frame.depth.as_ref() else {
        return Err(no_depth(frame.index));
    };
    let input = PickInput {
        frame: frame.index,
        rgb: &frame.rgb,
        depth,
        intrinsics: k,
        pose: camera_pose(frame),
        fruits,
        pedicels,
    };
    truss_pick::pick_frame(&input, settings).map_err(|source| PipelineError::PickAt {
        frame: frame.index,
        source,
    })
}

/// The error for a frame without depth.
fn no_depth(frame: u64) -> PipelineError {
    PipelineError::Setting(format!(
        "frame {frame} has no depth: truss pick needs RGB-D frames (a depth image aligned to the colour image)"
    ))
}

/// Reads `source`'s next frame, refusing one without depth.
fn next_rgbd(source: &mut dyn FrameSource) -> Result<Option<Arc<Frame>>, PipelineError> {
    match source.next_frame() {
        None => Ok(None),
        Some(frame) => {
            let frame = frame?;
            if frame.depth.is_none() {
                return Err(no_depth(frame.index));
            }
            Ok(Some(Arc::new(frame)))
        }
    }
}

/// Frames read ahead of the one being picked: each finder's thread has the next frame waiting when it
/// finishes one, so neither waits on reading.
const LOOKAHEAD_FRAMES: usize = 2;

/// What a finder's thread sends back per frame: its output, or its failure, and the seconds it took.
type Found<T> = (Result<Vec<T>, PipelineError>, f64);

/// Starts a thread in `scope` that runs `find` on each frame sent to it, in order, and sends back what it
/// found; it ends when the sender is dropped or nobody receives.
fn spawn_finder<'scope, T: Send + 'scope>(
    scope: &'scope std::thread::Scope<'scope, '_>,
    mut find: impl FnMut(&Frame, &mut Vec<T>) -> Result<(), PipelineError> + Send + 'scope,
) -> (mpsc::Sender<Arc<Frame>>, mpsc::Receiver<Found<T>>) {
    let (to_finder, frames) = mpsc::channel::<Arc<Frame>>();
    let (found, from_finder) = mpsc::channel::<Found<T>>();
    scope.spawn(move || {
        for frame in frames {
            let t = Instant::now();
            let mut out = Vec::new();
            let done = find(&frame, &mut out).map(|()| out);
            if found.send((done, t.elapsed().as_secs_f64())).is_err() {
                break;
            }
        }
    });
    (to_finder, from_finder)
}

/// The next frame's output from a finder's thread.
fn receive<T>(from: &mpsc::Receiver<Found<T>>, what: &str) -> Result<(Vec<T>, f64), PipelineError> {
    let (found, seconds) = from
        .recv()
        .map_err(|_| PipelineError::Setting(format!("the {what} finder's thread stopped early")))?;
    Ok((found?, seconds))
}

/// Runs every frame of `source` through `fruits`, `pedicels` and [`truss_pick::pick_frame`], writing
/// `out/picks.csv` (last, whole or not at all) and `out/annotated/NNNNNN.png` for every
/// `annotate_every`-th frame. `out` must exist (`truss_io::prepare_output` with `PICK_OUTPUT`).
///
/// The two finders run on threads of their own, [`LOOKAHEAD_FRAMES`] frames ahead, while this thread
/// reads, picks and writes (tract runs each model on one core; which finder is the slower changes from
/// frame to frame, and neither waits on the other).
///
/// Steps: 1. frames read (frames without depth refused) and handed to both finders until
/// [`LOOKAHEAD_FRAMES`] are with them; then per frame, in order: 2. its fruit and pedicels from the
/// finders' threads; 3. pick them (the camera's pose from the odometry, [`camera_pose`]); 4. count
/// statuses and, where due, write the annotated frame. Then 5. picks.csv.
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
    let start = Instant::now();
    let annotated = out.join(ANNOTATED_DIR);
    std::fs::create_dir_all(&annotated).map_err(|e| IoError::os(&annotated, e))?;
    let k = source.camera().intrinsics;
    let every = options.annotate_every.max(1);
    let mut outcome = PickOutcome::default();
    let mut picks: Vec<FruitPick> = Vec::new();
    std::thread::scope(|s| {
        let (to_fruits, from_fruits) = spawn_finder(s, |f, out| fruits.fruits(f, out));
        let (to_pedicels, from_pedicels) = spawn_finder(s, |f, out| pedicels.pedicels(f, out));
        let mut ahead: VecDeque<Arc<Frame>> = VecDeque::new();
        let mut read_all = false;
        loop {
            // 1. Frames to the finders (a finder that stopped says why when its output is received).
            let t0 = Instant::now();
            while !read_all && ahead.len() < LOOKAHEAD_FRAMES {
                match next_rgbd(source)? {
                    Some(frame) => {
                        let _ = to_fruits.send(Arc::clone(&frame));
                        let _ = to_pedicels.send(Arc::clone(&frame));
                        ahead.push_back(frame);
                    }
                    None => read_all = true,
                }
            }
            let Some(frame) = ahead.pop_front() else { break };
            // 2. Its fruit and pedicels.
            let t1 = Instant::now();
            let (found, fruit_s) = receive(&from_fruits, "fruit")?;
            let (masks, pedicel_s) = receive(&from_pedicels, "pedicel")?;
            // 3. Picking.
            let t2 = Instant::now();
            let frame_picks = pick_one(&frame, k, &found, &masks, &options.settings)?;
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
            outcome.times.find_s += fruit_s.max(pedicel_s);
            outcome.times.pick_s += (t3 - t2).as_secs_f64();
            outcome.times.write_s += (t4 - t3).as_secs_f64();
        }
        Ok::<(), PipelineError>(())
    })?;
    // 5. picks.csv, whole or not at all.
    let t = Instant::now();
    let path = out.join(PICKS_FILE);
    let mut file = AtomicFile::create(&path)?;
    truss_pick::write_picks(&mut file, &picks)?;
    file.commit()?;
    outcome.times.write_s += t.elapsed().as_secs_f64();
    outcome.times.wall_s = start.elapsed().as_secs_f64();
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::{BBox, DepthImage};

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

    /// `n` frames of 4x4 pixels, depth 1 m everywhere.
    struct Frames {
        camera: Camera,
        n: u64,
        next: u64,
    }
    impl FrameSource for Frames {
        fn camera(&self) -> &Camera {
            &self.camera
        }
        fn next_frame(&mut self) -> Option<Result<Frame, IoError>> {
            (self.next < self.n).then(|| {
                self.next += 1;
                Ok(Frame {
                    index: self.next - 1,
                    timestamp_s: 0.0,
                    rgb: truss_core::RgbImage::new(4, 4, vec![0; 48]).unwrap(),
                    depth: Some(DepthImage::new(4, 4, vec![1000; 16], 0.001).unwrap()),
                    odometry: None,
                })
            })
        }
    }
    /// A finder of nothing that notes the frames it saw and fails on frame `fail_at`.
    struct Seen {
        frames: Vec<u64>,
        fail_at: Option<u64>,
    }
    impl Seen {
        fn see(&mut self, frame: &Frame) -> Result<(), PipelineError> {
            self.frames.push(frame.index);
            if self.fail_at == Some(frame.index) {
                return Err(PipelineError::Setting(format!("failed on frame {}", frame.index)));
            }
            Ok(())
        }
    }
    impl FruitFinder for Seen {
        fn fruits(&mut self, frame: &Frame, _: &mut Vec<FruitDetection>) -> Result<(), PipelineError> {
            self.see(frame)
        }
    }
    impl PedicelFinder for Seen {
        fn pedicels(&mut self, frame: &Frame, _: &mut Vec<PedicelMask>) -> Result<(), PipelineError> {
            self.see(frame)
        }
    }

    #[test]
    fn the_finders_see_every_frame_in_order_and_a_failure_ends_the_run() {
        let out = std::env::temp_dir().join(format!("truss-pick-source-test-{}", std::process::id()));
        let camera = Camera::pinhole(Intrinsics::new(4, 4, 4.0, 4.0, 1.5, 1.5));
        let run = |fruit_fail, pedicel_fail| {
            let _ = std::fs::remove_dir_all(&out);
            std::fs::create_dir_all(&out).unwrap();
            let mut source = Frames {
                camera,
                n: 6,
                next: 0,
            };
            let mut fruits = Seen {
                frames: vec![],
                fail_at: fruit_fail,
            };
            let mut pedicels = Seen {
                frames: vec![],
                fail_at: pedicel_fail,
            };
            let r = pick_source(
                &mut source,
                &mut fruits,
                &mut pedicels,
                &out,
                &PickOptions::default(),
            );
            (
                r.map(|o| o.frames).map_err(|e| e.to_string()),
                fruits.frames,
                pedicels.frames,
            )
        };
        let all: Vec<u64> = (0..6).collect();
        assert_eq!(run(None, None), (Ok(6), all.clone(), all));
        assert!(out.join(PICKS_FILE).is_file());
        // A failure is the run's; the finders have seen no more than the frames read ahead of it, and the
        // run ends (the scope joins both threads) without picks.csv.
        for (fruit_fail, pedicel_fail) in [(Some(2), None), (None, Some(2)), (Some(0), Some(0))] {
            let (r, f, p) = run(fruit_fail, pedicel_fail);
            assert_eq!(
                r,
                Err(format!(
                    "failed on frame {}",
                    fruit_fail.or(pedicel_fail).unwrap()
                ))
            );
            for seen in [f, p] {
                assert!(seen.len() <= 2 + LOOKAHEAD_FRAMES, "{seen:?}");
                assert_eq!(seen, (0..seen.len() as u64).collect::<Vec<_>>());
            }
            assert!(!out.join(PICKS_FILE).exists());
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}
