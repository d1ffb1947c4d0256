//! Camera files of other tools, so existing calibrations plug in: ROS `camera_info` YAML
//! (camera_calibration_parsers) and OpenCV `FileStorage` YAML (`calibrateCamera` / `stereo_calib` samples).

use std::fmt::Write as _;
use std::path::Path;

use truss_core::{Camera, Distortion, Intrinsics, Stereo};
use yaml_rust2::{Yaml, YamlLoader};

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
    let text = std::fs::read_to_string(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => IoError::MissingFile {
            path: path.to_owned(),
            referenced_by: "camera file".to_owned(),
        },
        _ => IoError::os(path, e),
    })?;
    // OpenCV writes a YAML 1.0 directive (`%YAML:1.0`) that YAML 1.2 parsers reject: drop it.
    let body: String = text
        .lines()
        .filter(|l| !l.starts_with("%YAML"))
        .collect::<Vec<_>>()
        .join("\n");
    let docs = YamlLoader::load_from_str(&body).map_err(|e| IoError::Camera {
        path: path.to_owned(),
        message: format!("invalid YAML: {e}"),
    })?;
    docs.into_iter().next().ok_or_else(|| IoError::Camera {
        path: path.to_owned(),
        message: "empty file".to_owned(),
    })
}

fn number(v: &Yaml) -> Option<f64> {
    #[allow(clippy::cast_precision_loss)] // sizes and coefficients are far below 2^53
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
        _ => Err(err(format!("{key} must hold {n} numbers, found {items:?}"))),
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
            message: format!("{key} must be a positive whole number, found {v:?}"),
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
    std::fs::write(path, s).map_err(|e| IoError::os(path, e))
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
    std::fs::write(path, s).map_err(|e| IoError::os(path, e))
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
}
