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
    fn eval(&self, p: &[f64], r: &mut Vec<f64>, jac: &mut Vec<f64>) -> bool {
        if !self.residuals(p, r) {
            return false;
        }
        lm::numeric_jacobian(
            p,
            r.len(),
            &|q: &[f64], out: &mut Vec<f64>| self.residuals(q, out),
            jac,
        )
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
