//! Ground truth of synthetic or annotated runs: `gt/trusses.csv`, `gt/fruits.csv`, `gt/poses.csv`
//! (docs/design.md §3). The per-frame boxes, `gt/trusses_mot.txt`, are MOTChallenge files (see [`crate::MotRecord`]).
//!
//! Positions are in the track frame: x along the robot's travel (metres from the camera's position at the
//! first frame), y down, z from the camera's optical centre toward the target ridge.

use std::path::Path;

use crate::IoError;
use crate::csv::{ByFrame, CsvLines, FrameRow, LineWriter};

/// File names inside `gt/`.
pub mod files {
    /// One row per truss.
    pub const TRUSSES: &str = "trusses.csv";
    /// One row per fruit.
    pub const FRUITS: &str = "fruits.csv";
    /// Per-frame MOTChallenge boxes of target-ridge trusses.
    pub const TRUSSES_MOT: &str = "trusses_mot.txt";
    /// The camera's true pose per frame.
    pub const POSES: &str = "poses.csv";
    /// Every visible truss and fruit per frame, on every ridge.
    pub const BOXES: &str = "boxes.csv";
}

const TRUSSES_HEADER: &str = "id,plant,x_m,y_m,z_m,mature,immature,ridge";
const FRUITS_HEADER: &str = "id,truss_id,x_m,y_m,z_m,diameter_m,ripeness,mature";
const POSES_HEADER: &str = "frame,x_m,y_m,yaw_rad";

/// One truss of the ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct GtTruss {
    /// Truss id (the MOT track id in `trusses_mot.txt`).
    pub id: u64,
    /// Id of the plant it grows on.
    pub plant: u64,
    /// Position (centroid of its fruits), track frame, metres.
    pub position_m: [f64; 3],
    /// Number of mature fruits.
    pub mature: u32,
    /// Number of immature fruits.
    pub immature: u32,
    /// Which ridge: 0 the target ridge, 1 the far side of the same ridge, 2 the next ridge.
    pub ridge: u8,
}

/// One fruit of the ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct GtFruit {
    /// Fruit id.
    pub id: u64,
    /// The truss it belongs to.
    pub truss_id: u64,
    /// Centre, track frame, metres.
    pub position_m: [f64; 3],
    /// Diameter, metres.
    pub diameter_m: f64,
    /// Ripeness in `[0, 1]` (0 green, 1 fully red).
    pub ripeness: f64,
    /// Whether the fruit counts as mature.
    pub mature: bool,
}

/// The true pose of the camera at one frame (what noise-free odometry would report).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtPose {
    /// Frame index.
    pub frame: u64,
    /// Position along the track, metres.
    pub x_m: f64,
    /// Sideways offset, metres.
    pub y_m: f64,
    /// Heading, radians.
    pub yaw_rad: f64,
}

/// All the per-object ground truth of a run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GroundTruth {
    /// Every truss, on every ridge.
    pub trusses: Vec<GtTruss>,
    /// Every fruit.
    pub fruits: Vec<GtFruit>,
}

fn write_rows<T>(path: &Path, header: &str, rows: &[T], line: impl Fn(&T) -> String) -> Result<(), IoError> {
    let mut w = LineWriter::create(path, Some(header))?;
    for r in rows {
        w.line(format_args!("{}", line(r)))?;
    }
    w.finish()
}

/// Writes `trusses.csv`.
///
/// # Errors
/// The file cannot be written.
pub fn write_trusses(path: &Path, trusses: &[GtTruss]) -> Result<(), IoError> {
    write_rows(path, TRUSSES_HEADER, trusses, |t| {
        let [x, y, z] = t.position_m;
        format!(
            "{},{},{x:.6},{y:.6},{z:.6},{},{},{}",
            t.id, t.plant, t.mature, t.immature, t.ridge
        )
    })
}

/// Writes `fruits.csv`.
///
/// # Errors
/// The file cannot be written.
pub fn write_fruits(path: &Path, fruits: &[GtFruit]) -> Result<(), IoError> {
    write_rows(path, FRUITS_HEADER, fruits, |f| {
        let [x, y, z] = f.position_m;
        format!(
            "{},{},{x:.6},{y:.6},{z:.6},{:.6},{:.4},{}",
            f.id,
            f.truss_id,
            f.diameter_m,
            f.ripeness,
            u8::from(f.mature)
        )
    })
}

/// Writes `poses.csv`.
///
/// # Errors
/// The file cannot be written.
pub fn write_poses(path: &Path, poses: &[GtPose]) -> Result<(), IoError> {
    write_rows(path, POSES_HEADER, poses, |p| {
        format!("{},{:.6},{:.6},{:.6}", p.frame, p.x_m, p.y_m, p.yaw_rad)
    })
}

/// Reads `trusses.csv`.
///
/// # Errors
/// A missing file, a wrong header, or a malformed row (named by line).
pub fn read_trusses(path: &Path) -> Result<Vec<GtTruss>, IoError> {
    let mut lines = CsvLines::open(path, Some(TRUSSES_HEADER), "gt/")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(8)? {
        out.push(GtTruss {
            id: r.parse(0, "id")?,
            plant: r.parse(1, "plant")?,
            position_m: [
                r.parse_f64(2, "x_m")?,
                r.parse_f64(3, "y_m")?,
                r.parse_f64(4, "z_m")?,
            ],
            mature: r.parse(5, "mature")?,
            immature: r.parse(6, "immature")?,
            ridge: r.parse(7, "ridge")?,
        });
    }
    Ok(out)
}

/// Reads `fruits.csv`.
///
/// # Errors
/// A missing file, a wrong header, or a malformed row (named by line).
pub fn read_fruits(path: &Path) -> Result<Vec<GtFruit>, IoError> {
    let mut lines = CsvLines::open(path, Some(FRUITS_HEADER), "gt/")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(8)? {
        let ripeness = r.parse_f64(6, "ripeness")?;
        if !(0.0..=1.0).contains(&ripeness) {
            return Err(r.error(format!("ripeness {ripeness} is outside [0, 1]")));
        }
        out.push(GtFruit {
            id: r.parse(0, "id")?,
            truss_id: r.parse(1, "truss_id")?,
            position_m: [
                r.parse_f64(2, "x_m")?,
                r.parse_f64(3, "y_m")?,
                r.parse_f64(4, "z_m")?,
            ],
            diameter_m: r.parse_f64(5, "diameter_m")?,
            ripeness,
            mature: r.parse_flag(7, "mature")?,
        });
    }
    Ok(out)
}

/// Reads `poses.csv`.
///
/// # Errors
/// A missing file, a wrong header, or a malformed row (named by line).
pub fn read_poses(path: &Path) -> Result<Vec<GtPose>, IoError> {
    let mut lines = CsvLines::open(path, Some(POSES_HEADER), "gt/")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(4)? {
        out.push(GtPose {
            frame: r.parse(0, "frame")?,
            x_m: r.parse_f64(1, "x_m")?,
            y_m: r.parse_f64(2, "y_m")?,
            yaw_rad: r.parse_f64(3, "yaw_rad")?,
        });
    }
    Ok(out)
}

impl GroundTruth {
    /// Reads `trusses.csv` and `fruits.csv` from a `gt/` directory.
    ///
    /// # Errors
    /// As [`read_trusses`] and [`read_fruits`].
    pub fn read(gt_dir: &Path) -> Result<Self, IoError> {
        Ok(Self {
            trusses: read_trusses(&gt_dir.join(files::TRUSSES))?,
            fruits: read_fruits(&gt_dir.join(files::FRUITS))?,
        })
    }

    /// Writes `trusses.csv` and `fruits.csv` into a `gt/` directory, creating it.
    ///
    /// # Errors
    /// The directory or files cannot be written.
    pub fn write(&self, gt_dir: &Path) -> Result<(), IoError> {
        std::fs::create_dir_all(gt_dir).map_err(|e| IoError::os(gt_dir, e))?;
        write_trusses(&gt_dir.join(files::TRUSSES), &self.trusses)?;
        write_fruits(&gt_dir.join(files::FRUITS), &self.fruits)
    }
}

const BOXES_HEADER: &str = "frame,class,id,ridge,x1,y1,x2,y2,visibility,cut";

/// One object seen in one frame of a synthetic run (`gt/boxes.csv`): every truss and fruit on every ridge
/// with visible pixels. This is what a perfect detector would see; the oracle detector degrades it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtBox {
    /// Frame index (0-based, as in `frames.csv`).
    pub frame: u64,
    /// What the object is (fruit classes by their ground-truth maturity).
    pub class: truss_core::Class,
    /// Truss or fruit id (`trusses.csv` / `fruits.csv`).
    pub id: u64,
    /// Ridge of the object (0 = target).
    pub ridge: u8,
    /// Tight box around its visible pixels.
    pub bbox: truss_core::BBox,
    /// Visible share of its unoccluded, unclipped pixels.
    pub visibility: f32,
    /// Whether the image border cuts it.
    pub cut: bool,
}

/// Writes `gt/boxes.csv` frame by frame.
pub struct BoxesWriter(LineWriter);

impl BoxesWriter {
    /// Creates the file and writes its header.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        LineWriter::create(path, Some(BOXES_HEADER)).map(Self)
    }

    /// Appends one box.
    ///
    /// # Errors
    /// The write fails.
    pub fn write(&mut self, b: &GtBox) -> Result<(), IoError> {
        let r = &b.bbox;
        self.0.line(format_args!(
            "{},{},{},{},{:.1},{:.1},{:.1},{:.1},{:.4},{}",
            b.frame,
            b.class.name(),
            b.id,
            b.ridge,
            r.x1,
            r.y1,
            r.x2,
            r.y2,
            b.visibility,
            u8::from(b.cut)
        ))
    }

    /// Completes the file: until this call it exists only under a temporary name.
    ///
    /// # Errors
    /// The final write fails.
    pub fn finish(self) -> Result<(), IoError> {
        self.0.finish()
    }
}

/// Streams `gt/boxes.csv` frame by frame (rows must be in frame order, as the simulator writes them).
pub struct BoxesReader {
    lines: CsvLines,
    frames: ByFrame<GtBox>,
}

impl BoxesReader {
    /// Opens the file and checks its header.
    ///
    /// # Errors
    /// A missing file or a wrong header.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        Ok(Self {
            lines: CsvLines::open(path, Some(BOXES_HEADER), "gt/")?,
            frames: ByFrame::new(path),
        })
    }

    fn next_box(lines: &mut CsvLines) -> Result<Option<FrameRow<GtBox>>, IoError> {
        let Some(r) = lines.next_row(10)? else {
            return Ok(None);
        };
        let class = truss_core::Class::from_name(r.fields[1]).map_err(|e| r.error(e.to_string()))?;
        let f = |i, name| r.parse_f64(i, name).map(|v| v as f32);
        let b = GtBox {
            frame: r.parse(0, "frame")?,
            class,
            id: r.parse(2, "id")?,
            ridge: r.parse(3, "ridge")?,
            bbox: truss_core::BBox::new(f(4, "x1")?, f(5, "y1")?, f(6, "x2")?, f(7, "y2")?),
            visibility: f(8, "visibility")?,
            cut: r.parse_flag(9, "cut")?,
        };
        Ok(Some((b.frame, b, r.line)))
    }

    /// The boxes of `frame`, skipping earlier frames. Frames must be asked for in increasing order.
    ///
    /// # Errors
    /// A malformed row, or rows whose frames go backwards.
    pub fn boxes_for(&mut self, frame: u64, out: &mut Vec<GtBox>) -> Result<(), IoError> {
        out.clear();
        let lines = &mut self.lines;
        self.frames.take(frame, out, || Self::next_box(lines))
    }
}
