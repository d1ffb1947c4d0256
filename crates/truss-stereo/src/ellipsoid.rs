//! A fruit's ellipsoid from its rims in both views. Tomatoes are oblate (vertical / transverse diameter
//! 0.8–1.0) and their axes tilt, so a sphere fitted to the visible stretches of an elliptic silhouette sits
//! where those stretches bend like a circle: in each view by a different amount where the views see
//! different stretches, which is a disparity error. An ellipsoid has the silhouette's shape, so every
//! stretch of rim agrees with it.
//!
//! The fit's ellipsoid has one principal axis along the line of sight to its centre; across it, its shape
//! is any symmetric 2×2 matrix (the silhouette's ellipse, with no angle that a round silhouette leaves
//! unseen), and along it its extent is the larger of the two across (a fruit's equatorial radius: an oblate
//! fruit's axis tilted toward the camera shows a silhouette as round as a shorter polar radius would, and
//! its extent along the line of sight stays near the equatorial radius). The extent along the line of sight
//! moves the silhouette only through the contour's depth, a second-order effect: with the mean of the two
//! radii instead, the test fruit below came out 0.6 mm too near without its leaves and 1.2 mm with them.

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector3};
use truss_core::{Intrinsics, RgbImage};

use crate::Sphere;
use crate::rim::{RimFitParams, RimRay, rim_rays_along};

/// Parameters of the fit: centre x, y, z, then the shape across the line of sight (across-across,
/// across-up, up-up), metres.
type Params = SVector<f64, 6>;

/// Gauss–Newton steps per round: three to halve the inlier distance from the first window to the last, then
/// up to seven at that distance (not tuned; a round ends early once a step moves the fit by less than
/// 0.1 µm).
const STEPS: usize = 10;

/// Damping of a step, relative to the diagonal of JᵀJ (Levenberg–Marquardt's, kept fixed): it keeps a
/// direction the rims hardly see from taking a long step.
const DAMPING: f64 = 1e-3;

/// Finite-difference step of the Jacobian, metres (10 µm): far below the inlier distance (1.5 px is about
/// 0.5 mm at 0.3 m), far above the residuals' rounding.
const DIFF_STEP_M: f64 = 1e-5;

/// Smallest ratio of the fitted radii across the line of sight: the fruit's own 0.8–1.0, widened for noise;
/// flatter, the fit has followed something else.
const MIN_RATIO: f64 = 0.7;

/// Largest move of the centre away from the sphere it starts from, as a share of the sphere's radius: the
/// sphere fitted to an oblate fruit's rims can be 1–2 cm too near or too far (a disparity error where the
/// views see different stretches of rim), so a tight limit refuses the fits that matter (a quarter radius
/// left seed 9's paired median at 1.84 mm, against 1.04 mm without a limit, with a first version of this
/// fit); one radius gave the same fits as no limit on seeds 7, 9 and 11. Beyond one radius the fit has left
/// the fruit.
const MAX_SHIFT_SHARE: f64 = 1.0;

/// An ellipsoid with one principal axis along the line of sight from the left camera to its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ellipsoid {
    /// Centre.
    centre_m: [f64; 3],
    /// Its `A^(-1/2)` across the line of sight in the frame (across, up) of [`Ellipsoid::frame`]:
    /// across-across, across-up, up-up.
    shape_m: [f64; 3],
}

impl Ellipsoid {
    fn from_params(p: &Params) -> Self {
        Self {
            centre_m: [p[0], p[1], p[2]],
            shape_m: [p[3], p[4], p[5]],
        }
    }

    fn params(&self) -> Params {
        let (c, s) = (self.centre_m, self.shape_m);
        Params::from([c[0], c[1], c[2], s[0], s[1], s[2]])
    }

    /// Unit vectors across the line of sight (toward the image's right), up it, and along it.
    fn frame(&self) -> [Vector3<f64>; 3] {
        let sight = Vector3::from(self.centre_m).normalize();
        let across = Vector3::y().cross(&sight).normalize();
        [across, sight.cross(&across), sight]
    }

    /// The radii across the line of sight, smaller first.
    fn radii(&self) -> (f64, f64) {
        let s = self.shape_m;
        let e = Matrix2::new(s[0], s[1], s[1], s[2]).symmetric_eigenvalues();
        (e[0].min(e[1]), e[0].max(e[1]))
    }

    /// `A^(1/2)` and `A^(-1/2)` of the ellipsoid's quadric `(x - c)ᵀ A (x - c) = 1`; `None` unless both
    /// radii across the line of sight are positive.
    fn roots(&self) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
        let (small, depth) = self.radii();
        if small <= 0.0 {
            return None;
        }
        let [x, y, z] = self.frame();
        let s = self.shape_m;
        let m = Matrix2::new(s[0], s[1], s[1], s[2]);
        let inv = m.try_inverse()?;
        let build = |m: &Matrix2<f64>, d: f64| {
            x * x.transpose() * m[(0, 0)]
                + (x * y.transpose() + y * x.transpose()) * m[(0, 1)]
                + y * y.transpose() * m[(1, 1)]
                + z * z.transpose() * d
        };
        Some((build(&inv, 1.0 / depth), build(&m, depth)))
    }

    /// `n` points of the silhouette seen from `camera`, as unit rays from it; empty when the camera is
    /// inside or the shape is degenerate.
    fn silhouette(&self, camera: &Vector3<f64>, n: usize) -> Vec<Vector3<f64>> {
        let Some((root, inverse)) = self.roots() else {
            return Vec::new();
        };
        let c = Vector3::from(self.centre_m);
        let w = root * (camera - c);
        let d2 = w.norm_squared();
        if d2 <= 1.0 {
            return Vec::new();
        }
        // On the unit sphere the contour seen from `w` is the circle at `w / |w|²` of radius
        // `sqrt(1 - 1 / |w|²)` across `w`.
        let n_hat = w / d2.sqrt();
        let e1 = n_hat
            .cross(&Vector3::x())
            .try_normalize(1e-9)
            .unwrap_or_else(|| n_hat.cross(&Vector3::y()).normalize());
        let e2 = n_hat.cross(&e1);
        let (base, radius) = (w / d2, (1.0 - 1.0 / d2).sqrt());
        (0..n)
            .map(|i| {
                let phi = std::f64::consts::TAU * i as f64 / n as f64;
                let y = base + (e1 * phi.cos() + e2 * phi.sin()) * radius;
                (c + inverse * y - camera).normalize()
            })
            .collect()
    }
}

/// Distances of the `rays` (view, camera x, unit ray) from `ellipsoid`'s surface, in pixels at the centre's
/// distance: in the coordinates where the ellipsoid is the unit sphere, each ray's distance from the origin,
/// less one, scaled back to metres in the direction of its nearest point. `None` for a degenerate shape.
fn residuals(k: &Intrinsics, ellipsoid: &Ellipsoid, rays: &[RimRay]) -> Option<Vec<f64>> {
    let (root, inverse) = ellipsoid.roots()?;
    let c = Vector3::from(ellipsoid.centre_m);
    let out = rays
        .iter()
        .map(|(_, cam_x, ray)| {
            let v = c - Vector3::new(*cam_x, 0.0, 0.0);
            let w = root * -v;
            let s = root * ray;
            let nearest = w - s * (w.dot(&s) / s.norm_squared());
            let dist = nearest.norm();
            let metres = (inverse * nearest / dist.max(f64::EPSILON)).norm();
            (dist - 1.0) * metres * k.fx / v.norm()
        })
        .collect();
    Some(out)
}

/// Rim points of `ellipsoid` seen in `view` from a camera at `cam_x`: its predicted silhouette's points moved
/// onto the image's edges, as [`crate::fit_sphere_to_rims`] does for a sphere.
fn rim_rays_near(
    rgb: &RgbImage,
    k: &Intrinsics,
    ellipsoid: &Ellipsoid,
    (view, cam_x): (usize, f64),
    params: &RimFitParams,
    window: f32,
) -> Vec<RimRay> {
    let camera = Vector3::new(cam_x, 0.0, 0.0);
    let centre = Vector3::from(ellipsoid.centre_m) - camera;
    let silhouette = ellipsoid.silhouette(&camera, params.rays);
    rim_rays_along(
        rgb,
        k,
        (view, cam_x),
        &centre,
        &silhouette,
        params.min_change,
        window,
    )
}

/// The ellipsoid (module doc) that the rims of both rectified views touch, fitted around the sphere `start`
/// (from [`crate::fit_sphere_to_rims`]); returned as the sphere of its centre and larger radius across the
/// line of sight (a fruit's equatorial one).
///
/// Steps, one round per search window of `params`:
/// 1. predict the ellipsoid's silhouette in each view and move `rays` points of it onto the strongest colour
///    edge within the window;
/// 2. fit centre and shape to all rim rays of both views by Gauss–Newton with a fixed damping
///    ([`DAMPING`]) on the ray-to-surface distance, keeping the rays near the fit: within the window at
///    first, then within half as much at each step, down to `inlier_px`.
///
/// Returns `None` when either view keeps fewer than `min_inliers_per_view` rim points, the fit diverges, its
/// radii's ratio is below [`MIN_RATIO`] or its centre left the sphere by more than [`MAX_SHIFT_SHARE`].
#[must_use]
pub fn fit_ellipsoid_to_rims(
    (left, right): (&RgbImage, &RgbImage),
    k: &Intrinsics,
    baseline_m: f64,
    start: &Sphere,
    params: &RimFitParams,
) -> Option<Sphere> {
    let mut fit = Ellipsoid {
        centre_m: start.centre_m,
        shape_m: [start.radius_m, 0.0, start.radius_m],
    };
    for &window in &params.windows_px {
        // 1. Rim rays around the current fit, left then right.
        let mut rays = rim_rays_near(left, k, &fit, (0, 0.0), params, window);
        rays.extend(rim_rays_near(right, k, &fit, (1, baseline_m), params, window));
        // 2. Damped Gauss–Newton on the inliers of the current fit.
        let mut p = fit.params();
        let mut tolerance = f64::from(window);
        for _ in 0..STEPS {
            let res = residuals(k, &Ellipsoid::from_params(&p), &rays)?;
            let inliers: Vec<usize> = (0..rays.len()).filter(|&i| res[i].abs() <= tolerance).collect();
            let kept = |view: usize| inliers.iter().filter(|&&i| rays[i].0 == view).count();
            if kept(0) < params.min_inliers_per_view || kept(1) < params.min_inliers_per_view {
                return None;
            }
            let near: Vec<RimRay> = inliers.iter().map(|&i| rays[i]).collect();
            // The Jacobian by central differences, one parameter at a time over all inliers.
            let h = DIFF_STEP_M;
            let columns = (0..6)
                .map(|j| {
                    let (mut hi, mut lo) = (p, p);
                    hi[j] += h;
                    lo[j] -= h;
                    let a = residuals(k, &Ellipsoid::from_params(&hi), &near)?;
                    let b = residuals(k, &Ellipsoid::from_params(&lo), &near)?;
                    Some(a.iter().zip(&b).map(|(a, b)| (a - b) / (2.0 * h)).collect())
                })
                .collect::<Option<Vec<Vec<f64>>>>()?;
            let (mut jtj, mut jtr) = (SMatrix::<f64, 6, 6>::zeros(), Params::zeros());
            for (n, &i) in inliers.iter().enumerate() {
                let grad = Params::from_fn(|j, _| columns[j][n]);
                jtj += grad * grad.transpose();
                jtr += grad * res[i];
            }
            let mut damped = jtj;
            for i in 0..6 {
                damped[(i, i)] += DAMPING * jtj[(i, i)].max(f64::EPSILON);
            }
            let step = damped.try_inverse()? * jtr;
            p -= step;
            if !(p[2] > 0.0 && p.iter().all(|x| x.is_finite())) {
                return None;
            }
            if step.norm() < 1e-7 && tolerance <= params.inlier_px {
                break;
            }
            tolerance = (tolerance / 2.0).max(params.inlier_px);
        }
        fit = Ellipsoid::from_params(&p);
    }
    let (small, large) = fit.radii();
    let shift = (Vector3::from(fit.centre_m) - Vector3::from(start.centre_m)).norm();
    let round_enough = small > MIN_RATIO * large && small.is_finite();
    if !round_enough || shift > MAX_SHIFT_SHARE * start.radius_m {
        return None;
    }
    Some(Sphere {
        centre_m: fit.centre_m,
        radius_m: large,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit_sphere_to_rims;

    /// An oblate fruit (polar / equatorial 0.8) whose axis leans 25° to the image's right and 20° toward
    /// the camera.
    fn fruit() -> ([f64; 3], f64, f64, Vector3<f64>) {
        let (lean, toward) = (25f64.to_radians(), 20f64.to_radians());
        let axis = Vector3::new(lean.sin(), -lean.cos() * toward.cos(), -lean.cos() * toward.sin());
        ([0.03, 0.01, 0.3], 0.03, 0.024, axis.normalize())
    }

    /// A view of the fruit of [`fruit`] from a camera at `cam_x`, with a leaf over the pixels `leaf` says.
    fn render(k: &Intrinsics, cam_x: f64, leaf: impl Fn(u32, u32) -> bool) -> RgbImage {
        let (centre, e, p, a) = fruit();
        let along = a * a.transpose();
        let root = (Matrix3::identity() - along) / e + along / p;
        crate::testkit::render(k, (centre, &root), cam_x, leaf)
    }

    fn error_mm(s: &Sphere, centre: [f64; 3]) -> f64 {
        1000.0 * (Vector3::from(s.centre_m) - Vector3::from(centre)).norm()
    }

    #[test]
    fn a_tilted_oblate_fruit_half_hidden_differently_in_each_view_is_found_within_a_millimetre() {
        let k = Intrinsics::new(640, 360, 412.0, 412.0, 319.5, 179.5);
        let baseline = 0.06;
        let (centre, e, _, _) = fruit();
        let (u0, v0) = (
            (k.cx + k.fx * centre[0] / centre[2]) as u32,
            (k.cy + k.fy * centre[1] / centre[2]) as u32,
        );
        // A leaf over the fruit's right half in the left view and over its lower half in the right one:
        // each view shows a different stretch of the elliptic rim.
        let left = render(&k, 0.0, |u, _| u > u0);
        let right = render(&k, baseline, |_, v| v > v0);
        let start = Sphere {
            centre_m: [centre[0] + 0.003, centre[1], centre[2] + 0.006],
            radius_m: 0.028,
        };
        let params = RimFitParams::default();
        let sphere = fit_sphere_to_rims((&left, &right), &k, baseline, &start, &params).unwrap();
        let ellipsoid = fit_ellipsoid_to_rims((&left, &right), &k, baseline, &sphere, &params).unwrap();
        let (by_sphere, by_ellipsoid) = (error_mm(&sphere, centre), error_mm(&ellipsoid, centre));
        assert!(
            by_ellipsoid < 1.0,
            "ellipsoid {by_ellipsoid} mm (sphere {by_sphere} mm)"
        );
        assert!((ellipsoid.radius_m - e).abs() < 5e-4, "{}", ellipsoid.radius_m);
        // The sphere through the same rims is off by the fruit's departure from a sphere.
        assert!(
            by_sphere > 2.0 * by_ellipsoid,
            "sphere {by_sphere} mm, ellipsoid {by_ellipsoid} mm"
        );
    }

    #[test]
    fn a_fruit_hidden_in_one_view_is_refused() {
        let k = Intrinsics::new(640, 360, 412.0, 412.0, 319.5, 179.5);
        let (centre, ..) = fruit();
        let left = render(&k, 0.0, |_, _| false);
        let right = render(&k, 0.06, |_, _| true);
        let start = Sphere {
            centre_m: centre,
            radius_m: 0.027,
        };
        assert!(fit_ellipsoid_to_rims((&left, &right), &k, 0.06, &start, &RimFitParams::default()).is_none());
    }
}
