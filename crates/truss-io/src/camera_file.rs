//! `camera.yaml`: the camera of a run (docs/design.md §3).

use std::fmt::Write as _;
use std::path::Path;

use truss_core::{Camera, Distortion, Intrinsics, Stereo};
use yaml_rust2::Yaml;

use crate::IoError;
use crate::yaml_file::show;

/// Reads a truss camera file.
///
/// # Errors
/// [`IoError::MissingFile`] when it is absent, [`IoError::Camera`] for invalid YAML, a missing or
/// non-numeric field, or non-positive sizes and focal lengths.
pub fn read_camera(path: &Path) -> Result<Camera, IoError> {
    let text = crate::yaml_file::read_text(path, "run directory")?;
    let err = |message: String| IoError::Camera {
        path: path.to_owned(),
        message,
    };
    let docs = crate::yaml_file::load(&text, path)?;
    let doc = docs.first().ok_or_else(|| err("empty file".to_owned()))?;
    let fields = Fields { doc, path };
    let intrinsics = fields.intrinsics("")?;
    let distortion = fields.distortion("distortion")?;
    let depth_scale_m = fields
        .opt_number("depth_scale_m")?
        .unwrap_or(Camera::DEFAULT_DEPTH_SCALE_M);
    if depth_scale_m <= 0.0 {
        return Err(err(format!(
            "depth_scale_m must be positive, found {depth_scale_m}"
        )));
    }
    let stereo = match &doc["stereo"] {
        Yaml::BadValue | Yaml::Null => None,
        s => {
            let f = Fields { doc: s, path };
            let rotation = f.numbers("R", 9)?;
            let translation = f.numbers("T", 3)?;
            Some(Stereo {
                baseline_m: f.number("baseline_m")?,
                right: f.intrinsics("right_")?,
                right_distortion: f.distortion("right_distortion")?,
                rotation: [
                    [rotation[0], rotation[1], rotation[2]],
                    [rotation[3], rotation[4], rotation[5]],
                    [rotation[6], rotation[7], rotation[8]],
                ],
                translation_m: [translation[0], translation[1], translation[2]],
            })
        }
    };
    Ok(Camera {
        intrinsics,
        distortion,
        depth_scale_m,
        stereo,
    })
}

/// Writes a truss camera file. Numbers are written in Rust's shortest round-trip form, so reading the
/// file back gives exactly the same camera.
///
/// # Errors
/// [`IoError::Os`] when the file cannot be written.
pub fn write_camera(path: &Path, camera: &Camera) -> Result<(), IoError> {
    let mut s = String::from(
        "# truss camera file (docs/design.md §3); pixel (0, 0) is the centre of the top-left pixel\n",
    );
    write_intrinsics(&mut s, "", &camera.intrinsics);
    let _ = writeln!(s, "distortion: {}", list(&camera.distortion.coefficients));
    let _ = writeln!(s, "depth_scale_m: {:?}", camera.depth_scale_m);
    if let Some(st) = &camera.stereo {
        s.push_str("stereo:\n");
        let _ = writeln!(s, "  baseline_m: {:?}", st.baseline_m);
        write_intrinsics(&mut s, "  right_", &st.right);
        let _ = writeln!(
            s,
            "  right_distortion: {}",
            list(&st.right_distortion.coefficients)
        );
        let _ = writeln!(s, "  R: {}", list(&st.rotation.concat()));
        let _ = writeln!(s, "  T: {}", list(&st.translation_m));
    }
    crate::write_atomic(path, s.as_bytes())
}

fn write_intrinsics(s: &mut String, prefix: &str, k: &Intrinsics) {
    let key = prefix.trim_start();
    let indent = &prefix[..prefix.len() - key.len()];
    let _ = writeln!(s, "{indent}{key}width: {}", k.width);
    let _ = writeln!(s, "{indent}{key}height: {}", k.height);
    for (name, v) in [("fx", k.fx), ("fy", k.fy), ("cx", k.cx), ("cy", k.cy)] {
        let _ = writeln!(s, "{indent}{key}{name}: {v:?}");
    }
}

fn list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// Typed access to the fields of one YAML mapping, with errors naming the file and key.
struct Fields<'a> {
    doc: &'a Yaml,
    path: &'a Path,
}

impl Fields<'_> {
    fn err(&self, message: String) -> IoError {
        IoError::Camera {
            path: self.path.to_owned(),
            message,
        }
    }

    fn opt_number(&self, key: &str) -> Result<Option<f64>, IoError> {
        match &self.doc[key] {
            Yaml::BadValue | Yaml::Null => Ok(None),
            v => as_number(v)
                .map(Some)
                .ok_or_else(|| self.err(format!("{key} must be a finite number, found {}", show(v)))),
        }
    }

    fn number(&self, key: &str) -> Result<f64, IoError> {
        self.opt_number(key)?
            .ok_or_else(|| self.err(format!("missing field {key}")))
    }

    fn numbers(&self, key: &str, n: usize) -> Result<Vec<f64>, IoError> {
        let Yaml::Array(items) = &self.doc[key] else {
            return Err(self.err(format!("{key} must be a list of {n} numbers")));
        };
        let values: Option<Vec<f64>> = items.iter().map(as_number).collect();
        match values {
            Some(v) if v.len() == n => Ok(v),
            _ => Err(self.err(format!(
                "{key} must be a list of {n} finite numbers, found {}",
                show(&self.doc[key])
            ))),
        }
    }

    fn distortion(&self, key: &str) -> Result<Distortion, IoError> {
        if matches!(self.doc[key], Yaml::BadValue | Yaml::Null) {
            return Ok(Distortion::default());
        }
        let v = self.numbers(key, 5)?;
        Ok(Distortion {
            coefficients: [v[0], v[1], v[2], v[3], v[4]],
        })
    }

    fn size(&self, key: &str) -> Result<u32, IoError> {
        let v = self.number(key)?;
        if v >= 1.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0 {
            Ok(v as u32)
        } else {
            Err(self.err(format!(
                "{key} must be a positive whole number of pixels, found {v}"
            )))
        }
    }

    fn intrinsics(&self, prefix: &str) -> Result<Intrinsics, IoError> {
        let key = |k: &str| format!("{prefix}{k}");
        let k = Intrinsics {
            width: self.size(&key("width"))?,
            height: self.size(&key("height"))?,
            fx: self.number(&key("fx"))?,
            fy: self.number(&key("fy"))?,
            cx: self.number(&key("cx"))?,
            cy: self.number(&key("cy"))?,
        };
        if !(k.fx > 0.0 && k.fy > 0.0) {
            return Err(self.err(format!(
                "focal lengths must be positive, found fx {} fy {}",
                k.fx, k.fy
            )));
        }
        Ok(k)
    }
}

fn as_number(v: &Yaml) -> Option<f64> {
    match v {
        Yaml::Integer(i) => Some(*i as f64),
        Yaml::Real(s) => s.parse().ok().filter(|x: &f64| x.is_finite()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("truss-io-camera-{name}-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&d);
        d
    }

    #[test]
    fn round_trip_is_exact() -> Result<(), IoError> {
        let k = Intrinsics::centered(1280, 720, 823.88, 823.88);
        let mut cam = Camera::pinhole(k);
        cam.distortion.coefficients = [0.1, -0.25, 1e-4, -2e-4, 0.0];
        cam.stereo = Some(Stereo {
            baseline_m: 0.06,
            right: Intrinsics::new(1280, 720, 820.1, 821.2, 640.3, 358.9),
            right_distortion: Distortion::default(),
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [-0.06, 0.0, 0.0],
        });
        let path = dir("rt").join("camera.yaml");
        write_camera(&path, &cam)?;
        assert_eq!(read_camera(&path)?, cam);
        Ok(())
    }

    #[test]
    fn bad_files_name_the_problem() {
        let d = dir("bad");
        let path = d.join("camera.yaml");
        std::fs::write(&path, "width: 1280\nheight: 720\nfx: 800\nfy: 800\ncx: 640\n").ok();
        let e = read_camera(&path).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("missing field cy") && e.contains("camera.yaml"), "{e}");
        std::fs::write(
            &path,
            "width: -3\nheight: 720\nfx: 800\nfy: 800\ncx: 640\ncy: 360\n",
        )
        .ok();
        let e = read_camera(&path).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("width must be a positive whole number"), "{e}");
        std::fs::write(&path, "width: [1280\n").ok();
        assert!(
            read_camera(&path)
                .map(|_| ())
                .unwrap_err()
                .to_string()
                .contains("invalid YAML")
        );
        let e = read_camera(&d.join("nope.yaml")).map(|_| ()).unwrap_err();
        assert!(matches!(e, IoError::MissingFile { .. }));
    }
}
