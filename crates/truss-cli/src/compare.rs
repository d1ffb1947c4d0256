//! `truss bench compare`: truss's tracker, its paper-faithful configuration and the baselines (SORT,
//! DeepSORT-style, ByteTrack, density estimation) on the same detections of the same runs, scored like
//! `truss eval` (seed 000 Tables 2–4, IDF1) with the per-frame cost of association.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use truss_pipeline::compare::{mean_table, row_json, run_table};

use crate::detector::DetectorSpec;

/// Flags of `truss bench compare`.
#[derive(Args)]
pub struct BenchCompareArgs {
    /// Run directories with ground truth.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Detector (the same detections go to every method).
    #[arg(long, default_value = crate::count::DEFAULT_DETECTOR)]
    detector: DetectorSpec,
    /// Keep each method's outputs (tuples.csv, tracks_mot.txt, ...) under DIR/<run>/<method>; by default
    /// they go to a temporary directory that is removed.
    #[arg(long)]
    out: Option<PathBuf>,
    /// With --out: write into method folders that hold other files (those are kept).
    #[arg(long)]
    force: bool,
    /// Print one JSON object per run, keyed by method.
    #[arg(long)]
    json: bool,
}

/// `truss bench compare`.
pub fn compare(args: &BenchCompareArgs) -> Result<()> {
    let spec = &args.detector;
    let temp = std::env::temp_dir().join(format!("truss-compare-{}", std::process::id()));
    let root = args.out.clone().unwrap_or_else(|| temp.clone());
    let mut all = Vec::new();
    for (i, run) in args.runs.iter().enumerate() {
        let name = run
            .file_name()
            .map_or_else(|| format!("run-{i}"), |n| format!("{i}-{}", n.to_string_lossy()));
        let bar = crate::count::frame_spinner("comparing");
        let c = truss_pipeline::compare_run(run, spec, &root.join(name), args.force, &mut || bar.inc(1))?;
        bar.finish_and_clear();
        if c.density_sampled > 0 {
            eprintln!(
                "density estimation sampled {} of {} frames",
                c.density_sampled, c.frames
            );
        }
        let rows = c.methods;
        if args.json {
            let body: Vec<String> = rows
                .iter()
                .map(|r| format!("\"{}\": {}", r.method, row_json(r, run)))
                .collect();
            println!("{{{}}}", body.join(", "));
        } else {
            println!(
                "truss bench compare: {} (detector {}; association: tracker steps (baselines), push less tuples (truss; in brackets its fruit tracks), whole push (density); one core)",
                run.display(),
                spec.describe()
            );
            println!();
            print!("{}", run_table(&rows));
            println!();
        }
        all.push(rows);
    }
    if !args.json && all.len() > 1 {
        print!("{}", mean_table(&all));
    }
    if args.out.is_none() {
        let _ = std::fs::remove_dir_all(&temp);
    }
    Ok(())
}
