//! Bouguet stereo rectification (as OpenCV's `stereoRectify` with `alpha = -1` and
//! `CALIB_ZERO_DISPARITY`) and bilinear remapping (`initUndistortRectifyMap` + `remap`).

use nalgebra::{Matrix3, Rotation3, Vector3};
use rayon::prelude::*;
use truss_core::{Distortion, Intrinsics};

use crate::{GrayImage, StereoError, distort_normalized, undistort_normalized};

/// The result of [`rectify_stereo`]: per camera a rotation into the common rectified frame and a new
/// projection matrix; `q` reprojects (x, y, disparity, 1) to 3D.
#[derive(Debug, Clone, PartialEq)]
pub struct Rectification {
    /// Rotation of the left camera into the rectified frame (OpenCV's R1).
    pub r1: [[f64; 3]; 3],
    /// Rotation of the right camera into the rectified frame (R2).
    pub r2: [[f64; 3]; 3],
    /// Left rectified projection (P1, 3x4).
    pub p1: [[f64; 4]; 3],
    /// Right rectified projection (P2, 3x4); `p2[0][3] = fx·Tx`.
    pub p2: [[f64; 4]; 3],
    /// Disparity-to-depth matrix (Q, 4x4).
    pub q: [[f64; 4]; 4],
}

impl Rectification {
    /// Rectified intrinsics of the left camera (both share fx, fy and cy).
    #[must_use]
    pub fn left_intrinsics(&self, width: u32, height: u32) -> Intrinsics {
        Intrinsics::new(
            width,
            height,
            self.p1[0][0],
            self.p1[1][1],
            self.p1[0][2],
            self.p1[1][2],
        )
    }

    /// Where a (distorted) pixel of the original left (`right = false`) or right image lands in its rectified
    /// image (OpenCV's `undistortPoints` with R and P); `None` behind the rectified camera.
    #[must_use]
    pub fn rectify_point(
        &self,
        k: &Intrinsics,
        d: &Distortion,
        right: bool,
        pixel: [f64; 2],
    ) -> Option<[f64; 2]> {
        let (r, p) = if right {
            (&self.r2, &self.p2)
        } else {
            (&self.r1, &self.p1)
        };
        let (x, y) = undistort_normalized(d, (pixel[0] - k.cx) / k.fx, (pixel[1] - k.cy) / k.fy);
        let q = from_array(r) * Vector3::new(x, y, 1.0);
        (q.z > f64::EPSILON).then(|| [p[0][0] * q.x / q.z + p[0][2], p[1][1] * q.y / q.z + p[1][2]])
    }

    /// The rectification that a ROS stereo pair's `camera_info` files hold (each camera's R and P, as
    /// `stereoRectify` gives them), with Q rebuilt from the projections.
    ///
    /// # Errors
    /// [`StereoError::Degenerate`] when the projections do not describe a horizontal pair with one focal
    /// length and one principal point (OpenCV's `CALIB_ZERO_DISPARITY`, which ROS's calibrator uses), or
    /// have no baseline.
    pub fn from_projections(
        r1: [[f64; 3]; 3],
        r2: [[f64; 3]; 3],
        p1: [[f64; 4]; 3],
        p2: [[f64; 4]; 3],
    ) -> Result<Self, StereoError> {
        let (f, cx, cy) = (p1[0][0], p1[0][2], p1[1][2]);
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(1.0);
        if !(f > 0.0
            && same(p2[0][0], f)
            && same(p1[1][1], f)
            && same(p2[1][1], f)
            && same(p2[0][2], cx)
            && same(p2[1][2], cy))
        {
            return Err(StereoError::Degenerate {
                reason: format!(
                    "the rectified projections differ (left fx {f} cx {cx} cy {cy}, right fx {} cx {} cy {}): \
                     truss needs one focal length and principal point (stereoRectify with CALIB_ZERO_DISPARITY)",
                    p2[0][0], p2[0][2], p2[1][2]
                ),
            });
        }
        let tx = p2[0][3] / f;
        if tx.abs() <= f64::EPSILON || p2[1][3].abs() > f64::EPSILON {
            return Err(StereoError::Degenerate {
                reason: format!(
                    "the right projection has no horizontal baseline (P[0][3] = {})",
                    p2[0][3]
                ),
            });
        }
        let q = [
            [1.0, 0.0, 0.0, -cx],
            [0.0, 1.0, 0.0, -cy],
            [0.0, 0.0, 0.0, f],
            [0.0, 0.0, -1.0 / tx, 0.0],
        ];
        Ok(Self { r1, r2, p1, p2, q })
    }

    /// Baseline in the calibration's length unit (`-Tx`, positive for a right camera to the right).
    #[must_use]
    pub fn baseline(&self) -> f64 {
        -self.p2[0][3] / self.p2[0][0]
    }
}

fn to_array(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn from_array(a: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::new(
        a[0][0], a[0][1], a[0][2], a[1][0], a[1][1], a[1][2], a[2][0], a[2][1], a[2][2],
    )
}

/// Bouguet's rectification: each camera turns by half the relative rotation, then both turn so the baseline
/// is the new x axis; the new focal length is the mean of the originals' fy; principal points centre the
/// undistorted image corners, with a common cy and, for zero disparity at infinity, a common cx.
///
/// # Errors
/// [`StereoError::Degenerate`] for a zero baseline or a vertical one (only horizontal pairs are supported).
#[allow(clippy::too_many_arguments, clippy::similar_names)]
pub fn rectify_stereo(
    k1: &Intrinsics,
    d1: &Distortion,
    k2: &Intrinsics,
    d2: &Distortion,
    rotation: &[[f64; 3]; 3],
    translation: &[f64; 3],
) -> Result<Rectification, StereoError> {
    // 1. Half rotation for each camera: r_r = rodrigues(-om / 2).
    let om = Rotation3::from_matrix_unchecked(from_array(rotation)).scaled_axis();
    let r_r = Rotation3::from_scaled_axis(om * -0.5);
    let t = r_r * Vector3::from(*translation);
    if t.norm() <= f64::EPSILON || t.x.abs() <= t.y.abs() {
        return Err(StereoError::Degenerate {
            reason: format!("baseline {t:?} is zero or not horizontal"),
        });
    }
    // 2. Global rotation taking the baseline onto ±x.
    let uu = Vector3::new(t.x.signum(), 0.0, 0.0);
    let ww = t.cross(&uu);
    let nw = ww.norm();
    let w_r = if nw > 0.0 {
        Rotation3::from_scaled_axis(ww * ((t.x.abs() / t.norm()).acos() / nw))
    } else {
        Rotation3::identity()
    };
    let r1 = w_r.matrix() * r_r.matrix().transpose();
    let r2 = w_r.matrix() * r_r.matrix();
    let t_new = r2 * Vector3::from(*translation);
    // 3. New focal length and principal points from the undistorted image corners.
    let fc = (k1.fy + k2.fy) / 2.0;
    let (nx, ny) = (f64::from(k1.width), f64::from(k1.height));
    let centre = |k: &Intrinsics, d: &Distortion, r: &Matrix3<f64>| {
        let mut sum = [0.0; 2];
        for (u, v) in [(0.0, 0.0), (nx - 1.0, 0.0), (0.0, ny - 1.0), (nx - 1.0, ny - 1.0)] {
            let (x, y) = undistort_normalized(d, (u - k.cx) / k.fx, (v - k.cy) / k.fy);
            let p = r * Vector3::new(x, y, 1.0);
            sum[0] += fc * p.x / p.z;
            sum[1] += fc * p.y / p.z;
        }
        [(nx - 1.0) / 2.0 - sum[0] / 4.0, (ny - 1.0) / 2.0 - sum[1] / 4.0]
    };
    let c1 = centre(k1, d1, &r1);
    let c2 = centre(k2, d2, &r2);
    // CALIB_ZERO_DISPARITY: one principal point for both.
    let cx = (c1[0] + c2[0]) / 2.0;
    let cy = (c1[1] + c2[1]) / 2.0;
    let tx = t_new.x;
    let p1 = [[fc, 0.0, cx, 0.0], [0.0, fc, cy, 0.0], [0.0, 0.0, 1.0, 0.0]];
    let p2 = [[fc, 0.0, cx, tx * fc], [0.0, fc, cy, 0.0], [0.0, 0.0, 1.0, 0.0]];
    let q = [
        [1.0, 0.0, 0.0, -cx],
        [0.0, 1.0, 0.0, -cy],
        [0.0, 0.0, 0.0, fc],
        [0.0, 0.0, -1.0 / tx, 0.0],
    ];
    Ok(Rectification {
        r1: to_array(&r1),
        r2: to_array(&r2),
        p1,
        p2,
        q,
    })
}

/// A per-pixel lookup from rectified pixels to source pixels (`initUndistortRectifyMap`).
#[derive(Debug, Clone, PartialEq)]
pub struct RectifyMap {
    width: u32,
    height: u32,
    /// Source (x, y) of each rectified pixel.
    map: Vec<[f32; 2]>,
}

impl RectifyMap {
    /// The map of one camera: for each rectified pixel, undo the new projection, rotate back with `rect`ᵀ,
    /// distort and project with the original intrinsics.
    #[must_use]
    pub fn new(k: &Intrinsics, d: &Distortion, rect: &[[f64; 3]; 3], p: &[[f64; 4]; 3]) -> Self {
        let (w, h) = (k.width as usize, k.height as usize);
        let rt = from_array(rect).transpose();
        let (fx, fy, cx, cy) = (p[0][0], p[1][1], p[0][2], p[1][2]);
        let mut map = vec![[0.0f32; 2]; w * h];
        map.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, m) in row.iter_mut().enumerate() {
                let ray = rt * Vector3::new((u as f64 - cx) / fx, (v as f64 - cy) / fy, 1.0);
                let (xd, yd) = distort_normalized(d, ray.x / ray.z, ray.y / ray.z);
                {
                    *m = [(k.fx * xd + k.cx) as f32, (k.fy * yd + k.cy) as f32];
                }
            }
        });
        Self {
            width: k.width,
            height: k.height,
            map,
        }
    }

    /// Source position of rectified pixel `(u, v)`.
    #[must_use]
    pub fn source(&self, u: u32, v: u32) -> Option<[f32; 2]> {
        (u < self.width && v < self.height).then(|| self.map[v as usize * self.width as usize + u as usize])
    }

    /// Remaps a gray image with bilinear interpolation; pixels mapping outside the source become 0 (OpenCV's
    /// constant border).
    ///
    /// # Errors
    /// [`StereoError::SizeMismatch`] when the image size differs from the map's.
    pub fn remap(&self, img: &GrayImage) -> Result<GrayImage, StereoError> {
        if img.width() != self.width || img.height() != self.height {
            return Err(StereoError::size_mismatch(
                (self.width, self.height),
                (img.width(), img.height()),
            ));
        }
        let channels = remap_channels(&self.map, img.width(), img.height(), img.as_bytes(), 1);
        Ok(GrayImage::new(self.width, self.height, channels)?)
    }

    /// Remaps an interleaved 8-bit image with `channels` values per pixel (RGB: 3).
    #[must_use]
    pub fn remap_interleaved(&self, data: &[u8], channels: usize) -> Vec<u8> {
        remap_channels(&self.map, self.width, self.height, data, channels)
    }
}

fn remap_channels(map: &[[f32; 2]], width: u32, height: u32, src: &[u8], ch: usize) -> Vec<u8> {
    let (w, h) = (width as usize, height as usize);
    let mut out = vec![0u8; w * h * ch];
    out.par_chunks_mut(w * ch).enumerate().for_each(|(v, row)| {
        for u in 0..w {
            let [sx, sy] = map[v * w + u];
            let (x0, y0) = (sx.floor(), sy.floor());
            let inside = x0 >= 0.0 && y0 >= 0.0 && x0 + 1.0 <= (w - 1) as f32 && y0 + 1.0 <= (h - 1) as f32;
            if !inside {
                continue;
            }
            let (fx, fy) = (sx - x0, sy - y0);
            let (xi, yi) = (x0 as usize, y0 as usize);
            for c in 0..ch {
                let p = |x: usize, y: usize| f32::from(src[(y * w + x) * ch + c]);
                let val = (1.0 - fy) * ((1.0 - fx) * p(xi, yi) + fx * p(xi + 1, yi))
                    + fy * ((1.0 - fx) * p(xi, yi + 1) + fx * p(xi + 1, yi + 1));
                {
                    row[u * ch + c] = val.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    });
    out
}
