//! `truss pick`, `truss eval-pick` and `truss bench pick` (seed 001): flags parsed here, the work done by
//! `truss_pipeline::pick`, `pick_eval`, `pick_oracle` and `pick_bench`.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use truss_detect::yolo::RuntimeKind;
use truss_pipeline::pick::{PickOptions, PickSettings, PickStatus};
use truss_pipeline::pick_finders::{
    FRUIT_CONF, FinderSource, FinderSpec, ModelChoice, PEDICEL_CONF, finders,
};

/// Flags of `truss pick`.
#[derive(Args)]
pub struct PickArgs {
    /// A run directory, a recording, or a colour image (with --depth and --camera).
    pub input: PathBuf,
    /// Output folder: picks.csv and annotated/; empty, or an earlier `truss pick` output (replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// Write into --out even when it holds other files (those are kept).
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub models: ModelArgs,
    /// With an image INPUT: its aligned 16-bit depth PNG.
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// With an image INPUT: the camera file (camera.yaml, ROS camera_info or OpenCV YAML) giving the
    /// intrinsics and the depth scale.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Annotate every Nth frame.
    #[arg(long, default_value_t = 1)]
    pub annotate_every: u64,
    /// Print one JSON object instead of a line.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub topics: crate::recording::TopicArgs,
}

/// The model flags `truss pick` and `truss bench pick` share.
#[derive(Args)]
pub struct ModelArgs {
    /// The fruit with seed 001's 5 keypoints (p1, p2, bottom, left, right): `bundled` (truss-pose), an
    /// ultralytics pose ONNX export, or `oracle` (a simulated pick run's truth).
    #[arg(long, default_value = "bundled")]
    pub pose_model: ModelChoice,
    /// The pedicels: `bundled` (truss-seg), an ultralytics seg ONNX export with a class named like
    /// pedicel, peduncle or stem, `oracle` (a simulated pick run's truth), or `none` (every fruit
    /// no_pedicel).
    #[arg(long, default_value = "bundled")]
    pub seg_model: ModelChoice,
    /// Runtime of the models: tract (pure Rust) or ort (ONNX Runtime: build with --features ort, set
    /// ORT_DYLIB_PATH).
    #[arg(long, default_value = "tract")]
    pub runtime: RuntimeKind,
    /// Runtime threads of each model (0 = the cores shared among the models: the two run side by side).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Class names replacing the pose model's `names` metadata, comma-separated, in class-id order.
    #[arg(long, value_delimiter = ',')]
    pub pose_names: Option<Vec<String>>,
    /// Class names replacing the seg model's `names` metadata (one must name the pedicel).
    #[arg(long, value_delimiter = ',')]
    pub seg_names: Option<Vec<String>>,
    /// The pose model's confidence threshold (a fruit scored lower is more often no fruit, or one placed
    /// badly, and would still be given a cut).
    #[arg(long, default_value_t = FRUIT_CONF)]
    pub conf: f32,
    /// The seg model's confidence threshold (lower than the fruit's: a pedicel counts only where it
    /// starts at a fruit).
    #[arg(long, default_value_t = PEDICEL_CONF)]
    pub seg_conf: f32,
    /// Run the pose model on each frame once, not also on the frame mirrored (whose fruit are averaged
    /// into the frame's: the pose model's time doubles, beside the seg model's). With a keypoint refiner
    /// the pose model runs once anyway.
    #[arg(long)]
    pub no_pose_mirror: bool,
    /// The keypoint refiner, which places each fruit's keypoints again from a crop around it:
    /// `bundled` (truss-kpt), `none`, or a tools/train/train_kpt.py export. Default: truss-kpt with the
    /// bundled pose model, none with yours.
    #[arg(long)]
    pub refine_model: Option<ModelChoice>,
}

impl ModelArgs {
    fn spec(&self) -> FinderSpec {
        FinderSpec {
            pose_model: self.pose_model.clone(),
            seg_model: self.seg_model.clone(),
            runtime: self.runtime,
            threads: self.threads,
            pose_names: self.pose_names.clone(),
            seg_names: self.seg_names.clone(),
            conf: self.conf,
            seg_conf: self.seg_conf,
            pose_mirror: !self.no_pose_mirror,
            refine_model: self.refine_model.clone(),
        }
    }
}

/// Runs `truss pick`.
pub fn pick(args: &PickArgs) -> Result<()> {
    let input = &args.input;
    let recording = crate::recording::is_recording(input);
    let image = input.is_file() && !recording;
    if !image && (args.depth.is_some() || args.camera.is_some()) {
        bail!(
            "--depth and --camera apply to an image INPUT; {} is a run or a recording",
            input.display()
        );
    }
    // Check everything before the output folder is touched.
    let mut source: Box<dyn truss_io::FrameSource> = if image {
        let Some(depth) = &args.depth else {
            bail!(
                "{}: an image needs --depth D.png (its aligned 16-bit depth): picking lifts keypoints to 3D",
                input.display()
            );
        };
        let Some(camera) = &args.camera else {
            bail!(
                "{}: an image needs --camera FILE (its intrinsics)",
                input.display()
            );
        };
        let camera = truss_io::read_camera_any(camera)?;
        Box::new(truss_pipeline::pick::ImagePair::open(input, depth, camera)?)
    } else {
        crate::recording::open_frames(input, &args.topics)?
    };
    let run = (!image && !recording).then_some(input.as_path());
    let mut f = finders(&args.models.spec(), run)?;
    if f.pedicel_source == FinderSource::None && !args.json {
        eprintln!(
            "note: --seg-model none: without pedicels every fruit is no_pedicel (keypoints, P3 and q1 only)"
        );
    }
    truss_io::prepare_output(&args.out, &truss_io::PICK_OUTPUT, args.force)?;
    let options = PickOptions {
        settings: PickSettings::default(),
        annotate_every: args.annotate_every,
    };
    let o = truss_pipeline::pick::pick_source(
        source.as_mut(),
        f.fruits.as_mut(),
        f.pedicels.as_mut(),
        &args.out,
        &options,
    )?;
    if args.json {
        println!("{}", o.to_json(&f));
        return Ok(());
    }
    let [_, models_ms, pick_ms, _] = o.times.ms_per_frame(o.frames);
    let statuses: Vec<String> = PickStatus::ALL
        .iter()
        .filter(|s| o.count(**s) > 0)
        .map(|s| format!("{} {s}", o.count(*s)))
        .collect();
    let refined = match f.refiner_source {
        FinderSource::None => String::new(),
        _ => format!(", keypoints refined by {}", f.refiner_name()),
    };
    println!(
        "{} frames, {} fruit ({}{refined}), {} pedicels ({}): {}; per frame: models {:.1} ms, pick {:.1} ms -> {}",
        o.frames,
        o.fruits,
        f.fruit_name(),
        o.pedicels,
        f.pedicel_name(),
        if statuses.is_empty() {
            "no fruit".to_owned()
        } else {
            statuses.join(", ")
        },
        models_ms,
        pick_ms,
        args.out.join(truss_pipeline::pick::PICKS_FILE).display()
    );
    Ok(())
}

/// Flags of `truss eval-pick`.
#[derive(Args)]
pub struct EvalPickArgs {
    /// The simulated run (`truss sim --preset pick`) whose picking truth scores the picks.
    pub run: PathBuf,
    /// The `truss pick` output folder (its picks.csv).
    pub dir: PathBuf,
    /// Score the fruit whose centre lies within this many metres of the camera (along its axis): the arm's
    /// reach, beyond which lie the ridge's far side and the next ridge; 0.35 scores the close-ups' fruit.
    #[arg(long, default_value_t = truss_pipeline::pick_eval::REACH_M)]
    pub max_distance_m: f64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |v| format!("{v:.digits$}"))
}

/// Runs `truss eval-pick`.
pub fn eval_pick(args: &EvalPickArgs) -> Result<()> {
    let settings = PickSettings::default();
    let e = truss_pipeline::pick_eval::evaluate_picks(&args.run, &args.dir, &settings, args.max_distance_m)?;
    if args.json {
        println!("{}", e.to_json());
        return Ok(());
    }
    let s = &e.summary;
    println!(
        "{} frames, {} detections ({} within {} m); {} true fruit, {} detected ({:.1}%: the seed's \"successfully detected\"), {} with a visible pedicel",
        e.frames,
        e.detections,
        e.detections_in_reach,
        e.reach_m,
        s.fruits,
        s.detected,
        100.0 * e.detected_share(),
        s.pedicel_visible
    );
    println!(
        "keypoint AP@0.5 (OKS, sigmas 0.035 p1/p2, 0.05 bottom/left/right) {}, AP50-95 {}, PCK@0.05 {:.3}",
        opt(e.keypoint_ap50, 3),
        opt(e.keypoint_ap50_95, 3),
        e.pck05
    );
    println!("{:<42} {:>10} {:>12}", "", "truss", "seed 001");
    println!(
        "{:<42} {:>10} {:>12}",
        "growth angle median / p90 (deg)",
        format!("{} / {}", opt(s.angle_median_deg, 1), opt(s.angle_p90_deg, 1)),
        format!(
            "{} / {}",
            opt(e.seed_angle_median_deg, 1),
            opt(e.seed_angle_p90_deg, 1)
        )
    );
    println!(
        "{:<42} {:>10} {:>12}",
        "cut point to pedicel median / p90 (mm)",
        format!("{} / {}", opt(s.cut_median_mm, 1), opt(s.cut_p90_mm, 1)),
        format!("{} / {}", opt(s.seed_median_mm, 1), opt(s.seed_p90_mm, 1))
    );
    println!(
        "{:<42} {:>10} {:>12}",
        format!(
            "success (within r + {:.0} mm)",
            settings.success_tolerance_m * 1e3
        ),
        format!("{:.1}%", 100.0 * s.success_rate),
        format!("{:.1}%", 100.0 * s.seed_success_rate)
    );
    let statuses: Vec<String> = PickStatus::ALL
        .iter()
        .zip(e.by_status)
        .filter(|(_, n)| *n > 0)
        .map(|(st, n)| format!("{n} {st}"))
        .collect();
    println!("statuses: {}", statuses.join(", "));
    if let Some(precision) = e.pickable_precision() {
        println!(
            "pickable within reach: {} claims, {:.1}% of them cut on the fruit's pedicel",
            e.pickable_claims,
            100.0 * precision
        );
    }
    let failures: Vec<String> = e.failures.iter().map(|(why, n)| format!("{n} {why}")).collect();
    if !failures.is_empty() {
        println!("failed fruit with a visible pedicel: {}", failures.join(", "));
    }
    Ok(())
}

/// Flags of `truss bench pick`.
#[derive(Args)]
pub struct BenchPickArgs {
    /// The run directory (any RGB-D run; a simulated pick run for the oracle).
    pub run: PathBuf,
    #[command(flatten)]
    pub models: ModelArgs,
    /// Passes of pick_frame over the frames (the best is reported).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `truss bench pick`.
pub fn bench_pick(args: &BenchPickArgs) -> Result<()> {
    let mut f = finders(&args.models.spec(), Some(&args.run))?;
    let b = truss_pipeline::pick_bench::pick_bench(
        &args.run,
        f.fruits.as_mut(),
        f.pedicels.as_mut(),
        &PickOptions::default(),
        args.repeat,
    )?;
    let threads = rayon::current_num_threads();
    let runtime = args.models.runtime.name();
    if args.json {
        println!("{}", b.to_json(&f, runtime, threads));
        return Ok(());
    }
    println!(
        "{} frames, {} fruit (fruit: {}, keypoint refiner: {}, pedicels: {}, runtime {}, {threads} threads)",
        b.frames,
        b.fruits,
        f.fruit_name(),
        f.refiner_name(),
        f.pedicel_name(),
        runtime
    );
    println!(
        "pick_frame alone: {:.1} frames/s (best of {})",
        b.pick_frame_fps, b.repeat
    );
    let [read, models, pick, write] = b.times.ms_per_frame(b.frames);
    println!(
        "truss pick whole: {:.1} frames/s (per frame: read {read:.1} ms, models {models:.1} ms, pick {pick:.1} ms, annotate + write {write:.1} ms)",
        b.whole_fps
    );
    Ok(())
}
