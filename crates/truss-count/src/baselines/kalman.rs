//! The two Kalman filters of the box trackers, on small fixed-size arrays: SORT's on `[cx, cy, s, r]`
//! (area and aspect, filterpy's `KalmanFilter` as `sort.py` sets it up) and DeepSORT's on `[cx, cy, a, h]`
//! (aspect and height, `deep_sort/kalman_filter.py`, shared by ByteTrack). Both observe the first four
//! state components directly and move them by constant velocity, one frame per step.

#![allow(clippy::needless_range_loop)] // matrix arithmetic reads best with its indices

/// A row-major `R`x`C` matrix.
pub(crate) type Mat<const R: usize, const C: usize> = [[f64; C]; R];

fn zeros<const R: usize, const C: usize>() -> Mat<R, C> {
    [[0.0; C]; R]
}

fn diag<const N: usize>(d: [f64; N]) -> Mat<N, N> {
    let mut m = zeros::<N, N>();
    for (i, v) in d.into_iter().enumerate() {
        m[i][i] = v;
    }
    m
}

/// Constant velocity: the first `N / 2` components move by the last `N / 2` (SORT leaves its aspect
/// without a velocity, so `moving` may be shorter).
fn motion<const N: usize>(moving: usize) -> Mat<N, N> {
    let mut f = diag([1.0; N]);
    for i in 0..moving {
        f[i][i + 4] = 1.0;
    }
    f
}

/// The inverse of a 4x4 matrix by Gauss–Jordan elimination with partial pivoting; `None` when singular.
pub(crate) fn inv4(m: &Mat<4, 4>) -> Option<Mat<4, 4>> {
    /// Pivots below this are taken as singular (innovation covariances are >= 1e-2 squared here).
    const MIN_PIVOT: f64 = 1e-12;
    let mut a = *m;
    let mut inv = diag([1.0; 4]);
    for col in 0..4 {
        let pivot = (col..4).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < MIN_PIVOT {
            return None;
        }
        a.swap(col, pivot);
        inv.swap(col, pivot);
        let p = a[col][col];
        for j in 0..4 {
            a[col][j] /= p;
            inv[col][j] /= p;
        }
        for row in 0..4 {
            if row != col {
                let f = a[row][col];
                for j in 0..4 {
                    a[row][j] -= f * a[col][j];
                    inv[row][j] -= f * inv[col][j];
                }
            }
        }
    }
    Some(inv)
}

/// A Gaussian over an `N`-dimensional box state whose first four components are observed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gaussian<const N: usize> {
    /// Mean.
    pub x: [f64; N],
    /// Covariance.
    pub p: Mat<N, N>,
}

impl<const N: usize> Gaussian<N> {
    /// `x = F x`, `P = F P Fᵀ + Q`.
    fn predict_with(&mut self, f: &Mat<N, N>, q: &Mat<N, N>) {
        let mut x = [0.0; N];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = (0..N).map(|k| f[i][k] * self.x[k]).sum();
        }
        let mut fp = zeros::<N, N>();
        for i in 0..N {
            for j in 0..N {
                fp[i][j] = (0..N).map(|k| f[i][k] * self.p[k][j]).sum();
            }
        }
        let mut p = zeros::<N, N>();
        for i in 0..N {
            for j in 0..N {
                p[i][j] = (0..N).map(|k| fp[i][k] * f[j][k]).sum::<f64>() + q[i][j];
            }
        }
        self.x = x;
        self.p = p;
    }

    /// The observed part: mean and `H P Hᵀ + R`.
    fn project(&self, r: &Mat<4, 4>) -> ([f64; 4], Mat<4, 4>) {
        let mut s = zeros::<4, 4>();
        for i in 0..4 {
            for j in 0..4 {
                s[i][j] = self.p[i][j] + r[i][j];
            }
        }
        ([self.x[0], self.x[1], self.x[2], self.x[3]], s)
    }

    /// The correction by measurement `z` with noise `r`: `K = P Hᵀ S⁻¹`, `x += K (z − H x)`,
    /// `P −= K H P`. Returns `false` (and changes nothing) when `S` is singular.
    fn update_with(&mut self, z: [f64; 4], r: &Mat<4, 4>) -> bool {
        let (hx, s) = self.project(r);
        let Some(si) = inv4(&s) else { return false };
        let mut k = zeros::<N, 4>();
        for i in 0..N {
            for j in 0..4 {
                k[i][j] = (0..4).map(|l| self.p[i][l] * si[l][j]).sum();
            }
        }
        let y: [f64; 4] = std::array::from_fn(|i| z[i] - hx[i]);
        for i in 0..N {
            self.x[i] += (0..4).map(|j| k[i][j] * y[j]).sum::<f64>();
        }
        let mut p = self.p;
        for i in 0..N {
            for j in 0..N {
                p[i][j] -= (0..4).map(|l| k[i][l] * self.p[l][j]).sum::<f64>();
            }
        }
        self.p = p;
        true
    }
}

/// SORT's filter (Bewley et al. 2016, `sort.py`'s `KalmanBoxTracker`): state `[cx, cy, s, r, vcx, vcy, vs]`
/// with `s` the box area and `r` its aspect `w / h` (constant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SortKalman {
    g: Gaussian<7>,
}

/// `[cx, cy, s = w h, r = w / h]` of a box `[x1, y1, x2, y2]`.
pub(crate) fn cxcysr(b: [f64; 4]) -> [f64; 4] {
    let (w, h) = (b[2] - b[0], b[3] - b[1]);
    [
        b[0] + w / 2.0,
        b[1] + h / 2.0,
        w * h,
        w / h.max(f64::MIN_POSITIVE),
    ]
}

impl SortKalman {
    /// `sort.py`: `R[2:, 2:] *= 10`, `P[4:, 4:] *= 1000` then `P *= 10`, `Q[-1, -1] *= 0.01`,
    /// `Q[4:, 4:] *= 0.01`.
    const R: [f64; 4] = [1.0, 1.0, 10.0, 10.0];
    const P0: [f64; 7] = [10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4];
    const Q: [f64; 7] = [1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4];

    /// A track started at box `[x1, y1, x2, y2]`, at rest.
    pub(crate) fn new(b: [f64; 4]) -> Self {
        let z = cxcysr(b);
        Self {
            g: Gaussian {
                x: [z[0], z[1], z[2], z[3], 0.0, 0.0, 0.0],
                p: diag(Self::P0),
            },
        }
    }

    /// One frame ahead; an area about to turn negative stops shrinking (`sort.py`).
    pub(crate) fn predict(&mut self) {
        if self.g.x[6] + self.g.x[2] <= 0.0 {
            self.g.x[6] = 0.0;
        }
        // The aspect has no velocity: only cx, cy and s move.
        self.g.predict_with(&motion::<7>(3), &diag(Self::Q));
    }

    /// Corrects by an observed box.
    pub(crate) fn update(&mut self, b: [f64; 4]) {
        let _ = self.g.update_with(cxcysr(b), &diag(Self::R));
    }

    /// The state's box `[x1, y1, x2, y2]`; `None` when area or aspect are not positive (SORT's NaN box).
    pub(crate) fn bbox(&self) -> Option<[f64; 4]> {
        let [cx, cy, s, r] = [self.g.x[0], self.g.x[1], self.g.x[2], self.g.x[3]];
        if s * r <= 0.0 {
            return None;
        }
        let w = (s * r).sqrt();
        let h = s / w;
        Some([cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0])
    }

    /// The state (tests).
    #[cfg(test)]
    pub(crate) fn state(&self) -> [f64; 7] {
        self.g.x
    }
}

/// DeepSORT's filter (Wojke et al. 2017, `deep_sort/kalman_filter.py`; ByteTrack uses the same): state
/// `[cx, cy, a, h, vcx, vcy, va, vh]` with `a = w / h`, noise proportional to the box height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct XyahKalman {
    g: Gaussian<8>,
}

/// Position noise per unit of height (`_std_weight_position = 1 / 20`).
const STD_WEIGHT_POSITION: f64 = 1.0 / 20.0;
/// Velocity noise per unit of height (`_std_weight_velocity = 1 / 160`).
const STD_WEIGHT_VELOCITY: f64 = 1.0 / 160.0;

/// `[cx, cy, a = w / h, h]` of a box `[x1, y1, x2, y2]`.
pub(crate) fn xyah(b: [f64; 4]) -> [f64; 4] {
    let (w, h) = (b[2] - b[0], b[3] - b[1]);
    [b[0] + w / 2.0, b[1] + h / 2.0, w / h.max(f64::MIN_POSITIVE), h]
}

impl XyahKalman {
    /// `initiate`: the box at rest, position std `2/20 h`, velocity std `10/160 h`.
    pub(crate) fn new(b: [f64; 4]) -> Self {
        let z = xyah(b);
        let h = z[3];
        let (p, v) = (2.0 * STD_WEIGHT_POSITION * h, 10.0 * STD_WEIGHT_VELOCITY * h);
        let std = [p, p, 1e-2, p, v, v, 1e-5, v];
        Self {
            g: Gaussian {
                x: [z[0], z[1], z[2], z[3], 0.0, 0.0, 0.0, 0.0],
                p: diag(std.map(|s| s * s)),
            },
        }
    }

    /// One frame ahead, process noise from the current height.
    pub(crate) fn predict(&mut self) {
        let h = self.g.x[3];
        let (p, v) = (STD_WEIGHT_POSITION * h, STD_WEIGHT_VELOCITY * h);
        let std = [p, p, 1e-2, p, v, v, 1e-5, v];
        self.g.predict_with(&motion::<8>(4), &diag(std.map(|s| s * s)));
    }

    /// Sets the height velocity to zero (ByteTrack does so before predicting a track that is not being
    /// tracked).
    pub(crate) fn stop_height_velocity(&mut self) {
        self.g.x[7] = 0.0;
    }

    fn measurement_noise(&self) -> Mat<4, 4> {
        let p = STD_WEIGHT_POSITION * self.g.x[3];
        diag([p * p, p * p, 1e-2, p * p])
    }

    /// Corrects by an observed box.
    pub(crate) fn update(&mut self, b: [f64; 4]) {
        let r = self.measurement_noise();
        let _ = self.g.update_with(xyah(b), &r);
    }

    /// Squared Mahalanobis distance of a box from the predicted measurement (all four components).
    pub(crate) fn gating_distance(&self, b: [f64; 4]) -> f64 {
        let (m, s) = self.g.project(&self.measurement_noise());
        let Some(si) = inv4(&s) else { return f64::INFINITY };
        let z = xyah(b);
        let d: [f64; 4] = std::array::from_fn(|i| z[i] - m[i]);
        (0..4)
            .map(|i| (0..4).map(|j| d[i] * si[i][j] * d[j]).sum::<f64>())
            .sum()
    }

    /// The state's box `[x1, y1, x2, y2]`.
    pub(crate) fn bbox(&self) -> [f64; 4] {
        let [cx, cy, a, h] = [self.g.x[0], self.g.x[1], self.g.x[2], self.g.x[3]];
        let w = a * h;
        [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]
    }
}

/// IoU of two `[x1, y1, x2, y2]` boxes in f64 (as NumPy computes it in the reference trackers).
pub(crate) fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (w, h) = (
        (a[2].min(b[2]) - a[0].max(b[0])).max(0.0),
        (a[3].min(b[3]) - a[1].max(b[1])).max(0.0),
    );
    let inter = w * h;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity() {
        let m = [
            [4.0, 1.0, 0.0, 2.0],
            [1.0, 3.0, 0.5, 0.0],
            [0.0, 0.5, 2.0, 0.1],
            [2.0, 0.0, 0.1, 5.0],
        ];
        let inv = inv4(&m).unwrap();
        for i in 0..4 {
            for j in 0..4 {
                let v: f64 = (0..4).map(|k| m[i][k] * inv[k][j]).sum();
                assert!((v - f64::from(u8::from(i == j))).abs() < 1e-12, "{i},{j}: {v}");
            }
        }
        assert!(inv4(&[[1.0; 4]; 4]).is_none());
    }

    #[test]
    fn sort_filter_learns_a_constant_velocity_and_predicts_it_exactly() {
        // A 100x50 box moving 8 px right and 3 px down per frame, observed without noise.
        let at = |t: f64| [100.0 + 8.0 * t, 200.0 + 3.0 * t, 200.0 + 8.0 * t, 250.0 + 3.0 * t];
        let mut kf = SortKalman::new(at(0.0));
        for t in 1..40 {
            kf.predict();
            kf.update(at(f64::from(t)));
        }
        // Ten frames of prediction with no observation: still on the line.
        for _ in 0..10 {
            kf.predict();
        }
        let b = kf.bbox().unwrap();
        for (got, want) in b.iter().zip(at(49.0)) {
            assert!((got - want).abs() < 1e-3, "{b:?} vs {:?}", at(49.0));
        }
        let x = kf.state();
        assert!(
            (x[4] - 8.0).abs() < 1e-4 && (x[5] - 3.0).abs() < 1e-4 && x[6].abs() < 1e-4,
            "{x:?}"
        );
    }

    #[test]
    fn xyah_filter_tracks_a_moving_box_and_gates_far_boxes() {
        let at = |t: f64| [300.0 - 20.0 * t, 100.0, 500.0 - 20.0 * t, 400.0];
        let mut kf = XyahKalman::new(at(0.0));
        for t in 1..30 {
            kf.predict();
            kf.update(at(f64::from(t)));
        }
        kf.predict();
        let b = kf.bbox();
        for (got, want) in b.iter().zip(at(30.0)) {
            assert!((got - want).abs() < 0.5, "{b:?}");
        }
        /// chi² 0.95 quantile with 4 degrees of freedom.
        const GATE: f64 = 9.4877;
        assert!(kf.gating_distance(at(30.0)) < GATE);
        assert!(
            kf.gating_distance(at(36.0)) > GATE,
            "{}",
            kf.gating_distance(at(36.0))
        );
    }
}
