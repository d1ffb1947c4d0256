//! A fruit's sphere from its rim in both views: the rays through a sphere's silhouette form a cone around
//! the ray to its centre, so rim points found in the image give the centre's direction and the sphere's
//! angular radius by linear least squares, and the two views' cones give the sphere.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use truss_core::{BBox, Intrinsics, RgbImage};

use crate::Sphere;

/// How the rim is searched and fitted ([`rim_cone`]). The defaults were chosen on simulated pairs of seeds
/// 7 and 11 at 0.3 m (median centre error 1.4 and 1.9 mm with the bundled model's boxes, against 2.1 and 2.8
/// mm for refined boxes' tangent planes): inlier distances of 1.0, 1.5, 2.0 and 2.5 px and inlier shares of
/// 0.25–0.4 were tried, and a search of ±25% of the radius instead of ±15% was worse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RimParams {
    /// Rays cast from the box centre: 64 put a rim point every 5.6°, about every 8 px of rim on a fruit 160 px
    /// wide at 0.3 m, so that a third of them (the inlier share) still covers a visible arc of 120°.
    pub rays: usize,
    /// Search along each ray, as a share of the box's radius in that direction, either side of it.
    pub search_share: f32,
    /// Step along a ray, pixels: half a pixel, so that the parabola fit has three samples across an edge.
    pub step_px: f32,
    /// A rim point farther than this from the fitted cone is an outlier (a leaf or fruit in front, a
    /// stronger edge behind), pixels.
    pub inlier_px: f64,
    /// Share of the rays that must be inliers of the fit: a third of the rim pins the cone down, while a
    /// fruit half hidden by a leaf keeps its visible arc.
    pub min_inlier_share: f64,
}

impl Default for RimParams {
    fn default() -> Self {
        Self {
            rays: 64,
            search_share: 0.15,
            step_px: 0.5,
            inlier_px: 2.5,
            min_inlier_share: 0.3,
        }
    }
}

/// The cone of rays that touch a sphere, seen from one camera: the unit ray to the sphere's centre and the
/// cone's half-angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cone {
    /// Unit direction to the centre (camera frame).
    pub axis: [f64; 3],
    /// Half-angle, radians.
    pub half_angle: f64,
}

/// Bilinear colour at a pixel-centre coordinate; `None` outside the image.
fn sample(rgb: &RgbImage, x: f32, y: f32) -> Option<[f32; 3]> {
    if x < 0.0 || y < 0.0 {
        return None;
    }
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (fx, fy) = (x - x.floor(), y - y.floor());
    let (a, b, c, d) = (
        rgb.get(x0, y0)?,
        rgb.get(x0 + 1, y0)?,
        rgb.get(x0, y0 + 1)?,
        rgb.get(x0 + 1, y0 + 1)?,
    );
    Some(std::array::from_fn(|i| {
        let top = f32::from(a[i]) * (1.0 - fx) + f32::from(b[i]) * fx;
        let bottom = f32::from(c[i]) * (1.0 - fx) + f32::from(d[i]) * fx;
        top * (1.0 - fy) + bottom * fy
    }))
}

/// The strongest colour edge along one ray from `(cx, cy)` in direction `(dx, dy)`, between radii `r0` and
/// `r1`: its radius, refined by a parabola between samples, and its colour change between samples.
fn rim_along(
    rgb: &RgbImage,
    (cx, cy): (f32, f32),
    (dx, dy): (f32, f32),
    (r0, r1): (f32, f32),
    step: f32,
) -> Option<(f32, f32)> {
    let n = ((r1 - r0) / step).ceil() as usize + 1;
    let mut colours = Vec::with_capacity(n);
    for i in 0..n {
        let r = r0 + step * i as f32;
        colours.push(sample(rgb, cx + r * dx, cy + r * dy)?);
    }
    let (at, change) = strongest_change(&colours)?;
    Some((r0 + step * at, change))
}

/// Where along a colour profile the colour changes most: the fractional sample position of the boundary,
/// `k + 0.5` for the change between samples `k` and `k + 1`, refined by a parabola through its neighbours,
/// and the change there (RGB distance).
pub(crate) fn strongest_change(colours: &[[f32; 3]]) -> Option<(f32, f32)> {
    let change: Vec<f32> = colours
        .windows(2)
        .map(|p| (0..3).map(|c| (p[1][c] - p[0][c]).powi(2)).sum::<f32>().sqrt())
        .collect();
    let k = (0..change.len()).max_by(|&a, &b| change[a].total_cmp(&change[b]))?;
    let mut offset = 0.0;
    if k > 0 && k + 1 < change.len() {
        let den = change[k - 1] - 2.0 * change[k] + change[k + 1];
        if den < 0.0 {
            offset = 0.5 * (change[k - 1] - change[k + 1]) / den;
        }
    }
    Some((k as f32 + 0.5 + offset, change[k]))
}

/// The cone of a fruit's silhouette from its box in one view.
///
/// Steps:
/// 1. cast `rays` rays from the box centre and find the strongest colour edge on each within
///    `search_share` of the box's ellipse;
/// 2. turn each rim point into a unit camera ray `r`; on the cone, `r · w = 1` with `w = axis / cos(half)`:
///    solve for `w` by least squares;
/// 3. drop the rim points farther than `inlier_px` from the cone and solve again (three rounds).
///
/// Returns `None` when fewer than `min_inlier_share` of the rays fit.
#[must_use]
pub fn rim_cone(rgb: &RgbImage, k: &Intrinsics, bbox: &BBox, params: &RimParams) -> Option<Cone> {
    let (cx, cy) = bbox.center();
    let (a, b) = (bbox.width() / 2.0, bbox.height() / 2.0);
    // 1. Rim points.
    let mut rays: Vec<Vector3<f64>> = Vec::with_capacity(params.rays);
    for i in 0..params.rays {
        let phi = std::f32::consts::TAU * i as f32 / params.rays as f32;
        let (dx, dy) = (phi.cos(), phi.sin());
        let rho = a * b / ((b * dx).powi(2) + (a * dy).powi(2)).sqrt();
        let span = (
            rho * (1.0 - params.search_share),
            rho * (1.0 + params.search_share),
        );
        let Some((r, _)) = rim_along(rgb, (cx, cy), (dx, dy), span, params.step_px) else {
            continue;
        };
        let (u, v) = (f64::from(cx + r * dx), f64::from(cy + r * dy));
        rays.push(Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalize());
    }
    // 2–3. Fit, then refit on the inliers.
    let needed = (params.min_inlier_share * params.rays as f64).ceil();
    let mut keep: Vec<bool> = vec![true; rays.len()];
    let mut cone = None;
    for _ in 0..3 {
        let (mut ata, mut atb) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
        for (r, _) in rays.iter().zip(&keep).filter(|(_, k)| **k) {
            ata += r * r.transpose();
            atb += r;
        }
        let w = ata.try_inverse()? * atb;
        let (axis, half) = (w.normalize(), (1.0 / w.norm()).clamp(-1.0, 1.0).acos());
        // A pixel at the rim subtends about 1/fx radians.
        let tolerance = params.inlier_px / k.fx;
        for (r, kept) in rays.iter().zip(keep.iter_mut()) {
            *kept = (r.dot(&axis).clamp(-1.0, 1.0).acos() - half).abs() <= tolerance;
        }
        let inliers = keep.iter().filter(|k| **k).count();
        if (inliers as f64) < needed {
            return None;
        }
        cone = Some(Cone {
            axis: [axis.x, axis.y, axis.z],
            half_angle: half,
        });
    }
    cone
}

/// The sphere seen as `left` from the left camera and `right` from the right one (`baseline_m` along +x):
/// its centre is the point nearest both cones' axes, its radius the mean of `distance · sin(half-angle)`.
#[must_use]
pub fn sphere_from_cones(left: &Cone, right: &Cone, baseline_m: f64) -> Option<Sphere> {
    let (o1, o2) = (Vector3::zeros(), Vector3::new(baseline_m, 0.0, 0.0));
    let (d1, d2) = (Vector3::from(left.axis), Vector3::from(right.axis));
    // Closest points o1 + s·d1 and o2 + t·d2.
    let w0 = o1 - o2;
    let (a, b, c, d, e) = (d1.dot(&d1), d1.dot(&d2), d2.dot(&d2), d1.dot(&w0), d2.dot(&w0));
    let den = a * c - b * b;
    if den.abs() <= f64::EPSILON {
        return None;
    }
    let (s, t) = ((b * e - c * d) / den, (a * e - b * d) / den);
    if s <= 0.0 || t <= 0.0 {
        return None;
    }
    let (p1, p2) = (o1 + d1 * s, o2 + d2 * t);
    let centre = (p1 + p2) / 2.0;
    let radius =
        ((centre - o1).norm() * left.half_angle.sin() + (centre - o2).norm() * right.half_angle.sin()) / 2.0;
    Some(Sphere {
        centre_m: [centre.x, centre.y, centre.z],
        radius_m: radius,
    })
}

/// How a sphere is fitted to the rim points of both views around a first estimate ([`fit_sphere_to_rims`]).
/// The defaults were chosen on simulated pairs of seeds 7 and 11 at 0.3 m, by the 90th percentile of the
/// paired fruit's centre error (the median stayed at 0.1–0.3 mm for every setting tried): first windows of 6,
/// 8, 12 and 16 px, inlier distances of 1.0, 1.5 and 2.5 px, at least 4, 6, 8 or 16 inliers per view, edges
/// of at least 0, 10, 20 or 40.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RimFitParams {
    /// Rim points searched per view, evenly spaced around the predicted silhouette.
    pub rays: usize,
    /// Search windows, pixels either side of the predicted silhouette, one per round: the first covers the
    /// first estimate's error (one rim and a box were 3–11 mm off, median per seed, on the simulated pairs;
    /// 10 mm of depth at 0.3 m is 5.5 px of disparity), the later ones follow the fit in.
    pub windows_px: [f32; 3],
    /// A rim point farther than this from the fitted sphere's silhouette is an outlier, pixels.
    pub inlier_px: f64,
    /// Inliers each view must keep: the depth comes from the two views' rims together, so each view must
    /// see a stretch of its rim (6 of 64 points: 34° of arc).
    pub min_inliers_per_view: usize,
    /// Weakest colour edge taken for a rim point: RGB distance between samples [`FIT_STEP_PX`] apart. 10 is
    /// about the most that the simulator's sensor noise (peak ±3 levels per channel) can make between two
    /// samples, √3 · 6 ≈ 10.4, so a flat stretch (a leaf over the rim) gives no point.
    pub min_change: f32,
}

/// Gauss–Newton steps per round: three to halve the inlier distance from the 12 px window to 1.5 px, and five
/// more at that distance (a round ends early once a step moves the sphere by less than 0.1 µm).
const GAUSS_NEWTON_STEPS: usize = 8;

/// Step along a search line of [`fit_sphere_to_rims`], pixels: half a pixel, as [`RimParams::step_px`], so
/// that the parabola fit has three samples across an edge.
const FIT_STEP_PX: f32 = 0.5;

impl Default for RimFitParams {
    fn default() -> Self {
        Self {
            rays: 64,
            windows_px: [12.0, 4.0, 2.5],
            inlier_px: 1.5,
            min_inliers_per_view: 6,
            min_change: 10.0,
        }
    }
}

/// A rim point found in one view: the view (0 left, 1 right), its camera centre (on the x axis) and the
/// unit ray through it.
pub(crate) type RimRay = (usize, f64, Vector3<f64>);

/// Rim points of `sphere` seen in `view` from a camera at `cam_x`: its predicted silhouette's points moved
/// onto the image's edges ([`rim_rays_along`]).
fn rim_rays_near(
    rgb: &RgbImage,
    k: &Intrinsics,
    sphere: &Sphere,
    (view, cam_x): (usize, f64),
    params: &RimFitParams,
    window: f32,
) -> Vec<RimRay> {
    let v = Vector3::new(sphere.centre_m[0] - cam_x, sphere.centre_m[1], sphere.centre_m[2]);
    let dist = v.norm();
    if v.z <= 0.0 || sphere.radius_m <= 0.0 || sphere.radius_m >= dist {
        return Vec::new();
    }
    let axis = v / dist;
    let sin = sphere.radius_m / dist;
    let cos = (1.0 - sin * sin).sqrt();
    let e1 = Vector3::y().cross(&axis).normalize();
    let e2 = axis.cross(&e1);
    let silhouette: Vec<Vector3<f64>> = (0..params.rays)
        .map(|i| {
            let phi = std::f64::consts::TAU * i as f64 / params.rays as f64;
            axis * cos + (e1 * phi.cos() + e2 * phi.sin()) * sin
        })
        .collect();
    rim_rays_along(
        rgb,
        k,
        (view, cam_x),
        &axis,
        &silhouette,
        params.min_change,
        window,
    )
}

/// Rim points seen in `view` from a camera at `cam_x` near a predicted silhouette (rays from the camera):
/// each point moved onto the strongest colour edge within `window` pixels along the line from the projected
/// centre (`centre`, a ray from the camera); points whose edge is weaker than `min_change` (a hidden stretch
/// of rim, behind a uniform leaf) are left out.
pub(crate) fn rim_rays_along(
    rgb: &RgbImage,
    k: &Intrinsics,
    (view, cam_x): (usize, f64),
    centre: &Vector3<f64>,
    silhouette: &[Vector3<f64>],
    min_change: f32,
    window: f32,
) -> Vec<RimRay> {
    let project = |d: &Vector3<f64>| ((k.cx + k.fx * d.x / d.z) as f32, (k.cy + k.fy * d.y / d.z) as f32);
    if centre.z <= 0.0 {
        return Vec::new();
    }
    let (cu, cv) = project(centre);
    let mut out = Vec::with_capacity(silhouette.len());
    for d in silhouette {
        if d.z <= 0.0 {
            continue;
        }
        let (pu, pv) = project(d);
        let (du, dv) = (pu - cu, pv - cv);
        let rho = du.hypot(dv);
        if rho <= window {
            continue;
        }
        let dir = (du / rho, dv / rho);
        let Some((r, change)) = rim_along(rgb, (cu, cv), dir, (rho - window, rho + window), FIT_STEP_PX)
        else {
            continue;
        };
        if change < min_change {
            continue;
        }
        let (u, v) = (f64::from(cu + r * dir.0), f64::from(cv + r * dir.1));
        out.push((
            view,
            cam_x,
            Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalize(),
        ));
    }
    out
}

/// Distance of the tangent ray `(cam_x, r)` from the sphere `(c, radius)`'s surface, in pixels at the
/// sphere's distance, and its gradient in `(c, radius)`.
fn rim_residual(
    k: &Intrinsics,
    (_, cam_x, r): &RimRay,
    c: &Vector3<f64>,
    radius: f64,
) -> (f64, Vector4<f64>) {
    let v = c - Vector3::new(*cam_x, 0.0, 0.0);
    let w = v.cross(r);
    let (off, scale) = (w.norm(), k.fx / v.norm());
    let g = r.cross(&w) / off.max(f64::EPSILON);
    (
        scale * (off - radius),
        Vector4::new(scale * g.x, scale * g.y, scale * g.z, -scale),
    )
}

/// The sphere that the rims of both rectified views touch, fitted around a first estimate `start` (from
/// [`sphere_from_cones`] or from boxes): a fruit's box in one view, or both, may cover only its visible
/// part, but every visible stretch of its rim is still a tangent ray of the sphere, in either view.
///
/// Steps, one round per search window:
/// 1. predict the sphere's silhouette in each view and move `rays` points of it onto the strongest colour
///    edge within the window;
/// 2. fit centre and radius to all rim rays of both views by Gauss–Newton on the ray-to-sphere distance,
///    keeping the rays near the fit: within the window at first, then within half as much at each step,
///    down to `inlier_px`.
///
/// Returns `None` when either view keeps fewer than `min_inliers_per_view` rim points, or the fit diverges.
#[must_use]
pub fn fit_sphere_to_rims(
    (left, right): (&RgbImage, &RgbImage),
    k: &Intrinsics,
    baseline_m: f64,
    start: &Sphere,
    params: &RimFitParams,
) -> Option<Sphere> {
    let mut sphere = *start;
    for &window in &params.windows_px {
        // 1. Rim rays around the current sphere, left then right.
        let mut rays = rim_rays_near(left, k, &sphere, (0, 0.0), params, window);
        rays.extend(rim_rays_near(right, k, &sphere, (1, baseline_m), params, window));
        // 2. Gauss–Newton on the inliers of the current fit, the inlier distance halving from the window's
        // width down to `inlier_px`.
        let (mut c, mut radius) = (Vector3::from(sphere.centre_m), sphere.radius_m);
        let mut tolerance = f64::from(window);
        for _ in 0..GAUSS_NEWTON_STEPS {
            let (mut jtj, mut jtr) = (Matrix4::<f64>::zeros(), Vector4::<f64>::zeros());
            let mut kept = [0usize; 2];
            for ray in &rays {
                let (res, grad) = rim_residual(k, ray, &c, radius);
                if res.abs() <= tolerance {
                    jtj += grad * grad.transpose();
                    jtr += grad * res;
                    kept[ray.0] += 1;
                }
            }
            if kept.iter().any(|&n| n < params.min_inliers_per_view) {
                return None;
            }
            let step = jtj.try_inverse()? * jtr;
            c -= step.xyz();
            radius -= step.w;
            if !(c.z > 0.0 && radius > 0.0 && c.iter().all(|x| x.is_finite())) {
                return None;
            }
            if step.norm() < 1e-7 && tolerance <= params.inlier_px {
                break;
            }
            tolerance = (tolerance / 2.0).max(params.inlier_px);
        }
        sphere = Sphere {
            centre_m: [c.x, c.y, c.z],
            radius_m: radius,
        };
    }
    Some(sphere)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ray-traced view of a shaded sphere before a striped background, from a camera at `cam_x`, with a
    /// flat leaf over the pixels `leaf` says.
    fn render(
        k: &Intrinsics,
        (centre, radius): ([f64; 3], f64),
        cam_x: f64,
        leaf: impl Fn(u32, u32) -> bool,
    ) -> RgbImage {
        crate::testkit::render(k, (centre, &(Matrix3::identity() / radius)), cam_x, leaf)
    }

    /// The silhouette's bounding box, loosened by a few pixels as a detector's would be.
    fn loose_box(k: &Intrinsics, centre: [f64; 3], radius: f64, cam_x: f64, slack: f32) -> BBox {
        let x = centre[0] - cam_x;
        let d = x.hypot(centre[2]);
        let (a, h) = (x.atan2(centre[2]), (radius / d).asin());
        let dy = centre[1].hypot(centre[2]);
        let (ay, hy) = (centre[1].atan2(centre[2]), (radius / dy).asin());
        BBox::new(
            (k.cx + k.fx * (a - h).tan()) as f32 - slack,
            (k.cy + k.fy * (ay - hy).tan()) as f32 + slack,
            (k.cx + k.fx * (a + h).tan()) as f32 + slack,
            (k.cy + k.fy * (ay + hy).tan()) as f32 - slack,
        )
    }

    /// `s` is within 1 mm of `centre` and 0.5 mm of `radius`.
    fn assert_near(s: &Sphere, centre: [f64; 3], radius: f64) {
        let err = (0..3)
            .map(|i| (s.centre_m[i] - centre[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(err < 1e-3, "{centre:?}: {:?}, error {err}", s.centre_m);
        assert!((s.radius_m - radius).abs() < 5e-4, "{}", s.radius_m);
    }

    #[test]
    fn rims_in_both_views_give_the_sphere_within_a_millimetre() {
        let k = Intrinsics::new(640, 360, 412.0, 412.0, 319.5, 179.5);
        let baseline = 0.06;
        for (centre, radius) in [([0.02, 0.01, 0.3], 0.03), ([0.1, -0.06, 0.28], 0.027)] {
            let (left, right) = (
                render(&k, (centre, radius), 0.0, |_, _| false),
                render(&k, (centre, radius), baseline, |_, _| false),
            );
            let params = RimParams::default();
            // Boxes 3 px off on every side: the rim search must still find the silhouette.
            let lc = rim_cone(&left, &k, &loose_box(&k, centre, radius, 0.0, 3.0), &params).unwrap();
            let rc = rim_cone(
                &right,
                &k,
                &loose_box(&k, centre, radius, baseline, -3.0),
                &params,
            )
            .unwrap();
            // Half-pixel rim positions at 412 px: a pixel of disparity is 3.6 mm of depth here.
            assert_near(&sphere_from_cones(&lc, &rc, baseline).unwrap(), centre, radius);
        }
    }

    #[test]
    fn rims_half_hidden_in_each_view_still_give_the_sphere() {
        let k = Intrinsics::new(640, 360, 412.0, 412.0, 319.5, 179.5);
        let (baseline, centre, radius) = (0.06, [0.04, 0.0, 0.3], 0.03);
        // A leaf in front of the fruit's right half in the left view and of its lower half in the right one:
        // neither view has a box or a whole rim of the fruit.
        let u0 = (k.cx + k.fx * centre[0] / centre[2]) as u32;
        let v0 = k.cy as u32;
        let left = render(&k, (centre, radius), 0.0, |u, _| u >= u0);
        let right = render(&k, (centre, radius), baseline, |_, v| v >= v0);
        // The first estimate: 8 mm too far, 4 mm aside, 3 mm too large (one rim and a box do about this).
        let start = Sphere {
            centre_m: [centre[0] + 0.004, centre[1], centre[2] + 0.008],
            radius_m: radius + 0.003,
        };
        let s = fit_sphere_to_rims((&left, &right), &k, baseline, &start, &RimFitParams::default()).unwrap();
        assert_near(&s, centre, radius);
        // A fruit wholly hidden in one view has no depth from its rims: refused.
        let hidden = render(&k, (centre, radius), baseline, |_, _| true);
        assert!(
            fit_sphere_to_rims((&left, &hidden), &k, baseline, &start, &RimFitParams::default()).is_none()
        );
    }
}
