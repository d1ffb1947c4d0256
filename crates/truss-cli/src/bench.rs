//! `truss bench`: speed measurements reported as rates and ratios within one run.

use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use rayon::prelude::*;
use truss_sim::{Preset, SimConfig, Simulation};

/// What to measure.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Simulator frames/s at a preset's settings: rendering alone, and rendering plus PNG encoding, on one
    /// thread and on all threads.
    Sim(BenchSimArgs),
    /// Counting frames/s after detection (depth sampling, ripeness, tuples, association, post-processing)
    /// on one core, for truss's settings and the paper's, over frames held in memory.
    Count(BenchCountArgs),
    /// truss's tracker, its paper-faithful settings and the baselines (SORT, DeepSORT-style, ByteTrack,
    /// density estimation) on the same detections: seed 000 Tables 2–4, IDF1 and association cost.
    Compare(crate::compare::BenchCompareArgs),
}

/// Flags of `truss bench count`.
#[derive(Args)]
pub struct BenchCountArgs {
    /// Run directory to count (its first `--frames` frames are loaded into memory).
    run: std::path::PathBuf,
    /// Frames to load.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Passes over the loaded frames per measurement.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// Detector.
    #[arg(long, default_value = crate::count::ORACLE_DETECTOR)]
    detector: String,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Flags of `truss bench sim`.
#[derive(Args)]
pub struct BenchSimArgs {
    /// Preset whose scene and camera are measured.
    #[arg(long, default_value = "row-full")]
    preset: String,
    /// Frames to render per measurement.
    #[arg(long, default_value_t = 40)]
    frames: usize,
    /// Seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// `truss bench ...`.
pub fn bench(cmd: &BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Sim(args) => bench_sim(args),
        BenchCommand::Count(args) => bench_count(args),
        BenchCommand::Compare(args) => crate::compare::compare(args),
    }
}

fn bench_sim(args: &BenchSimArgs) -> Result<()> {
    let sim = Simulation::new(SimConfig::preset(Preset::from_name(&args.preset)?, args.seed))?;
    // Frames spread along the row, so the measurement sees the whole scene's variety.
    let stride = (sim.plan().len() / args.frames.max(1)).max(1);
    let plans: Vec<_> = sim
        .plan()
        .iter()
        .step_by(stride)
        .take(args.frames.max(1))
        .copied()
        .collect();
    let dir = std::env::temp_dir().join(format!("truss-bench-sim-{}", std::process::id()));
    let writer = truss_io::RunWriter::create(&dir, sim.camera())?;
    let n = plans.len();
    let time = |f: &dyn Fn()| {
        let t = Instant::now();
        f();
        #[allow(clippy::cast_precision_loss)]
        let fps = n as f64 / t.elapsed().as_secs_f64();
        fps
    };
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let render_1 = one.install(|| time(&|| plans.iter().for_each(|p| drop(sim.render(p)))));
    let render_all = time(&|| plans.par_iter().for_each(|p| drop(sim.render(p))));
    let full_all = time(&|| {
        plans.par_iter().for_each(|p| {
            let _ = writer.write_images(&sim.render(p).frame);
        });
    });
    let _ = std::fs::remove_dir_all(&dir);
    let threads = rayon::current_num_threads();
    let k = sim.camera().intrinsics;
    if args.json {
        println!(
            "{{\"frames\": {n}, \"width\": {}, \"height\": {}, \"threads\": {threads}, \"render_fps_1_thread\": {render_1:.2}, \
             \"render_fps\": {render_all:.2}, \"render_and_write_fps\": {full_all:.2}}}",
            k.width, k.height
        );
    } else {
        println!(
            "truss bench sim: {n} frames of {} at {}x{}",
            args.preset, k.width, k.height
        );
        println!("| measurement | frames/s | vs render on 1 thread |");
        println!("|---|---:|---:|");
        println!("| render, 1 thread | {render_1:.2} | 1.00x |");
        println!(
            "| render, {threads} threads | {render_all:.2} | {:.2}x |",
            render_all / render_1
        );
        println!(
            "| render + PNG write, {threads} threads | {full_all:.2} | {:.2}x |",
            full_all / render_1
        );
    }
    Ok(())
}

fn bench_count(args: &BenchCountArgs) -> Result<()> {
    use truss_count::{CountConfig, Counter, TrussCounter};
    use truss_io::FrameSource;
    let spec = crate::detector::DetectorSpec::parse(&args.detector)?;
    let mut reader = truss_io::RunReader::open(&args.run)?;
    let camera = *reader.camera();
    let mut detector = spec.build(&args.run, &camera.intrinsics)?;
    let mut frames = Vec::new();
    while frames.len() < args.frames.max(1) {
        let Some(frame) = reader.next_frame() else { break };
        let frame = frame?;
        let mut d = Vec::new();
        detector.detect(&frame, &mut d)?;
        frames.push((frame, d));
    }
    let n = frames.len() * args.repeat.max(1);
    // One core: the counter is a sequential state machine.
    let measure = |config: &CountConfig| -> Result<f64> {
        let start = Instant::now();
        for _ in 0..args.repeat.max(1) {
            let mut c = TrussCounter::new(config.clone(), &camera);
            for (f, d) in &frames {
                c.push(f, d)?;
            }
            std::hint::black_box(c.finish(&mut Vec::new()));
        }
        #[allow(clippy::cast_precision_loss)]
        let fps = n as f64 / start.elapsed().as_secs_f64();
        Ok(fps)
    };
    let paper = measure(&CountConfig::paper())?;
    let ours = measure(&CountConfig::default())?;
    /// Seed 000 §3: 0.18 s per frame for tuple creation.
    const SEED_SECONDS_PER_FRAME: f64 = 0.18;
    if args.json {
        println!(
            "{{\"frames\": {n}, \"truss_fps\": {ours:.1}, \"paper_settings_fps\": {paper:.1}, \"seed_fps\": {:.2}}}",
            1.0 / SEED_SECONDS_PER_FRAME
        );
    } else {
        let k = camera.intrinsics;
        println!(
            "truss bench count: {n} frames of {} ({}x{}), after detection, one core",
            args.run.display(),
            k.width,
            k.height
        );
        println!("| settings | frames/s | vs paper settings |");
        println!("|---|---:|---:|");
        println!("| paper (seed 000) | {paper:.0} | 1.00x |");
        println!("| truss default | {ours:.0} | {:.2}x |", ours / paper);
        println!(
            "(the seed reports {:.2} frames/s for tuple creation: 0.18 s per frame)",
            1.0 / SEED_SECONDS_PER_FRAME
        );
    }
    Ok(())
}
