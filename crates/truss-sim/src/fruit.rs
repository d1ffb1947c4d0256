//! One fruit as picking sees it (seed 001): a slightly oblate spheroid with a growth axis, a calyx (a green
//! disc and sepals at the calyx end), and a pedicel from the calyx through its knuckle (the abscission zone)
//! to the rachis; with the seed's five keypoints and the true cut point.
//!
//! **Keypoints** (seed 001 §III.A, in `truss_core::TomatoKeypoint`'s order; `flip_idx = [1, 0, 2, 4, 3]` for a horizontal flip):
//! 0. `P1`: where the calyx meets the fruit surface, on the image's left — the point of the calyx ring
//!    (the circle of polar angle [`FruitGeometry::calyx_angle_rad`] about the axis) furthest along `-s`;
//! 1. `P2`: the same on the right (`+s`);
//! 2. the bottom: the vertex of the outline opposite the calyx — the point of the fruit's rim (its
//!    silhouette seen from the camera) furthest toward the blossom end (`-axis`);
//! 3. the left vertex of the outline's other axis: the rim point furthest along `-s`;
//! 4. the right vertex: the rim point furthest along `+s`.
//!
//! `s` is the unit vector across the growth axis and the line of sight to the fruit's centre,
//! `axis × (centre - camera)`, signed to point to the image's right (`+x`). The keypoints depend on the
//! camera's position, so they are computed per frame. The seed's `P3 = (P1 + P2) / 2` and its growth
//! vector `q1` from the bottom to `P3` follow from them; the 3D growth vector is [`FruitGeometry::axis`].

use truss_core::TOMATO_KEYPOINTS;
use truss_core::rng::Rng;

use crate::shape::{Material, Shape};

/// Vertical / transverse diameter ratio of a fruit (the issue: 0.8–1.0, slightly oblate like most round
/// truss tomatoes).
pub const POLAR_RATIO: (f64, f64) = (0.8, 1.0);
/// How far a fruit's growth axis turns from the vertical toward its pedicel's direction (0 = upright, 1 =
/// straight along the line from the centre to the rachis): a fruit hangs under its pedicel, but the
/// stiff pedicel keeps the calyx turned up, so halfway.
const GROWTH_TOWARD_PEDICEL: f64 = 0.5;
/// Standard deviation of a truss's common tilt of its fruit's axes, as the tangent of an angle (0.15:
/// about 8.5°): trusses hang at different angles from the stem.
const TRUSS_TILT_SD: f64 = 0.15;
/// Standard deviation of one fruit's own tilt on top of its truss's, as a tangent (0.12: about 7°).
const FRUIT_TILT_SD: f64 = 0.12;
/// Largest angle of a growth axis from the vertical, radians (60°): beyond it a fruit would lie on its side,
/// which the pedicel's stiffness prevents on a hanging truss.
const MAX_TILT_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// Polar angle of the circle where the calyx disc meets the fruit, radians: a disc of 5–7 mm radius on a
/// 5.5 cm fruit (a truss tomato's calyx base is 10–14 mm across).
const CALYX_ANGLE_RAD: (f64, f64) = (0.18, 0.26);
/// Sepals of a calyx (tomato flowers have five or six).
const SEPALS: usize = 5;
/// How far the sepals reach beyond the calyx disc, as polar angle, radians: sepals 8–13 mm long, their tips
/// 13–20 mm from the pedicel.
const SEPAL_REACH_RAD: (f64, f64) = (0.30, 0.50);
/// Half-width of a sepal at its widest, metres.
const SEPAL_HALF_WIDTH_M: f64 = 0.0025;
/// Height of the calyx disc and the sepals above the fruit surface, metres: thin, but clear of the
/// fruit's surface in `f32` depth.
const CALYX_LIFT_M: f64 = 0.0006;
/// Length of the pedicel from the calyx to the knuckle, metres (the abscission zone of a tomato pedicel
/// lies about 1 cm from the calyx).
const PEDICEL_DISTAL_M: (f64, f64) = (0.008, 0.014);
/// Radius of a pedicel, metres (as the simulator's pedicels before the calyx was modelled).
pub const PEDICEL_RADIUS_M: f64 = 0.0015;
/// The knuckle is a thickening of the pedicel: this many times its radius, over a short length.
const KNUCKLE_THICKENING: f64 = 1.5;
/// Half-length of the knuckle's thickening along the pedicel, metres.
const KNUCKLE_HALF_LENGTH_M: f64 = 0.0015;
/// Where the true cut point lies on the pedicel between the calyx (0) and the knuckle (1): the middle,
/// leaving the fruit a short stub that does not puncture its neighbours in the crate.
pub const CUT_SHARE: f64 = 0.5;

/// Colour of the calyx (linear RGB): a fresher green than the stems.
const CALYX: Material = Material {
    albedo: [0.07, 0.24, 0.04],
    specular: 0.1,
    sharpness: 3,
};

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn mul(a: [f64; 3], s: f64) -> [f64; 3] {
    a.map(|x| x * s)
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
/// `a / |a|`, or `None` for a (near) zero vector.
fn unit(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = norm(a);
    (n > 1e-12).then(|| mul(a, 1.0 / n))
}
fn f32s(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// Straight up in the track frame (y points down).
const UP: [f64; 3] = [0.0, -1.0, 0.0];

/// The geometry of one fruit, its calyx and its pedicel, track frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FruitGeometry {
    /// Centre of the spheroid.
    pub center: [f64; 3],
    /// Unit growth axis, from the blossom end to the calyx (the 3D growth vector).
    pub axis: [f64; 3],
    /// Semi-axis along the growth axis (half the "vertical" diameter).
    pub polar_radius_m: f64,
    /// Semi-axis across it (half the transverse diameter, `gt/fruits.csv`'s `diameter_m / 2`).
    pub equatorial_radius_m: f64,
    /// Polar angle from the axis of the circle where the calyx disc meets the fruit, radians.
    pub calyx_angle_rad: f64,
    /// How far the sepals reach beyond that circle, radians of polar angle.
    pub sepal_reach_rad: f64,
    /// Azimuth of the first sepal about the axis, radians (from [`FruitGeometry::basis`]'s first vector).
    pub sepal_azimuth_rad: f64,
    /// The pedicel's centre line: the calyx (the spheroid's pole), the knuckle, the rachis.
    pub pedicel: [[f64; 3]; 3],
}

/// The random draws of one truss's fruit shapes, from their own stream so that the layout of the
/// greenhouse does not depend on them.
#[derive(Debug, Clone, Copy)]
pub struct TrussTilt([f64; 2]);

impl TrussTilt {
    /// Draws a truss's common tilt.
    pub fn draw(rng: &mut Rng) -> Self {
        Self([rng.normal() * TRUSS_TILT_SD, rng.normal() * TRUSS_TILT_SD])
    }
}

impl FruitGeometry {
    /// Grows the fruit of transverse diameter `diameter_m` centred at `center` whose pedicel meets the rachis
    /// at `rachis`: shape ratio, axis tilt, calyx and pedicel drawn from `rng`.
    ///
    /// Steps: 1. the axis, halfway from the vertical toward the rachis, tilted by the truss's and the
    /// fruit's own draws and limited to [`MAX_TILT_RAD`] from the vertical; 2. the spheroid's radii; 3.
    /// the calyx ring and sepals; 4. the pedicel from the pole along the axis to the knuckle, then to the
    /// rachis.
    pub fn grow(
        rng: &mut Rng,
        truss: TrussTilt,
        center: [f64; 3],
        rachis: [f64; 3],
        diameter_m: f64,
    ) -> Self {
        // 1. Axis.
        let toward = unit(sub(rachis, center)).unwrap_or(UP);
        let own = [rng.normal() * FRUIT_TILT_SD, rng.normal() * FRUIT_TILT_SD];
        let tilt = [truss.0[0] + own[0], 0.0, truss.0[1] + own[1]];
        let blended = add(
            mul(UP, 1.0 - GROWTH_TOWARD_PEDICEL),
            mul(toward, GROWTH_TOWARD_PEDICEL),
        );
        let mut axis = unit(add(unit(blended).unwrap_or(UP), tilt)).unwrap_or(UP);
        let angle = dot(axis, UP).clamp(-1.0, 1.0).acos();
        if angle > MAX_TILT_RAD {
            // Turn it back toward the vertical, keeping its azimuth.
            let side = unit([axis[0], 0.0, axis[2]]).unwrap_or([1.0, 0.0, 0.0]);
            axis = add(mul(UP, MAX_TILT_RAD.cos()), mul(side, MAX_TILT_RAD.sin()));
        }
        // 2. Shape.
        let equatorial = diameter_m / 2.0;
        let polar = equatorial * rng.uniform(POLAR_RATIO.0, POLAR_RATIO.1);
        // 3. Calyx.
        let calyx_angle_rad = rng.uniform(CALYX_ANGLE_RAD.0, CALYX_ANGLE_RAD.1);
        let sepal_reach_rad = rng.uniform(SEPAL_REACH_RAD.0, SEPAL_REACH_RAD.1);
        let sepal_azimuth_rad = rng.uniform(0.0, std::f64::consts::TAU);
        // 4. Pedicel.
        let pole = add(center, mul(axis, polar));
        let knuckle = add(
            pole,
            mul(axis, rng.uniform(PEDICEL_DISTAL_M.0, PEDICEL_DISTAL_M.1)),
        );
        Self {
            center,
            axis,
            polar_radius_m: polar,
            equatorial_radius_m: equatorial,
            calyx_angle_rad,
            sepal_reach_rad,
            sepal_azimuth_rad,
            pedicel: [pole, knuckle, rachis],
        }
    }

    /// Two unit vectors across the axis, with the axis a right-handed frame `(e1, e2, axis)`.
    #[must_use]
    pub fn basis(&self) -> ([f64; 3], [f64; 3]) {
        let e1 = unit(cross(self.axis, [0.0, 0.0, 1.0]))
            .or_else(|| unit(cross(self.axis, [1.0, 0.0, 0.0])))
            .unwrap_or([1.0, 0.0, 0.0]);
        (e1, cross(self.axis, e1))
    }

    /// The surface point at polar angle `theta` from the axis and azimuth `phi` (from `basis().0`).
    #[must_use]
    pub fn surface_point(&self, theta: f64, phi: f64) -> [f64; 3] {
        let (e1, e2) = self.basis();
        let radial = add(mul(e1, phi.cos()), mul(e2, phi.sin()));
        add(
            self.center,
            add(
                mul(self.axis, self.polar_radius_m * theta.cos()),
                mul(radial, self.equatorial_radius_m * theta.sin()),
            ),
        )
    }

    /// The calyx: where the pedicel leaves the fruit (the spheroid's pole on the growth axis).
    #[must_use]
    pub fn calyx(&self) -> [f64; 3] {
        self.pedicel[0]
    }

    /// The true cut point: on the pedicel's centre line, [`CUT_SHARE`] of the way from the calyx to the
    /// knuckle.
    #[must_use]
    pub fn cut_point(&self) -> [f64; 3] {
        let [c, k, _] = self.pedicel;
        add(c, mul(sub(k, c), CUT_SHARE))
    }

    /// The spheroid as the renderer draws it.
    #[must_use]
    pub fn shape(&self) -> Shape {
        Shape::Spheroid {
            center: f32s(self.center),
            axis: f32s(self.axis),
            polar: self.polar_radius_m as f32,
            equatorial: self.equatorial_radius_m as f32,
        }
    }

    /// The calyx's and pedicel's primitives: `(shape, material, is_pedicel)`; the calyx is a disc on the
    /// fruit's top and [`SEPALS`] sepals lying on its shoulders, the pedicel two capsules with a thicker
    /// knuckle between them.
    #[must_use]
    pub fn parts(&self, pedicel: Material) -> Vec<(Shape, Material, bool)> {
        let mut out = Vec::with_capacity(SEPALS + 4);
        let lift = CALYX_LIFT_M;
        let (p, e) = (self.polar_radius_m + lift, self.equatorial_radius_m + lift);
        out.push((
            Shape::SpheroidCap {
                center: f32s(self.center),
                axis: f32s(self.axis),
                polar: p as f32,
                equatorial: e as f32,
                min_axial: (p * self.calyx_angle_rad.cos()) as f32,
            },
            CALYX,
            false,
        ));
        let (e1, e2) = self.basis();
        let (t0, t1) = (self.calyx_angle_rad, self.calyx_angle_rad + self.sepal_reach_rad);
        for k in 0..SEPALS {
            let phi = self.sepal_azimuth_rad + std::f64::consts::TAU * k as f64 / SEPALS as f64;
            let (a, b) = (self.surface_point(t0, phi), self.surface_point(t1, phi));
            let mid_theta = 0.5 * (t0 + t1);
            let mid = self.surface_point(mid_theta, phi);
            let radial = add(mul(e1, phi.cos()), mul(e2, phi.sin()));
            // Outward normal at the midpoint: the gradient of the spheroid there.
            let w = sub(mid, self.center);
            let wa = dot(w, self.axis);
            let k2 = 1.0 / self.polar_radius_m.powi(2) - 1.0 / self.equatorial_radius_m.powi(2);
            let normal = unit(add(
                mul(w, 1.0 / self.equatorial_radius_m.powi(2)),
                mul(self.axis, k2 * wa),
            ))
            .unwrap_or(radial);
            let Some(along) = unit(sub(b, a)) else {
                continue;
            };
            let across = cross(normal, along);
            // Flat, tangent to the shoulder at its middle (so clear of the convex fruit everywhere).
            let center = add(mid, mul(normal, lift));
            let shape = Shape::Leaflet {
                center: f32s(center),
                along: f32s(mul(along, 0.5 * norm(sub(b, a)))),
                across: f32s(mul(across, SEPAL_HALF_WIDTH_M)),
            };
            out.push((shape, CALYX, false));
        }
        let [calyx, knuckle, rachis] = self.pedicel;
        let r = PEDICEL_RADIUS_M as f32;
        out.push((
            Shape::Capsule {
                a: f32s(calyx),
                b: f32s(knuckle),
                radius: r,
            },
            pedicel,
            true,
        ));
        out.push((
            Shape::Capsule {
                a: f32s(knuckle),
                b: f32s(rachis),
                radius: r,
            },
            pedicel,
            true,
        ));
        // The knuckle: a short, thicker capsule along the bend's bisector.
        let dir = unit(add(
            unit(sub(knuckle, calyx)).unwrap_or(self.axis),
            unit(sub(rachis, knuckle)).unwrap_or(self.axis),
        ))
        .unwrap_or(self.axis);
        out.push((
            Shape::Capsule {
                a: f32s(sub(knuckle, mul(dir, KNUCKLE_HALF_LENGTH_M))),
                b: f32s(add(knuckle, mul(dir, KNUCKLE_HALF_LENGTH_M))),
                radius: (PEDICEL_RADIUS_M * KNUCKLE_THICKENING) as f32,
            },
            pedicel,
            true,
        ));
        out
    }

    /// The unit vector across the axis and the line of sight from `camera` to the centre, pointing to the
    /// image's right (`+x`); `None` when the camera looks straight along the axis.
    #[must_use]
    pub fn side(&self, camera: [f64; 3]) -> Option<[f64; 3]> {
        let s = unit(cross(self.axis, sub(self.center, camera)))?;
        Some(if s[0] < 0.0 { mul(s, -1.0) } else { s })
    }

    /// The five keypoints (see the module's documentation) seen from a camera at `camera`, track frame;
    /// `None` when the camera is inside the fruit or looks straight along its axis.
    ///
    /// Steps: 1. `s`, across the axis and the line of sight; 2. `P1`, `P2` on the calyx ring along `∓s`;
    /// 3. the rim: in coordinates where the spheroid is the unit sphere (`x = M y`, `M = diag(e, e, p)` in
    /// the frame `(s, axis × s, axis)`), the camera is at `ô = M⁻¹ o` and the rim is the circle
    /// `{|y| = 1, y·ô = 1}`: centre `ô / |ô|²`, radius `sqrt(1 - 1 / |ô|²)`; 4. its points furthest along
    /// `-axis`, `-s` and `+s`, mapped back.
    #[must_use]
    pub fn keypoints(&self, camera: [f64; 3]) -> Option<[[f64; 3]; TOMATO_KEYPOINTS]> {
        // 1. The side vector and the local frame.
        let s = self.side(camera)?;
        let t = cross(self.axis, s);
        let (p, e) = (self.polar_radius_m, self.equatorial_radius_m);
        // 2. The calyx ring's left and right points.
        let (ring_a, ring_r) = (p * self.calyx_angle_rad.cos(), e * self.calyx_angle_rad.sin());
        let ring = add(self.center, mul(self.axis, ring_a));
        let p1 = sub(ring, mul(s, ring_r));
        let p2 = add(ring, mul(s, ring_r));
        // 3. The rim circle in unit-sphere coordinates.
        let o = sub(camera, self.center);
        let o_hat = [dot(o, s) / e, dot(o, t) / e, dot(o, self.axis) / p];
        let r2 = dot(o_hat, o_hat);
        if r2 <= 1.0 {
            return None;
        }
        let n = mul(o_hat, 1.0 / r2.sqrt());
        let centre = mul(o_hat, 1.0 / r2);
        let radius = (1.0 - 1.0 / r2).sqrt();
        // 4. The rim's extreme points along local directions, back in the track frame.
        let extreme = |d: [f64; 3]| {
            let inplane = unit(sub(d, mul(n, dot(d, n))))?;
            let y = add(centre, mul(inplane, radius));
            Some(add(
                self.center,
                add(add(mul(s, e * y[0]), mul(t, e * y[1])), mul(self.axis, p * y[2])),
            ))
        };
        let bottom = extreme([0.0, 0.0, -1.0])?;
        let left = extreme([-1.0, 0.0, 0.0])?;
        let right = extreme([1.0, 0.0, 0.0])?;
        Some([p1, p2, bottom, left, right])
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use truss_core::TOMATO_FLIP_IDX;

    fn upright() -> FruitGeometry {
        FruitGeometry {
            center: [0.0, 0.0, 0.3],
            axis: UP,
            polar_radius_m: 0.024,
            equatorial_radius_m: 0.03,
            calyx_angle_rad: 0.35,
            sepal_reach_rad: 0.5,
            sepal_azimuth_rad: 0.0,
            pedicel: [[0.0, -0.024, 0.3], [0.0, -0.034, 0.3], [0.0, -0.06, 0.3]],
        }
    }

    #[test]
    fn keypoints_lie_on_the_surface_and_rim() {
        let f = upright();
        let cam = [0.0, 0.0, 0.0];
        let k = f.keypoints(cam).unwrap();
        // Every keypoint is on the spheroid: |w⊥|²/e² + (w·a)²/p² = 1.
        for x in k {
            let w = sub(x, f.center);
            let wa = dot(w, f.axis);
            let v =
                (dot(w, w) - wa * wa) / f.equatorial_radius_m.powi(2) + wa * wa / f.polar_radius_m.powi(2);
            assert!((v - 1.0).abs() < 1e-9, "{x:?} off the surface: {v}");
        }
        // Rim points (2..5) have their normal across the line of sight.
        for x in &k[2..] {
            let w = sub(*x, f.center);
            let wa = dot(w, f.axis);
            let g = add(
                mul(w, 1.0 / f.equatorial_radius_m.powi(2)),
                mul(
                    f.axis,
                    wa * (1.0 / f.polar_radius_m.powi(2) - 1.0 / f.equatorial_radius_m.powi(2)),
                ),
            );
            let cos = dot(g, sub(*x, cam)) / (norm(g) * norm(sub(*x, cam)));
            assert!(cos.abs() < 1e-9, "rim point {x:?}: cos {cos}");
        }
        // Upright fruit seen head-on: P1 left of P2, both above the centre; the bottom below it; left / right
        // symmetric, at the height of the centre's tangent plane.
        assert!(k[0][0] < 0.0 && k[1][0] > 0.0 && (k[0][0] + k[1][0]).abs() < 1e-12);
        assert!(k[0][1] < -0.02 && k[2][1] > 0.02);
        assert!(k[3][0] < -0.029 && k[4][0] > 0.029);
        assert!((k[0][0] + 0.03 * 0.35f64.sin()).abs() < 1e-12);
        // Mirroring the camera across x = 0 mirrors the keypoints in the flip order.
        let (a, b) = (
            f.keypoints([0.05, 0.01, 0.0]).unwrap(),
            f.keypoints([-0.05, 0.01, 0.0]).unwrap(),
        );
        for (i, &j) in TOMATO_FLIP_IDX.iter().enumerate() {
            assert!((a[i][0] + b[j][0]).abs() < 1e-12 && (a[i][1] - b[j][1]).abs() < 1e-12);
            assert!((a[i][2] - b[j][2]).abs() < 1e-12);
        }
        // The cut point is halfway from the calyx to the knuckle.
        assert_eq!(f.cut_point(), [0.0, -0.029, 0.3]);
        assert!(f.keypoints(f.center).is_none());
    }
}
