//! `truss bench grow`: DBSCAN on a 1M-point day cloud against scikit-learn's (same features, eps,
//! min_samples, one thread each), and the whole day (cloud → fruit table) on that cloud.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_grow::Dbscan;
use truss_grow::day::{DaySettings, analyse_day};
use truss_sim::growth::{GrowthConfig, GrowthScene, Season};

/// Flags of `truss bench grow`.
#[derive(Args)]
pub struct BenchGrowArgs {
    /// Points wanted in the cloud (plants are added side by side until it has at least this many).
    #[arg(long, default_value_t = 1_000_000)]
    points: usize,
    /// Day of the season simulated (mid-season fruit are large).
    #[arg(long, default_value_t = 30)]
    day: u32,
    /// A Python with numpy and scikit-learn: times sklearn's DBSCAN in the same run (tools/bench_grow_sklearn.py).
    #[arg(long)]
    sklearn_python: Option<PathBuf>,
    /// Data folder holding `tomatopgt-clouds/` (default: $TRUSS_DATA, else ../shared/data); its real
    /// photogrammetry PLYs are read and clustered too, skipped with a note when absent.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Threads of truss's passes (the bar is on 2 cores); scikit-learn runs on one.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Most plants simulated side by side, whatever `--points` asks.
const MAX_PLANTS: u32 = 10_000;

/// `truss bench grow`.
pub fn bench_grow(args: &BenchGrowArgs) -> Result<()> {
    if args.threads == 0 {
        bail!("--threads must be at least 1");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("starting the thread pool")?;
    // 1. A day cloud of at least `points` points: one plant's count sizes the first try, then plants are
    // added until the cloud is large enough.
    let day_cloud = |plants: u32| {
        GrowthScene::new(GrowthConfig {
            seed: 11,
            days: args.day + 1,
            season: Season::Summer,
            plants,
        })
        .day_cloud(args.day)
    };
    let per_plant = day_cloud(1).points.len().max(1);
    let mut plants = args.points.div_ceil(per_plant).clamp(1, MAX_PLANTS as usize) as u32;
    let cloud = loop {
        let c = day_cloud(plants);
        if c.points.len() >= args.points || plants >= MAX_PLANTS {
            break c;
        }
        let short = args.points - c.points.len();
        plants += short.div_ceil(per_plant).max(1) as u32;
    };
    let n = cloud.points.len();
    let settings = DaySettings {
        fallback_mm_per_unit: Some(1000.0),
        ..DaySettings::default()
    };
    // 2. The whole day on `threads` threads.
    let t = Instant::now();
    let day = pool.install(|| analyse_day(&cloud.points, &cloud.colours, &settings))?;
    let day_s = t.elapsed().as_secs_f64();
    // 3. DBSCAN alone on the day's features (mm from the ball, a*, b* scaled), as the day step builds them.
    let lab = truss_grow::lab_points(&cloud.colours);
    let origin = day.reference.map_or([0.0; 3], |r| r.sphere.centre);
    let features: Vec<[f64; 5]> = cloud
        .points
        .iter()
        .zip(&lab)
        .map(|(p, c)| {
            let m = [0, 1, 2].map(|k| (p[k] - origin[k]) * day.mm_per_unit);
            [
                m[0],
                m[1],
                m[2],
                c[1] * settings.colour_mm,
                c[2] * settings.colour_mm,
            ]
        })
        .collect();
    let db = Dbscan {
        eps: settings.eps_mm,
        min_samples: settings.min_samples,
    };
    let t = Instant::now();
    let ours = pool.install(|| db.fit(&features))?;
    let dbscan_s = t.elapsed().as_secs_f64();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("starting the thread pool")?;
    let t = Instant::now();
    let ours_1 = one.install(|| db.fit(&features))?;
    let dbscan_1_s = t.elapsed().as_secs_f64();
    if ours_1.labels != ours.labels {
        bail!("DBSCAN labels differ between 1 and {} threads", args.threads);
    }
    // 4. scikit-learn on the same features.
    let sklearn = match &args.sklearn_python {
        None => None,
        Some(py) => {
            let dir = std::env::temp_dir().join(format!("truss-bench-grow-{}", std::process::id()));
            std::fs::create_dir_all(&dir)?;
            let (feat, labels) = (dir.join("features.f64"), dir.join("labels.i32"));
            let bytes: Vec<u8> = features.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
            std::fs::write(&feat, bytes)?;
            let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tools/bench_grow_sklearn.py");
            let o = std::process::Command::new(py)
                .arg(script)
                .arg(&feat)
                .args([
                    "5".to_string(),
                    settings.eps_mm.to_string(),
                    settings.min_samples.to_string(),
                ])
                .arg(&labels)
                .output()
                .with_context(|| format!("running {}", py.display()))?;
            if !o.status.success() {
                bail!(
                    "scikit-learn timer failed: {}",
                    String::from_utf8_lossy(&o.stderr)
                );
            }
            let s: f64 = String::from_utf8_lossy(&o.stdout)
                .trim()
                .parse()
                .context("parsing the sklearn timer's output")?;
            let theirs: Vec<i32> = std::fs::read(&labels)?
                .chunks_exact(4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            let same = theirs == ours.labels;
            let _ = std::fs::remove_dir_all(&dir);
            Some((s, same))
        }
    };
    // 5. The real TomatoPGT clouds (young plants, no fruit, unknown unit): read, then DBSCAN over space +
    // colour with the day step's settings in units of the cloud's own spacing.
    let data = args
        .data
        .clone()
        .or_else(|| std::env::var_os("TRUSS_DATA").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    let pgt = pool.install(|| tomatopgt(&data.join(TOMATOPGT_DIR), &settings))?;
    let out = serde_json::json!({
        "points": n,
        "plants": plants,
        "fruit_found": day.fruit.len(),
        "clusters": ours.clusters,
        "day_s": day_s,
        "dbscan_s": dbscan_s,
        "sklearn_dbscan_s": sklearn.map(|s| s.0),
        "dbscan_1_thread_s": dbscan_1_s,
        "sklearn_over_truss_1_thread": sklearn.map(|s| s.0 / dbscan_1_s),
        "labels_equal_sklearn": sklearn.map(|s| s.1),
        "threads": args.threads,
        "tomatopgt": pgt,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "day cloud: {n} points ({plants} plants), {} fruit, {} clusters",
            day.fruit.len(),
            ours.clusters
        );
        let th = args.threads;
        println!("whole day (cloud -> fruit table), {th} threads: {day_s:.3} s");
        println!(
            "DBSCAN (eps {} mm, min_samples {}): truss {dbscan_s:.3} s on {th} threads, {dbscan_1_s:.3} s on 1",
            settings.eps_mm, settings.min_samples
        );
        if let Some((s, same)) = sklearn {
            println!(
                "scikit-learn DBSCAN, 1 thread: {s:.3} s ({:.1}x truss on 1 thread); labels equal: {same}",
                s / dbscan_1_s
            );
        }
        match pgt.as_array() {
            Some(files) => {
                for f in files {
                    println!(
                        "{}: {} points, spacing {:.3e}, {} clusters ({} points of noise, largest {}), read {:.3} s, DBSCAN {:.3} s",
                        f["file"].as_str().unwrap_or("?"),
                        f["points"],
                        f["spacing"].as_f64().unwrap_or(f64::NAN),
                        f["clusters"],
                        f["noise"],
                        f["largest_cluster"],
                        f["read_s"].as_f64().unwrap_or(f64::NAN),
                        f["dbscan_s"].as_f64().unwrap_or(f64::NAN),
                    );
                }
            }
            None => println!(
                "TomatoPGT clouds: {}",
                pgt["skipped"].as_str().unwrap_or("skipped")
            ),
        }
    }
    Ok(())
}

/// The TomatoPGT folder under the data folder (`SOURCE.txt` there says what it holds).
const TOMATOPGT_DIR: &str = "tomatopgt-clouds";

/// Each PLY of `dir` read and clustered like a day's non-white points, with lengths in units of the
/// cloud's median spacing (a fused cloud's is 1 mm, the day step's unit): eps 3 spacings, colour
/// `colour_mm` spacings per CIELAB unit. A JSON array of per-file figures, or `{"skipped": why}`.
fn tomatopgt(dir: &std::path::Path, settings: &DaySettings) -> Result<serde_json::Value> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(
            serde_json::json!({ "skipped": format!("{} not found: give --data DIR or set TRUSS_DATA", dir.display()) }),
        );
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("ply")))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for path in files {
        let t = Instant::now();
        let cloud = truss_io::ply::read_ply(&path)?;
        let read_s = t.elapsed().as_secs_f64();
        let rgb = cloud
            .colours
            .clone()
            .unwrap_or_else(|| vec![[128, 128, 128]; cloud.points.len()]);
        let spacing = truss_grow::day::median_spacing(&cloud.points);
        if spacing.is_nan() || spacing <= 0.0 {
            bail!("{}: no two distinct points", path.display());
        }
        let t = Instant::now();
        let lab = truss_grow::lab_points(&rgb);
        let features: Vec<[f64; 5]> = cloud
            .points
            .iter()
            .zip(&lab)
            .map(|(p, c)| {
                [
                    p[0],
                    p[1],
                    p[2],
                    c[1] * settings.colour_mm * spacing,
                    c[2] * settings.colour_mm * spacing,
                ]
            })
            .collect();
        let c = Dbscan {
            eps: settings.eps_mm * spacing,
            min_samples: settings.min_samples,
        }
        .fit(&features)?;
        let dbscan_s = t.elapsed().as_secs_f64();
        let mut sizes = vec![0usize; c.clusters];
        for &l in &c.labels {
            if l >= 0 {
                sizes[l as usize] += 1;
            }
        }
        out.push(serde_json::json!({
            "file": path.file_name().map(|f| f.to_string_lossy().into_owned()),
            "points": cloud.points.len(),
            "spacing": spacing,
            "clusters": c.clusters,
            "noise": c.labels.iter().filter(|&&l| l < 0).count(),
            "largest_cluster": sizes.iter().copied().max().unwrap_or(0),
            "read_s": read_s,
            "dbscan_s": dbscan_s,
        }));
    }
    Ok(serde_json::Value::Array(out))
}
