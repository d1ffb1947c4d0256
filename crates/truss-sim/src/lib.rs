//! The synthetic greenhouse: a procedural tomato crop on three ridges, a robot driving along the track with
//! a RealSense-like RGB-D camera and noisy odometry, and exact ground truth — the test bench of every truss
//! pipeline.
//!
//! The scene follows seed 000 §2.1–2.2: plants every 25–35 cm, trusses of 4–14 fruit in the camera's height
//! band, the camera 40–50 cm from the ridge looking perpendicular to it, the robot at 0.1 m/s and 5
//! frames/s; behind the target ridge, the far side of the same ridge and the next ridge, both beyond the
//! 70 cm depth gate. The same seed and settings give byte-identical runs.
//!
//! ```
//! use truss_sim::{Preset, SimConfig, Simulation};
//! let mut config = SimConfig::preset(Preset::RowShort, 7).with_size(320, 180);
//! config.length_m = 0.1;
//! let sim = Simulation::new(config)?;
//! let first = sim.render(&sim.plan()[0]);
//! assert_eq!(first.frame.rgb.width(), 320);
//! # Ok::<(), truss_sim::SimError>(())
//! ```

mod config;
pub mod fruit;
pub mod growth;
pub mod pick;
pub mod randomise;
pub mod render;
pub mod scene;
pub mod shape;
pub mod yolo;
pub mod yolo_pick;

use std::path::Path;

use rayon::prelude::*;
use truss_core::{Camera, DepthImage, Distortion, Frame, Intrinsics, Odometry, RgbImage, Stereo};
use truss_io::{
    BoxesWriter, GtBox, GtPose, IoError, MotRecord, MotWriter, RunWriter, gt_files, paths, pick_truth,
};

pub use config::{
    Lighting, LightingPreset, OdometryNoise, Preset, REFERENCE_FOCAL_PX, REFERENCE_WIDTH, SimConfig,
    WHITE_BALANCE_STRENGTH,
};
pub use randomise::Randomise;
pub use render::Rendered;
pub use scene::{MATURE_RIPENESS, Scene};
pub use truss_core::rng::{BOUNDED_NORMAL_MAX, Rng};

/// What can go wrong making a simulated run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A setting out of range.
    #[error("invalid simulation settings: {0}")]
    Config(String),
    /// Writing the run failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// An exported image could not be randomised (its JPEG step failed to encode or decode it).
    #[error("randomising an exported image: {0}")]
    Randomise(String),
}

/// One frame the robot records: when, where it truly is, and what its odometry says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePlan {
    /// Frame index (gaps are dropped frames).
    pub index: u64,
    /// Capture time, seconds.
    pub timestamp_s: f64,
    /// True camera position along the track, metres.
    pub true_x_m: f64,
    /// True camera offset down (track y) and toward the ridge (track z) from the row's camera path,
    /// metres: zero on the row presets; the pick preset's close-ups move the camera.
    pub true_yz_m: [f64; 2],
    /// The odometry reading.
    pub odometry: Odometry,
}

impl FramePlan {
    /// The camera's true position, track frame, metres.
    #[must_use]
    pub fn camera_m(&self) -> [f64; 3] {
        [self.true_x_m, self.true_yz_m[0], self.true_yz_m[1]]
    }
}

/// A rendered frame with everything known about it.
#[derive(Debug, Clone)]
pub struct SimFrame {
    /// The frame as a camera and odometry would record it.
    pub frame: Frame,
    /// The exact depth and labels behind each pixel.
    pub rendered: Rendered,
    /// Ground-truth boxes of the target-ridge trusses in view (MOTChallenge, 1-based frame).
    pub boxes: Vec<MotRecord>,
    /// Every truss and fruit in view, on every ridge (`gt/boxes.csv`).
    pub objects: Vec<GtBox>,
    /// The picking truth of the view, for pick captures ([`SimConfig::pick`]).
    pub pick: Option<pick::PickFrame>,
}

/// Totals of a written run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunSummary {
    /// Frames written.
    pub frames: u64,
    /// Target-ridge trusses seen in at least one frame.
    pub trusses: u64,
    /// Mature fruit on those trusses.
    pub mature: u64,
    /// Immature fruit on those trusses.
    pub immature: u64,
    /// Of those trusses, how many are scored (`consider = 1`) in at least one frame.
    pub scored_trusses: u64,
}

/// A simulated run: the scene, the camera and the robot's frame schedule.
#[derive(Debug, Clone)]
pub struct Simulation {
    config: SimConfig,
    scene: Scene,
    camera: Camera,
    plan: Vec<FramePlan>,
    /// What `export_yolo` does to each exported image (off by default).
    randomise: Randomise,
}

/// Hash stream of the robot's odometry and frame drops.
const STREAM_ROBOT: u64 = 0x0D0;

/// Set in the frame number the right view's sensor noise is drawn with, so it is independent of the left's
/// (no run has 2^40 frames).
const RIGHT_VIEW_FRAME_BIT: u64 = 1 << 40;

impl Simulation {
    /// Generates the scene and the robot's schedule.
    ///
    /// # Errors
    /// [`SimError::Config`] for settings out of range.
    pub fn new(config: SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        let scene = Scene::generate(config.seed, config.length_m, config.ridge_distance_m);
        let k = Intrinsics::centered(config.width, config.height, config.focal_px, config.focal_px);
        let plan = if config.pick {
            pick::plan(&config, &scene)
        } else {
            plan_frames(&config)
        };
        let mut camera = Camera::pinhole(k);
        camera.stereo = config.stereo_baseline_m.map(|b| Stereo {
            baseline_m: b,
            right: k,
            right_distortion: Distortion::default(),
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            // The right camera sits `b` further along the travel (camera x): a left-frame point is `b`
            // further left in the right camera's frame.
            translation_m: [-b, 0.0, 0.0],
        });
        Ok(Self {
            config,
            scene,
            camera,
            plan,
            randomise: Randomise::default(),
        })
    }

    /// Sets the domain randomisation of the images [`Simulation::export_yolo`] writes (issue 24 item 2);
    /// run directories are never randomised.
    ///
    /// # Errors
    /// [`SimError::Config`] for a setting out of its domain.
    pub fn set_randomise(&mut self, r: Randomise) -> Result<(), SimError> {
        r.validate().map_err(SimError::Config)?;
        self.randomise = r;
        Ok(())
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The scene.
    #[must_use]
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The camera.
    #[must_use]
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The frames that will be recorded, in order.
    #[must_use]
    pub fn plan(&self) -> &[FramePlan] {
        &self.plan
    }

    /// Renders one planned frame.
    #[must_use]
    pub fn render(&self, plan: &FramePlan) -> SimFrame {
        let k = &self.camera.intrinsics;
        let light = self.config.lighting.lighting();
        let (rgb, rendered) = render::render(
            &self.scene,
            k,
            plan.camera_m(),
            &light,
            self.config.seed,
            plan.index,
        );
        let depth = render::sense_depth(
            &rendered,
            &rgb,
            k,
            self.camera.depth_scale_m,
            self.config.seed,
            plan.index,
        );
        let objects = render::object_boxes(&self.scene, &rendered, k, plan.camera_m(), plan.index);
        let boxes = render::truss_boxes(&objects);
        let pick = self
            .config
            .pick
            .then(|| pick::pick_frame(&self.scene, &rendered, k, plan.camera_m(), plan.index));
        let frame = Frame {
            index: plan.index,
            timestamp_s: plan.timestamp_s,
            rgb,
            depth: Some(depth),
            odometry: Some(plan.odometry),
        };
        SimFrame {
            frame,
            rendered,
            boxes,
            objects,
            pick,
        }
    }

    /// The right image of a planned frame and the left image's exact disparity (pixels, `x_right = x_left -
    /// d`; 0 where the left pixel has no finite depth), for stereo runs; `None` otherwise. The
    /// right camera is the left one moved by the baseline along the travel, so it is rendered like the
    /// left at that position (its sensor noise drawn independently).
    #[must_use]
    pub fn render_right(&self, plan: &FramePlan, left: &SimFrame) -> Option<(RgbImage, Vec<f32>)> {
        let b = self.config.stereo_baseline_m?;
        let k = &self.camera.intrinsics;
        let light = self.config.lighting.lighting();
        let (rgb, _) = render::render(
            &self.scene,
            k,
            [plan.true_x_m + b, plan.true_yz_m[0], plan.true_yz_m[1]],
            &light,
            self.config.seed,
            plan.index | RIGHT_VIEW_FRAME_BIT,
        );
        let disparity = left
            .rendered
            .depth_m
            .iter()
            .map(|&z| {
                if z.is_finite() && z > 0.0 {
                    (k.fx * b / f64::from(z)) as f32
                } else {
                    0.0
                }
            })
            .collect();
        Some((rgb, disparity))
    }

    /// For stereo runs, writes a frame's right image and its exact disparity into the folders of
    /// [`stereo_dirs`], which `write_run` creates once.
    fn write_right(&self, dir: &Path, plan: &FramePlan, left: &SimFrame) -> Result<(), IoError> {
        /// OpenCV's fixed point: 4 fractional bits.
        const DISPARITY_SCALE: f32 = 16.0;
        let Some((rgb, disparity)) = self.render_right(plan, left) else {
            return Ok(());
        };
        let name = format!("{:06}.png", plan.index);
        let (right_dir, disp_dir) = stereo_dirs(dir);
        truss_io::write_rgb_png(&right_dir.join(&name), &rgb)?;
        let raw = disparity
            .iter()
            .map(|&d| (d * DISPARITY_SCALE).round().clamp(0.0, f32::from(u16::MAX)) as u16)
            .collect();
        let (w, h) = (rgb.width(), rgb.height());
        let image =
            DepthImage::new(w, h, raw, 1.0 / f64::from(DISPARITY_SCALE)).map_err(|e| IoError::Os {
                path: disp_dir.join(&name),
                source: std::io::Error::other(e.to_string()),
            })?;
        truss_io::write_depth_png(&disp_dir.join(&name), &image)
    }

    /// Writes the run directory of docs/design.md §3 with its ground truth, rendering frames in parallel (in
    /// bounded batches, so memory does not grow with the run). `progress` is called with the number of
    /// frames done.
    ///
    /// # Errors
    /// Files that cannot be written.
    pub fn write_run(&self, dir: &Path, progress: impl Fn(u64) + Sync) -> Result<RunSummary, SimError> {
        let mut writer = RunWriter::create(dir, &self.camera)?;
        if self.config.stereo_baseline_m.is_some() {
            let (right_dir, disp_dir) = stereo_dirs(dir);
            for d in [right_dir, disp_dir] {
                std::fs::create_dir_all(&d).map_err(|source| IoError::Os { path: d, source })?;
            }
        }
        let gt_dir = dir.join(paths::GT_DIR);
        self.scene.truth.write(&gt_dir)?;
        let poses: Vec<GtPose> = self
            .plan
            .iter()
            .map(|p| GtPose {
                frame: p.index,
                x_m: p.true_x_m,
                y_m: 0.0,
                yaw_rad: 0.0,
            })
            .collect();
        truss_io::write_poses(&gt_dir.join(gt_files::POSES), &poses)?;
        let mut picks = self.pick_writer(&gt_dir)?;
        let mut mot = MotWriter::create(&gt_dir.join(gt_files::TRUSSES_MOT))?;
        let mut objects = BoxesWriter::create(&gt_dir.join(gt_files::BOXES))?;
        let batch = 2 * rayon::current_num_threads();
        let mut seen = std::collections::BTreeMap::<u64, bool>::new();
        let mut done = 0;
        for chunk in self.plan.chunks(batch) {
            let results: Vec<Result<_, IoError>> = chunk
                .par_iter()
                .map(|p| {
                    let f = self.render(p);
                    self.write_right(dir, p, &f)?;
                    if let Some(pick) = &f.pick {
                        let k = &self.camera.intrinsics;
                        let path = pick_truth::pedicel_image_path(&gt_dir, p.index);
                        pick_truth::write_pedicel_image(&path, k.width, k.height, pick.pedicels.clone())?;
                    }
                    writer
                        .write_images(&f.frame)
                        .map(|record| (record, f.boxes, f.objects, f.pick))
                })
                .collect();
            for r in results {
                let (record, boxes, objs, pick) = r?;
                for o in &objs {
                    objects.write(o)?;
                }
                if let (Some(w), Some(pick)) = (&mut picks, pick) {
                    for row in &pick.keypoints {
                        w.write(row)?;
                    }
                }
                writer.push(&record)?;
                for b in &boxes {
                    mot.write(b)?;
                    *seen.entry(b.id).or_default() |= b.mark > 0.0;
                }
                done += 1;
                progress(done);
            }
        }
        mot.finish()?;
        objects.finish()?;
        if let Some(w) = picks {
            w.finish()?;
        }
        // frames.csv last: a run interrupted before this line has no frame index and is refused.
        writer.finish()?;
        let mut summary = RunSummary {
            frames: done,
            ..RunSummary::default()
        };
        for (id, scored) in seen {
            let Some(t) = self.scene.truth.trusses.iter().find(|t| t.id == id) else {
                continue;
            };
            summary.trusses += 1;
            summary.scored_trusses += u64::from(scored);
            summary.mature += u64::from(t.mature);
            summary.immature += u64::from(t.immature);
        }
        Ok(summary)
    }
}

impl Simulation {
    /// For pick captures, writes the static picking truth (`gt/pick_fruits.csv`, `gt/pick_cameras.csv`),
    /// creates `gt/pedicels/` and opens `gt/keypoints.csv`; `None` for row runs.
    fn pick_writer(&self, gt_dir: &Path) -> Result<Option<pick_truth::KeypointsWriter>, IoError> {
        if !self.config.pick {
            return Ok(None);
        }
        pick_truth::write_pick_fruits(
            &gt_dir.join(pick_truth::files::PICK_FRUITS),
            &pick::fruit_truth(&self.scene),
        )?;
        let cameras: Vec<(u64, [f64; 3])> = self.plan.iter().map(|p| (p.index, p.camera_m())).collect();
        pick_truth::write_pick_cameras(&gt_dir.join(pick_truth::files::PICK_CAMERAS), &cameras)?;
        let pedicels = gt_dir.join(pick_truth::files::PEDICELS_DIR);
        std::fs::create_dir_all(&pedicels).map_err(|source| IoError::Os {
            path: pedicels.clone(),
            source,
        })?;
        pick_truth::KeypointsWriter::create(&gt_dir.join(pick_truth::files::TOMATO_KEYPOINTS)).map(Some)
    }
}

/// The folders of a stereo run's right images and exact disparities.
fn stereo_dirs(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    (
        dir.join(paths::RIGHT_DIR),
        dir.join(paths::GT_DIR).join(paths::GT_DISPARITY_DIR),
    )
}

/// The robot's schedule: true positions at constant speed, odometry with scale error, random-walk drift
/// and slips, and dropped frames. Every frame draws the same random numbers whether or not it is dropped.
fn plan_frames(config: &SimConfig) -> Vec<FramePlan> {
    let mut rng = Rng::new(config.seed, STREAM_ROBOT);
    let noise = &config.odometry_noise;
    let step = config.step_m();
    let mut odo = Odometry::default();
    let mut plan = Vec::new();
    for n in 0..config.frame_count() {
        let (drift, slip_coin, slip, lateral, yaw, drop) = (
            rng.normal(),
            rng.unit(),
            rng.uniform(-1.0, 1.0),
            rng.normal(),
            rng.normal(),
            rng.unit(),
        );
        if n > 0 {
            let mut reported = step * (1.0 + noise.scale_error) + drift * noise.drift_per_step * step;
            if slip_coin < noise.slip_probability {
                reported += slip * noise.slip_max_steps * step;
            }
            odo.x_m += reported;
            odo.y_m += lateral * noise.drift_per_step * step;
            odo.yaw_rad += yaw * noise.yaw_drift_rad;
        }
        if drop < config.drop_rate {
            continue;
        }
        let t = n as f64 / config.fps;
        let true_x_m = n as f64 * step;
        plan.push(FramePlan {
            index: n,
            timestamp_s: t,
            true_x_m,
            true_yz_m: [0.0, 0.0],
            odometry: odo,
        });
    }
    plan
}
