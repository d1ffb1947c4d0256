//! Scoring picks against exact truth (a simulated run's): growth-direction angle, cut-point distance to
//! the true pedicel, success, and the seed's share of fruit detected. Matching detections to true fruit
//! is the caller's (e.g. by keypoint OKS); a true fruit no detection matched is scored as missed.

use crate::{Geometry, PickSettings};

/// A fruit's truth in the frame of reference the picks are compared in.
#[derive(Debug, Clone, PartialEq)]
pub struct PickTruth {
    /// The true growth vector (from the blossom end to the calyx), any length.
    pub q1: [f64; 3],
    /// The pedicel's centre line as a polyline (calyx, knuckle, rachis), metres.
    pub pedicel_m: Vec<[f64; 3]>,
    /// The pedicel's radius, metres.
    pub pedicel_radius_m: f64,
    /// Whether the pedicel is seen in this frame (the success rate's denominator).
    pub pedicel_visible: bool,
}

/// One true fruit's errors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PickErrors {
    /// Whether a detection was matched to it.
    pub detected: bool,
    /// Whether its pedicel is seen.
    pub pedicel_visible: bool,
    /// Angle between the estimated and the true growth vector, degrees.
    pub angle_deg: Option<f64>,
    /// Distance from truss's cut point to the pedicel's centre line, millimetres.
    pub cut_mm: Option<f64>,
    /// Distance from the seed's P to the pedicel's centre line, millimetres.
    pub seed_mm: Option<f64>,
    /// truss's cut point lies on the pedicel: within its radius plus `success_tolerance_m` of the centre
    /// line (the seed's "picking point located within the region of the fruit stem").
    pub success: bool,
    /// The seed's P likewise.
    pub seed_success: bool,
}

/// The distance from `p` to the polyline `line` (to its only point when it has one); `None` when empty.
#[must_use]
pub fn distance_to_polyline(p: [f64; 3], line: &[[f64; 3]]) -> Option<f64> {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let first = line.first()?;
    let mut best = dot(sub(p, *first), sub(p, *first)).sqrt();
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let ab = sub(b, a);
        let len2 = dot(ab, ab);
        let t = if len2 > 0.0 {
            (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]];
        best = best.min(dot(sub(p, q), sub(p, q)).sqrt());
    }
    Some(best)
}

/// The angle between two vectors in degrees; `None` when either has no length.
#[must_use]
pub fn angle_deg(a: [f64; 3], b: [f64; 3]) -> Option<f64> {
    let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let (na, nb) = (n(a), n(b));
    if !(na > 0.0 && nb > 0.0 && na.is_finite() && nb.is_finite()) {
        return None;
    }
    let c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb);
    Some(c.clamp(-1.0, 1.0).acos().to_degrees())
}

/// Scores one true fruit: `pick` is the matched detection's geometry in the truth's frame of reference,
/// `None` when no detection matched it.
#[must_use]
pub fn score_pick(pick: Option<&Geometry>, truth: &PickTruth, s: &PickSettings) -> PickErrors {
    let mut e = PickErrors {
        detected: pick.is_some(),
        pedicel_visible: truth.pedicel_visible,
        ..PickErrors::default()
    };
    let Some(g) = pick else { return e };
    let reach = truth.pedicel_radius_m + s.success_tolerance_m;
    e.angle_deg = g.q1.and_then(|q| angle_deg(q, truth.q1));
    let to_pedicel = |p: Option<[f64; 3]>| p.and_then(|p| distance_to_polyline(p, &truth.pedicel_m));
    let (cut, seed) = (to_pedicel(g.cut_m), to_pedicel(g.p_seed_m));
    e.cut_mm = cut.map(|d| d * 1e3);
    e.seed_mm = seed.map(|d| d * 1e3);
    e.success = cut.is_some_and(|d| d <= reach);
    e.seed_success = seed.is_some_and(|d| d <= reach);
    e
}

/// A set of scored fruit in figures.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PickSummary {
    /// True fruit scored.
    pub fruits: usize,
    /// Of them, matched by a detection: the seed's "successfully detected" share is `detected / fruits`.
    pub detected: usize,
    /// True fruit whose pedicel is seen: the success rates' denominator.
    pub pedicel_visible: usize,
    /// Median growth-direction error, degrees (over detected fruit with a q1).
    pub angle_median_deg: Option<f64>,
    /// 90th percentile of it.
    pub angle_p90_deg: Option<f64>,
    /// Median distance of truss's cut point to the true pedicel, millimetres (over fruit with a cut).
    pub cut_median_mm: Option<f64>,
    /// 90th percentile of it.
    pub cut_p90_mm: Option<f64>,
    /// Median distance of the seed's P to the true pedicel, millimetres.
    pub seed_median_mm: Option<f64>,
    /// 90th percentile of it.
    pub seed_p90_mm: Option<f64>,
    /// Share of fruit with a visible pedicel whose cut point lies on it (missed fruit and fruit without a
    /// cut count as failures); 0 without any.
    pub success_rate: f64,
    /// The seed's P likewise.
    pub seed_success_rate: f64,
}

/// The `q`-quantile of the finite `values` with linear interpolation between order statistics (numpy's
/// default, `truss_core::stats::quantile`); `None` when there are none.
#[must_use]
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    (!v.is_empty()).then(|| truss_core::stats::quantile(&v, q.clamp(0.0, 1.0)))
}

/// The figures of `errors` (one per true fruit).
#[must_use]
pub fn summarise(errors: &[PickErrors]) -> PickSummary {
    let collect = |f: fn(&PickErrors) -> Option<f64>| errors.iter().filter_map(f).collect::<Vec<f64>>();
    let (angles, cuts, seeds) = (
        collect(|e| e.angle_deg),
        collect(|e| e.cut_mm),
        collect(|e| e.seed_mm),
    );
    let visible = errors.iter().filter(|e| e.pedicel_visible).count();
    let rate = |f: fn(&PickErrors) -> bool| {
        let n = errors.iter().filter(|e| e.pedicel_visible && f(e)).count();
        if visible == 0 {
            0.0
        } else {
            n as f64 / visible as f64
        }
    };
    PickSummary {
        fruits: errors.len(),
        detected: errors.iter().filter(|e| e.detected).count(),
        pedicel_visible: visible,
        angle_median_deg: quantile(&angles, 0.5),
        angle_p90_deg: quantile(&angles, 0.9),
        cut_median_mm: quantile(&cuts, 0.5),
        cut_p90_mm: quantile(&cuts, 0.9),
        seed_median_mm: quantile(&seeds, 0.5),
        seed_p90_mm: quantile(&seeds, 0.9),
        success_rate: rate(|e| e.success),
        seed_success_rate: rate(|e| e.seed_success),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_angles_and_quantiles_in_closed_form() {
        let line = [[0.0, 0.0, 0.0], [0.0, -0.02, 0.0], [0.01, -0.02, 0.0]];
        // Beside the first segment, beyond the bend, past the end.
        assert_eq!(distance_to_polyline([0.003, -0.01, 0.004], &line), Some(0.005));
        assert!(distance_to_polyline([0.02, -0.02, 0.0], &line).is_some_and(|d| (d - 0.01).abs() < 1e-15));
        assert_eq!(distance_to_polyline([0.0, 0.0, 0.0], &[]), None);
        assert!(angle_deg([0.0, -1.0, 0.0], [1.0, -1.0, 0.0]).is_some_and(|a| (a - 45.0).abs() < 1e-12));
        assert_eq!(angle_deg([0.0; 3], [1.0, 0.0, 0.0]), None);
        // numpy: np.percentile([1, 2, 3, 4], 90) = 3.7, median 2.5.
        assert!(quantile(&[4.0, 1.0, 3.0, 2.0], 0.9).is_some_and(|q| (q - 3.7).abs() < 1e-12));
        assert_eq!(quantile(&[4.0, 1.0, 3.0, 2.0], 0.5), Some(2.5));
        assert_eq!(quantile(&[], 0.5), None);
    }

    #[test]
    fn success_counts_fruit_with_a_visible_pedicel_and_misses_fail() {
        let truth = PickTruth {
            q1: [0.0, -2.0, 0.0],
            pedicel_m: vec![[0.0, 0.0, 0.4], [0.0, -0.03, 0.4]],
            pedicel_radius_m: 0.002,
            pedicel_visible: true,
        };
        let s = PickSettings::default();
        // 6 mm off the axis: within 2 mm + 5 mm. The seed's P 8 mm off: not.
        let g = Geometry {
            q1: Some([0.0, -1.0, 0.0]),
            cut_m: Some([0.006, -0.01, 0.4]),
            p_seed_m: Some([0.0, -0.01, 0.392]),
            ..Geometry::default()
        };
        let hit = score_pick(Some(&g), &truth, &s);
        assert!(hit.success && !hit.seed_success, "{hit:?}");
        assert!(hit.cut_mm.is_some_and(|d| (d - 6.0).abs() < 1e-9) && hit.angle_deg == Some(0.0));
        let missed = score_pick(None, &truth, &s);
        let hidden = score_pick(
            None,
            &PickTruth {
                pedicel_visible: false,
                ..truth.clone()
            },
            &s,
        );
        let sum = summarise(&[hit, missed, hidden]);
        assert_eq!((sum.fruits, sum.detected, sum.pedicel_visible), (3, 1, 2));
        assert!(
            (sum.success_rate - 0.5).abs() < 1e-12 && sum.seed_success_rate == 0.0,
            "{sum:?}"
        );
        assert!(sum.cut_median_mm.is_some_and(|d| (d - 6.0).abs() < 1e-9));
    }
}
