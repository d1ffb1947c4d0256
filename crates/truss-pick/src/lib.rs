//! Seed 001's picking pipeline (`../shared/seeds/001_bb1476ba7bfb9869.txt`), independent of any detector:
//! from a pose model's fruit (class, score, box, five keypoints) and a segmentation model's pedicel masks
//! on an RGB-D frame to each fruit's 3D growth vector q1, P3, P4, the seed's picking point
//! P = (P3 + P4) / 2, truss's own cut point on the pedicel's 3D centre line with the cutter's pose, and a
//! status saying whether the fruit can be picked or why not ([`pick_frame`]); and `picks.csv`
//! ([`write_picks`], [`read_picks`]); and the figures such picks score against exact truth ([`eval`]).
//!
//! ```
//! use truss_core::{BBox, DepthImage, Intrinsics, RgbImage};
//! use truss_pick::{CameraPose, FruitDetection, Keypoint, PickInput, PickSettings, PickStatus, pick_frame};
//! let k = Intrinsics::new(64, 64, 100.0, 100.0, 32.0, 32.0);
//! let rgb = RgbImage::black(64, 64);
//! let depth = DepthImage::new(64, 64, vec![400; 64 * 64], 0.001).unwrap();
//! let kp = |x, y| Keypoint { x, y, confidence: 0.9 };
//! let fruit = FruitDetection {
//!     class_id: 0,
//!     class: "ripe".into(),
//!     score: 0.9,
//!     bbox: BBox::new(20.0, 20.0, 44.0, 44.0),
//!     keypoints: vec![kp(29.0, 21.0), kp(35.0, 21.0), kp(32.0, 43.0), kp(21.0, 32.0), kp(43.0, 32.0)],
//! };
//! let input = PickInput {
//!     frame: 0,
//!     rgb: &rgb,
//!     depth: &depth,
//!     intrinsics: k,
//!     pose: CameraPose::identity(),
//!     fruits: std::slice::from_ref(&fruit),
//!     pedicels: &[],
//! };
//! let picks = pick_frame(&input, &PickSettings::default()).unwrap();
//! assert_eq!(picks[0].status, PickStatus::NoPedicel);
//! // The seed's q1 points up the image (from the bottom keypoint to the calyx): -y in the camera frame.
//! assert!(picks[0].camera.q1_seed.is_some_and(|q| (q[1] + 1.0).abs() < 1e-12));
//! ```

mod csv;
pub mod depth;
mod error;
pub mod eval;
mod pedicel;
mod pipeline;
mod settings;
mod types;

pub use csv::{picks_header, read_picks, write_picks};
pub use error::PickError;
pub use pipeline::pick_frame;
pub use settings::PickSettings;
pub use types::{
    CameraPose, FruitDetection, FruitPick, Geometry, Keypoint, PedicelMask, PickInput, PickStatus,
};
