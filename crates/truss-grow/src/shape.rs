//! Shape fits: the seed's least-squares ellipsoid (eq. 1–3), a geometric spheroid that stays an ellipsoid
//! on partial clouds, the reference sphere, and each fit's residual and coverage.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::GrowError;
use crate::lm::{self, LmSettings, Problem};

/// An ellipsoid: centre, semi-axes and their directions (columns of `axes_dir`, unit, orthogonal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    /// Centre.
    pub centre: [f64; 3],
    /// Semi-axes `a, b, c`.
    pub semi_axes: [f64; 3],
    /// Unit direction of each semi-axis, as matrix columns.
    pub axes_dir: Matrix3<f64>,
}

impl Ellipsoid {
    /// Volume `4/3 π a b c` (eq. 3).
    #[must_use]
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.semi_axes.iter().product::<f64>()
    }

    /// Radial distance of `p` to the surface: along the ray from the centre through `p` (positive outside).
    #[must_use]
    pub fn radial_distance(&self, p: &[f64; 3]) -> f64 {
        let w = Vector3::from(*p) - Vector3::from(self.centre);
        let u = self.axes_dir.transpose() * w;
        let s = (0..3)
            .map(|k| (u[k] / self.semi_axes[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        if s <= 0.0 {
            -self.semi_axes.iter().copied().fold(f64::INFINITY, f64::min)
        } else {
            w.norm() * (1.0 - 1.0 / s)
        }
    }

    /// The index of the axis closest to direction `dir` (the fruit's growth axis, say).
    #[must_use]
    pub fn axis_nearest(&self, dir: [f64; 3]) -> usize {
        let d = Vector3::from(dir).normalize();
        (0..3)
            .max_by(|&i, &j| {
                let a = self.axes_dir.column(i).dot(&d).abs();
                let b = self.axes_dir.column(j).dot(&d).abs();
                a.total_cmp(&b)
            })
            .unwrap_or(0)
    }

    /// The index of the most distinct semi-axis (farthest from the mean of the other two): the axis of
    /// symmetry of a near-spheroid.
    #[must_use]
    pub fn distinct_axis(&self) -> usize {
        let s = self.semi_axes;
        (0..3)
            .max_by(|&i, &j| {
                let gap = |k: usize| (s[k] - (s[(k + 1) % 3] + s[(k + 2) % 3]) / 2.0).abs();
                gap(i).total_cmp(&gap(j))
            })
            .unwrap_or(0)
    }
}

/// A fruit's sizes from an ellipsoid and its vertical (growth) axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diameters {
    /// Along the vertical axis (pedicel to blossom end).
    pub vertical: f64,
    /// Of the largest section across it: the mean of the other two full axes.
    pub transverse: f64,
    /// Volume (eq. 3).
    pub volume: f64,
    /// Shape index: vertical / transverse.
    pub shape_index: f64,
}

/// Diameters of `e` taking axis `vertical_axis` as the fruit's vertical one.
#[must_use]
pub fn diameters(e: &Ellipsoid, vertical_axis: usize) -> Diameters {
    let v = 2.0 * e.semi_axes[vertical_axis];
    let t = e.semi_axes[(vertical_axis + 1) % 3] + e.semi_axes[(vertical_axis + 2) % 3];
    Diameters {
        vertical: v,
        transverse: t,
        volume: e.volume(),
        shape_index: v / t,
    }
}

fn check(points: &[[f64; 3]], what: &'static str, need: usize) -> Result<(), GrowError> {
    if points.len() < need {
        return Err(GrowError::TooFewPoints {
            what,
            got: points.len(),
            need,
        });
    }
    if let Some(index) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(GrowError::NotFinite { what, index });
    }
    Ok(())
}

/// Mean and spread (RMS distance from the mean) of a cloud, to fit in well-conditioned coordinates.
fn normaliser(points: &[[f64; 3]]) -> (Vector3<f64>, f64) {
    let n = points.len() as f64;
    let mean = points.iter().fold(Vector3::zeros(), |s, p| s + Vector3::from(*p)) / n;
    let spread = (points
        .iter()
        .map(|p| (Vector3::from(*p) - mean).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    (mean, spread.max(f64::MIN_POSITIVE))
}

/// The seed's least-squares ellipsoid (eq. 1–3): the quadric `A x² + B y² + C z² + 2D xy + 2E xz + 2F yz
/// + 2G x + 2H y + 2I z = 1` by linear least squares (in centred, scaled coordinates), rewritten as
/// `(x − c)ᵀ S (x − c) = d`; the semi-axes are `sqrt(d / λᵢ)` of `S`'s eigenvalues `λᵢ`.
///
/// # Errors
/// Fewer than 9 points, a non-finite coordinate, or a quadric that is not an ellipsoid (common for clouds
/// seen from one side — use [`fit_spheroid`] then).
pub fn fit_ellipsoid_algebraic(points: &[[f64; 3]]) -> Result<Ellipsoid, GrowError> {
    const WHAT: &str = "ellipsoid fit";
    check(points, WHAT, 9)?;
    let (mean, spread) = normaliser(points);
    // 1. Normal equations of the 9-term quadric.
    let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    let mut atb = nalgebra::SVector::<f64, 9>::zeros();
    for p in points {
        let q = (Vector3::from(*p) - mean) / spread;
        let (x, y, z) = (q[0], q[1], q[2]);
        let row = nalgebra::SVector::<f64, 9>::from([
            x * x,
            y * y,
            z * z,
            2.0 * x * y,
            2.0 * x * z,
            2.0 * y * z,
            2.0 * x,
            2.0 * y,
            2.0 * z,
        ]);
        ata += row * row.transpose();
        atb += row;
    }
    let v = ata
        .cholesky()
        .map(|c| c.solve(&atb))
        .ok_or(GrowError::Degenerate {
            what: WHAT,
            why: "points on a plane or a line",
        })?;
    // 2. Centre and right-hand side of (x − c)ᵀ S (x − c) = d.
    let s = Matrix3::new(v[0], v[3], v[4], v[3], v[1], v[5], v[4], v[5], v[2]);
    let g = Vector3::new(v[6], v[7], v[8]);
    let inv = s.try_inverse().ok_or(GrowError::Degenerate {
        what: WHAT,
        why: "singular quadric",
    })?;
    let c = -(inv * g);
    let d = 1.0 + (c.transpose() * s * c)[0];
    // 3. Axes from the eigen-decomposition.
    let eig = SymmetricEigen::new(s);
    if d <= 0.0 || eig.eigenvalues.iter().any(|&l| l <= 0.0) {
        return Err(GrowError::Degenerate {
            what: WHAT,
            why: "the quadric is not an ellipsoid",
        });
    }
    let semi_axes = [0, 1, 2].map(|k| (d / eig.eigenvalues[k]).sqrt() * spread);
    Ok(Ellipsoid {
        centre: (c * spread + mean).into(),
        semi_axes,
        axes_dir: eig.eigenvectors,
    })
}

/// A sphere: centre and radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub centre: [f64; 3],
    /// Radius.
    pub radius: f64,
}

struct SphereProblem<'a>(&'a [[f64; 3]]);

impl Problem for SphereProblem<'_> {
    fn eval(&self, p: &[f64], r: &mut Vec<f64>, jac: &mut Vec<f64>) -> bool {
        r.clear();
        jac.clear();
        for q in self.0 {
            let w = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            let n = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt().max(1e-300);
            r.push(n - p[3]);
            jac.extend_from_slice(&[-w[0] / n, -w[1] / n, -w[2] / n, -1.0]);
        }
        p[3] > 0.0
    }
}

/// The reference sphere: algebraic fit (`|x|² = 2 c·x + k`) refined geometrically (`|x − c| − r`) by LM.
///
/// # Errors
/// Fewer than 4 points, a non-finite coordinate, or coplanar points.
pub fn fit_sphere(points: &[[f64; 3]]) -> Result<Sphere, GrowError> {
    const WHAT: &str = "sphere fit";
    check(points, WHAT, 4)?;
    let (mean, spread) = normaliser(points);
    let mut ata = nalgebra::Matrix4::<f64>::zeros();
    let mut atb = nalgebra::Vector4::<f64>::zeros();
    for p in points {
        let q = (Vector3::from(*p) - mean) / spread;
        let row = nalgebra::Vector4::new(2.0 * q[0], 2.0 * q[1], 2.0 * q[2], 1.0);
        ata += row * row.transpose();
        atb += row * q.norm_squared();
    }
    let v = ata
        .cholesky()
        .map(|c| c.solve(&atb))
        .ok_or(GrowError::Degenerate {
            what: WHAT,
            why: "coplanar points",
        })?;
    let c = Vector3::new(v[0], v[1], v[2]);
    let r2 = v[3] + c.norm_squared();
    if r2 <= 0.0 {
        return Err(GrowError::Degenerate {
            what: WHAT,
            why: "no real sphere",
        });
    }
    let c = c * spread + mean;
    let p0 = [c[0], c[1], c[2], r2.sqrt() * spread];
    let out = lm::minimise(&SphereProblem(points), &p0, LmSettings::default());
    Ok(Sphere {
        centre: [out.params[0], out.params[1], out.params[2]],
        radius: out.params[3],
    })
}

/// A spheroid with its symmetry axis `n` (unit): transverse semi-axis `t`, polar (vertical) semi-axis `v`.
struct SpheroidProblem<'a> {
    points: &'a [[f64; 3]],
    n0: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
}

impl SpheroidProblem<'_> {
    /// Parameters: centre (3), tilt of the axis from `n0` along `e1`, `e2` (2), log t, log v.
    fn axis(&self, p: &[f64]) -> Vector3<f64> {
        (self.n0 + self.e1 * p[3] + self.e2 * p[4]).normalize()
    }

    /// The residuals alone, straight from their definition (the analytic Jacobian's reference).
    #[cfg(test)]
    fn residuals(&self, p: &[f64], r: &mut Vec<f64>) -> bool {
        r.clear();
        let c = Vector3::new(p[0], p[1], p[2]);
        let n = self.axis(p);
        let (t, v) = (p[5].exp(), p[6].exp());
        for q in self.points {
            let w = Vector3::from(*q) - c;
            let h = w.dot(&n);
            let rho = (w - n * h).norm();
            let s = ((rho / t).powi(2) + (h / v).powi(2)).sqrt();
            r.push(if s > 0.0 {
                w.norm() * (1.0 - 1.0 / s)
            } else {
                -t.min(v)
            });
        }
        p[5].is_finite() && p[6].is_finite()
    }

    fn ellipsoid(&self, p: &[f64]) -> Ellipsoid {
        let n = self.axis(p);
        let a = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u = n.cross(&a).normalize();
        let w = n.cross(&u);
        Ellipsoid {
            centre: [p[0], p[1], p[2]],
            semi_axes: [p[5].exp(), p[5].exp(), p[6].exp()],
            axes_dir: Matrix3::from_columns(&[u, w, n]),
        }
    }
}

impl Problem for SpheroidProblem<'_> {
    /// Residuals and their analytic Jacobian. With `w = q − c`, `L = |w|`, `h = w·n`, `α = 1/t²`,
    /// `β = 1/v² − 1/t²`, the spheroid's scaled radius is `s² = α L² + β h²` and the residual `r = L (1 − 1/s)`,
    /// so `∂r = (1 − 1/s) ∂L + L ∂(s²) / (2 s³)`, with `∂(s²)/∂c = −2 (α w + β h n)`,
    /// `∂(s²)/∂tilt = 2 β h (w · ∂n)`, `∂(s²)/∂log t = −2 α (L² − h²)` and `∂(s²)/∂log v = −2 h² / v²`.
    fn eval(&self, p: &[f64], r: &mut Vec<f64>, jac: &mut Vec<f64>) -> bool {
        if !(p[5].is_finite() && p[6].is_finite()) {
            return false;
        }
        r.clear();
        jac.clear();
        let c = Vector3::new(p[0], p[1], p[2]);
        let m = self.n0 + self.e1 * p[3] + self.e2 * p[4];
        let m_norm = m.norm();
        let n = m / m_norm;
        // ∂n/∂p3 and ∂n/∂p4: the tilt directions projected off n, over |m|.
        let dn3 = (self.e1 - n * n.dot(&self.e1)) / m_norm;
        let dn4 = (self.e2 - n * n.dot(&self.e2)) / m_norm;
        let (t, v) = (p[5].exp(), p[6].exp());
        let alpha = 1.0 / (t * t);
        let inv_v2 = 1.0 / (v * v);
        let beta = inv_v2 - alpha;
        for q in self.points {
            let w = Vector3::from(*q) - c;
            let l2 = w.norm_squared();
            let l = l2.sqrt();
            let h = w.dot(&n);
            let s2 = alpha * l2 + beta * h * h;
            if !(s2 > 0.0 && l > 0.0) {
                r.push(-t.min(v));
                jac.extend_from_slice(&[0.0; 7]);
                continue;
            }
            let s = s2.sqrt();
            r.push(l * (1.0 - 1.0 / s));
            let k_l = 1.0 - 1.0 / s;
            let k_s = l / (2.0 * s2 * s);
            // Centre: ∂L/∂c = −w / L, ∂(s²)/∂c = −2 (α w + β h n).
            let dc = -(w * (k_l / l)) - (w * alpha + n * (beta * h)) * (2.0 * k_s);
            let two_bh = 2.0 * beta * h * k_s;
            jac.extend_from_slice(&[
                dc[0],
                dc[1],
                dc[2],
                two_bh * w.dot(&dn3),
                two_bh * w.dot(&dn4),
                -2.0 * alpha * (l2 - h * h).max(0.0) * k_s,
                -2.0 * h * h * inv_v2 * k_s,
            ]);
        }
        true
    }
}

/// The geometric spheroid fit: radial distances to a spheroid (two equal transverse semi-axes, a polar one
/// along the fruit's axis) minimised by LM from `start`, whose axis `start.axes_dir` column `axis` seeds the
/// fruit axis. The result is an ellipsoid by construction, however little of the fruit the cloud shows.
/// The returned ellipsoid has the polar axis last (index 2).
///
/// # Errors
/// Fewer than 7 points or a non-finite coordinate.
pub fn fit_spheroid(points: &[[f64; 3]], start: &Ellipsoid, axis: usize) -> Result<Ellipsoid, GrowError> {
    check(points, "spheroid fit", 7)?;
    let n0 = start.axes_dir.column(axis).into_owned().normalize();
    let a = if n0.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = n0.cross(&a).normalize();
    let e2 = n0.cross(&e1);
    let problem = SpheroidProblem { points, n0, e1, e2 };
    let s = start.semi_axes;
    let t0 = (s[(axis + 1) % 3] + s[(axis + 2) % 3]) / 2.0;
    let c = start.centre;
    let p0 = [c[0], c[1], c[2], 0.0, 0.0, t0.ln(), s[axis].ln()];
    let out = lm::minimise(
        &problem,
        &p0,
        LmSettings {
            max_iterations: 200,
            ftol: 1e-10,
            xtol: 1e-9,
        },
    );
    Ok(problem.ellipsoid(&out.params))
}

/// Rounds of voxel-size refinement in [`even_subsample`]: each rescales the voxel by the square root of
/// the occupied-voxel excess (a surface's voxel count goes as 1 / size²), so two or three land near `max`.
const SUBSAMPLE_ROUNDS: usize = 4;

/// At most `max` of `points`, spread evenly over the surface they sample: one point (the first in input
/// order) per occupied voxel, the voxel sized so about `max` voxels are occupied, then an even stride
/// over those if still more. Dense patches of a cloud (surfaces near the camera, overlapping views) then
/// weigh in a fit by their area, not by their point count. All points when there are at most `max`.
#[must_use]
pub fn even_subsample(points: &[[f64; 3]], max: usize) -> Vec<[f64; 3]> {
    if points.len() <= max || max == 0 {
        return if max == 0 { Vec::new() } else { points.to_vec() };
    }
    let (lo, hi) = points
        .iter()
        .fold(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(lo, hi), p| {
            (
                [0, 1, 2].map(|k| lo[k].min(p[k])),
                [0, 1, 2].map(|k| hi[k].max(p[k])),
            )
        });
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f64, f64::max);
    if !(extent > 0.0 && extent.is_finite()) {
        return points
            .iter()
            .step_by(points.len().div_ceil(max))
            .copied()
            .collect();
    }
    // A closed surface spanning `extent` has an area near π extent²: that many voxels of size h over h².
    let mut h = extent * (std::f64::consts::PI / max as f64).sqrt();
    let mut keyed: Vec<([i64; 3], u32)> = Vec::with_capacity(points.len());
    let mut picked: Vec<u32> = Vec::new();
    for _ in 0..SUBSAMPLE_ROUNDS {
        keyed.clear();
        keyed.extend(
            points
                .iter()
                .enumerate()
                .map(|(i, p)| ([0, 1, 2].map(|k| ((p[k] - lo[k]) / h).floor() as i64), i as u32)),
        );
        keyed.sort_unstable();
        picked.clear();
        picked.extend(
            keyed
                .iter()
                .enumerate()
                .filter(|(j, (key, _))| *j == 0 || keyed[j - 1].0 != *key)
                .map(|(_, (_, i))| *i),
        );
        if picked.len() <= max && 10 * picked.len() >= 9 * max {
            break;
        }
        h *= (picked.len() as f64 / max as f64).sqrt();
    }
    picked.sort_unstable();
    let stride = picked.len().div_ceil(max).max(1);
    picked
        .iter()
        .step_by(stride)
        .map(|&i| points[i as usize])
        .collect()
}

/// How well a shape explains its cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitQuality {
    /// RMS radial residual (cloud units).
    pub rms: f64,
    /// `rms` over the mean semi-axis.
    pub rms_rel: f64,
    /// Share of 72 equal-area direction cells around the centre that hold a point (1 = seen all round).
    pub coverage: f64,
}

/// Equal-area direction cells: bands of equal height in the polar coordinate times azimuth sectors.
const BANDS: usize = 6;
/// Azimuth sectors per band.
const SECTORS: usize = 12;

/// Residual and coverage of `e` over `points`.
#[must_use]
pub fn quality(e: &Ellipsoid, points: &[[f64; 3]]) -> FitQuality {
    let mut cells = [false; BANDS * SECTORS];
    let mut ss = 0.0;
    for p in points {
        ss += e.radial_distance(p).powi(2);
        let u = e.axes_dir.transpose() * (Vector3::from(*p) - Vector3::from(e.centre));
        let u = Vector3::new(
            u[0] / e.semi_axes[0],
            u[1] / e.semi_axes[1],
            u[2] / e.semi_axes[2],
        );
        let norm = u.norm();
        if norm > 0.0 {
            let z = (u[2] / norm).clamp(-1.0, 1.0);
            let band = (((z + 1.0) / 2.0 * BANDS as f64) as usize).min(BANDS - 1);
            let az = u[1].atan2(u[0]) + std::f64::consts::PI;
            let sector = ((az / std::f64::consts::TAU * SECTORS as f64) as usize).min(SECTORS - 1);
            cells[band * SECTORS + sector] = true;
        }
    }
    let rms = (ss / points.len().max(1) as f64).sqrt();
    let mean_axis = e.semi_axes.iter().sum::<f64>() / 3.0;
    FitQuality {
        rms,
        rms_rel: rms / mean_axis,
        coverage: cells.iter().filter(|&&c| c).count() as f64 / cells.len() as f64,
    }
}

/// Thresholds past which a fit is flagged (kept in the tables, marked, not used for curves).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QualityGate {
    /// Largest `rms_rel`: noise of a good MVS cloud is a few percent of a fruit's radius.
    pub max_rms_rel: f64,
    /// Smallest coverage: below a sixth of the directions the size is a guess.
    pub min_coverage: f64,
}

impl Default for QualityGate {
    fn default() -> Self {
        Self {
            max_rms_rel: 0.08,
            min_coverage: 1.0 / 6.0,
        }
    }
}

impl QualityGate {
    /// Whether `q` passes.
    #[must_use]
    pub fn passes(&self, q: &FitQuality) -> bool {
        q.rms_rel <= self.max_rms_rel && q.coverage >= self.min_coverage
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::rng::Rng;

    /// A unit sphere sampled uniformly, plus a cap (z > 0.8, 10 % of the area) sampled ten times as densely:
    /// the even subsample puts about the cap's area share in it, a stride through the points about half.
    #[test]
    fn even_subsample_weighs_by_area_not_density() {
        let mut rng = Rng::new(11, 0);
        let mut unit = || loop {
            let v = [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0));
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if n > 0.1 && n <= 1.0 {
                break v.map(|c| c / n * 30.0);
            }
        };
        let mut pts: Vec<[f64; 3]> = (0..6000).map(|_| unit()).collect();
        let mut cap = 0;
        while cap < 5400 {
            let p = unit();
            if p[2] > 24.0 {
                pts.push(p);
                cap += 1;
            }
        }
        let sample = even_subsample(&pts, 800);
        assert!(
            sample.len() <= 800 && sample.len() >= 600,
            "{} points",
            sample.len()
        );
        let share = sample.iter().filter(|p| p[2] > 24.0).count() as f64 / sample.len() as f64;
        assert!((0.07..0.16).contains(&share), "cap share {share}");
        assert_eq!(even_subsample(&pts[..500], 800).len(), 500);
        assert!(even_subsample(&pts, 0).is_empty());
    }

    #[test]
    fn spheroid_jacobian_equals_central_differences() {
        let mut rng = Rng::new(7, 0);
        let points: Vec<[f64; 3]> = (0..300)
            .map(|_| {
                [
                    rng.uniform(-15.0, 15.0),
                    rng.uniform(-15.0, 15.0),
                    rng.uniform(-12.0, 12.0),
                ]
            })
            .collect();
        let n0 = Vector3::new(0.2, -0.1, 1.0).normalize();
        let e1 = n0.cross(&Vector3::x()).normalize();
        let e2 = n0.cross(&e1);
        let problem = SpheroidProblem {
            points: &points,
            n0,
            e1,
            e2,
        };
        for p in [
            [0.5, -1.0, 2.0, 0.1, -0.2, 14f64.ln(), 12f64.ln()],
            [-2.0, 0.3, 0.0, -0.3, 0.25, 10f64.ln(), 16f64.ln()],
        ] {
            let (mut r, mut jac) = (Vec::new(), Vec::new());
            assert!(problem.eval(&p, &mut r, &mut jac));
            let mut want_r = Vec::new();
            assert!(problem.residuals(&p, &mut want_r));
            let mut want = Vec::new();
            assert!(lm::numeric_jacobian(
                &p,
                r.len(),
                &|q: &[f64], out: &mut Vec<f64>| problem.residuals(q, out),
                &mut want,
            ));
            for (a, b) in r.iter().zip(&want_r) {
                assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "residual {a} vs {b}");
            }
            for (k, (a, b)) in jac.iter().zip(&want).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                    "Jacobian entry {k} (row {}, column {}): analytic {a}, numeric {b}",
                    k / 7,
                    k % 7
                );
            }
        }
    }
}
