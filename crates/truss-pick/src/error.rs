//! The error type of `truss-pick`.

/// What the picking pipeline refuses: input it cannot use, settings out of their domain, and `picks.csv`
/// files it cannot read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PickError {
    /// A fruit whose keypoint count is not the five of seed 001.
    #[error(
        "fruit {fruit}: the pose model gave {found} keypoints, picking needs {expected} (seed 001's tomato keypoints)"
    )]
    KeypointCount {
        /// The fruit's index in the frame's list.
        fruit: usize,
        /// Keypoints it has.
        found: usize,
        /// Keypoints needed.
        expected: usize,
    },
    /// Images and intrinsics of different sizes.
    #[error("{what} is {found_w}x{found_h}, the camera's intrinsics are {width}x{height}")]
    SizeMismatch {
        /// "the colour image" or "the depth image".
        what: &'static str,
        /// Its width.
        found_w: u32,
        /// Its height.
        found_h: u32,
        /// The intrinsics' width.
        width: u32,
        /// The intrinsics' height.
        height: u32,
    },
    /// A pedicel mask whose bits do not fill its rectangle.
    #[error("pedicel {pedicel}: its mask holds {found} pixels, {width}x{height} needs {expected}")]
    MaskSize {
        /// The pedicel's index in the frame's list.
        pedicel: usize,
        /// The mask's columns.
        width: usize,
        /// The mask's rows.
        height: usize,
        /// Bits it needs.
        expected: usize,
        /// Bits it holds.
        found: usize,
    },
    /// A value that is not finite where a number is needed (a keypoint, a score, a pose).
    #[error("{what} is not finite ({value})")]
    NotFinite {
        /// What it is.
        what: String,
        /// The value.
        value: f64,
    },
    /// A setting outside its domain.
    #[error("pick setting {name} = {value}: {reason}")]
    Setting {
        /// The setting's name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A `picks.csv` line that cannot be read.
    #[error("picks.csv line {line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong, naming the column and value.
        message: String,
    },
    /// Reading or writing `picks.csv` failed.
    #[error("picks.csv: {0}")]
    Io(#[from] std::io::Error),
}
