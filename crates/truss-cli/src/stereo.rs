//! `truss stereo`: disparity, a preview, 3D points and located fruit from a stereo pair; the matcher's flags.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_core::{Detection, Intrinsics, RgbImage};
use truss_stereo::{RectifiedPair, SgmParams, StereoRig, box_centres, cloud_points, compute_disparity};

use crate::detector::DetectorSpec;

/// Matcher flags, named as OpenCV's StereoSGBM parameters.
#[derive(Args, Clone)]
pub struct MatcherArgs {
    /// Smallest disparity searched.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    pub min_disparity: i32,
    /// Number of disparities searched (a positive multiple of 16, at most 1024).
    #[arg(long, default_value_t = 64)]
    pub num_disparities: usize,
    /// Matching window side (odd).
    #[arg(long, default_value_t = 5)]
    pub block_size: usize,
    /// Penalty for a one-level disparity change (default 8·block_size²).
    #[arg(long)]
    pub p1: Option<u16>,
    /// Penalty for larger disparity changes (default 32·block_size²).
    #[arg(long)]
    pub p2: Option<u16>,
    /// Uniqueness ratio, percent.
    #[arg(long, default_value_t = 10)]
    pub uniqueness_ratio: u32,
    /// Largest left-right disagreement, pixels (negative: no check).
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    pub disp12_max_diff: i32,
    /// Largest speckle region removed, pixels (0: no filter).
    #[arg(long, default_value_t = 100)]
    pub speckle_window_size: usize,
    /// Largest disparity step within a region, pixels.
    #[arg(long, default_value_t = 2)]
    pub speckle_range: i32,
    /// Clip of the Sobel prefilter.
    #[arg(long, default_value_t = 63)]
    pub pre_filter_cap: u8,
    /// Paths: sgbm (5), hh (8), hh4 (4) or 3way (3).
    #[arg(long, default_value = "hh")]
    pub mode: String,
}

impl MatcherArgs {
    /// The library's parameter table, with OpenCV's penalty rule where `--p1` / `--p2` are not given,
    /// validated.
    pub fn params(&self) -> Result<SgmParams> {
        let (rule_p1, rule_p2) = SgmParams::opencv_penalties(self.block_size);
        let penalty = |given: Option<u16>, rule: Option<u16>, name: &str| {
            given.or(rule).with_context(|| {
                format!(
                    "default --{name} for block size {} overflows; give --{name}",
                    self.block_size
                )
            })
        };
        let params = SgmParams {
            min_disparity: self.min_disparity,
            num_disparities: self.num_disparities,
            block_size: self.block_size,
            p1: penalty(self.p1, rule_p1, "p1")?,
            p2: penalty(self.p2, rule_p2, "p2")?,
            disp12_max_diff: self.disp12_max_diff,
            pre_filter_cap: self.pre_filter_cap,
            uniqueness_ratio: self.uniqueness_ratio,
            speckle_window_size: self.speckle_window_size,
            speckle_range: self.speckle_range,
            mode: self.mode.parse()?,
        };
        params.validate()?;
        Ok(params)
    }
}

/// Flags of `truss stereo`.
#[derive(Args)]
pub struct StereoArgs {
    /// Left image, or a recording (ROS 2 MCAP / .db3, ROS 1 bag) of a stereo camera: its `--frame`-th left
    /// image, the right image stamped with it, both cameras' camera_info as the calibration.
    left: PathBuf,
    /// Right image (not with a recording).
    right: Option<PathBuf>,
    /// A recording's left image topic (default: an image topic named with left or infra1).
    #[arg(long)]
    left_topic: Option<String>,
    /// A recording's right image topic (default: an image topic named with right or infra2).
    #[arg(long)]
    right_topic: Option<String>,
    /// Stereo camera file (from `truss calib --right ...`: truss or OpenCV FileStorage YAML), or the left
    /// camera's ROS camera_info (with --right-camera); the pair is rectified with it.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// The right camera's ROS camera_info, when --camera is the left one's: the pair is rectified with the
    /// files' own R and P (a ROS stereo calibration, or `truss calib --format ros`).
    #[arg(long)]
    right_camera: Option<PathBuf>,
    /// The pair is already rectified: no rectification; 3D points need --focal-px and --baseline-m.
    #[arg(long)]
    rectified: bool,
    /// Focal length of the rectified pair, pixels (with --rectified).
    #[arg(long)]
    focal_px: Option<f64>,
    /// Principal point x of the rectified pair, pixels (with --rectified; default: image centre).
    #[arg(long)]
    cx: Option<f64>,
    /// Principal point y of the rectified pair, pixels (with --rectified; default: image centre).
    #[arg(long)]
    cy: Option<f64>,
    /// Baseline, metres (with --rectified).
    #[arg(long)]
    baseline_m: Option<f64>,
    /// Boxes whose 3D centres are wanted, `x1,y1,x2,y2` in left rectified pixels, separated by `;`.
    #[arg(long, value_parser = parse_boxes)]
    boxes: Option<Boxes>,
    /// Detect fruit in both rectified views with this detector (yolo[:MODEL.onnx], yolo-ort[:MODEL.onnx] or
    /// color[:k=v,...]), pair them and locate each fruit's centre (detections_3d.csv).
    #[arg(long, conflicts_with = "detections")]
    detector: Option<DetectorSpec>,
    /// Left detections (truss's `frame,class,score,x1,y1,x2,y2` CSV) in the original left image's pixels;
    /// their 3D centres go to `detections_3d.csv`.
    #[arg(long)]
    detections: Option<PathBuf>,
    /// Right detections of the same pair (same CSV, original right pixels), paired with --detections.
    #[arg(long, requires = "detections")]
    right_detections: Option<PathBuf>,
    /// Frame of --detections (and --right-detections) that belongs to this pair; with a recording, also the
    /// left image read (0-based, in the left topic's order).
    #[arg(long, default_value_t = 0)]
    frame: u64,
    /// Output directory: empty, or an earlier `truss stereo` output (replaced).
    #[arg(long)]
    out: PathBuf,
    /// Write into `--out` even when it holds other files (those are kept).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    matcher: MatcherArgs,
}

/// `--boxes`: each box's text (as the report echoes it) and its `x1, y1, x2, y2`.
type Boxes = Vec<(String, [f32; 4])>;

/// Parses `--boxes` (`x1,y1,x2,y2;...`).
fn parse_boxes(text: &str) -> Result<Boxes> {
    let mut boxes = Vec::new();
    for item in text.split(';').filter(|s| !s.trim().is_empty()) {
        let v: Vec<f32> = item
            .split(',')
            .map(|s| s.trim().parse::<f32>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("box {item:?}: expected x1,y1,x2,y2"))?;
        let Ok(corners) = <[f32; 4]>::try_from(v.as_slice()) else {
            bail!("box {item:?}: expected 4 numbers, got {}", v.len())
        };
        boxes.push((item.to_owned(), corners));
    }
    Ok(boxes)
}

/// The pair to match: two image files, or a recording's pair with its camera_infos.
struct Pair {
    left: RgbImage,
    right: RgbImage,
    /// A recording's left and right calibrations.
    infos: Option<(truss_io::CameraInfo, truss_io::CameraInfo)>,
    /// The pair's name in messages.
    name: String,
}

/// Step 0 of `truss stereo`: the two images, from files or a recording.
fn read_pair(args: &StereoArgs) -> Result<Pair> {
    if !truss_ros::is_recording(&args.left) {
        let right = args
            .right
            .as_ref()
            .context("give the right image after the left one (or a stereo recording alone)")?;
        if args.left_topic.is_some() || args.right_topic.is_some() {
            bail!(
                "--left-topic and --right-topic are for a recording; {} is an image",
                args.left.display()
            );
        }
        return Ok(Pair {
            left: truss_io::read_rgb_image(&args.left)?,
            right: truss_io::read_rgb_image(right)?,
            infos: None,
            name: format!("{} and {}", args.left.display(), right.display()),
        });
    }
    if let Some(right) = &args.right {
        bail!(
            "{} is a recording: it holds both views; drop {}",
            args.left.display(),
            right.display()
        );
    }
    let topics = truss_ros::StereoTopics {
        left: args.left_topic.clone(),
        right: args.right_topic.clone(),
    };
    let frame = truss_ros::read_stereo_pair(&args.left, &topics, args.frame)?;
    for line in &frame.reasons {
        eprintln!("{line}");
    }
    eprintln!(
        "pair: left image {} (stamp {} ns), right image {:+.3} ms from it",
        args.frame,
        frame.stamp_ns,
        frame.right_offset_ns as f64 * 1e-6
    );
    Ok(Pair {
        name: format!("{} frame {}", args.left.display(), args.frame),
        left: frame.left,
        right: frame.right,
        infos: Some((frame.left_info, frame.right_info)),
    })
}

/// Step 1 of `truss stereo`: rectify the pair with `--camera` (a stereo camera file, or with `--right-camera`
/// a camera_info pair), or a recording's camera_infos, or take it as it is with `--rectified`.
fn rectify_pair(args: &StereoArgs, pair: Pair) -> Result<RectifiedPair> {
    let Pair {
        left: left_rgb,
        right: right_rgb,
        infos,
        name,
    } = pair;
    let pair_name = || name.clone();
    if args.rectified {
        let (w, h) = (left_rgb.width(), left_rgb.height());
        let geometry = match (args.focal_px, args.baseline_m) {
            (Some(f), Some(b)) => {
                let c = Intrinsics::centered(w, h, f, f);
                Some((
                    Intrinsics::new(w, h, f, f, args.cx.unwrap_or(c.cx), args.cy.unwrap_or(c.cy)),
                    b,
                ))
            }
            (None, None) => None,
            _ => bail!("--focal-px and --baseline-m go together"),
        };
        return RectifiedPair::as_given(left_rgb, right_rgb, geometry).with_context(pair_name);
    }
    let rig_of = |l: truss_io::CameraInfo, r: truss_io::CameraInfo| {
        StereoRig::from_projections(
            (l.intrinsics, l.distortion),
            (r.intrinsics, r.distortion),
            [l.rectification, r.rectification],
            [l.projection, r.projection],
        )
    };
    let path = match (&args.camera, infos) {
        (Some(path), _) => path,
        (None, Some((l, r))) => {
            let rig = rig_of(l, r).with_context(|| format!("{}'s camera_infos", args.left.display()))?;
            return RectifiedPair::rectify(&left_rgb, &right_rgb, rig).with_context(pair_name);
        }
        (None, None) => bail!("give --camera FILE (a stereo calibration) or --rectified"),
    };
    let rig = if let Some(right_path) = &args.right_camera {
        let l = truss_io::read_camera_info(path)?;
        let r = truss_io::read_camera_info(right_path)?;
        rig_of(l, r).with_context(|| format!("{} and {}", path.display(), right_path.display()))?
    } else {
        StereoRig::from_camera(&truss_io::read_camera_any(path)?)?.with_context(|| {
            format!(
                "{} has no stereo block (calibrate with --right; for ROS camera_info give the right camera's \
                 file with --right-camera)",
                path.display()
            )
        })?
    };
    RectifiedPair::rectify(&left_rgb, &right_rgb, rig).with_context(pair_name)
}

/// Fruit detections of both views in rectified pixels: from `--detector` on the rectified images, or from
/// `--detections` / `--right-detections` mapped into them. `None` when neither is asked for.
fn fruit_boxes(
    args: &StereoArgs,
    pair: &RectifiedPair,
    k: &Intrinsics,
) -> Result<Option<(Vec<Detection>, Vec<Detection>)>> {
    if let Some(spec) = &args.detector {
        if matches!(spec, DetectorSpec::Oracle(_) | DetectorSpec::File(_)) {
            bail!(
                "--detector {}: a stereo pair needs an image detector (yolo, yolo-ort or color); give files with \
                 --detections and --right-detections",
                spec.describe()
            );
        }
        let gate = crate::detector::default_max_depth_m();
        let mut detector = crate::detector::build(spec, Path::new("."), k, gate)?;
        let left = truss_pipeline::detect_fruit(detector.as_mut(), &pair.left_rgb, 0)?;
        let right = truss_pipeline::detect_fruit(detector.as_mut(), &pair.right_rgb, 0)?;
        return Ok(Some((left, right)));
    }
    let Some(path) = &args.detections else {
        return Ok(None);
    };
    let read = |path: &Path| -> Result<Vec<Detection>> {
        Ok(truss_io::read_detections(path)?
            .remove(&args.frame)
            .unwrap_or_default())
    };
    let left = pair.rectify_detections(read(path)?, false);
    let right = match &args.right_detections {
        Some(p) => pair.rectify_detections(read(p)?, true),
        None => Vec::new(),
    };
    Ok(Some((left, right)))
}

/// `truss stereo`: 0. read the pair; 1. rectify; 2. match; 3. write the disparity, its preview and the point cloud; 4. locate
/// the asked-for boxes and detections.
pub fn stereo(args: &StereoArgs) -> Result<()> {
    let params = args.matcher.params()?;
    if args.right_camera.is_some() && args.rectified {
        bail!("--right-camera rectifies the pair; it cannot go with --rectified");
    }
    if args.right_camera.is_some() && args.camera.is_none() {
        bail!("--right-camera is the right camera's camera_info beside the left one's --camera; give both");
    }
    // 0. Read.
    let pair = read_pair(args)?;
    let (w, h) = (pair.left.width(), pair.left.height());
    // 1. Rectify.
    let pair = rectify_pair(args, pair)?;
    // 2. Match.
    let start = std::time::Instant::now();
    let disp = compute_disparity(&pair.left, &pair.right, &params)?;
    let ms = start.elapsed().as_secs_f64() * 1000.0;
    // 3. Write.
    let out = |name: &str| args.out.join(name);
    truss_io::prepare_output(&args.out, &truss_io::STEREO_OUTPUT, args.force)?;
    truss_io::write_depth_png(&out("disparity.png"), &disp.to_depth_image()?)?;
    truss_io::write_rgb_png(&out("disparity_preview.png"), &disp.preview(&params))?;
    let share = disp.valid_count() as f64 / (f64::from(w) * f64::from(h));
    println!(
        "disparity: {w}x{h}, {:.1}% valid, {ms:.1} ms ({} threads)",
        100.0 * share,
        rayon::current_num_threads()
    );
    let Some((k, baseline)) = pair.geometry else {
        if args.boxes.is_some() || args.detections.is_some() || args.detector.is_some() {
            bail!(
                "--boxes, --detections and --detector need geometry: --camera, or --focal-px and --baseline-m"
            );
        }
        println!("wrote {}", args.out.display());
        return Ok(());
    };
    let points = cloud_points(&disp, &pair.left_rgb, &k, baseline);
    truss_io::write_points_csv(&out("points.csv"), &points)?;
    truss_io::write_points_ply(&out("points.ply"), &points)?;
    println!("points: {} (points.csv, points.ply)", points.len());
    // 4. Locate.
    if let Some(boxes) = &args.boxes {
        let corners: Vec<[f32; 4]> = boxes.iter().map(|(_, c)| *c).collect();
        let centres = box_centres(&disp, &k, baseline, &corners);
        for ((item, _), c) in boxes.iter().zip(&centres) {
            match c.centre_m {
                Some(p) => println!("box {item}: ({:.4}, {:.4}, {:.4}) m", p[0], p[1], p[2]),
                None => println!("box {item}: no valid disparity"),
            }
        }
        truss_io::write_box_centres(&out("boxes.csv"), &centres)?;
    }
    if let Some((left, right)) = fruit_boxes(args, &pair, &k)? {
        let rows = pair.locate_detections((&k, baseline), &disp, &params, args.frame, (&left, &right));
        truss_io::write_located(&out("detections_3d.csv"), &rows)?;
        let found = rows.iter().filter(|r| r.fruit.is_some()).count();
        let paired = rows
            .iter()
            .filter(|r| r.fruit.is_some_and(|f| f.right.is_some()))
            .count();
        println!(
            "fruit: {} in the left view, {} in the right; {paired} located from both views, {} from the \
             disparity alone, {} not located (detections_3d.csv)",
            left.len(),
            right.len(),
            found - paired,
            left.len() - found
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}
