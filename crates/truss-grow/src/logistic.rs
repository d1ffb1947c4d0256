//! The seed's growth curve (eq. 5), `f(x) = A / (1 + e^(−d (x − x0)))`, fitted by Levenberg–Marquardt.

use crate::GrowError;
use crate::lm::{self, LmSettings, Problem};

/// A fitted logistic curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Logistic {
    /// Plateau `A` (the fruit's final size).
    pub a: f64,
    /// Day of fastest growth `x0`.
    pub x0: f64,
    /// Rate `d` (per day).
    pub d: f64,
}

/// The seed's Table 2 start: A = 50 mm, x0 = 40 days, d = 10. With `d = 10` per day the curve is a step
/// and LM rarely leaves it, so truss starts from the data instead ([`Logistic::start_from_data`]).
pub const SEED_START: Logistic = Logistic {
    a: 50.0,
    x0: 40.0,
    d: 10.0,
};

impl Logistic {
    /// `f(x)`.
    #[must_use]
    pub fn eval(&self, x: f64) -> f64 {
        self.a / (1.0 + (-self.d * (x - self.x0)).exp())
    }

    /// The largest slope `g_max = A·d/4`, reached at `x0` (§3.8).
    #[must_use]
    pub fn g_max(&self) -> f64 {
        self.a * self.d / 4.0
    }

    /// The day the curve reaches the fraction `q` (in (0, 1)) of its plateau: `x0 + ln(q / (1 − q)) / d`.
    #[must_use]
    pub fn day_reaching(&self, q: f64) -> f64 {
        self.x0 + (q / (1.0 - q)).ln() / self.d
    }

    /// A start from the samples (sorted or not): `A` = the largest value, `x0` = where the samples first
    /// cross half of it (linear interpolation), `d` = 2 ln 3 over the 25 %–75 % rise time (the logistic's
    /// own relation), falling back to 4 / (the span of days) where a crossing is missing.
    #[must_use]
    pub fn start_from_data(x: &[f64], y: &[f64]) -> Self {
        let mut idx: Vec<usize> = (0..x.len()).collect();
        idx.sort_by(|&i, &j| x[i].total_cmp(&x[j]));
        let a = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let cross = |level: f64| {
            idx.windows(2).find_map(|w| {
                let (i, j) = (w[0], w[1]);
                (y[i] < level && y[j] >= level).then(|| x[i] + (level - y[i]) / (y[j] - y[i]) * (x[j] - x[i]))
            })
        };
        let span = (x[idx[idx.len() - 1]] - x[idx[0]]).max(1.0);
        let x0 = cross(a / 2.0).unwrap_or(x[idx[0]] + span / 2.0);
        let d = match (cross(a / 4.0), cross(3.0 * a / 4.0)) {
            (Some(lo), Some(hi)) if hi > lo => 2.0 * 3f64.ln() / (hi - lo),
            _ => 4.0 / span,
        };
        Self { a, x0, d }
    }
}

struct CurveProblem<'a> {
    x: &'a [f64],
    y: &'a [f64],
}

impl Problem for CurveProblem<'_> {
    fn eval(&self, p: &[f64], r: &mut Vec<f64>, jac: &mut Vec<f64>) -> bool {
        r.clear();
        jac.clear();
        let (a, x0, d) = (p[0], p[1], p[2]);
        for (&x, &y) in self.x.iter().zip(self.y) {
            let e = (-d * (x - x0)).exp();
            let g = 1.0 / (1.0 + e);
            r.push(a * g - y);
            // ∂f/∂A = g; ∂f/∂x0 = −A d e g²; ∂f/∂d = A (x − x0) e g².
            jac.extend_from_slice(&[g, -a * d * e * g * g, a * (x - x0) * e * g * g]);
        }
        r.iter().all(|v| v.is_finite()) && jac.iter().all(|v| v.is_finite())
    }
}

/// A curve fit and its quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveFit {
    /// The curve.
    pub curve: Logistic,
    /// Coefficient of determination of the samples.
    pub r2: f64,
    /// Whether LM met a stopping rule.
    pub converged: bool,
}

/// Fits eq. 5 to `(x, y)` by unweighted least squares from `start` ([`Logistic::start_from_data`] when
/// `None`), as `scipy.optimize.curve_fit` (method `lm`) does.
///
/// # Errors
/// Fewer than 4 samples, lengths that differ, or a non-finite value.
pub fn fit_logistic(x: &[f64], y: &[f64], start: Option<Logistic>) -> Result<CurveFit, GrowError> {
    const WHAT: &str = "logistic fit";
    if x.len() != y.len() || x.len() < 4 {
        return Err(GrowError::TooFewPoints {
            what: WHAT,
            got: x.len().min(y.len()),
            need: 4,
        });
    }
    if let Some(index) = x.iter().chain(y).position(|v| !v.is_finite()) {
        return Err(GrowError::NotFinite { what: WHAT, index });
    }
    let s = start.unwrap_or_else(|| Logistic::start_from_data(x, y));
    let out = lm::minimise(&CurveProblem { x, y }, &[s.a, s.x0, s.d], LmSettings::default());
    let curve = Logistic {
        a: out.params[0],
        x0: out.params[1],
        d: out.params[2],
    };
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let ss_tot: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    let r2 = if ss_tot > 0.0 {
        1.0 - out.cost / ss_tot
    } else {
        f64::NAN
    };
    Ok(CurveFit {
        curve,
        r2,
        converged: out.converged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_exact_curve() {
        let truth = Logistic {
            a: 31.0,
            x0: 17.5,
            d: 0.23,
        };
        let x: Vec<f64> = (0..40).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|&v| truth.eval(v)).collect();
        let f = fit_logistic(&x, &y, None).unwrap();
        assert!(
            (f.curve.a - 31.0).abs() < 1e-8
                && (f.curve.x0 - 17.5).abs() < 1e-8
                && (f.curve.d - 0.23).abs() < 1e-9
        );
        assert!((f.r2 - 1.0).abs() < 1e-12);
        assert!((truth.g_max() - 31.0 * 0.23 / 4.0).abs() < 1e-12);
        // The derivative at x0 is g_max.
        let h = 1e-5;
        let slope = (truth.eval(17.5 + h) - truth.eval(17.5 - h)) / (2.0 * h);
        assert!((slope - truth.g_max()).abs() < 1e-8);
        assert!((truth.eval(truth.day_reaching(0.95)) - 0.95 * 31.0).abs() < 1e-9);
    }

    #[test]
    fn refuses_short_or_nan() {
        assert!(fit_logistic(&[1.0, 2.0], &[1.0, 2.0], None).is_err());
        assert!(fit_logistic(&[1.0, 2.0, 3.0, 4.0], &[1.0, f64::NAN, 3.0, 4.0], None).is_err());
    }
}
