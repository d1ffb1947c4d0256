//! Order statistics the pipelines and their evaluations share.

/// The median of `values` (the upper middle one of an even count, as a depth window's median is taken),
/// reordering them; `None` when empty.
pub fn median_in_place(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// The `q`-quantile of `v` with linear interpolation between order statistics (numpy's default); NaN
/// when empty.
#[must_use]
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_as_numpy_and_the_median_takes_the_upper_middle() {
        let v = [4.0, 1.0, 3.0, 2.0];
        // numpy.quantile([1, 2, 3, 4], [0, 0.5, 0.9, 1]) = 1, 2.5, 3.7, 4.
        for (q, want) in [(0.0, 1.0), (0.5, 2.5), (0.9, 3.7), (1.0, 4.0)] {
            assert!((quantile(&v, q) - want).abs() < 1e-12, "{q}");
        }
        assert!(quantile(&[], 0.5).is_nan());
        assert_eq!(median_in_place(&mut v.clone()), Some(3.0));
        assert_eq!(median_in_place(&mut []), None);
    }
}
