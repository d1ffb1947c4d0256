//! Settings of a simulated run: presets, lighting, odometry noise.

use crate::SimError;

/// Robot speed of seed 000 §2.1: 0.1 m/s to avoid motion blur.
pub const SEED_SPEED_MPS: f64 = 0.1;
/// Camera frame rate of seed 000 §2.1: 5 frames/s (2 cm of travel per frame).
pub const SEED_FPS: f64 = 5.0;
/// Image width the seed's focal length belongs to (RealSense D435i colour stream, seed 000 §2.1).
pub const REFERENCE_WIDTH: u32 = 1280;
/// Focal length in pixels at [`REFERENCE_WIDTH`] (the D435i colour intrinsics).
pub const REFERENCE_FOCAL_PX: f64 = 823.88;

/// Named run lengths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// A 6 m stretch of ridge: 300 frames at 2 cm per frame. Quick to make, for tests and the demo.
    RowShort,
    /// One 60 m side of a ridge, as in the seed's experiments: 3000 frames.
    RowFull,
    /// Seed 001's two-stage capture for picking, 640x480: an overview pass along 0.45 m of ridge at the
    /// ridge distance (0.40–0.50 m), then close-ups 0.20–0.30 m from single trusses; with the picking truth
    /// (`truss_io::pick_truth`).
    Pick,
}

impl Preset {
    /// Length of track the robot drives, metres.
    #[must_use]
    pub fn length_m(self) -> f64 {
        match self {
            Self::RowShort => 6.0,
            Self::RowFull => 60.0,
            // The overview's stretch plus a view's width on either side for the scene.
            Self::Pick => PICK_LENGTH_M,
        }
    }

    /// Image size of the preset (the pick preset's is seed 001's 640x480).
    #[must_use]
    pub fn size(self) -> (u32, u32) {
        match self {
            Self::RowShort | Self::RowFull => (REFERENCE_WIDTH, 720),
            Self::Pick => (640, 480),
        }
    }

    /// Parses `row-short`, `row-full` or `pick`.
    ///
    /// # Errors
    /// [`SimError::Config`] for any other name.
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        match name {
            "row-short" => Ok(Self::RowShort),
            "row-full" => Ok(Self::RowFull),
            "pick" => Ok(Self::Pick),
            other => Err(SimError::Config(format!(
                "unknown preset {other:?}; expected row-short, row-full or pick"
            ))),
        }
    }
}

/// Track length of the pick preset's scene, metres: its overview covers 0.45 m.
const PICK_LENGTH_M: f64 = 0.5;

/// Lighting of the greenhouse at three times of day (seed 000 §2.1 records at 6–8, 12–14 and 16–17 h).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LightingPreset {
    /// Low, warm sun from the left; soft highlights.
    Morning,
    /// High, neutral, bright sun; strong specular highlights on the fruit.
    Noon,
    /// Low, orange, dim sun from the right.
    Evening,
}

/// Physical parameters of a lighting preset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// Colour of the sun (linear RGB, green = 1 at noon); encodes colour temperature.
    pub color: [f32; 3],
    /// Direct light intensity.
    pub intensity: f32,
    /// Unit vector toward the sun in the camera frame (x right, y down, z forward).
    pub direction: [f32; 3],
    /// Diffuse sky light, relative to the albedo.
    pub ambient: f32,
    /// Strength of specular highlights.
    pub specular: f32,
}

/// Share of the illuminant's colour cast that the camera's auto white balance removes. Real auto white
/// balance under-corrects warm light, so images stay somewhat warm in the morning and evening.
pub const WHITE_BALANCE_STRENGTH: f32 = 0.6;

impl LightingPreset {
    /// All presets.
    pub const ALL: [Self; 3] = [Self::Morning, Self::Noon, Self::Evening];

    /// The preset's name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Morning => "morning",
            Self::Noon => "noon",
            Self::Evening => "evening",
        }
    }

    /// Parses a preset name.
    ///
    /// # Errors
    /// [`SimError::Config`] for an unknown name.
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        Self::ALL.into_iter().find(|l| l.name() == name).ok_or_else(|| {
            SimError::Config(format!(
                "unknown lighting {name:?}; expected morning, noon or evening"
            ))
        })
    }

    /// The preset's parameters.
    #[must_use]
    pub fn lighting(self) -> Lighting {
        let (color, intensity, direction, ambient, specular) = match self {
            // About 4000 K, sun low on the left.
            Self::Morning => ([1.0, 0.80, 0.62], 0.95, [-0.6, -0.4, -0.7], 0.35, 0.35),
            // About 5500 K, sun high.
            Self::Noon => ([1.0, 0.98, 0.95], 1.35, [0.15, -0.85, -0.5], 0.30, 0.8),
            // About 3000 K, sun low on the right.
            Self::Evening => ([1.0, 0.70, 0.48], 0.75, [0.7, -0.3, -0.65], 0.35, 0.3),
        };
        let [x, y, z]: [f32; 3] = direction;
        let n = (x * x + y * y + z * z).sqrt();
        Lighting {
            color,
            intensity,
            direction: [x / n, y / n, z / n],
            ambient,
            specular,
        }
    }
}

impl Lighting {
    /// The colour cast left in the image after the camera's white balance (linear RGB, green = 1).
    #[must_use]
    pub fn residual_tint(&self) -> [f32; 3] {
        let keep = 1.0 - WHITE_BALANCE_STRENGTH;
        let c = self.color.map(|c| c.powf(keep));
        [c[0] / c[1], 1.0, c[2] / c[1]]
    }
}

/// How the robot's odometry departs from the truth.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdometryNoise {
    /// Relative scale error of the distance measurement (0.02: odometry reads 2% long).
    pub scale_error: f64,
    /// Random-walk drift: standard deviation of each step's error, as a share of the step.
    pub drift_per_step: f64,
    /// Probability per frame of a wheel slip.
    pub slip_probability: f64,
    /// Largest error of one slip, as a multiple of the step (the error is uniform in ±this).
    pub slip_max_steps: f64,
    /// Heading random walk per frame, radians.
    pub yaw_drift_rad: f64,
}

/// Slips per frame at `--odometry-noise 0.02` (about six per 3000-frame row).
const SLIP_PROBABILITY_PER_UNIT_NOISE: f64 = 0.1;
/// A slip loses or gains up to 1.5 steps of travel (3 cm at 2 cm per frame).
const SLIP_MAX_STEPS: f64 = 1.5;
/// Heading drift per frame per unit of noise level.
const YAW_DRIFT_PER_UNIT_NOISE: f64 = 0.01;

impl OdometryNoise {
    /// No noise: odometry equals the true pose.
    pub const NONE: Self = Self {
        scale_error: 0.0,
        drift_per_step: 0.0,
        slip_probability: 0.0,
        slip_max_steps: 0.0,
        yaw_drift_rad: 0.0,
    };

    /// The noise of `--odometry-noise LEVEL`: a scale error of `LEVEL`, a per-step random walk of `LEVEL`
    /// of the step, and occasional slips (probability `0.1 * LEVEL` per frame, each off by up to 1.5 steps).
    #[must_use]
    pub fn from_level(level: f64) -> Self {
        if level <= 0.0 {
            return Self::NONE;
        }
        Self {
            scale_error: level,
            drift_per_step: level,
            slip_probability: (SLIP_PROBABILITY_PER_UNIT_NOISE * level).min(1.0),
            slip_max_steps: SLIP_MAX_STEPS,
            yaw_drift_rad: YAW_DRIFT_PER_UNIT_NOISE * level,
        }
    }
}

/// Everything that defines a simulated run. The same settings give byte-identical files.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Length of track driven, metres.
    pub length_m: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length, pixels (defaults to 823.88 scaled to the width, so the field of view stays the seed's).
    pub focal_px: f64,
    /// Lighting preset.
    pub lighting: LightingPreset,
    /// Robot speed, m/s.
    pub speed_mps: f64,
    /// Frame rate, frames/s.
    pub fps: f64,
    /// Odometry errors.
    pub odometry_noise: OdometryNoise,
    /// Probability that a frame is dropped (not recorded).
    pub drop_rate: f64,
    /// Distance from the camera to the target ridge plane, metres; `None` draws it in 0.40–0.50 m
    /// (seed 000 §2.2).
    pub ridge_distance_m: Option<f64>,
    /// When set, a right camera this far along the travel direction (same intrinsics, rectified): each
    /// frame also gets its right image and the left image's exact disparity (seed 002).
    pub stereo_baseline_m: Option<f64>,
    /// Seed 001's two-stage pick capture (overview, then close-ups; [`Preset::Pick`]) with the picking
    /// truth in `gt/`, instead of the robot's pass along the row.
    pub pick: bool,
}

impl SimConfig {
    /// The settings of a preset at the seed's camera and robot, noon light, no noise.
    #[must_use]
    pub fn preset(preset: Preset, seed: u64) -> Self {
        let (width, height) = preset.size();
        Self {
            seed,
            length_m: preset.length_m(),
            width,
            height,
            focal_px: REFERENCE_FOCAL_PX * f64::from(width) / f64::from(REFERENCE_WIDTH),
            lighting: LightingPreset::Noon,
            speed_mps: SEED_SPEED_MPS,
            fps: SEED_FPS,
            odometry_noise: OdometryNoise::NONE,
            drop_rate: 0.0,
            ridge_distance_m: None,
            stereo_baseline_m: None,
            pick: preset == Preset::Pick,
        }
    }

    /// Sets the image size and scales the focal length with the width.
    #[must_use]
    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        self.focal_px = REFERENCE_FOCAL_PX * f64::from(width) / f64::from(REFERENCE_WIDTH);
        self.width = width;
        self.height = height;
        self
    }

    /// Travel between frames, metres.
    #[must_use]
    pub fn step_m(&self) -> f64 {
        self.speed_mps / self.fps
    }

    /// Number of frames captured (before drops).
    #[must_use]
    pub fn frame_count(&self) -> u64 {
        let n = (self.length_m / self.step_m()).round() as u64;
        n.max(1)
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`SimError::Config`] naming the first bad setting.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |m: String| Err(SimError::Config(m));
        if !(self.length_m > 0.0 && self.length_m <= MAX_LENGTH_M) {
            return bad(format!(
                "length {} m must be in (0, {MAX_LENGTH_M}]",
                self.length_m
            ));
        }
        if !(16..=8192).contains(&self.width) || !(16..=8192).contains(&self.height) {
            return bad(format!(
                "image size {}x{} must be within 16..=8192 pixels",
                self.width, self.height
            ));
        }
        if !(self.focal_px > 0.0 && self.focal_px.is_finite()) {
            return bad(format!("focal length {} px must be positive", self.focal_px));
        }
        if !(self.speed_mps > 0.0 && self.fps > 0.0 && self.speed_mps.is_finite() && self.fps.is_finite()) {
            return bad(format!(
                "speed {} m/s and fps {} must be positive",
                self.speed_mps, self.fps
            ));
        }
        if self.length_m / self.step_m() > MAX_FRAMES {
            return bad(format!(
                "{} m at {} m per frame is more than {MAX_FRAMES} frames",
                self.length_m,
                self.step_m()
            ));
        }
        if !(0.0..1.0).contains(&self.drop_rate) {
            return bad(format!("drop rate {} must be in [0, 1)", self.drop_rate));
        }
        let n = &self.odometry_noise;
        if !(0.0..=1.0).contains(&n.scale_error.abs()) || !(0.0..=1.0).contains(&n.slip_probability) {
            return bad(format!(
                "odometry noise {n:?} is out of range (scale error and slip probability in [0, 1])"
            ));
        }
        if let Some(b) = self.stereo_baseline_m
            && !(b > 0.0 && b <= MAX_STEREO_BASELINE_M)
        {
            return bad(format!(
                "stereo baseline {b} m must be in (0, {MAX_STEREO_BASELINE_M}]"
            ));
        }
        if self.pick
            && (self.stereo_baseline_m.is_some() || self.drop_rate > 0.0 || *n != OdometryNoise::NONE)
        {
            return bad(
                "the pick preset's capture has no stereo camera, dropped frames or odometry noise".to_owned(),
            );
        }
        if let Some(d) = self.ridge_distance_m
            && !(MIN_RIDGE_DISTANCE_M..=MAX_RIDGE_DISTANCE_M).contains(&d)
        {
            return bad(format!(
                "ridge distance {d} m must be in [{MIN_RIDGE_DISTANCE_M}, {MAX_RIDGE_DISTANCE_M}]"
            ));
        }
        Ok(())
    }
}

/// Widest stereo baseline, metres (binocular fruit cameras use 50–120 mm; beyond this the views of a
/// ridge at 0.3 m hardly overlap).
const MAX_STEREO_BASELINE_M: f64 = 0.3;

/// Longest run the simulator makes (a greenhouse row is at most a few hundred metres).
const MAX_LENGTH_M: f64 = 1000.0;
/// Most frames in one run.
const MAX_FRAMES: f64 = 1_000_000.0;
/// Nearest ridge plane the scene supports (fruit must stay in front of the camera's minimum range).
pub const MIN_RIDGE_DISTANCE_M: f64 = 0.25;
/// Farthest ridge plane the scene supports (the opposite side must stay behind it).
pub const MAX_RIDGE_DISTANCE_M: f64 = 0.65;
