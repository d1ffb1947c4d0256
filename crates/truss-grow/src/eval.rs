//! A season's results against its exact truth (what `truss eval-grow` prints): sizes, stages, identity
//! across days and curves. The inputs are rows in memory; reading the files is the caller's job.

use std::collections::{HashMap, HashSet};

use crate::Stage;
use crate::colour::{HUE_BOUNDS, fit_hue_bounds};
use crate::compare::median;

/// Fewest days a fruit must be seen for its curve to be scored (the bar).
pub const CURVE_MIN_DAYS: usize = 10;

/// One visible fruit on one day, as the truth has it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthDay {
    /// Day of the season.
    pub day: u32,
    /// The fruit's id.
    pub fruit: u32,
    /// Its centre in that day's cloud frame and unit.
    pub centre: [f64; 3],
    /// Cloud units per metre on that day (1 for a metric cloud).
    pub units_per_m: f64,
    /// Transverse diameter, mm.
    pub transverse_mm: f64,
    /// Volume, mm³.
    pub volume_mm3: f64,
    /// Ripening stage.
    pub stage: Stage,
}

/// One fruit's true growth curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthCurve {
    /// The fruit's id.
    pub fruit: u32,
    /// Final diameter A, mm.
    pub a_mm: f64,
    /// Day of fastest growth x0.
    pub x0_day: f64,
}

/// One observation of a track on one day (a `fruit_days.csv` row).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedDay {
    /// The track's id.
    pub track: u32,
    /// Day of the season.
    pub day: u32,
    /// Fitted centre in the day's cloud frame and unit.
    pub centre: [f64; 3],
    /// Whether the fit passed the gate.
    pub good: bool,
    /// Transverse diameter, mm.
    pub transverse_mm: f64,
    /// Spheroid volume, mm³.
    pub volume_mm3: f64,
    /// Convex-hull volume, mm³ (NaN where not given).
    pub hull_volume_mm3: f64,
    /// Stage from the colour front.
    pub stage: Stage,
    /// Mean hue, degrees.
    pub hue_deg: f64,
}

/// One track's fitted curve (a `growth.csv` row).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedCurve {
    /// The track's id.
    pub track: u32,
    /// Days with a good fit.
    pub good_days: usize,
    /// Fitted A, mm.
    pub a_mm: f64,
    /// Fitted x0, day.
    pub x0_day: f64,
}

/// The figures (relative errors as fractions; NaN where nothing was measured).
#[derive(Debug, Clone, PartialEq)]
pub struct GrowEvaluation {
    /// Fruit with a true curve.
    pub fruits: usize,
    /// Days with a visible fruit.
    pub days: usize,
    /// Observations scored.
    pub observations: usize,
    /// Observations inside a true fruit (centre within half its radius).
    pub matched: usize,
    /// Observations in no true fruit.
    pub unmatched: usize,
    /// Share of visible fruit-days found.
    pub recall: f64,
    /// Transverse diameter error, median over good fits.
    pub diameter_err_median: f64,
    /// Transverse diameter error, 90th percentile.
    pub diameter_err_p90: f64,
    /// Volume error, median.
    pub volume_err_median: f64,
    /// Volume error, 90th percentile.
    pub volume_err_p90: f64,
    /// Convex-hull volume error against the true volume, median (one-sided clouds make it low).
    pub hull_volume_err_median: f64,
    /// Good fits scored.
    pub good_fits: usize,
    /// Share of matched observations with the true stage.
    pub stage_accuracy: f64,
    /// Share of observations on their fruit's main track whose majority is that fruit.
    pub id_accuracy: f64,
    /// Share of observations of their track's majority fruit.
    pub id_purity: f64,
    /// Tracks holding a matched observation.
    pub tracks: usize,
    /// Curves scored (fruit seen on at least [`CURVE_MIN_DAYS`] good days).
    pub curves_scored: usize,
    /// A error, median.
    pub curve_a_err_median: f64,
    /// A error, largest.
    pub curve_a_err_max: f64,
    /// x0 error in days, median.
    pub curve_x0_err_days_median: f64,
    /// x0 error in days, largest.
    pub curve_x0_err_days_max: f64,
    /// The hue classifier's bounds refitted on this season's samples.
    pub stage_hue_bounds_refit: [f64; 5],
}

pub use truss_core::stats::quantile;

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { f64::NAN } else { a as f64 / b as f64 }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Scores observations and curves against the truth. `None` when no observation lies in a true fruit
/// (the wrong series, say).
#[must_use]
pub fn evaluate(
    truth: &[TruthDay],
    truth_curves: &[TruthCurve],
    observed: &[ObservedDay],
    curves: &[ObservedCurve],
) -> Option<GrowEvaluation> {
    let mut by_day: HashMap<u32, Vec<&TruthDay>> = HashMap::new();
    for t in truth {
        by_day.entry(t.day).or_default().push(t);
    }
    // 1. Each observation to the truth fruit it lies in (centre within half a true radius).
    let (mut d_err, mut v_err, mut h_err) = (Vec::new(), Vec::new(), Vec::new());
    let (mut stage_ok, mut stage_n, mut unmatched, mut matched) = (0usize, 0usize, 0usize, 0usize);
    let mut by_track: HashMap<u32, Vec<u32>> = HashMap::new();
    let mut hue_samples = Vec::new();
    let mut seen_truth: HashMap<u32, HashSet<u32>> = HashMap::new();
    for o in observed {
        let Some(t) = by_day.get(&o.day).and_then(|v| {
            v.iter()
                .map(|t| (t, dist(&o.centre, &t.centre)))
                .filter(|(t, d)| *d <= 0.5 * t.transverse_mm / 2000.0 * t.units_per_m)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(t, _)| *t)
        }) else {
            unmatched += 1;
            continue;
        };
        matched += 1;
        seen_truth.entry(o.day).or_default().insert(t.fruit);
        by_track.entry(o.track).or_default().push(t.fruit);
        if o.good {
            d_err.push((o.transverse_mm - t.transverse_mm).abs() / t.transverse_mm);
            v_err.push((o.volume_mm3 - t.volume_mm3).abs() / t.volume_mm3);
            if o.hull_volume_mm3.is_finite() {
                h_err.push((o.hull_volume_mm3 - t.volume_mm3).abs() / t.volume_mm3);
            }
        }
        stage_n += 1;
        stage_ok += usize::from(o.stage == t.stage);
        hue_samples.push((o.hue_deg, t.stage));
    }
    if matched == 0 {
        return None;
    }
    // 2. Identity: an observation is right when its track is its fruit's main track (the one holding most
    // of that fruit's observations) and that track's majority is the fruit — so both a track that swaps
    // fruit and a fruit split over tracks count against it. `id_purity` is the majority share alone.
    let mut majority: HashMap<u32, (u32, usize)> = HashMap::new();
    let mut per_fruit: HashMap<u32, HashMap<u32, usize>> = HashMap::new();
    let mut purity_ok = 0usize;
    for (track, ids) in &by_track {
        let mut counts: HashMap<u32, usize> = HashMap::new();
        for id in ids {
            *counts.entry(*id).or_default() += 1;
            *per_fruit.entry(*id).or_default().entry(*track).or_default() += 1;
        }
        let (best, n) = counts
            .iter()
            .max_by_key(|(id, n)| (**n, std::cmp::Reverse(**id)))
            .map_or((0, 0), |(a, b)| (*a, *b));
        purity_ok += n;
        majority.insert(*track, (best, n));
    }
    let id_n: usize = by_track.values().map(Vec::len).sum();
    let id_ok: usize = per_fruit
        .iter()
        .filter_map(|(fruit, tracks)| {
            let (main, n) = tracks.iter().max_by_key(|(t, n)| (**n, std::cmp::Reverse(**t)))?;
            (majority.get(main).map(|m| m.0) == Some(*fruit)).then_some(*n)
        })
        .sum();
    // 3. Curves of fruit seen on ≥ 10 days, against the truth curve; one track per truth fruit (its longest).
    let truth_curve: HashMap<u32, &TruthCurve> = truth_curves.iter().map(|c| (c.fruit, c)).collect();
    let mut best_track: HashMap<u32, (usize, usize)> = HashMap::new();
    for (r, c) in curves.iter().enumerate() {
        if let Some(&(fruit, n)) = majority.get(&c.track)
            && c.good_days >= CURVE_MIN_DAYS
            && n * 2 > c.good_days
            && best_track.get(&fruit).is_none_or(|b| c.good_days > b.1)
        {
            best_track.insert(fruit, (r, c.good_days));
        }
    }
    let (mut a_err, mut x0_err) = (Vec::new(), Vec::new());
    for (fruit, (r, _)) in &best_track {
        let c = &curves[*r];
        if let Some(t) = truth_curve.get(fruit)
            && c.a_mm.is_finite()
        {
            a_err.push((c.a_mm - t.a_mm).abs() / t.a_mm);
            x0_err.push((c.x0_day - t.x0_day).abs());
        }
    }
    let found: usize = seen_truth.values().map(HashSet::len).sum();
    Some(GrowEvaluation {
        fruits: truth_curves.len(),
        days: by_day.len(),
        observations: observed.len(),
        matched,
        unmatched,
        recall: ratio(found, truth.len()),
        diameter_err_median: quantile(&d_err, 0.5),
        diameter_err_p90: quantile(&d_err, 0.9),
        volume_err_median: quantile(&v_err, 0.5),
        volume_err_p90: quantile(&v_err, 0.9),
        hull_volume_err_median: median(h_err),
        good_fits: d_err.len(),
        stage_accuracy: ratio(stage_ok, stage_n),
        id_accuracy: ratio(id_ok, id_n),
        id_purity: ratio(purity_ok, id_n),
        tracks: by_track.len(),
        curves_scored: a_err.len(),
        curve_a_err_median: quantile(&a_err, 0.5),
        curve_a_err_max: a_err.iter().copied().fold(f64::NAN, f64::max),
        curve_x0_err_days_median: quantile(&x0_err, 0.5),
        curve_x0_err_days_max: x0_err.iter().copied().fold(f64::NAN, f64::max),
        stage_hue_bounds_refit: fit_hue_bounds(&hue_samples, &HUE_BOUNDS),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two fruit over 12 days, observed with 1 % and 3 % size errors, one track swapping onto the other
    /// fruit on its last day: every figure equals its hand count.
    #[test]
    fn figures_equal_hand_counts() {
        let mut truth = Vec::new();
        let mut observed = Vec::new();
        for day in 0..12 {
            for fruit in 0..2u32 {
                let centre = [f64::from(fruit) * 0.1, 0.0, 0.0];
                truth.push(TruthDay {
                    day,
                    fruit,
                    centre,
                    units_per_m: 1.0,
                    transverse_mm: 20.0,
                    volume_mm3: 4000.0,
                    stage: Stage::Green,
                });
                let swapped = fruit == 0 && day == 11;
                observed.push(ObservedDay {
                    track: fruit,
                    day,
                    centre: if swapped { [0.1, 0.001, 0.0] } else { centre },
                    good: true,
                    transverse_mm: 20.0 * if fruit == 0 { 1.01 } else { 1.03 },
                    volume_mm3: 4000.0,
                    hull_volume_mm3: 3600.0,
                    stage: if day < 6 { Stage::Green } else { Stage::Red },
                    hue_deg: 110.0,
                });
            }
        }
        // An observation in no fruit.
        observed.push(ObservedDay {
            centre: [5.0, 5.0, 5.0],
            ..observed[0]
        });
        let curves = [
            ObservedCurve {
                track: 0,
                good_days: 12,
                a_mm: 30.3,
                x0_day: 14.5,
            },
            ObservedCurve {
                track: 1,
                good_days: 12,
                a_mm: 29.4,
                x0_day: 13.0,
            },
        ];
        let truth_curves = [
            TruthCurve {
                fruit: 0,
                a_mm: 30.0,
                x0_day: 14.0,
            },
            TruthCurve {
                fruit: 1,
                a_mm: 30.0,
                x0_day: 14.0,
            },
        ];
        let e = evaluate(&truth, &truth_curves, &observed, &curves).unwrap();
        assert_eq!((e.matched, e.unmatched, e.days, e.fruits), (24, 1, 12, 2));
        // Day 11 shows fruit 1 twice and fruit 0 not at all: 23 of 24 fruit-days found.
        assert!((e.recall - 23.0 / 24.0).abs() < 1e-12);
        // 12 errors of 1 % (track 0, the swapped day included), 12 of 3 %: median midway, 2 %.
        assert!((e.diameter_err_median - 0.02).abs() < 1e-9);
        assert!((e.hull_volume_err_median - 0.1).abs() < 1e-12);
        assert!((e.stage_accuracy - 12.0 / 24.0).abs() < 1e-12);
        // Track 0 holds 11 of fruit 0 and 1 of fruit 1 (fruit 1's main track is track 1): 23 of 24 right.
        assert!((e.id_accuracy - 23.0 / 24.0).abs() < 1e-12);
        assert_eq!(e.curves_scored, 2);
        assert!((e.curve_a_err_median - 0.015).abs() < 1e-12);
        assert!((e.curve_x0_err_days_max - 1.0).abs() < 1e-12);
        assert!(evaluate(&truth, &truth_curves, &observed[24..], &curves).is_none());
    }
}
