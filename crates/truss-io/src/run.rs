//! Run directories: `camera.yaml`, `frames.csv`, `rgb/`, `depth/` (docs/design.md §3).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageEncoder, ImageReader};
use truss_core::{Camera, DepthImage, Frame, FrameIndex, Odometry, RgbImage};

use crate::atomic::AtomicFile;
use crate::csv::{CsvLines, create};
use crate::{FrameSource, IoError, read_camera, write_camera};

/// File and folder names inside a run directory.
pub mod paths {
    /// The camera file.
    pub const CAMERA: &str = "camera.yaml";
    /// The frame index.
    pub const FRAMES: &str = "frames.csv";
    /// Colour images.
    pub const RGB_DIR: &str = "rgb";
    /// Depth images.
    pub const DEPTH_DIR: &str = "depth";
    /// Ground truth (synthetic or annotated runs only).
    pub const GT_DIR: &str = "gt";
    /// Right images of a stereo run, named like the colour images.
    pub const RIGHT_DIR: &str = "right";
    /// Exact left-image disparity of a simulated stereo run, under `gt/`: 16-bit PNG, disparity x 16
    /// (OpenCV's fixed point), 0 = none.
    pub const GT_DISPARITY_DIR: &str = "disparity";
    /// Header of `frames.csv`.
    pub const FRAMES_HEADER: &str = "frame,timestamp_s,rgb,depth,odom_x_m,odom_y_m,odom_yaw_rad";
}

/// Columns of `frames.csv`.
const FRAMES_COLUMNS: usize = 7;

/// The largest odometry position a run may hold, metres: 100 km, far beyond any greenhouse (a 1e30 is a
/// corrupt file, not a long row).
const MAX_ODOMETRY_M: f64 = 1e5;

/// The largest odometry yaw, radians: a thousand turns; wheel odometry may accumulate turns, but not more.
const MAX_YAW_RAD: f64 = 2e3 * std::f64::consts::PI;

/// Checks that an image path of `frames.csv` stays inside the run: relative, without `..`, so that a run
/// cannot make truss read files elsewhere on the machine.
fn inside_run(row: &crate::csv::Row<'_>, column: &str, rel: &str) -> Result<(), IoError> {
    use std::path::Component;
    let confined = Path::new(rel)
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
    if confined {
        Ok(())
    } else {
        Err(row.error(format!(
            "{column} path {rel:?} leaves the run directory (paths are relative to the run, without ..)"
        )))
    }
}

/// One row of `frames.csv`: a frame's index, time, image paths (relative to the run) and odometry.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    /// Frame index.
    pub frame: FrameIndex,
    /// Capture time, seconds from the start of the run.
    pub timestamp_s: f64,
    /// Colour image path relative to the run directory.
    pub rgb: String,
    /// Depth image path relative to the run directory, if the frame has depth.
    pub depth: Option<String>,
    /// Odometry at capture time, if the run has it.
    pub odometry: Option<Odometry>,
}

/// Streams the frames of a run directory, one at a time, checking each against the camera file.
pub struct RunReader {
    dir: PathBuf,
    camera: Camera,
    lines: CsvLines,
    frames_path: PathBuf,
    previous: Option<(FrameIndex, f64)>,
}

impl RunReader {
    /// Opens a run directory: reads `camera.yaml` and the header of `frames.csv`.
    ///
    /// # Errors
    /// A missing or invalid `camera.yaml` or `frames.csv`, or a `frames.csv` with the wrong header.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, IoError> {
        let dir = dir.as_ref().to_owned();
        if dir.is_file() {
            return Err(IoError::NotAFolder {
                path: dir,
                expected: "a run directory (a folder holding camera.yaml and frames.csv)",
            });
        }
        if !dir.is_dir() {
            return Err(IoError::MissingFile {
                path: dir,
                referenced_by: "the command line".to_owned(),
            });
        }
        let camera = read_camera(&dir.join(paths::CAMERA))?;
        let frames_path = dir.join(paths::FRAMES);
        let lines = CsvLines::open(&frames_path, Some(paths::FRAMES_HEADER), "run directory")?;
        Ok(Self {
            dir,
            camera,
            lines,
            frames_path,
            previous: None,
        })
    }

    /// The run directory.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The next row of `frames.csv` without loading its images, checked for monotonic indices and times.
    ///
    /// # Errors
    /// A malformed row or one whose frame index or timestamp does not increase.
    pub fn next_record(&mut self) -> Result<Option<FrameRecord>, IoError> {
        let Some(row) = self.lines.next_row(FRAMES_COLUMNS)? else {
            return Ok(None);
        };
        let frame: FrameIndex = row.parse(0, "frame")?;
        let timestamp_s = row.parse_f64(1, "timestamp_s")?;
        let rgb = row.fields[2].to_owned();
        if rgb.is_empty() {
            return Err(row.error("rgb path is empty".to_owned()));
        }
        inside_run(&row, "rgb", &rgb)?;
        let depth = Some(row.fields[3].to_owned()).filter(|d| !d.is_empty());
        if let Some(d) = &depth {
            inside_run(&row, "depth", d)?;
        }
        let odometry = if row.fields[4..7].iter().all(|f| f.is_empty()) {
            None
        } else {
            let odom = Odometry {
                x_m: row.parse_f64(4, "odom_x_m")?,
                y_m: row.parse_f64(5, "odom_y_m")?,
                yaw_rad: row.parse_f64(6, "odom_yaw_rad")?,
            };
            for (name, v, limit) in [
                ("odom_x_m", odom.x_m, MAX_ODOMETRY_M),
                ("odom_y_m", odom.y_m, MAX_ODOMETRY_M),
                ("odom_yaw_rad", odom.yaw_rad, MAX_YAW_RAD),
            ] {
                if !v.is_finite() || v.abs() > limit {
                    return Err(row.error(format!(
                        "{name} {v:e} is not a plausible odometry value (|{name}| <= {limit:e})"
                    )));
                }
            }
            Some(odom)
        };
        if let Some((prev_frame, prev_t)) = self.previous {
            if frame <= prev_frame {
                return Err(IoError::NotMonotonic {
                    path: self.frames_path.clone(),
                    line: row.line,
                    what: "frame",
                    previous: prev_frame as f64,
                    found: frame as f64,
                });
            }
            if timestamp_s <= prev_t {
                return Err(IoError::NotMonotonic {
                    path: self.frames_path.clone(),
                    line: row.line,
                    what: "timestamp_s",
                    previous: prev_t,
                    found: timestamp_s,
                });
            }
        }
        self.previous = Some((frame, timestamp_s));
        Ok(Some(FrameRecord {
            frame,
            timestamp_s,
            rgb,
            depth,
            odometry,
        }))
    }

    /// Loads the images of one record.
    ///
    /// # Errors
    /// Missing or undecodable images, images of the wrong size, depth that is not 16-bit.
    pub fn load(&self, record: &FrameRecord) -> Result<Frame, IoError> {
        let referenced_by = format!("{} frame {}", self.frames_path.display(), record.frame);
        let k = &self.camera.intrinsics;
        let rgb_path = self.dir.join(&record.rgb);
        let rgb = read_rgb(&rgb_path, &referenced_by)?;
        check_size(&rgb_path, (rgb.width(), rgb.height()), (k.width, k.height))?;
        let depth = match &record.depth {
            Some(rel) => {
                let path = self.dir.join(rel);
                let depth = read_depth(&path, &referenced_by, self.camera.depth_scale_m)?;
                check_size(&path, (depth.width(), depth.height()), (k.width, k.height))?;
                Some(depth)
            }
            None => None,
        };
        Ok(Frame {
            index: record.frame,
            timestamp_s: record.timestamp_s,
            rgb,
            depth,
            odometry: record.odometry,
        })
    }
}

impl FrameSource for RunReader {
    fn camera(&self) -> &Camera {
        &self.camera
    }

    fn next_frame(&mut self) -> Option<Result<Frame, IoError>> {
        match self.next_record() {
            Ok(Some(record)) => Some(self.load(&record)),
            Ok(None) => None,
            Err(e) => Some(Err(e)),
        }
    }
}

impl Iterator for RunReader {
    type Item = Result<Frame, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame()
    }
}

fn check_size(path: &Path, found: (u32, u32), expected: (u32, u32)) -> Result<(), IoError> {
    if found == expected {
        return Ok(());
    }
    Err(IoError::ImageSize {
        path: path.to_owned(),
        width: expected.0,
        height: expected.1,
        found_width: found.0,
        found_height: found.1,
    })
}

pub(crate) fn decode(path: &Path, referenced_by: &str) -> Result<DynamicImage, IoError> {
    if !path.is_file() {
        return Err(IoError::MissingFile {
            path: path.to_owned(),
            referenced_by: referenced_by.to_owned(),
        });
    }
    let image_err = |e: &dyn std::fmt::Display| IoError::Image {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let bytes = std::fs::read(path).map_err(|e| IoError::os(path, e))?;
    if let Some(why) = truncation(&bytes) {
        return Err(IoError::Image {
            path: path.to_owned(),
            message: why.to_owned(),
        });
    }
    ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| IoError::os(path, e))?
        .decode()
        .map_err(|e| image_err(&e))
}

/// Why an encoded image is cut short, when it is: decoders fill a truncated JPEG's missing rows with grey
/// and say nothing, so the end markers are checked first. A JPEG must hold an end-of-image marker (FF D9)
/// after its last start-of-scan (FF DA: inside entropy-coded data 0xFF is always followed by 0x00 or a
/// restart marker, so neither pair occurs there); a PNG must hold its IEND chunk.
pub(crate) fn truncation(bytes: &[u8]) -> Option<&'static str> {
    const JPEG: &[u8] = &[0xFF, 0xD8];
    const PNG: &[u8] = b"\x89PNG";
    let last = |pair: [u8; 2]| bytes.windows(2).rposition(|w| w == pair);
    if bytes.starts_with(JPEG) {
        let Some(sos) = last([0xFF, 0xDA]) else {
            return Some("truncated JPEG: no image data (no start-of-scan marker)");
        };
        return match last([0xFF, 0xD9]) {
            Some(eoi) if eoi > sos => None,
            _ => Some("truncated JPEG: the image data ends without an end-of-image marker"),
        };
    }
    if bytes.starts_with(PNG) && !bytes.windows(4).any(|w| w == b"IEND") {
        return Some("truncated PNG: no IEND chunk");
    }
    None
}

/// Reads an 8-bit colour image (PNG or JPEG; grey and RGBA images are converted to RGB).
///
/// # Errors
/// A missing or undecodable file, or a 16-bit image.
pub(crate) fn read_rgb(path: &Path, referenced_by: &str) -> Result<RgbImage, IoError> {
    let img = decode(path, referenced_by)?;
    let rgb = match img {
        DynamicImage::ImageRgb8(rgb) => rgb,
        DynamicImage::ImageLuma8(_) | DynamicImage::ImageLumaA8(_) | DynamicImage::ImageRgba8(_) => {
            img.to_rgb8()
        }
        other => {
            return Err(IoError::Image {
                path: path.to_owned(),
                message: format!("colour images must be 8-bit, found {:?}", other.color()),
            });
        }
    };
    let (w, h) = rgb.dimensions();
    RgbImage::new(w, h, rgb.into_raw()).map_err(|e| IoError::Image {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Reads an 8-bit colour image file (PNG or JPEG; grey and RGBA images are converted to RGB).
///
/// # Errors
/// A missing or undecodable file, or a 16-bit image.
pub fn read_rgb_image(path: &Path) -> Result<RgbImage, IoError> {
    read_rgb(path, "the caller")
}

/// Reads a 16-bit single-channel depth image.
///
/// # Errors
/// A missing or undecodable file, or any format but 16-bit grey.
pub(crate) fn read_depth(path: &Path, referenced_by: &str, scale_m: f64) -> Result<DepthImage, IoError> {
    let img = decode(path, referenced_by)?;
    let DynamicImage::ImageLuma16(depth) = img else {
        let found = match img.color() {
            image::ColorType::L8 => "8-bit grey".to_owned(),
            other => format!("{other:?}"),
        };
        return Err(IoError::DepthFormat {
            path: path.to_owned(),
            found,
        });
    };
    let (w, h) = depth.dimensions();
    DepthImage::new(w, h, depth.into_raw(), scale_m).map_err(|e| IoError::Image {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Reads a 16-bit depth PNG given on the command line (an image + depth pair, not a run's frame), with
/// `scale_m` metres per unit (RealSense: 0.001).
///
/// # Errors
/// A missing or undecodable file, or any format but 16-bit grey.
pub fn read_depth_png(path: &Path, scale_m: f64) -> Result<DepthImage, IoError> {
    read_depth(path, "the command line", scale_m)
}

/// Encodes PNGs with fast settings: the renderer writes a 1280x720 RGB-D pair per frame and fast deflate
/// keeps encoding well under the rendering time, at files about 1.5x larger than the best compression.
fn png_encoder<W: std::io::Write>(w: W) -> image::codecs::png::PngEncoder<W> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    PngEncoder::new_with_quality(w, CompressionType::Fast, FilterType::Adaptive)
}

/// Encodes raw pixel bytes as a PNG file.
fn write_png(
    path: &Path,
    bytes: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
) -> Result<(), IoError> {
    let mut file = create(path)?;
    png_encoder(&mut file)
        .write_image(bytes, width, height, color)
        .map_err(|e| IoError::Image {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
    file.commit()
}

/// Writes an 8-bit RGB PNG.
///
/// # Errors
/// The file cannot be created or written.
pub fn write_rgb_png(path: &Path, rgb: &RgbImage) -> Result<(), IoError> {
    write_png(
        path,
        rgb.as_bytes(),
        rgb.width(),
        rgb.height(),
        image::ExtendedColorType::Rgb8,
    )
}

/// Writes a 16-bit grey PNG.
///
/// # Errors
/// The file cannot be created or written.
pub fn write_depth_png(path: &Path, depth: &DepthImage) -> Result<(), IoError> {
    let bytes: Vec<u8> = depth.as_raw().iter().flat_map(|d| d.to_ne_bytes()).collect();
    write_png(
        path,
        &bytes,
        depth.width(),
        depth.height(),
        image::ExtendedColorType::L16,
    )
}

/// Writes a run directory frame by frame.
///
/// [`RunWriter::write_images`] takes `&self`, so frames can be encoded in parallel; rows are then added in
/// order with [`RunWriter::push`], which refuses non-increasing indices or timestamps.
pub struct RunWriter {
    dir: PathBuf,
    camera: Camera,
    frames: AtomicFile,
    frames_path: PathBuf,
    previous: Option<(FrameIndex, f64)>,
    rows: usize,
}

impl RunWriter {
    /// Creates (or reuses) `dir`, writes `camera.yaml` and the header of `frames.csv`.
    ///
    /// # Errors
    /// The directory or files cannot be created.
    pub fn create(dir: impl AsRef<Path>, camera: &Camera) -> Result<Self, IoError> {
        let dir = dir.as_ref().to_owned();
        for sub in [paths::RGB_DIR, paths::DEPTH_DIR] {
            let p = dir.join(sub);
            std::fs::create_dir_all(&p).map_err(|e| IoError::os(&p, e))?;
        }
        write_camera(&dir.join(paths::CAMERA), camera)?;
        let frames_path = dir.join(paths::FRAMES);
        let mut frames = create(&frames_path)?;
        writeln!(frames, "{}", paths::FRAMES_HEADER).map_err(|e| IoError::os(&frames_path, e))?;
        Ok(Self {
            dir,
            camera: *camera,
            frames,
            frames_path,
            previous: None,
            rows: 0,
        })
    }

    /// The run directory.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Encodes a frame's images into `rgb/NNNNNN.png` and `depth/NNNNNN.png` and returns its row, without
    /// adding the row (see [`RunWriter::push`]).
    ///
    /// # Errors
    /// Images whose size is not the camera's, or files that cannot be written.
    pub fn write_images(&self, frame: &Frame) -> Result<FrameRecord, IoError> {
        let k = &self.camera.intrinsics;
        let rgb = format!("{}/{:06}.png", paths::RGB_DIR, frame.index);
        let rgb_path = self.dir.join(&rgb);
        check_size(
            &rgb_path,
            (frame.rgb.width(), frame.rgb.height()),
            (k.width, k.height),
        )?;
        write_rgb_png(&rgb_path, &frame.rgb)?;
        let depth = match &frame.depth {
            Some(d) => {
                let rel = format!("{}/{:06}.png", paths::DEPTH_DIR, frame.index);
                let path = self.dir.join(&rel);
                check_size(&path, (d.width(), d.height()), (k.width, k.height))?;
                write_depth_png(&path, d)?;
                Some(rel)
            }
            None => None,
        };
        Ok(FrameRecord {
            frame: frame.index,
            timestamp_s: frame.timestamp_s,
            rgb,
            depth,
            odometry: frame.odometry,
        })
    }

    /// Appends a row to `frames.csv`.
    ///
    /// # Errors
    /// [`IoError::NotMonotonic`] when the frame index or timestamp does not increase, or a write error.
    pub fn push(&mut self, record: &FrameRecord) -> Result<(), IoError> {
        let line = self.rows + 2;
        if let Some((prev_frame, prev_t)) = self.previous
            && (record.frame <= prev_frame || record.timestamp_s <= prev_t)
        {
            let (what, previous, found) = if record.frame <= prev_frame {
                ("frame", prev_frame as f64, record.frame as f64)
            } else {
                ("timestamp_s", prev_t, record.timestamp_s)
            };
            return Err(IoError::NotMonotonic {
                path: self.frames_path.clone(),
                line,
                what,
                previous,
                found,
            });
        }
        let odom = record.odometry.map_or_else(
            || ",,".to_owned(),
            |o| format!("{:.6},{:.6},{:.6}", o.x_m, o.y_m, o.yaw_rad),
        );
        writeln!(
            self.frames,
            "{},{:.6},{},{},{odom}",
            record.frame,
            record.timestamp_s,
            record.rgb,
            record.depth.as_deref().unwrap_or("")
        )
        .map_err(|e| IoError::os(&self.frames_path, e))?;
        self.previous = Some((record.frame, record.timestamp_s));
        self.rows += 1;
        Ok(())
    }

    /// Writes a frame's images and its row.
    ///
    /// # Errors
    /// As [`RunWriter::write_images`] and [`RunWriter::push`].
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), IoError> {
        let record = self.write_images(frame)?;
        self.push(&record)
    }

    /// Completes `frames.csv`: until this call it exists only under a temporary name, so a run whose
    /// writer was interrupted has no frame index and is refused by [`RunReader::open`]. Call it after every
    /// other file of the run is written.
    ///
    /// # Errors
    /// The final write or the rename fails.
    pub fn finish(self) -> Result<(), IoError> {
        self.frames.commit()
    }
}
