//! `truss grow`, `truss sim --preset growth` and `truss bench grow`: seed 003's season of point clouds to
//! fruit tables and growth curves.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_grow::day::{DayResult, DaySettings};
use truss_grow::season::{FruitCurves, LinkSettings, fruit_curves, link};
use truss_sim::growth::{GrowthConfig, Season, write_season};

/// Which of a series' clouds to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CloudKind {
    /// `day_NNN/cloud.ply`: fused RGB-D, metres, one frame for the season.
    Fused,
    /// `day_NNN/cloud_mvs.ply`: SfM / MVS, unknown unit and frame per day.
    Mvs,
}

impl CloudKind {
    fn file(self) -> &'static str {
        match self {
            Self::Fused => "cloud.ply",
            Self::Mvs => "cloud_mvs.ply",
        }
    }

    /// The name written in grow.json.
    pub fn name(self) -> &'static str {
        match self {
            Self::Fused => "fused",
            Self::Mvs => "mvs",
        }
    }
}

/// Flags of `truss grow`.
#[derive(Args)]
pub struct GrowArgs {
    /// A series folder (`truss sim --preset growth`): series.json and day_NNN/ folders.
    series: PathBuf,
    /// Output folder: fruit_days.csv, growth.csv, growth.svg, grow.json.
    #[arg(long)]
    out: PathBuf,
    /// True diameter of the reference ball, mm (eq. 4).
    #[arg(long, default_value_t = 40.0)]
    reference_diameter_mm: f64,
    /// Which cloud of each day: fused (metric, one frame) or mvs (unknown scale and frame per day).
    #[arg(long, value_enum, default_value = "fused")]
    cloud: CloudKind,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// Days of a series from its series.json.
pub fn series_days(series: &Path) -> Result<u32> {
    let path = series.join("series.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("{}: not a growth series", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?;
    let days = v["days"]
        .as_u64()
        .with_context(|| format!("{}: no \"days\"", path.display()))?;
    u32::try_from(days).with_context(|| format!("{}: days {days} too many", path.display()))
}

/// A day's cloud file.
pub fn day_file(series: &Path, day: u32, kind: CloudKind) -> PathBuf {
    series.join(format!("day_{day:03}")).join(kind.file())
}

/// One track's rows: (day, index of the fruit in that day's result).
struct Track {
    seen: Vec<(u32, usize)>,
    curves: FruitCurves,
}

/// `truss grow`.
pub fn grow(args: &GrowArgs) -> Result<()> {
    if !(args.reference_diameter_mm > 0.0 && args.reference_diameter_mm.is_finite()) {
        bail!(
            "--reference-diameter-mm {} must be a positive length",
            args.reference_diameter_mm
        );
    }
    let days = series_days(&args.series)?;
    let settings = DaySettings {
        reference_mm: args.reference_diameter_mm,
        fallback_mm_per_unit: (args.cloud == CloudKind::Fused).then_some(1000.0),
        ..DaySettings::default()
    };
    // 1. Every day's fruit table; a missing day is a counted skip.
    let mut results: Vec<(u32, DayResult)> = Vec::new();
    let mut missing = Vec::new();
    for day in 0..days {
        let path = day_file(&args.series, day, args.cloud);
        if !path.exists() {
            eprintln!("day {day}: {} missing, skipped", path.display());
            missing.push(day);
            continue;
        }
        results.push((day, truss_pipeline::cloud::analyse_ply(&path, &settings)?));
    }
    // 2. Identity across days.
    let link_settings = LinkSettings {
        register: args.cloud == CloudKind::Mvs,
        ..LinkSettings::default()
    };
    let centres: Vec<Vec<[f64; 3]>> = results
        .iter()
        .map(|(_, r)| r.fruit.iter().map(|f| f.centre_mm).collect())
        .collect();
    let landmarks: Vec<Vec<[f64; 3]>> = results.iter().map(|(_, r)| r.landmarks.clone()).collect();
    let links = link(&centres, &landmarks, &link_settings);
    // 3. Curves per track (good fits only).
    let tracks: Vec<Track> = links
        .iter()
        .map(|l| {
            let seen: Vec<(u32, usize)> = l
                .iter()
                .enumerate()
                .filter_map(|(t, i)| i.map(|i| (results[t].0, i)))
                .collect();
            let samples: Vec<(f64, f64, truss_grow::Stage)> = seen
                .iter()
                .filter_map(|&(day, i)| {
                    let t = results.iter().position(|(d, _)| *d == day)?;
                    let f = &results[t].1.fruit[i];
                    f.good.then_some((f64::from(day), f.size.transverse, f.stage))
                })
                .collect();
            Track {
                curves: fruit_curves(&samples, &link_settings),
                seen,
            }
        })
        .collect();
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    write_fruit_days(&args.out.join("fruit_days.csv"), &results, &tracks)?;
    write_growth(&args.out.join("growth.csv"), &tracks)?;
    std::fs::write(args.out.join("growth.svg"), svg(&results, &tracks))?;
    let observations: usize = results.iter().map(|(_, r)| r.fruit.len()).sum();
    let summary = serde_json::json!({
        "series": args.series.display().to_string(),
        "cloud": args.cloud.name(),
        "days": results.len(),
        "days_missing": missing,
        "fruits": tracks.len(),
        "observations": observations,
        "good_fits": results.iter().map(|(_, r)| r.fruit.iter().filter(|f| f.good).count()).sum::<usize>(),
        "rejected_clusters": results.iter().map(|(_, r)| r.rejected).sum::<usize>(),
        "days_without_reference": results.iter().filter(|(_, r)| r.reference.is_none()).count(),
        "curves": tracks.iter().filter(|t| t.curves.size.is_some()).count(),
    });
    std::fs::write(
        args.out.join("grow.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{} days ({} missing), {} fruit tracks from {observations} observations, {} curves; wrote {}",
            results.len(),
            missing.len(),
            tracks.len(),
            summary["curves"],
            args.out.display()
        );
    }
    Ok(())
}

fn write_fruit_days(path: &Path, results: &[(u32, DayResult)], tracks: &[Track]) -> Result<()> {
    let mut s = String::from(
        "fruit,day,points,cx_mm,cy_mm,cz_mm,cloud_x,cloud_y,cloud_z,mm_per_unit,semi_a_mm,semi_b_mm,semi_c_mm,\
         vertical_mm,transverse_mm,volume_mm3,hull_volume_mm3,shape_index,rms_mm,coverage,good,ab_slope,hue_deg,mean_l,mean_a,mean_b,k_index,red_share,stage,stage_hue\n",
    );
    let mut rows: Vec<(u32, usize, String)> = Vec::new();
    for (k, tr) in tracks.iter().enumerate() {
        for &(day, i) in &tr.seen {
            let Some((_, r)) = results.iter().find(|(d, _)| *d == day) else {
                continue;
            };
            let f = &r.fruit[i];
            let (c, w, e) = (f.centre_mm, f.centre_cloud, f.ellipsoid.semi_axes);
            let mut line = String::new();
            let _ = write!(
                line,
                "{k},{day},{},{:.3},{:.3},{:.3},{:.6},{:.6},{:.6},{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.1},{:.1},{:.4},{:.4},{:.3},{},{:.4},{:.2},{:.2},{:.2},{:.2},{:.4},{:.4},{},{}",
                f.points,
                c[0],
                c[1],
                c[2],
                w[0],
                w[1],
                w[2],
                r.mm_per_unit,
                e[0],
                e[1],
                e[2],
                f.size.vertical,
                f.size.transverse,
                f.size.volume,
                f.hull_volume,
                f.size.shape_index,
                f.quality.rms,
                f.quality.coverage,
                u8::from(f.good),
                f.colour.slope,
                f.colour.hue_deg,
                f.colour.l,
                f.colour.a,
                f.colour.b,
                f.k_index,
                f.red_share,
                f.stage.name(),
                f.stage_hue.name()
            );
            rows.push((day, k, line));
        }
    }
    rows.sort_by_key(|r| (r.0, r.1));
    for (_, _, l) in rows {
        s.push_str(&l);
        s.push('\n');
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

fn write_growth(path: &Path, tracks: &[Track]) -> Result<()> {
    let mut s = String::from(
        "fruit,days_seen,good_days,a_mm,x0_day,d_per_day,g_max_mm_per_day,r2,plateau95_day,ripen_a,ripen_x0_day,ripen_d_per_day,ripen_g_max,ripen_r2,harvest_day\n",
    );
    let nan = f64::NAN;
    for (k, t) in tracks.iter().enumerate() {
        let c = &t.curves;
        let (a, x0, d, g, r2) = c.size.map_or((nan, nan, nan, nan, nan), |f| {
            (f.curve.a, f.curve.x0, f.curve.d, f.curve.g_max(), f.r2)
        });
        let (ra, rx, rd, rg, rr) = c.ripeness.map_or((nan, nan, nan, nan, nan), |f| {
            (f.curve.a, f.curve.x0, f.curve.d, f.curve.g_max(), f.r2)
        });
        let _ = writeln!(
            s,
            "{k},{},{},{a:.4},{x0:.4},{d:.5},{g:.4},{r2:.5},{:.2},{ra:.4},{rx:.4},{rd:.5},{rg:.4},{rr:.5},{:.2}",
            t.seen.len(),
            c.days,
            c.plateau_day,
            c.harvest_day
        );
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

/// Like the seed's Fig. 9: size (left) and stage (right) over days, points and fitted curves per fruit.
fn svg(results: &[(u32, DayResult)], tracks: &[Track]) -> String {
    const W: f64 = 900.0;
    const H: f64 = 360.0;
    const PAD: f64 = 40.0;
    let max_day = results.last().map_or(1.0, |(d, _)| f64::from(*d).max(1.0));
    let panel_w = (W - 3.0 * PAD) / 2.0;
    let x_of = |panel: f64, day: f64| PAD + panel * (panel_w + PAD) + day / max_day * panel_w;
    let y_of = |v: f64, top: f64| H - PAD - v / top * (H - 2.0 * PAD);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    for (panel, (label, top)) in [
        ("transverse diameter (mm) / day", 45.0),
        ("stage 0 green … 5 red / day", 5.5),
    ]
    .iter()
    .enumerate()
    {
        let p = panel as f64;
        let _ = writeln!(
            s,
            "<rect x=\"{:.1}\" y=\"{PAD}\" width=\"{panel_w:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"black\"/><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"12\">{label}</text>",
            x_of(p, 0.0),
            H - 2.0 * PAD,
            x_of(p, 0.0),
            PAD - 8.0
        );
        for tick in 0..=4 {
            let v = top * f64::from(tick) / 4.0;
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" text-anchor=\"end\">{v:.0}</text>",
                x_of(p, 0.0) - 3.0,
                y_of(v, *top) + 3.0
            );
            let d = max_day * f64::from(tick) / 4.0;
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" text-anchor=\"middle\">{d:.0}</text>",
                x_of(p, d),
                H - PAD + 12.0
            );
        }
        for (k, t) in tracks.iter().enumerate() {
            let hue = (k * 47) % 360;
            let colour = format!("hsl({hue},70%,40%)");
            for &(day, i) in &t.seen {
                let Some((_, r)) = results.iter().find(|(d, _)| *d == day) else {
                    continue;
                };
                let f = &r.fruit[i];
                let v = if panel == 0 {
                    f.size.transverse
                } else {
                    f.stage.index() as f64
                };
                if v.is_finite() && v <= *top {
                    let _ = writeln!(
                        s,
                        "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2\" fill=\"{colour}\"/>",
                        x_of(p, f64::from(day)),
                        y_of(v, *top)
                    );
                }
            }
            let fit = if panel == 0 {
                t.curves.size
            } else {
                t.curves.ripeness
            };
            if let Some(f) = fit {
                let pts: Vec<String> = (0..=100)
                    .map(|j| {
                        let d = max_day * f64::from(j) / 100.0;
                        format!(
                            "{:.1},{:.1}",
                            x_of(p, d),
                            y_of(f.curve.eval(d).clamp(0.0, *top), *top)
                        )
                    })
                    .collect();
                let _ = writeln!(
                    s,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1\"/>",
                    pts.join(" ")
                );
            }
        }
    }
    s.push_str("</svg>\n");
    s
}

/// `truss sim --preset growth`: a season of daily clouds.
pub fn sim_growth(seed: u64, days: u32, season: &str, out: &Path) -> Result<()> {
    if days == 0 {
        bail!("--days must be at least 1");
    }
    let config = GrowthConfig {
        seed,
        days,
        season: Season::from_name(season)?,
        plants: 1,
    };
    let start = std::time::Instant::now();
    let points = write_season(config, out).with_context(|| format!("writing {}", out.display()))?;
    println!(
        "wrote {} ({days} days, {season}, seed {seed}, {points} fused points) in {:.1} s",
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
