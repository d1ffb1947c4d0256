//! `truss sim` and `truss demo`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use truss_sim::{LightingPreset, OdometryNoise, Preset, RunSummary, SimConfig, Simulation};

/// Flags of `truss sim`.
#[derive(Args)]
pub struct SimArgs {
    /// Run length: row-short (6 m, 300 frames) or row-full (60 m, 3000 frames); pick, seed 001's two-stage
    /// capture (an overview pass, then close-ups of single trusses at 0.20-0.30 m; 640x480) with the picking
    /// truth (keypoints, pedicel images, cut points) in gt/; or growth, a season of daily point clouds of one
    /// plant (seed 003: `truss grow`).
    #[arg(long, default_value = "row-short")]
    preset: String,
    /// With --preset growth: days of the season [default: 40].
    #[arg(long)]
    days: Option<u32>,
    /// With --preset growth: summer or winter (slower, ~10 days later).
    #[arg(long, default_value = "summer")]
    season: String,
    /// Seed of every random choice; the same seed and flags give byte-identical files.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Output run directory.
    #[arg(long, required_unless_present = "export_yolo")]
    out: Option<PathBuf>,
    /// Instead of a run, add every `--export-every`-th frame to a YOLO detector dataset in this folder
    /// (created or appended to): images/*.png, labels/*.txt (`cls cx cy w h`, classes truss, fruit_mature,
    /// fruit_immature), ignore/*.txt (boxes too occluded or small to demand) and data.yaml. No depth, no run.
    #[arg(long, conflicts_with = "out")]
    export_yolo: Option<PathBuf>,
    /// With --export-yolo: what to label — detect (boxes of trusses and fruit), pose (fruit boxes with seed
    /// 001's five keypoints: `kpt_shape: [5, 3]`, `flip_idx` in data.yaml; classes fruit_mature,
    /// fruit_immature) or seg (each fruit's pedicel as a polygon; class pedicel) [default: detect].
    #[arg(long)]
    task: Option<String>,
    /// With --export-yolo: export one frame in this many [default: 10].
    #[arg(long)]
    export_every: Option<usize>,
    /// With --export-yolo: shrink the images this many times (area average), e.g. 2 for 640x360 from
    /// 1280x720 [default: 1].
    #[arg(long)]
    export_shrink: Option<u32>,
    #[command(flatten)]
    randomise: RandomiseArgs,
    /// Write into `--out` even when it holds files that are not an earlier run (those are kept; an
    /// earlier run's files are always replaced, stale frames included).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    scene: SceneArgs,
}

/// `truss sim --export-yolo`'s domain randomisation (docs/detect.md: what tells the renders from real
/// photos); each off at 0, its default.
#[derive(Args)]
pub struct RandomiseArgs {
    /// With --export-yolo: standard deviation of each colour channel's log gain (white balance, LED light;
    /// 0.15 covers the shared photos' magenta cast).
    #[arg(long, default_value_t = 0.0)]
    dr_cast: f64,
    /// With --export-yolo: standard deviation of the log exposure gain.
    #[arg(long, default_value_t = 0.0)]
    dr_exposure: f64,
    /// With --export-yolo: most saturation taken away, a share in [0, 1] (real green fruit are paler).
    #[arg(long, default_value_t = 0.0)]
    dr_saturation: f64,
    /// With --export-yolo: largest Gaussian blur, pixels (the photos are far softer than the renders).
    #[arg(long, default_value_t = 0.0)]
    dr_blur_px: f64,
    /// With --export-yolo: largest sensor-noise standard deviation, 8-bit levels.
    #[arg(long, default_value_t = 0.0)]
    dr_noise: f64,
    /// With --export-yolo: largest log gain of light from one side in a random direction, reached half
    /// the image's diagonal from its centre (0.4: 0.67x there on one side, 1.5x on the other).
    #[arg(long, default_value_t = 0.0)]
    dr_light: f64,
    /// With --export-yolo: largest standard deviation of a smooth random log gain over cells of 8–48 px
    /// (mottled skin and leaves, uneven light).
    #[arg(long, default_value_t = 0.0)]
    dr_texture: f64,
    /// With --export-yolo: most distractors per image (bars and discs of greenhouse colours, painted
    /// clear of every labelled object).
    #[arg(long, default_value_t = 0)]
    dr_distractors: u32,
    /// With --export-yolo: worst JPEG quality, drawn in [Q, 95] per image; 0 for none.
    #[arg(long, default_value_t = 0)]
    dr_jpeg: u8,
}

impl RandomiseArgs {
    fn settings(&self) -> truss_sim::Randomise {
        truss_sim::Randomise {
            cast: self.dr_cast,
            exposure: self.dr_exposure,
            saturation: self.dr_saturation,
            blur_px: self.dr_blur_px,
            noise: self.dr_noise,
            light: self.dr_light,
            texture: self.dr_texture,
            distractors: self.dr_distractors,
            jpeg: self.dr_jpeg,
        }
    }
}

/// Flags shared by `truss sim` and `truss demo`.
#[derive(Args)]
pub struct SceneArgs {
    /// Lighting: morning, noon or evening.
    #[arg(long, default_value = "noon")]
    lighting: String,
    /// Odometry error level: scale error and per-step drift as a share of travel, plus slips (0.02 = 2%).
    #[arg(long, default_value_t = 0.0)]
    odometry_noise: f64,
    /// Probability that a frame is dropped.
    #[arg(long, default_value_t = 0.0)]
    drop_rate: f64,
    /// Track length in metres (overrides the preset's).
    #[arg(long)]
    length_m: Option<f64>,
    /// Image width; the focal length scales with it (823.88 px at 1280) [default: 1280; 640 for --preset
    /// pick].
    #[arg(long)]
    width: Option<u32>,
    /// Image height [default: 720; 480 for --preset pick].
    #[arg(long)]
    height: Option<u32>,
    /// Distance from the camera to the target ridge, metres (default: drawn in 0.40–0.50).
    #[arg(long)]
    ridge_distance_m: Option<f64>,
    /// Also render a right camera this far along the travel (metres, e.g. 0.06), with the exact
    /// disparity of every left image in gt/disparity/ (16-bit, x16); camera.yaml gets the stereo block.
    #[arg(long)]
    stereo_baseline_m: Option<f64>,
}

impl SceneArgs {
    fn config(&self, preset: &str, seed: u64) -> Result<SimConfig> {
        let preset = Preset::from_name(preset)?;
        let (w, h) = preset.size();
        let mut c =
            SimConfig::preset(preset, seed).with_size(self.width.unwrap_or(w), self.height.unwrap_or(h));
        c.lighting = LightingPreset::from_name(&self.lighting)?;
        c.odometry_noise = OdometryNoise::from_level(self.odometry_noise);
        c.drop_rate = self.drop_rate;
        c.ridge_distance_m = self.ridge_distance_m;
        c.stereo_baseline_m = self.stereo_baseline_m;
        if let Some(l) = self.length_m {
            c.length_m = l;
        }
        c.validate()?;
        Ok(c)
    }
}

/// Writes a run with a progress bar on stderr.
/// Simulates `config` into the run directory `out`: an empty folder or an earlier run (replaced whole);
/// another folder only with `force` (its run files replaced, the rest kept).
fn write_run(config: SimConfig, out: &Path, force: bool) -> Result<(Simulation, RunSummary, f64)> {
    let sim = Simulation::new(config)?;
    truss_io::prepare_output(out, &truss_io::RUN_OUTPUT, force)?;
    let bar = ProgressBar::new(sim.plan().len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{spinner} rendering [{bar:40}] {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let start = std::time::Instant::now();
    let summary = sim
        .write_run(out, |n| bar.set_position(n))
        .with_context(|| format!("writing {}", out.display()))?;
    bar.finish_and_clear();
    Ok((sim, summary, start.elapsed().as_secs_f64()))
}

fn print_summary(sim: &Simulation, summary: &RunSummary, seconds: f64, out: &Path) {
    let c = sim.config();
    let fps = summary.frames as f64 / seconds.max(1e-9);
    println!(
        "wrote {} ({} frames, {}x{}, {} light, ridge at {:.3} m) in {seconds:.1} s ({fps:.1} frames/s)",
        out.display(),
        summary.frames,
        c.width,
        c.height,
        c.lighting.name(),
        sim.scene().ridge_distance_m
    );
    println!();
    println!("ground truth of the target ridge (trusses seen in the run)");
    println!("| trusses | scored trusses | mature fruit | immature fruit | fruit |");
    println!("|--------:|---------------:|-------------:|---------------:|------:|");
    println!(
        "| {:>7} | {:>14} | {:>12} | {:>14} | {:>5} |",
        summary.trusses,
        summary.scored_trusses,
        summary.mature,
        summary.immature,
        summary.mature + summary.immature
    );
}

/// `truss sim`.
pub fn sim(args: &SimArgs) -> Result<()> {
    if args.preset == "growth" {
        let Some(out) = &args.out else {
            anyhow::bail!("truss sim --preset growth needs --out DIR");
        };
        return crate::grow::sim_growth(args.seed, args.days.unwrap_or(40), &args.season, out);
    }
    if args.days.is_some() {
        anyhow::bail!("--days only applies with --preset growth");
    }
    let config = args.scene.config(&args.preset, args.seed)?;
    if let Some(dir) = &args.export_yolo {
        let task = truss_sim::yolo_pick::Task::from_name(args.task.as_deref().unwrap_or("detect"))?;
        return export_yolo(
            config,
            dir,
            task,
            args.export_every.unwrap_or(DEFAULT_EXPORT_EVERY),
            args.export_shrink.unwrap_or(1),
            args.randomise.settings(),
        );
    }
    if args.export_every.is_some()
        || args.export_shrink.is_some()
        || args.task.is_some()
        || !args.randomise.settings().is_off()
    {
        anyhow::bail!("--export-every, --export-shrink, --task and --dr-* only apply with --export-yolo DIR");
    }
    let Some(out) = &args.out else {
        anyhow::bail!("truss sim needs --out DIR (or --export-yolo DIR)");
    };
    let (sim, summary, seconds) = write_run(config, out, args.force)?;
    print_summary(&sim, &summary, seconds, out);
    Ok(())
}

/// One exported frame in this many by default: at 5 frames/s and 0.1 m/s the view (about 0.7 m of ridge)
/// moves 0.2 m between exported frames, so near-duplicate images are not exported.
const DEFAULT_EXPORT_EVERY: usize = 10;

/// `truss sim --export-yolo`.
fn export_yolo(
    config: SimConfig,
    dir: &Path,
    task: truss_sim::yolo_pick::Task,
    every: usize,
    shrink: u32,
    randomise: truss_sim::Randomise,
) -> Result<()> {
    if every == 0 || shrink == 0 {
        anyhow::bail!("--export-every ({every}) and --export-shrink ({shrink}) must be at least 1");
    }
    let mut sim = Simulation::new(config)?;
    sim.set_randomise(randomise)?;
    let total = sim.plan().len().div_ceil(every) as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{spinner} exporting [{bar:40}] {pos}/{len} images {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let start = std::time::Instant::now();
    let s = sim
        .export_yolo_task(dir, task, every, shrink, |n| bar.set_position(n))
        .with_context(|| format!("exporting to {}", dir.display()))?;
    bar.finish_and_clear();
    let c = sim.config();
    let labels = match task {
        truss_sim::yolo_pick::Task::Detect => format!(
            "{} truss, {} fruit_mature, {} fruit_immature labels",
            s.labels[0], s.labels[1], s.labels[2]
        ),
        truss_sim::yolo_pick::Task::Pose => format!(
            "{} fruit_mature, {} fruit_immature labels with 5 keypoints",
            s.labels[0], s.labels[1]
        ),
        truss_sim::yolo_pick::Task::Seg => format!("{} pedicel polygons", s.labels[0]),
    };
    println!(
        "exported {} images ({}x{}, {} light, seed {}) to {} in {:.1} s: {labels}, {} ignored boxes",
        s.images,
        c.width / shrink,
        c.height / shrink,
        c.lighting.name(),
        c.seed,
        dir.display(),
        start.elapsed().as_secs_f64(),
        s.ignored
    );
    Ok(())
}

/// Flags of `truss demo`.
#[derive(Args)]
pub struct DemoArgs {
    /// Where to write the simulated run and the report.
    #[arg(long, default_value = "truss-demo")]
    out: PathBuf,
    /// Seed of the simulated row.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Detector to count with (as `truss count --detector`), e.g. `oracle` for the tracker apart from vision.
    #[arg(long, default_value = crate::count::DEFAULT_DETECTOR)]
    detector: crate::detector::DetectorSpec,
    #[command(flatten)]
    scene: SceneArgs,
}

/// `truss demo`: simulate `row-short`, count it, evaluate the count, print the seed's tables, and write a
/// report with one annotated frame.
pub fn demo(args: &DemoArgs) -> Result<()> {
    let config = args.scene.config("row-short", args.seed)?;
    let run_dir = args.out.join("run");
    let (sim, summary, seconds) = write_run(config, &run_dir, false)?;
    print_summary(&sim, &summary, seconds, &run_dir);
    // Count with the chosen detector and the default settings, then score against the ground truth.
    let spec = &args.detector;
    let count_dir = args.out.join("count");
    let counted = crate::count::count_run(
        &run_dir,
        &count_dir,
        spec,
        &truss_count::CountConfig::default(),
        true,
        false,
    )?;
    let eval = truss_pipeline::evaluate(&run_dir, &count_dir, None)?;
    println!(
        "\ncounted with detector {} ({:.0} frames/s after detection)\n",
        spec.describe(),
        counted.post_detection_fps
    );
    let tables = eval.tables();
    print!("{tables}");
    // One annotated frame from the middle of the run: ground truth (cyan scored, orange ignored) and the
    // tracker's boxes, each track in its own colour.
    let Some(middle) = sim.plan().get(sim.plan().len() / 2).map(|p| p.index) else {
        anyhow::bail!(
            "every frame of the run was dropped (--drop-rate {}); nothing to count",
            args.scene.drop_rate
        );
    };
    let frame_png = args.out.join("frame.png");
    let picture = truss_pipeline::picture::frame_picture(&run_dir, middle, 2, Some(&count_dir))?;
    truss_io::write_rgb_png(&frame_png, &picture)
        .with_context(|| format!("writing {}", frame_png.display()))?;
    println!("wrote {}", frame_png.display());
    let report = args.out.join("report.md");
    let text = format!(
        "# truss demo\n\nSimulated row `{}` (seed {}, {} frames, {} light), counted with `{}` and truss's default \
         settings into `count/`.\n\n{tables}\n![frame {middle}](frame.png)\n\nFrame {middle}: ground truth in cyan \
         (scored) and orange (ignored); the tracker's boxes offset by 4 px in one colour per track, labelled \
         `#id nM nI` with the truss's final mature (M) and immature (I) count; dots: each counted fruit's 3D \
         position projected into this frame, red mature and green immature.\n",
        run_dir.display(),
        args.seed,
        summary.frames,
        sim.config().lighting.name(),
        spec.describe(),
    );
    truss_io::write_atomic(&report, text.as_bytes())
        .with_context(|| format!("writing {}", report.display()))?;
    println!("\nreport: {}", report.display());
    let caption = format!(
        "frame {middle} of the demo run: ground truth in cyan (scored) and orange (ignored), the tracker's \
         boxes labelled #id nM nI, dots the counted fruit (red mature, green immature)"
    );
    crate::report::demo_store(&args.out, &count_dir, &frame_png, &caption)?;
    Ok(())
}
