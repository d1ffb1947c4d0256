//! Across days: fruit identity from position relative to the reference ball (no hand matching), and each
//! fruit's growth and ripening curves.
//!
//! Positions are millimetres from the ball's centre. Where every day shares one frame (a fused RGB-D cloud
//! in the plant's frame) they are compared as they are; where each day has its own frame (SfM), each day is
//! first rotated onto the tracks so far: RANSAC over pairs of fruit whose distances to the ball and to each
//! other agree, Kabsch on the ball and the pair, the rotation with the most fruit within the gate, refined
//! on all of them.

use nalgebra::{Matrix3, Vector3};
use truss_core::hungarian_assign;

use crate::colour::Stage;
use crate::logistic::{CurveFit, fit_logistic};

/// Settings of the linking and curves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkSettings {
    /// Largest distance between a fruit and a track's last position, mm (fruit move little; neighbours on a
    /// truss are ≥ 25 mm apart centre to centre).
    pub gate_mm: f64,
    /// Whether each day has its own frame (rotate days onto the tracks first).
    pub register: bool,
    /// Fewest good days for a curve.
    pub min_curve_days: usize,
}

impl Default for LinkSettings {
    fn default() -> Self {
        Self {
            gate_mm: 10.0,
            register: false,
            min_curve_days: 6,
        }
    }
}

/// Rotation (about the ball) taking `cur` onto `atlas`, and how many fruit agree with it.
#[must_use]
pub fn register(atlas: &[[f64; 3]], cur: &[[f64; 3]], gate_mm: f64) -> (Matrix3<f64>, usize) {
    let a: Vec<Vector3<f64>> = atlas.iter().map(|p| Vector3::from(*p)).collect();
    let c: Vec<Vector3<f64>> = cur.iter().map(|p| Vector3::from(*p)).collect();
    let inliers = |r: &Matrix3<f64>| -> Vec<(usize, usize)> {
        c.iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let q = r * p;
                let (j, d) = a
                    .iter()
                    .enumerate()
                    .map(|(j, x)| (j, (x - q).norm()))
                    .min_by(|x, y| x.1.total_cmp(&y.1))?;
                (d <= gate_mm).then_some((i, j))
            })
            .collect()
    };
    let mut best = (Matrix3::identity(), inliers(&Matrix3::identity()));
    // 1. Candidate pairs: same distance to the ball (within the gate).
    let cand: Vec<(usize, usize)> = (0..c.len())
        .flat_map(|i| (0..a.len()).map(move |j| (i, j)))
        .filter(|&(i, j)| (c[i].norm() - a[j].norm()).abs() <= gate_mm)
        .collect();
    for (n, &(i1, j1)) in cand.iter().enumerate() {
        for &(i2, j2) in &cand[n + 1..] {
            if i1 == i2 || j1 == j2 || ((c[i1] - c[i2]).norm() - (a[j1] - a[j2]).norm()).abs() > gate_mm {
                continue;
            }
            // 2. Kabsch on the ball (origin) and the two fruit.
            let r = kabsch(&[(c[i1], a[j1]), (c[i2], a[j2])]);
            let inl = inliers(&r);
            if inl.len() > best.1.len() {
                best = (r, inl);
            }
        }
    }
    // 3. Refine on every inlier.
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = best.1.iter().map(|&(i, j)| (c[i], a[j])).collect();
    if pairs.len() >= 2 {
        let r = kabsch(&pairs);
        let n = inliers(&r).len();
        if n >= best.1.len() {
            return (r, n);
        }
    }
    let n = best.1.len();
    (best.0, n)
}

/// The rotation `R` (det +1) minimising `Σ |R p − q|²` over pairs about the origin.
fn kabsch(pairs: &[(Vector3<f64>, Vector3<f64>)]) -> Matrix3<f64> {
    let h: Matrix3<f64> = pairs.iter().map(|(p, q)| q * p.transpose()).sum();
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    let d = (u * vt).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt
}

/// Links days into tracks. `days[t]` holds the centres (mm from the ball) of the fruit seen on day `t`,
/// `landmarks[t]` the centroids of all its clusters (fruit, leaves, stem) that register the day when each
/// day has its own frame. Returns, per track, the fruit index on each day (`None` where not seen).
///
/// Days are rotated onto a fixed frame, not chained day to day (which drifts): the first day's landmarks
/// plus every track's last position.
#[must_use]
pub fn link(
    days: &[Vec<[f64; 3]>],
    landmarks: &[Vec<[f64; 3]>],
    s: &LinkSettings,
) -> Vec<Vec<Option<usize>>> {
    let mut last: Vec<[f64; 3]> = Vec::new();
    let mut tracks: Vec<Vec<Option<usize>>> = Vec::new();
    let mut anchor: Vec<[f64; 3]> = Vec::new();
    for (t, cur) in days.iter().enumerate() {
        // 1. Into the tracks' frame.
        let marks = landmarks.get(t).map_or(&[][..], Vec::as_slice);
        let atlas: Vec<[f64; 3]> = anchor.iter().chain(&last).copied().collect();
        let r = if s.register && !atlas.is_empty() && !marks.is_empty() {
            register(&atlas, marks, s.gate_mm).0
        } else {
            Matrix3::identity()
        };
        if anchor.is_empty() {
            anchor = marks.iter().map(|p| (r * Vector3::from(*p)).into()).collect();
        }
        let moved: Vec<[f64; 3]> = cur.iter().map(|p| (r * Vector3::from(*p)).into()).collect();
        // 2. Hungarian on distance, gated.
        let dist = |p: [f64; 3], q: [f64; 3]| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        let big = s.gate_mm * 1e3;
        let assign = hungarian_assign(moved.len(), last.len(), |i, k| {
            let d = dist(moved[i], last[k]);
            if d <= s.gate_mm { d } else { big }
        });
        for tr in &mut tracks {
            tr.push(None);
        }
        for (i, a) in assign.iter().enumerate() {
            match a {
                Some(k) if dist(moved[i], last[*k]) <= s.gate_mm => {
                    tracks[*k][t] = Some(i);
                    last[*k] = moved[i];
                }
                _ => {
                    let mut tr = vec![None; t + 1];
                    tr[t] = Some(i);
                    tracks.push(tr);
                    last.push(moved[i]);
                }
            }
        }
    }
    tracks
}

/// A fruit's curves over the season.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FruitCurves {
    /// Days the fruit was seen with a good fit.
    pub days: usize,
    /// Size (transverse diameter, mm) over days.
    pub size: Option<CurveFit>,
    /// Ripeness (stage index 0–5) over days.
    pub ripeness: Option<CurveFit>,
    /// Predicted day the size reaches 95 % of its plateau.
    pub plateau_day: f64,
    /// Predicted day the ripeness curve reaches the red stage (4.5 of 5), NaN when it never does.
    pub harvest_day: f64,
}

/// The stage index a ripeness curve has to reach for "red".
const RED_LEVEL: f64 = 4.5;

/// Fits a track's curves from `(day, transverse mm, stage)` samples of good fits.
#[must_use]
pub fn fruit_curves(samples: &[(f64, f64, Stage)], s: &LinkSettings) -> FruitCurves {
    let x: Vec<f64> = samples.iter().map(|v| v.0).collect();
    let y: Vec<f64> = samples.iter().map(|v| v.1).collect();
    let r: Vec<f64> = samples.iter().map(|v| v.2.index() as f64).collect();
    let enough = samples.len() >= s.min_curve_days;
    let size = enough.then(|| fit_logistic(&x, &y, None).ok()).flatten();
    let ripe_any = r.iter().any(|&v| v > 0.0);
    let ripeness = (enough && ripe_any)
        .then(|| fit_logistic(&x, &r, None).ok())
        .flatten();
    let plateau_day = size.map_or(f64::NAN, |f| f.curve.day_reaching(0.95));
    let harvest_day = ripeness
        .filter(|f| f.curve.a > RED_LEVEL)
        .map_or(f64::NAN, |f| f.curve.day_reaching(RED_LEVEL / f.curve.a));
    FruitCurves {
        days: samples.len(),
        size,
        ripeness,
        plateau_day,
        harvest_day,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn links_rotated_days() {
        let base: Vec<[f64; 3]> = (0..12)
            .map(|k| {
                let a = f64::from(k) * 0.7;
                [
                    60.0 * a.cos() + f64::from(k),
                    40.0 * a.sin(),
                    20.0 + 8.0 * f64::from(k),
                ]
            })
            .collect();
        let mut days = Vec::new();
        for t in 0..6usize {
            let tf = t as f64;
            let r = Rotation3::from_euler_angles(0.3 * tf, -0.7 * tf, 1.1 * tf);
            // Each day lists the fruit in another order and drops one.
            let mut d: Vec<[f64; 3]> = base.iter().map(|p| (r * Vector3::from(*p)).into()).collect();
            d.rotate_left(t);
            d.pop();
            days.push(d);
        }
        let tracks = link(
            &days,
            &days,
            &LinkSettings {
                register: true,
                ..LinkSettings::default()
            },
        );
        assert_eq!(tracks.len(), 12);
        for tr in &tracks {
            // Same fruit every day: index shifts by the day's rotation of the list.
            let ids: Vec<usize> = tr
                .iter()
                .enumerate()
                .filter_map(|(t, i)| i.map(|i| (i + t) % 12))
                .collect();
            assert!(ids.windows(2).all(|w| w[0] == w[1]), "{tr:?}");
        }
    }
}
