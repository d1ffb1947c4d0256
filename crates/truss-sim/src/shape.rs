//! The geometric primitives the renderer draws, their bounds, and exact ray intersections.
//!
//! Every intersection is for a ray from the camera's optical centre (the origin of the camera frame) with an
//! unnormalised direction `rd = (x/z, y/z, 1)`, so the ray parameter of a hit is its depth `z`.

/// How a surface reflects light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Diffuse colour, linear RGB.
    pub albedo: [f32; 3],
    /// Specular strength (scaled by the lighting's).
    pub specular: f32,
    /// Highlight sharpness as a power of two: exponent `2^sharpness`.
    pub sharpness: u8,
}

/// The geometric shapes the renderer draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A sphere.
    Sphere {
        /// Centre.
        center: [f32; 3],
        /// Radius.
        radius: f32,
    },
    /// A spheroid (ellipsoid of revolution; fruit): `|p⊥|² / equatorial² + (p·axis)² / polar² <= 1` for
    /// `p` the offset from the centre and `p⊥` its part across the axis.
    Spheroid {
        /// Centre.
        center: [f32; 3],
        /// Unit axis of revolution (for fruit: from the blossom end to the calyx).
        axis: [f32; 3],
        /// Semi-axis along `axis`.
        polar: f32,
        /// Semi-axis across `axis`.
        equatorial: f32,
    },
    /// The part of a spheroid's surface at or above `min_axial` along its axis (a fruit's calyx disc): the
    /// first hit of a ray with the spheroid, kept only where `(p·axis) >= min_axial`.
    SpheroidCap {
        /// Centre.
        center: [f32; 3],
        /// Unit axis of revolution.
        axis: [f32; 3],
        /// Semi-axis along `axis`.
        polar: f32,
        /// Semi-axis across `axis`.
        equatorial: f32,
        /// Lowest offset along `axis` from the centre that belongs to the cap.
        min_axial: f32,
    },
    /// A cylinder with hemispherical caps (stems, peduncles, pedicels).
    Capsule {
        /// One end.
        a: [f32; 3],
        /// The other end.
        b: [f32; 3],
        /// Radius.
        radius: f32,
    },
    /// A flat, lens-shaped leaflet (leaves, sepals): inside where `|t| <= 1 - s²` in its own axes.
    Leaflet {
        /// Centre.
        center: [f32; 3],
        /// Unit axis along the leaflet, times its half-length.
        along: [f32; 3],
        /// Unit axis across the leaflet, times its half-width.
        across: [f32; 3],
    },
}

/// One thing in the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Its shape, track frame.
    pub shape: Shape,
    /// Its material.
    pub material: Material,
    /// The label written where it is seen.
    pub label: u32,
    /// Axis-aligned bounds, track frame.
    pub bounds: ([f32; 3], [f32; 3]),
}

impl Primitive {
    /// A primitive with its bounds.
    #[must_use]
    pub fn new(shape: Shape, material: Material, label: u32) -> Self {
        Self {
            shape,
            material,
            label,
            bounds: shape.bounds(),
        }
    }
}

pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn scale(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub(crate) fn normalize(a: [f32; 3]) -> [f32; 3] {
    scale(a, 1.0 / dot(a, a).sqrt())
}

pub(crate) fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Half-extents along x, y, z of a spheroid: `sqrt(e² + (p² - e²) a_i²)` per axis (the support of the
/// ellipsoid with shape matrix `e² I + (p² - e²) a aᵀ`).
fn spheroid_half_extent(axis: [f32; 3], polar: f32, equatorial: f32) -> [f32; 3] {
    let (p2, e2) = (polar * polar, equatorial * equatorial);
    axis.map(|a| (e2 + (p2 - e2) * a * a).max(0.0).sqrt())
}

impl Shape {
    /// Axis-aligned bounds of the shape.
    #[must_use]
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let around = |c: [f32; 3], ext: [f32; 3]| {
            (
                std::array::from_fn(|i| c[i] - ext[i]),
                std::array::from_fn(|i| c[i] + ext[i]),
            )
        };
        match *self {
            Self::Sphere { center: c, radius: r } => (c.map(|x| x - r), c.map(|x| x + r)),
            Self::Spheroid {
                center,
                axis,
                polar,
                equatorial,
            }
            | Self::SpheroidCap {
                center,
                axis,
                polar,
                equatorial,
                ..
            } => around(center, spheroid_half_extent(axis, polar, equatorial)),
            Self::Capsule { a, b, radius: r } => (
                std::array::from_fn(|i| a[i].min(b[i]) - r),
                std::array::from_fn(|i| a[i].max(b[i]) + r),
            ),
            Self::Leaflet {
                center: c,
                along: e1,
                across: e2,
            } => around(c, std::array::from_fn(|i| e1[i].abs() + e2[i].abs())),
        }
    }

    /// The shape moved by `offset` (e.g. into a camera frame: minus the camera's position).
    #[must_use]
    pub fn translated(&self, offset: [f32; 3]) -> Self {
        let m = |p: [f32; 3]| [p[0] + offset[0], p[1] + offset[1], p[2] + offset[2]];
        let mut s = *self;
        match &mut s {
            Self::Sphere { center, .. }
            | Self::Spheroid { center, .. }
            | Self::SpheroidCap { center, .. }
            | Self::Leaflet { center, .. } => *center = m(*center),
            Self::Capsule { a, b, .. } => {
                *a = m(*a);
                *b = m(*b);
            }
        }
        s
    }

    /// Depth and unit outward normal (two-sided surfaces: facing the viewer) of the first hit of the ray
    /// `rd = (x/z, y/z, 1)` from the origin with this shape (camera frame), if any.
    #[must_use]
    pub fn hit(&self, rd: [f32; 3]) -> Option<(f32, [f32; 3])> {
        self.hit_z(rd).map(|z| (z, self.normal_at(scale(rd, z), rd)))
    }

    /// Depth of the first hit of the ray `rd = (x/z, y/z, 1)` from the origin with this shape (camera
    /// frame), if any: [`Shape::hit`] without the normal, for depth tests and coverage.
    #[must_use]
    #[inline(always)]
    pub fn hit_z(&self, rd: [f32; 3]) -> Option<f32> {
        match *self {
            Self::Sphere { center, radius } => hit_sphere(rd[0], rd[1], center, radius),
            Self::Spheroid {
                center,
                axis,
                polar,
                equatorial,
            } => hit_spheroid(rd, center, axis, polar, equatorial).map(|(z, _)| z),
            Self::SpheroidCap {
                center,
                axis,
                polar,
                equatorial,
                min_axial,
            } => hit_spheroid(rd, center, axis, polar, equatorial)
                .map(|(z, _)| z)
                .filter(|&z| dot(sub(scale(rd, z), center), axis) >= min_axial),
            Self::Capsule { a, b, radius } => hit_capsule(rd, a, b, radius).map(|(z, _)| z),
            Self::Leaflet {
                center,
                along,
                across,
            } => hit_leaflet(rd, center, along, across, cross(along, across)),
        }
    }

    /// Unit outward normal at the surface point `p` (camera frame) seen along `rd`; a leaflet's faces the
    /// viewer.
    #[must_use]
    pub fn normal_at(&self, p: [f32; 3], rd: [f32; 3]) -> [f32; 3] {
        match *self {
            Self::Sphere { center, radius } => scale(sub(p, center), 1.0 / radius),
            Self::Spheroid {
                center,
                axis,
                polar,
                equatorial,
            }
            | Self::SpheroidCap {
                center,
                axis,
                polar,
                equatorial,
                ..
            } => {
                let inv_e2 = 1.0 / (equatorial * equatorial);
                let k = 1.0 / (polar * polar) - inv_e2;
                let w = sub(p, center);
                let wa = dot(w, axis);
                normalize(std::array::from_fn(|i| w[i] * inv_e2 + k * wa * axis[i]))
            }
            Self::Capsule { a, b, .. } => {
                let ba = sub(b, a);
                let t = (dot(sub(p, a), ba) / dot(ba, ba).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
                normalize(sub(p, [a[0] + ba[0] * t, a[1] + ba[1] * t, a[2] + ba[2] * t]))
            }
            Self::Leaflet { along, across, .. } => {
                let n = normalize(cross(along, across));
                if dot(n, rd) > 0.0 { scale(n, -1.0) } else { n }
            }
        }
    }
}

/// A shape with the per-primitive parts of its ray test computed once, for the many rays of one view
/// (camera frame). Spheroids (most of a frame's pixels) skip every division and root until a ray is known
/// to hit.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Prepared {
    /// A spheroid or cap: `A t² - 2 B t + C = 0` with `A = rd·rd / e² + k (rd·a)²`,
    /// `B = rd·c / e² + k (rd·a)(c·a)` and the constant `C` (see [`hit_spheroid`]).
    Spheroid {
        /// Centre.
        c: [f32; 3],
        /// Unit axis.
        axis: [f32; 3],
        /// `1 / e²`.
        inv_e2: f32,
        /// `1 / p² - 1 / e²`.
        k: f32,
        /// `c·a`.
        ca: f32,
        /// `C = c·c / e² + k (c·a)² - 1`.
        cc: f32,
        /// For a cap, the least offset along the axis; `-inf` for a whole spheroid.
        min_axial: f32,
    },
    /// A leaflet with its plane normal (unnormalised).
    Leaflet {
        /// Centre.
        c: [f32; 3],
        /// Half-length axis.
        e1: [f32; 3],
        /// Half-width axis.
        e2: [f32; 3],
        /// `e1 × e2`.
        n: [f32; 3],
    },
    /// Any other shape, tested as it is.
    Plain(Shape),
}

impl Prepared {
    /// Prepares a camera-frame shape.
    pub(crate) fn new(shape: Shape) -> Self {
        let spheroid = |c: [f32; 3], axis: [f32; 3], p: f32, e: f32, min_axial: f32| {
            let inv_e2 = 1.0 / (e * e);
            let k = 1.0 / (p * p) - inv_e2;
            let ca = dot(c, axis);
            Self::Spheroid {
                c,
                axis,
                inv_e2,
                k,
                ca,
                cc: dot(c, c) * inv_e2 + k * ca * ca - 1.0,
                min_axial,
            }
        };
        match shape {
            Shape::Spheroid {
                center,
                axis,
                polar,
                equatorial,
            } => spheroid(center, axis, polar, equatorial, f32::NEG_INFINITY),
            Shape::SpheroidCap {
                center,
                axis,
                polar,
                equatorial,
                min_axial,
            } => spheroid(center, axis, polar, equatorial, min_axial),
            Shape::Leaflet {
                center,
                along,
                across,
            } => Self::Leaflet {
                c: center,
                e1: along,
                e2: across,
                n: cross(along, across),
            },
            other => Self::Plain(other),
        }
    }

    /// Depth of the first hit of the ray `rd = (x/z, y/z, 1)`, as [`Shape::hit_z`].
    #[inline(always)]
    pub(crate) fn hit_z(&self, rd: [f32; 3]) -> Option<f32> {
        match *self {
            Self::Spheroid {
                c,
                axis,
                inv_e2,
                k,
                ca,
                cc,
                min_axial,
            } => {
                let ra = dot(rd, axis);
                let a = dot(rd, rd) * inv_e2 + k * ra * ra;
                let b = dot(rd, c) * inv_e2 + k * ra * ca;
                let disc = b * b - a * cc;
                if disc < 0.0 || a <= 0.0 {
                    return None;
                }
                let t = (b - disc.sqrt()) / a;
                (t > 0.0 && t * ra - ca >= min_axial).then_some(t * rd[2])
            }
            Self::Leaflet { c, e1, e2, n } => hit_leaflet(rd, c, e1, e2, n),
            Self::Plain(s) => s.hit_z(rd),
        }
    }
}

/// Depth `z` of the first hit of the ray `(rx, ry, 1)` with a sphere, if any.
#[inline]
pub(crate) fn hit_sphere(rx: f32, ry: f32, c: [f32; 3], r: f32) -> Option<f32> {
    let a = rx * rx + ry * ry + 1.0;
    let b = rx * c[0] + ry * c[1] + c[2];
    let cc = dot(c, c) - r * r;
    let disc = b * b - a * cc;
    (disc >= 0.0).then(|| (b - disc.sqrt()) / a)
}

/// Depth and unnormalised outward normal of the first hit of the ray `rd` (from the origin) with a
/// spheroid, if any.
///
/// With `w = t rd - c` the offset of the ray point from the centre, the surface is
/// `|w|² / e² + k (w·a)² = 1`, `k = 1/p² - 1/e²`: a quadratic `A t² - 2 B t + C = 0` with
/// `A = rd·rd / e² + k (rd·a)²`, `B = rd·c / e² + k (rd·a)(c·a)`, `C = c·c / e² + k (c·a)² - 1`; the near
/// root is `(B - sqrt(B² - A C)) / A`, and the normal is the gradient `w / e² + k (w·a) a`.
#[inline]
pub(crate) fn hit_spheroid(
    rd: [f32; 3],
    c: [f32; 3],
    axis: [f32; 3],
    polar: f32,
    equatorial: f32,
) -> Option<(f32, [f32; 3])> {
    let inv_e2 = 1.0 / (equatorial * equatorial);
    let k = 1.0 / (polar * polar) - inv_e2;
    let (ra, ca) = (dot(rd, axis), dot(c, axis));
    let a = dot(rd, rd) * inv_e2 + k * ra * ra;
    let b = dot(rd, c) * inv_e2 + k * ra * ca;
    let cc = dot(c, c) * inv_e2 + k * ca * ca - 1.0;
    let disc = b * b - a * cc;
    if disc < 0.0 || a <= 0.0 {
        return None;
    }
    let t = (b - disc.sqrt()) / a;
    if t <= 0.0 {
        return None;
    }
    let w = sub(scale(rd, t), c);
    let wa = dot(w, axis);
    let n = std::array::from_fn(|i| w[i] * inv_e2 + k * wa * axis[i]);
    Some((t * rd[2], n))
}

/// Depth and unnormalised outward normal of the first hit of the ray `(rx, ry, 1)` with a capsule
/// (after Quílez's ray–capsule intersection, for a ray from the origin with an unnormalised direction).
#[inline]
pub(crate) fn hit_capsule(rd: [f32; 3], pa: [f32; 3], pb: [f32; 3], r: f32) -> Option<(f32, [f32; 3])> {
    let ba = sub(pb, pa);
    let oa = scale(pa, -1.0);
    let baba = dot(ba, ba);
    let bard = dot(ba, rd);
    let baoa = dot(ba, oa);
    let rdoa = dot(rd, oa);
    let oaoa = dot(oa, oa);
    let rdrd = dot(rd, rd);
    let a = baba * rdrd - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let c = baba * oaoa - baoa * baoa - r * r * baba;
    let h = b * b - a * c;
    if h < 0.0 || a <= f32::EPSILON * baba * rdrd {
        return None;
    }
    let t = (-b - h.sqrt()) / a;
    let y = baoa + t * bard;
    if y > 0.0 && y < baba {
        let p = scale(rd, t);
        let axis = [
            pa[0] + ba[0] * y / baba,
            pa[1] + ba[1] * y / baba,
            pa[2] + ba[2] * y / baba,
        ];
        return Some((t * rd[2], sub(p, axis)));
    }
    // The caps are spheres at the ends.
    let cap = if y <= 0.0 { pa } else { pb };
    let b = dot(rd, cap);
    let c = dot(cap, cap) - r * r;
    let h = b * b - rdrd * c;
    if h <= 0.0 {
        return None;
    }
    let t = (b - h.sqrt()) / rdrd;
    Some((t * rd[2], sub(scale(rd, t), cap)))
}

/// Depth of a hit of the ray with a lens-shaped leaflet whose plane has normal `n` (any length).
#[inline]
pub(crate) fn hit_leaflet(rd: [f32; 3], c: [f32; 3], e1: [f32; 3], e2: [f32; 3], n: [f32; 3]) -> Option<f32> {
    let denom = dot(n, rd);
    if denom.abs() < 1e-6 {
        return None;
    }
    let t = dot(n, c) / denom;
    let d = sub(scale(rd, t), c);
    let s = dot(d, e1) / dot(e1, e1);
    let q = dot(d, e2) / dot(e2, e2);
    (t > 0.0 && s.abs() <= 1.0 && q.abs() <= 1.0 - s * s).then_some(t * rd[2])
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn spheroid_hit_meets_the_analytic_surface_point() {
        // An oblate spheroid (polar 0.02, equatorial 0.025) at z = 0.4 with its axis tilted 30 degrees in
        // the x-y plane. The ray along the camera axis meets it where the line x = y = 0 first crosses
        // the surface, solved here in f64.
        let (th, p, e) = (30f64.to_radians(), 0.02f64, 0.025f64);
        let axis = [th.sin(), -th.cos(), 0.0];
        let c = [0.004, -0.003, 0.4];
        // Points on the ray (0, 0, z): w = (-cx, -cy, z - cz); w·a = -cx sin + cy cos.
        let wa = -c[0] * axis[0] - c[1] * axis[1];
        let perp_xy2 = c[0] * c[0] + c[1] * c[1] - wa * wa;
        // |w⊥|² = perp_xy2 + (z - cz)², so (z - cz)² = e² (1 - wa²/p²) - perp_xy2.
        let dz = (e * e * (1.0 - wa * wa / (p * p)) - perp_xy2).sqrt();
        let z_exact = c[2] - dz;
        let shape = Shape::Spheroid {
            center: c.map(|x| x as f32),
            axis: axis.map(|x| x as f32),
            polar: p as f32,
            equatorial: e as f32,
        };
        let (z, n) = shape.hit([0.0, 0.0, 1.0]).unwrap();
        assert!((f64::from(z) - z_exact).abs() < 2e-6, "{z} vs {z_exact}");
        // The normal is the normalised gradient w/e² + k (w·a) a at the hit.
        let w = [-c[0], -c[1], z_exact - c[2]];
        let k = 1.0 / (p * p) - 1.0 / (e * e);
        let g: Vec<f64> = (0..3).map(|i| w[i] / (e * e) + k * wa * axis[i]).collect();
        let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        for i in 0..3 {
            assert!(
                (f64::from(n[i]) - g[i] / gn).abs() < 1e-4,
                "normal {n:?} vs {g:?}"
            );
        }
        // A ray just past the equatorial extent misses; bounds hold the whole surface.
        assert!(shape.hit([0.08, 0.0, 1.0]).is_none());
        let (lo, hi) = shape.bounds();
        assert!(lo[2] <= z && hi[2] >= 0.4 + 0.02);
        // The axis-aligned extent along x: sqrt(e² + (p² - e²) sin²).
        let ext = (e * e + (p * p - e * e) * th.sin().powi(2)).sqrt();
        assert!((f64::from(hi[0]) - (c[0] + ext)).abs() < 1e-6);
    }

    #[test]
    fn spheroid_with_equal_radii_is_the_sphere() {
        let c = [0.01, 0.02, 0.5];
        let sphere = Shape::Sphere {
            center: c,
            radius: 0.03,
        };
        let spheroid = Shape::Spheroid {
            center: c,
            axis: [0.0, -1.0, 0.0],
            polar: 0.03,
            equatorial: 0.03,
        };
        for (x, y) in [(0.0, 0.0), (0.05, 0.03), (-0.02, 0.1)] {
            let (a, b) = (sphere.hit([x, y, 1.0]), spheroid.hit([x, y, 1.0]));
            assert_eq!(a.is_some(), b.is_some());
            if let (Some(a), Some(b)) = (a, b) {
                assert!((a.0 - b.0).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn a_cap_keeps_only_its_top() {
        // Axis up (-y): the cap above axial 0.01 is hit from the front near the top, not at the centre.
        let cap = Shape::SpheroidCap {
            center: [0.0, 0.0, 0.5],
            axis: [0.0, -1.0, 0.0],
            polar: 0.02,
            equatorial: 0.025,
            min_axial: 0.01,
        };
        assert!(cap.hit([0.0, 0.0, 1.0]).is_none());
        assert!(cap.hit([0.0, -0.018 / 0.49, 1.0]).is_some());
    }
}
