//! truss-stereo (work in progress).
mod calib;
mod corners;
mod error;
mod gray;
mod sgm;
pub use calib::{
    CalibParams, CameraCalibration, StereoCalibration, calibrate_camera, calibrate_stereo,
    distort_normalized, project_point, undistort_normalized,
};
pub use corners::{BoardSize, CornerParams, corner_subpix, find_chessboard};
pub use error::StereoError;
pub use gray::GrayImage;
pub use sgm::{DISP_SCALE, Disparity, SgmMode, SgmParams, compute_disparity};
