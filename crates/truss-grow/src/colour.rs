//! Ripeness from colour (seed 003 §3.7): per-point CIELAB (truss-core's D65 conversion), the slope of each
//! fruit's a*–b* scatter, its mean hue, and a stage classifier on them.

use truss_core::{Lab, lab_from_srgb};

/// The six USDA ripening stages the seed's colour table grades (by the share of the surface that is red:
/// none, < 10 %, 10–30 %, 30–60 %, 60–90 %, > 90 %).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// Entirely green.
    Green,
    /// First colour, under a tenth of the surface.
    Breaker,
    /// 10–30 % coloured.
    Turning,
    /// 30–60 % pink or red.
    Pink,
    /// 60–90 % red.
    LightRed,
    /// Over 90 % red.
    Red,
}

impl Stage {
    /// All stages, least ripe first.
    pub const ALL: [Stage; 6] = [
        Stage::Green,
        Stage::Breaker,
        Stage::Turning,
        Stage::Pink,
        Stage::LightRed,
        Stage::Red,
    ];

    /// The stage's name as the tables write it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Stage::Green => "green",
            Stage::Breaker => "breaker",
            Stage::Turning => "turning",
            Stage::Pink => "pink",
            Stage::LightRed => "light_red",
            Stage::Red => "red",
        }
    }

    /// Parses [`Stage::name`].
    #[must_use]
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|st| st.name() == s)
    }

    /// The stage of a surface whose share `red` (in [0, 1]) is coloured, by the USDA bounds.
    #[must_use]
    pub fn from_red_share(red: f64) -> Self {
        match red {
            r if r <= 0.0 => Stage::Green,
            r if r < 0.1 => Stage::Breaker,
            r if r < 0.3 => Stage::Turning,
            r if r < 0.6 => Stage::Pink,
            r if r < 0.9 => Stage::LightRed,
            _ => Stage::Red,
        }
    }

    /// 0 (green) … 5 (red).
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Colour summary of one fruit's points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourStats {
    /// Mean L*.
    pub l: f64,
    /// Mean a*.
    pub a: f64,
    /// Mean b*.
    pub b: f64,
    /// The least-squares slope of b* on a* over the points (seed §3.7, Fig. 8); NaN with no a* spread.
    pub slope: f64,
    /// Hue angle of the mean colour, degrees (atan2(b*, a*)): about 110° green, 40° red.
    pub hue_deg: f64,
}

/// Clouds smaller than this convert every point directly; larger ones convert each distinct colour once.
const DISTINCT_COLOURS_FROM: usize = 65_536;

/// CIELAB of 8-bit sRGB points, as `[L*, a*, b*]` (truss-core's conversion). A large cloud repeats its
/// 8-bit colours, so each distinct colour is converted once (in parallel) and looked up per point: the
/// values are the same as converting every point.
#[must_use]
pub fn lab_points(rgb: &[[u8; 3]]) -> Vec<[f64; 3]> {
    use rayon::prelude::*;
    let lab = |c: [u8; 3]| {
        let Lab { l, a, b } = lab_from_srgb(c);
        [l, a, b]
    };
    if rgb.len() < DISTINCT_COLOURS_FROM {
        return rgb.par_iter().map(|&c| lab(c)).collect();
    }
    let key = |c: &[u8; 3]| u32::from(c[0]) << 16 | u32::from(c[1]) << 8 | u32::from(c[2]);
    let mut distinct: Vec<u32> = rgb.par_iter().map(key).collect();
    distinct.par_sort_unstable();
    distinct.dedup();
    let table: Vec<[f64; 3]> = distinct
        .par_iter()
        .map(|&k| lab([(k >> 16) as u8, (k >> 8) as u8, k as u8]))
        .collect();
    rgb.par_iter()
        .map(|c| {
            let k = key(c);
            table[distinct.partition_point(|&d| d < k)]
        })
        .collect()
}

/// Means, a*–b* slope and hue of a fruit's CIELAB points (`None` when empty).
#[must_use]
pub fn colour_stats(lab: &[[f64; 3]]) -> Option<ColourStats> {
    if lab.is_empty() {
        return None;
    }
    let n = lab.len() as f64;
    let mean = lab
        .iter()
        .fold([0.0; 3], |s, c| [s[0] + c[0], s[1] + c[1], s[2] + c[2]])
        .map(|v| v / n);
    let (mut sab, mut saa) = (0.0, 0.0);
    for c in lab {
        sab += (c[1] - mean[1]) * (c[2] - mean[2]);
        saa += (c[1] - mean[1]).powi(2);
    }
    let slope = if saa > 0.0 { sab / saa } else { f64::NAN };
    Some(ColourStats {
        l: mean[0],
        a: mean[1],
        b: mean[2],
        slope,
        hue_deg: mean[2].atan2(mean[1]).to_degrees(),
    })
}

/// Hue bounds (degrees) between successive stages, ripest last: a fruit whose mean hue is above
/// `HUE_BOUNDS[0]` is green, between `[0]` and `[1]` breaker, …, below `[4]` red. Fitted on simulated truth
/// only: [`fit_hue_bounds`] over the training seasons of docs/grow.md (seed 1 summer, seed 2 winter, 60 days;
/// `truss eval-grow` prints the refit of any season as `stage_hue_bounds_refit`).
pub const HUE_BOUNDS: [f64; 5] = [116.17, 107.83, 86.31, 56.8, 39.27];

/// The stage of a mean hue by [`HUE_BOUNDS`].
#[must_use]
pub fn classify_stage(stats: &ColourStats, bounds: &[f64; 5]) -> Stage {
    let k = bounds.iter().take_while(|&&b| stats.hue_deg < b).count();
    Stage::ALL[k]
}

/// Fits the five hue bounds to labelled samples `(hue_deg, stage)`: each bound is the cut between two
/// successive stages that misclassifies fewest of their samples (ties: the midpoint of the best run).
/// Stages without samples keep `fallback`'s bound.
#[must_use]
pub fn fit_hue_bounds(samples: &[(f64, Stage)], fallback: &[f64; 5]) -> [f64; 5] {
    let mut out = *fallback;
    for (k, bound) in out.iter_mut().enumerate() {
        let (lo_stage, hi_stage) = (Stage::ALL[k], Stage::ALL[k + 1]);
        // Less ripe stage has the larger hue.
        let mut pts: Vec<(f64, bool)> = samples
            .iter()
            .filter(|(_, s)| *s == lo_stage || *s == hi_stage)
            .map(|&(h, s)| (h, s == hi_stage))
            .collect();
        if pts.iter().all(|p| p.1) || pts.iter().all(|p| !p.1) {
            continue;
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Cut after position i: samples 0..=i are called ripe (hi), the rest lo.
        let mut best = (usize::MAX, 0.0);
        let total_hi = pts.iter().filter(|p| p.1).count();
        let mut hi_below = 0;
        for i in 0..pts.len() - 1 {
            hi_below += usize::from(pts[i].1);
            let lo_below = i + 1 - hi_below;
            let errors = lo_below + (total_hi - hi_below);
            if errors < best.0 {
                best = (errors, (pts[i].0 + pts[i + 1].0) / 2.0);
            }
        }
        *bound = best.1;
    }
    out
}

/// a* above which a point counts as coloured: midway between a green fruit's −20 and a red one's +50.
pub const RED_A_CUT: f64 = 15.0;

/// The share of a fruit's surface that is coloured, from where its colour front lies. Tomatoes colour from
/// the blossom end, so the coloured area is a cap: its pole is the direction from the centre to the
/// coloured points (a* > [`RED_A_CUT`]); with `z` each point's cosine to that pole, `u = (1 − z) / 2` is the
/// share of the area nearer the pole than the point (exact on a sphere, Archimedes), and the front is the
/// cut in `u` that best separates coloured points below it from green ones above. A cloud seen from one
/// side still shows where the front is. The pole comes from the colour, not the shape's axis, which a
/// near-spherical fruit does not define. `offsets` are the points minus the fruit's centre.
#[must_use]
pub fn front_red_share(offsets: &[[f64; 3]], lab: &[[f64; 3]]) -> f64 {
    let red: Vec<bool> = lab.iter().map(|c| c[1] > RED_A_CUT).collect();
    let n_red = red.iter().filter(|&&r| r).count();
    if n_red == 0 {
        return 0.0;
    }
    if n_red == red.len() {
        return 1.0;
    }
    // 1. The pole: mean unit direction of the coloured points.
    let unit = |p: &[f64; 3]| {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
            .sqrt()
            .max(f64::MIN_POSITIVE);
        [p[0] / n, p[1] / n, p[2] / n]
    };
    let mut pole = [0.0; 3];
    for (p, _) in offsets.iter().zip(&red).filter(|(_, r)| **r) {
        let u = unit(p);
        pole = [pole[0] + u[0], pole[1] + u[1], pole[2] + u[2]];
    }
    let pole = unit(&pole);
    // 2. Area coordinate from the pole, and the best cut.
    let mut v: Vec<(f64, bool)> = offsets
        .iter()
        .zip(&red)
        .map(|(p, &r)| {
            let d = unit(p);
            (
                ((1.0 - (d[0] * pole[0] + d[1] * pole[1] + d[2] * pole[2])) / 2.0).clamp(0.0, 1.0),
                r,
            )
        })
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut best, mut green_below, mut red_below) = ((n_red, 0.0), 0, 0);
    for i in 0..v.len() {
        if v[i].1 {
            red_below += 1;
        } else {
            green_below += 1;
        }
        let errors = green_below + (n_red - red_below);
        if errors < best.0 {
            best = (
                errors,
                if i + 1 < v.len() {
                    (v[i].0 + v[i + 1].0) / 2.0
                } else {
                    1.0
                },
            );
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Above the distinct-colour threshold, the looked-up values equal converting every point.
    #[test]
    fn lab_points_by_distinct_colour_equal_direct_conversion() {
        let mut rng = truss_core::rng::Rng::new(3, 0);
        let rgb: Vec<[u8; 3]> = (0..DISTINCT_COLOURS_FROM + 5000)
            .map(|_| [0, 1, 2].map(|_| rng.uniform(0.0, 64.0) as u8 * 4))
            .collect();
        let got = lab_points(&rgb);
        for (c, l) in rgb.iter().zip(&got) {
            let Lab { l: wl, a, b } = lab_from_srgb(*c);
            assert_eq!(*l, [wl, a, b], "{c:?}");
        }
    }

    #[test]
    fn slope_of_a_line() {
        let lab: Vec<[f64; 3]> = (0..20)
            .map(|i| [50.0, f64::from(i), 3.0 + 0.5 * f64::from(i)])
            .collect();
        let s = colour_stats(&lab).unwrap();
        assert!((s.slope - 0.5).abs() < 1e-12);
    }

    #[test]
    fn bounds_fit_separable_samples() {
        let samples: Vec<(f64, Stage)> = Stage::ALL
            .iter()
            .enumerate()
            .flat_map(|(k, &s)| (0..5).map(move |j| (110.0 - 12.0 * k as f64 - f64::from(j), s)))
            .collect();
        let b = fit_hue_bounds(&samples, &HUE_BOUNDS);
        let stats = |h: f64| ColourStats {
            l: 50.0,
            a: 0.0,
            b: 0.0,
            slope: 0.0,
            hue_deg: h,
        };
        for &(h, s) in &samples {
            assert_eq!(classify_stage(&stats(h), &b), s, "hue {h}");
        }
    }
}
