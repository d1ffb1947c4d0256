//! MOTChallenge text files: `frame,id,left,top,width,height,mark,class,visibility`, frames 1-based.
//!
//! In ground truth `mark` is the `consider` flag (0 = ignore this box when scoring); in tracker output it is
//! the confidence. Box coordinates use truss's pixel convention ([`truss_core::BBox`]).

use std::path::Path;

use truss_core::BBox;

use crate::IoError;
use crate::csv::{CsvLines, LineWriter};

/// One line of a MOTChallenge file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotRecord {
    /// Frame number, 1-based (frame index + 1).
    pub frame: u64,
    /// Track id.
    pub id: u64,
    /// The box.
    pub bbox: BBox,
    /// Ground truth: 1 to score this box, 0 to ignore it. Tracker output: confidence.
    pub mark: f32,
    /// Object class (truss = 1 in truss's ground truth).
    pub class: i32,
    /// Share of the object that is visible, in `[0, 1]`.
    pub visibility: f32,
}

/// Writes MOTChallenge lines one at a time.
pub struct MotWriter(LineWriter);

impl MotWriter {
    /// Creates the file.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        LineWriter::create(path, None).map(Self)
    }

    /// Appends one line.
    ///
    /// # Errors
    /// The write fails.
    pub fn write(&mut self, r: &MotRecord) -> Result<(), IoError> {
        let b = &r.bbox;
        self.0.line(format_args!(
            "{},{},{:.2},{:.2},{:.2},{:.2},{},{},{:.4}",
            r.frame,
            r.id,
            b.x1,
            b.y1,
            b.width(),
            b.height(),
            r.mark,
            r.class,
            r.visibility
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

/// Reads a whole MOTChallenge file (9 columns; files with 10 columns, as MOT16 hypotheses with x, y, z, are
/// read too and the extra columns ignored).
///
/// # Errors
/// A missing file or a malformed line (named by line number).
pub fn read_mot(path: &Path) -> Result<Vec<MotRecord>, IoError> {
    let mut lines = CsvLines::open(path, None, "the command line")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row_within(9, 10)? {
        let f = |i, name| r.parse_f64(i, name).map(|v| v as f32);
        let (width, height) = (f(4, "width")?, f(5, "height")?);
        if width < 0.0 || height < 0.0 {
            return Err(r.error(format!("negative box size {width}x{height}")));
        }
        let frame: u64 = r.parse(0, "frame")?;
        if frame == 0 {
            return Err(r.error("frame numbers are 1-based, found 0".to_owned()));
        }
        out.push(MotRecord {
            frame,
            id: r.parse(1, "id")?,
            bbox: BBox::from_ltwh(f(2, "left")?, f(3, "top")?, width, height),
            mark: f(6, "mark")?,
            class: r.parse(7, "class")?,
            visibility: f(8, "visibility")?,
        });
    }
    Ok(out)
}
