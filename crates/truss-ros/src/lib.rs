//! Robot recordings as a frame source: ROS 2 MCAP and SQLite3 bags, ROS 1 bags (the ROS camera
//! wrappers' layout and the RealSense SDK's), decoded without ROS installed.
//!
//! Layers, each usable alone:
//! 1. [`Recording`]: a container streamed message by message (one chunk or batch of rows in memory);
//! 2. [`decode`](decode::decode): a message's bytes into a [`Value`] by its `.msg` definition (CDR or
//!    ROS 1), and [`messages`]: the types truss reads, out of a value;
//! 3. [`RecordingSource`]: colour, depth, camera_info and odometry topics into truss [`Frame`]s —
//!    colour and depth paired by stamp, depth registered into the colour camera where it is not aligned,
//!    odometry interpolated to each colour stamp — a [`truss_io::FrameSource`] like a run directory;
//!    [`read_stereo_pair`]: a stereo camera's left / right pair with both calibrations.
//!
//! [`Frame`]: truss_core::Frame

mod builtin;
mod cdr_write;
mod container;
pub mod decode;
mod error;
pub mod export;
mod frames;
pub mod imaging;
pub mod messages;
pub mod msgdef;
pub mod register;
pub mod select;
mod stereo;
mod survey;

pub use builtin::DEFINITIONS as BUILTIN_DEFINITIONS;
pub use container::{Connection, Format, RawMessage, Recording};
pub use decode::{Encoding, Value};
pub use error::RosError;
pub use export::{CountOverlay, ExportStats, export_mcap};
pub use frames::{MAX_IN_FLIGHT, RecordingSource, SourceOptions, SourceStats, is_recording, open_frames};
pub use select::{Selection, TopicFlags};
pub use stereo::{MAX_PAIR_OFFSET_NS, StereoFrame, StereoTopics, read_stereo_pair, stereo_selection};
pub use survey::{Survey, TopicSurvey, import, survey};
