//! Detection files: `frame,class,score,x1,y1,x2,y2`, one detection per row, frames in increasing order
//! (frames without detections have no rows). Classes by name: `truss`, `fruit_mature`, `fruit_immature`.
//! This is the format `truss detect` writes and `truss count --detector file:PATH` reads, so any outside
//! model can feed truss.

use std::collections::BTreeMap;
use std::path::Path;

use truss_core::{BBox, Class, Detection, FrameIndex};

use crate::IoError;
use crate::csv::{ByFrame, CsvLines, FrameRow, LineWriter};

/// Header of a detections file.
pub const DETECTIONS_HEADER: &str = "frame,class,score,x1,y1,x2,y2";

/// Streams a detections file frame by frame.
pub struct DetectionsReader {
    lines: CsvLines,
    frames: ByFrame<Detection>,
}

impl DetectionsReader {
    /// Opens the file and checks its header.
    ///
    /// # Errors
    /// A missing file or a wrong header.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        Ok(Self {
            lines: CsvLines::open(path, Some(DETECTIONS_HEADER), "--detector file:")?,
            frames: ByFrame::new(path),
        })
    }

    fn next_row(lines: &mut CsvLines) -> Result<Option<FrameRow<Detection>>, IoError> {
        let Some(r) = lines.next_row(7)? else {
            return Ok(None);
        };
        let class = Class::from_name(r.fields[1]).map_err(|e| r.error(e.to_string()))?;
        let f = |i, name| r.parse_f64(i, name).map(|v| v as f32);
        let score = f(2, "score")?;
        if !(0.0..=1.0).contains(&score) {
            return Err(r.error(format!("score {score} is outside [0, 1]")));
        }
        let (x1, y1, x2, y2) = (f(3, "x1")?, f(4, "y1")?, f(5, "x2")?, f(6, "y2")?);
        if x2 < x1 || y2 < y1 {
            return Err(r.error(format!("box ({x1}, {y1})-({x2}, {y2}) has its corners swapped")));
        }
        let frame: FrameIndex = r.parse(0, "frame")?;
        Ok(Some((
            frame,
            Detection {
                class,
                score,
                bbox: BBox::new(x1, y1, x2, y2),
            },
            r.line,
        )))
    }

    /// Appends the detections of `frame` to `out`. Frames must be asked for in increasing order; rows of
    /// frames never asked for are skipped.
    ///
    /// # Errors
    /// A malformed row, or rows whose frames go backwards.
    pub fn detections_for(&mut self, frame: FrameIndex, out: &mut Vec<Detection>) -> Result<(), IoError> {
        let lines = &mut self.lines;
        self.frames.take(frame, out, || Self::next_row(lines))
    }
}

/// Reads a whole detections file: every frame's detections, by 0-based frame (frames without
/// detections are absent).
///
/// # Errors
/// A missing file, a wrong header, a malformed row, or rows whose frames go backwards.
pub fn read_detections(path: &Path) -> Result<BTreeMap<FrameIndex, Vec<Detection>>, IoError> {
    let mut lines = CsvLines::open(path, Some(DETECTIONS_HEADER), "--detections")?;
    let mut out: BTreeMap<FrameIndex, Vec<Detection>> = BTreeMap::new();
    let mut last = None;
    while let Some((frame, detection, line)) = DetectionsReader::next_row(&mut lines)? {
        if let Some(previous) = last.filter(|&p| frame < p) {
            return Err(IoError::NotMonotonic {
                path: path.to_owned(),
                line,
                what: "frame",
                previous: previous as f64,
                found: frame as f64,
            });
        }
        last = Some(frame);
        out.entry(frame).or_default().push(detection);
    }
    Ok(out)
}

/// Writes a detections file.
pub struct DetectionsWriter(LineWriter);

impl DetectionsWriter {
    /// Creates the file and writes its header.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        LineWriter::create(path, Some(DETECTIONS_HEADER)).map(Self)
    }

    /// Appends the detections of one frame.
    ///
    /// # Errors
    /// The write fails.
    pub fn write(&mut self, frame: FrameIndex, detections: &[Detection]) -> Result<(), IoError> {
        for d in detections {
            let b = &d.bbox;
            self.0.line(format_args!(
                "{frame},{},{:.4},{:.2},{:.2},{:.2},{:.2}",
                d.class.name(),
                d.score,
                b.x1,
                b.y1,
                b.x2,
                b.y2
            ))?;
        }
        Ok(())
    }

    /// Completes the file: until this call it exists only under a temporary name.
    ///
    /// # Errors
    /// The final write fails.
    pub fn finish(self) -> Result<(), IoError> {
        self.0.finish()
    }
}
