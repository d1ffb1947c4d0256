//! The shared vocabulary of truss: boxes, detections, classes, the tomato keypoints, cameras, odometry,
//! frames, image views and colour conversion.
//!
//! Every other crate speaks in these types, so one concept has exactly one type. Everything here is plain
//! data and pure functions with no I/O.
//!
//! ```
//! use truss_core::{BBox, Intrinsics};
//! let cam = Intrinsics::new(1280, 720, 823.88, 823.88, 639.5, 359.5);
//! let p = cam.deproject(700.0, 300.0, 0.45);
//! let (u, v) = cam.project(p).unwrap();
//! assert!((u - 700.0).abs() < 1e-9 && (v - 300.0).abs() < 1e-9);
//! let a = BBox::new(0.0, 0.0, 10.0, 10.0);
//! assert_eq!(a.iou(&a), 1.0);
//! ```

mod assign;
mod bbox;
mod camera;
mod color;
mod detection;
mod error;
mod frame;
mod image;
mod keypoints;
mod records;
pub mod rng;
pub mod stats;
mod stereo_records;

pub use assign::hungarian_assign;
pub use bbox::BBox;
pub use camera::{Camera, Distortion, Intrinsics, Odometry, Stereo};
pub use color::{
    Lab, box_ripeness_k, lab_from_srgb, linear_from_srgb, ripeness_k, srgb_from_lab, srgb_from_linear,
};
pub use detection::{Class, Detection};
pub use error::CoreError;
pub use frame::{Frame, FrameIndex};
pub use image::{DepthImage, GrayImage, Image, RgbImage};
pub use keypoints::{TOMATO_FLIP_IDX, TOMATO_KEYPOINT_NAMES, TOMATO_KEYPOINTS, TomatoKeypoint};
pub use records::{FruitRecord, TupleRow};
pub use stereo_records::{BoxCentre, CloudPoint, FruitCentre, LocatedDetection};
