//! `truss eval-grow`: a `truss grow` folder against the simulated season's exact truth — the files read
//! here, the scoring in `truss_grow::eval`.

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_grow::Stage;
use truss_grow::eval::{ObservedCurve, ObservedDay, TruthCurve, TruthDay, evaluate};
use truss_io::Table;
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

/// `truss eval-grow`: the files read into rows (truth centres carried into each day's cloud frame for MVS
/// clouds), scored by `truss_grow::eval::evaluate`, printed.
pub fn eval_grow(args: &EvalGrowArgs) -> Result<()> {
    let grow: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(args.dir.join("grow.json"))
            .with_context(|| format!("{}: not a truss grow folder", args.dir.display()))?,
    )?;
    let mvs = grow["cloud"].as_str() == Some("mvs");
    // 1. Truth per day (visible fruit), each centre in that day's cloud frame.
    let gt = Table::read(&args.series.join("gt/fruit_days.csv"))?;
    let tf = Table::read(&args.series.join("gt/transforms.csv"))?;
    let curves = Table::read(&args.series.join("gt/curves.csv"))?;
    let mut sims: HashMap<u32, Similarity> = HashMap::new();
    for r in 0..tf.len() {
        let q = [
            tf.number(r, "qw")?,
            tf.number(r, "qx")?,
            tf.number(r, "qy")?,
            tf.number(r, "qz")?,
        ];
        sims.insert(
            tf.number(r, "day")? as u32,
            Similarity {
                s: tf.number(r, "scale")?,
                q,
                t: [tf.number(r, "tx")?, tf.number(r, "ty")?, tf.number(r, "tz")?],
            },
        );
    }
    let mut truth = Vec::new();
    for r in 0..gt.len() {
        if gt.number(r, "visible")? < 0.5 {
            continue;
        }
        let day = gt.number(r, "day")? as u32;
        let c = [
            gt.number(r, "cx_m")?,
            gt.number(r, "cy_m")?,
            gt.number(r, "cz_m")?,
        ];
        let (centre, units_per_m) = if mvs {
            let s = sims
                .get(&day)
                .with_context(|| format!("no transform for day {day}"))?;
            (s.apply(c), s.s)
        } else {
            (c, 1.0)
        };
        truth.push(TruthDay {
            day,
            fruit: gt.number(r, "fruit")? as u32,
            centre,
            units_per_m,
            transverse_mm: gt.number(r, "transverse_mm")?,
            volume_mm3: gt.number(r, "volume_mm3")?,
            stage: Stage::from_name(gt.text(r, "stage")?)
                .with_context(|| format!("bad stage in {}", gt.path().display()))?,
        });
    }
    let truth_curves = (0..curves.len())
        .map(|r| {
            Ok(TruthCurve {
                fruit: curves.number(r, "fruit")? as u32,
                a_mm: curves.number(r, "a_mm")?,
                x0_day: curves.number(r, "x0_day")?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    // 2. The estimates.
    let est = Table::read(&args.dir.join("fruit_days.csv"))?;
    let observed = (0..est.len())
        .map(|r| {
            Ok(ObservedDay {
                track: est.number(r, "fruit")? as u32,
                day: est.number(r, "day")? as u32,
                centre: [
                    est.number(r, "cloud_x")?,
                    est.number(r, "cloud_y")?,
                    est.number(r, "cloud_z")?,
                ],
                good: est.number(r, "good")? > 0.5,
                transverse_mm: est.number(r, "transverse_mm")?,
                volume_mm3: est.number(r, "volume_mm3")?,
                hull_volume_mm3: est.number(r, "hull_volume_mm3").unwrap_or(f64::NAN),
                stage: Stage::from_name(est.text(r, "stage")?).unwrap_or(Stage::Green),
                hue_deg: est.number(r, "hue_deg")?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let growth = Table::read(&args.dir.join("growth.csv"))?;
    let fitted = (0..growth.len())
        .map(|r| {
            Ok(ObservedCurve {
                track: growth.number(r, "fruit")? as u32,
                good_days: growth.number(r, "good_days")? as usize,
                a_mm: growth.number(r, "a_mm")?,
                x0_day: growth.number(r, "x0_day")?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    // 3. Scored and printed.
    let Some(e) = evaluate(&truth, &truth_curves, &observed, &fitted) else {
        bail!(
            "no observation of {} lies in a true fruit: wrong series?",
            args.dir.display()
        );
    };
    let out = serde_json::json!({
        "cloud": if mvs { "mvs" } else { "fused" },
        "fruits": e.fruits,
        "days": e.days,
        "observations": e.observations,
        "matched": e.matched,
        "unmatched": e.unmatched,
        "recall": e.recall,
        "diameter_err_median": e.diameter_err_median,
        "diameter_err_p90": e.diameter_err_p90,
        "volume_err_median": e.volume_err_median,
        "volume_err_p90": e.volume_err_p90,
        "hull_volume_err_median": e.hull_volume_err_median,
        "good_fits": e.good_fits,
        "stage_accuracy": e.stage_accuracy,
        "id_accuracy": e.id_accuracy,
        "id_purity": e.id_purity,
        "tracks": e.tracks,
        "curves_scored": e.curves_scored,
        "curve_a_err_median": e.curve_a_err_median,
        "curve_a_err_max": e.curve_a_err_max,
        "curve_x0_err_days_median": e.curve_x0_err_days_median,
        "curve_x0_err_days_max": e.curve_x0_err_days_max,
        "stage_hue_bounds_refit": e.stage_hue_bounds_refit.to_vec(),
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
