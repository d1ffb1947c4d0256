//! Camera files of other tools, so existing calibrations plug in: ROS `camera_info` YAML
//! (camera_calibration_parsers) and OpenCV `FileStorage` YAML (`calibrateCamera` / `stereo_calib` samples);
//! and every format by name ([`CameraFormat`]): read with the format recognised, written in the one asked for.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use truss_core::{Camera, Distortion, Intrinsics, Stereo};
use yaml_rust2::Yaml;

use crate::IoError;

/// A ROS `sensor_msgs/CameraInfo` as its YAML file holds it (plumb_bob model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraInfo {
    /// Image size and camera matrix K.
    pub intrinsics: Intrinsics,
    /// `D` = `[k1, k2, p1, p2, k3]`.
    pub distortion: Distortion,
    /// `R`: rotation into the rectified frame (identity for a mono camera).
    pub rectification: [[f64; 3]; 3],
    /// `P`: rectified projection; for the right camera of a pair `P[0][3] = −fx·baseline`.
    pub projection: [[f64; 4]; 3],
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

impl CameraInfo {
    /// A mono camera: R = I, P = [K | 0].
    #[must_use]
    pub fn mono(intrinsics: Intrinsics, distortion: Distortion) -> Self {
        let k = intrinsics;
        Self {
            intrinsics,
            distortion,
            rectification: IDENTITY,
            projection: [
                [k.fx, 0.0, k.cx, 0.0],
                [0.0, k.fy, k.cy, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
        }
    }
}

fn load(path: &Path) -> Result<Yaml, IoError> {
    let text = crate::yaml_file::read_text(path, "camera file")?;
    // OpenCV writes a YAML 1.0 directive (`%YAML:1.0`) that YAML 1.2 parsers reject: drop it.
    let body: String = text
        .lines()
        .filter(|l| !l.starts_with("%YAML"))
        .collect::<Vec<_>>()
        .join("\n");
    let docs = crate::yaml_file::load(&body, path)?;
    docs.into_iter().next().ok_or_else(|| IoError::Camera {
        path: path.to_owned(),
        message: "empty file".to_owned(),
    })
}

fn number(v: &Yaml) -> Option<f64> {
    match v {
        Yaml::Integer(i) => Some(*i as f64),
        Yaml::Real(s) => s.parse().ok().filter(|x: &f64| x.is_finite()),
        _ => None,
    }
}

/// A `{rows, cols, data}` matrix (ROS and OpenCV alike) with exactly `n` values.
fn matrix(doc: &Yaml, key: &str, n: usize, path: &Path) -> Result<Option<Vec<f64>>, IoError> {
    let m = &doc[key];
    if matches!(m, Yaml::BadValue | Yaml::Null) {
        return Ok(None);
    }
    let err = |message: String| IoError::Camera {
        path: path.to_owned(),
        message,
    };
    let Yaml::Array(items) = &m["data"] else {
        return Err(err(format!("{key} has no data list")));
    };
    let values: Option<Vec<f64>> = items.iter().map(number).collect();
    match values {
        Some(v) if v.len() == n => Ok(Some(v)),
        Some(v) if key.starts_with('D') || key.starts_with("dist") => {
            // Fewer coefficients (4: no k3; OpenCV may also write 8 or 14): keep the first five, zero-filled.
            let mut d = v;
            d.resize(n.max(d.len()), 0.0);
            d.truncate(n);
            Ok(Some(d))
        }
        _ => Err(err(format!(
            "{key} must hold {n} finite numbers, found {}",
            crate::yaml_file::show(&m["data"])
        ))),
    }
}

fn size(doc: &Yaml, key: &str, path: &Path) -> Result<Option<u32>, IoError> {
    match &doc[key] {
        Yaml::BadValue | Yaml::Null => Ok(None),
        Yaml::Integer(i) if *i > 0 => u32::try_from(*i).map(Some).map_err(|_| IoError::Camera {
            path: path.to_owned(),
            message: format!("{key} = {i} is too large"),
        }),
        v => Err(IoError::Camera {
            path: path.to_owned(),
            message: format!(
                "{key} must be a positive whole number, found {}",
                crate::yaml_file::show(v)
            ),
        }),
    }
}

fn intrinsics_from(k: &[f64], width: u32, height: u32, path: &Path) -> Result<Intrinsics, IoError> {
    if !(k[0] > 0.0 && k[4] > 0.0) {
        return Err(IoError::Camera {
            path: path.to_owned(),
            message: format!("focal lengths must be positive, found fx {} fy {}", k[0], k[4]),
        });
    }
    Ok(Intrinsics::new(width, height, k[0], k[4], k[2], k[5]))
}

fn distortion_from(d: Option<Vec<f64>>) -> Distortion {
    d.map_or_else(Distortion::default, |d| Distortion {
        coefficients: [d[0], d[1], d[2], d[3], d[4]],
    })
}

fn rows3(v: &[f64]) -> [[f64; 3]; 3] {
    [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]
}

/// Reads a ROS `camera_info` YAML file.
///
/// # Errors
/// [`IoError::MissingFile`], or [`IoError::Camera`] for invalid YAML, a missing `image_width`,
/// `image_height` or `camera_matrix`, matrices of the wrong size, or a distortion model other than
/// `plumb_bob` / `rational_polynomial`.
pub fn read_camera_info(path: &Path) -> Result<CameraInfo, IoError> {
    let doc = load(path)?;
    let missing = |key: &str| IoError::Camera {
        path: path.to_owned(),
        message: format!("missing field {key}"),
    };
    if let Some(model) = doc["distortion_model"].as_str()
        && !matches!(model, "plumb_bob" | "rational_polynomial")
    {
        return Err(IoError::Camera {
            path: path.to_owned(),
            message: format!("distortion_model {model:?} is not supported (plumb_bob, rational_polynomial)"),
        });
    }
    let width = size(&doc, "image_width", path)?.ok_or_else(|| missing("image_width"))?;
    let height = size(&doc, "image_height", path)?.ok_or_else(|| missing("image_height"))?;
    let k = matrix(&doc, "camera_matrix", 9, path)?.ok_or_else(|| missing("camera_matrix"))?;
    let intrinsics = intrinsics_from(&k, width, height, path)?;
    let distortion = distortion_from(matrix(&doc, "distortion_coefficients", 5, path)?);
    let mut info = CameraInfo::mono(intrinsics, distortion);
    if let Some(r) = matrix(&doc, "rectification_matrix", 9, path)? {
        info.rectification = rows3(&r);
    }
    if let Some(p) = matrix(&doc, "projection_matrix", 12, path)? {
        info.projection = [
            [p[0], p[1], p[2], p[3]],
            [p[4], p[5], p[6], p[7]],
            [p[8], p[9], p[10], p[11]],
        ];
    }
    Ok(info)
}

fn list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// Writes a ROS `camera_info` YAML file (as camera_calibration_parsers writes it).
///
/// # Errors
/// [`IoError::Os`] when the file cannot be written.
pub fn write_camera_info(path: &Path, camera_name: &str, info: &CameraInfo) -> Result<(), IoError> {
    let k = info.intrinsics;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "image_width: {}\nimage_height: {}\ncamera_name: {camera_name}",
        k.width, k.height
    );
    let mut block = |name: &str, rows: usize, cols: usize, data: &[f64]| {
        let _ = writeln!(
            s,
            "{name}:\n  rows: {rows}\n  cols: {cols}\n  data: {}",
            list(data)
        );
    };
    block(
        "camera_matrix",
        3,
        3,
        &[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
    );
    let mut tail = String::from("distortion_model: plumb_bob\n");
    let _ = writeln!(
        tail,
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: {}",
        list(&info.distortion.coefficients)
    );
    let _ = writeln!(
        tail,
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: {}",
        list(&info.rectification.concat())
    );
    let _ = writeln!(
        tail,
        "projection_matrix:\n  rows: 3\n  cols: 4\n  data: {}",
        list(&info.projection.concat())
    );
    s.push_str(&tail);
    crate::write_atomic(path, s.as_bytes())
}

/// Reads an OpenCV `FileStorage` YAML camera: `camera_matrix` + `distortion_coefficients` (+ `image_width`,
/// `image_height`) as `calibrateCamera` samples write them, or `M1`, `D1` (and `M2`, `D2`, `R`, `T` for a
/// stereo pair) as `stereo_calib` writes them. `size` gives the image size where the file has none.
///
/// # Errors
/// [`IoError::MissingFile`], or [`IoError::Camera`] for invalid YAML, no camera matrix, no image size
/// (neither in the file nor given), or matrices of the wrong size.
pub fn read_opencv_camera(path: &Path, size_hint: Option<(u32, u32)>) -> Result<Camera, IoError> {
    let doc = load(path)?;
    let err = |message: String| IoError::Camera {
        path: path.to_owned(),
        message,
    };
    let width = size(&doc, "image_width", path)?.or(size_hint.map(|s| s.0));
    let height = size(&doc, "image_height", path)?.or(size_hint.map(|s| s.1));
    let (Some(width), Some(height)) = (width, height) else {
        return Err(err(
            "no image_width / image_height: give the image size".to_owned()
        ));
    };
    let (k, d) = match matrix(&doc, "camera_matrix", 9, path)? {
        Some(k) => (k, matrix(&doc, "distortion_coefficients", 5, path)?),
        None => (
            matrix(&doc, "M1", 9, path)?.ok_or_else(|| err("no camera_matrix or M1".to_owned()))?,
            matrix(&doc, "D1", 5, path)?,
        ),
    };
    let mut camera = Camera::pinhole(intrinsics_from(&k, width, height, path)?);
    camera.distortion = distortion_from(d);
    if let (Some(m2), Some(r), Some(t)) = (
        matrix(&doc, "M2", 9, path)?,
        matrix(&doc, "R", 9, path)?,
        matrix(&doc, "T", 3, path)?,
    ) {
        camera.stereo = Some(Stereo {
            baseline_m: (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt(),
            right: intrinsics_from(&m2, width, height, path)?,
            right_distortion: distortion_from(matrix(&doc, "D2", 5, path)?),
            rotation: rows3(&r),
            translation_m: [t[0], t[1], t[2]],
        });
    }
    Ok(camera)
}

/// Writes an OpenCV `FileStorage` YAML camera (`cv::FileStorage` reads it back): `image_width`,
/// `image_height`, `camera_matrix`, `distortion_coefficients`, and for a stereo camera also `M1`, `D1`,
/// `M2`, `D2`, `R`, `T` as `stereo_calib` names them.
///
/// # Errors
/// [`IoError::Os`] when the file cannot be written.
pub fn write_opencv_camera(path: &Path, camera: &Camera) -> Result<(), IoError> {
    let mut s = String::from("%YAML:1.0\n---\n");
    let k = camera.intrinsics;
    let _ = writeln!(s, "image_width: {}\nimage_height: {}", k.width, k.height);
    let mut mat = |name: &str, rows: usize, cols: usize, data: &[f64]| {
        let _ = writeln!(
            s,
            "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: {}",
            list(data)
        );
    };
    let kmat = |k: &Intrinsics| [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0];
    mat("camera_matrix", 3, 3, &kmat(&k));
    mat("distortion_coefficients", 5, 1, &camera.distortion.coefficients);
    if let Some(st) = &camera.stereo {
        mat("M1", 3, 3, &kmat(&k));
        mat("D1", 1, 5, &camera.distortion.coefficients);
        mat("M2", 3, 3, &kmat(&st.right));
        mat("D2", 1, 5, &st.right_distortion.coefficients);
        mat("R", 3, 3, &st.rotation.concat());
        mat("T", 3, 1, &st.translation_m);
    }
    crate::write_atomic(path, s.as_bytes())
}

/// The camera file formats truss reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraFormat {
    /// truss's `camera.yaml` (a run's camera, with the stereo block of a pair).
    #[default]
    Truss,
    /// OpenCV `FileStorage` YAML, as `calibrateCamera` / `stereo_calib` write it.
    OpenCv,
    /// ROS `camera_info` YAML; a stereo pair is two files, both rectified as `stereoRectify` does.
    Ros,
}

/// The formats with their names.
const CAMERA_FORMATS: [(CameraFormat, &str); 3] = [
    (CameraFormat::Truss, "truss"),
    (CameraFormat::OpenCv, "opencv"),
    (CameraFormat::Ros, "ros"),
];

impl CameraFormat {
    /// The format's name: `truss`, `opencv` or `ros`.
    #[must_use]
    pub fn name(self) -> &'static str {
        CAMERA_FORMATS
            .iter()
            .find(|(f, _)| *f == self)
            .map_or("truss", |(_, n)| n)
    }

    /// The format of a camera file's text: OpenCV by its `%YAML` header or `!!opencv-matrix` entries, ROS
    /// camera_info by its `camera_matrix` and `projection_matrix` entries, otherwise truss's camera.yaml.
    #[must_use]
    pub fn sniff(text: &str) -> Self {
        if text.starts_with("%YAML") || text.contains("!!opencv-matrix") {
            Self::OpenCv
        } else if text.contains("camera_matrix:") && text.contains("projection_matrix:") {
            Self::Ros
        } else {
            Self::Truss
        }
    }
}

impl FromStr for CameraFormat {
    type Err = IoError;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        CAMERA_FORMATS
            .iter()
            .find(|(_, n)| *n == name)
            .map(|(f, _)| *f)
            .ok_or_else(|| IoError::UnknownFormat {
                what: "camera format",
                name: name.to_owned(),
                expected: "truss, opencv or ros",
            })
    }
}

impl std::fmt::Display for CameraFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Reads a camera file of any [`CameraFormat`], recognised by [`CameraFormat::sniff`]; a ROS camera_info file
/// gives one camera, without a stereo block.
///
/// # Errors
/// [`IoError::Os`] when the file cannot be read, and the errors of the format's reader.
pub fn read_camera_any(path: &Path) -> Result<Camera, IoError> {
    let text = crate::yaml_file::read_text(path, "the command line")?;
    match CameraFormat::sniff(&text) {
        CameraFormat::OpenCv => read_opencv_camera(path, None),
        CameraFormat::Ros => {
            let info = read_camera_info(path)?;
            let mut camera = Camera::pinhole(info.intrinsics);
            camera.distortion = info.distortion;
            Ok(camera)
        }
        CameraFormat::Truss => crate::read_camera(path),
    }
}

/// A stereo pair's rectification as ROS camera_info files carry it: each camera's rotation into the common
/// rectified frame (`R`) and its rectified projection (`P`), OpenCV `stereoRectify`'s R1, P1, R2, P2 (truss
/// computes them with `truss_stereo::rectify_stereo`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairRectification {
    /// The left camera's rotation into the rectified frame.
    pub r1: [[f64; 3]; 3],
    /// The left camera's rectified projection.
    pub p1: [[f64; 4]; 3],
    /// The right camera's rotation into the rectified frame.
    pub r2: [[f64; 3]; 3],
    /// The right camera's rectified projection, `P[0][3] = −fx·baseline`.
    pub p2: [[f64; 4]; 3],
}

/// The right camera's camera_info file beside the left one's: `DIR/left.yaml` -> `DIR/left_right.yaml`.
#[must_use]
pub fn right_info_path(left: &Path) -> PathBuf {
    let stem = left
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let ext = left
        .extension()
        .map_or_else(|| "yaml".to_owned(), |e| e.to_string_lossy().into_owned());
    left.with_file_name(format!("{stem}_right.{ext}"))
}

/// Writes a camera in `format`; returns the files written. ROS camera_info is one file for a mono camera and
/// for a pair two, the left camera's at `path` and the right one's at [`right_info_path`], with the pair's
/// `rectification`, as ROS's stereo calibrator writes them.
///
/// # Errors
/// [`IoError::Os`] when a file cannot be written; [`IoError::Camera`] for a stereo camera in ROS format
/// without its `rectification`.
pub fn write_camera_as(
    path: &Path,
    format: CameraFormat,
    camera: &Camera,
    rectification: Option<&PairRectification>,
) -> Result<Vec<PathBuf>, IoError> {
    match format {
        CameraFormat::Truss => crate::write_camera(path, camera)?,
        CameraFormat::OpenCv => write_opencv_camera(path, camera)?,
        CameraFormat::Ros => {
            let Some(st) = camera.stereo else {
                let info = CameraInfo::mono(camera.intrinsics, camera.distortion);
                write_camera_info(path, "camera", &info)?;
                return Ok(vec![path.to_owned()]);
            };
            let rect = rectification.ok_or_else(|| IoError::Camera {
                path: path.to_owned(),
                message: "a stereo pair's camera_info files need its rectification (R and P of both cameras)"
                    .to_owned(),
            })?;
            let left = CameraInfo {
                intrinsics: camera.intrinsics,
                distortion: camera.distortion,
                rectification: rect.r1,
                projection: rect.p1,
            };
            let right = CameraInfo {
                intrinsics: st.right,
                distortion: st.right_distortion,
                rectification: rect.r2,
                projection: rect.p2,
            };
            let right_path = right_info_path(path);
            write_camera_info(path, "left", &left)?;
            write_camera_info(&right_path, "right", &right)?;
            return Ok(vec![path.to_owned(), right_path]);
        }
    }
    Ok(vec![path.to_owned()])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("truss-io-formats-{}-{name}", std::process::id()))
    }

    fn stereo_camera() -> Camera {
        let mut cam = Camera::pinhole(Intrinsics::new(640, 480, 536.07, 536.01, 342.37, 235.53));
        cam.distortion.coefficients = [-0.265, -0.046, 0.0018, -0.0003, 0.251];
        cam.stereo = Some(Stereo {
            baseline_m: 0.0836,
            right: Intrinsics::new(640, 480, 542.34, 541.60, 328.32, 246.95),
            right_distortion: Distortion {
                coefficients: [-0.28, 0.104, -0.00056, 0.0013, -0.024],
            },
            rotation: [
                [0.99998, 0.0041, 0.0035],
                [-0.0041, 0.99999, -0.0003],
                [-0.0035, 0.0003, 0.99999],
            ],
            translation_m: [-0.0836, 0.00104, 0.00132],
        });
        cam
    }

    #[test]
    fn opencv_round_trip() -> Result<(), IoError> {
        let p = temp("cv.yml");
        let mut cam = stereo_camera();
        write_opencv_camera(&p, &cam)?;
        let back = read_opencv_camera(&p, None)?;
        // The baseline is derived from T on reading.
        if let Some(st) = cam.stereo.as_mut() {
            let t = st.translation_m;
            st.baseline_m = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        }
        assert_eq!(back, cam);
        let _ = std::fs::remove_file(&p);
        Ok(())
    }

    #[test]
    fn camera_info_round_trip() -> Result<(), IoError> {
        let p = temp("info.yaml");
        let cam = stereo_camera();
        let mut info = CameraInfo::mono(cam.intrinsics, cam.distortion);
        info.projection[0][3] = -45.05;
        write_camera_info(&p, "left", &info)?;
        assert_eq!(read_camera_info(&p)?, info);
        let _ = std::fs::remove_file(&p);
        Ok(())
    }

    #[test]
    fn reads_the_opencv_sample_files_when_present() -> Result<(), IoError> {
        let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/data/opencv-chessboard");
        if !dir.is_dir() {
            eprintln!("skipping: {} not found", dir.display());
            return Ok(());
        }
        let cam = read_opencv_camera(&dir.join("left_intrinsics.yml"), None)?;
        assert!((cam.intrinsics.fx - 535.915_733_961_632).abs() < 1e-9);
        assert_eq!((cam.intrinsics.width, cam.intrinsics.height), (640, 480));
        let m1 = read_opencv_camera(&dir.join("intrinsics.yml"), Some((640, 480)))?;
        assert!((m1.intrinsics.cx - 335.686_432_043_948_9).abs() < 1e-9);
        assert!(matches!(
            read_opencv_camera(&dir.join("intrinsics.yml"), None),
            Err(IoError::Camera { .. })
        ));
        Ok(())
    }

    #[test]
    fn formats_by_name_and_by_content() -> Result<(), IoError> {
        for (format, name) in CAMERA_FORMATS {
            assert_eq!(name.parse::<CameraFormat>()?, format);
            assert_eq!(format.to_string(), name);
        }
        assert!(matches!(
            "xml".parse::<CameraFormat>(),
            Err(IoError::UnknownFormat { .. })
        ));
        let cam = stereo_camera();
        let (cv, ros, truss) = (temp("any-cv.yml"), temp("any-ros.yaml"), temp("any-truss.yaml"));
        write_opencv_camera(&cv, &cam)?;
        write_camera_info(&ros, "left", &CameraInfo::mono(cam.intrinsics, cam.distortion))?;
        crate::write_camera(&truss, &cam)?;
        for (p, format) in [
            (&cv, CameraFormat::OpenCv),
            (&ros, CameraFormat::Ros),
            (&truss, CameraFormat::Truss),
        ] {
            let text = std::fs::read_to_string(p).map_err(|e| IoError::os(p, e))?;
            assert_eq!(CameraFormat::sniff(&text), format, "{}", p.display());
        }
        // camera_info holds one camera: no stereo block.
        let mono = read_camera_any(&ros)?;
        assert_eq!((mono.intrinsics, mono.stereo), (cam.intrinsics, None));
        assert!(read_camera_any(&truss)?.stereo.is_some());
        for p in [cv, ros, truss] {
            let _ = std::fs::remove_file(p);
        }
        Ok(())
    }

    #[test]
    fn a_ros_pair_is_two_files_with_the_rectification() -> Result<(), IoError> {
        assert_eq!(
            right_info_path(Path::new("d/left.yaml")),
            PathBuf::from("d/left_right.yaml")
        );
        assert_eq!(right_info_path(Path::new("cam")), PathBuf::from("cam_right.yaml"));
        let cam = stereo_camera();
        let p = temp("pair.yaml");
        assert!(matches!(
            write_camera_as(&p, CameraFormat::Ros, &cam, None),
            Err(IoError::Camera { .. })
        ));
        let mut rect = PairRectification {
            r1: IDENTITY,
            p1: CameraInfo::mono(cam.intrinsics, cam.distortion).projection,
            r2: IDENTITY,
            p2: CameraInfo::mono(cam.intrinsics, cam.distortion).projection,
        };
        rect.p2[0][3] = -45.0;
        let written = write_camera_as(&p, CameraFormat::Ros, &cam, Some(&rect))?;
        assert_eq!(written, vec![p.clone(), right_info_path(&p)]);
        let right = read_camera_info(&written[1])?;
        assert_eq!(
            (right.intrinsics, right.projection),
            (cam.stereo.map_or(cam.intrinsics, |s| s.right), rect.p2)
        );
        for f in written {
            let _ = std::fs::remove_file(f);
        }
        Ok(())
    }
}
