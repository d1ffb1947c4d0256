//! `truss bench grow`: DBSCAN on a 1M-point day cloud against scikit-learn's (same features, eps,
//! min_samples, one thread each), and the whole day (cloud → fruit table) on that cloud; the
//! measurements are truss-pipeline's `grow_bench`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use truss_pipeline::grow_bench::{GrowBenchSettings, TOMATOPGT_DIR, bench_grow as measure};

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

/// `truss bench grow`.
pub fn bench_grow(args: &BenchGrowArgs) -> Result<()> {
    let data = args
        .data
        .clone()
        .or_else(|| std::env::var_os("TRUSS_DATA").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    let b = measure(&GrowBenchSettings {
        points: args.points,
        day: args.day,
        threads: args.threads,
        sklearn_python: args.sklearn_python.clone(),
        tomatopgt: data.join(TOMATOPGT_DIR),
    })?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&b.to_json())?);
        return Ok(());
    }
    let th = b.threads;
    println!(
        "day cloud: {} points ({} plants), {} fruit, {} clusters",
        b.points, b.plants, b.fruit_found, b.clusters
    );
    println!("whole day (cloud -> fruit table), {th} threads: {:.3} s", b.day_s);
    println!(
        "DBSCAN (eps {} mm, min_samples {}): truss {:.3} s on {th} threads, {:.3} s on 1",
        b.eps_mm, b.min_samples, b.dbscan_s, b.dbscan_1_thread_s
    );
    if let Some(s) = b.sklearn {
        println!(
            "scikit-learn DBSCAN, 1 thread: {:.3} s ({:.1}x truss on 1 thread); labels equal: {}",
            s.seconds,
            s.seconds / b.dbscan_1_thread_s,
            s.labels_equal
        );
    }
    match &b.tomatopgt {
        Ok(files) => {
            for f in files {
                println!(
                    "{}: {} points, spacing {:.3e}, {} clusters ({} points of noise, largest {}), read {:.3} s, DBSCAN {:.3} s",
                    f.file, f.points, f.spacing, f.clusters, f.noise, f.largest_cluster, f.read_s, f.dbscan_s
                );
            }
        }
        Err(why) => println!("TomatoPGT clouds: {why}"),
    }
    Ok(())
}
