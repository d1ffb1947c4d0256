//! Depth registration into the colour camera, the camera models it needs (plumb_bob and
//! rational_polynomial), and the static transform tree the extrinsic comes from.

use std::collections::HashMap;

use truss_core::{Camera, DepthImage, Distortion, Intrinsics};

use crate::messages::{CameraInfoMsg, Transform};

/// Fixed-point iterations of the undistortion (OpenCV's `undistortPoints` default is 5; 20 reach 1e-9 px
/// on RealSense-sized distortion).
const UNDISTORT_ITERATIONS: usize = 20;

/// A camera as `CameraInfo` describes it: pinhole intrinsics and up to eight distortion coefficients
/// `[k1, k2, p1, p2, k3, k4, k5, k6]` (plumb_bob uses the first five, rational_polynomial all eight).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Size, focal lengths, principal point.
    pub intrinsics: Intrinsics,
    /// `[k1, k2, p1, p2, k3, k4, k5, k6]`.
    pub distortion: [f64; 8],
}

impl CameraModel {
    /// From a CameraInfo message.
    ///
    /// # Errors
    /// A distortion model other than plumb_bob, rational_polynomial (or none with all-zero `d`), or a `K`
    /// with a non-positive focal length.
    pub fn from_info(info: &CameraInfoMsg) -> Result<Self, String> {
        let k = info.k;
        if k[0] <= 0.0 || k[4] <= 0.0 {
            return Err(format!("camera_info K has focal lengths {} and {}", k[0], k[4]));
        }
        let mut distortion = [0.0; 8];
        let n = match info.distortion_model.as_str() {
            "plumb_bob" => 5,
            "rational_polynomial" => 8,
            "" | "none" if info.d.iter().all(|&c| c == 0.0) => 0,
            other => {
                return Err(format!(
                    "distortion_model {other:?} is not supported (plumb_bob, rational_polynomial)"
                ));
            }
        };
        for (slot, &c) in distortion.iter_mut().zip(info.d.iter().take(n)) {
            *slot = c;
        }
        Ok(Self {
            intrinsics: Intrinsics::new(info.width, info.height, k[0], k[4], k[2], k[5]),
            distortion,
        })
    }

    /// truss's camera: the intrinsics and the five plumb_bob coefficients (a rational_polynomial model's
    /// k4..k6 are kept by this model, used by registration, but `Camera` has no place for them).
    #[must_use]
    pub fn camera(&self, depth_scale_m: f64) -> Camera {
        let d = self.distortion;
        Camera {
            intrinsics: self.intrinsics,
            distortion: Distortion {
                coefficients: [d[0], d[1], d[2], d[3], d[4]],
            },
            depth_scale_m,
            stereo: None,
        }
    }

    /// Normalised distorted coordinates of normalised ideal ones.
    fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.distortion;
        let r2 = x * x + y * y;
        let radial = (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The ray `[x, y, 1]` through pixel `(u, v)`.
    #[must_use]
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        let k = &self.intrinsics;
        let (xd, yd) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
        let (mut x, mut y) = (xd, yd);
        if self.distortion.iter().any(|&c| c != 0.0) {
            for _ in 0..UNDISTORT_ITERATIONS {
                let (dx, dy) = self.distort(x, y);
                x += xd - dx;
                y += yd - dy;
            }
        }
        [x, y, 1.0]
    }

    /// The pixel a camera-frame point projects to, `None` behind the camera.
    #[must_use]
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        if p[2] <= 0.0 {
            return None;
        }
        let (x, y) = self.distort(p[0] / p[2], p[1] / p[2]);
        let k = &self.intrinsics;
        Some((k.fx * x + k.cx, k.fy * y + k.cy))
    }
}

/// Registers a depth image of the depth camera into the colour camera: each depth pixel's square (its
/// corners at ±0.5 px) is deprojected at its depth, moved by `depth_to_color`, projected with the colour
/// model, and the colour pixels whose centres it covers take its depth, the nearest winning (z-buffer);
/// colour pixels no depth pixel covers stay 0. librealsense's `rs2::align` projects the same corners.
#[must_use]
pub fn register_depth(
    depth: &DepthImage,
    depth_model: &CameraModel,
    color_model: &CameraModel,
    depth_to_color: &Transform,
) -> DepthImage {
    let (cw, ch) = (color_model.intrinsics.width, color_model.intrinsics.height);
    let scale = depth.scale_m();
    let mut out = vec![u16::MAX; cw as usize * ch as usize];
    let (dw, dh) = (depth.width(), depth.height());
    let raw = depth.as_raw();
    let clamp = |v: f64, n: u32| v.round().clamp(0.0, f64::from(n) - 1.0);
    for v in 0..dh {
        for u in 0..dw {
            // 1. The depth pixel's depth.
            let d = raw[(v * dw + u) as usize];
            if d == 0 {
                continue;
            }
            let z = f64::from(d) * scale;
            // 2. Its two opposite corners into the colour image.
            let corner = |du: f64| {
                let ray = depth_model.ray(f64::from(u) + du, f64::from(v) + du);
                let p = depth_to_color.apply([ray[0] * z, ray[1] * z, z]);
                color_model.project(p).map(|px| (px, p[2]))
            };
            let (Some(((u0, v0), z0)), Some(((u1, v1), z1))) = (corner(-0.5), corner(0.5)) else {
                continue;
            };
            if u1.max(u0) < -0.5
                || v1.max(v0) < -0.5
                || u0.min(u1) > f64::from(cw) - 0.5
                || v0.min(v1) > f64::from(ch) - 0.5
            {
                continue;
            }
            // 3. Fill the colour pixels whose centres the square covers (the nearest pixel when it covers
            //    none: depth finer than colour), keeping the nearest depth.
            let zc = ((z0 + z1) / 2.0 / scale)
                .round()
                .clamp(1.0, f64::from(u16::MAX - 1));
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let zc = zc as u16;
            let span = |a: f64, b: f64, n: u32| {
                let (lo, hi) = (a.min(b), a.max(b));
                let (first, last) = (lo.ceil(), hi.floor());
                if first <= last {
                    (first.max(0.0), last.min(f64::from(n) - 1.0))
                } else {
                    let c = clamp((lo + hi) / 2.0, n);
                    (c, c)
                }
            };
            let ((ua, ub), (va, vb)) = (span(u0, u1, cw), span(v0, v1, ch));
            if ua > ub || va > vb {
                continue;
            }
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let (ua, ub, va, vb) = (ua as u32, ub as u32, va as u32, vb as u32);
            for y in va..=vb {
                for x in ua..=ub {
                    let slot = &mut out[(y * cw + x) as usize];
                    *slot = (*slot).min(zc);
                }
            }
        }
    }
    for d in &mut out {
        if *d == u16::MAX {
            *d = 0;
        }
    }
    // Sizes match the colour model by construction.
    DepthImage::new(cw, ch, out, scale).unwrap_or_else(|_| depth.clone())
}

/// Transforms between frames from `/tf_static` and `/tf` (latest of each edge), looked up along the tree.
#[derive(Debug, Clone, Default)]
pub struct TfTree {
    /// child → (parent, child-to-parent transform).
    edges: HashMap<String, (String, Transform)>,
}

impl TfTree {
    /// Adds or replaces the edge `child` in `parent`.
    pub fn insert(&mut self, parent: &str, child: &str, transform: Transform) {
        self.edges.insert(
            child.trim_start_matches('/').to_owned(),
            (parent.trim_start_matches('/').to_owned(), transform),
        );
    }

    /// The chain from `frame` up to its root: `frame`-to-ancestor transforms.
    fn to_root(&self, frame: &str) -> Vec<(String, Transform)> {
        let mut chain = vec![(frame.to_owned(), Transform::IDENTITY)];
        let mut current = frame.to_owned();
        while let Some((parent, t)) = self.edges.get(&current) {
            if chain.iter().any(|(f, _)| f == parent) || chain.len() > self.edges.len() + 1 {
                break;
            }
            let last = chain.last().map_or(Transform::IDENTITY, |(_, x)| *x);
            chain.push((parent.clone(), t.compose(&last)));
            current = parent.clone();
        }
        chain
    }

    /// The transform taking `source` coordinates to `target` coordinates, if the tree connects them.
    #[must_use]
    pub fn lookup(&self, target: &str, source: &str) -> Option<Transform> {
        let (target, source) = (target.trim_start_matches('/'), source.trim_start_matches('/'));
        let up_source = self.to_root(source);
        let up_target = self.to_root(target);
        for (frame, s_to_frame) in &up_source {
            if let Some((_, t_to_frame)) = up_target.iter().find(|(f, _)| f == frame) {
                return Some(t_to_frame.inverse().compose(s_to_frame));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(w: u32, h: u32, f: f64, d: [f64; 8]) -> CameraModel {
        CameraModel {
            intrinsics: Intrinsics::centered(w, h, f, f),
            distortion: d,
        }
    }

    #[test]
    fn ray_inverts_projection_with_rational_distortion() {
        let m = model(
            640,
            480,
            600.0,
            [0.1, -0.05, 0.001, -0.002, 0.01, 0.05, -0.01, 0.002],
        );
        for (u, v) in [(10.0, 20.0), (320.0, 240.0), (600.0, 450.0)] {
            let r = m.ray(u, v);
            let (pu, pv) = m.project(r).unwrap();
            assert!(
                (pu - u).abs() < 1e-6 && (pv - v).abs() < 1e-6,
                "{u} {v} -> {pu} {pv}"
            );
        }
    }

    #[test]
    fn registering_a_plane_at_another_resolution_and_offset() {
        // A fronto-parallel plane at 0.5 m seen by a half-resolution depth camera 2 cm to the colour camera's
        // left: registered depth is 0.5 m wherever the depth camera saw it, shifted by f·b/z pixels.
        let depth_model = model(80, 60, 50.0, [0.0; 8]);
        let color_model = model(160, 120, 100.0, [0.0; 8]);
        let depth = DepthImage::new(80, 60, vec![500; 80 * 60], 0.001).unwrap();
        let t = Transform {
            translation: [0.02, 0.0, 0.0],
            rotation: [0.0, 0.0, 0.0, 1.0],
        };
        let out = register_depth(&depth, &depth_model, &color_model, &t);
        let raw = out.as_raw();
        // Shift 100 * 0.02 / 0.5 = 4 px to the right: columns 0..3 uncovered, the rest 500.
        assert_eq!(raw[60 * 160 + 2], 0);
        assert_eq!(raw[60 * 160 + 10], 500);
        assert_eq!(raw[60 * 160 + 159], 500);
        let holes = raw.iter().filter(|&&d| d == 0).count();
        assert_eq!(holes, 4 * 120, "only the uncovered strip is empty");
    }

    #[test]
    fn tf_lookup_along_the_tree() {
        let mut tf = TfTree::default();
        let t = |x: f64| Transform {
            translation: [x, 0.0, 0.0],
            rotation: [0.0, 0.0, 0.0, 1.0],
        };
        tf.insert("base", "camera_link", t(0.1));
        tf.insert("camera_link", "color", t(0.01));
        tf.insert("camera_link", "depth", t(-0.02));
        let d2c = tf.lookup("color", "depth").unwrap();
        assert!((d2c.translation[0] + 0.03).abs() < 1e-12);
        assert!(tf.lookup("color", "elsewhere").is_none());
    }
}
