//! `truss eval-grow`: a `truss grow` folder against the simulated season's exact truth.

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_grow::Stage;
use truss_grow::colour::{HUE_BOUNDS, fit_hue_bounds};
use truss_sim::growth::Similarity;

/// Flags of `truss eval-grow`.
#[derive(Args)]
pub struct EvalGrowArgs {
    /// The series (its gt/ folder holds the truth).
    series: PathBuf,
    /// The `truss grow` output folder.
    dir: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Fewest days a fruit must be seen for its curve to be scored (the bar).
const CURVE_MIN_DAYS: usize = 10;

/// A CSV: header → column index, and rows of fields.
struct Table {
    cols: HashMap<String, usize>,
    rows: Vec<Vec<String>>,
    path: PathBuf,
}

impl Table {
    fn open(path: PathBuf) -> Result<Self> {
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let mut lines = text.lines();
        let header = lines
            .next()
            .with_context(|| format!("{}: empty", path.display()))?;
        let cols = header
            .split(',')
            .enumerate()
            .map(|(i, h)| (h.to_string(), i))
            .collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        Ok(Self { cols, rows, path })
    }
    fn f(&self, row: usize, col: &str) -> Result<f64> {
        let c = *self
            .cols
            .get(col)
            .with_context(|| format!("{}: no column {col}", self.path.display()))?;
        let v = &self.rows[row][c];
        v.parse()
            .with_context(|| format!("{}:{}: {col} = {v:?}", self.path.display(), row + 2))
    }
    fn s(&self, row: usize, col: &str) -> Result<&str> {
        let c = *self
            .cols
            .get(col)
            .with_context(|| format!("{}: no column {col}", self.path.display()))?;
        Ok(&self.rows[row][c])
    }
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

struct TruthDay {
    fruit: u32,
    centre: [f64; 3],
    transverse: f64,
    volume: f64,
    stage: Stage,
}

/// `truss eval-grow`.
pub fn eval_grow(args: &EvalGrowArgs) -> Result<()> {
    let grow: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(args.dir.join("grow.json"))
            .with_context(|| format!("{}: not a truss grow folder", args.dir.display()))?,
    )?;
    let mvs = grow["cloud"].as_str() == Some("mvs");
    // 1. Truth per day (visible fruit), each centre in that day's cloud frame.
    let gt = Table::open(args.series.join("gt/fruit_days.csv"))?;
    let tf = Table::open(args.series.join("gt/transforms.csv"))?;
    let curves = Table::open(args.series.join("gt/curves.csv"))?;
    let mut sims: HashMap<u32, Similarity> = HashMap::new();
    for r in 0..tf.rows.len() {
        let q = [tf.f(r, "qw")?, tf.f(r, "qx")?, tf.f(r, "qy")?, tf.f(r, "qz")?];
        sims.insert(
            tf.f(r, "day")? as u32,
            Similarity {
                s: tf.f(r, "scale")?,
                q,
                t: [tf.f(r, "tx")?, tf.f(r, "ty")?, tf.f(r, "tz")?],
            },
        );
    }
    let mut truth: HashMap<u32, Vec<TruthDay>> = HashMap::new();
    for r in 0..gt.rows.len() {
        if gt.f(r, "visible")? < 0.5 {
            continue;
        }
        let day = gt.f(r, "day")? as u32;
        let c = [gt.f(r, "cx_m")?, gt.f(r, "cy_m")?, gt.f(r, "cz_m")?];
        let centre = if mvs {
            sims.get(&day)
                .with_context(|| format!("no transform for day {day}"))?
                .apply(c)
        } else {
            c
        };
        let stage = Stage::from_name(gt.s(r, "stage")?)
            .with_context(|| format!("bad stage in {}", gt.path.display()))?;
        truth.entry(day).or_default().push(TruthDay {
            fruit: gt.f(r, "fruit")? as u32,
            centre,
            transverse: gt.f(r, "transverse_mm")?,
            volume: gt.f(r, "volume_mm3")?,
            stage,
        });
    }
    // 2. Each observation to the truth fruit it lies in (centre within half a true radius).
    let est = Table::open(args.dir.join("fruit_days.csv"))?;
    let (mut d_err, mut v_err) = (Vec::new(), Vec::new());
    let (mut stage_ok, mut stage_n, mut unmatched, mut matched) = (0usize, 0usize, 0usize, 0usize);
    let mut by_track: HashMap<u32, Vec<u32>> = HashMap::new();
    let mut hue_samples = Vec::new();
    let mut seen_truth: HashMap<u32, std::collections::HashSet<u32>> = HashMap::new();
    for r in 0..est.rows.len() {
        let day = est.f(r, "day")? as u32;
        let p = [est.f(r, "cloud_x")?, est.f(r, "cloud_y")?, est.f(r, "cloud_z")?];
        let unit_m = if mvs {
            sims.get(&day).map_or(1.0, |s| s.s)
        } else {
            1.0
        };
        let Some(t) = truth.get(&day).and_then(|v| {
            v.iter()
                .map(|t| {
                    (
                        t,
                        ((p[0] - t.centre[0]).powi(2)
                            + (p[1] - t.centre[1]).powi(2)
                            + (p[2] - t.centre[2]).powi(2))
                        .sqrt(),
                    )
                })
                .filter(|(t, d)| *d <= 0.5 * t.transverse / 2000.0 * unit_m)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(t, _)| t)
        }) else {
            unmatched += 1;
            continue;
        };
        matched += 1;
        seen_truth.entry(day).or_default().insert(t.fruit);
        by_track
            .entry(est.f(r, "fruit")? as u32)
            .or_default()
            .push(t.fruit);
        if est.f(r, "good")? > 0.5 {
            d_err.push((est.f(r, "transverse_mm")? - t.transverse).abs() / t.transverse);
            v_err.push((est.f(r, "volume_mm3")? - t.volume).abs() / t.volume);
        }
        let stage = Stage::from_name(est.s(r, "stage")?).unwrap_or(Stage::Green);
        stage_n += 1;
        stage_ok += usize::from(stage == t.stage);
        hue_samples.push((est.f(r, "hue_deg")?, t.stage));
    }
    // 3. Identity: an observation is right when its track is its fruit's main track (the one holding most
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
    // 4. Curves of fruit seen on ≥ 10 days, against the truth curve; one track per truth fruit (its longest).
    let growth = Table::open(args.dir.join("growth.csv"))?;
    let mut truth_curve: HashMap<u32, (f64, f64)> = HashMap::new();
    for r in 0..curves.rows.len() {
        truth_curve.insert(
            curves.f(r, "fruit")? as u32,
            (curves.f(r, "a_mm")?, curves.f(r, "x0_day")?),
        );
    }
    let mut best_track: HashMap<u32, (usize, usize)> = HashMap::new();
    for r in 0..growth.rows.len() {
        let track = growth.f(r, "fruit")? as u32;
        let days = growth.f(r, "good_days")? as usize;
        if let Some(&(fruit, n)) = majority.get(&track)
            && days >= CURVE_MIN_DAYS
            && n * 2 > days
            && best_track.get(&fruit).is_none_or(|b| days > b.1)
        {
            best_track.insert(fruit, (r, days));
        }
    }
    let (mut a_err, mut x0_err) = (Vec::new(), Vec::new());
    for (fruit, (r, _)) in &best_track {
        let (a, x0) = (growth.f(*r, "a_mm")?, growth.f(*r, "x0_day")?);
        if let Some((ta, tx)) = truth_curve.get(fruit)
            && a.is_finite()
        {
            a_err.push((a - ta).abs() / ta);
            x0_err.push((x0 - tx).abs());
        }
    }
    let visible: usize = truth.values().map(Vec::len).sum();
    let found: usize = seen_truth.values().map(std::collections::HashSet::len).sum();
    if matched == 0 {
        bail!(
            "no observation of {} lies in a true fruit: wrong series?",
            args.dir.display()
        );
    }
    let ratio = |a: usize, b: usize| if b == 0 { f64::NAN } else { a as f64 / b as f64 };
    let refit = fit_hue_bounds(&hue_samples, &HUE_BOUNDS);
    let out = serde_json::json!({
        "cloud": if mvs { "mvs" } else { "fused" },
        "fruits": truth_curve.len(),
        "days": truth.len(),
        "observations": est.rows.len(),
        "matched": matched,
        "unmatched": unmatched,
        "recall": ratio(found, visible),
        "diameter_err_median": quantile(&mut d_err.clone(), 0.5),
        "diameter_err_p90": quantile(&mut d_err.clone(), 0.9),
        "volume_err_median": quantile(&mut v_err.clone(), 0.5),
        "volume_err_p90": quantile(&mut v_err.clone(), 0.9),
        "good_fits": d_err.len(),
        "stage_accuracy": ratio(stage_ok, stage_n),
        "id_accuracy": ratio(id_ok, id_n),
        "id_purity": ratio(purity_ok, id_n),
        "tracks": by_track.len(),
        "curves_scored": a_err.len(),
        "curve_a_err_median": quantile(&mut a_err.clone(), 0.5),
        "curve_a_err_max": a_err.iter().copied().fold(f64::NAN, f64::max),
        "curve_x0_err_days_median": quantile(&mut x0_err.clone(), 0.5),
        "curve_x0_err_days_max": x0_err.iter().copied().fold(f64::NAN, f64::max),
        "stage_hue_bounds_refit": refit.to_vec(),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for (k, v) in out.as_object().into_iter().flatten() {
            println!("{k:>26}: {v}");
        }
    }
    Ok(())
}
