//! Depth for a pixel, by truss's rule and by the seed's.
//!
//! truss's rule for a keypoint: the median of the valid depths in the `(2r+1)²` window around it that lie
//! on the fruit, i.e. within a band of the fruit's own median depth (the median over the central part of
//! its box, which is fruit unless something covers it). Holes (0) and the background or leaves behind the
//! rim drop out, so a keypoint on a hole or on the silhouette still gets the fruit's depth. The seed reads
//! the depth map straight at the pixel (§III.D–E, "obtained through the camera's API function").

use truss_core::{BBox, DepthImage};

/// `a − b`.
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The dot product.
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The length.
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// `a` scaled to length 1; `None` for a zero or non-finite length.
pub(crate) fn unit(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = norm(a);
    (n > 0.0 && n.is_finite()).then(|| a.map(|v| v / n))
}

/// The central part of a fruit's box whose depths give the fruit's own median: the inscribed ellipse
/// shrunk to half its semi-axes, which stays on the fruit when the box is loose or the outline oblate.
pub const FRUIT_CORE_SHARE: f64 = 0.5;

/// How far behind the fruit's median depth its centre lies, as a share of its radius: the median depth of
/// the [`FRUIT_CORE_SHARE`] core of a sphere's front is `√(1 − 0.125) = 0.935` radii in front of the
/// centre (the core's points are spread evenly over a disc of half the radius, so the squared distance
/// from the axis of view is uniform on `[0, r²/4]`, with median `r²/8`).
pub const FRONT_TO_CENTRE: f64 = 0.935;

/// The fruit's centre in 3D and its radius: in the image, the midpoint of its side keypoints (the
/// outline's other axis) when `sides` gives them, else the box's centre; its radius half their distance
/// (else half the box's shorter side); its depth the fruit's median depth `surface_m` plus
/// [`FRONT_TO_CENTRE`] radii, the radius in metres at the centre's own depth
/// (`z = surface / (1 − 0.935 r_px / f)`). `None` for a fruit too large for the view to have a centre in
/// front of the camera.
#[must_use]
pub fn fruit_centre_m(
    k: &truss_core::Intrinsics,
    bbox: &BBox,
    sides: Option<([f64; 2], [f64; 2])>,
    surface_m: f64,
) -> Option<([f64; 3], f64)> {
    let (c, r_px) = match sides {
        Some((a, b)) => (
            [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0],
            (a[0] - b[0]).hypot(a[1] - b[1]) / 2.0,
        ),
        None => {
            let (cx, cy) = bbox.center();
            (
                [f64::from(cx), f64::from(cy)],
                f64::from(bbox.width().min(bbox.height())) / 2.0,
            )
        }
    };
    let f = (k.fx + k.fy) / 2.0;
    let shrink = 1.0 - FRONT_TO_CENTRE * r_px / f;
    let z = surface_m / shrink;
    (shrink > 0.0 && z.is_finite() && r_px > 0.0).then(|| (k.deproject(c[0], c[1], z), r_px * z / f))
}

/// P3's distance from the fruit's centre as a share of the outline's radius: 0.85. P3, the midpoint of a
/// chord of the circle where the calyx meets the fruit, lies on the growth axis `cos θ` of the polar radius
/// from the centre; θ, the calyx circle's polar angle, is about 0.3–0.4 rad (cos θ ≈ 0.94), and a tomato's
/// polar radius is 0.8–1.0 of the equatorial one the outline shows (0.9 on average): 0.94 × 0.9.
pub const CALYX_DISTANCE_SHARE: f64 = 0.85;

/// truss's growth direction from the fruit's shape instead of depth at the outline: P3 placed where its
/// pixel's ray meets the sphere of [`CALYX_DISTANCE_SHARE`] radii around the centre (the nearer crossing:
/// P1 and P2 are seen, so the calyx faces the camera or lies on the outline; where the ray passes
/// outside, its point nearest the centre), then the unit vector from the centre to it. Scaling the centre
/// and radius together (an error in the fruit's depth) leaves the direction unchanged.
#[must_use]
pub fn growth_direction(
    k: &truss_core::Intrinsics,
    centre_m: [f64; 3],
    radius_m: f64,
    p3_px: [f64; 2],
) -> Option<[f64; 3]> {
    growth_directions(k, centre_m, radius_m, p3_px).map(|(near, _)| near)
}

/// Both growth directions [`growth_direction`]'s sphere allows: through the nearer crossing (the calyx
/// facing the camera) and, where the ray crosses the sphere twice, through the farther one (the calyx
/// facing away, its keypoints seen through the outline's edge or estimated behind it).
#[must_use]
pub fn growth_directions(
    k: &truss_core::Intrinsics,
    centre_m: [f64; 3],
    radius_m: f64,
    p3_px: [f64; 2],
) -> Option<([f64; 3], Option<[f64; 3]>)> {
    let (d, near, far) = calyx_crossings(k, centre_m, radius_m, p3_px);
    let towards = |t: f64| unit(sub(d.map(|v| t * v), centre_m));
    Some((towards(near)?, far.and_then(towards)))
}

/// The cosine of the calyx ring's polar angle θ for [`growth_directions_from_outline`]: 0.96 (θ ≈ 0.28 rad).
/// The simulator's calyx discs span 0.18–0.26 rad (cos 0.966–0.984); on the tuning pick runs 21–23 the
/// bundled models' growth-angle median was 9.80° at 0.92, 8.17° at 0.94, 7.31° at 0.96 and 7.69° at 0.975
/// (the sphere rule: 9.30°), the oracle's 8.21° at 0.94 and 8.53° at 0.97 (the sphere rule: 9.71°).
pub const CALYX_COS: f64 = 0.96;

/// truss's growth direction from the outline's keypoints alone, where the bottom and both sides are
/// known: the two directions (calyx facing the camera, calyx facing away) of a spheroid whose polar
/// semi-axis `a` need not be known. Seen along the ray to the centre `c`, with equatorial radius `b` (half
/// the sides' distance), the calyx ring's centre, which P3 = (P1 + P2) / 2 is, lies `d3 = a cos θ cos e`
/// from the outline's centre toward the calyx, and the outline's vertex opposite it, the bottom, `db =
/// √(a² cos² e + b² sin² e)` away on the other side, for an axis `e` out of the image plane. So
/// `sin² e = (db² − (d3 / cos θ)²) / b²`, whatever the fruit's polar ratio, which the sphere rule
/// ([`growth_directions`]) has to assume. `None` for a degenerate outline (P3 at the centre, no width).
#[must_use]
pub fn growth_directions_from_outline(
    k: &truss_core::Intrinsics,
    centre_m: [f64; 3],
    p3_px: [f64; 2],
    bottom_px: [f64; 2],
    sides_px: ([f64; 2], [f64; 2]),
) -> Option<([f64; 3], [f64; 3])> {
    // 1. The outline in the image: its centre, radius b, and the calyx's direction u from the centre.
    let (l, r) = sides_px;
    let c = [(l[0] + r[0]) / 2.0, (l[1] + r[1]) / 2.0];
    let b = (r[0] - l[0]).hypot(r[1] - l[1]) / 2.0;
    let u = [p3_px[0] - c[0], p3_px[1] - c[1]];
    let d3 = u[0].hypot(u[1]);
    if !(d3 > MIN_OUTLINE_PX && b > MIN_OUTLINE_PX) {
        return None;
    }
    // 2. The bottom's distance along -u, and the axis's angle e out of the image plane.
    let db = -((bottom_px[0] - c[0]) * u[0] + (bottom_px[1] - c[1]) * u[1]) / d3;
    let a_cos_e = d3 / CALYX_COS;
    let sin2 = ((db * db - a_cos_e * a_cos_e) / (b * b)).clamp(0.0, 1.0);
    let (sin_e, cos_e) = (sin2.sqrt(), (1.0 - sin2).sqrt());
    // 3. In 3D: u lifted to the plane across the view ray at the centre, then tilted toward the camera
    //    (calyx facing it) or away by e.
    let view = unit(centre_m)?;
    let w = sub(k.deproject(p3_px[0], p3_px[1], centre_m[2]), centre_m);
    let along = dot(w, view);
    let across = unit(sub(w, view.map(|v| along * v)))?;
    let tilt = |toward: f64| [0, 1, 2].map(|i| cos_e * across[i] - toward * sin_e * view[i]);
    Some((tilt(1.0), tilt(-1.0)))
}

/// Shortest outline, pixels, that [`growth_directions_from_outline`] reads a direction from: 1 (P3 within a
/// pixel of the centre has no direction in the image).
const MIN_OUTLINE_PX: f64 = 1.0;

/// Where P3's pixel ray meets the sphere of [`CALYX_DISTANCE_SHARE`] radii around the fruit's centre, the
/// nearer crossing (where the ray passes outside, its point nearest the centre): P3 placed on the fruit's
/// shape when P1 or P2 has no depth on the fruit. `None` for a ray that does not leave the camera forward.
#[must_use]
pub fn calyx_on_ray(
    k: &truss_core::Intrinsics,
    centre_m: [f64; 3],
    radius_m: f64,
    p3_px: [f64; 2],
) -> Option<[f64; 3]> {
    let (d, t, _) = calyx_crossings(k, centre_m, radius_m, p3_px);
    (t > 0.0 && t.is_finite()).then(|| d.map(|v| t * v))
}

/// P3's unit ray `d` and the distances along it of its crossings with the calyx sphere: the nearer (or,
/// where the ray passes outside, that of its point nearest the centre) and the farther, if any.
fn calyx_crossings(
    k: &truss_core::Intrinsics,
    centre_m: [f64; 3],
    radius_m: f64,
    p3_px: [f64; 2],
) -> ([f64; 3], f64, Option<f64>) {
    let r = k.ray(p3_px[0], p3_px[1]);
    let n = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    let d = r.map(|v| v / n);
    let b = d[0] * centre_m[0] + d[1] * centre_m[1] + d[2] * centre_m[2];
    let c2 = centre_m.iter().map(|v| v * v).sum::<f64>();
    let rho = CALYX_DISTANCE_SHARE * radius_m;
    let disc = b * b - (c2 - rho * rho);
    if disc > 0.0 {
        (d, b - disc.sqrt(), Some(b + disc.sqrt()))
    } else {
        (d, b, None)
    }
}

pub(crate) use truss_core::stats::median_in_place as median;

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

    /// A spheroid seen from 3 m (nearly orthographic), its keypoints from the formulas the outline rule
    /// inverts: the axis comes back within half a degree whatever the polar ratio, and the sphere rule's
    /// fixed ratio does not.
    #[test]
    fn the_outline_gives_the_axis_whatever_the_polar_ratio() {
        let k = truss_core::Intrinsics::new(640, 480, 900.0, 900.0, 319.5, 239.5);
        let (c, b) = ([0.0, 0.0, 3.0], 0.03);
        let f = 900.0 / 3.0;
        let angle = |p: [f64; 3], q: [f64; 3]| dot(p, q).clamp(-1.0, 1.0).acos().to_degrees();
        for (ratio, e_deg, toward) in [
            (0.8, 0.0, 1.0),
            (0.8, 30.0, 1.0),
            (1.0, 45.0, -1.0),
            (0.9, 15.0, -1.0),
        ] {
            let a = ratio * b;
            let e = f64::to_radians(e_deg);
            // The axis: up in the image (−y), tilted toward the camera (−z) or away.
            let truth = [0.0, -e.cos(), -toward * e.sin()];
            let d3 = a * CALYX_COS * e.cos() * f;
            let db = (a * a * e.cos().powi(2) + b * b * e.sin().powi(2)).sqrt() * f;
            let (cu, cv) = (319.5, 239.5);
            let p3 = [cu, cv - d3];
            let bottom = [cu, cv + db];
            let sides = ([cu - b * f, cv], [cu + b * f, cv]);
            let (near, away) = growth_directions_from_outline(&k, c, p3, bottom, sides).unwrap_or_default();
            let got = if toward > 0.0 { near } else { away };
            assert!(
                angle(got, truth) < 0.5,
                "ratio {ratio}, e {e_deg}: {got:?} against {truth:?}"
            );
            if ratio == 0.8 && e_deg == 0.0 {
                let sphere = growth_direction(&k, c, b, p3).unwrap_or_default();
                assert!(angle(sphere, truth) > 10.0, "the sphere rule: {sphere:?}");
            }
        }
        // No width, or P3 on the centre: no direction.
        let c2 = ([319.5, 239.5], [319.5, 239.5]);
        assert!(growth_directions_from_outline(&k, c, [319.5, 200.0], [319.5, 260.0], c2).is_none());
        let sides = ([300.0, 239.5], [339.0, 239.5]);
        assert!(growth_directions_from_outline(&k, c, [319.5, 239.5], [319.5, 260.0], sides).is_none());
    }

    /// A calyx facing away: its true direction (up and away from the camera) is the farther crossing of
    /// P3's ray, exactly; the nearer one mirrors its depth component.
    #[test]
    fn the_farther_crossing_is_a_calyx_facing_away() {
        let k = truss_core::Intrinsics::new(640, 480, 400.0, 400.0, 319.5, 239.5);
        let (c, r) = ([0.01, 0.02, 0.3], 0.03);
        let n = (0.3f64 * 0.3 + 0.9 * 0.9).sqrt();
        let truth = [0.0, -0.9 / n, 0.3 / n];
        let calyx = [0, 1, 2].map(|i| c[i] + CALYX_DISTANCE_SHARE * r * truth[i]);
        let (u, v) = k.project(calyx).unwrap_or_default();
        let (near, far) = growth_directions(&k, c, r, [u, v]).unwrap_or_default();
        let far = far.unwrap_or_default();
        assert!((0..3).all(|i| (far[i] - truth[i]).abs() < 1e-9), "{far:?}");
        assert!(near[2] < 0.0 && near[1] < 0.0, "{near:?}");
        assert_eq!(growth_direction(&k, c, r, [u, v]), Some(near));
        // A ray that misses the sphere has one answer.
        let (cu, cv) = k.project(c).unwrap_or_default();
        let miss = growth_directions(&k, c, r, [cu, cv - 2.0 * r * 400.0 / 0.3]);
        assert!(miss.is_some_and(|(_, far)| far.is_none()));
    }

    /// A calyx seen inside the outline: the point `CALYX_DISTANCE_SHARE` radii from the centre along q1
    /// projects to P3's pixel and lies on the camera's side of the centre; one seen outside it gives the
    /// direction to the ray's nearest point, across the ray. The same fruit twice as far (centre and
    /// radius doubled) gives the same direction.
    #[test]
    fn growth_direction_is_the_calyx_on_the_shape_and_ignores_scale() {
        let k = truss_core::Intrinsics::new(640, 480, 400.0, 400.0, 319.5, 239.5);
        let (c, r) = ([0.01, 0.02, 0.3], 0.03);
        let (cu, cv) = k.project(c).unwrap_or_default();
        let p3 = [cu + 5.0, cv - 0.6 * r * 400.0 / 0.3];
        let q = growth_direction(&k, c, r, p3).unwrap_or_default();
        let x = [0, 1, 2].map(|i| c[i] + CALYX_DISTANCE_SHARE * r * q[i]);
        let (u, v) = k.project(x).unwrap_or_default();
        assert!(
            (u - p3[0]).abs() < 1e-9 && (v - p3[1]).abs() < 1e-9 && q[2] < -0.5,
            "{q:?} -> ({u}, {v})"
        );
        let outside = [cu, cv - 2.0 * r * 400.0 / 0.3];
        let q = growth_direction(&k, c, r, outside).unwrap_or_default();
        let ray = k.ray(outside[0], outside[1]);
        assert!(
            (q[0] * ray[0] + q[1] * ray[1] + q[2] * ray[2]).abs() < 1e-12 && q[1] < -0.9,
            "{q:?}"
        );
        let k = truss_core::Intrinsics::new(640, 480, 400.0, 400.0, 319.5, 239.5);
        let a = growth_direction(&k, [0.02, -0.01, 0.3], 0.025, [350.0, 200.0]).unwrap_or_default();
        let b = growth_direction(&k, [0.04, -0.02, 0.6], 0.05, [350.0, 200.0]).unwrap_or_default();
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-12), "{a:?} {b:?}");
    }
}
