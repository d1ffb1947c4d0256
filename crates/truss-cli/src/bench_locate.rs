//! `truss bench locate`: 3D fruit centres from a simulated stereo run (`truss sim --stereo-baseline-m`)
//! against the simulator's exact centres, for the seed's rule and for truss's.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use truss_pipeline::{LOCATE_METHODS, LocateScores, quantile};

use crate::detector::DetectorSpec;

/// Flags of `truss bench locate`.
#[derive(Args)]
pub struct BenchLocateArgs {
    /// A simulated stereo run (`truss sim --stereo-baseline-m B`).
    run: PathBuf,
    /// Detector run on both views: yolo[:MODEL.onnx], yolo-ort[:MODEL.onnx] or color[:k=v,...].
    #[arg(long, default_value = "yolo")]
    detector: DetectorSpec,
    /// Score fruit whose true centre is nearer than this, metres: the working distance of a picking arm
    /// (seed 002 measures at 270–300 mm); the far ridges seen through gaps are 0.8 m and more away, where a
    /// pixel of disparity is 13 mm of depth.
    #[arg(long, default_value_t = 0.45)]
    max_depth_m: f64,
    /// Use every n-th frame.
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    matcher: crate::stereo::MatcherArgs,
}

/// `truss bench locate`.
pub fn bench_locate(args: &BenchLocateArgs) -> Result<()> {
    let params = args.matcher.params()?;
    let mut s = truss_pipeline::locate_run(&args.run, &args.detector, &params, args.max_depth_m, args.every)?;
    print_table(args, &mut s);
    Ok(())
}

fn print_table(args: &BenchLocateArgs, s: &mut LocateScores) {
    let (frames, left_fruit, paired, errors) = (s.frames, s.left_fruit, s.paired, &s.errors_mm);
    if args.json {
        let methods: Vec<String> = LOCATE_METHODS
            .iter()
            .zip(errors.iter())
            .map(|((key, _), e)| {
                format!(
                    "\"{key}\": {{\"fruit\": {}, \"median_mm\": {:.3}, \"p75_mm\": {:.3}, \"p90_mm\": {:.3}}}",
                    e.len(),
                    quantile(e, 0.5),
                    quantile(e, 0.75),
                    quantile(e, 0.9)
                )
            })
            .collect();
        println!(
            "{{\"frames\": {frames}, \"left_fruit\": {left_fruit}, \"paired\": {paired}, \"max_depth_m\": {}, \
             \"methods\": {{{}}}}}",
            args.max_depth_m,
            methods.join(", ")
        );
        return;
    }
    println!(
        "truss bench locate: {} ({frames} frames, detector {}; {left_fruit} fruit detected in the left views, \
         {paired} paired; scored: fruit nearer than {} m)\n",
        args.run.display(),
        args.detector,
        args.max_depth_m
    );
    println!("| method | fruit scored | median error mm | p75 mm | p90 mm |\n|---|---:|---:|---:|---:|");
    for ((_, name), e) in LOCATE_METHODS.iter().zip(errors.iter()) {
        println!(
            "| {name} | {} | {:.2} | {:.2} | {:.2} |",
            e.len(),
            quantile(e, 0.5),
            quantile(e, 0.75),
            quantile(e, 0.9)
        );
    }
}
