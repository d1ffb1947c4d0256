//! A count's output folder (`truss count --out DIR`): `tuples.csv` (one row per counted truss),
//! `fruits.csv` (one row per counted fruit), `tracks_mot.txt` (the tracker's boxes, MOTChallenge; written
//! with [`crate::MotWriter`]) and `summary.json` (totals, the detector and every counting setting, the
//! source and the other files' hashes: the manifest, written last; see [`crate::check_count`]).

use std::path::Path;

use serde::{Deserialize, Serialize};
use truss_core::{FruitRecord, TupleRow};

use crate::IoError;
use crate::csv::{CsvLines, LineWriter};

/// File names inside a count's output folder.
pub mod count_files {
    /// One final row per truss: the retained tuple of seed 000 eq. 1 with the counted fruit.
    pub const TUPLES: &str = "tuples.csv";
    /// The tracker's boxes, MOTChallenge.
    pub const TRACKS: &str = "tracks_mot.txt";
    /// Totals, settings, drop counters and timings.
    pub const SUMMARY: &str = "summary.json";
    /// One row per counted fruit: its truss and 3D position in the track frame.
    pub const FRUITS: &str = "fruits.csv";
    /// Header of [`TUPLES`].
    pub const TUPLES_HEADER: &str = "frame,id,X,Y,x_m,y_m,W,H,w_m,h_m,mature,immature,D_m,S_m";
    /// Header of [`FRUITS`].
    pub const FRUITS_HEADER: &str = "truss_id,x_m,y_m,z_m,mature,views";
}

use count_files::{FRUITS_HEADER, TUPLES_HEADER};

/// Writes `tuples.csv`: pixels to 0.1 px, metres to 0.1 mm.
///
/// # Errors
/// The file cannot be written.
pub fn write_tuples(path: &Path, rows: &[TupleRow]) -> Result<(), IoError> {
    let mut w = LineWriter::create(path, Some(TUPLES_HEADER))?;
    for t in rows {
        w.line(format_args!(
            "{},{},{:.1},{:.1},{:.4},{:.4},{:.1},{:.1},{:.4},{:.4},{},{},{:.4},{:.4}",
            t.frame,
            t.id,
            t.x_px,
            t.y_px,
            t.x_m,
            t.y_m,
            t.w_px,
            t.h_px,
            t.w_m,
            t.h_m,
            t.mature,
            t.immature,
            t.depth_m,
            t.odometry_m
        ))?;
    }
    w.finish()
}

/// Reads `tuples.csv`.
///
/// # Errors
/// A missing file, a wrong header, or a row that does not parse (named by file and line).
pub fn read_tuples(path: &Path) -> Result<Vec<TupleRow>, IoError> {
    let mut lines = CsvLines::open(path, Some(TUPLES_HEADER), "a count's output folder")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(14)? {
        out.push(TupleRow {
            frame: r.parse(0, "frame")?,
            id: r.parse(1, "id")?,
            x_px: r.parse_f64(2, "X")?,
            y_px: r.parse_f64(3, "Y")?,
            x_m: r.parse_f64(4, "x_m")?,
            y_m: r.parse_f64(5, "y_m")?,
            w_px: r.parse_f64(6, "W")?,
            h_px: r.parse_f64(7, "H")?,
            w_m: r.parse_f64(8, "w_m")?,
            h_m: r.parse_f64(9, "h_m")?,
            mature: r.parse(10, "mature")?,
            immature: r.parse(11, "immature")?,
            depth_m: r.parse_f64(12, "D_m")?,
            odometry_m: r.parse_f64(13, "S_m")?,
        });
    }
    Ok(out)
}

/// Writes a count's `fruits.csv`: metres to 0.1 mm, `mature` as 0 / 1.
///
/// # Errors
/// The file cannot be written.
pub fn write_counted_fruits(path: &Path, fruits: &[FruitRecord]) -> Result<(), IoError> {
    let mut w = LineWriter::create(path, Some(FRUITS_HEADER))?;
    for f in fruits {
        w.line(format_args!(
            "{},{:.4},{:.4},{:.4},{},{}",
            f.truss_id,
            f.x_m,
            f.y_m,
            f.z_m,
            u8::from(f.mature),
            f.views
        ))?;
    }
    w.finish()
}

/// Reads a count's `fruits.csv`.
///
/// # Errors
/// A missing file, a wrong header, or a row that does not parse (named by file and line).
pub fn read_counted_fruits(path: &Path) -> Result<Vec<FruitRecord>, IoError> {
    let mut lines = CsvLines::open(path, Some(FRUITS_HEADER), "a count's output folder")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(6)? {
        out.push(FruitRecord {
            truss_id: r.parse(0, "truss_id")?,
            x_m: r.parse_f64(1, "x_m")?,
            y_m: r.parse_f64(2, "y_m")?,
            z_m: r.parse_f64(3, "z_m")?,
            mature: r.parse_flag(4, "mature")?,
            views: r.parse(5, "views")?,
        });
    }
    Ok(out)
}

/// The contents of `summary.json`: the totals, what ran (the detector as its spec, which parses back to
/// the same detector, and every counting setting), what was dropped on the way, and the speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountSummaryFile {
    /// The truss version that wrote the count.
    pub truss_version: String,
    /// The run (or recording) the count was made from.
    pub source: crate::SourceIdentity,
    /// When the source's first frame was recorded (seconds since 1970-01-01 UTC), for sources that
    /// know it ([`crate::FrameSource::recorded_at_unix_s`]); absent for simulated runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded_at_unix_s: Option<i64>,
    /// The content hash of each other file of the folder, by name: a reader refuses a folder whose files
    /// differ ([`crate::check_count`]).
    pub files: std::collections::BTreeMap<String, String>,
    /// Counted trusses.
    pub trusses: u64,
    /// Counted mature fruit.
    pub mature: u64,
    /// Counted immature fruit.
    pub immature: u64,
    /// Frames read.
    pub frames: u64,
    /// The detector spec (`--detector`), complete: parsing it gives the same detector.
    pub detector: String,
    /// Every counting setting, as the settings file spells it.
    pub settings: serde_json::Value,
    /// Frames whose depth image held no valid pixel.
    pub frames_without_depth: u64,
    /// Detections the model gave with a non-finite or empty box or a non-finite score, dropped before
    /// counting.
    pub detections_dropped: u64,
    /// Fruit detections seen.
    pub fruits_detected: u64,
    /// Fruit detections without depth.
    pub fruits_without_depth: u64,
    /// Fruit detections whose depth was ambiguous.
    pub fruits_ambiguous_depth: u64,
    /// Fruit detections beyond the depth gate.
    pub fruits_beyond_gate: u64,
    /// Fruit detections inside no truss box.
    pub fruits_unassigned: u64,
    /// Truss detections seen.
    pub trusses_detected: u64,
    /// Truss detections beyond the depth gate.
    pub trusses_beyond_gate: u64,
    /// Truss detections holding no fruit.
    pub trusses_without_fruit: u64,
    /// Truss detections at the image edge.
    pub trusses_at_edge: u64,
    /// Tracks never confirmed.
    pub unconfirmed_tracks: u64,
    /// Confirmed tracks that ended with too few counted fruit.
    pub fruitless_tracks: u64,
    /// Fruit whose two ripeness sources disagreed.
    pub ripeness_disagreements: u64,
    /// Total odometry correction applied, metres (0.1 mm).
    pub odometry_correction_m: f64,
    /// Frames per second of everything after detection (0.1 frame/s).
    pub post_detection_fps: f64,
}

/// Rounds `v` to `decimals` decimal places, as summary.json stores its measured figures.
#[must_use]
pub fn round_to(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (v * scale).round() / scale
}

/// Writes `value` as pretty-printed JSON with a final newline.
///
/// # Errors
/// The value cannot be serialised or the file cannot be written.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), IoError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| IoError::Json {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    text.push('\n');
    crate::write_atomic(path, text.as_bytes())
}

/// Reads a JSON file into `T`.
///
/// # Errors
/// A missing file, or JSON that does not match `T` (with line and column).
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::os(path, e))?;
    serde_json::from_str(&text).map_err(|e| IoError::Json {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("truss-io-count-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn tuples_and_fruits_round_trip_at_their_precision() {
        let d = scratch("rt");
        let t = TupleRow {
            frame: 12,
            id: 3,
            x_px: 100.26,
            y_px: 50.0,
            x_m: 0.123_44,
            y_m: -0.05,
            w_px: 80.0,
            h_px: 90.0,
            w_m: 0.1,
            h_m: 0.12,
            mature: 2,
            immature: 5,
            depth_m: 0.45,
            odometry_m: 1.5,
        };
        write_tuples(&d.join("t.csv"), &[t]).unwrap();
        let text = std::fs::read_to_string(d.join("t.csv")).unwrap();
        assert_eq!(
            text,
            format!(
                "{TUPLES_HEADER}\n12,3,100.3,50.0,0.1234,-0.0500,80.0,90.0,0.1000,0.1200,2,5,0.4500,1.5000\n"
            )
        );
        let back = read_tuples(&d.join("t.csv")).unwrap();
        assert_eq!((back[0].id, back[0].mature, back[0].immature), (3, 2, 5));
        assert!((back[0].x_m - 0.1234).abs() < 1e-12);
        let f = FruitRecord {
            truss_id: 3,
            x_m: 1.0,
            y_m: 0.2,
            z_m: 0.45,
            mature: true,
            views: 7,
        };
        write_counted_fruits(&d.join("f.csv"), &[f]).unwrap();
        assert_eq!(read_counted_fruits(&d.join("f.csv")).unwrap(), vec![f]);
    }

    #[test]
    fn bad_rows_name_file_and_line() {
        let d = scratch("bad");
        let p = d.join("f.csv");
        std::fs::write(&p, format!("{FRUITS_HEADER}\n1,0,0,0,2,3\n")).unwrap();
        let e = read_counted_fruits(&p).unwrap_err().to_string();
        assert!(e.contains("f.csv:2") && e.contains("mature"), "{e}");
        std::fs::write(&p, "truss,x\n").unwrap();
        assert!(read_tuples(&p).unwrap_err().to_string().contains("header"));
    }
}
