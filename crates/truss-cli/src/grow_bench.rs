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
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Points of one plant on mid-season days, to size the bench cloud.
const POINTS_PER_PLANT_GUESS: usize = 30_000;

/// `truss bench grow`.
pub fn bench_grow(args: &BenchGrowArgs) -> Result<()> {
    // 1. A day cloud of at least `points` points.
    let mut plants = (args.points / POINTS_PER_PLANT_GUESS).max(1) as u32;
    let cloud = loop {
        let scene = GrowthScene::new(GrowthConfig {
            seed: 11,
            days: args.day + 1,
            season: Season::Summer,
            plants,
        });
        let c = scene.day_cloud(args.day);
        if c.points.len() >= args.points || plants > 10_000 {
            break c;
        }
        plants = (plants as usize * args.points / c.points.len().max(1) + 1) as u32;
    };
    let n = cloud.points.len();
    let settings = DaySettings {
        fallback_mm_per_unit: Some(1000.0),
        ..DaySettings::default()
    };
    // 2. The whole day, one thread (truss-grow's day step is single-threaded).
    let t = Instant::now();
    let day = analyse_day(&cloud.points, &cloud.colours, &settings)?;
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
    let ours = db.fit(&features)?;
    let dbscan_s = t.elapsed().as_secs_f64();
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
    let out = serde_json::json!({
        "points": n,
        "plants": plants,
        "fruit_found": day.fruit.len(),
        "clusters": ours.clusters,
        "day_s": day_s,
        "dbscan_s": dbscan_s,
        "sklearn_dbscan_s": sklearn.map(|s| s.0),
        "sklearn_over_truss": sklearn.map(|s| s.0 / dbscan_s),
        "labels_equal_sklearn": sklearn.map(|s| s.1),
        "threads": 1,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "day cloud: {n} points ({plants} plants), {} fruit, {} clusters",
            day.fruit.len(),
            ours.clusters
        );
        println!("whole day (cloud -> fruit table), 1 thread: {day_s:.3} s");
        println!(
            "DBSCAN (eps {} mm, min_samples {}), 1 thread: truss {dbscan_s:.3} s",
            settings.eps_mm, settings.min_samples
        );
        if let Some((s, same)) = sklearn {
            println!(
                "scikit-learn DBSCAN, 1 thread: {s:.3} s ({:.1}x truss); labels equal: {same}",
                s / dbscan_s
            );
        }
    }
    Ok(())
}
