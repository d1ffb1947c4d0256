//! Camera calibration from planar chessboard views (Zhang 2000) and stereo extrinsics, refined by
//! Levenberg–Marquardt on the reprojection error, with OpenCV's radial–tangential model
//! `[k1, k2, p1, p2, k3]`.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, SVD, Vector3};
use truss_core::{Distortion, Intrinsics};

use crate::StereoError;

/// Settings of the Levenberg–Marquardt refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibParams {
    /// Iteration limit (OpenCV: 30 by default; more here, each iteration is cheap).
    pub max_iter: usize,
    /// Stop when the relative decrease of the squared error falls below this.
    pub rel_tolerance: f64,
}

impl Default for CalibParams {
    fn default() -> Self {
        Self {
            max_iter: 200,
            rel_tolerance: 1e-12,
        }
    }
}

/// A board pose: rotation vector (Rodrigues) and translation, board frame to camera frame.
pub type Pose = ([f64; 3], [f64; 3]);

/// The result of [`calibrate_camera`].
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCalibration {
    /// Intrinsics (image size as given).
    pub intrinsics: Intrinsics,
    /// Distortion `[k1, k2, p1, p2, k3]`.
    pub distortion: Distortion,
    /// Overall RMS reprojection error, pixels (OpenCV's definition: sqrt of the mean squared point error).
    pub rms_px: f64,
    /// RMS reprojection error of each view, pixels.
    pub per_view_rms_px: Vec<f64>,
    /// Board-to-camera pose of each view.
    pub poses: Vec<Pose>,
}

/// The result of [`calibrate_stereo`].
#[derive(Debug, Clone, PartialEq)]
pub struct StereoCalibration {
    /// Rotation from the left camera frame to the right camera frame.
    pub rotation: [[f64; 3]; 3],
    /// Translation from the left camera frame to the right camera frame (board units).
    pub translation: [f64; 3],
    /// RMS reprojection error over both cameras, pixels (OpenCV's `stereoCalibrate` definition).
    pub rms_px: f64,
}

/// Number of intrinsic parameters refined: fx, fy, cx, cy, k1, k2, p1, p2, k3.
const N_INTRINSIC: usize = 9;
/// Relative step of the numerical Jacobian (central differences).
const JACOBIAN_REL_STEP: f64 = 1e-7;
/// Initial Levenberg–Marquardt damping, relative to the diagonal of JᵀJ.
const INITIAL_DAMPING: f64 = 1e-3;
/// Fixed-point iterations when removing distortion from a point.
const UNDISTORT_ITERATIONS: usize = 20;

/// Applies distortion to a normalised image point `(x, y) = (X/Z, Y/Z)`.
#[must_use]
pub fn distort_normalized(d: &Distortion, x: f64, y: f64) -> (f64, f64) {
    let [k1, k2, p1, p2, k3] = d.coefficients;
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    (
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// Removes distortion from a normalised image point (inverse of [`distort_normalized`], by fixed-point
/// iteration as OpenCV's `undistortPoints`).
#[must_use]
pub fn undistort_normalized(d: &Distortion, xd: f64, yd: f64) -> (f64, f64) {
    let [k1, k2, p1, p2, k3] = d.coefficients;
    let (mut x, mut y) = (xd, yd);
    for _ in 0..UNDISTORT_ITERATIONS {
        let r2 = x * x + y * y;
        let icdist = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)));
        let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        x = (xd - dx) * icdist;
        y = (yd - dy) * icdist;
    }
    (x, y)
}

/// Projects a camera-frame point through intrinsics and distortion; `None` behind the camera.
#[must_use]
pub fn project_point(k: &Intrinsics, d: &Distortion, p: [f64; 3]) -> Option<[f64; 2]> {
    if p[2] <= f64::EPSILON {
        return None;
    }
    let (x, y) = distort_normalized(d, p[0] / p[2], p[1] / p[2]);
    Some([k.fx * x + k.cx, k.fy * y + k.cy])
}

fn transform(pose: &Pose, p: [f64; 3]) -> [f64; 3] {
    let r = Rotation3::from_scaled_axis(Vector3::from(pose.0));
    let q = r * Vector3::from(p) + Vector3::from(pose.1);
    [q.x, q.y, q.z]
}

/// Unpacks the 9 intrinsic parameters.
fn unpack_intrinsics(p: &[f64], width: u32, height: u32) -> (Intrinsics, Distortion) {
    (
        Intrinsics::new(width, height, p[0], p[1], p[2], p[3]),
        Distortion {
            coefficients: [p[4], p[5], p[6], p[7], p[8]],
        },
    )
}

fn pose_at(p: &[f64], at: usize) -> Pose {
    ([p[at], p[at + 1], p[at + 2]], [p[at + 3], p[at + 4], p[at + 5]])
}

/// Reprojection residuals of one view (u, v interleaved); a point behind the camera gets a large residual.
fn view_residuals(
    k: &Intrinsics,
    d: &Distortion,
    pose: &Pose,
    object: &[[f64; 3]],
    image: &[[f64; 2]],
    out: &mut [f64],
) {
    /// Residual for a point that does not project: large, finite, so LM backs off.
    const BEHIND_CAMERA_PX: f64 = 1e6;
    for (i, (o, m)) in object.iter().zip(image).enumerate() {
        match project_point(k, d, transform(pose, *o)) {
            Some(p) => {
                out[2 * i] = p[0] - m[0];
                out[2 * i + 1] = p[1] - m[1];
            }
            None => {
                out[2 * i] = BEHIND_CAMERA_PX;
                out[2 * i + 1] = BEHIND_CAMERA_PX;
            }
        }
    }
}

/// A least-squares problem whose residuals split into blocks, each depending on the shared parameters
/// `0..shared` and on its own parameter range only (block-sparse Jacobian).
trait Problem {
    /// Number of residual blocks.
    fn blocks(&self) -> usize;
    /// Residual count of block `b`.
    fn block_len(&self, b: usize) -> usize;
    /// Parameters of block `b` besides the shared ones.
    fn block_params(&self, b: usize) -> std::ops::Range<usize>;
    /// Number of shared parameters (the first ones).
    fn shared(&self) -> usize;
    /// Residuals of block `b` at parameters `p`.
    fn residuals(&self, p: &[f64], b: usize, out: &mut [f64]);
}

fn all_residuals(prob: &dyn Problem, p: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for b in 0..prob.blocks() {
        let mut r = vec![0.0; prob.block_len(b)];
        prob.residuals(p, b, &mut r);
        out.extend(r);
    }
    out
}

/// Levenberg–Marquardt with a central-difference Jacobian; returns the parameters and the squared error.
fn levenberg_marquardt(prob: &dyn Problem, mut p: Vec<f64>, params: &CalibParams) -> (Vec<f64>, f64) {
    let n = p.len();
    let mut r = all_residuals(prob, &p);
    let mut err: f64 = r.iter().map(|v| v * v).sum();
    let mut lambda = INITIAL_DAMPING;
    for _ in 0..params.max_iter {
        // 1. Jacobian (block-sparse, filled densely) and the normal equations.
        let m = r.len();
        let mut jac = DMatrix::<f64>::zeros(m, n);
        let mut row0 = 0;
        for b in 0..prob.blocks() {
            let len = prob.block_len(b);
            let mut plus = vec![0.0; len];
            let mut minus = vec![0.0; len];
            for j in (0..prob.shared()).chain(prob.block_params(b)) {
                let h = JACOBIAN_REL_STEP * p[j].abs().max(1.0);
                let mut q = p.clone();
                q[j] = p[j] + h;
                prob.residuals(&q, b, &mut plus);
                q[j] = p[j] - h;
                prob.residuals(&q, b, &mut minus);
                for i in 0..len {
                    jac[(row0 + i, j)] = (plus[i] - minus[i]) / (2.0 * h);
                }
            }
            row0 += len;
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * DVector::from_vec(r.clone());
        // 2. Damped steps until one lowers the error.
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(f64::EPSILON);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = chol.solve(&(-&jtr));
            let q: Vec<f64> = p.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            let rq = all_residuals(prob, &q);
            let eq: f64 = rq.iter().map(|v| v * v).sum();
            if eq.is_finite() && eq < err {
                let rel = (err - eq) / err.max(f64::MIN_POSITIVE);
                p = q;
                r = rq;
                err = eq;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                if rel < params.rel_tolerance {
                    return (p, err);
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (p, err)
}

struct MonoProblem<'a> {
    object: &'a [[f64; 3]],
    views: &'a [Vec<[f64; 2]>],
    width: u32,
    height: u32,
}

impl Problem for MonoProblem<'_> {
    fn blocks(&self) -> usize {
        self.views.len()
    }
    fn block_len(&self, b: usize) -> usize {
        2 * self.views[b].len()
    }
    fn block_params(&self, b: usize) -> std::ops::Range<usize> {
        N_INTRINSIC + 6 * b..N_INTRINSIC + 6 * b + 6
    }
    fn shared(&self) -> usize {
        N_INTRINSIC
    }
    fn residuals(&self, p: &[f64], b: usize, out: &mut [f64]) {
        let (k, d) = unpack_intrinsics(p, self.width, self.height);
        view_residuals(
            &k,
            &d,
            &pose_at(p, N_INTRINSIC + 6 * b),
            self.object,
            &self.views[b],
            out,
        );
    }
}

/// Normalised-DLT homography from board plane (x, y) to image points.
fn homography(object: &[[f64; 3]], image: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    // 1. Hartley normalisation of both point sets.
    let norm = |pts: &[[f64; 2]]| {
        let n = pts.len() as f64;
        let mx = pts.iter().map(|p| p[0]).sum::<f64>() / n;
        let my = pts.iter().map(|p| p[1]).sum::<f64>() / n;
        let md = pts.iter().map(|p| (p[0] - mx).hypot(p[1] - my)).sum::<f64>() / n;
        let s = std::f64::consts::SQRT_2 / md.max(f64::EPSILON);
        Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
    };
    let src: Vec<[f64; 2]> = object.iter().map(|o| [o[0], o[1]]).collect();
    let (ts, td) = (norm(&src), norm(image));
    // 2. Two rows per correspondence of A h = 0.
    let mut a = DMatrix::<f64>::zeros(2 * src.len(), 9);
    for (i, (s, d)) in src.iter().zip(image).enumerate() {
        let ps = ts * Vector3::new(s[0], s[1], 1.0);
        let pd = td * Vector3::new(d[0], d[1], 1.0);
        let (x, y, u, v) = (ps.x, ps.y, pd.x, pd.y);
        let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r2 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for j in 0..9 {
            a[(2 * i, j)] = r1[j];
            a[(2 * i + 1, j)] = r2[j];
        }
    }
    // 3. The right singular vector of the smallest singular value, denormalised.
    let svd = SVD::new(a.transpose() * &a, false, true);
    let vt = svd.v_t?;
    let (imin, _) = svd.singular_values.argmin();
    let h = vt.row(imin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let full = td.try_inverse()? * hn * ts;
    (full[(2, 2)].abs() > f64::EPSILON).then(|| full / full[(2, 2)])
}

/// Zhang's closed-form intrinsics from homographies (zero skew); `None` when B is not positive definite.
fn zhang_intrinsics(hs: &[Matrix3<f64>]) -> Option<(f64, f64, f64, f64)> {
    let v = |h: &Matrix3<f64>, i: usize, j: usize| {
        [
            h[(0, i)] * h[(0, j)],
            h[(0, i)] * h[(1, j)] + h[(1, i)] * h[(0, j)],
            h[(1, i)] * h[(1, j)],
            h[(2, i)] * h[(0, j)] + h[(0, i)] * h[(2, j)],
            h[(2, i)] * h[(1, j)] + h[(1, i)] * h[(2, j)],
            h[(2, i)] * h[(2, j)],
        ]
    };
    // Two constraints per view, plus zero skew (B12 = 0).
    let mut a = DMatrix::<f64>::zeros(2 * hs.len() + 1, 6);
    for (k, h) in hs.iter().enumerate() {
        let v12 = v(h, 0, 1);
        let v11 = v(h, 0, 0);
        let v22 = v(h, 1, 1);
        for j in 0..6 {
            a[(2 * k, j)] = v12[j];
            a[(2 * k + 1, j)] = v11[j] - v22[j];
        }
    }
    a[(2 * hs.len(), 1)] = 1.0;
    let svd = SVD::new(a.transpose() * &a, false, true);
    let vt = svd.v_t?;
    let (imin, _) = svd.singular_values.argmin();
    let mut b: Vec<f64> = vt.row(imin).iter().copied().collect();
    if b[0] < 0.0 {
        b.iter_mut().for_each(|x| *x = -*x);
    }
    let [b11, b12, b22, b13, b23, b33] = [b[0], b[1], b[2], b[3], b[4], b[5]];
    let den = b11 * b22 - b12 * b12;
    if den <= 0.0 || b11 <= 0.0 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if lambda / b11 <= 0.0 || lambda * b11 / den <= 0.0 {
        return None;
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    Some((alpha, beta, u0, v0))
}

/// Board pose from a homography and intrinsics (rotation made orthonormal).
fn pose_from_homography(h: &Matrix3<f64>, k: &Matrix3<f64>) -> Option<Pose> {
    let kinv = k.try_inverse()?;
    let h1 = kinv * h.column(0);
    let h2 = kinv * h.column(1);
    let h3 = kinv * h.column(2);
    let mut s = 1.0 / h1.norm();
    if (h3 * s).z < 0.0 {
        s = -s;
    }
    let r1 = h1 * s;
    let r2 = h2 * s;
    let t = h3 * s;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = r.svd(true, true);
    let rot = svd.u? * svd.v_t?;
    let rv = Rotation3::from_matrix_unchecked(rot).scaled_axis();
    Some(([rv.x, rv.y, rv.z], [t.x, t.y, t.z]))
}

/// Calibrates one camera from views of a planar board (object points with z = 0, the same for every view).
///
/// # Errors
/// [`StereoError::Degenerate`] with fewer than 3 views, views with a different point count than the board,
/// or homographies from which no intrinsics follow.
pub fn calibrate_camera(
    object: &[[f64; 3]],
    views: &[Vec<[f64; 2]>],
    width: u32,
    height: u32,
    params: &CalibParams,
) -> Result<CameraCalibration, StereoError> {
    /// Zhang's method needs three views for a unique solution with free principal point.
    const MIN_VIEWS: usize = 3;
    let degenerate = |reason: String| StereoError::Degenerate { reason };
    if views.len() < MIN_VIEWS {
        return Err(degenerate(format!(
            "{} views; at least {MIN_VIEWS} are needed",
            views.len()
        )));
    }
    if let Some(v) = views.iter().find(|v| v.len() != object.len()) {
        return Err(degenerate(format!(
            "a view has {} points, the board {}",
            v.len(),
            object.len()
        )));
    }
    if object.iter().any(|o| o[2] != 0.0) {
        return Err(degenerate("object points must be planar (z = 0)".to_string()));
    }
    // 1. Homographies and Zhang's closed form; the principal point at the image centre if it fails.
    let hs: Vec<Matrix3<f64>> = views
        .iter()
        .map(|v| homography(object, v))
        .collect::<Option<_>>()
        .ok_or_else(|| degenerate("a view's homography is degenerate".to_string()))?;
    let (fx, fy, cx, cy) = zhang_intrinsics(&hs)
        .filter(|&(fx, fy, cx, cy)| {
            fx.is_finite()
                && fy.is_finite()
                && cx > 0.0
                && cy > 0.0
                && cx < f64::from(width)
                && cy < f64::from(height)
        })
        .ok_or_else(|| degenerate("Zhang's closed form gives no valid intrinsics".to_string()))?;
    let kmat = Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0);
    // 2. Initial poses; then refine everything together.
    let mut p = vec![fx, fy, cx, cy, 0.0, 0.0, 0.0, 0.0, 0.0];
    for h in &hs {
        let (r, t) =
            pose_from_homography(h, &kmat).ok_or_else(|| degenerate("pose from homography".to_string()))?;
        p.extend(r);
        p.extend(t);
    }
    let prob = MonoProblem {
        object,
        views,
        width,
        height,
    };
    let (p, err) = levenberg_marquardt(&prob, p, params);
    // 3. Errors as OpenCV reports them.
    let n_points: usize = views.iter().map(Vec::len).sum();
    let (intrinsics, distortion) = unpack_intrinsics(&p, width, height);
    let mut per_view = Vec::with_capacity(views.len());
    let mut poses = Vec::with_capacity(views.len());
    for (b, v) in views.iter().enumerate() {
        let mut r = vec![0.0; 2 * v.len()];
        prob.residuals(&p, b, &mut r);
        per_view.push((r.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt());
        poses.push(pose_at(&p, N_INTRINSIC + 6 * b));
    }
    let rms_px = (err / n_points as f64).sqrt();
    if !rms_px.is_finite() {
        return Err(degenerate("refinement diverged".to_string()));
    }
    Ok(CameraCalibration {
        intrinsics,
        distortion,
        rms_px,
        per_view_rms_px: per_view,
        poses,
    })
}

struct StereoProblem<'a> {
    object: &'a [[f64; 3]],
    left: &'a [Vec<[f64; 2]>],
    right: &'a [Vec<[f64; 2]>],
    cams: [(Intrinsics, Distortion); 2],
}

/// Stereo parameters: rotation vector and translation of the right camera (6), then left poses.
const N_STEREO: usize = 6;

impl Problem for StereoProblem<'_> {
    fn blocks(&self) -> usize {
        self.left.len()
    }
    fn block_len(&self, b: usize) -> usize {
        2 * (self.left[b].len() + self.right[b].len())
    }
    fn block_params(&self, b: usize) -> std::ops::Range<usize> {
        N_STEREO + 6 * b..N_STEREO + 6 * b + 6
    }
    fn shared(&self) -> usize {
        N_STEREO
    }
    fn residuals(&self, p: &[f64], b: usize, out: &mut [f64]) {
        let left_pose = pose_at(p, N_STEREO + 6 * b);
        let right_pose = compose(&pose_at(p, 0), &left_pose);
        let nl = 2 * self.left[b].len();
        let (a, rest) = out.split_at_mut(nl);
        view_residuals(
            &self.cams[0].0,
            &self.cams[0].1,
            &left_pose,
            self.object,
            &self.left[b],
            a,
        );
        view_residuals(
            &self.cams[1].0,
            &self.cams[1].1,
            &right_pose,
            self.object,
            &self.right[b],
            rest,
        );
    }
}

/// `outer ∘ inner`: first `inner`, then `outer`.
fn compose(outer: &Pose, inner: &Pose) -> Pose {
    let ro = Rotation3::from_scaled_axis(Vector3::from(outer.0));
    let ri = Rotation3::from_scaled_axis(Vector3::from(inner.0));
    let r = (ro * ri).scaled_axis();
    let t = ro * Vector3::from(inner.1) + Vector3::from(outer.1);
    ([r.x, r.y, r.z], [t.x, t.y, t.z])
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The shortest baseline a stereo calibration accepts, as a share of the board's extent: a thousandth
/// (0.2 mm for a 20 cm board), far below any stereo rig and far above the 1e-13 that identical images give.
const MIN_BASELINE_PER_BOARD: f64 = 1e-3;

/// Stereo extrinsics with both cameras' intrinsics fixed (OpenCV's `CALIB_FIX_INTRINSIC`): refines R, T and
/// the left board poses on both cameras' reprojection errors.
///
/// # Errors
/// [`StereoError::Degenerate`] when the view lists differ in length or are empty.
pub fn calibrate_stereo(
    object: &[[f64; 3]],
    left_views: &[Vec<[f64; 2]>],
    right_views: &[Vec<[f64; 2]>],
    left: &CameraCalibration,
    right: &CameraCalibration,
    params: &CalibParams,
) -> Result<StereoCalibration, StereoError> {
    let n = left_views.len();
    if n == 0 || n != right_views.len() || left.poses.len() != n || right.poses.len() != n {
        return Err(StereoError::Degenerate {
            reason: format!(
                "{n} left views, {} right views: need the same non-zero number",
                right_views.len()
            ),
        });
    }
    // 1. Initial R, T: component-wise median of the per-view relative poses (as OpenCV).
    let rel: Vec<Pose> = left
        .poses
        .iter()
        .zip(&right.poses)
        .map(|(l, r)| {
            let rl = Rotation3::from_scaled_axis(Vector3::from(l.0));
            let inv = (
                rl.inverse().scaled_axis().into(),
                (-(rl.inverse() * Vector3::from(l.1))).into(),
            );
            compose(r, &inv)
        })
        .collect();
    let mut p: Vec<f64> = (0..3)
        .map(|i| median(rel.iter().map(|r| r.0[i]).collect()))
        .collect();
    p.extend((0..3).map(|i| median(rel.iter().map(|r| r.1[i]).collect())));
    for l in &left.poses {
        p.extend(l.0);
        p.extend(l.1);
    }
    // 2. Refine.
    let prob = StereoProblem {
        object,
        left: left_views,
        right: right_views,
        cams: [
            (left.intrinsics, left.distortion),
            (right.intrinsics, right.distortion),
        ],
    };
    let (p, err) = levenberg_marquardt(&prob, p, params);
    // 3. Two cameras at one place are no stereo pair (the same images given as both, say).
    let baseline = Vector3::new(p[3], p[4], p[5]).norm();
    let board = object
        .iter()
        .flat_map(|a| object.iter().map(move |b| Vector3::from(*a) - Vector3::from(*b)))
        .map(|d| d.norm())
        .fold(0.0, f64::max);
    if baseline.is_nan() || baseline <= MIN_BASELINE_PER_BOARD * board {
        return Err(StereoError::Degenerate {
            reason: format!(
                "the two cameras sit at the same place (baseline {baseline:.3e} in board units, the board spans \
                 {board:.3}): are the left and right images the same?"
            ),
        });
    }
    let r = Rotation3::from_scaled_axis(Vector3::new(p[0], p[1], p[2]));
    let m = r.matrix();
    let n_points: usize = left_views.iter().map(Vec::len).sum();
    let rms_px = (err / (2 * n_points) as f64).sqrt();
    Ok(StereoCalibration {
        rotation: [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ],
        translation: [p[3], p[4], p[5]],
        rms_px,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BoardSize;

    /// Exact projections of a 9x6 board in 8 poses through a known camera: calibration recovers it.
    #[test]
    fn recovers_a_known_camera_from_exact_projections() {
        let k = Intrinsics::new(640, 480, 530.0, 528.0, 330.0, 242.0);
        let d = Distortion {
            coefficients: [-0.25, 0.08, 0.001, -0.0005, -0.01],
        };
        let object = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
        let poses: Vec<Pose> = (0..8)
            .map(|i| {
                let a = f64::from(i) * 0.7;
                (
                    [0.3 * a.cos(), 0.3 * a.sin(), 0.1 * f64::from(i % 3)],
                    [-0.1 + 0.01 * f64::from(i), -0.06, 0.4 + 0.03 * f64::from(i)],
                )
            })
            .collect();
        let views: Vec<Vec<[f64; 2]>> = poses
            .iter()
            .map(|p| {
                object
                    .iter()
                    .map(|o| project_point(&k, &d, transform(p, *o)).unwrap())
                    .collect()
            })
            .collect();
        let c = calibrate_camera(&object, &views, 640, 480, &CalibParams::default()).unwrap();
        assert!(c.rms_px < 1e-6, "rms {}", c.rms_px);
        let i = c.intrinsics;
        for (a, b) in [(i.fx, k.fx), (i.fy, k.fy), (i.cx, k.cx), (i.cy, k.cy)] {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        for (a, b) in c.distortion.coefficients.iter().zip(d.coefficients) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        // A second camera 60 mm to the right, turned slightly: stereo calibration recovers R and T.
        let rel: Pose = ([0.01, -0.02, 0.005], [-0.06, 0.001, 0.002]);
        let right_views: Vec<Vec<[f64; 2]>> = poses
            .iter()
            .map(|p| {
                object
                    .iter()
                    .map(|o| project_point(&k, &d, transform(&rel, transform(p, *o))).unwrap())
                    .collect()
            })
            .collect();
        let cr = calibrate_camera(&object, &right_views, 640, 480, &CalibParams::default()).unwrap();
        let s = calibrate_stereo(&object, &views, &right_views, &c, &cr, &CalibParams::default()).unwrap();
        assert!(s.rms_px < 1e-6);
        for (a, b) in s.translation.iter().zip(rel.1) {
            assert!((a - b).abs() < 1e-7, "T {a} vs {b}");
        }
        let r = Rotation3::from_scaled_axis(Vector3::from(rel.0));
        for row in 0..3 {
            for col in 0..3 {
                assert!((s.rotation[row][col] - r[(row, col)]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn undistort_inverts_distort() {
        let d = Distortion {
            coefficients: [-0.28, 0.1, 0.002, -0.001, -0.02],
        };
        for (x, y) in [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4), (0.6, 0.45)] {
            let (xd, yd) = distort_normalized(&d, x, y);
            let (xu, yu) = undistort_normalized(&d, xd, yd);
            assert!(
                (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
                "({x},{y}) -> ({xu},{yu})"
            );
        }
    }

    #[test]
    fn too_few_views_is_an_error() {
        let object = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
        assert!(matches!(
            calibrate_camera(&object, &[], 640, 480, &CalibParams::default()),
            Err(StereoError::Degenerate { .. })
        ));
    }
}
