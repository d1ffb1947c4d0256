//! `truss calib` and `truss stereo`: chessboard calibration, and disparity / 3D points from a stereo pair.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_core::{BBox, Camera, DepthImage, Detection, Distortion, Frame, Intrinsics, RgbImage, Stereo};
use truss_stereo::{
    BoardSize, CalibParams, CameraCalibration, CornerParams, DISP_SCALE, Disparity, EdgeRefine, GrayImage,
    LocateMethod, Located, PairParams, Rectification, RectifyMap, RefineImages, RimFitParams, RimParams,
    SgmParams, box_centre_point, calibrate_camera, calibrate_stereo, compute_disparity, find_chessboard,
    locate_fruits, pair_boxes, point_from_disparity, rectify_stereo,
};

use crate::detector::DetectorSpec;

/// Flags of `truss calib`.
#[derive(Args)]
pub struct CalibArgs {
    /// Inner corners per row x rows (OpenCV's patternSize), e.g. 9x6.
    #[arg(long)]
    board: String,
    /// Side of one square in metres (sets the unit of the stereo translation).
    #[arg(long, default_value_t = 0.025)]
    square_m: f64,
    /// Left (or only) camera's images: a path whose file name may hold `*` and `?`, e.g. 'DIR/left*.jpg'.
    #[arg(long)]
    left: String,
    /// Right camera's images, paired with the left ones in sorted order.
    #[arg(long)]
    right: Option<String>,
    /// Output camera file (truss camera.yaml; with --right it holds the stereo block).
    #[arg(long)]
    out: PathBuf,
    /// Camera file format: truss (camera.yaml), opencv (FileStorage YAML, as calibrateCamera / stereo_calib
    /// write it) or ros (camera_info YAML; with --right also `<out>_right.yaml`, both rectified as
    /// stereoRectify does).
    #[arg(long, default_value = "truss")]
    format: String,
    /// `cornerSubPix` half window, pixels (OpenCV's winSize; its stereo sample uses 11).
    #[arg(long, default_value_t = 11)]
    subpix_win: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Files matching `pattern`, whose directory part is literal and whose file name may hold `*` and `?`.
pub fn expand_glob(pattern: &str) -> Result<Vec<PathBuf>> {
    let path = Path::new(pattern);
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .with_context(|| format!("{pattern}: no file name pattern"))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading directory {}", dir.display()))?
        .filter_map(Result::ok)
        .filter(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|n| wildcard(name.as_bytes(), n.as_bytes()))
        })
        .map(|e| e.path())
        .collect();
    out.sort();
    if out.is_empty() {
        bail!("no files match {pattern}");
    }
    Ok(out)
}

/// `*` (any run) and `?` (any one byte) matching.
fn wildcard(p: &[u8], s: &[u8]) -> bool {
    match (p.first(), s.first()) {
        (None, None) => true,
        (Some(b'*'), _) => wildcard(&p[1..], s) || (!s.is_empty() && wildcard(p, &s[1..])),
        (Some(b'?'), Some(_)) => wildcard(&p[1..], &s[1..]),
        (Some(a), Some(b)) if a == b => wildcard(&p[1..], &s[1..]),
        _ => false,
    }
}

/// Reads an image file as RGB.
pub fn read_rgb(path: &Path) -> Result<RgbImage> {
    Ok(truss_io::read_rgb_image(path)?)
}

/// Reads an image file as OpenCV-style gray.
pub fn read_gray(path: &Path) -> Result<GrayImage> {
    let img = image::open(path).with_context(|| format!("reading image {}", path.display()))?;
    if let image::DynamicImage::ImageLuma8(g) = img {
        let (w, h) = g.dimensions();
        return Ok(GrayImage::new(w, h, g.into_raw())?);
    }
    let rgb = img.to_rgb8();
    let (w, h) = rgb.dimensions();
    Ok(GrayImage::from_rgb(&RgbImage::new(w, h, rgb.into_raw())?))
}

/// Corners of one view, `None` where the board was not found.
type ViewCorners = Option<Vec<[f64; 2]>>;

/// Corners of every view where the board is found; a view without it is reported on stderr and skipped.
fn detect(
    files: &[PathBuf],
    board: BoardSize,
    params: &CornerParams,
) -> Result<(Vec<ViewCorners>, (u32, u32))> {
    let mut size = None;
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let img = read_gray(f)?;
        let s = (img.width(), img.height());
        if *size.get_or_insert(s) != s {
            bail!(
                "{}: {}x{} differs from the first image's {:?}",
                f.display(),
                s.0,
                s.1,
                size
            );
        }
        match find_chessboard(&img, board, params) {
            Ok(c) => out.push(Some(c)),
            Err(e) => {
                eprintln!("warning: {}: {e}; view skipped", f.display());
                out.push(None);
            }
        }
    }
    Ok((out, size.unwrap_or((0, 0))))
}

fn camera_json(c: &CameraCalibration, views: usize) -> String {
    let k = c.intrinsics;
    format!(
        "{{\"views\": {views}, \"rms_px\": {:.6}, \"fx\": {:.6}, \"fy\": {:.6}, \"cx\": {:.6}, \"cy\": {:.6}}}",
        c.rms_px, k.fx, k.fy, k.cx, k.cy
    )
}

/// The formats of `--format`.
const CAMERA_FORMATS: &str = "truss, opencv or ros";

/// Writes a camera in the format `--format` names; returns the files written.
fn write_camera_as(path: &Path, format: &str, camera: &Camera) -> Result<Vec<PathBuf>> {
    match format {
        "truss" => truss_io::write_camera(path, camera)?,
        "opencv" => truss_io::write_opencv_camera(path, camera)?,
        "ros" => return write_camera_info_files(path, camera),
        other => bail!("--format {other:?}: expected {CAMERA_FORMATS}"),
    }
    Ok(vec![path.to_owned()])
}

/// The right camera's camera_info file beside the left one's: `DIR/left.yaml` -> `DIR/left_right.yaml`.
fn right_info_path(left: &Path) -> PathBuf {
    let stem = left
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let ext = left
        .extension()
        .map_or_else(|| "yaml".to_owned(), |e| e.to_string_lossy().into_owned());
    left.with_file_name(format!("{stem}_right.{ext}"))
}

/// ROS camera_info files: one for a mono camera; for a pair, the left and the right camera with the
/// rectification (R) and rectified projections (P) of [`rectify_stereo`], as ROS's stereo calibrator writes.
fn write_camera_info_files(path: &Path, camera: &Camera) -> Result<Vec<PathBuf>> {
    let Some(st) = camera.stereo else {
        let info = truss_io::CameraInfo::mono(camera.intrinsics, camera.distortion);
        truss_io::write_camera_info(path, "camera", &info)?;
        return Ok(vec![path.to_owned()]);
    };
    let rect = rectify_stereo(
        &camera.intrinsics,
        &camera.distortion,
        &st.right,
        &st.right_distortion,
        &st.rotation,
        &st.translation_m,
    )?;
    let left = truss_io::CameraInfo {
        intrinsics: camera.intrinsics,
        distortion: camera.distortion,
        rectification: rect.r1,
        projection: rect.p1,
    };
    let right = truss_io::CameraInfo {
        intrinsics: st.right,
        distortion: st.right_distortion,
        rectification: rect.r2,
        projection: rect.p2,
    };
    let right_path = right_info_path(path);
    truss_io::write_camera_info(path, "left", &left)?;
    truss_io::write_camera_info(&right_path, "right", &right)?;
    Ok(vec![path.to_owned(), right_path])
}

/// Whether a camera file is ROS camera_info (its `camera_matrix` and `projection_matrix` entries).
fn is_camera_info(text: &str) -> bool {
    text.contains("camera_matrix:")
        && text.contains("projection_matrix:")
        && !text.contains("!!opencv-matrix")
}

/// Reads a camera file: truss's camera.yaml, OpenCV FileStorage YAML (recognised by its `%YAML:1.0`
/// header or `!!opencv-matrix` entries) or ROS camera_info (one camera, without a stereo block).
pub fn read_camera_any(path: &Path) -> Result<Camera> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    if text.starts_with("%YAML") || text.contains("!!opencv-matrix") {
        return Ok(truss_io::read_opencv_camera(path, None)?);
    }
    if is_camera_info(&text) {
        let info = truss_io::read_camera_info(path)?;
        let mut camera = Camera::pinhole(info.intrinsics);
        camera.distortion = info.distortion;
        return Ok(camera);
    }
    Ok(truss_io::read_camera(path)?)
}

/// `truss calib`.
pub fn calib(args: &CalibArgs) -> Result<()> {
    if !matches!(args.format.as_str(), "truss" | "opencv" | "ros") {
        bail!("--format {:?}: expected {CAMERA_FORMATS}", args.format);
    }
    let board = BoardSize::parse(&args.board)?;
    if !(args.square_m > 0.0 && args.square_m.is_finite()) {
        bail!("--square-m must be a positive length, got {}", args.square_m);
    }
    let params = CornerParams {
        subpix_half_window: args.subpix_win,
        ..CornerParams::default()
    };
    let object = board.object_points(args.square_m);
    let left_files = expand_glob(&args.left)?;
    let (left, size) = detect(&left_files, board, &params)?;
    let Some(right_pattern) = &args.right else {
        let views: Vec<Vec<[f64; 2]>> = left.into_iter().flatten().collect();
        let cal = calibrate_camera(&object, &views, size.0, size.1, &CalibParams::default())
            .with_context(|| format!("calibrating from {}", args.left))?;
        let mut camera = Camera::pinhole(cal.intrinsics);
        camera.distortion = cal.distortion;
        let written = write_camera_as(&args.out, &args.format, &camera)?;
        if args.json {
            println!("{}", camera_json(&cal, views.len()));
        } else {
            print_camera("camera", &cal, views.len(), left_files.len());
            print_written(&written);
        }
        return Ok(());
    };
    let right_files = expand_glob(right_pattern)?;
    if right_files.len() != left_files.len() {
        bail!(
            "{} left images but {} right images",
            left_files.len(),
            right_files.len()
        );
    }
    let (right, right_size) = detect(&right_files, board, &params)?;
    if right_size != size {
        bail!(
            "right images are {}x{}, left {}x{}",
            right_size.0,
            right_size.1,
            size.0,
            size.1
        );
    }
    // Pairs where both views show the board.
    let (lv, rv): (Vec<_>, Vec<_>) = left
        .into_iter()
        .zip(right)
        .filter_map(|(l, r)| Some((l?, r?)))
        .unzip();
    let cp = CalibParams::default();
    let cl = calibrate_camera(&object, &lv, size.0, size.1, &cp).context("calibrating the left camera")?;
    let cr = calibrate_camera(&object, &rv, size.0, size.1, &cp).context("calibrating the right camera")?;
    let st = calibrate_stereo(&object, &lv, &rv, &cl, &cr, &cp).context("stereo calibration")?;
    let t = st.translation;
    let mut camera = Camera::pinhole(cl.intrinsics);
    camera.distortion = cl.distortion;
    camera.stereo = Some(Stereo {
        baseline_m: (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt(),
        right: cr.intrinsics,
        right_distortion: cr.distortion,
        rotation: st.rotation,
        translation_m: t,
    });
    let written = write_camera_as(&args.out, &args.format, &camera)?;
    if args.json {
        println!(
            "{{\"views\": {}, \"left\": {}, \"right\": {}, \"stereo_rms_px\": {:.6}, \"baseline_m\": {:.6}}}",
            lv.len(),
            camera_json(&cl, lv.len()),
            camera_json(&cr, rv.len()),
            st.rms_px,
            camera.stereo.map_or(0.0, |s| s.baseline_m)
        );
    } else {
        print_camera("left", &cl, lv.len(), left_files.len());
        print_camera("right", &cr, rv.len(), right_files.len());
        println!(
            "stereo: RMS {:.4} px, T = [{:.5}, {:.5}, {:.5}] m",
            st.rms_px, t[0], t[1], t[2]
        );
        print_written(&written);
    }
    Ok(())
}

fn print_written(files: &[PathBuf]) {
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
}

fn print_camera(name: &str, c: &CameraCalibration, used: usize, total: usize) {
    let k = c.intrinsics;
    let d = c.distortion.coefficients;
    println!(
        "{name}: {used}/{total} views, RMS {:.4} px, fx {:.3} fy {:.3} cx {:.3} cy {:.3}, k1 {:.4} k2 {:.4} p1 {:.5} p2 {:.5} k3 {:.4}",
        c.rms_px, k.fx, k.fy, k.cx, k.cy, d[0], d[1], d[2], d[3], d[4]
    );
}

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
    /// Left image.
    left: PathBuf,
    /// Right image.
    right: PathBuf,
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
    #[arg(long)]
    boxes: Option<String>,
    /// Detect fruit in both rectified views with this detector (yolo[:MODEL.onnx], yolo-ort[:MODEL.onnx] or
    /// color[:k=v,...]), pair them and locate each fruit's centre (detections_3d.csv).
    #[arg(long, conflicts_with = "detections")]
    detector: Option<String>,
    /// Left detections (truss's `frame,class,score,x1,y1,x2,y2` CSV) in the original left image's pixels;
    /// their 3D centres go to `detections_3d.csv`.
    #[arg(long)]
    detections: Option<PathBuf>,
    /// Right detections of the same pair (same CSV, original right pixels), paired with --detections.
    #[arg(long, requires = "detections")]
    right_detections: Option<PathBuf>,
    /// Frame of --detections (and --right-detections) that belongs to this pair.
    #[arg(long, default_value_t = 0)]
    frame: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    matcher: MatcherArgs,
}

/// Maps a box of an original image into its rectified image (`None` if it leaves the rectified camera).
type BoxMap = Box<dyn Fn(BBox) -> Option<BBox>>;

/// A pair ready for matching: rectified images, their geometry and the box maps into them.
struct RectifiedPair {
    left_rgb: RgbImage,
    right_rgb: RgbImage,
    left: GrayImage,
    right: GrayImage,
    /// Rectified left intrinsics (shared by the right camera) and baseline, when known.
    geometry: Option<(Intrinsics, f64)>,
    to_left: BoxMap,
    to_right: BoxMap,
}

/// The rectification of `--camera` (a stereo camera file, or with `--right-camera` a camera_info pair), and
/// the original cameras.
fn load_rectification(
    args: &StereoArgs,
) -> Result<(Intrinsics, Distortion, Intrinsics, Distortion, Rectification)> {
    let path = args
        .camera
        .as_ref()
        .context("give --camera FILE (a stereo calibration) or --rectified")?;
    if let Some(right_path) = &args.right_camera {
        let l = truss_io::read_camera_info(path)?;
        let r = truss_io::read_camera_info(right_path)?;
        let rect =
            Rectification::from_projections(l.rectification, r.rectification, l.projection, r.projection)
                .with_context(|| format!("{} and {}", path.display(), right_path.display()))?;
        return Ok((l.intrinsics, l.distortion, r.intrinsics, r.distortion, rect));
    }
    let cam = read_camera_any(path)?;
    let st = cam.stereo.with_context(|| {
        format!(
            "{} has no stereo block (calibrate with --right; for ROS camera_info give the right camera's file \
             with --right-camera)",
            path.display()
        )
    })?;
    let rect = rectify_stereo(
        &cam.intrinsics,
        &cam.distortion,
        &st.right,
        &st.right_distortion,
        &st.rotation,
        &st.translation_m,
    )?;
    Ok((
        cam.intrinsics,
        cam.distortion,
        st.right,
        st.right_distortion,
        rect,
    ))
}

/// The box map of one original camera through `rect` (`right` selects the right camera).
fn box_map(rect: Rectification, k: Intrinsics, d: Distortion, right: bool) -> BoxMap {
    Box::new(move |b: BBox| {
        let corners = [[b.x1, b.y1], [b.x2, b.y1], [b.x1, b.y2], [b.x2, b.y2]];
        let mapped: Option<Vec<[f64; 2]>> = corners
            .iter()
            .map(|c| rect.rectify_point(&k, &d, right, [f64::from(c[0]), f64::from(c[1])]))
            .collect();
        let m = mapped?;
        let (x1, x2) = m
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
        let (y1, y2) = m
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
        #[allow(clippy::cast_possible_truncation)]
        Some(BBox::new(x1 as f32, y1 as f32, x2 as f32, y2 as f32))
    })
}

/// Step 1 of `truss stereo`: rectify the pair (or take it as it is with `--rectified`).
fn rectify_pair(args: &StereoArgs, left_rgb: RgbImage, right_rgb: RgbImage) -> Result<RectifiedPair> {
    let (w, h) = (left_rgb.width(), left_rgb.height());
    if args.rectified {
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
        return Ok(RectifiedPair {
            left: GrayImage::from_rgb(&left_rgb),
            right: GrayImage::from_rgb(&right_rgb),
            left_rgb,
            right_rgb,
            geometry,
            to_left: Box::new(Some),
            to_right: Box::new(Some),
        });
    }
    let (k1, d1, k2, d2, rect) = load_rectification(args)?;
    for (k, name) in [(&k1, "left"), (&k2, "right")] {
        if (k.width, k.height) != (w, h) {
            bail!(
                "the {name} camera is calibrated for {}x{} images, the pair is {w}x{h}",
                k.width,
                k.height
            );
        }
    }
    let ml = RectifyMap::new(&k1, &d1, &rect.r1, &rect.p1);
    let mr = RectifyMap::new(&k2, &d2, &rect.r2, &rect.p2);
    let left = ml.remap(&GrayImage::from_rgb(&left_rgb))?;
    let right = mr.remap(&GrayImage::from_rgb(&right_rgb))?;
    Ok(RectifiedPair {
        left_rgb: RgbImage::new(w, h, ml.remap_interleaved(left_rgb.as_bytes(), 3))?,
        right_rgb: RgbImage::new(w, h, mr.remap_interleaved(right_rgb.as_bytes(), 3))?,
        left,
        right,
        geometry: Some((rect.left_intrinsics(w, h), rect.baseline())),
        to_left: box_map(rect.clone(), k1, d1, false),
        to_right: box_map(rect, k2, d2, true),
    })
}

/// Fruit detections of both views in rectified pixels: from `--detector` on the rectified images, or from
/// `--detections` / `--right-detections` mapped into them. `None` when neither is asked for.
fn fruit_boxes(
    args: &StereoArgs,
    pair: &RectifiedPair,
    k: &Intrinsics,
) -> Result<Option<(Vec<Detection>, Vec<Detection>)>> {
    let rectified = |dets: Vec<Detection>, map: &BoxMap| -> Vec<Detection> {
        dets.into_iter()
            .filter_map(|d| {
                Some(Detection {
                    bbox: map(d.bbox)?,
                    ..d
                })
            })
            .collect()
    };
    if let Some(spec) = &args.detector {
        let spec = DetectorSpec::parse(spec)?;
        if matches!(spec, DetectorSpec::Oracle(_) | DetectorSpec::File(_)) {
            bail!(
                "--detector {}: a stereo pair needs an image detector (yolo, yolo-ort or color); give files with \
                 --detections and --right-detections",
                spec.describe()
            );
        }
        let gate = crate::detector::default_max_depth_m();
        let mut detector = crate::detector::build(&spec, Path::new("."), k, gate)?;
        let mut views = [Vec::new(), Vec::new()];
        for (rgb, out) in [&pair.left_rgb, &pair.right_rgb].into_iter().zip(&mut views) {
            let frame = Frame {
                index: 0,
                timestamp_s: 0.0,
                rgb: rgb.clone(),
                depth: None,
                odometry: None,
            };
            detector.detect(&frame, out)?;
            out.retain(|d| d.class.is_fruit());
        }
        let [l, r] = views;
        return Ok(Some((l, r)));
    }
    let Some(path) = &args.detections else {
        return Ok(None);
    };
    let read = |path: &Path| -> Result<Vec<Detection>> {
        let mut reader = truss_io::DetectionsReader::open(path)?;
        let mut dets = Vec::new();
        reader.detections_for(args.frame, &mut dets)?;
        Ok(dets)
    };
    let left = rectified(read(path)?, &pair.to_left);
    let right = match &args.right_detections {
        Some(p) => rectified(read(p)?, &pair.to_right),
        None => Vec::new(),
    };
    Ok(Some((left, right)))
}

/// `truss stereo`: 1. rectify; 2. match; 3. write the disparity, its preview and the point cloud; 4. locate
/// the asked-for boxes and detections.
pub fn stereo(args: &StereoArgs) -> Result<()> {
    let params = args.matcher.params()?;
    let left_rgb = read_rgb(&args.left)?;
    let right_rgb = read_rgb(&args.right)?;
    let (w, h) = (left_rgb.width(), left_rgb.height());
    if (right_rgb.width(), right_rgb.height()) != (w, h) {
        bail!(
            "{} is {}x{} but {} is {w}x{h}",
            args.right.display(),
            right_rgb.width(),
            right_rgb.height(),
            args.left.display()
        );
    }
    if args.right_camera.is_some() && args.rectified {
        bail!("--right-camera rectifies the pair; it cannot go with --rectified");
    }
    // 1. Rectify.
    let pair = rectify_pair(args, left_rgb, right_rgb)?;
    // 2. Match.
    let start = std::time::Instant::now();
    let disp = compute_disparity(&pair.left, &pair.right, &params)?;
    let ms = start.elapsed().as_secs_f64() * 1000.0;
    // 3. Write.
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let png = DepthImage::new(w, h, disp.to_png_u16(), 1.0 / f64::from(DISP_SCALE))?;
    truss_io::write_depth_png(&args.out.join("disparity.png"), &png)?;
    truss_io::write_rgb_png(
        &args.out.join("disparity_preview.png"),
        &false_colour(&disp, &params),
    )?;
    let valid = disp
        .as_raw()
        .iter()
        .filter(|&&v| v != disp.invalid_value())
        .count();
    #[allow(clippy::cast_precision_loss)]
    let share = valid as f64 / (f64::from(w) * f64::from(h));
    println!(
        "disparity: {w}x{h}, {:.1}% valid, {ms:.1} ms ({} threads)",
        100.0 * share,
        rayon::current_num_threads()
    );
    let asks_for_points = args.boxes.is_some() || args.detections.is_some() || args.detector.is_some();
    let Some((k, baseline)) = pair.geometry else {
        if asks_for_points {
            bail!(
                "--boxes, --detections and --detector need geometry: --camera, or --focal-px and --baseline-m"
            );
        }
        println!("wrote {}", args.out.display());
        return Ok(());
    };
    let n = write_points(&args.out, &disp, &pair.left_rgb, &k, baseline)?;
    println!("points: {n} (points.csv, points.ply)");
    // 4. Locate.
    if let Some(b) = &args.boxes {
        write_boxes(&args.out.join("boxes.csv"), b, &disp, &k, baseline)?;
    }
    if let Some((left, right)) = fruit_boxes(args, &pair, &k)? {
        let lb: Vec<BBox> = left.iter().map(|d| d.bbox).collect();
        let rb: Vec<BBox> = right.iter().map(|d| d.bbox).collect();
        let pp = PairParams::for_range(params.min_disparity, params.num_disparities);
        let images = RefineImages {
            left: &pair.left_rgb,
            right: &pair.right_rgb,
            rim: RimParams::default(),
            edges: EdgeRefine::default(),
            fit: RimFitParams::default(),
        };
        let pairs = pair_boxes(&lb, &rb, Some(&disp), &pp);
        let located = locate_fruits(&k, baseline, (&lb, &rb), &pairs, Some(&disp), Some(images));
        let out = args.out.join("detections_3d.csv");
        std::fs::write(&out, located_csv(args.frame, &left, &rb, &located))
            .with_context(|| format!("writing {}", out.display()))?;
        let paired = located
            .iter()
            .flatten()
            .filter(|l| l.method != LocateMethod::Disparity)
            .count();
        let found = located.iter().flatten().count();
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

/// Header of `detections_3d.csv`: boxes in rectified pixels (the right box empty when unpaired), the fruit's
/// centre in the rectified left camera frame and its diameter, metres, and how it was located.
pub const LOCATED_HEADER: &str = "frame,class,score,x1,y1,x2,y2,right_x1,right_y1,right_x2,right_y2,\
                                  disparity_px,x_m,y_m,z_m,diameter_m,method";

/// `detections_3d.csv` of one pair.
fn located_csv(frame: u64, left: &[Detection], right: &[BBox], located: &[Option<Located>]) -> String {
    let mut csv = format!("{LOCATED_HEADER}\n");
    for (d, l) in left.iter().zip(located) {
        let b = d.bbox;
        let _ = write!(
            csv,
            "{frame},{},{},{:.2},{:.2},{:.2},{:.2},",
            d.class.name(),
            d.score,
            b.x1,
            b.y1,
            b.x2,
            b.y2
        );
        let Some(l) = l else {
            let _ = writeln!(csv, ",,,,,,,,,");
            continue;
        };
        match l.right.map(|j| right[j]) {
            Some(r) => {
                let _ = write!(csv, "{:.2},{:.2},{:.2},{:.2},", r.x1, r.y1, r.x2, r.y2);
            }
            None => csv.push_str(",,,,"),
        }
        let c = l.sphere.centre_m;
        let _ = writeln!(
            csv,
            "{:.3},{:.5},{:.5},{:.5},{:.5},{}",
            l.disparity_px,
            c[0],
            c[1],
            c[2],
            2.0 * l.sphere.radius_m,
            l.method.name()
        );
    }
    csv
}

/// Disparity as colour: far blue through green to near red; black where invalid.
fn false_colour(disp: &Disparity, params: &SgmParams) -> RgbImage {
    #[allow(clippy::cast_precision_loss)]
    let (lo, hi) = (
        params.min_disparity as f32,
        (params.min_disparity + params.num_disparities as i32) as f32,
    );
    let mut out = RgbImage::black(disp.width(), disp.height());
    let bytes = out.as_bytes_mut();
    for y in 0..disp.height() {
        for x in 0..disp.width() {
            let Some(d) = disp.get(x, y) else { continue };
            let t = ((d - lo) / (hi - lo)).clamp(0.0, 1.0);
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let c = |v: f32| (v.clamp(0.0, 1.0) * 255.0) as u8;
            let i = (y as usize * disp.width() as usize + x as usize) * 3;
            bytes[i..i + 3].copy_from_slice(&[
                c(2.0 * t - 0.5),
                c(1.0 - (2.0 * t - 1.0).abs() * 1.2),
                c(1.5 - 2.0 * t),
            ]);
        }
    }
    out
}

/// Writes `points.csv` and `points.ply` (ASCII, coloured) of every valid pixel; returns the count.
fn write_points(
    dir: &Path,
    disp: &Disparity,
    rgb: &RgbImage,
    k: &Intrinsics,
    baseline: f64,
) -> Result<usize> {
    let mut csv = String::from("u,v,disparity_px,x_m,y_m,z_m,r,g,b\n");
    let mut body = String::new();
    let mut n = 0usize;
    for v in 0..disp.height() {
        for u in 0..disp.width() {
            let Some(d) = disp.get(u, v) else { continue };
            let Some(p) = point_from_disparity(k, baseline, f64::from(u), f64::from(v), f64::from(d)) else {
                continue;
            };
            let c = rgb.get(u, v).unwrap_or([0, 0, 0]);
            let _ = writeln!(
                csv,
                "{u},{v},{d},{:.5},{:.5},{:.5},{},{},{}",
                p[0], p[1], p[2], c[0], c[1], c[2]
            );
            let _ = writeln!(
                body,
                "{:.5} {:.5} {:.5} {} {} {}",
                p[0], p[1], p[2], c[0], c[1], c[2]
            );
            n += 1;
        }
    }
    let ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n{body}"
    );
    std::fs::write(dir.join("points.csv"), csv).with_context(|| format!("writing {}", dir.display()))?;
    std::fs::write(dir.join("points.ply"), ply).with_context(|| format!("writing {}", dir.display()))?;
    Ok(n)
}

/// Parses `x1,y1,x2,y2;...` and writes the 3D centre of each box.
fn write_boxes(path: &Path, text: &str, disp: &Disparity, k: &Intrinsics, baseline: f64) -> Result<()> {
    let mut out = String::from("x1,y1,x2,y2,x_m,y_m,z_m\n");
    for item in text.split(';').filter(|s| !s.trim().is_empty()) {
        let v: Vec<f32> = item
            .split(',')
            .map(|s| s.trim().parse::<f32>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("box {item:?}: expected x1,y1,x2,y2"))?;
        let [x1, y1, x2, y2] = v[..] else {
            bail!("box {item:?}: expected 4 numbers, got {}", v.len())
        };
        let b = BBox::new(x1, y1, x2, y2);
        match box_centre_point(disp, k, baseline, &b) {
            Some(p) => {
                let _ = writeln!(out, "{x1},{y1},{x2},{y2},{:.5},{:.5},{:.5}", p[0], p[1], p[2]);
                println!("box {item}: ({:.4}, {:.4}, {:.4}) m", p[0], p[1], p[2]);
            }
            None => {
                let _ = writeln!(out, "{x1},{y1},{x2},{y2},,,");
                println!("box {item}: no valid disparity");
            }
        }
    }
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}
