//! Counting tomato trusses and their mature / immature fruit along a greenhouse row: the method of seed 000
//! §2.3 (YOLO detections, depth gate, odometry-based inter-frame prediction, IoU association,
//! post-processing) and truss's improvements on it, as a streaming [`Counter`] whose memory is bounded by the
//! tracks open (and the boxes of each, held until it ends); and, in
//! [`baselines`], the methods it is compared with behind the same interface (SORT, ByteTrack, DeepSORT-style,
//! density estimation); [`Method`] names them all.
//!
//! ```
//! use truss_core::{Camera, Intrinsics};
//! use truss_count::{CountConfig, Counter, TrussCounter};
//! let camera = Camera::pinhole(Intrinsics::centered(1280, 720, 823.88, 823.88));
//! let mut counter = TrussCounter::new(CountConfig::paper(), &camera);
//! let mut records = Vec::new();
//! let summary = counter.finish(&mut records);
//! assert_eq!(summary.trusses, 0);
//! ```

pub mod baselines;
mod config;
mod counter;
mod method;
mod tuple;

pub use config::{
    Assignment, ConfigDomain, ConfigError, CountConfig, DEFAULT_K_RANGE, FruitCount, RipenessSource,
};
pub use counter::TrussCounter;
pub use method::Method;
pub use truss_core::{FruitRecord, TupleRow};
pub use tuple::{FrameInput, FrameStats, FruitObs, Tuple, build_tuples, k_index};

use std::time::Duration;

use truss_core::{BBox, Detection, Frame, FrameIndex};

/// What can go wrong counting.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum CountError {
    /// A frame without odometry: inter-frame prediction needs the robot's displacement.
    #[error(
        "frame {frame}: no odometry (odom_x_m is empty); the counter predicts boxes from the robot's displacement"
    )]
    NoOdometry {
        /// The frame.
        frame: FrameIndex,
    },
    /// Odometry that goes back by more than a slip.
    #[error("frame {frame}: odometry goes backwards from {previous_m:.3} m to {x_m:.3} m")]
    OdometryBackwards {
        /// The frame.
        frame: FrameIndex,
        /// Its odometry.
        x_m: f64,
        /// The previous frame's.
        previous_m: f64,
    },
    /// Frames out of order.
    #[error("frame {frame} comes after frame {previous}")]
    FrameOrder {
        /// The frame.
        frame: FrameIndex,
        /// The previous frame.
        previous: FrameIndex,
    },
    /// A frame of the wrong size.
    #[error("frame {frame} is {width}x{height}, but the camera is {expected_width}x{expected_height}")]
    FrameSize {
        /// The frame.
        frame: FrameIndex,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The camera's width.
        expected_width: u32,
        /// The camera's height.
        expected_height: u32,
    },
}

/// One track's box in one frame (for `tracks_mot.txt`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackBox {
    /// Track (truss) id.
    pub id: u64,
    /// The frame the box is in: the frame just pushed, or an earlier one (see [`Counter::frame_tracks`]).
    pub frame: FrameIndex,
    /// The box.
    pub bbox: BBox,
    /// Whether it is a prediction (the detector missed the truss in this frame).
    pub predicted: bool,
}

/// A counted truss: its retained tuple and its final fruit counts.
#[derive(Debug, Clone, PartialEq)]
pub struct TrussRecord {
    /// Truss id.
    pub id: u64,
    /// The retained tuple (the view with the most fruit).
    pub tuple: Tuple,
    /// Mature fruit counted, after post-processing.
    pub mature: u32,
    /// Immature fruit counted, after post-processing.
    pub immature: u32,
    /// First frame the truss was seen in.
    pub first_frame: FrameIndex,
    /// Last frame it was seen in.
    pub last_frame: FrameIndex,
    /// Frames it was matched in.
    pub hits: u32,
    /// Fruit added for the part cut off by the top or bottom edge.
    pub edge_compensated: u32,
    /// Fruit added for occlusion by a neighbouring truss.
    pub occlusion_compensated: u32,
    /// The distinct fruit counted for it ([`crate::FruitCount::Distinct3d`]; empty for the best view).
    pub fruits: Vec<FruitRecord>,
}

impl TrussRecord {
    /// The truss's row of tuples.csv: its retained tuple with its final counts.
    #[must_use]
    pub fn row(&self) -> TupleRow {
        let t = &self.tuple;
        TupleRow {
            frame: t.frame,
            id: self.id,
            x_px: t.x_px,
            y_px: t.y_px,
            x_m: t.x_m,
            y_m: t.y_m,
            w_px: t.w_px,
            h_px: t.h_px,
            w_m: t.w_m,
            h_m: t.h_m,
            mature: self.mature,
            immature: self.immature,
            depth_m: t.depth_m,
            odometry_m: t.odometry_m,
        }
    }
}

/// The totals of a counted run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CountSummary {
    /// Trusses counted.
    pub trusses: u64,
    /// Mature fruit counted.
    pub mature: u64,
    /// Immature fruit counted.
    pub immature: u64,
    /// Frames processed.
    pub frames: u64,
    /// Frames without a depth image.
    pub frames_without_depth: u64,
    /// Tracks dropped for too few matches.
    pub unconfirmed_tracks: u64,
    /// Confirmed tracks dropped for ending with fewer than `min_truss_fruits` counted fruit.
    pub fruitless_tracks: u64,
    /// Total odometry correction applied, metres.
    pub odometry_correction_m: f64,
    /// What the gates dropped.
    pub stats: FrameStats,
}

/// A streaming counter: truss's own and every baseline share this interface, and [`Method::counter`]
/// gives any of them as a `Box<dyn Counter>`. Per frame: [`Counter::push`], then the boxes of
/// [`Counter::frame_tracks`] and the records of [`Counter::drain_final`]; after the last frame,
/// [`Counter::finish`], then [`Counter::frame_tracks`] once more (the boxes of the tracks it ended).
pub trait Counter {
    /// Processes one frame and its detections.
    ///
    /// # Errors
    /// Frames without odometry, out of order, of the wrong size, or with odometry going backwards.
    fn push(&mut self, frame: &Frame, detections: &[Detection]) -> Result<(), CountError>;
    /// The tracks' boxes released by the last [`Counter::push`] or [`Counter::finish`], of this frame or
    /// earlier ones: every box of the trusses counted in it (truss's counter), or the frame's own boxes
    /// and those of tracks confirmed in it (the baselines).
    fn frame_tracks(&self) -> &[TrackBox];
    /// Moves the trusses that became final to `out`.
    fn drain_final(&mut self, out: &mut Vec<TrussRecord>);
    /// Finalises every remaining track into `out` and returns the run's totals. Call it once, after the
    /// last frame: the counter holds no tracks afterwards.
    fn finish(&mut self, out: &mut Vec<TrussRecord>) -> CountSummary;
    /// Time spent associating so far: everything in `push` after building the tuples (prediction,
    /// assignment, track bookkeeping). `None` for a method with no association (density estimation),
    /// whose cost is its whole push.
    fn assoc_time(&self) -> Option<Duration>;
    /// The part of [`Counter::assoc_time`] spent following fruit across frames; `None` for a method
    /// without fruit tracks.
    fn fruit_time(&self) -> Option<Duration> {
        None
    }
    /// Frames counted so far by a method that samples the row (density estimation); `None` for one that
    /// counts every frame.
    fn sampled_frames(&self) -> Option<u64> {
        None
    }
}

/// A boxed counter is a counter (so `Box<dyn Counter>`, as [`Method::counter`] gives, goes wherever a
/// generic `impl Counter` does).
impl<C: Counter + ?Sized> Counter for Box<C> {
    fn push(&mut self, frame: &Frame, detections: &[Detection]) -> Result<(), CountError> {
        (**self).push(frame, detections)
    }

    fn frame_tracks(&self) -> &[TrackBox] {
        (**self).frame_tracks()
    }

    fn drain_final(&mut self, out: &mut Vec<TrussRecord>) {
        (**self).drain_final(out);
    }

    fn finish(&mut self, out: &mut Vec<TrussRecord>) -> CountSummary {
        (**self).finish(out)
    }

    fn assoc_time(&self) -> Option<Duration> {
        (**self).assoc_time()
    }

    fn fruit_time(&self) -> Option<Duration> {
        (**self).fruit_time()
    }

    fn sampled_frames(&self) -> Option<u64> {
        (**self).sampled_frames()
    }
}
