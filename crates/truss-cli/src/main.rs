//! `truss`: the command-line tool of the truss toolkit. Thin: parses flags, calls the libraries, prints.

mod bench;
mod bench_detect;
mod bench_locate;
mod bench_read;
mod bench_store;
mod calib;
mod cloud;
mod compare;
mod count;
mod db;
mod detect;
mod detector;
mod grow;
mod grow_bench;
mod grow_compare;
mod grow_eval;
mod pick;
mod recording;
mod report;
mod ripeness;
mod show;
mod sim;
mod stereo;
mod val;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// Greenhouse tomato perception: count trusses and fruit, locate them, and simulate greenhouse runs.
#[derive(Parser)]
#[command(name = "truss", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a greenhouse row: write a run directory with RGB-D frames, odometry and ground truth.
    Sim(sim::SimArgs),
    /// Count trusses and mature / immature fruit in a run (seed 000's pipeline and truss's improvements).
    Count(count::CountArgs),
    /// Run a YOLO ONNX model on an image, a folder of images or a run: detections and annotated images.
    Detect(detect::DetectArgs),
    /// Score a count against the run's ground truth: MOTA, IDF1, counting accuracy, R².
    Eval(count::EvalArgs),
    /// Run the main job on the bundled default: simulate a short row, count it, evaluate, report.
    Demo(sim::DemoArgs),
    /// Score a detector on labelled images (YOLO label folders or COCO json): AP50, AP50-95, precision,
    /// recall per class, the confusion of classes, images of the misses.
    Val(val::ValArgs),
    /// Score truss's ripeness classifier and seed 000's k-index on photos with YOLO labels (0 green, 1 red).
    Ripeness(ripeness::RipenessArgs),
    /// What a recording (ROS 2 MCAP / SQLite3, ROS 1 or RealSense bag) holds, and which topics truss would use.
    Info(recording::InfoArgs),
    /// Write a recording's frames as a run directory.
    Import(recording::ImportArgs),
    /// Write a run (or a count with its run) as an MCAP recording for viewers such as Foxglove: ROS 2
    /// frames, the count's track boxes and fruit as Foxglove annotations.
    Export(recording::ExportArgs),
    /// Draw one frame of a run: colour with ground-truth boxes, above false-colour depth.
    Show(show::ShowArgs),
    /// Calibrate a camera (or a stereo pair) from chessboard images.
    Calib(calib::CalibArgs),
    /// Disparity, a false-colour preview and 3D points from a stereo pair.
    Stereo(stereo::StereoArgs),
    /// The season's record: add counts to a store (an SQLite file or PostgreSQL), list runs and per-row
    /// totals, export every table.
    #[command(subcommand)]
    Db(db::DbCommand),
    /// Write the store's report: one self-contained HTML file (totals per row and date, the season's
    /// charts, each row's latest run).
    Report(report::ReportArgs),
    /// Seed 003: fruit size, ripeness and growth curves from a season of point clouds (a series folder).
    Grow(grow::GrowArgs),
    /// Fuse a run's or a recording's RGB-D frames into one metric point cloud (PLY), as `truss grow` reads.
    Cloud(cloud::CloudArgs),
    /// Score a `truss grow` folder against its simulated season's truth.
    EvalGrow(grow_eval::EvalGrowArgs),
    /// Two `truss grow` folders (seasons) side by side: medians of A, x0, d, g_max, plateau and harvest days.
    GrowCompare(grow_compare::GrowCompareArgs),
    /// Seed 001: each fruit's keypoints, growth vector, pedicel and 3D cut point, or why it cannot be picked.
    Pick(pick::PickArgs),
    /// Score a `truss pick` folder against its simulated pick run's truth.
    EvalPick(pick::EvalPickArgs),
    /// Measure speed.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

#[allow(unsafe_code)]
fn main() -> std::process::ExitCode {
    // ONNX Runtime's PyPI library sends telemetry unless this is set before it loads; truss never phones
    // home. SAFETY: the first statement of `main`, before any other thread exists.
    unsafe { std::env::set_var(truss_detect::yolo::TELEMETRY_VAR, "1") };
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Sim(args) => sim::sim(&args),
        Command::Count(args) => count::count(&args),
        Command::Eval(args) => count::eval(&args),
        Command::Detect(args) => detect::detect(&args),
        Command::Demo(args) => sim::demo(&args),
        Command::Ripeness(args) => ripeness::ripeness(&args),
        Command::Val(args) => val::val(&args),
        Command::Show(args) => show::show(&args),
        Command::Info(args) => recording::info(&args),
        Command::Import(args) => recording::import(&args),
        Command::Export(args) => recording::export(&args),
        Command::Calib(args) => calib::calib(&args),
        Command::Stereo(args) => stereo::stereo(&args),
        Command::Db(cmd) => db::db(&cmd),
        Command::Report(args) => report::report(&args),
        Command::Grow(args) => grow::grow(&args),
        Command::Cloud(args) => cloud::cloud(&args),
        Command::EvalGrow(args) => grow_eval::eval_grow(&args),
        Command::GrowCompare(args) => grow_compare::grow_compare(&args),
        Command::Pick(args) => pick::pick(&args),
        Command::EvalPick(args) => pick::eval_pick(&args),
        Command::Bench(cmd) => bench::bench(&cmd),
    }
}

/// An error and its causes on one line, each cause once: errors that already quote their source (most of
/// truss's do, so that they read whole on their own) are not followed by it a second time.
fn one_line(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}
