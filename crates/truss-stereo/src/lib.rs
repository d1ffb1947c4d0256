//! Stereo vision for truss (seed 002, "locate"): chessboard corners, Zhang calibration, stereo calibration,
//! Bouguet rectification, semi-global matching, triangulation and fruit centres from both views, in pure
//! Rust.
//!
//! Each stage is checked against OpenCV (golden values from `tools/golden/stereo_golden.py`) and against
//! synthetic scenes with exact truth.
//!
//! ```
//! use truss_stereo::{BoardSize, depth_from_disparity};
//! let board = BoardSize::parse("9x6").unwrap();
//! assert_eq!(board.count(), 54);
//! // 60 mm baseline, 800 px focal length, 160 px disparity: 0.3 m.
//! assert!((depth_from_disparity(160.0, 800.0, 0.06).unwrap() - 0.3).abs() < 1e-12);
//! ```

mod calib;
mod corners;
mod ellipsoid;
mod error;
mod locate;
mod pair;
mod rectify;
mod rim;
mod sgm;
#[cfg(test)]
mod testkit;
mod triangulate;
mod views;

pub use calib::{
    CalibParams, CameraCalibration, StereoCalibration, calibrate_camera, calibrate_stereo,
    distort_normalized, project_point, undistort_normalized,
};
pub use corners::{BoardSize, CornerParams, corner_subpix, find_chessboard};
pub use ellipsoid::fit_ellipsoid_to_rims;
pub use error::StereoError;
pub use locate::{
    BORDER_MARGIN_PX, EdgeRefine, LocateMethod, Located, MAX_FRUIT_DIAMETER_M, PairParams,
    RANGE_MARGIN_SHARE, RefineImages, Sphere, locate_fruits, pair_boxes, refine_box, sphere_behind_surface,
    sphere_from_boxes, sphere_from_cone_and_box,
};
pub use pair::{RectifiedPair, StereoRig};
pub use rectify::{Rectification, RectifyMap, rectify_stereo};
pub use rim::{Cone, RimFitParams, RimParams, fit_sphere_to_rims, rim_cone, sphere_from_cones};
pub use sgm::{
    DISP_SCALE, Disparity, MAX_ABS_MIN_DISPARITY, MAX_NUM_DISPARITIES, NUM_DISPARITIES_STEP, SgmMatcher,
    SgmMode, SgmParamError, SgmParams, compute_disparity,
};
pub use triangulate::{
    box_centre_point, box_centres, box_disparity, cloud_points, depth_from_disparity, point_from_disparity,
};
pub use truss_core::GrayImage;
pub use views::{BoardViews, PairCalibration, calibrate_pair};
