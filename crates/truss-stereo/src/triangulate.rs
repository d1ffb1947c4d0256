//! Depth and 3D points from disparity on a rectified pair (left camera frame: x right, y down, z forward).

use truss_core::{BBox, BoxCentre, CloudPoint, Intrinsics, RgbImage};

use crate::Disparity;

/// Share of a box's width and height, around its centre, whose disparities are pooled for the box's 3D
/// point: the central half stays on the fruit and off the background at its rim.
pub const BOX_CORE_SHARE: f32 = 0.5;

/// Depth `z = f·B / d`; `None` for a non-positive or non-finite disparity.
#[must_use]
pub fn depth_from_disparity(disparity_px: f64, focal_px: f64, baseline_m: f64) -> Option<f64> {
    (disparity_px > 0.0 && disparity_px.is_finite()).then(|| focal_px * baseline_m / disparity_px)
}

/// The left-camera point seen at rectified pixel `(u, v)` with disparity `disparity_px`.
#[must_use]
pub fn point_from_disparity(
    k: &Intrinsics,
    baseline_m: f64,
    u: f64,
    v: f64,
    disparity_px: f64,
) -> Option<[f64; 3]> {
    depth_from_disparity(disparity_px, k.fx, baseline_m).map(|z| k.deproject(u, v, z))
}

/// The median valid disparity of the central [`BOX_CORE_SHARE`] of `bbox`; `None` when it has none.
#[must_use]
pub fn box_disparity(disp: &Disparity, bbox: &BBox) -> Option<f32> {
    let (cx, cy) = bbox.center();
    let core = BBox::from_cxcywh(
        cx,
        cy,
        bbox.width() * BOX_CORE_SHARE,
        bbox.height() * BOX_CORE_SHARE,
    )
    .clipped(disp.width(), disp.height())?;
    let mut values = Vec::new();
    let (x0, y0, x1, y1) = (
        core.x1.ceil() as u32,
        core.y1.ceil() as u32,
        core.x2.floor() as u32,
        core.y2.floor() as u32,
    );
    for y in y0..=y1.min(disp.height().saturating_sub(1)) {
        for x in x0..=x1.min(disp.width().saturating_sub(1)) {
            if let Some(d) = disp.get(x, y).filter(|&d| d > 0.0) {
                values.push(d);
            }
        }
    }
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m)
}

/// 3D point of a detection box: its [`box_disparity`], deprojected at the box centre (the front surface of
/// the object there); `None` when the box has no valid disparity.
#[must_use]
pub fn box_centre_point(disp: &Disparity, k: &Intrinsics, baseline_m: f64, bbox: &BBox) -> Option<[f64; 3]> {
    let d = box_disparity(disp, bbox)?;
    let (cx, cy) = bbox.center();
    point_from_disparity(k, baseline_m, f64::from(cx), f64::from(cy), f64::from(d))
}

/// Every valid pixel of `disp` in 3D with its colour in `rgb` (the rectified left image; black outside it),
/// row by row: the rows of `points.csv`.
#[must_use]
pub fn cloud_points(disp: &Disparity, rgb: &RgbImage, k: &Intrinsics, baseline_m: f64) -> Vec<CloudPoint> {
    let mut points = Vec::new();
    for v in 0..disp.height() {
        for u in 0..disp.width() {
            let Some(d) = disp.get(u, v) else { continue };
            let Some(p) = point_from_disparity(k, baseline_m, f64::from(u), f64::from(v), f64::from(d))
            else {
                continue;
            };
            points.push(CloudPoint {
                u,
                v,
                disparity_px: d,
                position_m: p,
                rgb: rgb.get(u, v).unwrap_or([0, 0, 0]),
            });
        }
    }
    points
}

/// The [`box_centre_point`] of each box given as `x1, y1, x2, y2` (rectified left pixels): the rows of
/// `boxes.csv`.
#[must_use]
pub fn box_centres(disp: &Disparity, k: &Intrinsics, baseline_m: f64, boxes: &[[f32; 4]]) -> Vec<BoxCentre> {
    boxes
        .iter()
        .map(|&corners| {
            let [x1, y1, x2, y2] = corners;
            BoxCentre {
                corners,
                centre_m: box_centre_point(disp, k, baseline_m, &BBox::new(x1, y1, x2, y2)),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_and_point_invert_projection() {
        let k = Intrinsics::new(640, 480, 800.0, 800.0, 320.0, 240.0);
        let baseline = 0.06;
        let p = [0.05, -0.02, 0.3];
        let (u, v) = k.project(p).unwrap();
        // The right camera sits at x = +baseline: its pixel is f·(x − B)/z + cx.
        let ur = 800.0 * (p[0] - baseline) / p[2] + 320.0;
        let q = point_from_disparity(&k, baseline, u, v, u - ur).unwrap();
        for i in 0..3 {
            assert!((p[i] - q[i]).abs() < 1e-12);
        }
        assert_eq!(depth_from_disparity(0.0, 800.0, 0.06), None);
        assert_eq!(depth_from_disparity(-1.0, 800.0, 0.06), None);
    }
}
