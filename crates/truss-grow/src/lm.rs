//! A small Levenberg–Marquardt least-squares solver (Marquardt's diagonal scaling), shared by the shape
//! and curve fits.

use nalgebra::{DMatrix, DVector};

/// Stopping rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmSettings {
    /// Most iterations (accepted or rejected steps).
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub ftol: f64,
    /// Stop when a step changes every parameter by less than this fraction of its size (plus `xtol`).
    pub xtol: f64,
}

impl Default for LmSettings {
    /// Tight enough to land within ~1e-10 of the optimum on well-posed problems: the curve fits are held to
    /// `scipy.optimize.curve_fit` within 1e-6.
    fn default() -> Self {
        Self {
            max_iterations: 500,
            ftol: 1e-15,
            xtol: 1e-12,
        }
    }
}

/// The solution.
#[derive(Debug, Clone, PartialEq)]
pub struct LmResult {
    /// Parameters at the end.
    pub params: Vec<f64>,
    /// Sum of squared residuals there.
    pub cost: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Whether a stopping rule (not the iteration cap) ended it.
    pub converged: bool,
}

/// A least-squares problem: `m` residuals of `n` parameters and their Jacobian (row-major `m × n`).
pub trait Problem {
    /// Fills `r` (length `m`) and `jac` (length `m·n`, row-major) at `p`. Returns `false` where the model
    /// is undefined at `p` (the step is then rejected).
    fn eval(&self, p: &[f64], r: &mut Vec<f64>, jac: &mut Vec<f64>) -> bool;
}

/// Minimises `Σ r²` from `p0`.
#[must_use]
pub fn minimise(problem: &impl Problem, p0: &[f64], s: LmSettings) -> LmResult {
    let n = p0.len();
    let (mut r, mut jac) = (Vec::new(), Vec::new());
    let mut p = p0.to_vec();
    let ok = problem.eval(&p, &mut r, &mut jac);
    let cost_of = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut cost = if ok { cost_of(&r) } else { f64::INFINITY };
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let (mut r_try, mut j_try) = (Vec::new(), Vec::new());
    while ok && iterations < s.max_iterations {
        iterations += 1;
        // 1. Normal equations JᵀJ δ = −Jᵀr.
        let m = r.len();
        let mut jtj = DMatrix::<f64>::zeros(n, n);
        let mut jtr = DVector::<f64>::zeros(n);
        for i in 0..m {
            let row = &jac[i * n..(i + 1) * n];
            for a in 0..n {
                jtr[a] += row[a] * r[i];
                for b in a..n {
                    jtj[(a, b)] += row[a] * row[b];
                }
            }
        }
        for a in 0..n {
            for b in 0..a {
                jtj[(a, b)] = jtj[(b, a)];
            }
        }
        let scale = (0..n)
            .map(|a| jtj[(a, a)])
            .fold(0.0f64, f64::max)
            .max(f64::MIN_POSITIVE);
        // 2. Damped steps until one lowers the cost.
        let mut accepted = false;
        while iterations <= s.max_iterations {
            let mut damped = jtj.clone();
            for a in 0..n {
                damped[(a, a)] += lambda * jtj[(a, a)].max(1e-12 * scale);
            }
            let Some(delta) = damped.cholesky().map(|c| c.solve(&(-&jtr))) else {
                lambda *= 10.0;
                iterations += 1;
                continue;
            };
            let trial: Vec<f64> = p.iter().zip(delta.iter()).map(|(a, b)| a + b).collect();
            if problem.eval(&trial, &mut r_try, &mut j_try) {
                let c = cost_of(&r_try);
                if c <= cost {
                    let small_step = delta
                        .iter()
                        .zip(&p)
                        .all(|(d, x)| d.abs() <= s.xtol * (x.abs() + s.xtol));
                    let small_gain = cost - c <= s.ftol * cost;
                    p = trial;
                    std::mem::swap(&mut r, &mut r_try);
                    std::mem::swap(&mut jac, &mut j_try);
                    cost = c;
                    lambda = (lambda / 3.0).max(1e-15);
                    accepted = true;
                    if small_step || small_gain {
                        return LmResult {
                            params: p,
                            cost,
                            iterations,
                            converged: true,
                        };
                    }
                    break;
                }
            }
            lambda *= 2.0;
            iterations += 1;
            if lambda > 1e16 {
                return LmResult {
                    params: p,
                    cost,
                    iterations,
                    converged: true,
                };
            }
        }
        if !accepted {
            break;
        }
    }
    LmResult {
        params: p,
        cost,
        iterations,
        converged: ok && iterations < s.max_iterations,
    }
}

/// Fills a Jacobian by central differences of a residual function (the reference the shape fits' analytic
/// Jacobians are tested against). The step is the textbook `ε^(1/3) · max(|p|, 1)`, which balances
/// truncation and rounding error for parameters of order one or larger (a step relative to `|p|` alone
/// loses most digits at a parameter of 0).
pub fn numeric_jacobian(
    p: &[f64],
    m: usize,
    f: &impl Fn(&[f64], &mut Vec<f64>) -> bool,
    jac: &mut Vec<f64>,
) -> bool {
    let n = p.len();
    jac.clear();
    jac.resize(m * n, 0.0);
    let (mut plus, mut minus) = (Vec::new(), Vec::new());
    let mut q = p.to_vec();
    for k in 0..n {
        let h = f64::EPSILON.cbrt() * p[k].abs().max(1.0);
        q[k] = p[k] + h;
        let a = f(&q, &mut plus);
        q[k] = p[k] - h;
        let b = f(&q, &mut minus);
        q[k] = p[k];
        if !(a && b) || plus.len() != m || minus.len() != m {
            return false;
        }
        for i in 0..m {
            jac[i * n + k] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
    true
}
