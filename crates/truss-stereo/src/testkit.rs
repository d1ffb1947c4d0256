//! Test scenes shared by the rim fits' tests: ray-traced views of a shaded fruit.

use nalgebra::{Matrix3, Vector3};
use truss_core::{Intrinsics, RgbImage};

/// A ray-traced view of the shaded ellipsoid `(x - c)ᵀ A (x - c) = 1` given by its centre and `A^(1/2)`,
/// before a striped background, from a camera at `cam_x`, with a flat leaf over the pixels `leaf` says.
pub(crate) fn render(
    k: &Intrinsics,
    (centre, root): ([f64; 3], &Matrix3<f64>),
    cam_x: f64,
    leaf: impl Fn(u32, u32) -> bool,
) -> RgbImage {
    let o = root * (Vector3::new(cam_x, 0.0, 0.0) - Vector3::from(centre));
    let light = Vector3::new(-0.4, -0.6, -0.7).normalize();
    let mut img = RgbImage::black(k.width, k.height);
    for v in 0..k.height {
        for u in 0..k.width {
            let d = Vector3::new((f64::from(u) - k.cx) / k.fx, (f64::from(v) - k.cy) / k.fy, 1.0);
            let s = root * d;
            let (qa, qb, qc) = (s.norm_squared(), o.dot(&s), o.norm_squared() - 1.0);
            let disc = qb * qb - qa * qc;
            let rgb = if leaf(u, v) {
                [60.0, 140.0, 50.0]
            } else if disc >= 0.0 {
                let y = o + s * ((-qb - disc.sqrt()) / qa);
                let n = (root * y).normalize();
                let shade = 0.3 + 0.7 * n.dot(&light).max(0.0);
                [200.0 * shade, 60.0 * shade, 40.0 * shade]
            } else {
                let stripe = if (u / 7 + v / 11) % 2 == 0 { 90.0 } else { 50.0 };
                [40.0, stripe, 30.0]
            };
            let px = rgb.map(|x: f64| x.round().clamp(0.0, 255.0) as u8);
            let i = (v as usize * k.width as usize + u as usize) * 3;
            img.as_bytes_mut()[i..i + 3].copy_from_slice(&px);
        }
    }
    img
}
