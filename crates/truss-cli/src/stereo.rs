//! `truss calib` and `truss stereo`: chessboard calibration, and disparity / 3D points from a stereo pair.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_core::{BBox, Camera, DepthImage, Intrinsics, RgbImage, Stereo};
use truss_stereo::{
    BoardSize, CalibParams, CameraCalibration, CornerParams, DISP_SCALE, Disparity, GrayImage, RectifyMap,
    SgmMode, SgmParams, box_centre_point, calibrate_camera, calibrate_stereo, compute_disparity,
    find_chessboard, point_from_disparity, rectify_stereo,
};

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
    /// Camera file format: truss (camera.yaml) or opencv (FileStorage YAML, as calibrateCamera /
    /// stereo_calib write it).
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

/// Writes a camera in the format `--format` names.
fn write_camera_as(path: &Path, format: &str, camera: &Camera) -> Result<()> {
    match format {
        "truss" => truss_io::write_camera(path, camera)?,
        "opencv" => truss_io::write_opencv_camera(path, camera)?,
        other => bail!("--format {other:?}: expected truss or opencv"),
    }
    Ok(())
}

/// Reads a camera file: truss's camera.yaml, or OpenCV FileStorage YAML (recognised by its `%YAML:1.0`
/// header or `!!opencv-matrix` entries).
pub fn read_camera_any(path: &Path) -> Result<Camera> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    if text.starts_with("%YAML") || text.contains("!!opencv-matrix") {
        return Ok(truss_io::read_opencv_camera(path, None)?);
    }
    Ok(truss_io::read_camera(path)?)
}

/// `truss calib`.
pub fn calib(args: &CalibArgs) -> Result<()> {
    if !matches!(args.format.as_str(), "truss" | "opencv") {
        bail!("--format {:?}: expected truss or opencv", args.format);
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
        write_camera_as(&args.out, &args.format, &camera)?;
        if args.json {
            println!("{}", camera_json(&cal, views.len()));
        } else {
            print_camera("camera", &cal, views.len(), left_files.len());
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
    write_camera_as(&args.out, &args.format, &camera)?;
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
        println!("wrote {}", args.out.display());
    }
    Ok(())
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
    /// Number of disparities searched.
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
    /// The library's parameter struct.
    pub fn params(&self) -> Result<SgmParams> {
        /// OpenCV's penalty rule per window pixel (gray images).
        const P1_PER_PIXEL: usize = 8;
        /// OpenCV's penalty rule per window pixel (gray images).
        const P2_PER_PIXEL: usize = 32;
        let area = self.block_size * self.block_size;
        let penalty = |v: Option<u16>, per: usize, name: &str| -> Result<u16> {
            v.map_or_else(
                || {
                    u16::try_from(per * area).with_context(|| {
                        format!(
                            "default --{name} for block size {} overflows; give --{name}",
                            self.block_size
                        )
                    })
                },
                Ok,
            )
        };
        Ok(SgmParams {
            min_disparity: self.min_disparity,
            num_disparities: self.num_disparities,
            block_size: self.block_size,
            p1: penalty(self.p1, P1_PER_PIXEL, "p1")?,
            p2: penalty(self.p2, P2_PER_PIXEL, "p2")?,
            disp12_max_diff: self.disp12_max_diff,
            pre_filter_cap: self.pre_filter_cap,
            uniqueness_ratio: self.uniqueness_ratio,
            speckle_window_size: self.speckle_window_size,
            speckle_range: self.speckle_range,
            mode: SgmMode::from_name(&self.mode)?,
        })
    }
}

/// Flags of `truss stereo`.
#[derive(Args)]
pub struct StereoArgs {
    /// Left image.
    left: PathBuf,
    /// Right image.
    right: PathBuf,
    /// Stereo camera file (from `truss calib --right ...`, truss or OpenCV FileStorage YAML); the pair is
    /// rectified with it.
    #[arg(long)]
    camera: Option<PathBuf>,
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
    /// Detections (truss's `frame,class,score,x1,y1,x2,y2` CSV, e.g. from a detector) in the original left
    /// image's pixels; their 3D centres go to `detections_3d.csv`.
    #[arg(long)]
    detections: Option<PathBuf>,
    /// Frame of --detections that belongs to this pair.
    #[arg(long, default_value_t = 0)]
    frame: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    matcher: MatcherArgs,
}

/// `truss stereo`.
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
    // 1. Rectify (or take the pair as it is).
    // Maps a box of the original left image into the rectified one (identity for --rectified).
    let mut to_rectified: Box<dyn Fn(BBox) -> Option<BBox>> = Box::new(Some);
    let (left_rgb, left, right, geometry) = if args.rectified {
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
        (
            left_rgb.clone(),
            GrayImage::from_rgb(&left_rgb),
            GrayImage::from_rgb(&right_rgb),
            geometry,
        )
    } else {
        let path = args
            .camera
            .as_ref()
            .context("give --camera FILE (a stereo calibration) or --rectified")?;
        let cam = read_camera_any(path)?;
        let st = cam
            .stereo
            .with_context(|| format!("{} has no stereo block (calibrate with --right)", path.display()))?;
        if (cam.intrinsics.width, cam.intrinsics.height) != (w, h) {
            bail!(
                "{} is for {}x{} images, the pair is {w}x{h}",
                path.display(),
                cam.intrinsics.width,
                cam.intrinsics.height
            );
        }
        let rect = rectify_stereo(
            &cam.intrinsics,
            &cam.distortion,
            &st.right,
            &st.right_distortion,
            &st.rotation,
            &st.translation_m,
        )?;
        let ml = RectifyMap::new(&cam.intrinsics, &cam.distortion, &rect.r1, &rect.p1);
        let mr = RectifyMap::new(&st.right, &st.right_distortion, &rect.r2, &rect.p2);
        let (k1, d1) = (cam.intrinsics, cam.distortion);
        let rect_for_boxes = rect.clone();
        to_rectified = Box::new(move |b: BBox| {
            let corners = [[b.x1, b.y1], [b.x2, b.y1], [b.x1, b.y2], [b.x2, b.y2]];
            let mapped: Option<Vec<[f64; 2]>> = corners
                .iter()
                .map(|c| rect_for_boxes.rectify_point(&k1, &d1, false, [f64::from(c[0]), f64::from(c[1])]))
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
        });
        let rgb = RgbImage::new(w, h, ml.remap_interleaved(left_rgb.as_bytes(), 3))?;
        let l = ml.remap(&GrayImage::from_rgb(&left_rgb))?;
        let r = mr.remap(&GrayImage::from_rgb(&right_rgb))?;
        (rgb, l, r, Some((rect.left_intrinsics(w, h), rect.baseline())))
    };
    // 2. Match.
    let start = std::time::Instant::now();
    let disp = compute_disparity(&left, &right, &params)?;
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
    if let Some((k, baseline)) = geometry {
        let n = write_points(&args.out, &disp, &left_rgb, &k, baseline)?;
        println!("points: {n} (points.csv, points.ply)");
        if let Some(b) = &args.boxes {
            write_boxes(&args.out.join("boxes.csv"), b, &disp, &k, baseline)?;
        }
        if let Some(path) = &args.detections {
            let mut reader = truss_io::DetectionsReader::open(path)?;
            let mut dets = Vec::new();
            reader.detections_for(args.frame, &mut dets)?;
            let mut csv = String::from("frame,class,score,x1,y1,x2,y2,x_m,y_m,z_m\n");
            for d in &dets {
                let b = d.bbox;
                let p = to_rectified(b).and_then(|r| box_centre_point(&disp, &k, baseline, &r));
                let xyz = p.map_or_else(
                    || ",,".to_string(),
                    |p| format!("{:.5},{:.5},{:.5}", p[0], p[1], p[2]),
                );
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{},{},{},{xyz}",
                    args.frame,
                    d.class.name(),
                    d.score,
                    b.x1,
                    b.y1,
                    b.x2,
                    b.y2
                );
            }
            let out = args.out.join("detections_3d.csv");
            std::fs::write(&out, csv).with_context(|| format!("writing {}", out.display()))?;
            println!(
                "detections: {} of frame {} located (detections_3d.csv)",
                dets.len(),
                args.frame
            );
        }
    } else if args.boxes.is_some() || args.detections.is_some() {
        bail!("--boxes and --detections need geometry: --camera, or --focal-px and --baseline-m");
    }
    println!("wrote {}", args.out.display());
    Ok(())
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
