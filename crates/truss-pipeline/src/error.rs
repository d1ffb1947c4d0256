//! The error of a pipeline: whichever stage failed, with what it was working on.

use std::path::PathBuf;

/// A failed pipeline stage.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// Reading or writing a file.
    #[error(transparent)]
    Io(#[from] truss_io::IoError),
    /// The detector failed on a frame.
    #[error(transparent)]
    Detect(#[from] truss_detect::DetectError),
    /// Stereo matching or locating failed.
    #[error(transparent)]
    Stereo(#[from] truss_stereo::StereoError),
    /// The detector failed on one frame.
    #[error("frame {frame}: {source}")]
    AtFrame {
        /// The frame.
        frame: u64,
        /// What the detector said.
        source: truss_detect::DetectError,
    },
    /// The counter refused a frame of `run`.
    #[error("counting {run}: {source}")]
    Count {
        /// The run directory.
        run: PathBuf,
        /// What the counter said.
        source: truss_count::CountError,
    },
    /// A source that gave no frame.
    #[error("{run}: the run has no frames (frames.csv holds only its header?): nothing to count")]
    NoFrames {
        /// The run directory or recording.
        run: PathBuf,
    },
    /// A growth step refused its cloud.
    #[error(transparent)]
    Grow(#[from] truss_grow::GrowError),
    /// A growth step refused the cloud of a file.
    #[error("{path}: {source}")]
    GrowAt {
        /// The cloud's file.
        path: PathBuf,
        /// What the step said.
        source: truss_grow::GrowError,
    },
    /// The picking pipeline refused its input or settings, or picks.csv could not be written or read.
    #[error(transparent)]
    Pick(#[from] truss_pick::PickError),
    /// The picking pipeline refused one frame.
    #[error("frame {frame}: {source}")]
    PickAt {
        /// The frame.
        frame: u64,
        /// What the pipeline said.
        source: truss_pick::PickError,
    },
    /// A setting outside its domain.
    #[error("{0}")]
    Setting(String),
}
