//! What the pipeline takes (a pose model's fruit, a segmentation model's pedicels, the RGB-D frame and
//! the camera's pose) and what it gives per fruit.

use truss_core::{BBox, DepthImage, Intrinsics, RgbImage, TOMATO_KEYPOINTS};

/// One keypoint of a pose model, in image pixels (pixel-centre frame, docs/design.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Keypoint {
    /// Column.
    pub x: f64,
    /// Row.
    pub y: f64,
    /// The model's confidence in `[0, 1]` (1 for models without one).
    pub confidence: f64,
}

/// One fruit as a pose model found it: class, score, box and seed 001's five keypoints in
/// [`truss_core::TomatoKeypoint`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct FruitDetection {
    /// The class's index in the model's names (the seed's classes are maturity stages).
    pub class_id: usize,
    /// The class's name.
    pub class: String,
    /// The detection's score.
    pub score: f32,
    /// The fruit's box in image pixels.
    pub bbox: BBox,
    /// The keypoints; anything but five is refused ([`crate::PickError::KeypointCount`]).
    pub keypoints: Vec<Keypoint>,
}

/// One pedicel (fruit stem) instance as a segmentation model found it: a mask cropped to its rectangle
/// (the layout of `truss_detect::yolo::Mask`), and its score.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PedicelMask {
    /// The detection's score.
    pub score: f32,
    /// Leftmost column of the rectangle.
    pub x: i64,
    /// Top row of the rectangle.
    pub y: i64,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major pixels, `true` on the pedicel.
    pub bits: Vec<bool>,
}

impl PedicelMask {
    /// The image pixels `(x, y)` on the pedicel that lie inside a `width` x `height` image.
    pub fn pixels(&self, width: u32, height: u32) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.bits
            .iter()
            .enumerate()
            .filter(|(_, b)| **b)
            .filter_map(move |(i, _)| {
                let x = self.x + (i % self.width.max(1)) as i64;
                let y = self.y + (i / self.width.max(1)) as i64;
                let inside = (0..i64::from(width)).contains(&x) && (0..i64::from(height)).contains(&y);
                inside.then_some((x as u32, y as u32))
            })
    }
}

/// The camera's pose in the track frame (docs/design.md §4: x along the travel from the run's start, y
/// down, z toward the target ridge): `p_track = rotation · p_camera + translation_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Row-major rotation from camera to track axes.
    pub rotation: [[f64; 3]; 3],
    /// The camera's origin in the track frame, metres.
    pub translation_m: [f64; 3],
}

impl Default for CameraPose {
    fn default() -> Self {
        Self::identity()
    }
}

impl CameraPose {
    /// The camera at the track frame's origin, axes aligned.
    #[must_use]
    pub fn identity() -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [0.0; 3],
        }
    }

    /// The pose a row run's odometry gives, as truss-count places fruit (`track x = odometry x + camera
    /// x`, camera axes along the track's): the camera `x_m` along the travel.
    #[must_use]
    pub fn along_track(x_m: f64) -> Self {
        Self {
            translation_m: [x_m, 0.0, 0.0],
            ..Self::identity()
        }
    }

    /// A camera-frame point in the track frame.
    #[must_use]
    pub fn point(&self, p: [f64; 3]) -> [f64; 3] {
        let d = self.direction(p);
        [
            d[0] + self.translation_m[0],
            d[1] + self.translation_m[1],
            d[2] + self.translation_m[2],
        ]
    }

    /// A camera-frame direction in the track frame (rotated only).
    #[must_use]
    pub fn direction(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
    }
}

/// One RGB-D frame with its detections: everything [`crate::pick_frame`] reads.
#[derive(Debug, Clone, Copy)]
pub struct PickInput<'a> {
    /// The frame's index (written to `picks.csv`).
    pub frame: u64,
    /// The colour image.
    pub rgb: &'a RgbImage,
    /// The depth image aligned to it (truss-core's 16-bit depth with its scale; 0 = no depth).
    pub depth: &'a DepthImage,
    /// The colour camera's intrinsics.
    pub intrinsics: Intrinsics,
    /// The camera's pose in the track frame.
    pub pose: CameraPose,
    /// The pose model's fruit.
    pub fruits: &'a [FruitDetection],
    /// The segmentation model's pedicels.
    pub pedicels: &'a [PedicelMask],
}

/// Whether a fruit can be picked, or why not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PickStatus {
    /// Every step succeeded: the cut point and cutter pose are set.
    Pickable,
    /// P1 or P2, which give P3, is below the confidence setting.
    KeypointsNotConfident,
    /// The fruit has no usable depth, or no centre and growth vector from it (P1 or P2 without depth is
    /// placed on the fruit's shape; the bottom's depth is needed only for the seed's q1).
    DepthMissing,
    /// No pedicel instance starts at this fruit's P3 (or every one near it went to a nearer fruit).
    NoPedicel,
    /// The fruit's pedicel has too few pixels whose colour and depth agree, or they give no line.
    PedicelHidden,
    /// Another fruit's centre lies within the gripper's clearance of the cut point.
    Crowded,
}

impl PickStatus {
    /// Every status, in the order the pipeline checks them.
    pub const ALL: [Self; 6] = [
        Self::KeypointsNotConfident,
        Self::DepthMissing,
        Self::NoPedicel,
        Self::PedicelHidden,
        Self::Crowded,
        Self::Pickable,
    ];

    /// The status's name in `picks.csv`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Pickable => "pickable",
            Self::KeypointsNotConfident => "keypoints_not_confident",
            Self::DepthMissing => "depth_missing",
            Self::NoPedicel => "no_pedicel",
            Self::PedicelHidden => "pedicel_hidden",
            Self::Crowded => "crowded",
        }
    }

    /// The status of a name, if it is one.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

impl std::fmt::Display for PickStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A fruit's geometry in one frame of reference (camera or track); `None` where a step could not give it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Geometry {
    /// truss's growth vector, unit: from the fruit's centre to P3 placed on the fruit's shape
    /// ([`crate::depth::growth_direction`]; P3, the midpoint of a chord of the calyx circle, lies on the
    /// growth axis, while the bottom keypoint is a point of the outline, the blossom end only when the axis
    /// lies across the view).
    pub q1: Option<[f64; 3]>,
    /// Seed 001's growth vector q1, unit: from the bottom keypoint to P3.
    pub q1_seed: Option<[f64; 3]>,
    /// The fruit's centre ([`crate::depth::fruit_centre_m`]), metres.
    pub centre_m: Option<[f64; 3]>,
    /// P3, where fruit and pedicel meet (midpoint of P1 and P2), metres.
    pub p3_m: Option<[f64; 3]>,
    /// P4, the centroid of the pedicel's pixels whose colour and depth agree, metres.
    pub p4_m: Option<[f64; 3]>,
    /// The seed's picking point P = (P3 + P4) / 2 in the image, lifted with the depth read straight from
    /// the map at P (eq. 2), metres; `None` where the map has no depth there.
    pub p_seed_m: Option<[f64; 3]>,
    /// truss's cut point on the pedicel's 3D centre line, metres.
    pub cut_m: Option<[f64; 3]>,
    /// The pedicel's direction at the cut, unit, pointing away from the fruit.
    pub pedicel_dir: Option<[f64; 3]>,
    /// The cutter's approach direction, unit: from the camera toward the cut point, perpendicular to the
    /// pedicel.
    pub approach: Option<[f64; 3]>,
}

impl Geometry {
    /// The same geometry in the track frame.
    #[must_use]
    pub fn in_track(&self, pose: &CameraPose) -> Self {
        let p = |v: Option<[f64; 3]>| v.map(|v| pose.point(v));
        let d = |v: Option<[f64; 3]>| v.map(|v| pose.direction(v));
        Self {
            q1: d(self.q1),
            q1_seed: d(self.q1_seed),
            centre_m: p(self.centre_m),
            p3_m: p(self.p3_m),
            p4_m: p(self.p4_m),
            p_seed_m: p(self.p_seed_m),
            cut_m: p(self.cut_m),
            pedicel_dir: d(self.pedicel_dir),
            approach: d(self.approach),
        }
    }
}

/// One fruit's result: everything `picks.csv` holds.
#[derive(Debug, Clone, PartialEq)]
pub struct FruitPick {
    /// The frame's index.
    pub frame: u64,
    /// The fruit's index in the frame's list of detections.
    pub fruit: usize,
    /// The class's index in the model's names.
    pub class_id: usize,
    /// The class's name.
    pub class: String,
    /// The detection's score.
    pub score: f32,
    /// The five keypoints as detected.
    pub keypoints: [Keypoint; TOMATO_KEYPOINTS],
    /// P3 in the image, pixels.
    pub p3_px: [f64; 2],
    /// P4 in the image, pixels.
    pub p4_px: Option<[f64; 2]>,
    /// The seed's picking point P in the image, pixels.
    pub p_px: Option<[f64; 2]>,
    /// The pedicel instance used (index in the frame's list).
    pub pedicel: Option<usize>,
    /// The geometry in the camera frame.
    pub camera: Geometry,
    /// The geometry in the track frame.
    pub track: Geometry,
    /// Pickable, or why not.
    pub status: PickStatus,
}
