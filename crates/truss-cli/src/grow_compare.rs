//! `truss grow-compare A B`: two `truss grow` folders (two seasons, say summer and winter) side by side —
//! the medians of each fruit's growth curve and its plateau and harvest days (truss_grow::compare).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use truss_grow::compare::{CurveRow, SeasonSummary, summarise};

use truss_io::Table;

/// Flags of `truss grow-compare`.
#[derive(Args)]
pub struct GrowCompareArgs {
    /// The first `truss grow` output folder (its growth.csv).
    a: PathBuf,
    /// The second.
    b: PathBuf,
    /// Fewest good days a fruit's curve needs to count (the curve bar uses 10).
    #[arg(long, default_value_t = 10)]
    min_days: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// A folder's growth.csv as curve rows.
fn curves(dir: &std::path::Path) -> Result<Vec<CurveRow>> {
    let t = Table::read(&dir.join("growth.csv"))?;
    (0..t.len())
        .map(|r| {
            Ok(CurveRow {
                good_days: t.number(r, "good_days")? as usize,
                a_mm: t.number(r, "a_mm")?,
                x0_day: t.number(r, "x0_day")?,
                d_per_day: t.number(r, "d_per_day")?,
                g_max_mm_per_day: t.number(r, "g_max_mm_per_day")?,
                plateau95_day: t.number(r, "plateau95_day")?,
                harvest_day: t.number(r, "harvest_day").unwrap_or(f64::NAN),
            })
        })
        .collect()
}

fn json(s: &SeasonSummary) -> serde_json::Value {
    serde_json::json!({
        "fruit": s.fruit,
        "a_mm": s.a_mm,
        "x0_day": s.x0_day,
        "d_per_day": s.d_per_day,
        "g_max_mm_per_day": s.g_max_mm_per_day,
        "plateau95_day": s.plateau95_day,
        "days_x0_to_plateau": s.days_x0_to_plateau,
        "harvest_day": s.harvest_day,
    })
}

/// `truss grow-compare`.
pub fn grow_compare(args: &GrowCompareArgs) -> Result<()> {
    let (a, b) = (
        summarise(&curves(&args.a)?, args.min_days),
        summarise(&curves(&args.b)?, args.min_days),
    );
    if a.fruit == 0 || b.fruit == 0 {
        bail!(
            "no fruit curve with at least {} good days in {}",
            args.min_days,
            if a.fruit == 0 { &args.a } else { &args.b }.display()
        );
    }
    if args.json {
        let out = serde_json::json!({ "a": json(&a), "b": json(&b), "min_days": args.min_days });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("medians over fruit with >= {} good days", args.min_days);
    println!("{:<22} {:>12} {:>12} {:>8}", "", "A", "B", "B / A");
    let rows: [(&str, f64, f64); 8] = [
        ("fruit", a.fruit as f64, b.fruit as f64),
        ("A (mm)", a.a_mm, b.a_mm),
        ("x0 (day)", a.x0_day, b.x0_day),
        ("d (1/day)", a.d_per_day, b.d_per_day),
        ("g_max (mm/day)", a.g_max_mm_per_day, b.g_max_mm_per_day),
        ("plateau 95 % (day)", a.plateau95_day, b.plateau95_day),
        ("x0 to plateau (days)", a.days_x0_to_plateau, b.days_x0_to_plateau),
        ("harvest (day)", a.harvest_day, b.harvest_day),
    ];
    for (name, x, y) in rows {
        println!("{name:<22} {x:>12.3} {y:>12.3} {:>8.3}", y / x);
    }
    Ok(())
}
