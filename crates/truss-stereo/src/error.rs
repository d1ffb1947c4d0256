//! The error type of `truss-stereo`.

/// What can go wrong in calibration, rectification and matching.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum StereoError {
    /// The chessboard was not found, or not with the expected number of inner corners.
    #[error("chessboard with {expected_cols}x{expected_rows} inner corners not found: {reason}")]
    BoardNotFound {
        /// Expected inner corners per row.
        expected_cols: usize,
        /// Expected inner corners per column.
        expected_rows: usize,
        /// What was found instead.
        reason: String,
    },
    /// Two images (left / right, or image and map) whose sizes differ.
    #[error("image sizes differ: {left_width}x{left_height} vs {right_width}x{right_height}")]
    SizeMismatch {
        /// Width of the first image.
        left_width: u32,
        /// Height of the first image.
        left_height: u32,
        /// Width of the second image.
        right_width: u32,
        /// Height of the second image.
        right_height: u32,
    },
    /// A parameter outside its valid range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// An image buffer that does not match the image's size.
    #[error(transparent)]
    Image(#[from] truss_core::CoreError),
    /// Calibration could not be solved (too few views, degenerate geometry).
    #[error("calibration failed: {reason}")]
    Degenerate {
        /// Why.
        reason: String,
    },
}
