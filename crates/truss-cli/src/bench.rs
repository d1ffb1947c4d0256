//! `truss bench`: speed measurements reported as rates and ratios within one run.

use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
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
    /// Semi-global matching ms per frame on Middlebury Motorcycle (full pair and a 640x480 crop), on one
    /// thread and on all threads; with --opencv-python, OpenCV StereoSGBM timed in the same run with the same
    /// parameters and thread count, and the ratio.
    Stereo(BenchStereoArgs),
    /// A YOLO model's preprocessing, inference and decoding ms per 1280x720 frame on tract and ONNX Runtime
    /// (feature `ort`); with --onnxruntime-python, Python onnxruntime on the same input and threads.
    Detect(crate::bench_detect::BenchDetectArgs),
    /// 3D fruit centres on a simulated stereo run (`truss sim --stereo-baseline-m`) against the exact ones:
    /// the seed's box-centre triangulation, the boxes' tangent planes, and truss's (tangent planes of
    /// refined boxes), with the same detections and pairs.
    Locate(crate::bench_locate::BenchLocateArgs),
    /// Seed 003 on a 1M-point day cloud: DBSCAN against scikit-learn's (--sklearn-python, same features,
    /// eps and min_samples, one thread each) and the whole day, cloud to fruit table.
    Grow(crate::grow_bench::BenchGrowArgs),
    /// Frames/s read and decoded from an MCAP with raw images (a simulated row exported, or REC) against the
    /// same frames from a run directory and Python rosbags (--rosbags-python), with the reader's peak memory.
    Read(crate::bench_read::BenchReadArgs),
    /// The results store: concurrent writers into SQLite (and PostgreSQL with --postgres), every run then
    /// checked present once with matching totals; `truss db rows` on a store of 1,000 runs.
    Store(crate::bench_store::BenchStoreArgs),
    /// Seed 001's picking: pick_frame frames/s on frames held in memory, and the whole `truss pick` per
    /// frame (read, models or the oracle, pick, annotate, write).
    Pick(crate::pick::BenchPickArgs),
}

/// Flags of `truss bench stereo`.
#[derive(Args)]
pub struct BenchStereoArgs {
    /// Data folder holding `stereo-motorcycle/` (default: $TRUSS_DATA, else ../shared/data).
    #[arg(long)]
    data: Option<std::path::PathBuf>,
    /// Timed runs per measurement (the best is reported, for truss and OpenCV alike).
    #[arg(long, default_value_t = 10)]
    repeat: usize,
    /// A Python with opencv-python-headless and numpy, to time OpenCV in the same run.
    #[arg(long)]
    opencv_python: Option<std::path::PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    matcher: crate::stereo::MatcherArgs,
}

/// Flags of `truss bench count`.
#[derive(Args)]
pub struct BenchCountArgs {
    /// Run directory or recording to count (its first `--frames` frames are loaded into memory).
    run: std::path::PathBuf,
    /// Frames to load.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Passes over the loaded frames per measurement.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// Detector (a recording has no ground truth for the oracle: name yolo or color).
    #[arg(long, default_value = crate::count::ORACLE_DETECTOR)]
    detector: crate::detector::DetectorSpec,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    topics: crate::recording::TopicArgs,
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
        BenchCommand::Stereo(args) => bench_stereo(args),
        BenchCommand::Locate(args) => crate::bench_locate::bench_locate(args),
        BenchCommand::Grow(args) => crate::grow_bench::bench_grow(args),
        BenchCommand::Detect(args) => crate::bench_detect::bench_detect(args),
        BenchCommand::Store(args) => crate::bench_store::bench_store(args),
        BenchCommand::Read(args) => crate::bench_read::bench_read(args),
        BenchCommand::Pick(args) => crate::pick::bench_pick(args),
    }
}

fn bench_sim(args: &BenchSimArgs) -> Result<()> {
    let sim = Simulation::new(SimConfig::preset(Preset::from_name(&args.preset)?, args.seed))?;
    let r = truss_pipeline::bench::sim_rates(&sim, args.frames)?;
    let (n, threads) = (r.frames, r.threads);
    let (render_1, render_all, full_all) = (r.render_fps_1_thread, r.render_fps, r.render_and_write_fps);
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
    let r = if crate::recording::is_recording(&args.run) {
        crate::recording::refuse_oracle(&args.detector)?;
        let mut source = crate::recording::open_source(&args.run, &args.topics)?;
        truss_pipeline::bench::count_rates_of(
            &args.run,
            &mut source,
            &args.detector,
            args.frames,
            args.repeat,
        )?
    } else {
        truss_pipeline::bench::count_rates(&args.run, &args.detector, args.frames, args.repeat)?
    };
    let (n, ours, paper, camera) = (r.frames, r.truss_fps, r.paper_fps, r.camera);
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

/// Times OpenCV StereoSGBM (argv: folder, mode, repeats, threads, ten parameters); prints the best ms of
/// the full pair and of the 640x480 crop.
const OPENCV_SGBM_TIMER: &str = r"
import sys, time, cv2, numpy as np
root, mode, n, threads = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
p = [int(v) for v in sys.argv[5:15]]
cv2.setNumThreads(threads)
l = cv2.cvtColor(cv2.imread(root + '/motorcycle_left.png'), cv2.COLOR_BGR2GRAY)
r = cv2.cvtColor(cv2.imread(root + '/motorcycle_right.png'), cv2.COLOR_BGR2GRAY)
modes = {'sgbm': cv2.STEREO_SGBM_MODE_SGBM, 'hh': cv2.STEREO_SGBM_MODE_HH, 'hh4': cv2.STEREO_SGBM_MODE_HH4, '3way': cv2.STEREO_SGBM_MODE_SGBM_3WAY}
m = cv2.StereoSGBM_create(minDisparity=p[0], numDisparities=p[1], blockSize=p[2], P1=p[3], P2=p[4], disp12MaxDiff=p[5], preFilterCap=p[6], uniquenessRatio=p[7], speckleWindowSize=p[8], speckleRange=p[9], mode=modes[mode])
for crop in (False, True):
    a, b = (np.ascontiguousarray(l[:480, :640]), np.ascontiguousarray(r[:480, :640])) if crop else (l, r)
    m.compute(a, b)
    ts = []
    for _ in range(n):
        t = time.perf_counter(); m.compute(a, b); ts.append(time.perf_counter() - t)
    print(1000 * min(ts))
";

/// The top-left `w` x `h` of a gray image.
fn crop(img: &truss_stereo::GrayImage, w: u32, h: u32) -> Result<truss_stereo::GrayImage> {
    let (w, h) = (w.min(img.width()), h.min(img.height()));
    let src = img.as_bytes();
    let mut data = Vec::with_capacity(w as usize * h as usize);
    for y in 0..h as usize {
        data.extend_from_slice(&src[y * img.width() as usize..][..w as usize]);
    }
    Ok(truss_stereo::GrayImage::new(w, h, data)?)
}

fn bench_stereo(args: &BenchStereoArgs) -> Result<()> {
    use anyhow::Context;
    /// The comparison size named by issue 6.
    const VGA: (u32, u32) = (640, 480);
    let root = args
        .data
        .clone()
        .or_else(|| std::env::var_os("TRUSS_DATA").map(std::path::PathBuf::from))
        .unwrap_or_else(|| std::path::PathBuf::from("../shared/data"))
        .join("stereo-motorcycle");
    if !root.is_dir() {
        anyhow::bail!("{} not found: give --data DIR or set TRUSS_DATA", root.display());
    }
    let params = args.matcher.params()?;
    let left = truss_io::read_gray_image(&root.join("motorcycle_left.png"))?;
    let right = truss_io::read_gray_image(&root.join("motorcycle_right.png"))?;
    let pairs = [
        (left.clone(), right.clone()),
        (crop(&left, VGA.0, VGA.1)?, crop(&right, VGA.0, VGA.1)?),
    ];
    let repeat = args.repeat.max(1);
    let median_ms = |l: &truss_stereo::GrayImage, r: &truss_stereo::GrayImage| -> Result<f64> {
        // One matcher per size, as a camera stream would use it (OpenCV's matcher object also keeps buffers).
        let mut matcher = truss_stereo::SgmMatcher::new(params);
        matcher.compute(l, r)?;
        let mut t = Vec::with_capacity(repeat);
        for _ in 0..repeat {
            let s = Instant::now();
            std::hint::black_box(matcher.compute(l, r)?);
            t.push(s.elapsed().as_secs_f64() * 1000.0);
        }
        // Best of the runs: the least disturbed by other work on the machine, for both matchers alike.
        Ok(t.iter().copied().fold(f64::INFINITY, f64::min))
    };
    let all = rayon::current_num_threads();
    let mut rows = Vec::new();
    for threads in if all > 1 { vec![1, all] } else { vec![1] } {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
        let ours: Vec<f64> =
            pool.install(|| pairs.iter().map(|(l, r)| median_ms(l, r)).collect::<Result<_>>())?;
        let opencv = match &args.opencv_python {
            Some(py) => {
                let p = &params;
                let o = std::process::Command::new(py)
                    .arg("-c")
                    .arg(OPENCV_SGBM_TIMER)
                    .arg(&root)
                    .args([args.matcher.mode.clone(), repeat.to_string(), threads.to_string()])
                    .args(
                        [
                            i64::from(p.min_disparity),
                            i64::try_from(p.num_disparities)?,
                            i64::try_from(p.block_size)?,
                            i64::from(p.p1),
                            i64::from(p.p2),
                            i64::from(p.disp12_max_diff),
                            i64::from(p.pre_filter_cap),
                            i64::from(p.uniqueness_ratio),
                            i64::try_from(p.speckle_window_size)?,
                            i64::from(p.speckle_range),
                        ]
                        .map(|v| v.to_string()),
                    )
                    .output()
                    .with_context(|| format!("running {}", py.display()))?;
                if !o.status.success() {
                    anyhow::bail!("OpenCV timer failed: {}", String::from_utf8_lossy(&o.stderr));
                }
                let v: Vec<f64> = String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .map(|l| l.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .context("parsing the OpenCV timer's output")?;
                Some(v)
            }
            None => None,
        };
        rows.push((threads, ours, opencv));
    }
    let (w, h) = (left.width(), left.height());
    if args.json {
        let items: Vec<String> = rows
            .iter()
            .map(|(t, o, c)| {
                let cv = c.as_ref().map_or_else(
                    || "null".to_string(),
                    |c| format!("{{\"full_ms\": {:.2}, \"vga_ms\": {:.2}}}", c[0], c[1]),
                );
                format!(
                    "{{\"threads\": {t}, \"full_ms\": {:.2}, \"vga_ms\": {:.2}, \"opencv\": {cv}}}",
                    o[0], o[1]
                )
            })
            .collect();
        println!(
            "{{\"mode\": \"{}\", \"width\": {w}, \"height\": {h}, \"runs\": [{}]}}",
            args.matcher.mode,
            items.join(", ")
        );
        return Ok(());
    }
    println!(
        "truss bench stereo: Motorcycle {w}x{h} and 640x480 crop, mode {}, {} disparities, block {}, best of {repeat}",
        args.matcher.mode, params.num_disparities, params.block_size
    );
    println!("| size | threads | truss ms/frame | OpenCV ms/frame | OpenCV / truss |");
    println!("|---|---:|---:|---:|---:|");
    for (threads, ours, cv) in &rows {
        for (i, size) in [format!("{w}x{h}"), "640x480".to_string()].iter().enumerate() {
            let (c, ratio) = cv.as_ref().map_or(("-".to_string(), "-".to_string()), |c| {
                (format!("{:.1}", c[i]), format!("{:.2}x", c[i] / ours[i]))
            });
            println!("| {size} | {threads} | {:.1} | {c} | {ratio} |", ours[i]);
        }
    }
    Ok(())
}
