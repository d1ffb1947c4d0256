//! Reading and writing truss's files: run directories (`camera.yaml`, `frames.csv`, `rgb/`, `depth/`, `gt/`),
//! camera files, MOTChallenge text files — the formats of docs/design.md §3 — and YOLO label files of labelled
//! photo folders.
//!
//! Runs are streamed frame by frame: [`RunReader`] holds one CSV line and one frame in memory at a time, so
//! runs of any length can be processed. Every error names the file (and line, where there is one) and the
//! offending value.
//!
//! ```no_run
//! use truss_io::{FrameSource, RunReader};
//! let mut run = RunReader::open("run/")?;
//! while let Some(frame) = run.next_frame() {
//!     let frame = frame?;
//!     println!("frame {} at {:.2} s", frame.index, frame.timestamp_s);
//! }
//! # Ok::<(), truss_io::IoError>(())
//! ```

mod atomic;
mod camera_file;
mod camera_formats;
mod count_dir;
mod csv;
mod detections;
mod error;
mod glob;
mod gt;
mod label_sets;
mod manifest;
mod mot;
mod out_dir;
pub mod pick_truth;
pub mod ply;
mod run;
mod stereo_files;
mod table;
mod yaml_file;
mod yolo_labels;

pub use atomic::{AtomicFile, PARTIAL_SUFFIX, is_partial, write_atomic};
pub use camera_file::{read_camera, write_camera};
pub use camera_formats::{
    CameraFormat, CameraInfo, PairRectification, read_camera_any, read_camera_info, read_opencv_camera,
    right_info_path, write_camera_as, write_camera_info, write_opencv_camera,
};
pub use count_dir::{
    CountSummaryFile, count_files, read_counted_fruits, read_json, read_tuples, round_to,
    write_counted_fruits, write_json, write_tuples,
};
pub use detections::{DETECTIONS_HEADER, DetectionsReader, DetectionsWriter, read_detections};
pub use error::IoError;
pub use glob::expand_glob;
pub use gt::{
    BoxesReader, BoxesWriter, GroundTruth, GtBox, GtFruit, GtPose, GtTruss, files as gt_files, read_fruits,
    read_poses, read_trusses, write_fruits, write_poses, write_trusses,
};
pub use label_sets::{CocoImage, CocoLabels, read_coco_labels, read_dataset_names};
pub use manifest::{SourceIdentity, check_count, count_file_hashes, file_hash, source_identity};
pub use mot::{MotRecord, MotWriter, read_mot};
pub use out_dir::{
    COUNT_OUTPUT, DETECT_OUTPUT, OutputKind, PICK_OUTPUT, RUN_OUTPUT, STEREO_OUTPUT, VAL_OUTPUT,
    prepare_output,
};
pub use run::{
    FrameRecord, RunReader, RunWriter, paths, read_depth_png, read_rgb_image, write_depth_png, write_rgb_png,
};
pub use stereo_files::{
    BOXES_HEADER, LOCATED_HEADER, POINTS_HEADER, read_gray_image, write_box_centres, write_located,
    write_points_csv, write_points_ply,
};
pub use table::Table;
pub use yolo_labels::{
    YoloLabel, format_yolo_labels, list_labelled_images, parse_yolo_labels, read_yolo_labels,
    write_yolo_labels,
};

use truss_core::{Camera, Frame};

/// A stream of frames from one camera: a run directory, a recording, a live camera.
pub trait FrameSource {
    /// The camera the frames come from.
    fn camera(&self) -> &Camera;
    /// The next frame, `None` at the end of the stream.
    fn next_frame(&mut self) -> Option<Result<Frame, IoError>>;
    /// When the first frame read so far was recorded, in whole seconds since 1970-01-01 UTC, where the
    /// source knows (a recording's message stamps); `None` for sources without a clock, such as a
    /// simulated run.
    fn recorded_at_unix_s(&self) -> Option<i64> {
        None
    }
}
