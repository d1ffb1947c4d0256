//! Two seasons side by side (the seed's summer vs winter): per season the medians of each fruit's growth
//! curve (A, x0, d, g_max) and of the days its size plateaus (95 % of A) and it reaches harvest colour.

/// One fruit's fitted curves, as `growth.csv` holds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveRow {
    /// Days with a good fit.
    pub good_days: usize,
    /// Final transverse diameter A, mm.
    pub a_mm: f64,
    /// Day of fastest growth x0.
    pub x0_day: f64,
    /// Rate d, per day.
    pub d_per_day: f64,
    /// Largest growth rate `A d / 4`, mm per day.
    pub g_max_mm_per_day: f64,
    /// Day the size reaches 95 % of A.
    pub plateau95_day: f64,
    /// Day the ripeness curve reaches red (stage 4.5); NaN where it does not.
    pub harvest_day: f64,
}

/// Medians of one season's curves (NaN where no fruit has a finite value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeasonSummary {
    /// Fruit whose curves count (seen on at least the minimum good days).
    pub fruit: usize,
    /// Median A, mm.
    pub a_mm: f64,
    /// Median x0, day.
    pub x0_day: f64,
    /// Median d, per day.
    pub d_per_day: f64,
    /// Median g_max, mm per day.
    pub g_max_mm_per_day: f64,
    /// Median day of the size plateau (95 % of A).
    pub plateau95_day: f64,
    /// Median days from x0 to the plateau (`ln 19 / d` on an exact curve).
    pub days_x0_to_plateau: f64,
    /// Median harvest day, over fruit that reach it.
    pub harvest_day: f64,
}

/// The median of the finite values of `v` (NaN when none).
#[must_use]
pub fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

/// One season's medians over the fruit seen on at least `min_days` good days.
#[must_use]
pub fn summarise(rows: &[CurveRow], min_days: usize) -> SeasonSummary {
    let kept: Vec<&CurveRow> = rows.iter().filter(|r| r.good_days >= min_days).collect();
    let of = |f: fn(&CurveRow) -> f64| median(kept.iter().map(|r| f(r)));
    SeasonSummary {
        fruit: kept.len(),
        a_mm: of(|r| r.a_mm),
        x0_day: of(|r| r.x0_day),
        d_per_day: of(|r| r.d_per_day),
        g_max_mm_per_day: of(|r| r.g_max_mm_per_day),
        plateau95_day: of(|r| r.plateau95_day),
        days_x0_to_plateau: of(|r| r.plateau95_day - r.x0_day),
        harvest_day: of(|r| r.harvest_day),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(good_days: usize, a: f64, x0: f64, d: f64, harvest: f64) -> CurveRow {
        CurveRow {
            good_days,
            a_mm: a,
            x0_day: x0,
            d_per_day: d,
            g_max_mm_per_day: a * d / 4.0,
            plateau95_day: x0 + 19f64.ln() / d,
            harvest_day: harvest,
        }
    }

    #[test]
    fn medians_of_the_fruit_seen_long_enough() {
        let rows = [
            row(20, 30.0, 14.0, 0.2, 40.0),
            row(20, 26.0, 12.0, 0.25, f64::NAN),
            row(20, 34.0, 16.0, 0.3, 44.0),
            row(3, 90.0, 90.0, 9.0, 1.0),
        ];
        let s = summarise(&rows, 10);
        assert_eq!(s.fruit, 3);
        assert_eq!((s.a_mm, s.x0_day, s.d_per_day), (30.0, 14.0, 0.25));
        assert!((s.g_max_mm_per_day - 26.0 * 0.25 / 4.0).abs() < 1e-12);
        assert!((s.days_x0_to_plateau - 19f64.ln() / 0.25).abs() < 1e-12);
        assert_eq!(s.harvest_day, 42.0);
        assert!(summarise(&rows, 100).a_mm.is_nan());
    }
}
