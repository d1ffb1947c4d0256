//! Camera models and robot odometry.

/// Smallest depth, in metres, that still counts as in front of the camera; anything nearer is degenerate.
const MIN_PROJECTABLE_DEPTH_M: f64 = 1e-9;

/// Pinhole intrinsics of one camera, in pixels, with the image size they belong to.
///
/// Conventions (docs/design.md §4): camera frame x right, y down, z forward, metres; pixel `(0, 0)` is the centre
/// of the top-left pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// Intrinsics from image size, focal lengths and principal point.
    #[must_use]
    pub fn new(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
        }
    }

    /// Intrinsics with the principal point at the image centre.
    #[must_use]
    pub fn centered(width: u32, height: u32, fx: f64, fy: f64) -> Self {
        let cx = (f64::from(width) - 1.0) / 2.0;
        let cy = (f64::from(height) - 1.0) / 2.0;
        Self::new(width, height, fx, fy, cx, cy)
    }

    /// The pixel `(u, v)` a camera-frame point projects to, or `None` for points not in front of the camera.
    #[must_use]
    pub fn project(&self, point: [f64; 3]) -> Option<(f64, f64)> {
        let [x, y, z] = point;
        (z > MIN_PROJECTABLE_DEPTH_M).then(|| (self.fx * x / z + self.cx, self.fy * y / z + self.cy))
    }

    /// The camera-frame point at pixel `(u, v)` whose depth (z) is `depth_m` — seed 000 eq. 2.
    #[must_use]
    pub fn deproject(&self, u: f64, v: f64, depth_m: f64) -> [f64; 3] {
        [
            depth_m * (u - self.cx) / self.fx,
            depth_m * (v - self.cy) / self.fy,
            depth_m,
        ]
    }

    /// The ray through pixel `(u, v)`, scaled so its z component is 1.
    #[must_use]
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        self.deproject(u, v, 1.0)
    }
}

/// Radial–tangential lens distortion in OpenCV's order `[k1, k2, p1, p2, k3]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// The five coefficients `[k1, k2, p1, p2, k3]`.
    pub coefficients: [f64; 5],
}

impl Distortion {
    /// Whether every coefficient is zero (an ideal pinhole).
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.coefficients.iter().all(|&c| c == 0.0)
    }
}

/// The second camera of a stereo pair, relative to the first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stereo {
    /// Baseline length in metres.
    pub baseline_m: f64,
    /// Intrinsics of the right camera.
    pub right: Intrinsics,
    /// Distortion of the right camera.
    pub right_distortion: Distortion,
    /// Rotation from the left camera frame to the right camera frame, row-major.
    pub rotation: [[f64; 3]; 3],
    /// Translation from the left camera frame to the right camera frame, metres.
    pub translation_m: [f64; 3],
}

/// Everything a pipeline needs to know about the camera of a run (`camera.yaml`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Intrinsics of the colour camera (depth is aligned to it).
    pub intrinsics: Intrinsics,
    /// Lens distortion of the colour camera.
    pub distortion: Distortion,
    /// Metres per unit of the 16-bit depth images (RealSense: 0.001).
    pub depth_scale_m: f64,
    /// The stereo partner, for stereo runs.
    pub stereo: Option<Stereo>,
}

impl Camera {
    /// RealSense convention: depth in millimetres.
    pub const DEFAULT_DEPTH_SCALE_M: f64 = 0.001;

    /// A distortion-free camera with millimetre depth.
    #[must_use]
    pub fn pinhole(intrinsics: Intrinsics) -> Self {
        Self {
            intrinsics,
            distortion: Distortion::default(),
            depth_scale_m: Self::DEFAULT_DEPTH_SCALE_M,
            stereo: None,
        }
    }
}

/// The robot's pose as its odometry reports it, in the track frame (x along travel, metres from the start
/// of the run; y to the side; yaw about the vertical axis).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// Distance travelled along the track, metres.
    pub x_m: f64,
    /// Sideways offset, metres.
    pub y_m: f64,
    /// Heading, radians.
    pub yaw_rad: f64,
}

impl Odometry {
    /// Displacement along the track from `earlier` to `self` (the `s` of seed 000 eq. 3).
    #[must_use]
    pub fn along_track_since(&self, earlier: &Self) -> f64 {
        self.x_m - earlier.x_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Intrinsics {
        Intrinsics::centered(1280, 720, 823.88, 823.88)
    }

    #[test]
    fn project_inverts_deproject() {
        let c = cam();
        for &(u, v, d) in &[
            (0.0, 0.0, 0.3),
            (639.5, 359.5, 0.45),
            (1279.0, 719.0, 1.3),
            (100.25, 600.75, 4.0),
        ] {
            let p = c.deproject(u, v, d);
            assert!((p[2] - d).abs() < 1e-12);
            let (pu, pv) = c.project(p).unwrap_or((f64::NAN, f64::NAN));
            assert!(
                (pu - u).abs() < 1e-9 && (pv - v).abs() < 1e-9,
                "({u},{v}) -> ({pu},{pv})"
            );
        }
    }

    #[test]
    fn deproject_inverts_project() {
        let c = cam();
        for p in [[0.1, -0.05, 0.45], [-0.3, 0.2, 0.9], [0.0, 0.0, 2.0]] {
            let (u, v) = c.project(p).unwrap_or((f64::NAN, f64::NAN));
            let q = c.deproject(u, v, p[2]);
            for i in 0..3 {
                assert!((p[i] - q[i]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn points_behind_the_camera_do_not_project() {
        assert_eq!(cam().project([0.1, 0.1, 0.0]), None);
        assert_eq!(cam().project([0.1, 0.1, -1.0]), None);
    }

    #[test]
    fn centre_is_principal_point() {
        let c = cam();
        assert_eq!((c.cx, c.cy), (639.5, 359.5));
        assert_eq!(c.project([0.0, 0.0, 1.0]), Some((639.5, 359.5)));
    }

    #[test]
    fn odometry_displacement() {
        let a = Odometry {
            x_m: 1.0,
            ..Odometry::default()
        };
        let b = Odometry {
            x_m: 1.02,
            ..Odometry::default()
        };
        assert!((b.along_track_since(&a) - 0.02).abs() < 1e-12);
    }
}
