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
    /// A camera calibrated for images of another size than those given.
    #[error(
        "the {camera} camera is calibrated for {width}x{height} images, the pair is {image_width}x{image_height}"
    )]
    CameraSize {
        /// `left` or `right`.
        camera: &'static str,
        /// The calibration's image width.
        width: u32,
        /// The calibration's image height.
        height: u32,
        /// The images' width.
        image_width: u32,
        /// The images' height.
        image_height: u32,
    },
    /// The calibration of one camera of a pair, or of the pair, failed.
    #[error("calibrating the {what}: {source}")]
    Calibrating {
        /// `left camera`, `right camera` or `stereo pair`.
        what: &'static str,
        /// Why.
        source: Box<StereoError>,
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

impl StereoError {
    /// [`StereoError::SizeMismatch`] of a first and a second image, `(width, height)` each.
    pub(crate) fn size_mismatch(first: (u32, u32), second: (u32, u32)) -> Self {
        Self::SizeMismatch {
            left_width: first.0,
            left_height: first.1,
            right_width: second.0,
            right_height: second.1,
        }
    }
}
