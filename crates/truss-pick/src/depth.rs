//! Depth for a pixel, by truss's rule and by the seed's.
//!
//! truss's rule for a keypoint: the median of the valid depths in the `(2r+1)²` window around it that lie
//! on the fruit, i.e. within a band of the fruit's own median depth (the median over the central part of
//! its box, which is fruit unless something covers it). Holes (0) and the background or leaves behind the
//! rim drop out, so a keypoint on a hole or on the silhouette still gets the fruit's depth. The seed reads
//! the depth map straight at the pixel (§III.D–E, "obtained through the camera's API function").

use truss_core::{BBox, DepthImage};

/// The central part of a fruit's box whose depths give the fruit's own median: the inscribed ellipse
/// shrunk to half its semi-axes, which stays on the fruit when the box is loose or the outline oblate.
pub const FRUIT_CORE_SHARE: f64 = 0.5;

/// The median of `values` (the upper middle for an even count, as truss-core's `median_depth_m`); `None`
/// when empty.
pub(crate) fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// The fruit's own median depth in metres: valid depths of the pixels within [`FRUIT_CORE_SHARE`] of its
/// box's inscribed ellipse; `None` when there are none.
#[must_use]
pub fn fruit_median_depth_m(depth: &DepthImage, bbox: &BBox) -> Option<f64> {
    let (cx, cy) = bbox.center();
    let (cx, cy) = (f64::from(cx), f64::from(cy));
    let ax = f64::from(bbox.width()) / 2.0 * FRUIT_CORE_SHARE;
    let ay = f64::from(bbox.height()) / 2.0 * FRUIT_CORE_SHARE;
    if !(ax.is_finite() && ay.is_finite() && ax > 0.0 && ay > 0.0) {
        return None;
    }
    let clamp = |v: f64, n: u32| v.clamp(0.0, f64::from(n.saturating_sub(1))) as u32;
    let (x0, x1) = (
        clamp((cx - ax).floor(), depth.width()),
        clamp((cx + ax).ceil(), depth.width()),
    );
    let (y0, y1) = (
        clamp((cy - ay).floor(), depth.height()),
        clamp((cy + ay).ceil(), depth.height()),
    );
    let mut values = Vec::new();
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = ((f64::from(x) - cx) / ax, (f64::from(y) - cy) / ay);
            if dx * dx + dy * dy <= 1.0
                && let Some(d) = depth.depth_m(x, y)
            {
                values.push(d);
            }
        }
    }
    median(&mut values)
}

/// The nearest pixel to `(u, v)` inside the image, or `None` when `(u, v)` is outside it or not finite.
#[must_use]
pub fn pixel(depth: &DepthImage, u: f64, v: f64) -> Option<(u32, u32)> {
    let (x, y) = (u.round(), v.round());
    let inside = x >= 0.0 && y >= 0.0 && x < f64::from(depth.width()) && y < f64::from(depth.height());
    inside.then_some((x as u32, y as u32))
}

/// truss's depth at `(u, v)`: the median of the valid depths in the `(2·radius+1)²` window that lie within
/// `band_m` of `surface_m` (the surface the point belongs to), when at least `min_samples` do.
#[must_use]
pub fn depth_on_surface_m(
    depth: &DepthImage,
    (u, v): (f64, f64),
    radius: u32,
    surface_m: f64,
    band_m: f64,
    min_samples: usize,
) -> Option<f64> {
    let (x, y) = pixel(depth, u, v)?;
    let mut values = Vec::with_capacity(((2 * radius + 1) * (2 * radius + 1)) as usize);
    for yy in y.saturating_sub(radius)..=y.saturating_add(radius).min(depth.height().saturating_sub(1)) {
        for xx in x.saturating_sub(radius)..=x.saturating_add(radius).min(depth.width().saturating_sub(1)) {
            if let Some(d) = depth.depth_m(xx, yy).filter(|d| (d - surface_m).abs() <= band_m) {
                values.push(d);
            }
        }
    }
    if values.len() < min_samples {
        return None;
    }
    median(&mut values)
}

/// The seed's depth at `(u, v)`: the map's value at the nearest pixel, `None` on a hole or outside.
#[must_use]
pub fn depth_direct_m(depth: &DepthImage, u: f64, v: f64) -> Option<f64> {
    let (x, y) = pixel(depth, u, v)?;
    depth.depth_m(x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_keeps_the_fruit_and_drops_holes_and_background() -> Result<(), truss_core::CoreError> {
        // 9x9: fruit at 0.400 m in columns 0..=4, background at 0.900 m right of it, a hole at (4, 4).
        let mut raw = vec![0u16; 81];
        for y in 0..9 {
            for x in 0..9 {
                raw[y * 9 + x] = if x <= 4 { 400 } else { 900 };
            }
        }
        raw[4 * 9 + 4] = 0;
        let d = DepthImage::new(9, 9, raw, 0.001)?;
        assert_eq!(depth_direct_m(&d, 4.2, 3.8), None);
        let z = depth_on_surface_m(&d, (4.2, 3.8), 2, 0.4, 0.04, 3);
        assert!(z.is_some_and(|z| (z - 0.4).abs() < 1e-12), "{z:?}");
        // Without enough samples on the surface: nothing.
        assert_eq!(depth_on_surface_m(&d, (8.0, 4.0), 1, 0.4, 0.04, 3), None);
        assert_eq!(depth_on_surface_m(&d, (-3.0, 4.0), 1, 0.4, 0.04, 1), None);
        let m = fruit_median_depth_m(&d, &BBox::new(0.0, 0.0, 4.0, 8.0));
        assert!(m.is_some_and(|m| (m - 0.4).abs() < 1e-12), "{m:?}");
        Ok(())
    }
}
