//! The error type of `truss-io`.

use std::path::PathBuf;

/// What can go wrong reading or writing truss's files. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The operating system refused a read or write.
    #[error("{path}: {source}")]
    Os {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file that a run needs is not there.
    #[error("{path}: missing (referenced by {referenced_by})")]
    MissingFile {
        /// The file that is missing.
        path: PathBuf,
        /// Where it was expected from, e.g. `run/frames.csv:12` or `run directory`.
        referenced_by: String,
    },
    /// A line of a CSV or text file that cannot be parsed.
    #[error("{path}:{line}: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong, with the offending value.
        message: String,
    },
    /// Frame timestamps (or indices) that do not increase.
    #[error("{path}:{line}: {what} {found} does not increase on the previous row's {previous}")]
    NotMonotonic {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// `timestamp_s` or `frame`.
        what: &'static str,
        /// The previous row's value.
        previous: f64,
        /// This row's value.
        found: f64,
    },
    /// An image whose size is not the camera's.
    #[error("{path}: image is {found_width}x{found_height}, but camera.yaml says {width}x{height}")]
    ImageSize {
        /// The image file.
        path: PathBuf,
        /// Expected width.
        width: u32,
        /// Expected height.
        height: u32,
        /// Actual width.
        found_width: u32,
        /// Actual height.
        found_height: u32,
    },
    /// A depth image that is not single-channel 16-bit.
    #[error("{path}: depth images must be 16-bit single-channel PNG (RealSense convention), found {found}")]
    DepthFormat {
        /// The image file.
        path: PathBuf,
        /// What it is instead, e.g. `8-bit grey`.
        found: String,
    },
    /// An image that cannot be decoded or encoded.
    #[error("{path}: {message}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// The decoder's or encoder's message.
        message: String,
    },
    /// A JSON file that does not parse, or does not hold what it should.
    #[error("{path}: {message}")]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// What is wrong, with line and column.
        message: String,
    },
    /// A file pattern (`DIR/left*.jpg`) that matches no file.
    #[error("no files match {pattern}")]
    NoMatch {
        /// The pattern.
        pattern: String,
    },
    /// A format name that is not one of those known.
    #[error("{what} {name:?}: expected {expected}")]
    UnknownFormat {
        /// What kind of format, e.g. `camera format`.
        what: &'static str,
        /// The name that was given.
        name: String,
        /// The known names.
        expected: &'static str,
    },
    /// A file given where a folder was expected.
    #[error("{path}: is a file, not {expected}")]
    NotAFolder {
        /// The file.
        path: PathBuf,
        /// What was expected.
        expected: &'static str,
    },
    /// An output folder that a command may not write into as it is.
    #[error("{path}: {message}")]
    OutputNotEmpty {
        /// The folder.
        path: PathBuf,
        /// Why, and what to do.
        message: String,
    },
    /// A count folder that is incomplete or was not made from the run it is scored against.
    #[error("{path}: {message}")]
    Manifest {
        /// The count folder.
        path: PathBuf,
        /// What does not match.
        message: String,
    },
    /// A camera file that is not valid YAML or lacks a field.
    #[error("{path}: {message}")]
    Camera {
        /// The camera file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A dataset file (an ultralytics `data.yaml`) that is not valid YAML or lacks its class names.
    #[error("{path}: {message}")]
    Dataset {
        /// The dataset file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl IoError {
    /// Wraps an operating-system error with its path.
    #[must_use]
    pub fn os(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Os {
            path: path.into(),
            source,
        }
    }
}
