//! `truss count` and `truss eval`.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use truss_count::CountConfig;
use truss_io::{FrameSource, RunReader};

use crate::detector::DetectorSpec;

/// The detector `truss count` and `truss demo` use unless told otherwise: the bundled model on tract, the
/// best counter of the detectors on the simulator's held-out rows (docs/benchmarks.md).
pub const DEFAULT_DETECTOR: &str = "yolo";

/// The oracle at issue 3's noise (5% misses, 3% spurious boxes, 5% box jitter): detections of a simulated
/// run that test the counting logic apart from vision, and the input of `truss bench count`.
pub const ORACLE_DETECTOR: &str = "oracle:miss=0.05,fp=0.03,jitter=0.05";

/// Outputs of `truss count` inside `--out`.
pub use truss_io::count_files as outputs;
pub use truss_pipeline::CountOutcome;

/// Flags of `truss count`.
#[derive(Args)]
pub struct CountArgs {
    /// Run directory (docs/design.md §3), or a recording (.mcap, .db3, .bag, a rosbag2 folder).
    pub run: PathBuf,
    #[command(flatten)]
    pub topics: crate::recording::TopicArgs,
    /// Output directory for tuples.csv, tracks_mot.txt and summary.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Detector: color[:key=value,...] (no model), yolo[:MODEL.onnx] (the bundled model or yours, on
    /// tract), yolo-ort[:MODEL.onnx] (on ONNX Runtime), oracle[:miss=0.05,fp=0.03,jitter=0.05,flip=0.02,seed=1]
    /// (simulated runs) or file:PATH.
    #[arg(long, default_value = DEFAULT_DETECTOR)]
    pub detector: crate::detector::DetectorSpec,
    /// Counting settings (YAML: field names of CountConfig, e.g. `iou_threshold: 0.5`), applied on top of
    /// the defaults (or of `--paper`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Start from seed 000's published settings instead of truss's defaults.
    #[arg(long)]
    pub paper: bool,
    #[command(flatten)]
    pub store: crate::db::StoreArgs,
    /// Print one JSON object with the totals.
    #[arg(long)]
    pub json: bool,
    /// Write into `--out` even when it holds files that are not an earlier count (those are kept; an
    /// earlier count's files are always replaced).
    #[arg(long)]
    pub force: bool,
}

/// A spinner on stderr counting frames as `verb` goes through them, with the rate.
pub fn frame_spinner(verb: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template(&format!("{{spinner}} {verb} {{pos}} frames {{per_sec}}"))
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar
}

/// Counts a run directory into `out` with the detector `spec`: tuples.csv, fruits.csv, tracks_mot.txt,
/// summary.json; a spinner on stderr when `progress`. `out` must be empty or an earlier count, or `force`.
pub fn count_run(
    run: &Path,
    out: &Path,
    spec: &DetectorSpec,
    config: &CountConfig,
    progress: bool,
    force: bool,
) -> Result<CountOutcome> {
    let mut reader = RunReader::open(run)?;
    count_source(run, &mut reader, out, spec, config, progress, force)
}

/// Counts the frames of `source` (the run or recording at `name`) into `out`, as [`count_run`] does.
pub fn count_source(
    name: &Path,
    source: &mut dyn FrameSource,
    out: &Path,
    spec: &DetectorSpec,
    config: &CountConfig,
    progress: bool,
    force: bool,
) -> Result<CountOutcome> {
    truss_io::prepare_output(out, &truss_io::COUNT_OUTPUT, force)?;
    let k = source.camera().intrinsics;
    let mut detector = crate::detector::build(spec, name, &k, config.max_depth_m)?;
    let bar = if progress {
        frame_spinner("counting")
    } else {
        ProgressBar::hidden()
    };
    let outcome = truss_pipeline::count_run(
        name,
        source,
        detector.as_mut(),
        &spec.describe(),
        config,
        out,
        &mut || bar.inc(1),
    )?;
    bar.finish_and_clear();
    Ok(outcome)
}

/// Builds the counting settings from flags.
pub fn settings(paper: bool, file: Option<&Path>) -> Result<CountConfig> {
    let base = if paper {
        CountConfig::paper()
    } else {
        CountConfig::default()
    };
    let Some(path) = file else {
        return Ok(base);
    };
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    base.with_yaml_str(&text)
        .with_context(|| format!("{}", path.display()))
}

/// `truss count`.
pub fn count(args: &CountArgs) -> Result<()> {
    let spec = &args.detector;
    let config = settings(args.paper, args.config.as_deref())?;
    let o = if crate::recording::is_recording(&args.run) {
        let (run, out, topics) = (&args.run, &args.out, &args.topics);
        crate::recording::count(run, out, spec, &config, !args.json, args.force, topics)?
    } else {
        count_run(&args.run, &args.out, spec, &config, !args.json, args.force)?
    };
    crate::db::store_count(&args.store, &args.out)?;
    let s = &o.summary;
    if args.json {
        println!(
            "{{\"trusses\": {}, \"mature\": {}, \"immature\": {}, \"frames\": {}, \"post_detection_fps\": {:.1}}}",
            s.trusses, s.mature, s.immature, s.frames, o.post_detection_fps
        );
    } else {
        println!(
            "counted {} ({} frames, detector {})",
            args.run.display(),
            s.frames,
            spec.describe()
        );
        println!("| trusses | mature fruit | immature fruit |");
        println!("|---:|---:|---:|");
        println!("| {} | {} | {} |", s.trusses, s.mature, s.immature);
        println!(
            "outputs in {} ({}, {}, {})",
            args.out.display(),
            outputs::TUPLES,
            outputs::TRACKS,
            outputs::SUMMARY
        );
    }
    Ok(())
}

/// Flags of `truss eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// Run directory with ground truth.
    pub run: PathBuf,
    /// Output directory of `truss count`.
    pub out: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// The detections the count ran on (`truss detect`'s detections.csv): splits the misses (FN) into
    /// the detector's, where these held no truss box of the truss's own, and the tracker's.
    #[arg(long)]
    pub detections: Option<PathBuf>,
    /// With --detections, the score a truss detection needs (the count's: 0.45 for YOLO models).
    #[arg(long, default_value_t = crate::detector::COUNT_CONF_TRUSS)]
    pub min_score: f32,
}

/// `truss eval`.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let detections = args.detections.as_deref().map(|d| (d, args.min_score));
    let e = truss_pipeline::evaluate(&args.run, &args.out, detections)?;
    if args.json {
        println!("{}", e.json());
    } else {
        print!("{}", e.tables());
    }
    let _ = std::io::stdout().flush();
    Ok(())
}
