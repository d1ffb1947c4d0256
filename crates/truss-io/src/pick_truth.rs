//! Picking ground truth of simulated runs (seed 001): `gt/pick_fruits.csv` (each fruit's shape, growth axis,
//! pedicel centre line and true cut point, track frame), `gt/keypoints.csv` (per frame and visible fruit:
//! the five keypoints in the image with COCO visibility and in 3D, camera frame; the cut point likewise),
//! `gt/pick_cameras.csv` (the camera's true position per frame) and `gt/pedicels/NNNNNN.png` (16-bit: the
//! id of the fruit whose pedicel is seen at each pixel, 0 elsewhere).
//!
//! The camera looks along the track frame's +z without rotation, so a frame's camera-frame point is its
//! track-frame point minus that frame's camera position; the growth axis and every direction are the same
//! in both frames.
//!
//! Keypoint order (`truss_core::TomatoKeypoint`; geometry in `truss_sim::fruit`): `p1`, `p2` (where the calyx meets the fruit surface, image left and
//! right), `bottom` (the outline's vertex opposite the calyx), `left`, `right` (the outline's other axis);
//! flip order `[1, 0, 2, 4, 3]`. Visibility: 2 visible, 1 inside the image but hidden behind something
//! (another object or the fruit itself), 0 outside the image or behind the camera.

use std::path::Path;

use truss_core::{DepthImage, TOMATO_KEYPOINT_NAMES, TOMATO_KEYPOINTS};

use crate::IoError;
use crate::csv::{CsvLines, LineWriter, Row};

/// File and folder names inside `gt/`.
pub mod files {
    /// One row per fruit: shape, axis, pedicel, cut point.
    pub const PICK_FRUITS: &str = "pick_fruits.csv";
    /// One row per frame and fruit with visible pixels: keypoints and cut point.
    pub const TOMATO_KEYPOINTS: &str = "keypoints.csv";
    /// One row per frame: the camera's true position.
    pub const PICK_CAMERAS: &str = "pick_cameras.csv";
    /// Per-frame 16-bit PNGs of pedicel pixels by fruit id.
    pub const PEDICELS_DIR: &str = "pedicels";
}

const PICK_FRUITS_HEADER: &str = "id,truss_id,ridge,x_m,y_m,z_m,axis_x,axis_y,axis_z,polar_radius_m,\
equatorial_radius_m,calyx_angle_rad,calyx_x_m,calyx_y_m,calyx_z_m,knuckle_x_m,knuckle_y_m,knuckle_z_m,\
rachis_x_m,rachis_y_m,rachis_z_m,pedicel_radius_m,cut_x_m,cut_y_m,cut_z_m";
const PICK_FRUITS_COLUMNS: usize = 25;
const CAMERAS_HEADER: &str = "frame,x_m,y_m,z_m";

/// One fruit's picking truth, track frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtPickFruit {
    /// Fruit id (`fruits.csv`).
    pub id: u64,
    /// Its truss's id.
    pub truss_id: u64,
    /// Ridge of the truss (0 = target).
    pub ridge: u8,
    /// Centre of the fruit's spheroid.
    pub center_m: [f64; 3],
    /// Unit growth axis from the blossom end to the calyx: the 3D growth vector.
    pub axis: [f64; 3],
    /// Semi-axis along the growth axis.
    pub polar_radius_m: f64,
    /// Semi-axis across it.
    pub equatorial_radius_m: f64,
    /// Polar angle of the circle where the calyx meets the fruit, radians.
    pub calyx_angle_rad: f64,
    /// The pedicel's centre line: calyx, knuckle, rachis.
    pub pedicel_m: [[f64; 3]; 3],
    /// The pedicel's radius.
    pub pedicel_radius_m: f64,
    /// The true cut point, on the pedicel between the calyx and the knuckle.
    pub cut_m: [f64; 3],
}

/// One keypoint (or the cut point) in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtKeypoint {
    /// Pixel column (OpenCV convention: 0 is the centre of the first pixel).
    pub u: f64,
    /// Pixel row.
    pub v: f64,
    /// COCO visibility: 2 visible, 1 hidden, 0 outside the image.
    pub visibility: u8,
    /// Camera frame position, metres (x right, y down, z forward).
    pub camera_m: [f64; 3],
}

/// A fruit's keypoints in one frame (`keypoints.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtFrameKeypoints {
    /// Frame index.
    pub frame: u64,
    /// Fruit id.
    pub fruit_id: u64,
    /// Visible pedicel pixels of this fruit in the frame.
    pub pedicel_px: u32,
    /// The five keypoints in order.
    pub keypoints: [GtKeypoint; TOMATO_KEYPOINTS],
    /// The true cut point.
    pub cut: GtKeypoint,
}

fn keypoints_header() -> String {
    let mut h = String::from("frame,fruit_id,pedicel_px");
    for name in TOMATO_KEYPOINT_NAMES.iter().chain(std::iter::once(&"cut")) {
        for col in ["u", "v", "vis", "x_m", "y_m", "z_m"] {
            h.push_str(&format!(",{name}_{col}"));
        }
    }
    h
}
const KEYPOINT_COLUMNS: usize = 3 + 6 * (TOMATO_KEYPOINTS + 1);

fn point(p: [f64; 3]) -> String {
    format!("{:.6},{:.6},{:.6}", p[0], p[1], p[2])
}

fn read_point(r: &Row<'_>, at: usize, name: &str) -> Result<[f64; 3], IoError> {
    Ok([
        r.parse_f64(at, name)?,
        r.parse_f64(at + 1, name)?,
        r.parse_f64(at + 2, name)?,
    ])
}

/// Writes `pick_fruits.csv`.
///
/// # Errors
/// The file cannot be written.
pub fn write_pick_fruits(path: &Path, fruits: &[GtPickFruit]) -> Result<(), IoError> {
    let mut w = LineWriter::create(path, Some(PICK_FRUITS_HEADER))?;
    for f in fruits {
        let [c, k, r] = f.pedicel_m;
        w.line(format_args!(
            "{},{},{},{},{},{:.6},{:.6},{:.6},{},{},{},{:.6},{}",
            f.id,
            f.truss_id,
            f.ridge,
            point(f.center_m),
            point(f.axis),
            f.polar_radius_m,
            f.equatorial_radius_m,
            f.calyx_angle_rad,
            point(c),
            point(k),
            point(r),
            f.pedicel_radius_m,
            point(f.cut_m)
        ))?;
    }
    w.finish()
}

/// Reads `pick_fruits.csv`.
///
/// # Errors
/// A missing file, a wrong header, or a malformed row (named by line).
pub fn read_pick_fruits(path: &Path) -> Result<Vec<GtPickFruit>, IoError> {
    let mut lines = CsvLines::open(path, Some(PICK_FRUITS_HEADER), "gt/")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(PICK_FRUITS_COLUMNS)? {
        out.push(GtPickFruit {
            id: r.parse(0, "id")?,
            truss_id: r.parse(1, "truss_id")?,
            ridge: r.parse(2, "ridge")?,
            center_m: read_point(&r, 3, "x_m")?,
            axis: read_point(&r, 6, "axis")?,
            polar_radius_m: r.parse_f64(9, "polar_radius_m")?,
            equatorial_radius_m: r.parse_f64(10, "equatorial_radius_m")?,
            calyx_angle_rad: r.parse_f64(11, "calyx_angle_rad")?,
            pedicel_m: [
                read_point(&r, 12, "calyx")?,
                read_point(&r, 15, "knuckle")?,
                read_point(&r, 18, "rachis")?,
            ],
            pedicel_radius_m: r.parse_f64(21, "pedicel_radius_m")?,
            cut_m: read_point(&r, 22, "cut")?,
        });
    }
    Ok(out)
}

/// Writes `keypoints.csv` row by row.
pub struct KeypointsWriter(LineWriter);

impl KeypointsWriter {
    /// Creates the file and writes its header.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        LineWriter::create(path, Some(&keypoints_header())).map(Self)
    }

    /// Writes one row.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&mut self, k: &GtFrameKeypoints) -> Result<(), IoError> {
        let mut line = format!("{},{},{}", k.frame, k.fruit_id, k.pedicel_px);
        for p in k.keypoints.iter().chain(std::iter::once(&k.cut)) {
            line.push_str(&format!(
                ",{:.3},{:.3},{},{}",
                p.u,
                p.v,
                p.visibility,
                point(p.camera_m)
            ));
        }
        self.0.line(format_args!("{line}"))
    }

    /// Finishes the file (it appears whole).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn finish(self) -> Result<(), IoError> {
        self.0.finish()
    }
}

/// Reads `keypoints.csv`.
///
/// # Errors
/// A missing file, a wrong header, a malformed row or a visibility other than 0, 1 or 2.
pub fn read_keypoints(path: &Path) -> Result<Vec<GtFrameKeypoints>, IoError> {
    let header = keypoints_header();
    let mut lines = CsvLines::open(path, Some(&header), "gt/")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(KEYPOINT_COLUMNS)? {
        let kp = |i: usize| -> Result<GtKeypoint, IoError> {
            let at = 3 + 6 * i;
            let visibility: u8 = r.parse(at + 2, "vis")?;
            if visibility > 2 {
                return Err(r.error(format!("visibility {visibility} is not 0, 1 or 2")));
            }
            Ok(GtKeypoint {
                u: r.parse_f64(at, "u")?,
                v: r.parse_f64(at + 1, "v")?,
                visibility,
                camera_m: read_point(&r, at + 3, "x_m")?,
            })
        };
        out.push(GtFrameKeypoints {
            frame: r.parse(0, "frame")?,
            fruit_id: r.parse(1, "fruit_id")?,
            pedicel_px: r.parse(2, "pedicel_px")?,
            keypoints: [kp(0)?, kp(1)?, kp(2)?, kp(3)?, kp(4)?],
            cut: kp(TOMATO_KEYPOINTS)?,
        });
    }
    Ok(out)
}

/// Writes `pick_cameras.csv`: frame and the camera's true position (track frame; it looks along +z).
///
/// # Errors
/// The file cannot be written.
pub fn write_pick_cameras(path: &Path, cameras: &[(u64, [f64; 3])]) -> Result<(), IoError> {
    let mut w = LineWriter::create(path, Some(CAMERAS_HEADER))?;
    for (frame, p) in cameras {
        w.line(format_args!("{frame},{}", point(*p)))?;
    }
    w.finish()
}

/// Reads `pick_cameras.csv`.
///
/// # Errors
/// A missing file, a wrong header, or a malformed row.
pub fn read_pick_cameras(path: &Path) -> Result<Vec<(u64, [f64; 3])>, IoError> {
    let mut lines = CsvLines::open(path, Some(CAMERAS_HEADER), "gt/")?;
    let mut out = Vec::new();
    while let Some(r) = lines.next_row(4)? {
        out.push((r.parse(0, "frame")?, read_point(&r, 1, "x_m")?));
    }
    Ok(out)
}

/// The path of a frame's pedicel image inside `gt/`.
#[must_use]
pub fn pedicel_image_path(gt_dir: &Path, frame: u64) -> std::path::PathBuf {
    gt_dir.join(files::PEDICELS_DIR).join(format!("{frame:06}.png"))
}

/// Writes a pedicel image: 16-bit, the fruit id whose pedicel is seen at each pixel, 0 elsewhere.
///
/// # Errors
/// A buffer that does not match the size; the file cannot be written.
pub fn write_pedicel_image(path: &Path, width: u32, height: u32, ids: Vec<u16>) -> Result<(), IoError> {
    let image = DepthImage::new(width, height, ids, 1.0).map_err(|e| IoError::Image {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    crate::write_depth_png(path, &image)
}

/// Reads a pedicel image: its size and the fruit id per pixel (row-major), 0 where no pedicel is seen.
///
/// # Errors
/// A missing or malformed file, or one that is not 16-bit grey.
pub fn read_pedicel_image(path: &Path) -> Result<(u32, u32, Vec<u16>), IoError> {
    let d = crate::run::read_depth(path, "gt/", 1.0)?;
    Ok((d.width(), d.height(), d.as_raw().to_vec()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn pick_truth_round_trips() {
        let dir = std::env::temp_dir().join(format!("truss-io-pick-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = GtPickFruit {
            id: 3,
            truss_id: 1,
            ridge: 0,
            center_m: [0.1, -0.02, 0.41],
            axis: [0.0, -1.0, 0.0],
            polar_radius_m: 0.024,
            equatorial_radius_m: 0.027,
            calyx_angle_rad: 0.35,
            pedicel_m: [[0.1, -0.044, 0.41], [0.1, -0.055, 0.41], [0.11, -0.07, 0.4]],
            pedicel_radius_m: 0.0015,
            cut_m: [0.1, -0.0495, 0.41],
        };
        write_pick_fruits(&dir.join("f.csv"), &[f]).unwrap();
        assert_eq!(read_pick_fruits(&dir.join("f.csv")).unwrap(), vec![f]);
        let kp = GtKeypoint {
            u: 10.5,
            v: -3.25,
            visibility: 1,
            camera_m: [0.01, 0.02, 0.3],
        };
        let row = GtFrameKeypoints {
            frame: 4,
            fruit_id: 3,
            pedicel_px: 17,
            keypoints: [kp; TOMATO_KEYPOINTS],
            cut: GtKeypoint { visibility: 0, ..kp },
        };
        let mut w = KeypointsWriter::create(&dir.join("k.csv")).unwrap();
        w.write(&row).unwrap();
        w.finish().unwrap();
        assert_eq!(read_keypoints(&dir.join("k.csv")).unwrap(), vec![row]);
        write_pedicel_image(&dir.join("p.png"), 3, 2, vec![0, 1, 2, 0, 65535, 7]).unwrap();
        assert_eq!(
            read_pedicel_image(&dir.join("p.png")).unwrap(),
            (3, 2, vec![0, 1, 2, 0, 65535, 7])
        );
        write_pick_cameras(&dir.join("c.csv"), &[(0, [0.0, 0.0, 0.0]), (5, [0.5, -0.1, 0.2])]).unwrap();
        assert_eq!(
            read_pick_cameras(&dir.join("c.csv")).unwrap()[1],
            (5, [0.5, -0.1, 0.2])
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
